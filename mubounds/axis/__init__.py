r"""Whole-axis certificates: a μ upper bound valid for every frequency of ``[ω_lo, ω_hi]`` (default
``[0, ∞]``), not only at grid points.

:func:`mu_peak` covers the range with intervals on each of which one constant set of D,G scalings certifies
``μ(M(jω)) ≤ level`` (:mod:`._kyp`: the ends are where ``Φ(jω)`` becomes singular, found by a Hamiltonian
eigenproblem; :mod:`._cover`: the covering loop, every interval validated pointwise). The certified bound is
the largest level; the lower bound comes from power iteration at the carving centres with the highest
pointwise bounds, with its destabilising Δ.

:meth:`PeakCertificate.verify` re-runs that argument on every interval (the crossing test, with ``Φ ≺ 0`` at
the interval's centre), checks that the intervals cover the range without a gap and that ``upper`` is their
largest level, and re-checks the lower bound's witness on ``M`` recomputed from the stored system. An
incomplete covering (interval cap, time limit) reports ``upper = inf``: its level holds on the covered
intervals only (``covered_upper``).

The argument needs ``M`` continuous on the range: a pole on the imaginary axis (unit circle) there, or within
its rounding of it (:func:`mubounds.frequency.boundary_poles`), makes ``|M|`` unbounded, so :func:`mu_peak`
refuses it whatever ``check_stability`` says and :meth:`PeakCertificate.verify` rejects a certificate of it.
Gains far from one (``|M| ~ 10^{±160}``) are covered on ``M/2^e`` realised exactly (:mod:`._scale`), the
levels and scalings mapped back: ``mu_peak(α·sys)`` is ``|α|·mu_peak(sys)`` across the double range.

A discrete-time system (period ``T``) is certified on the unit circle, ``M(e^{jωT})`` for ``ω ∈ [0, π/T]``:
the covering runs on its bilinear map ``M_c(jν) = M(e^{jωT})``, ``ν = tan(ωT/2)``
(:func:`mubounds.frequency.bilinear_data`), a monotone bijection of ``[0, π/T]`` onto ``[0, ∞]``, so an
interval of ν certified for ``M_c`` is one of ω for ``M``; the result is reported in ω.
"""

from __future__ import annotations

import logging
import time
from dataclasses import dataclass, field, replace

import numpy as np

from ..errors import MuInputError
from ..errors import UnstableSystemError
from ..frequency import (bilinear_data, boundary_poles, check_stable, nu_to_omega, omega_to_nu, response_of,
                         system_data)
from ..lower import mu_lower
from ..peak_search import bounded_max
from ..upper import mu_upper
from ..results import LowerBound
from ..structure import BlockStructure, as_structure
from ..validation import check_frequencies, check_positive_float, check_positive_int
from ..certificate import lmi_max_eig, scalings_commute
from ._cover import CHECK_POINTS, Interval, _sample, cover, holds, interval_holds, response, timed
from ._kyp import crossings, whitened_q
from ._lipschitz import lipschitz_check
from ._scale import exponents, scaled_data, times_pow2, to_given, to_scaled

log = logging.getLogger(__name__)

__all__ = ["mu_peak", "PeakCertificate", "Interval"]

# Points of the initial grid per decade (they set the first carving level and its scalings).
GRID_PER_DECADE = 6
# Centres whose pointwise bound is searched from below for the lower bound.
LOWER_CENTRES = 6
# Local maxima of the grid refined before covering, and the evaluations each.
REFINED_PEAKS, REFINE_EVALS = 3, 12
# Seconds per centre of the lower-bound search (mu_lower's own default), cut to what time_limit leaves.
LOWER_TIME = 2.0
# Largest relative disagreement ‖M_c(jν) − M(e^{jωT})‖ / max(1, ‖M‖) of the bilinear map at the grid: an error
# δ in M moves Φ by ~2δβ², which must stay below the pointwise re-check's tolerance (CHECK_TOL = 1e-7).
BILINEAR_AGREEMENT = 1e-8
# verify(): relative distance from an interval's end within which a recomputed crossing is that end (the
# covering puts the ends on the crossings; discrete time moves them through ω = 2·arctan(ν)/T), and the
# tolerance of the lower bound's witness (its block norm against 1/lower, the eigenvalue 1 of MΔ).
END_TOL = 1e-9
WITNESS_TOL = 1e-6


