r"""Robust damping of a sampled-data loop over the whole box: its eigenvalues kept inside a union of two disks.

With ``E = {z : |ln z| < ω_min T}`` (modes slower than ω_min, exempt) and ``ζ(z) = −Re ln z / |ln z|``, a
:class:`DampingRegion` ``U = D_out ∪ D_in`` of two open disks centred on the real axis (``D_out`` inside the
unit disk, holding the fast modes; ``D_in`` about z = 1, holding the slow ones, its part outside the unit disk
inside E) gives the damping bound

    ``ζ_U = min{ζ(z) : z ∈ (U ∩ D̄) ∖ E}``,

attained on the arcs of ``∂U`` (ζ is a monotone function of the harmonic ``arg ln z`` in each half-plane, its
minimum over the region on the region's boundary; along ``∂E`` it is monotone, on the real axis it is 1 or is
least at ``D_out``'s left end), and computed on those arcs densely with a local refinement.

**The certificate.** If every eigenvalue of ``A_cl(0)`` lies in ``U`` and no ``A_cl(δ)`` has an eigenvalue on
``∂U`` (upper half: the arc of ``∂D_out`` outside ``D_in`` and the arc of ``∂D_in`` outside ``D_out``; the lower
half by conjugation), the eigenvalues, continuous in δ, stay in ``U`` for every δ of the box: every mode with
``|s| ≥ ω_min`` has ``ζ ≥ ζ_U``. On an arc of the circle ``|z − c| = ρ`` the LFT of :mod:`._circle` is
``M(c + ρw)``, ``|w| = 1``, the discrete system ``((A₀ − cI)/ρ, B/ρ, C)`` at period 1 on ``w = e^{jφ}``:
:func:`mubounds.axis.mu_peak` on the arc's range of φ. ``μ̄ = m`` on both arcs for the box of ``reference``
proves the box ``reference / max(1, m)`` (the scaling argument of :mod:`._circle`).
"""

from __future__ import annotations

import itertools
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


@dataclass(frozen=True)
class DampingRegion:
    """``U = D_out ∪ D_in``: ``outer = (c, ρ)``, ``inner = (c, ρ)``, disks centred on the real axis."""

    outer: tuple
    inner: tuple

    def intersection(self) -> complex:
        """The crossing of the two circles in the upper half plane."""
        (co, ro), (ci, ri) = self.outer, self.inner
        x = (ro ** 2 - ri ** 2 - co ** 2 + ci ** 2) / (2 * (ci - co))
        return complex(x, np.sqrt(max(ro ** 2 - (x - co) ** 2, 0.0)))

    def arcs(self) -> tuple:
        """``((c, ρ, φ_a, φ_b), …)``: the upper-half arcs of ``∂U`` (outer, then inner)."""
        (co, ro), (ci, ri) = self.outer, self.inner
        p = self.intersection()
        return ((co, ro, float(np.angle(p - co)), float(np.pi)), (ci, ri, 0.0, float(np.angle(p - ci))))

    def failure(self, period: float, omega_min: float) -> str:
        """Why the region cannot carry the argument (``""`` when it can): D_out inside the unit disk, the two
        circles crossing (D_out's right end inside D_in, D_in's right end outside D_out), D_in's part outside
        the unit disk inside E."""
        (co, ro), (ci, ri) = (tuple(map(float, self.outer)), tuple(map(float, self.inner)))
        if not (ro > 0 and ri > 0 and abs(co) + ro < 1.0):
            return "D_out must be a disk inside the open unit disk"
        if not (abs(co + ro - ci) < ri and ci + ri > co + ro and co - ro < ci - ri < co + ro):
            return "the circles must cross: D_out's right end inside D_in, D_in's ends on either side of it"
        # D_in outside the unit disk: |ln z| is subharmonic, its max on that part's boundary
        phi = np.linspace(0.0, np.pi, 20001)
        z = ci + ri * np.exp(1j * phi)
        out = z[np.abs(z) >= 1.0]
        lim = omega_min * period
        # (|ln z| ≥ |arg z| there, so the unit-circle points inside D_in are slower than ω_min too)
        if out.size and np.max(np.abs(np.log(out))) >= lim:
            return "D_in reaches outside the unit disk beyond the exempt slow modes"
        return ""

    def zeta(self, period: float, omega_min: float) -> float:
        """``ζ_U`` (module docstring): the least damping on the arcs of ``∂U`` inside the unit disk and outside
        E, on 2·10⁵ points per arc refined by a bounded scalar minimisation about the least."""
        best = np.inf
        lim = omega_min * period
        for c, r, a, b in self.arcs():
            def f(ph, c=c, r=r):
                z = c + r * np.exp(1j * ph)
                if abs(z) >= 1.0 or abs(np.log(z)) < lim:
                    return 2.0                           # outside the region: above any damping
                return float(mode_damping(np.array([z]), period)[0])
            phi = np.linspace(a, b, 200001)
            z = c + r * np.exp(1j * phi)
            ok = (np.abs(z) < 1.0) & (np.abs(np.log(z)) >= lim)
            if not ok.any():
                continue
            vals = np.where(ok, mode_damping(np.where(ok, z, 0.5), period), np.inf)
            k = int(np.argmin(vals))
            lo, hi = phi[max(k - 1, 0)], phi[min(k + 1, phi.size - 1)]
            res = scipy.optimize.minimize_scalar(f, bounds=(lo, hi), method="bounded", options={"xatol": 1e-12})
            best = min(best, float(vals[k]), float(res.fun))
        return float(best) if np.isfinite(best) else 1.0

    def contains(self, lam: np.ndarray, room: float = 0.0) -> bool:
        (co, ro), (ci, ri) = self.outer, self.inner
        return bool(np.all((np.abs(lam - co) < ro - room) | (np.abs(lam - ci) < ri - room)))


