r"""Worst-case performance under real parametric uncertainty (μ-Tools' ``wcperf``).

For a closed loop ``M = [[M11, M12], [M21, M22]]`` whose first ``n`` channels carry the uncertainty
``Δ = diag(δ_1, …, δ_n)``, δ real, and whose remaining channels are the performance channel, we bound

.. math::

    \mathrm{wc}(\alpha) \;=\; \sup_{|\delta_i| \le \alpha}\ \|F_u(M, \Delta)\|_\infty ,
    \qquad F_u(M, \Delta) = M_{22} + M_{21}\Delta (I - M_{11}\Delta)^{-1} M_{12},

for ``α ∈ [0, α_max]``; the gains are taken on the frequency grid given.

*Robust stability* (:mod:`._stability`): a member of the family that is unstable has an infinite norm, and
a grid sees nothing between its points. So a finite upper bound at α needs a proof that every loop with
``|δ_i| ≤ α`` is stable: with the nominal loop stable this holds iff
``α · sup_{ω ∈ [0, ∞]} μ_Δ(M_{11}(jω)) < 1`` (real structure), and the sup is bounded on the *whole* axis
(ω = ∞ included) by :func:`mubounds.axis.mu_peak`. Where that is not shown the upper bound is ``inf`` and
``upper_status`` says why; the certificate is stored (``stability``) and re-checked by :meth:`verify`.

*Upper bound* (:mod:`._gain`): per frequency, the skewed-μ LMI of the main-loop theorem, whose D,G scalings
certify an exact gain ``γ``; at every robustly stable α one stacked μ solve over the grid supplies them. It
is ``inf`` where no certificate exists. At the α's in ``tighten``, branch and bound on the real parameters
(:mod:`._bnb`) lowers every frequency's bound until it is within ``rtol`` of the lower bound (or a node /
time budget runs out). With robust stability proved, ``upper`` bounds ``max_k σ̄(F_u(jω_k))`` over the
grid for every member, each of which is stable.

*Lower bound* (:mod:`._perturbed`): the grid H∞ norm of ``F_u`` for actual real perturbations with
``|δ_i| ≤ α``, stable ones only (every candidate checked on the state-space model): every vertex of the
box (up to 10 parameters), the seeds, the robust-stability certificate's singular δ and its multiples,
gradient ascent, and (at the tightened α's) the centres of the branch-and-bound leaves. ``inf`` when a
perturbation of size α destabilises the loop. Both bounds are nondecreasing in α (a bound at α' ≥ α
bounds wc(α); a δ of size α is one of size α').

*Discrete time* (``dt = T > 0``): ``M(e^{jωT})`` on a grid of ``ω ∈ [0, π/T]`` (include π/T too, the real
point z = −1), evaluated directly; the perturbed loops' stability is checked on the bilinear map
(:func:`mubounds.frequency.bilinear_to_continuous`), which commutes with closing ``diag(δ)``: the discrete loop
is Schur stable iff the mapped one is Hurwitz; robust stability is certified on the unit circle. Every
frequency reported is physical ω.
"""

from __future__ import annotations

import logging
from dataclasses import dataclass, field

import numpy as np

from ..errors import MuInputError, MuTypeError
from ..frequency import bilinear_to_continuous, check_stable, frequency_response, sampling_period, state_space_data
from ..validation import check_frequencies, check_positive_float, check_positive_int
from ._bnb import GainBnb, GainLeaf, Status, gain_bnb, leaf_matrix
from ._gain import certified_gain, nominal_gains, scale_rows, stacked_gains
from ._perturbed import Achieved, StateSpace, perturbed_gains, worst_delta
from ._stability import RobustStability, robust_stability

log = logging.getLogger(__name__)

_GAMMA0 = 1.3   # the skewed μ solve's γ_0: this factor above the previous α's bound

__all__ = ["worst_case_performance", "WorstCasePerformance", "certified_gain", "GainBnb", "GainLeaf", "Status",
           "leaf_matrix", "perturbed_gains", "RobustStability", "robust_stability"]


