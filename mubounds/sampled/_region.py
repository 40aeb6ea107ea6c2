r"""Robust damping of a sampled-data loop over the whole box: its eigenvalues kept inside a union of disks.

With ``E = {z : |ln z| < ω_min T}`` (modes slower than ω_min, exempt) and ``ζ(z) = −Re ln z / |ln z|``, a
:class:`DampingRegion` ``U = ∪_i D(c_i, ρ_i)`` of open disks centred on the real axis gives the damping bound

    ``ζ_U = min{ζ(z) : z ∈ ∂U ∖ E}``  (``ζ`` evaluated honestly everywhere: negative outside the unit disk),

a lower bound of ζ on ``U ∖ E``: in the upper half-plane ``ζ = −cos(Arg ln z)`` is a monotone function of the
harmonic ``Arg ln z``, so its least value over ``U⁺ ∖ E`` is on that set's boundary: on ``∂U ∖ E``, on ``∂E``
(where ζ is monotone along the circle ``|ln z| = ω_min T``, least at an end, which lies on ``∂U``) or on the
real axis (ζ = 1 on (0, 1); on the negative axis ζ falls with ``|z|``, least at U's left end; beyond 1 outside
E ζ = −1, at U's right end). ``ζ_U`` is computed on the arcs densely with a local refinement.

**The boundary.** The part of circle ``i`` inside another open disk ``j`` is one interval of angles touching 0
or π (both centres are real), so each circle keeps at most one upper-half arc ``[φ_a, φ_b]`` outside all the
others, and ``∂U`` lies in the union of those closed arcs and their conjugates.

**The certificate.** If every eigenvalue of ``A_cl(0)`` lies in ``U`` and no ``A_cl(δ)`` has an eigenvalue on
an arc (the lower half by conjugation: ``A_cl`` is real), the eigenvalues, continuous in δ, stay in ``U`` for
every δ of the box: every mode with ``|s| ≥ ω_min`` has ``ζ ≥ ζ_U``. On an arc of the circle ``|z − c| = ρ``
the LFT of :mod:`._circle` is ``M(c + ρw)``, ``|w| = 1``, the discrete system ``((A₀ − cI)/ρ, B/ρ, C)`` at
period 1 on ``w = e^{jφ}``: :func:`mubounds.axis.mu_peak` on the arc's range of φ. ``μ̄ = m`` on every arc for
the box of ``reference`` proves the box ``reference / max(1, m)`` (the scaling argument of :mod:`._circle`).

**The region** (:func:`choose_region`): for a target ``ζ_t``, disks inside ``S(ζ_t) ∪ E``, ``S(ζ_t)`` the
points of damping ≥ ``ζ_t`` (bounded by the log spiral ``z = e^{ωT(−ζ_t + j√(1−ζ_t²))}``): each disk's radius
is its centre's distance to that boundary less a margin; one disk reaching furthest left (to the spiral's
crossing of the negative axis), a geometric sequence of centres towards z = 1, one about z = 1. ``ζ_t`` is the
largest for which a pointwise μ bound at sample points of the arcs stays below a score.
"""

from __future__ import annotations

import logging
import time
from dataclasses import dataclass, field

import control
import numpy as np
import scipy.optimize

from ..axis import mu_peak
from ..errors import MuInputError, UnstableSystemError
from ..upper import mu_upper
from ._circle import CERTIFY_ROOM, RANK_TOL, CircleModel, circle_model
from ._loop import SampledLoop
from ._search import mode_damping

__all__ = ["DampingRegion", "RegionCertificate", "choose_region", "certify_damping_region"]

log = logging.getLogger(__name__)

#: nominal eigenvalues must lie this far inside U (relative to 1)
NOMINAL_ROOM = 1e-3
#: each disk's radius is this fraction of its centre's distance to the boundary of ``S(ζ_t) ∪ E``
DISK_MARGIN = 0.999
#: points per arc for ranking candidate regions by ζ_U (the certificate's ζ_U uses the full 2·10⁵)
RANK_POINTS = 2001
#: radians added at each end of an arc (see :meth:`DampingRegion.arcs`)
ARC_PAD = 1e-7
#: the pointwise μ bound a region's sample points must stay below (room for the covering's carving)
SCORE_MAX = 0.9