def _arc_system(mdl: CircleModel, c: float, r: float) -> control.StateSpace:
    n = len(mdl.a0)
    return control.ss((mdl.a0 - c * np.eye(n)) / r, mdl.b / r, mdl.c, np.zeros((mdl.c.shape[0], mdl.b.shape[1])), 1.0)


def _point_mu(mdl: CircleModel, z: complex) -> float:
    M = mdl.c @ np.linalg.solve(z * np.eye(len(mdl.a0)) - mdl.a0, mdl.b)
    return float(mu_upper(M, [list(b) for b in mdl.blk], rtol=1e-2).value)


def choose_region(loop: SampledLoop, mdl: CircleModel, omega_min: float, *, score_max: float = 0.93) -> DampingRegion | None:
    """A region for :func:`certify_damping_region`: over a grid of circles (D_out from left of the leftmost
    eigenvalue to ``1 − ε``, D_in about z = 1) that hold the nominal eigenvalues, the largest ``ζ_U`` among
    those whose crossing point has a pointwise μ bound ≤ ``score_max`` (else the least such bound); None when
    no circle of the grid qualifies."""
    lam = np.linalg.eigvals(mdl.a0)
    T = loop.period
    xl = max(float(lam.real.min()) - 0.1, -0.99)
    cands = []
    for xr, di, ri in itertools.product((0.975, 0.98, 0.985, 0.99, 0.995), (0.03, 0.035, 0.04, 0.045),
                                        (0.04, 0.045, 0.05, 0.055)):
        reg = DampingRegion(((xl + xr) / 2, (xr - xl) / 2), (1.0 - di, ri))
        if reg.failure(T, omega_min) or not reg.contains(lam, NOMINAL_ROOM):
            continue
        cands.append((reg.zeta(T, omega_min), reg))
    if not cands:
        return None
    cands.sort(key=lambda t: -t[0])
    scored = []
    for z, reg in cands:
        m = _point_mu(mdl, reg.intersection())
        if m <= score_max:
            return reg
        scored.append((m, reg))
    return min(scored, key=lambda t: t[0])[1]


@dataclass(frozen=True)
class RegionCertificate:
    """Every mode with ``|s| ≥ omega_min`` of every ``A_cl(δ)``, ``|δ_k| ≤ bound``, has ``ζ ≥ zeta``: the
    eigenvalues stay in ``region`` (``peaks``: the whole-arc μ certificates of the :class:`CircleModel` of
    ``reference`` on the outer and inner arcs; ``bound = reference / (max(1, μ̄)·(1 + CERTIFY_ROOM))``, 0 when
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
        if self.region is None or len(self.peaks) != 2:
            return "a bound is claimed without a region and its two arc certificates"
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


def certify_damping_region(loop: SampledLoop, reference: float, omega_min: float, *,
                           region: DampingRegion | None = None, rank_tol: float = RANK_TOL, eps: float = 0.02,
                           time_limit: float | None = None, upper_options: dict | None = None) -> RegionCertificate:
    r"""Certify ``ζ ≥ ζ_U`` for every mode with ``|s| ≥ omega_min`` of every ``A_cl(δ)``, ``|δ_k| ≤
    reference / max(1, μ̄)`` (module docstring); ``region`` default :func:`choose_region`. ``eps`` and
    ``upper_options`` (default ``rtol = 1e-3``) as in :func:`~._circle.certify_circle`; ``time_limit`` per arc."""
    if not (np.isfinite(omega_min) and omega_min > 0):
        raise MuInputError(f"omega_min must be a finite number > 0, got {omega_min!r}")
    t0 = time.perf_counter()
    mdl = circle_model(loop, reference, rank_tol=rank_tol)
    none = lambda why: RegionCertificate(float(reference), 0.0, float(omega_min), -np.inf, region, (),  # noqa: E731
                                         rank_tol, f"not certified: {why}", time.perf_counter() - t0)
    region = choose_region(loop, mdl, omega_min) if region is None else region
    if region is None:
        return none("no region of the grid holds the nominal eigenvalues")
    why = region.failure(loop.period, omega_min)
    if why or not region.contains(np.linalg.eigvals(mdl.a0)):
        return none(why or "the region does not hold the nominal eigenvalues")
    opts = {"rtol": 1e-3, **(upper_options or {})}
    peaks = []
    for c, r, a, b in region.arcs():
        try:
            pk = mu_peak(_arc_system(mdl, c, r), [list(x) for x in mdl.blk], (a, b), eps=eps, lower=False,
                         time_limit=time_limit, check_stability=False, upper_options=opts)
        except (UnstableSystemError, MuInputError) as exc:    # an eigenvalue on the arc, or the map refused
            return none(str(exc))
        if not (pk.complete and np.isfinite(pk.upper)):
            return none(pk.status)
        peaks.append(pk)
    worst = max(pk.upper for pk in peaks)
    bound = float(reference) / (max(1.0, worst) * (1 + CERTIFY_ROOM))
    zeta = region.zeta(loop.period, omega_min)
    status = f"μ̄ = {peaks[0].upper:.4g} / {peaks[1].upper:.4g} on the outer / inner arc"
    log.info("damping region on |δ| ≤ %.4g: %s → ζ ≥ %.4g for every |δ| ≤ %.4g (%.1f s)", reference, status, zeta,
             bound, time.perf_counter() - t0)
    return RegionCertificate(float(reference), bound, float(omega_min), zeta, region, tuple(peaks), rank_tol, status,
                             time.perf_counter() - t0)