@dataclass(frozen=True)
class WorstCasePerformance:
    """``upper``/``lower`` bound ``wc(α)`` at each ``alpha``; ``worst_delta`` (real δ's, ``|δ_i| ≤ alpha[-1]``)
    achieves ``lower[-1]``; ``upper_omega`` the frequency of the upper bound per α; ``gap`` is
    ``upper/lower − 1`` per α (``inf`` without a finite lower bound); ``tightened`` maps each α branched on
    to its :class:`GainBnb` (``verify()`` re-checks them from ``response``); ``dt`` the sampling period T of a
    discrete-time loop (``response`` is ``M(e^{jωT})``), 0.0 otherwise. ``stability``: the whole-axis
    robust-stability certificate (:class:`RobustStability`) every finite ``upper`` at α > 0 rests on;
    ``upper_status[j]``: ``""`` where ``upper[j]`` is certified, else why it is ``inf``."""

    alpha: np.ndarray
    upper: np.ndarray
    lower: np.ndarray
    upper_omega: np.ndarray
    lower_omega: np.ndarray
    worst_delta: np.ndarray
    worst_delta_stable: bool
    omega: np.ndarray = field(repr=False)
    upper_grid: np.ndarray = field(repr=False)  # (n_alpha, n_omega) per-frequency upper bounds
    gap: np.ndarray = field(default=None, repr=False)
    tightened: dict = field(default_factory=dict, repr=False)
    response: np.ndarray = field(default=None, repr=False)
    n_unc: int = 0
    dt: float = 0.0
    stability: RobustStability | None = field(default=None, repr=False)
    upper_status: tuple = field(default=(), repr=False)
    grid_certificates: dict = field(default_factory=dict, repr=False)  # j → {k: (d, g)} of diag(α_j I, I)M_k
    deltas: np.ndarray | None = field(default=None, repr=False)        # (n_alpha, n): the δ achieving lower[j]

    def failure(self) -> str:
        """Why the result is not proved by its certificates (``""`` when it is): the robust-stability
        certificate re-verifies for this loop's ``M11`` (:meth:`RobustStability.failure`) and covers every α > 0
        with a finite ``upper``; every branch and bound's certificates re-check from ``response`` (the bounds
        of the α's not branched on carry no stored certificate of their gain)."""
        al, up = np.asarray(self.alpha, float), np.asarray(self.upper, float)
        finite = (al > 0) & np.isfinite(up)
        if np.any(finite):
            if self.stability is None:
                return "a finite upper bound at α > 0 without a robust-stability certificate"
            if self.stability.n != self.n_unc:
                return "the robust-stability certificate is for another number of parameters"
            why = self.stability.failure(self.response, self.omega, self.dt)
            if why:
                return why
            bad = [float(a) for a in al[finite] if not self.stability.certifies(a)]
            if bad:
                return f"finite upper bounds at α = {bad} beyond the certified robust-stability margin"
        for a, res in self.tightened.items():
            if not res.verify(self.response, self.n_unc):
                return f"the branch and bound at α = {a:g} does not verify"
        return self._headline_failure()

    def _headline_failure(self) -> str:
        r"""The headline numbers from their certificates: per α and frequency the gain certified again from
        the stored scalings (:func:`certified_gain` of ``diag(αI, I)M_k``) or by that α's branch and bound,
        the nondecreasing envelope ``min_{α' ≥ α}`` of those, ``upper[j]`` at least its maximum; ``lower[j]``
        at most the grid gain ``max_k σ̄(F_u(M_k, diag δ_j))`` of its stored δ, ``max|δ_j| ≤ α_j`` (that δ's
        stability is a state-space fact: inside the certified robust-stability box it follows from
        ``stability``; beyond it, where ``upper = inf``, it was checked on the system when found)."""
        G, n = self.response, self.n_unc
        al, up = np.asarray(self.alpha, float), np.asarray(self.upper, float)
        if G is None or self.deltas is None or len(self.deltas) != al.size:
            return "the result carries no response or no achieving δ per α"
        V = np.full((al.size, G.shape[0]), np.inf)
        nominal = nominal_gains(G, n)
        for j, a in enumerate(al):
            if a == 0:
                V[j] = nominal * (1 + 1e-12)
                continue
            for k, (d, g) in self.grid_certificates.get(j, {}).items():
                V[j, k] = certified_gain(scale_rows(G[k], n, a), n, 1.0, d, g)
            res = self.tightened.get(float(a))
            if res is not None:
                V[j] = np.minimum(V[j], res.upper_grid)
        env = np.minimum.accumulate(V[::-1], axis=0)[::-1]
        for j in np.flatnonzero(np.isfinite(up)):
            if up[j] < float(np.max(env[j])) * (1 - 1e-9):
                return f"upper at α = {al[j]:g} is below what its certificates prove ({np.max(env[j]):.6g})"
        for j, a in enumerate(al):
            d = np.asarray(self.deltas[j], float)
            if not np.isfinite(self.lower[j]):
                if np.isfinite(up[j]):
                    return f"an infinite lower bound (destabilising δ) at α = {a:g} beside a finite upper bound"
                continue
            if np.max(np.abs(d), initial=0.0) > a * (1 + 1e-12):
                return f"the δ of lower at α = {a:g} is outside the box"
            got = float(np.max(perturbed_gains(G, n, d[None])[0]))
            if self.lower[j] > got * (1 + 1e-9):
                return f"lower at α = {a:g} ({self.lower[j]:.6g}) is above the gain of its δ ({got:.6g})"
        return ""

    def verify(self) -> bool:
        """True when :meth:`failure` finds nothing."""
        return not self.failure()


