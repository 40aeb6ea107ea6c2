r"""Robust stability and damping of a sampled-data loop over a box of real parameters.

A continuous plant with real parameters pulled out as an LFT, a discrete controller at period ``T`` (ideal
sampler, zero-order hold, optional computation delay): :func:`sampled_loop` (``_loop``) builds the one-period
matrix ``A_cl(δ)``, which is analytic but not rational in δ. Over a sub-box a first-order model with a
certified remainder (``_taylor``) and an eigenvalue enclosure (``_enclosure``: Gershgorin in the centre's
eigenvector coordinates, zonotopes of the first-order eigenvalue motion) prove that **every** δ of the box has
all eigenvalues in the unit disk (or damping ≥ ζ); branch and bound splits boxes that fail. The other end is a
found δ (``_search``) whose loop is checked exactly.

* :func:`sampled_stability_margin`: the bracket ``lower ≤ α* ≤ upper`` on the largest box scale α for which
  every ``|δ_k| ≤ α`` gives a stable loop; ``upper`` comes with its destabilising δ. Its lower end comes, for
  loops without computation delay, from one μ test on the unit circle of an LFT that covers the whole box
  (``_circle``: the first-order model exact, the remainder a full block on the parameter channel), else from
  the branch and bound.
* :func:`sampled_damping`: ``ζ_cert ≤ ζ_min ≤ ζ_found`` over the box for the modes above a frequency.
"""

from __future__ import annotations

import heapq
import logging
import math
import time
from dataclasses import dataclass, field

import numpy as np

from ..errors import MuInputError
from ._circle import CERTIFY_ROOM, CircleCertificate, CircleModel, certify_circle, circle_model
from ._enclosure import damping_room, eigen_model, enclose
from ._region import DampingRegion, RegionCertificate, certify_damping_region, choose_region
from ._loop import SampledLoop, sampled_loop
from ._search import mode_damping, worst_damping, worst_radius

__all__ = ["SampledLoop", "sampled_loop", "BoxCertificate", "StabilityMargin", "DampingBound",
           "CircleModel", "CircleCertificate", "circle_model", "certify_circle", "MARGIN_METHODS", "DAMPING_METHODS",
           "DampingRegion", "RegionCertificate", "certify_damping_region", "choose_region",
           "certify_box", "sampled_stability_margin", "sampled_damping", "mode_damping", "worst_radius",
           "worst_damping"]

log = logging.getLogger(__name__)

#: Required room in the certificates: every enclosure ≤ 1 − RADIUS_ROOM in modulus.
RADIUS_ROOM = 1e-10


@dataclass(frozen=True)
class BoxCertificate:
    """The outcome of branch and bound on ``|δ_k| ≤ bound``. ``kind`` "stability" (claim: every eigenvalue of
    every A_cl(δ) has modulus ≤ ``value`` < 1) or "damping" (claim: damping ≥ ``value`` for every mode with
    natural frequency ≥ ``omega_min``). ``proved``: the claim holds on every leaf of ``leaves`` (centre,
    half-width rows), which tile the box; when not proved, ``counterexample`` is a centre where the claim fails
    exactly (or None when the node budget ran out first)."""

    kind: str
    bound: float
    target: float
    proved: bool
    value: float
    leaves: np.ndarray = field(repr=False)
    nodes: int = 0
    counterexample: np.ndarray | None = None
    omega_min: float = 0.0
    elapsed: float = 0.0


def _box_value(loop, center, h, kind, omega_min, target=None):
    model = eigen_model(loop, center, h)
    room = None if kind == "stability" else damping_room(np.diag(model.center), loop.period, target, omega_min)
    encl = enclose(model, room)
    if kind == "stability":
        return min(e.max_modulus() for e in encl)
    return max(e.min_damping(loop.period, omega_min) for e in encl)


def _point_value(loop, delta, kind, omega_min):
    lam = np.linalg.eigvals(loop.matrix(delta))
    if kind == "stability":
        return float(np.abs(lam).max())
    return float(mode_damping(lam, loop.period, omega_min).min(initial=1.0))