@dataclass(frozen=True)
class DampingRegion:
    """``U = ∪_i D(c_i, ρ_i)``: ``disks = ((c, ρ), …)``, open disks centred on the real axis."""

    disks: tuple

    def arcs(self) -> tuple:
        """``((c, ρ, φ_a, φ_b), …)``: per circle, its upper-half arc outside every other open disk (circles
        wholly covered have none), each end widened by ``ARC_PAD`` within [0, π]."""
        out = []
        for i, (ci, ri) in enumerate(self.disks):
            lo, hi, covered = 0.0, float(np.pi), False
            for j, (cj, rj) in enumerate(self.disks):
                if j == i:
                    continue
                d = ci - cj
                if d == 0.0:
                    covered |= rj > ri
                    continue
                # |c_i + ρ_i e^{jφ} − c_j|² < ρ_j²  ⟺  cos φ < τ (d > 0) or cos φ > τ (d < 0)
                ang = float(np.arccos(np.clip((rj ** 2 - ri ** 2 - d ** 2) / (2 * ri * d), -1.0, 1.0)))
                if d > 0:
                    hi = min(hi, ang)
                else:
                    lo = max(lo, ang)
            if not covered and lo < hi:
                # widened by ARC_PAD: arccos loses ~1e-8 near ±1 (tangent circles); extra points only add tests
                out.append((float(ci), float(ri), max(0.0, lo - ARC_PAD), min(float(np.pi), hi + ARC_PAD)))
        return tuple(out)

    def failure(self, period: float, omega_min: float) -> str:
        """Why the region cannot carry the argument (``""`` when it can): finite real centres, radii > 0."""
        try:
            d = np.asarray(self.disks, float)
        except (TypeError, ValueError):
            return "disks must be pairs (c, ρ) of real numbers"
        if d.ndim != 2 or d.shape[1] != 2 or d.shape[0] == 0:
            return "disks must be a non-empty sequence of pairs (c, ρ)"
        if not (np.all(np.isfinite(d)) and np.all(d[:, 1] > 0)):
            return "every disk needs a finite centre and a radius > 0"
        return ""

    def zeta(self, period: float, omega_min: float, points: int = 200001) -> float:
        """``ζ_U`` (module docstring): the least damping on the arcs of ``∂U`` outside E, on ``points`` points
        per arc refined by a bounded scalar minimisation about the least."""
        best = np.inf
        lim = omega_min * period

        def f(ph, c, r):
            z = c + r * np.exp(1j * ph)
            return 2.0 if abs(np.log(z)) < lim else float(mode_damping(np.array([z]), period)[0])

        for c, r, a, b in self.arcs():
            phi = np.linspace(a, b, points)
            z = c + r * np.exp(1j * phi)
            with np.errstate(divide="ignore"):
                ok = np.abs(np.log(z)) >= lim
            if not ok.any():
                continue
            vals = np.where(ok, mode_damping(np.where(ok, z, 0.5), period), np.inf)
            k = int(np.argmin(vals))
            lo, hi = phi[max(k - 1, 0)], phi[min(k + 1, phi.size - 1)]
            res = scipy.optimize.minimize_scalar(f, bounds=(lo, hi), args=(c, r), method="bounded",
                                                 options={"xatol": 1e-12})
            best = min(best, float(vals[k]), float(res.fun))
        return float(best) if np.isfinite(best) else 1.0

    def contains(self, lam: np.ndarray, room: float = 0.0) -> bool:
        lam = np.asarray(lam)[..., None]
        c, r = np.asarray(self.disks, float).T
        return bool(np.all(np.any(np.abs(lam - c) < r - room, axis=-1)))


def _arc_system(mdl: CircleModel, c: float, r: float) -> control.StateSpace:
    n = len(mdl.a0)
    return control.ss((mdl.a0 - c * np.eye(n)) / r, mdl.b / r, mdl.c, np.zeros((mdl.c.shape[0], mdl.b.shape[1])), 1.0)


def _point_mu(mdl: CircleModel, z: complex) -> float:
    M = mdl.c @ np.linalg.solve(z * np.eye(len(mdl.a0)) - mdl.a0, mdl.b)
    return float(mu_upper(M, [list(b) for b in mdl.blk], rtol=1e-2).value)