@dataclass(frozen=True)
class PeakCertificate:
    r"""``μ(M(jω)) ≤ upper`` for every ω in ``omega_range``, with the lower bound
    ``lower ≤ μ(M(jω_lower))`` and its witness ``delta`` (``I − M(jω_lower)Δ`` singular, ``σ̄(Δ) = 1/lower``).
    ``intervals`` (k×3: ``ω_lo, ω_hi, level``, sorted) cover the range; ``scalings[i]`` certifies row i.
    ``uncovered`` lists what is left when the interval cap or the time limit was hit (``complete`` False:
    ``upper`` is then ``inf`` — no bound on the range — and ``covered_upper``, the largest level, holds on the
    covered intervals only; ``status`` says so). ``covered_upper == upper`` for a complete certificate.

    ``dt > 0``: a discrete-time system of period T; ``M(jω)`` above reads ``M(e^{jωT})``, ω ∈ [0, π/T]
    (every frequency is physical ω), ``_system`` holds the bilinear-mapped continuous realisation (the
    covering's and :meth:`verify`'s exact test run on it at ``ν = tan(ωT/2)``) and ``_discrete`` the discrete
    one (:meth:`verify` also checks the scalings on ``M(e^{jωT})`` evaluated directly)."""

    upper: float
    lower: float
    omega: float
    delta: np.ndarray = field(repr=False)
    intervals: np.ndarray = field(repr=False)
    scalings: tuple = field(repr=False)
    complete: bool
    status: str
    omega_range: tuple
    uncovered: tuple = ()
    point_evaluations: int = 0
    elapsed: float = 0.0
    lower_point: LowerBound | None = field(default=None, repr=False)
    _system: tuple = field(default=(), repr=False)
    structure: BlockStructure | None = field(default=None, repr=False)
    centres: tuple = field(default=(), repr=False)  # where each interval's scalings were computed
    dt: float = 0.0
    _discrete: tuple = field(default=(), repr=False)
    covered_upper: float = float("inf")  # the largest level: a bound on the covered intervals only

    def _nu(self, omega) -> np.ndarray:
        """Frequencies of ``_system`` for physical ``omega``: ν = tan(ωT/2) (discrete), ω itself otherwise."""
        w = np.asarray(omega, float)
        return omega_to_nu(w, self.dt) if self.dt else w

    @property
    def peak_omega(self) -> float:
        """Centre of the interval with the highest level (where the certified bound is set)."""
        return float(self.centres[int(np.argmax(self.intervals[:, 2]))])

    def verify(self, points: int = 2 * CHECK_POINTS, *, sys=None, blk=None) -> bool:
        """Re-run the argument that built the certificate (:meth:`failure` lists what is checked); ``True``
        when every claim holds. ``sys`` / ``blk``: also check that the stored system and structure are these
        (without them the certificate is checked against the system it stores)."""
        return not self.failure(points, sys=sys, blk=blk)

    def failure(self, points: int = 2 * CHECK_POINTS, *, sys=None, blk=None) -> str:
        r"""Why the certificate is false (``""`` when it verifies). Checked, against the stored system:

        * the data: the structure and shapes, the bilinear map of the stored discrete system (``dt > 0``);
          with ``sys`` / ``blk``, that they are the stored system and structure;
        * every interval: scalings with the structure (``P ≻ 0``, block diagonal, ``G`` on real blocks only),
          ``Φ(jω) ≺ 0`` at its centre (inside it), **no crossing** of ``det Φ`` strictly inside it (the
          Hamiltonian test of :mod:`._kyp`, as in the covering: with the strict sign at the centre this is
          ``Φ ⪯ 0`` on the whole interval), and ``Φ ⪯ 0`` at its ends and ``points`` interior points
          (discrete time: also on ``M(e^{jωT})`` evaluated directly);
        * the covering: intervals sorted, inside ``omega_range``; when ``complete``, contiguous from ω_lo to
          ω_hi with no gap, nothing ``uncovered``, ``upper`` = the largest level; when not, ``upper = inf``
          (no bound on the range) and ``covered_upper`` the largest level;
        * the lower bound: ``0 ≤ lower ≤ upper`` (and ≤ the level of any interval containing ``omega``);
          for ``lower > 0`` the witness Δ at ``omega`` is structured, ``max σ̄(Δ_i) = 1/lower`` and
          ``M(jω)Δ`` (``M(e^{jωT})Δ``, evaluated directly) has the eigenvalue 1 (``I − MΔ`` singular; a
          test invariant under the D-scalings that leave μ unchanged)."""
        try:
            return self._failure(int(points), sys, blk)
        except (np.linalg.LinAlgError, ValueError, TypeError, IndexError, MuInputError) as e:
            return f"malformed certificate: {e}"

    def _scaled(self):
        """``(A, B̂, Ĉ, D̂, discrete, e)``: the stored system realising ``M̂ = M/2^e`` exactly (:mod:`._scale`, the
        exponents recomputed from the stored data, as the covering chose them), and the discrete one
        (``()`` in continuous time) with the same exponents."""
        A, B, C, D = (np.asarray(x) for x in self._system)
        k, e = exponents(B, C, D)
        disc = ()
        if self.dt:
            Ad, Bd, Cd, Dd = (np.asarray(x, float) for x in self._discrete)
            disc = (Ad, *scaled_data(Bd, Cd, Dd, k, e))
        return (A, *scaled_data(B, C, D, k, e), disc, e)

    def _failure(self, points: int, sys, blk) -> str:
        s = self.structure
        if not isinstance(s, BlockStructure):
            return "no block structure"
        if blk is not None and as_structure(blk) != s:
            return "the structure is not the one given"
        if len(self._system) != 4:
            return "no system"
        A, B, C, D = (np.asarray(x) for x in self._system)
        n = A.shape[0]
        if (A.shape != (n, n) or B.shape != (n, s.m) or C.shape != (s.p, n) or D.shape != (s.p, s.m)
                or not all(np.all(np.isfinite(x)) for x in (A, B, C, D))):
            return "the stored system does not fit the structure"
        dt = float(self.dt)
        if not (np.isfinite(dt) and dt >= 0):
            return f"invalid sampling period {self.dt!r}"
        if dt:
            if len(self._discrete) != 4:
                return "a discrete certificate without its discrete system"
            mapped = bilinear_data(*(np.asarray(x, float) for x in self._discrete))
            for x, y in zip(mapped, (A, B, C, D)):
                # relative to the matrix's own size (an absolute floor would pass any map of tiny data)
                if x.shape != y.shape or not np.allclose(x, y, rtol=1e-12, atol=1e-12 * np.abs(x).max(initial=0.0)):
                    return "the mapped system is not the bilinear map of the discrete one"
        elif self._discrete:
            return "a continuous certificate with a discrete system"
        if sys is not None:
            Au, Bu, Cu, Du, Tu = system_data(sys)
            mine = self._discrete if dt else (A, B, C, D)
            if Tu != dt or any(np.shape(x) != np.shape(y) or not np.array_equal(np.asarray(x, float), y)
                               for x, y in zip(mine, (Au, Bu, Cu, Du))):
                return "the stored system is not the one given"

        # the range, its poles and the intervals' table
        w_lo, w_hi = (float(x) for x in self.omega_range)
        if not (0.0 <= w_lo < w_hi) or (dt and w_hi > np.pi / dt * (1 + 1e-12)):
            return f"invalid omega_range {self.omega_range!r}"
        why = _boundary_pole_failure(np.asarray(self._discrete[0], float) if dt else A, dt, (w_lo, w_hi))
        if why:
            return why
        iv = np.asarray(self.intervals, float)
        if iv.ndim != 2 or iv.shape[1] != 3 or len(iv) != len(self.scalings) or len(iv) != len(self.centres):
            return "intervals, scalings and centres do not match"
        if np.any(np.isnan(iv)) or not np.all(np.isfinite(iv[:, 2])) or np.any(iv[:, 2] < 0):
            return "an interval with an invalid level"
        if np.any(iv[:, 2] == 0) and not _identically_zero(A, B, C, D):
            return "a level-0 interval, but M is not identically zero"
        if np.any(iv[:, 0] > iv[:, 1]) or np.any(iv[:, 0] < w_lo) or np.any(iv[:, 1] > w_hi):
            return "an interval outside omega_range (or with its ends reversed)"
        if np.any(np.diff(iv[:, 0]) < 0):
            return "the intervals are not sorted"
        covered = float(iv[:, 2].max()) if len(iv) else np.inf
        if not self.covered_upper == covered:
            return f"covered_upper {self.covered_upper!r} is not the largest level {covered!r}"

        # the bound's claim and the covering
        if self.complete:
            if self.uncovered:
                return "complete, with uncovered pieces"
            if not len(iv) or not self.upper == covered:
                return f"upper {self.upper!r} is not the largest level {covered!r}"
            if iv[0, 0] != w_lo:
                return "the intervals do not start at ω_lo"
            reach = w_lo
            for a, b, _ in iv:
                if a > reach:
                    return f"a gap ({reach:.6g}, {a:.6g}) in the covering"
                reach = max(reach, b)
            if reach != w_hi:
                return "the intervals do not reach ω_hi"
        else:
            if not self.upper == np.inf:
                return "an incomplete certificate claims a finite upper bound on the whole range"
            if not self.uncovered:
                return "incomplete, with nothing uncovered"

        # every interval: the crossing test of the covering, re-run on the rescaled data
        data = self._scaled()
        for (lo, hi, lev), sc, wc in zip(iv, self.scalings, self.centres):
            if lev == 0:
                continue   # M ≡ 0 (checked above): μ = 0 at every frequency, no scalings needed
            why = self._interval_failure(float(lo), float(hi), float(lev), sc, float(wc), points, data)
            if why:
                return f"interval [{lo:.6g}, {hi:.6g}] at level {lev:.6g}: {why}"

        return self._lower_failure(iv, data)

    def _interval_failure(self, lo: float, hi: float, lev: float, sc, wc: float, points: int, data) -> str:
        A, B, C, D, disc, e = data
        # the level and scalings of M̂ = M/2^e (exact): the test on them is the test on M
        sc, lev = to_scaled(sc, e), float(times_pow2(lev, -e))
        ok, why = scalings_commute(self.structure, sc)
        if not ok:
            return why
        if not lo <= wc <= hi:
            return "the centre is outside the interval"
        nu_lo, nu_hi, nu_c = (float(x) for x in self._nu([lo, hi, wc]))
        # strictly certified at the centre: with no crossing inside, Φ ≺ 0 on the whole open interval
        ev, slack = lmi_max_eig(response(A, B, C, D, np.array([nu_c]))[0], sc, lev)
        if not ev + slack < 0:
            return f"Φ is not negative definite at the centre (residual {ev:.3g})"
        if hi > lo:
            Bt, Ct, Dt, Q = whitened_q(B, C, D, sc, lev)
            cr = crossings(A, Bt, Ct, Dt, Q)
            if self.dt:
                cr = nu_to_omega(cr, self.dt)
            inside = (cr > lo * (1 + END_TOL)) & (cr < hi * (1 - END_TOL))
            if np.any(inside):
                return f"det Φ crosses zero inside, at ω = {float(cr[inside][0]):.6g}"
        nu = _sample(nu_lo, nu_hi, points, offset=0.31)
        if not interval_holds(A, B, C, D, sc, lev, nu).all():
            return "Φ ⪯ 0 fails at a check point"
        if self.dt and not holds(response_of(*disc, nu_to_omega(nu, self.dt), self.dt), sc, lev).all():
            return "Φ ⪯ 0 fails at a check point of the directly evaluated M(e^{jωT})"
        return ""

    def _lower_failure(self, iv: np.ndarray, data) -> str:
        s, low, w = self.structure, float(self.lower), float(self.omega)
        if not (np.isfinite(low) and low >= 0):
            return f"invalid lower bound {self.lower!r}"
        if not low <= self.upper:
            return f"lower {low:.6g} > upper {self.upper:.6g}"
        w_lo, w_hi = (float(x) for x in self.omega_range)
        if not w_lo <= w <= w_hi:
            return "the lower bound's frequency is outside omega_range"
        if np.any((iv[:, 0] <= w) & (w <= iv[:, 1]) & (low > iv[:, 2] * (1 + 1e-12))):
            return "lower exceeds the level certified at its own frequency"
        lp = self.lower_point
        if lp is not None and not (float(lp.value) == low and np.array_equal(np.asarray(lp.delta), self.delta)):
            return "lower_point is not the certificate's lower bound"
        if low == 0.0:
            return ""
        A, B, C, D, disc, e = data
        # the witness of M̂ = M/2^e is Δ̂ = 2^e·Δ (exact), with lower/2^e: every test below is scale-free on it
        if self.dt:
            M = response_of(*disc, np.array([w]), self.dt)[0]
        else:
            M = response(A, B, C, D, np.array([w]))[0]
        delta = np.asarray(self.delta)
        if delta.shape != (s.m, s.p) or not np.all(np.isfinite(delta)):
            return "the witness Δ does not have the block structure"
        delta, low = times_pow2(delta, e), float(times_pow2(low, -e))
        if not s.contains(delta, tol=1e-8):
            return "the witness Δ does not have the block structure"
        if abs(float(np.max(s.block_norms(delta))) * low - 1.0) > WITNESS_TOL:
            return "the witness's largest block norm is not 1/lower"
        lam = np.linalg.eigvals(delta @ M)
        if not lam.size or float(np.min(np.abs(lam - 1.0))) > WITNESS_TOL:
            return "I − M(jω)Δ is not singular at the witness's frequency"
        return ""

    def verify_rigorous(self, max_steps: int = 20000) -> tuple[bool | None, int, float]:
        """A proof that does not trust the pencil (:mod:`._lipschitz`): Lipschitz steps over the whole range at
        level ``upper``. Returns ``(True, steps, ω_hi)`` when proven, ``(False, steps, ω)`` where no scalings
        have a margin, ``(None, steps, ω)`` when ``max_steps`` ran out first (inconclusive: for stiff systems
        the bound ``‖C‖‖B‖/σ_min(jωI − A)²`` on the derivative makes the steps tiny). Discrete time: the walk
        runs in ν on the mapped system; ω is reported. An incomplete certificate (``upper = inf``) is walked at
        ``covered_upper``. A pole on the imaginary axis (unit circle) inside the range refutes it."""
        A, B, C, D, _, e = self._scaled()
        iv = self.intervals.copy()
        iv[:, :2] = self._nu(iv[:, :2])
        # an incomplete certificate has upper = inf: the walk tries its covered level (and stops at a gap)
        level = self.upper if np.isfinite(self.upper) else self.covered_upper
        if not len(iv) or not np.isfinite(level):
            return False, 0, float(self.omega_range[0])
        bad = boundary_poles(np.asarray(self._discrete[0], float) if self.dt else A, self.dt, self.omega_range)
        if bad.size:
            return False, 0, float(np.abs(np.angle(bad[0])) / self.dt if self.dt else abs(bad[0].imag))
        scs = [to_scaled(sc, e) for sc in self.scalings]
        ok, steps, where = lipschitz_check(A, B, C, D, scs, float(times_pow2(level, -e)), *self._nu(self.omega_range),
                                           max_steps=max_steps, intervals=iv)
        if self.dt:
            where = float(nu_to_omega(where, self.dt))
        if not ok and steps >= max_steps:
            return None, steps, where
        return ok, steps, where


