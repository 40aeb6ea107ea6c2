r"""Worst-case performance under real parametric uncertainty (μ-Tools' ``wcperf``).

For a closed loop ``M = [[M11, M12], [M21, M22]]`` whose first ``n`` channels carry the uncertainty
``Δ = diag(δ_1, …, δ_n)``, δ real, and whose remaining channels are the performance channel, we bound

.. math::

    \mathrm{wc}(\alpha) \;=\; \sup_{|\delta_i| \le \alpha}\ \|F_u(M, \Delta)\|_\infty ,
    \qquad F_u(M, \Delta) = M_{22} + M_{21}\Delta (I - M_{11}\Delta)^{-1} M_{12},

for ``α ∈ [0, α_max]``, both bounds on the frequency grid given.

*Upper bound* (:mod:`._gain`): per frequency, the skewed-μ LMI of the main-loop theorem, whose D,G scalings
certify an exact gain ``γ``; at every α one stacked μ solve over the grid supplies them. It is ``inf`` where
no certificate exists
(robust stability at that size not shown). At the α's in ``tighten``, branch and bound on the real
parameters (:mod:`._bnb`) lowers every frequency's bound until it is within ``rtol`` of the lower bound (or
a node / time budget runs out).

*Lower bound* (:mod:`._perturbed`): the grid H∞ norm of ``F_u`` for actual real perturbations with
``|δ_i| ≤ α``, stable ones only (checked on the state-space model): every vertex of the box (up to 10
parameters), the seeds, gradient ascent, and (at the tightened α's) the centres of the branch-and-bound
leaves. ``inf`` when a perturbation of size α destabilises the loop. Both bounds are nondecreasing in α
(a bound at α' ≥ α bounds wc(α); a δ of size α is one of size α').

*Discrete time* (``dt = T > 0``): ``M(e^{jωT})`` on a grid of ``ω ∈ [0, π/T]`` (include π/T too, the real
point z = −1), evaluated directly; the perturbed loops' stability is checked on the bilinear map
(:func:`mubounds.frequency.bilinear_to_continuous`), which commutes with closing ``diag(δ)``: the discrete loop
is Schur stable iff the mapped one is Hurwitz. Every frequency reported is physical ω.
"""

from __future__ import annotations

import logging
from dataclasses import dataclass, field

import numpy as np

from ..errors import MuInputError
from ..frequency import bilinear_to_continuous, check_stable, frequency_response, sampling_period, state_space_data
from ..validation import check_frequencies
from ._bnb import GainBnb, GainLeaf, Status, gain_bnb, leaf_matrix
from ._gain import certified_gain, stacked_gains
from ._perturbed import Achieved, StateSpace, perturbed_gains, worst_delta

log = logging.getLogger(__name__)

_GAMMA0 = 1.3   # the skewed μ solve's γ_0: this factor above the previous α's bound

__all__ = ["worst_case_performance", "WorstCasePerformance", "certified_gain", "GainBnb", "GainLeaf", "Status",
           "leaf_matrix", "perturbed_gains"]


@dataclass(frozen=True)
class WorstCasePerformance:
    """``upper``/``lower`` bound ``wc(α)`` at each ``alpha``; ``worst_delta`` (real δ's, ``|δ_i| ≤ alpha[-1]``)
    achieves ``lower[-1]``; ``upper_omega`` the frequency of the upper bound per α; ``gap`` is
    ``upper/lower − 1`` per α (``inf`` without a finite lower bound); ``tightened`` maps each α branched on
    to its :class:`GainBnb` (``verify()`` re-checks them from ``response``); ``dt`` the sampling period T of a
    discrete-time loop (``response`` is ``M(e^{jωT})``), 0.0 otherwise."""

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

    def verify(self) -> bool:
        """Every branch and bound's certificates re-checked from ``response`` (the bounds of the α's not
        branched on carry no stored certificate)."""
        return all(res.verify(self.response, self.n_unc) for res in self.tightened.values())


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