def certify_box(loop: SampledLoop, bound: float, *, kind: str = "stability", target: float | None = None,
                omega_min: float = 0.0, max_nodes: int = 4000) -> BoxCertificate:
    r"""Branch and bound on ``|δ_k| ≤ bound``: prove ``max |λ(A_cl(δ))| < target`` (kind "stability",
    default target ``1 − 1e-10``) or ``ζ(λ) ≥ target`` for every mode with ``|s| ≥ omega_min`` (kind
    "damping"), for every δ of the box.

    Each box is proved by its enclosure (see :mod:`._enclosure`) or split in two along the parameter with the
    largest first-order spread; a box whose centre violates the claim exactly ends the search (a
    counterexample). ``max_nodes`` bounds the boxes examined."""
    t0 = time.perf_counter()
    m = loop.n_params
    if kind not in ("stability", "damping"):
        raise MuInputError(f"kind must be 'stability' or 'damping', got {kind!r}")
    if target is None:
        target = 1.0 - RADIUS_ROOM if kind == "stability" else 0.0
    ok = (lambda v: v <= target) if kind == "stability" else (lambda v: v >= target)
    worst = -math.inf if kind == "stability" else math.inf
    pick = max if kind == "stability" else min
    stack = [(np.zeros(m), np.full(m, float(bound)))]
    leaves, nodes = [], 0
    while stack:
        if nodes >= max_nodes:
            return BoxCertificate(kind, bound, target, False, worst, np.array(leaves), nodes, None, omega_min,
                                  time.perf_counter() - t0)
        c, h = stack.pop()
        nodes += 1
        v = _box_value(loop, c, h, kind, omega_min, target)
        if ok(v):
            worst = pick(worst, v)
            leaves.append(np.concatenate([c, h]))
            continue
        if not ok(_point_value(loop, c, kind, omega_min)):
            return BoxCertificate(kind, bound, target, False, worst, np.array(leaves), nodes, c.copy(), omega_min,
                                  time.perf_counter() - t0)
        model = loop.model(c, h)
        spread = np.array([np.abs(model.coef[k]).max() * h[k] for k in range(m)])
        k = int(np.argmax(spread))
        h2 = h.copy()
        h2[k] /= 2
        for sgn in (1.0, -1.0):
            c2 = c.copy()
            c2[k] += sgn * h2[k]
            stack.append((c2, h2))
    return BoxCertificate(kind, bound, target, True, worst, np.array(leaves), nodes, None, omega_min,
                          time.perf_counter() - t0)


@dataclass(frozen=True)
class StabilityMargin:
    """``lower ≤ α* ≤ upper``: every ``|δ_k| ≤ lower`` gives a stable sampled loop (``certificate``, proved
    on every leaf), and ``delta`` (``max |δ_k| = upper``) gives spectral radius ``radius`` ≥ 1, checked.
    ``upper = inf`` (``delta`` None) when no destabilising δ was found up to ``alpha_max``. ``status``:
    "bracketed" (``upper ≤ (1 + rtol) lower``), "incomplete" (wider: the certificate's budget ran out), or
    "unstable" (the nominal loop, ``lower = upper = 0``). ``method``: "circle" (``circle`` proves ``lower``)
    or "boxes" (``certificate`` does)."""

    lower: float
    upper: float
    delta: np.ndarray | None
    radius: float
    status: str
    certificate: BoxCertificate | None = field(repr=False, default=None)
    elapsed: float = 0.0
    circle: CircleCertificate | None = field(repr=False, default=None)
    method: str = "boxes"

    def verify(self, loop: SampledLoop) -> bool:
        """Re-check the destabilising δ exactly, and the certificate's leaves: each proved again, and together
        they cover the box of ``lower`` (each inside, pairwise disjoint, their volumes adding up to it)."""
        if self.delta is not None:
            if not (_point_value(loop, self.delta, "stability", 0.0) >= 1.0
                    and abs(np.max(np.abs(self.delta)) - self.upper) <= 1e-12 * max(1.0, self.upper)):
                return False
        if self.lower > self.upper:
            return False
        if self.lower > 0.0 and self.circle is not None and self.circle.bound >= self.lower:
            return self.circle.verify(loop)
        cert = self.certificate
        if self.lower == 0.0:
            return cert is None or not cert.proved or cert.bound == 0.0
        return cert is not None and cert.proved and cert.bound >= self.lower and _leaves_prove(loop, cert)