def _boundary_pole_failure(A: np.ndarray, dt: float, omega_range) -> str:
    """Why no bound holds on ``omega_range`` (``""`` when none of the poles of ``A`` is on the imaginary axis
    (unit circle) there, :func:`mubounds.frequency.boundary_poles`): ``M`` is unbounded at such a pole."""
    bad = boundary_poles(A, dt, omega_range)
    if not bad.size:
        return ""
    p = bad[np.argmin(np.abs(np.abs(bad) - 1.0) if dt else np.abs(bad.real))]
    p = complex(p.real + 0.0, p.imag + 0.0)  # no "-0" in the message
    where = (f"on the unit circle (|p| = {abs(p):.10g}) at ω = {abs(np.angle(p)) / dt:.6g} rad/s" if dt else
             f"on the imaginary axis (damping ratio {0.0 - p.real / max(abs(p), 1e-300):.3g}) at ω = "
             f"{abs(p.imag):.6g}")
    return (f"the system has a pole at {p:.6g} {where}, inside omega_range {tuple(omega_range)}: M is unbounded "
            f"there, so no finite bound holds")


def _identically_zero(A, B, C, D) -> bool:
    """``M(s) ≡ 0``: ``D = 0`` and every Markov parameter ``C Aᵏ B`` (k < n) is exactly zero (a structural
    zero: a system that is zero only up to rounding gets a positive level from the covering, not this)."""
    if np.any(D != 0):
        return False
    X = np.asarray(B)
    for _ in range(max(A.shape[0], 1)):
        if np.any(C @ X != 0):
            return False
        X = A @ X
    return True