def worst_case_performance(sys, n_unc: int, omega, alphas=None, *, seed_deltas=None, tighten=(),
                           rtol: float = 0.02, max_nodes: int = 400,
                           time_limit: float | None = 10.0) -> WorstCasePerformance:
    r"""Bounds on ``wc(α) = sup_{|δ_i| ≤ α} ‖F_u(M, diag(δ))‖_∞`` (see the module docstring) on the
    frequency grid ``omega`` (include 0 to catch real crossings at s = 0), for ``alphas`` (default
    0, 0.1, …, 1). ``sys`` is the stable nominal closed loop (python-control), its first ``n_unc``
    inputs/outputs the real uncertainty channels; a discrete-time loop (``dt = T > 0``) is bounded on
    ``M(e^{jωT})``, ``omega ⊂ [0, π/T]`` (include 0 and π/T, the real points z = ±1). ``seed_deltas``: extra
    real δ vectors (e.g. μ lower-bound witnesses) to start the lower-bound search from. ``tighten``: α's
    (among ``alphas``) at which branch and bound brings the gap to ``rtol``, with ``max_nodes`` leaf problems
    and ``time_limit`` seconds per α."""
    T = sampling_period(sys)
    check_stable(sys, "closed loop")
    w = check_frequencies(omega, dt=T)
    alphas = np.linspace(0.0, 1.0, 11) if alphas is None else np.asarray(alphas, float)
    if alphas.ndim != 1 or np.any(alphas < 0) or np.any(np.diff(alphas) <= 0):
        raise MuInputError("alphas must be non-negative and strictly increasing")
    keep = set()
    for a in tighten:
        hit = np.flatnonzero(np.abs(alphas - float(a)) <= 1e-12)
        if hit.size == 0:
            raise MuInputError(f"tighten: α = {a} is not among alphas")
        if alphas[hit[0]] > 0:
            keep.add(int(hit[0]))
    G = frequency_response(sys, w)
    n = int(n_unc)
    if not 0 < n < min(G.shape[1], G.shape[2]):
        raise MuInputError(f"n_unc = {n_unc} must leave performance channels (system is {G.shape[1:]})")
    # the perturbed loops' stability on the continuous machinery: the bilinear map commutes with closing diag(δ)
    ss = StateSpace(*state_space_data(bilinear_to_continuous(sys) if T else sys), n)
    na = alphas.size
    nominal = np.linalg.norm(G[:, n:, n:], 2, axis=(1, 2))
    seeds = [np.where(np.real(np.asarray(sd, float)).ravel()[:n] >= 0, 1.0, -1.0) for sd in seed_deltas or []]
    found: list[Achieved | None] = [None] * na
    stop = na
    for j, a in enumerate(alphas):
        if a == 0:
            found[j] = Achieved(np.zeros(n), float(nominal.max()), float(w[np.argmax(nominal)]), True)
            continue
        prev = found[j - 1] if j > 0 else None
        found[j] = worst_delta(G, w, ss, a, [a * sd for sd in seeds] + ([prev.delta] if prev is not None else []))
        if prev is not None and prev.stable and found[j].stable and prev.value > found[j].value:
            found[j] = prev   # a δ of size α_{j−1} lies in this box too
        if not found[j].stable:
            stop = j
            break
    U, roots = _grid_bounds(G, n, alphas, nominal, stop)
    tightened = {}
    for j in sorted(keep):
        if j >= stop:
            continue
        res = gain_bnb(G, w, ss, alphas[j], U[j], roots.get(j, {}), found[j], rtol=rtol, max_nodes=max_nodes,
                       time_limit=time_limit)
        tightened[float(alphas[j])] = res
        if res.status is Status.UNBOUNDED and res.witness is not None and not res.witness.stable:
            found[j], stop = res.witness, j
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
    lower = np.array([f.value for f in found])
    low_w = np.array([f.omega for f in found])
    up_grid = np.minimum.accumulate(U[::-1], axis=0)[::-1]
    upper = up_grid.max(axis=1)
    up_w = w[np.argmax(up_grid, axis=1)]
    with np.errstate(all="ignore"):
        gap = np.where((lower > 0) & np.isfinite(lower), upper / lower - 1.0, np.inf)
    worst = found[-1]
    return WorstCasePerformance(alphas, upper, lower, up_w, low_w, worst.delta, worst.stable, w, up_grid, gap,
                                tightened, G, n, T)