def _leaves_prove(loop, cert: BoxCertificate) -> bool:
    m = loop.n_params
    if cert.leaves.size == 0:
        return False
    c, h = cert.leaves[:, :m], cert.leaves[:, m:]
    inside = np.all(np.abs(c) + h <= cert.bound * (1 + 1e-12))
    volume = np.sum(np.prod(h / cert.bound, axis=1))
    if not inside or abs(volume - 1.0) > 1e-9 or np.any(h <= 0):
        return False
    # pairwise disjoint (open interiors): with the volume adding up, the leaves tile the box
    for i0 in range(0, len(c), 256):
        ci, hi = c[i0:i0 + 256, None], h[i0:i0 + 256, None]
        overlap = np.all(np.abs(ci - c[None]) < (hi + h[None]) * (1 - 1e-9), axis=2)
        overlap[np.arange(len(ci)), np.arange(i0, i0 + len(ci))] = False
        if overlap.any():
            return False
    ok = (lambda v: v <= cert.target) if cert.kind == "stability" else (lambda v: v >= cert.target)
    return all(ok(_box_value(loop, ci, hi, cert.kind, cert.omega_min, cert.target)) for ci, hi in zip(c, h))


def _crossing(loop, direction, hi):
    """Smallest scale t ∈ (0, hi] with ρ(A_cl(t·direction)) ≥ 1 on the ray (bisection; None if none at hi)."""
    if loop.radius(hi * direction) < 1.0:
        return None
    lo = 0.0
    for _ in range(60):
        mid = 0.5 * (lo + hi)
        if loop.radius(mid * direction) >= 1.0:
            hi = mid
        else:
            lo = mid
        if hi - lo <= 1e-9 * hi:
            break
    return hi


#: how :func:`sampled_stability_margin` proves its lower end ("auto": "circle" without computation delay)
MARGIN_METHODS = ("auto", "circle", "boxes")