def _grid(A: np.ndarray, lo: float, hi: float) -> np.ndarray:
    """Log grid over the poles' frequency range (two decades beyond), clipped to [lo, hi], plus its ends."""
    p = np.abs(np.linalg.eigvals(A)) if A.size else np.array([1.0])
    p = p[p > 0] if np.any(p > 0) else np.array([1.0])
    a, b = np.log10(p.min()) - 2, np.log10(p.max()) + 2
    w = np.logspace(a, b, max(int((b - a) * GRID_PER_DECADE), 8))
    return w[(w >= lo) & (w <= hi)]


class _OutOfTime(Exception):
    """The deadline passed during the refinement of a grid peak."""


def _refined_peaks(A, B, C, D, s, grid, ups, uopts, deadline: float = np.inf) -> list:
    """``(ω, UpperBound)`` at the refined local maxima of the grid's pointwise bound (the largest few), as far
    as ``deadline`` allows (a refinement cut short keeps its best point so far)."""
    v = np.asarray(ups.value)
    fin = np.isfinite(grid)
    is_max = [k for k in range(1, len(grid) - 1) if fin[k + 1] and grid[k - 1] > 0 and v[k] >= v[k - 1]
              and v[k] >= v[k + 1]]
    out = []
    for k in sorted(is_max, key=lambda k: -v[k])[:REFINED_PEAKS]:
        if time.perf_counter() > deadline:
            break
        seen = []

        def f(x, start=ups[k].scalings, seen=seen):
            if time.perf_counter() > deadline:
                raise _OutOfTime
            u = mu_upper(response(A, B, C, D, np.array([np.exp(x)]))[0], s, start=start, **timed(uopts, deadline))
            seen.append((x, u))
            return u.value, u
        try:
            x, val, u = bounded_max(f, np.log(grid[k - 1]), np.log(grid[k + 1]), REFINE_EVALS)
        except _OutOfTime:
            if not seen:
                break
            x, u = max(seen, key=lambda t: t[1].value)
            val = u.value
        if val > v[k]:
            out.append((float(np.exp(x)), u))
    return out