def _boundary_points(zeta_t: float, period: float, omega_min: float, n: int = 4000) -> np.ndarray:
    """Points of the boundary of ``S(ζ_t) ∪ E`` in the closed upper half-plane: the spiral of damping ``ζ_t``
    from ``|s| = ω_min`` to the negative real axis, and the arc of ``∂E`` where ``ζ < ζ_t``."""
    c = np.sqrt(1.0 - zeta_t ** 2)
    w_pi = np.pi / (period * c)
    spiral = (np.exp(period * np.geomspace(omega_min, w_pi, n) * (-zeta_t + 1j * c))
              if omega_min < w_pi else np.zeros(0, complex))
    edge = np.exp(period * omega_min * np.exp(1j * np.linspace(0.0, np.arccos(-zeta_t), n // 10)))
    return np.concatenate([spiral, edge])


def region_for(zeta_t: float, period: float, omega_min: float, lam: np.ndarray, *, ratio: float = 0.4,
               room: float = NOMINAL_ROOM) -> DampingRegion | None:
    """Disks inside ``S(ζ_t) ∪ E`` (module docstring) holding the eigenvalues ``lam``: the largest of those
    reaching furthest left, centres ``1 − ratio^k (1 − c₁)`` towards z = 1, one about z = 1, and for an
    eigenvalue still outside, the disk holding it deepest; None when some eigenvalue fits in no disk."""
    bnd = _boundary_points(zeta_t, period, omega_min)
    left = -float(np.exp(-zeta_t * np.pi / np.sqrt(1.0 - zeta_t ** 2)))
    grid = np.linspace(left, 1.0, 1001)[1:]

    def radius(c):
        return DISK_MARGIN * np.abs(bnd[None, :] - np.atleast_1d(c)[:, None]).min(axis=1)

    rad = radius(grid)
    reach = grid - rad / DISK_MARGIN                    # the left end of the disk touching the boundary
    first = int(np.argmax(np.where(reach <= reach.min() + 1e-3 * abs(left), rad, -np.inf)))
    disks = [(float(grid[first]), float(rad[first]))]
    r_one = float(radius(1.0)[0])
    c = grid[first]
    while True:
        c = 1.0 - ratio * (1.0 - c)
        if 1.0 - c <= r_one:
            break
        disks.append((float(c), float(radius(c)[0])))
    disks.append((1.0, r_one))
    up = np.asarray(lam)[np.asarray(lam).imag >= 0]
    for z in up:
        if DampingRegion(tuple(disks)).contains(np.array([z]), room):
            continue
        depth = rad - np.abs(z - grid)
        k = int(np.argmax(depth))
        if depth[k] <= room:
            return None
        disks.append((float(grid[k]), float(rad[k])))
    return DampingRegion(tuple(sorted(disks)))


def _score(mdl: CircleModel, region: DampingRegion, lam: np.ndarray, score_max: float, interior: int = 3) -> float:
    """The largest pointwise μ bound at sample points of the arcs: their ends, their points nearest an
    eigenvalue of ``lam`` and ``interior`` points between (nearest the eigenvalues first), stopping at the first
    above ``score_max``."""
    pts = []
    for c, r, a, b in region.arcs():
        phi = np.linspace(a, b, 401)
        z = c + r * np.exp(1j * phi)
        d = np.abs(z[:, None] - lam[None, :]).min(axis=1)
        picks = {0, phi.size - 1, int(np.argmin(d))} | set(np.linspace(0, phi.size - 1, interior + 2).astype(int))
        pts += [(float(d[k]), z[k]) for k in picks]
    worst = 0.0
    for _, z in sorted(pts, key=lambda t: t[0]):
        worst = max(worst, _point_mu(mdl, z))
        if worst > score_max:
            break
    return worst


#: the targets tried, as fractions of the least damping found (or nominal), best first
TARGET_FRACTIONS = (0.99, 0.97, 0.95, 0.94, 0.93, 0.92, 0.915, 0.91, 0.905, 0.9, 0.85, 0.75, 0.6, 0.45, 0.3, 0.15,
                    0.1, 0.05, 0.02)


def _two_disk_regions(lam: np.ndarray) -> list:
    """The fallback family: one disk from left of the leftmost eigenvalue to ``x_r < 1`` and one about z = 1
    (a grid of both), those holding ``lam``: for loops whose eigenvalues move so far that the spiral family's
    corners near z = 1 are too close to them."""
    xl = max(float(lam.real.min()) - 0.1, -0.99)
    cands = []
    for xr in (0.975, 0.98, 0.985, 0.99, 0.995):
        for di in (0.03, 0.035, 0.04, 0.045):
            for ri in (0.04, 0.045, 0.05, 0.055):
                reg = DampingRegion((((xl + xr) / 2, (xr - xl) / 2), (1.0 - di, ri)))
                if len(reg.arcs()) == 2 and reg.contains(lam, NOMINAL_ROOM):
                    cands.append(reg)
    return cands


def choose_region(loop: SampledLoop, mdl: CircleModel, omega_min: float, *, zeta_max: float | None = None,
                  score_max: float = SCORE_MAX, below: float = np.inf) -> DampingRegion | None:
    """A region for :func:`certify_damping_region`: of the candidates — :func:`region_for` at the targets
    ``TARGET_FRACTIONS × zeta_max`` (default: the nominal least damping above ω_min) and the two-disk family
    (:func:`_two_disk_regions`) — with ``ζ_U < below``, the one of largest ``ζ_U`` whose sample points
    (:func:`_score`) have pointwise μ bounds ≤ ``score_max``; else the one of least score below 1; None when
    none."""
    lam = np.linalg.eigvals(mdl.a0)
    T = loop.period
    if zeta_max is None:
        zeta_max = float(np.min(mode_damping(lam, T, omega_min), initial=1.0))
    zeta_max = min(float(zeta_max), 0.99)
    cands = [region_for(f * zeta_max, T, omega_min, lam) for f in TARGET_FRACTIONS if f * zeta_max > 0]
    cands = [reg for reg in cands if reg is not None] + _two_disk_regions(lam)
    ranked = sorted(((reg.zeta(T, omega_min, RANK_POINTS), i, reg) for i, reg in enumerate(cands)),
                    key=lambda t: (-t[0], t[1]))
    least = (1.0, None)
    for zu, _, reg in ranked:
        if zu >= below:
            continue
        score = _score(mdl, reg, lam, score_max)
        log.debug("damping region with ζ_U = %.4g: %d disks, score %.3g", zu, len(reg.disks), score)
        if score <= score_max:
            return reg
        least = min(least, (score, reg), key=lambda t: t[0])
    return least[1]


@dataclass(frozen=True)
class RegionCertificate:
    """Every mode with ``|s| ≥ omega_min`` of every ``A_cl(δ)``, ``|δ_k| ≤ bound``, has ``ζ ≥ zeta``: the
    eigenvalues stay in ``region`` (``peaks``: the whole-arc μ certificates of the :class:`CircleModel` of
    ``reference``, one per arc of :meth:`DampingRegion.arcs`; ``bound = reference / (max(1, μ̄)·(1 + CERTIFY_ROOM))``, 0 when
    a covering did not complete or the region does not hold the nominal eigenvalues)."""

    reference: float
    bound: float
    omega_min: float
    zeta: float
    region: DampingRegion | None
    peaks: tuple = field(repr=False)
    rank_tol: float = RANK_TOL
    status: str = ""
    elapsed: float = 0.0

    def failure(self, loop: SampledLoop) -> str:
        """Why the certificate is false (``""`` when it verifies): the region's geometry and ``ζ_U``
        recomputed, the nominal eigenvalues inside U, each arc's peak certificate re-checked against the
        rebuilt model's arc system and range, and the bound derived from the peaks."""
        if self.bound == 0.0:
            return ""
        if self.region is None or len(self.peaks) != len(self.region.arcs()):
            return "a bound is claimed without a region and one certificate per arc"
        T = loop.period
        why = self.region.failure(T, self.omega_min)
        if why:
            return f"region: {why}"
        if self.zeta > self.region.zeta(T, self.omega_min) + 1e-12:
            return f"zeta {self.zeta!r} exceeds the region's least damping"
        mdl = circle_model(loop, self.reference, rank_tol=self.rank_tol)
        if not self.region.contains(np.linalg.eigvals(mdl.a0)):
            return "a nominal eigenvalue lies outside the region"
        worst = 0.0
        for (c, r, a, b), pk in zip(self.region.arcs(), self.peaks):
            why = pk.failure(sys=_arc_system(mdl, c, r), blk=[list(x) for x in mdl.blk])
            if why:
                return f"arc certificate: {why}"
            lo, hi = pk.omega_range
            if not (pk.complete and np.isfinite(pk.upper) and lo <= a * (1 + 1e-12) + 1e-15 and hi >= b * (1 - 1e-12)):
                return "an arc certificate does not cover its arc"
            worst = max(worst, pk.upper)
        if self.bound > self.reference / (max(1.0, worst) * (1 + CERTIFY_ROOM)) * (1 + 1e-15):
            return f"bound {self.bound!r} exceeds reference/max(1, μ̄)"
        return ""

    def verify(self, loop: SampledLoop) -> bool:
        return not self.failure(loop)


class _NotCovered(Exception):
    """An arc's covering did not complete."""


def certify_damping_region(loop: SampledLoop, reference: float, omega_min: float, *,
                           region: DampingRegion | None = None, zeta_max: float | None = None,
                           rank_tol: float = RANK_TOL, eps: float = 0.05, time_limit: float | None = None,
                           upper_options: dict | None = None, attempts: int = 3) -> RegionCertificate:
    r"""Certify ``ζ ≥ ζ_U`` for every mode with ``|s| ≥ omega_min`` of every ``A_cl(δ)``, ``|δ_k| ≤
    reference / max(1, μ̄)`` (module docstring); ``region`` default :func:`choose_region` (``zeta_max``: the
    least damping found, which caps its target). Each arc is covered with ``eps`` and ``upper_options``
    (default ``rtol = 1e-2``) as in :func:`~._circle.certify_circle`, and once more with eps 0.02 and rtol
    1e-3 where that left μ̄ > 1; a chosen region whose arcs still do not prove the box gives way to the next
    target (``attempts`` regions in all); ``time_limit`` per arc."""
    if not (np.isfinite(omega_min) and omega_min > 0):
        raise MuInputError(f"omega_min must be a finite number > 0, got {omega_min!r}")
    t0 = time.perf_counter()
    mdl = circle_model(loop, reference, rank_tol=rank_tol)
    blk = [list(x) for x in mdl.blk]

    def none(why, reg=None):
        return RegionCertificate(float(reference), 0.0, float(omega_min), -np.inf, reg, (), rank_tol,
                                 f"not certified: {why}", time.perf_counter() - t0)

    def cover(reg, last):
        """The arcs' certificates; short of the last region, stopping at the first with μ̄ > 1."""
        peaks = []
        for c, r, a, b in reg.arcs():
            sys = _arc_system(mdl, c, r)
            for e, rtol in ((eps, 1e-2), (min(eps, 0.02), 1e-3)):      # finer only where μ̄ > 1
                pk = mu_peak(sys, blk, (a, b), eps=e, lower=False, time_limit=time_limit, check_stability=False,
                             upper_options={"rtol": rtol, **(upper_options or {})})
                if not (pk.complete and pk.upper > 1.0):
                    break
            if not (pk.complete and np.isfinite(pk.upper)):
                raise _NotCovered(pk.status)
            peaks.append(pk)
            if pk.upper > 1.0 and not last:
                break
        return peaks

    fixed = region is not None
    tries = 1 if fixed else attempts
    reg, below = None, np.inf
    for attempt in range(tries):
        prev = reg
        reg = region if fixed else choose_region(loop, mdl, omega_min, zeta_max=zeta_max, below=below)
        last = attempt == tries - 1
        if reg is None and prev is not None:
            reg, last = prev, True                   # nothing below it: the previous region, all its arcs
        if reg is None:
            return none("no region holds the nominal eigenvalues")
        bad = reg.failure(loop.period, omega_min)
        if bad or not reg.contains(np.linalg.eigvals(mdl.a0)):
            return none(bad or "the region does not hold the nominal eigenvalues", reg)
        zeta = reg.zeta(loop.period, omega_min)
        try:
            peaks = cover(reg, last)
        except (_NotCovered, UnstableSystemError, MuInputError) as exc:   # an eigenvalue on an arc, or the map refused
            return none(str(exc), reg)
        worst = max(pk.upper for pk in peaks)
        if worst <= 1.0 or last:
            break
        log.info("damping region at ζ_U = %.4g: μ̄ = %.4g on an arc; the next target", zeta, worst)
        below = zeta
    bound = float(reference) / (max(1.0, worst) * (1 + CERTIFY_ROOM))
    status = f"μ̄ ≤ {worst:.4g} on the {len(peaks)} arcs of {len(reg.disks)} disks"
    log.info("damping region on |δ| ≤ %.4g: %s → ζ ≥ %.4g for every |δ| ≤ %.4g (%.1f s)", reference, status, zeta,
             bound, time.perf_counter() - t0)
    return RegionCertificate(float(reference), bound, float(omega_min), zeta, reg, tuple(peaks), rank_tol, status,
                             time.perf_counter() - t0)
