r"""D-K iteration (complex μ-synthesis): the K-step, the loop, its records.

The generalised plant ``P`` maps ``[w; u] → [z; y]`` (the last ``nmeas`` outputs are the measurements, the
last ``ncon`` inputs the controls); ``w``/``z`` carry the channels of a block structure ``blk`` (μ-Tools rows:
the uncertainty blocks and, last, a full performance block). D-K alternates

* **K-step**: a fixed-γ H∞ synthesis (:func:`~mubounds.synthesis.hinf.hinfsyn_bisect`, SLICOT ``SB10FD``, every γ
  verified) on the D-scaled plant ``D_L P D_R⁻¹`` with ``D_L = diag(d_1 I, …, d_n I, I_y)`` on the outputs
  and ``D_R⁻¹ = diag(d_1⁻¹ I, …, d_n⁻¹ I, I_u)`` on the inputs (identity on the measurement and control
  channels, so the controller of the scaled plant is a controller of ``P``). The γ optimum is bracketed to
  ``gamma_tol`` (relative) and the controller is synthesised ``gamma_margin`` (1 %) above it: near-optimal
  central controllers are numerically ill-conditioned (docs/decisions/0008).
* **D-step**: the complex μ upper bound :func:`~mubounds.upper.mu_upper` of the closed loop on a frequency
  grid gives per-block scalings ``d_i(ω)`` (``P = D²`` from the certificate), normalised by the last
  block's ``d`` (the performance block is the reference, d ≡ 1). Each ``d_i(ω)`` is fitted by a stable,
  minimum-phase rational ``d_i(s)`` (:func:`~.dscale_fit.fit_magnitude`), the fit order being chosen per block as the
  smallest in ``fit_orders`` that keeps ``max_ω σ̄(D̂(jω) M(jω) D̂(jω)⁻¹)`` within ``order_tol`` of what the
  best fits give (``D̂`` commutes with Δ, so only ``|d_i(jω)|`` matters for that test).

Convergence is not monotone (fit errors, the γ margin, ill-conditioning), so the *best* iterate by the
evaluated peak μ is returned, not the last one. The first iterate (``D = I``) is the H∞ design on the
whole plant.

Real scalar blocks are treated as complex scalars in the synthesis (complex D-K; μ with the real structure
is the analysis' business). Repeated scalar blocks ``[r, 0]`` with ``r > 1`` would need matrix-valued D
fits and are not supported.

The D fits live in :mod:`.dscale_fit` and :mod:`.dscalings`, controller reduction in :mod:`.reduction`.
Nothing here knows about any particular plant.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field

import control
import numpy as np

from ..errors import MuInputError
from ..structure import BlockStructure
from .dscalings import _dk_structure, block_scalings, fit_scalings, scaled_plant
from .hinf import PEAK_RTOL, HinfSynthesisError, default_omega, hinf_fixed_gamma, hinfsyn_bisect, lower_lft, peak_gain
from .reduction import ReductionStep, _evaluate, _say, reduce_controller

__all__ = ["DKRecord", "DKResult", "dk_iteration"]


# ==================================================================================================
# ==================================================================================================
# K-step

def _accept(P, nmeas, ncon, gamma, hinf_omega):
    """SB10FD at γ plus the acceptance test of :func:`hinfsyn_bisect`; returns (K, peak) or None."""
    try:
        K = hinf_fixed_gamma(P, nmeas, ncon, gamma)
    except HinfSynthesisError:
        return None
    cl = lower_lft(P, K)
    if cl.nstates and not np.max(np.linalg.eigvals(cl.A).real) < 0:
        return None
    pk, _ = peak_gain(cl, hinf_omega)
    return (K, pk) if pk <= (1 + PEAK_RTOL) * gamma else None


def _k_step(P, nmeas, ncon, guess, *, gamma_tol, gamma_margin, hinf_omega, log):
    """Bracket the verified γ optimum to ``gamma_tol`` (relative) around ``guess`` and synthesise
    ``gamma_margin`` above it. Returns (K, gamma_synthesised, gamma_optimum_estimate, HinfResult)."""
    if guess is None:  # no estimate: coarse search first
        res = hinfsyn_bisect(P, nmeas, ncon, 0.0, 10.0, tol=2.5, omega=hinf_omega)
        guess = res.gamma
        lo = res.gamma_lower
    else:
        lo = 0.6 * guess
    gmin, gmax = max(lo, 1e-6), max(1.02 * guess, 1.02 * lo + 1e-9)
    for _ in range(8):
        res = hinfsyn_bisect(P, nmeas, ncon, gmin, gmax, tol=gamma_tol * gmax, omega=hinf_omega)
        if res.gamma > gmin or gmin <= 1e-6:
            break
        gmax, gmin = gmin * 1.001, gmin * 0.5  # the whole bracket was feasible: look lower
    g_opt = res.gamma
    target = max(res.gamma, (1.0 + gamma_margin) * res.gamma_lower) if res.gamma_lower > 0 else res.gamma
    K, g_syn = res.controller, res.gamma
    if target > res.gamma * (1 + 1e-9):
        acc = _accept(P, nmeas, ncon, target, hinf_omega)
        if acc is not None:
            K, g_syn = acc[0], target
    log(f"    K-step: gamma in ({res.gamma_lower:.5g}, {res.gamma:.5g}] after {len(res.log)} tests; "
        f"synthesised at {g_syn:.5g}")
    return K, g_syn, g_opt, res


# ==================================================================================================
# the iteration

@dataclass(frozen=True)
class DKRecord:
    """One D-K iterate. ``gamma`` is the γ the controller was synthesised at (``gamma_opt`` the smallest
    verified one), ``mu_peak`` the evaluated peak complex μ upper bound of ``F_l(P, K)`` on the D-step grid
    (at ``mu_peak_frequency``), ``fit_orders`` the D-fit orders used to build the scaled plant (empty for
    the first, unscaled iterate) and ``fit_peak`` the peak ``σ̄(D̂ M D̂⁻¹)`` that the chosen fits give with
    the previous controller (what γ can at best improve on). ``seconds`` covers D-fit + K-step + evaluation."""

    iteration: int
    gamma: float
    gamma_opt: float
    mu_peak: float
    mu_peak_frequency: float
    order: int
    fit_orders: tuple[int, ...]
    fit_peak: float
    seconds: float
    mu_warnings: int = 0

    def as_dict(self) -> dict:
        return {"iteration": self.iteration, "gamma": self.gamma, "gamma_opt": self.gamma_opt,
                "mu_peak": self.mu_peak, "mu_peak_frequency": self.mu_peak_frequency, "order": self.order,
                "fit_orders": list(self.fit_orders), "fit_peak": self.fit_peak, "seconds": self.seconds,
                "mu_warnings": self.mu_warnings}


@dataclass(frozen=True)
class DKResult:
    """Outcome of :func:`dk_iteration`.

    ``controller`` is the iterate with the smallest evaluated peak μ (``best_iteration``), ``mu`` its μ upper
    bound on ``omega``; ``controllers[k]`` / ``records[k]`` all iterates; ``fits[k]`` the D fits used for
    iterate k (empty for k = 0). ``reductions``: balanced truncations of the best controller (if asked).
    """

    controller: control.StateSpace = field(repr=False)
    best_iteration: int
    records: tuple[DKRecord, ...]
    omega: np.ndarray = field(repr=False)
    mu: np.ndarray = field(repr=False)
    controllers: tuple = field(repr=False)
    fits: tuple = field(repr=False)
    reductions: tuple[ReductionStep, ...] = field(default=(), repr=False)
    seconds: float = 0.0

    @property
    def mu_peak(self) -> float:
        return self.records[self.best_iteration].mu_peak

    @property
    def gamma(self) -> float:
        return self.records[self.best_iteration].gamma

    def table(self) -> str:
        return "\n".join([_HEADER] + [_row(r) for r in self.records])


_HEADER = (f"{'it':>3} {'gamma':>9} {'gamma_opt':>9} {'fit_peak':>9} {'mu_peak':>9} {'at w':>9} "
           f"{'order':>5} {'time':>7}  fit orders")


def _row(r: DKRecord) -> str:
    fp = "-" if not math.isfinite(r.fit_peak) else f"{r.fit_peak:.4f}"
    return (f"{r.iteration:>3} {r.gamma:>9.4f} {r.gamma_opt:>9.4f} {fp:>9} {r.mu_peak:>9.4f} "
            f"{r.mu_peak_frequency:>9.3g} {r.order:>5} {r.seconds:>6.1f}s  "
            f"{' '.join(map(str, r.fit_orders)) or '-'}")



def check_synthesis_inputs(plant, s: BlockStructure, nmeas: int, ncon: int, omega, iterations, hinf_omega):
    """The checks every μ-synthesis entry point makes: the plant's error × disturbance channels fit ``s``,
    ``omega`` holds ≥ 3 positive frequencies, ``iterations`` is a non-negative integer; returns ``(omega,
    hinf_omega)`` as arrays (``hinf_omega`` defaults to :func:`~mubounds.synthesis.hinf.default_omega` (400))."""
    nz, nw = plant.noutputs - nmeas, plant.ninputs - ncon
    if (nz, nw) != (s.p, s.m):
        raise MuInputError(f"plant has {nz} errors × {nw} disturbances but blk needs {s.p} × {s.m}")
    omega = np.asarray(omega, float).ravel()
    if omega.size < 3 or np.any(omega <= 0):
        raise MuInputError("omega must hold at least 3 positive frequencies")
    if isinstance(iterations, bool) or not isinstance(iterations, (int, np.integer)) or iterations < 0:
        raise MuInputError(f"iterations must be a non-negative integer, got {iterations!r}")
    return omega, default_omega(400) if hinf_omega is None else np.asarray(hinf_omega, float)


def dk_iteration(plant: control.StateSpace, blk, nmeas: int, ncon: int, omega, *, iterations: int = 4,
                 fit_orders=(0, 1, 2, 3, 4), gamma_tol: float = 0.004, gamma_margin: float = 0.01,
                 order_tol: float = 0.02, weight_power: float = 2.0, fit_starts: int = 3,
                 target_floor: float = 0.3,
                 mu_method: str = "lmi", mu_options: dict | None = None, hinf_omega=None,
                 initial_fits=None, initial_controller: control.StateSpace | None = None,
                 reduce_orders=(), stop_tol: float | None = None,
                 verbose: bool = True) -> DKResult:
    r"""Complex μ-synthesis by D-K iteration (module docstring).

    Parameters
    ----------
    plant : generalised plant ``[w; u] → [z; y]``, ``w``/``z`` the channels of ``blk`` in order.
    blk : μ-Tools rows; the last block is the reference (performance) block, d ≡ 1. Real scalars are
        treated as complex.
    nmeas, ncon : number of measurements (last outputs) and controls (last inputs).
    omega : D-step grid (rad/s); the μ evaluation that picks the best iterate uses it too.
    iterations : D-K iterations after the first (unscaled) H∞ design: ``iterations + 1`` controllers.
    fit_orders : candidate D-fit orders per block (see :func:`fit_scalings`).
    gamma_tol : relative width of the final γ bracket; ``gamma_margin``: synthesise this far above it.
    order_tol : tolerated relative loss of the fitted scaled peak when lowering a block's fit order.
    mu_method, mu_options : passed to :func:`mu_upper` in the D-step (``"lmi"`` for real work).
    hinf_omega : grid of the γ acceptance test (default :func:`~mubounds.synthesis.hinf.default_omega` (400)).
    initial_fits : D fits to start from instead of ``D = I`` (one per block but the last).
    initial_controller : use this controller as iterate 0 instead of the unscaled H∞ design (continuation
        from an earlier design, e.g. one for a smaller uncertainty); its record has γ = nan.
    reduce_orders : balanced-truncation orders to try on the best controller (reported in the result).
    stop_tol : stop early when the peak μ improves by less than this (relative) over the best so far.
    verbose : print progress and the per-iteration table (flushed).
    """
    t_start = time.perf_counter()
    if not isinstance(plant, control.StateSpace):
        raise MuInputError(f"plant must be a control.StateSpace, got {type(plant).__name__}")
    s = _dk_structure(blk)
    omega, hinf_omega = check_synthesis_inputs(plant, s, nmeas, ncon, omega, iterations, hinf_omega)
    nz, nw = plant.noutputs - nmeas, plant.ninputs - ncon
    mu_options = dict(mu_options or {})
    log = (lambda m: _say(verbose, m))

    records, controllers, all_fits = [], [], []
    best = None
    fits = list(initial_fits) if initial_fits is not None else None
    fit_peak, guess = math.nan, None
    mu_best = None
    log(f"D-K iteration: plant {plant.noutputs}x{plant.ninputs} ({plant.nstates} states), blk "
        f"{s.as_rows().tolist()}, {omega.size} D-step points, mu method {mu_method}")
    for it in range(iterations + 1):
        t0 = time.perf_counter()
        if fits is None:
            Ps = plant
            orders_used: tuple[int, ...] = ()
        else:
            Ps = scaled_plant(plant, s, nmeas, ncon, fits)
            orders_used = tuple(f.order for f in fits)
        if it == 0 and initial_controller is not None:
            log("  iteration 0: the given initial controller")
            K, g_syn, g_opt = initial_controller, math.nan, math.nan
        else:
            log(f"  iteration {it}: K-step on the {'scaled' if fits else 'unscaled'} plant "
                f"({Ps.nstates} states)")
            K, g_syn, g_opt, _ = _k_step(Ps, nmeas, ncon, guess, gamma_tol=gamma_tol,
                                         gamma_margin=gamma_margin, hinf_omega=hinf_omega, log=log)
        K = control.ss(K.A, K.B, K.C, K.D, inputs=list(plant.output_labels[nz:]),
                       outputs=list(plant.input_labels[nw:]), name=f"K_dk{it}")
        log(f"    D-step: mu upper bound over {omega.size} points ...")
        t1 = time.perf_counter()
        mu, data, wpk, stable = _evaluate(plant, K, s, omega, mu_method, mu_options)
        nwarn = data[2] if data else 0
        peak = float(np.max(mu))
        log(f"    peak mu {peak:.4f} at {wpk:.3g} rad/s ({time.perf_counter() - t1:.1f} s"
            f"{f', {nwarn} solver fallbacks' if nwarn else ''})")
        improved = best is None or peak < records[best].mu_peak
        prev_best = math.inf if best is None else records[best].mu_peak
        if improved:
            best, mu_best = it, mu
        controllers.append(K)
        all_fits.append(tuple(fits) if fits else ())
        stop = None
        if not stable:
            stop = "closed loop unstable"
        elif stop_tol is not None and it > 0 and peak > prev_best * (1 - stop_tol):
            stop = f"peak mu improved by less than {stop_tol:g} (relative)"
        used_fit_peak = fit_peak
        if stop is None and it < iterations:
            H, ub, _ = data
            d = block_scalings(ub, s)
            t2 = time.perf_counter()
            fits, fit_peak, ratio = fit_scalings(H, s, omega, d, mu, fit_orders, order_tol=order_tol,
                                                 weight_power=weight_power, starts=fit_starts, seed=it,
                                                 target_floor=target_floor)
            guess = fit_peak
            log(f"    D-fit orders {[f.order for f in fits]}: fitted scaled peak {fit_peak:.4f}, "
                f"max ratio to mu {ratio:.4f} ({time.perf_counter() - t2:.1f} s)")
        records.append(DKRecord(it, float(g_syn), float(g_opt), peak, wpk, int(K.nstates), orders_used,
                                float(used_fit_peak), time.perf_counter() - t0, nwarn))
        log(_HEADER)
        for r in records:
            log(_row(r))
        if stop is not None:
            log(f"    stopping: {stop}")
            break
    reductions = ()
    if reduce_orders:
        log(f"  balanced truncation of iterate {best} ({controllers[best].nstates} states):")
        reductions = reduce_controller(plant, controllers[best], s, nmeas, ncon, omega, reduce_orders,
                                       mu_method=mu_method, mu_options=mu_options, verbose=verbose)
    total = time.perf_counter() - t_start
    log(f"  best iterate {best}: peak mu {records[best].mu_peak:.4f}, order {controllers[best].nstates}; "
        f"total {total:.1f} s")
    return DKResult(controller=controllers[best], best_iteration=best, records=tuple(records), omega=omega,
                    mu=np.asarray(mu_best), controllers=tuple(controllers), fits=tuple(all_fits),
                    reductions=reductions, seconds=total)