def _omega_range(omega_range, T: float) -> tuple[float, float]:
    """``(ω_lo, ω_hi)`` checked: ``0 ≤ ω_lo < ω_hi ≤ inf``, or ``≤ π/T`` for a discrete system of period T
    (``None``: the whole axis ``[0, ∞]``, or the whole circle ``[0, π/T]``)."""
    if omega_range is None:
        return (0.0, np.pi / T) if T else (0.0, np.inf)
    try:
        lo, hi = (float(x) for x in omega_range)
    except (TypeError, ValueError):
        raise MuInputError("omega_range must be a pair (ω_lo, ω_hi) with 0 ≤ ω_lo < ω_hi ≤ inf") from None
    if not (0.0 <= lo < hi) or np.isnan(hi):
        raise MuInputError(f"omega_range must satisfy 0 ≤ ω_lo < ω_hi ≤ inf, got {omega_range!r}")
    if T:
        if hi > np.pi / T * (1 + 1e-12):
            raise MuInputError(f"omega_range: ω_hi = {hi:.6g} is above the Nyquist frequency π/T = "
                               f"{np.pi / T:.6g} rad/s of the discrete-time system (T = {T:g} s); omit "
                               f"omega_range for the whole circle [0, π/T]")
        lo, hi = (float(x) for x in check_frequencies([lo, hi], "omega_range", dt=T))
    return lo, hi