def _grid_bounds(G, n, alphas, nominal, stop):
    """Certified per-frequency bounds ``U`` (n_alpha, n_omega) for the α's before index ``stop`` (one stacked
    μ solve per α, :func:`~._gain.stacked_gains`, at γ_0 a little above the previous α's bound) and their
    root certificates ``roots[j] = {k: (d, g)}`` in leaf form (``diag(α, I)M`` at α = 1)."""
    na, nw = len(alphas), G.shape[0]
    U = np.full((na, nw), np.inf)
    roots: dict = {}
    for j, a in enumerate(alphas[:stop]):
        if a == 0:
            U[j] = nominal * (1 + 1e-12)  # nominal performance: exact σ̄
            continue
        prev = U[j - 1] if j > 0 else nominal
        U[j], certs = stacked_gains(G, n, a, _GAMMA0 * np.where(np.isfinite(prev), np.maximum(prev, 1e-12), 1.0))
        roots[j] = {k: (c[0], c[1] / a) for k, c in enumerate(certs) if c is not None}
    return U, roots


def _check_alphas(alphas) -> np.ndarray:
    """``alphas`` as a finite, non-negative, strictly increasing 1-D array (default 0, 0.1, …, 1)."""
    if alphas is None:
        return np.linspace(0.0, 1.0, 11)
    try:
        a = np.asarray(alphas, dtype=float)
    except (TypeError, ValueError):
        raise MuTypeError(f"alphas must be an array of numbers, got {type(alphas).__name__}") from None
    if a.ndim != 1 or a.size == 0:
        raise MuInputError(f"alphas must be a non-empty 1-D array, got shape {a.shape}")
    if not np.all(np.isfinite(a)):
        raise MuInputError("alphas has NaN or Inf entries")
    if np.any(a < 0) or np.any(np.diff(a) <= 0):
        raise MuInputError("alphas must be non-negative and strictly increasing")
    return a


def _check_n_unc(n_unc, shape) -> int:
    """``n_unc`` a positive integer (not a bool, float or string) leaving performance channels."""
    n = check_positive_int(n_unc, "n_unc")
    if not n < min(shape):
        raise MuInputError(f"n_unc = {n_unc!r} must leave performance channels (the loop is {shape[0]}×{shape[1]}: "
                           f"give 1 ≤ n_unc < {min(shape)})")
    return n


def _seed_patterns(seed_deltas, n: int) -> list[np.ndarray]:
    """Sign patterns of the real parts of ``seed_deltas`` (each finite, at least ``n`` entries)."""
    out = []
    for sd in seed_deltas or []:
        try:
            v = np.real(np.asarray(sd, dtype=complex)).ravel()
        except (TypeError, ValueError):
            raise MuTypeError(f"seed_deltas must hold numeric δ vectors, got {sd!r}") from None
        if v.size < n or not np.all(np.isfinite(v[:n])):
            raise MuInputError(f"seed_deltas: every δ needs {n} finite entries, got {sd!r}")
        out.append(np.where(v[:n] >= 0, 1.0, -1.0))
    return out