def sampled_stability_margin(loop: SampledLoop, *, rtol: float = 0.01, alpha_max: float = 4.0,
                             max_nodes: int = 4000, method: str = "auto",
                             time_limit: float | None = None, target: float | None = None) -> StabilityMargin:
    r"""The bracket ``lower ≤ α* ≤ upper`` on the sampled-data robust-stability margin
    ``α* = sup{α : ρ(A_cl(δ)) < 1 for every |δ_k| ≤ α}``.

    ``upper``: the worst δ found on the box of ``alpha_max`` (corners, then ascent on ρ), scaled back along its
    ray to where ρ = 1 (bisection), searched again at that scale; its loop is checked exactly.
    ``lower``, method "circle": :func:`certify_circle` on the box of ``upper`` (of ``alpha_max`` when nothing
    destabilises), ``lower = upper / μ̄`` (``time_limit`` seconds for its covering; when it does not complete,
    the boxes run instead and the log says so); method "boxes": :func:`certify_box` at ``upper / (1 + rtol)``,
    halved while the certificate fails (``max_nodes`` boxes in all, a sixteenth at most per attempt), never
    below what the circle proved; method "auto" (default): the circle when the loop has no computation delay,
    then the boxes if the bracket is still wider than ``rtol`` (the better lower end is kept, with the
    certificate that proves it). ``target``: a box scale that matters to the caller (1: the whole box); when the
    bracket straddles it, the circle runs once more on that box with a finer covering (eps 0.02, point LMIs to
    rtol 1e-3; about 1.5× the time), which proves it when μ̄ ≤ 1 there. ``status`` says whether the bracket is
    within ``rtol``."""
    if method not in MARGIN_METHODS:
        raise MuInputError(f"method must be one of {MARGIN_METHODS}, got {method!r}")
    if target is not None and not (isinstance(target, (int, float)) and math.isfinite(target) and target > 0):
        raise MuInputError(f"target must be a finite box scale > 0 or None, got {target!r}")
    if method == "circle" and loop.delay != 0.0:
        raise MuInputError(f"method 'circle' covers loops without computation delay; this one has {loop.delay:g} s")
    t0 = time.perf_counter()
    m = loop.n_params
    rho0 = loop.radius(np.zeros(m))
    if rho0 >= 1.0:
        return StabilityMargin(0.0, 0.0, np.zeros(m), rho0, "unstable", None, time.perf_counter() - t0)
    upper, delta = math.inf, None
    scale = float(alpha_max)
    for _ in range(3):
        d, r = worst_radius(loop, scale)
        if r < 1.0 or not np.any(d):
            break
        direction = d / np.max(np.abs(d))
        t = _crossing(loop, direction, float(np.max(np.abs(d))))
        if t is None or t >= upper:
            break
        upper, delta = t, t * direction
        scale = upper
    radius = loop.radius(delta) if delta is not None else math.nan
    circ, floor, budget = None, 0.0, max_nodes
    if method != "boxes" and loop.delay == 0.0:
        circ = certify_circle(loop, upper if math.isfinite(upper) else float(alpha_max), time_limit=time_limit)
        floor = min(circ.bound, upper)
        if circ.bound == 0.0:
            log.warning("sampled stability margin: the circle certificate failed (%s); the boxes run", circ.status)
        if target is not None and floor < target < upper:
            fine = certify_circle(loop, target * (1 + 2 * CERTIFY_ROOM), eps=0.02, upper_options={"rtol": 1e-3},
                                  time_limit=time_limit)
            if fine.bound > floor:
                circ, floor = fine, min(fine.bound, upper)
        if floor > 0.0 and (method == "circle" or (math.isfinite(upper) and upper <= (1 + rtol) * floor * (1 + 1e-12))):
            budget = 0
    trial = upper / (1 + rtol) if math.isfinite(upper) else float(alpha_max)
    cert, left = None, budget
    # the boxes try only what the circle has not proved
    while left > 0 and trial > floor:
        cert = certify_box(loop, trial, max_nodes=max(1, min(left, max_nodes // 16)))
        left -= cert.nodes
        if cert.proved:
            break
        if cert.counterexample is not None:
            c = cert.counterexample
            r = loop.radius(c)
            if np.max(np.abs(c)) < upper and r >= 1.0:
                upper, delta, radius = float(np.max(np.abs(c))), c.copy(), r
        trial = min(trial, upper) / 2
    boxes = cert.bound if cert is not None and cert.proved else 0.0
    lower = max(boxes, floor)
    status = "bracketed" if math.isfinite(upper) and upper <= (1 + rtol) * lower * (1 + 1e-12) else "incomplete"
    used = "circle" if floor > 0.0 and floor >= boxes else "boxes"
    log.info("sampled stability margin: %.4g ≤ α* ≤ %.4g (%s, by %s; %d boxes)", lower, upper, status, used,
             cert.nodes if cert else 0)
    return StabilityMargin(lower, upper, delta, radius, status, cert if boxes > 0 else None,
                           time.perf_counter() - t0, circ if floor > 0.0 else None, used)


@dataclass(frozen=True)
class DampingBound:
    """``certified ≤ ζ_min ≤ found`` over ``|δ_k| ≤ bound`` for the modes with natural frequency
    ≥ ``omega_min``: ``certified`` proved on every leaf of ``certificate`` (``-inf`` when nothing was proved),
    ``found`` the damping of the loop at ``delta``, computed exactly. ``status`` "tight" when
    ``found − certified ≤ max(rtol·|found|, atol)``, else "incomplete"."""

    certified: float
    found: float
    delta: np.ndarray
    bound: float
    omega_min: float
    status: str
    certificate: BoxCertificate | None = field(repr=False, default=None)
    elapsed: float = 0.0
    region: RegionCertificate | None = field(repr=False, default=None)
    method: str = "boxes"

    def verify(self, loop: SampledLoop) -> bool:
        """Re-check the found damping at ``delta`` and the certificate that proves ``certified`` (the region's
        arcs, or the leaves)."""
        found = _point_value(loop, self.delta, "damping", self.omega_min)
        if abs(found - self.found) > 1e-9 or np.max(np.abs(self.delta)) > self.bound * (1 + 1e-12):
            return False
        if self.certified > self.found:
            return False
        if not math.isfinite(self.certified):
            return True
        r = self.region
        if r is not None and r.bound >= self.bound and r.zeta >= self.certified and r.omega_min <= self.omega_min:
            return r.verify(loop)
        c = self.certificate
        return c is not None and c.proved and c.target >= self.certified and c.bound >= self.bound \
            and _leaves_prove(loop, c)


#: how :func:`sampled_damping` proves its lower end ("auto": the region without computation delay)
DAMPING_METHODS = ("auto", "region", "boxes")


def sampled_damping(loop: SampledLoop, bound: float = 1.0, *, omega_min: float = 1.0, rtol: float = 0.1,
                    atol: float = 0.005, max_nodes: int = 4000, method: str = "auto",
                    time_limit: float | None = None) -> DampingBound:
    r"""``ζ_cert ≤ min_δ min_modes ζ ≤ ζ_found`` over ``|δ_k| ≤ bound``, modes of natural frequency
    ``|s| ≥ omega_min`` (``s = ln z / T``, principal branch).

    ``ζ_found``: worst damping found (corners, then descent), checked exactly. ``ζ_cert``: the largest target
    ``ζ_found − tol`` (tol ``max(rtol·|ζ_found|, atol)``, then doubled while it fails) that
    :func:`certify_box` proves with kind "damping" (``max_nodes`` boxes in all); method "region" (and "auto",
    for loops without computation delay, first): :func:`certify_damping_region` on the whole box, the
    eigenvalues kept in a union of disks (``time_limit`` seconds per arc), then the boxes (method "auto")
    only if that left the bracket wider than the tolerance; the better certified value is kept."""
    if not (isinstance(bound, (int, float)) and math.isfinite(bound) and bound >= 0):
        raise MuInputError(f"bound must be a finite number ≥ 0, got {bound!r}")
    if method not in DAMPING_METHODS:
        raise MuInputError(f"method must be one of {DAMPING_METHODS}, got {method!r}")
    if method == "region" and loop.delay != 0.0:
        raise MuInputError(f"method 'region' covers loops without computation delay; this one has {loop.delay:g} s")
    t0 = time.perf_counter()
    delta, found = worst_damping(loop, float(bound), omega_min)
    found = _point_value(loop, delta, "damping", omega_min)
    tol = max(rtol * abs(found), atol)
    cert, certified, left = None, -math.inf, max_nodes
    region = None
    if method in ("auto", "region") and loop.delay == 0.0 and bound > 0:
        region = certify_damping_region(loop, float(bound) * (1 + 2 * CERTIFY_ROOM), omega_min, zeta_max=found,
                                        time_limit=time_limit)
        if region.bound >= bound and region.zeta > found:
            # a lower bound above a checked value: the certificate is false, whatever produced it
            log.error("sampled damping: the region certifies ζ ≥ %.6g but δ = %s has ζ = %.6g; discarded",
                      region.zeta, delta, found)
            region = None
        elif region.bound >= bound:
            certified = region.zeta
            if method == "region" or found - certified <= tol * (1 + 1e-9):
                left = 0
        else:
            log.info("sampled damping: the region certificate failed (%s)", region.status)
            region = None
    for _ in range(8):
        if left <= 0:
            break
        if found - tol <= certified:
            break                                    # the region proved at least what the boxes would try
        c = certify_box(loop, float(bound), kind="damping", target=found - tol, omega_min=omega_min,
                        max_nodes=left)
        left -= c.nodes
        if c.counterexample is not None:
            v = _point_value(loop, c.counterexample, "damping", omega_min)
            if v < found:
                delta, found = c.counterexample.copy(), v
        if c.proved:
            cert, certified = c, c.target
            break
        tol *= 2
    status = "tight" if found - certified <= max(rtol * abs(found), atol) * (1 + 1e-9) else "incomplete"
    used = ("boxes" if cert is not None and (region is None or cert.target >= region.zeta)
            else "region" if region is not None else "none")
    return DampingBound(certified, found, delta, float(bound), omega_min, status, cert, time.perf_counter() - t0,
                        region, used)