def mu_peak(sys, blk, omega_range=None, *, eps: float = 2e-3, max_intervals: int = 2000,
            time_limit: float | None = None, lower: bool = True, seed: int = 0, check_stability: bool = True,
            upper_options: dict | None = None) -> PeakCertificate:
    r"""The μ upper bound of a stable continuous-time system valid for every ω in ``omega_range`` (default
    ``[0, ∞]``), or of a stable discrete-time one (``dt = T > 0``) for every ``M(e^{jωT})``, ω in
    ``omega_range ⊂ [0, π/T]`` (default the whole circle ``[0, π/T]``; ω_hi > π/T is refused).

    Each interval ``[ω_a, ω_b]`` of the result carries constant scalings with
    ``M(jω)ᴴ P_z M(jω) + j(M(jω)ᴴ G − Gᴴ M(jω)) − level² P_w ⪯ 0`` on all of it: between the interval's
    ends ``det Φ(jω) ≠ 0`` (the crossings of a Hamiltonian eigenproblem), and ``Φ ⪯ 0`` is checked pointwise
    at the ends and interior points. ``upper = max level ≥ μ(M(jω))`` on the union, which covers the range
    (ω = 0 and ω = ∞ included). A discrete system is covered through its bilinear map ``M_c(jν) =
    M(e^{jωT})``, ``ν = tan(ωT/2)`` (ω = π/T ↔ ν = ∞; ``cond(A + I) > 10¹²`` refused), the intervals reported
    in ω. ``eps``: the carving margin (level ≥ (1 + eps)·the centre's bound: the result is within a few
    ``eps`` of the pointwise peak; docs/decisions/0013); ``max_intervals`` / ``time_limit``: caps, after which
    the intervals so far are returned with ``complete=False``, ``upper = inf`` and their largest level as
    ``covered_upper`` (any ``time_limit > 0``: the deadline is checked in the grid, the refinement, before
    every carving and before the lower bound, and every point LMI and the lower-bound search get only the
    time left, so the overrun is about one carving; with no time left the lower bound is skipped, 0, and
    the status says so). ``lower``: power iteration at the centres with
    the highest bounds (``seed`` its random stream). ``blk``: the block structure (μ-Tools rows);
    ``check_stability``: refuse an unstable system (μ says nothing about robust stability otherwise); a pole
    on the imaginary axis (unit circle) inside the range is refused either way (:class:`UnstableSystemError`:
    ``M`` is unbounded there);
    ``upper_options``: keywords for the point LMIs (:func:`mu_upper`). A single full block gives the H∞ norm
    with its certificate.
    """
    t0 = time.perf_counter()
    s = as_structure(blk)
    Ad, Bd, Cd, Dd, T = system_data(sys)
    if Dd.shape != (s.p, s.m):
        raise MuInputError(f"the system is {Dd.shape[0]}×{Dd.shape[1]}; the structure needs {s.p}×{s.m}")
    w_lo, w_hi = _omega_range(omega_range, T)
    eps = check_positive_float(eps, "eps")
    max_intervals = check_positive_int(max_intervals, "max_intervals")
    deadline = t0 + (np.inf if time_limit is None else check_positive_float(time_limit, "time_limit"))
    if check_stability:
        check_stable(sys, "system")
    if T:
        A, B, C, D = bilinear_data(Ad, Bd, Cd, Dd)  # refuses z ≈ −1 itself, with its own message
        lo, hi = (float(x) for x in omega_to_nu([w_lo, w_hi], T))
        if not all(np.all(np.isfinite(x)) for x in (A, B, C, D)):
            raise MuInputError("sys: the bilinear map of the discrete system overflows (entries near the "
                               "floating-point limits)")
    else:
        (A, B, C, D), lo, hi = (Ad, Bd, Cd, Dd), w_lo, w_hi
    # unchecked or not, a pole on the axis (circle) in the range makes M unbounded there: no finite bound
    why = _boundary_pole_failure(Ad, T, (w_lo, w_hi))
    if why:
        raise UnstableSystemError(f"sys: {why}")
    # the covering runs on M̂ = M/2^e, realised exactly (._scale); levels, scalings and Δ are mapped back
    kx, ex = exponents(B, C, D)
    Bs, Cs, Ds = scaled_data(B, C, D, kx, ex)

    def physical(nu):
        """ν of the covering back to ω (the range's own ends exactly: the union must meet them)."""
        nu = np.asarray(nu, float)
        if not T:
            return nu
        return np.where(nu == lo, w_lo, np.where(nu == hi, w_hi, nu_to_omega(nu, T)))

    uopts = dict(upper_options or {})
    seeds, intervals, left, centres = [], [], [(lo, hi)], []
    if time.perf_counter() < deadline:
        # the first level: the largest pointwise bound on a grid (the intervals far from the peak come out wide)
        grid = np.unique(np.r_[[lo], _grid(A, lo, hi), [hi]])
        Mg = response(A, Bs, Cs, Ds, grid)
        if not np.all(np.isfinite(Mg)):
            raise MuInputError("sys: the frequency response overflows the floating-point range on the grid")
        if T:
            Md = response_of(Ad, *scaled_data(Bd, Cd, Dd, kx, ex), physical(grid), T)
            err = np.linalg.norm(Mg - Md, 2, axis=(1, 2)) / np.maximum(1.0, np.linalg.norm(Md, 2, axis=(1, 2)))
            if err.max() > BILINEAR_AGREEMENT:
                cond = np.linalg.cond(Ad + np.eye(len(Ad)))
                raise MuInputError(f"the bilinear map of the discrete system disagrees with its response on the "
                                   f"unit circle by {err.max():.3g} (relative; cond(A + I) = {cond:.3g}): "
                                   f"refusing a bound it could not support")
        ups = mu_upper(Mg, s, **timed(uopts, deadline))
        seeds = list(zip(grid, ups))
        seeds += _refined_peaks(A, Bs, Cs, Ds, s, grid, ups, uopts, deadline)
        # the first level: the largest pointwise bound, the peak refined (far from it the intervals come out wide)
        level0 = (1.0 + eps) * max(float(u.value) for _, u in seeds)
        intervals, left, centres = cover(A, Bs, Cs, Ds, s, (lo, hi), eps=eps, max_intervals=max_intervals,
                                         deadline=deadline, level0=level0, upper_options=uopts, seeds=seeds)
    complete = not left
    iv = np.array([[v.lo, v.hi, v.level] for v in intervals]) if intervals else np.zeros((0, 3))
    order = np.argsort(iv[:, 0], kind="stable")
    iv = iv[order]
    iv[:, :2] = physical(iv[:, :2])
    iv[:, 2] = times_pow2(iv[:, 2], ex)  # the levels of M = 2^e·M̂
    if not np.all(np.isfinite(iv[:, 2])):
        raise MuInputError("sys: the certified level overflows the floating-point range")
    scs = tuple(to_given(intervals[k].scalings, ex) for k in order)
    covered_upper = float(iv[:, 2].max()) if len(iv) else float("inf")
    # an incomplete covering bounds nothing on the whole range: upper = inf, the covered level apart
    upper = covered_upper if complete else float("inf")
    why_stop = "interval cap" if len(intervals) >= max_intervals else "time limit"
    status = "certified on the whole range" if complete else (
        f"incomplete: {len(left)} piece(s) uncovered after {len(intervals)} intervals ({why_stop}); upper = inf, "
        + (f"covered_upper = {covered_upper:.6g} holds on the covered intervals only" if intervals else
           "no interval certified"))
    low_pt, w_low, delta = None, w_lo, np.zeros((s.m, s.p), complex)
    if lower:
        # the centres with the highest pointwise bounds (the grid's, when time stopped before any carving)
        pts = sorted(centres or [(w, float(u.value)) for w, u in seeds], key=lambda t: -t[1])[:LOWER_CENTRES]
        now = time.perf_counter()
        if pts and now < deadline:
            ws = np.array([w for w, _ in pts])
            lopts = {} if not np.isfinite(deadline) else {"time_limit": min(LOWER_TIME, (deadline - now) / len(ws))}
            lows = mu_lower(response(A, Bs, Cs, Ds, ws), s, seed=seed, target=np.array([b for _, b in pts]),
                            **lopts)
            k = int(np.argmax(lows.value))
            lp = lows[k]
            # the witness of M̂ scaled back: Δ = Δ̂/2^e, lower = 2^e·lower̂ (exact)
            low_pt = replace(lp, value=float(times_pow2(lp.value, ex)), delta=times_pow2(lp.delta, -ex),
                             matrix=times_pow2(lp.matrix, ex))
            w_low, delta = float(physical(ws[k])), low_pt.delta
        else:
            status += "; lower bound skipped (time limit)"
            log.info("mu_peak: no time left for the lower bound (time_limit=%s)", time_limit)
    left_w = tuple(tuple(float(x) for x in physical(piece)) for piece in left)
    return PeakCertificate(upper, 0.0 if low_pt is None else float(low_pt.value), w_low, delta, iv, scs, complete,
                           status, (w_lo, w_hi), left_w, len(centres), time.perf_counter() - t0,
                           low_pt, (A, B, C, D), s,
                           tuple(float(physical(intervals[k].centre)) for k in order), T,
                           (Ad, Bd, Cd, Dd) if T else (), covered_upper)