def worst_case_performance(sys, n_unc: int, omega, alphas=None, *, seed_deltas=None, tighten=(),
                           rtol: float = 0.02, max_nodes: int = 400,
                           time_limit: float | None = 10.0) -> WorstCasePerformance:
    r"""Bounds on ``wc(α) = sup_{|δ_i| ≤ α} ‖F_u(M, diag(δ))‖_∞`` (see the module docstring) on the
    frequency grid ``omega`` (include 0 to catch real crossings at s = 0), for ``alphas`` (default
    0, 0.1, …, 1). ``sys`` is the stable nominal closed loop (python-control), its first ``n_unc``
    inputs/outputs the real uncertainty channels; a discrete-time loop (``dt = T > 0``) is bounded on
    ``M(e^{jωT})``, ``omega ⊂ [0, π/T]`` (include 0 and π/T, the real points z = ±1). A finite upper bound
    at α > 0 needs robust stability, ``α·sup_ω μ(M11(jω)) < 1`` certified on the whole axis (``stability``;
    elsewhere ``upper = inf`` and ``upper_status`` says why). ``seed_deltas``: extra real δ vectors (e.g. μ
    lower-bound witnesses) to start the lower-bound search from. ``tighten``: α's (among ``alphas``) at
    which branch and bound brings the gap to ``rtol``, with ``max_nodes`` leaf problems and ``time_limit``
    seconds per α. Bad input raises :class:`~mubounds.errors.MuInputError` (or ``MuTypeError``) naming
    the argument."""
    T = sampling_period(sys)
    check_stable(sys, "closed loop")
    w = check_frequencies(omega, dt=T)
    alphas = _check_alphas(alphas)
    rtol = check_positive_float(rtol, "rtol")
    max_nodes = check_positive_int(max_nodes, "max_nodes")
    time_limit = None if time_limit is None else check_positive_float(time_limit, "time_limit")
    keep = set()
    for a in tighten:
        try:
            af = float(a)
        except (TypeError, ValueError):
            raise MuTypeError(f"tighten must hold numbers (α's among alphas), got {a!r}") from None
        hit = np.flatnonzero(np.abs(alphas - af) <= 1e-12)
        if hit.size == 0:
            raise MuInputError(f"tighten: α = {a} is not among alphas")
        if alphas[hit[0]] > 0:
            keep.add(int(hit[0]))
    G = frequency_response(sys, w)
    n = _check_n_unc(n_unc, G.shape[1:])
    seeds = _seed_patterns(seed_deltas, n)
    # the perturbed loops' stability on the continuous machinery: the bilinear map commutes with closing diag(δ)
    ss = StateSpace(*state_space_data(bilinear_to_continuous(sys) if T else sys), n)
    rs = robust_stability(sys, n)          # the whole-axis proof every finite bound at α > 0 needs
    na = alphas.size
    nominal = nominal_gains(G, n)
    found: list[Achieved | None] = [None] * na
    stop = na
    for j, a in enumerate(alphas):
        if a == 0:
            found[j] = Achieved(np.zeros(n), float(nominal.max()), float(w[np.argmax(nominal)]), True)
            continue
        prev = found[j - 1] if j > 0 else None
        cands = [a * sd for sd in seeds] + rs.seeds(a) + ([prev.delta] if prev is not None else [])
        found[j] = worst_delta(G, w, ss, a, cands)
        if prev is not None and prev.stable and found[j].stable and prev.value > found[j].value:
            found[j] = prev   # a δ of size α_{j−1} lies in this box too
        if not found[j].stable:
            stop = j
            break
    # robust stability is proved below `proved` only (α ≥ 1/μ̄ or a destabilising δ: no finite bound)
    proved = min(stop, int(np.sum([rs.certifies(a) for a in alphas])))
    U, roots = _grid_bounds(G, n, alphas, nominal, proved)
    tightened = {}
    for j in sorted(keep):
        if j >= proved:
            continue
        res = gain_bnb(G, w, ss, alphas[j], U[j], roots.get(j, {}), found[j], rtol=rtol, max_nodes=max_nodes,
                       time_limit=time_limit)
        tightened[float(alphas[j])] = res
        if res.status is Status.UNBOUNDED and res.witness is not None and not res.witness.stable:
            # a robustly stable box cannot hold a destabilising δ: the certificate and the check disagree
            log.warning("wcperf: α = %g: a leaf centre δ = %s is unstable inside the certified box",
                        alphas[j], res.witness.delta)
            found[j], stop, proved = res.witness, j, j
            U[j:] = np.inf
            break
        U[j] = np.minimum(U[j], res.upper_grid)
        if res.witness is not None and res.witness.value > found[j].value:
            found[j] = res.witness
    # wc(α) is nondecreasing: a bound at α' ≥ α is one at α, a δ found at α is one at α' ≥ α
    for j in range(1, stop):
        if found[j - 1].value > found[j].value:
            found[j] = found[j - 1]
    for j in range(stop, na):
        found[j] = found[stop]
    U[proved:] = np.inf
    lower = np.array([f.value for f in found])
    low_w = np.array([f.omega for f in found])
    up_grid = np.minimum.accumulate(U[::-1], axis=0)[::-1]
    upper = up_grid.max(axis=1)
    up_w = w[np.argmax(up_grid, axis=1)]
    status = tuple(_upper_status(a, j, upper[j], stop, found, rs) for j, a in enumerate(alphas))
    with np.errstate(all="ignore"):
        gap = np.where((lower > 0) & np.isfinite(lower), upper / lower - 1.0, np.inf)
    worst = found[-1]
    for j in np.flatnonzero(~np.isfinite(upper)):
        log.info("wcperf: α = %g: upper = inf: %s", alphas[j], status[j])
    deltas = np.array([f.delta for f in found], float).reshape(na, n)
    return WorstCasePerformance(alphas, upper, lower, up_w, low_w, worst.delta, worst.stable, w, up_grid, gap,
                                tightened, G, n, T, rs, status, roots, deltas)


def _upper_status(alpha, j, upper, stop, found, rs: RobustStability) -> str:
    """Why ``upper`` is ``inf`` at α (``""`` when it is finite)."""
    if np.isfinite(upper):
        return ""
    if j >= stop:
        return f"a real δ with max |δ_i| = {np.max(np.abs(found[stop].delta)):.6g} ≤ α destabilises the loop"
    return rs.reason(alpha) or "no skewed-μ certificate of the gain at some grid frequency"
