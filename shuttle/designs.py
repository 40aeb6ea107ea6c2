r"""μ-synthesis designs for the shuttle: ``k_mu`` (mixed μ-synthesis), ``k_mu_complex`` (complex D-K
iteration) and ``k_x`` (the k_h/k_mu tradeoff).

``k_mu`` — mixed μ-synthesis (:func:`design_k_mu_mixed`): from ``k_mu_complex``, trust-region minimax steps
on the peak *mixed* μ upper bound (real aero parameters, ``RP_BLK``) over the 22-state controller's
state-space entries (:func:`mubounds.synthesis.minimax.mixed_mu_minimax`, stages :data:`MIXED_STAGES` on
:data:`MIXED_OMEGA`); no D or G fits, the order stays 22. Its certified (whole axis, :func:`mubounds.mu_peak`) RP upper bound on the
original case is ``meta["certified_RP_upper"]`` (why this route: docs/decisions/0010 and 0016).

``k_mu_complex`` — D-K iteration (:func:`mubounds.synthesis.dk.dk_iteration`) on ``olic(case)`` with the 9 real aero
uncertainties treated as complex scalars and the 6×9 complex performance block,
``blk = [[1, 1]] * 9 + [[6, 9]]`` (complex D-K: the real structure is only used in the analysis). D-step on
:data:`DSTEP_OMEGA` (70 points, 1e-3 … 1e3 rad/s, so that a low-frequency peak just below the analysis
grid is seen), D-fits of order 0–4 per channel, K-step 1 % above the verified γ optimum. The best iterate
(by the peak complex μ on the D-step grid) is reduced by balanced truncation to the smallest of
:data:`REDUCE_ORDERS` whose peak complex μ stays within ``reduce_tol`` (1 %) of the full-order one.

``k_x`` — the documented tradeoff between ``k_h`` (best nominal performance, no robustness) and ``k_mu``
(designed for robust performance): the same D-K iteration designed for a *reduced* aero uncertainty level,
i.e. ``olic`` with the 9 uncertainty input channels scaled by ``alpha`` (default :data:`K_X_ALPHA` = 0.15),
so the controller is designed to be robust against only ``alpha`` × the modelled uncertainty and spends the
rest on nominal performance. It is analysed, like every controller, on the *unscaled* ``olic``. Why
alpha = 0.15, and the tradeoffs that do not work: docs/decisions/0011.

:func:`analyse` computes the four figures of merit of a controller on the original (or any) case, on a
dense grid: nominal performance (peak σ̄ of closed-loop outputs 10–18 × inputs 10–15), robust stability
against complex and real aero uncertainty (μ upper bounds of the 9×9 channel block with ``[[1, 1]] * 9`` and
``[[-1, 0]] * 9``) and robust performance with the mixed structure ``[[-1, 0]] * 9 + [[6, 9]]``.

Regenerate the stored controllers with::

    python -m shuttle.controllers --regenerate k_mu_complex   # then
    python -m shuttle.controllers --regenerate k_mu           # (starts from the stored k_mu_complex)
    python -m shuttle.controllers --regenerate k_x
"""

from __future__ import annotations

import logging
import time
import warnings
from dataclasses import dataclass, field

import control
import numpy as np

from mubounds import mu_lower, mu_upper
from mubounds.synthesis import DKResult, dk_iteration
from mubounds.errors import MuSolverWarning
from mubounds.synthesis.hinf import frequency_response

from .actuators import ActuatorCase, get_case
from .simulation import sampled_loop_constraints, sampled_loop_radius
from .interconnection import (CL_PERF_IN, CL_PERF_OUT, CL_PERT, CONTROLS, MEASUREMENTS, NCON, NMEAS,
                              closed_loop, olic)

log = logging.getLogger(__name__)

__all__ = ["DK_BLK", "RP_BLK", "RS_REAL_BLK", "RS_COMPLEX_BLK", "RP_COMPLEX_BLK", "DSTEP_OMEGA",
           "ANALYSIS_OMEGA", "REDUCE_ORDERS", "K_X_ALPHA", "DK_ITERATIONS", "FIT_ORDERS", "K_MU_ORDER_TOL",
           "K_X_ITERATIONS", "K_X_ORDER_TOL", "Design", "uncertainty_scaled_olic", "design_k_mu", "design_k_x",
           "analyse", "summary", "make_k_mu", "make_k_x", "MIXED_OMEGA", "MIXED_STAGES", "design_k_mu_mixed",
           "make_k_mu_complex", "make_k_mu_mixed"]

#: D-K structure: aero uncertainties as complex scalars + the 6×9 performance block.
DK_BLK = [[1, 1]] * 9 + [[6, 9]]
#: Analysis structures.
RP_BLK = [[-1, 0]] * 9 + [[6, 9]]
RS_REAL_BLK = [[-1, 0]] * 9
RS_COMPLEX_BLK = [[1, 1]] * 9
RP_COMPLEX_BLK = DK_BLK

#: D-step grid of the designs.
DSTEP_OMEGA = np.logspace(-3, 3, 70)
#: Analysis grid (the seed's range, 200 points).
ANALYSIS_OMEGA = np.logspace(-2, 3, 200)
#: Balanced-truncation orders tried on the best D-K iterate.
REDUCE_ORDERS = (16, 18, 20, 22, 24, 28, 32)
#: Aero uncertainty level k_x is designed for (fraction of the modelled uncertainty).
K_X_ALPHA = 0.15
#: D-K settings (iterations after the unscaled first design; per-channel D-fit orders; tolerated loss of
#: the fitted scaled-peak/μ ratio when a channel's fit order is lowered).
DK_ITERATIONS = 5
FIT_ORDERS = (0, 1, 2, 3, 4)
K_MU_ORDER_TOL = 0.02
K_X_ITERATIONS = 5
K_X_ORDER_TOL = 0.02


@dataclass(frozen=True)
class Design:
    """A D-K design: ``controller`` (reduced, what is stored), ``full_controller`` (best D-K iterate),
    the :class:`~mubounds.synthesis.dk.DKResult` and the provenance ``meta`` (JSON-serialisable)."""

    name: str
    controller: control.StateSpace = field(repr=False)
    full_controller: control.StateSpace = field(repr=False)
    dk: DKResult = field(repr=False)
    meta: dict = field(repr=False)


def uncertainty_scaled_olic(case: "str | ActuatorCase" = "original", alpha: float = 1.0) -> control.StateSpace:
    """``olic(case)`` with its 9 perturbation *inputs* scaled by ``alpha`` (the aero uncertainty weight
    ``W_L`` times alpha: the uncertainty the design sees is ``alpha`` × the modelled one)."""
    P = olic(case)
    if alpha == 1.0:
        return P
    b, d = np.array(P.B, float), np.array(P.D, float)
    b[:, CL_PERT] *= alpha
    d[:, CL_PERT] *= alpha
    return control.ss(P.A, b, P.C, d, inputs=list(P.input_labels), outputs=list(P.output_labels),
                      states=list(P.state_labels), name="olic_unc_" + f"{alpha:g}".replace(".", "p"))


def _reduce(dk: DKResult, reduce_tol: float):
    """Smallest reduced order within ``reduce_tol`` of the full-order peak μ (full order if none)."""
    full = dk.mu_peak
    ok = [r for r in dk.reductions if r.stable and r.mu_peak <= (1.0 + reduce_tol) * full]
    if not ok:
        return dk.controller, None
    best = min(ok, key=lambda r: r.order)
    return best.controller, best


def _design(name: str, case, alpha: float, *, iterations: int, omega, fit_orders, reduce_orders,
            reduce_tol: float, verbose: bool, description: str, order_tol: float = 0.02) -> Design:
    case = get_case(case)
    omega = DSTEP_OMEGA if omega is None else np.asarray(omega, float)
    P = uncertainty_scaled_olic(case, alpha)
    t0 = time.perf_counter()
    dk = dk_iteration(P, DK_BLK, NMEAS, NCON, omega, iterations=iterations, fit_orders=fit_orders,
                      order_tol=order_tol, reduce_orders=reduce_orders, verbose=verbose)
    K, red = _reduce(dk, reduce_tol)
    K = control.ss(K.A, K.B, K.C, K.D, inputs=list(MEASUREMENTS), outputs=list(CONTROLS),
                   states=[f"k{i}" for i in range(K.nstates)], name=name)
    Kfull = dk.controller
    Kfull = control.ss(Kfull.A, Kfull.B, Kfull.C, Kfull.D, inputs=list(MEASUREMENTS), outputs=list(CONTROLS),
                       states=[f"k{i}" for i in range(Kfull.nstates)], name=f"{name}_full")
    best = dk.records[dk.best_iteration]
    meta = {
        "description": description,
        "method": ("mubounds.synthesis.dk.dk_iteration: complex D-K iteration; K-step slycot.sb10fd via "
                   "mubounds.synthesis.hinf.hinfsyn_bisect on D_L P D_R^-1 (gamma bracketed to 0.4 %, synthesised 1 % "
                   "above), D-step mubounds.mu_upper (LMI) with blk [[1,1]]*9+[[6,9]], D fits k*prod(s+z)/"
                   "prod(s+p) (log least squares, then joint refinement of the scaled peak ratio), orders "
                   "chosen per channel; best iterate by peak complex mu; balanced truncation (control.balred)"),
        "command": f"python -m shuttle.controllers --regenerate {name} --case {case.name}",
        "case": case.describe(),
        "design_plant": ("olic(case)" if alpha == 1.0 else
                         f"olic(case) with the 9 aero-uncertainty input channels scaled by alpha = {alpha:g}"),
        "uncertainty_scale": alpha,
        "dk_blk": DK_BLK,
        "dstep_omega": {"min": float(omega.min()), "max": float(omega.max()), "points": int(omega.size),
                        "spacing": "log"},
        "fit_orders_candidates": list(fit_orders),
        "fit_order_tol": order_tol,
        "dk_iterations": iterations,
        "iterations": [r.as_dict() for r in dk.records],
        "iterations_table": dk.table(),
        "best_iteration": dk.best_iteration,
        "gamma": best.gamma,
        "gamma_opt": best.gamma_opt,
        "peak": best.mu_peak,
        "complex_mu_peak_full": best.mu_peak,
        "full_order": int(Kfull.nstates),
        "fit_orders": list(best.fit_orders),
        "reduction": [{"order": r.order, "complex_mu_peak": r.mu_peak, "stable": r.stable}
                      for r in dk.reductions],
        "reduced_order": int(K.nstates),
        "complex_mu_peak_reduced": None if red is None else red.mu_peak,
        "reduce_tol": reduce_tol,
        "design_seconds": time.perf_counter() - t0,
    }
    return Design(name, K, Kfull, dk, meta)


def design_k_mu(case: "str | ActuatorCase" = "original", *, iterations: int = DK_ITERATIONS, omega=None,
                fit_orders=FIT_ORDERS, order_tol: float = K_MU_ORDER_TOL, reduce_orders=REDUCE_ORDERS,
                reduce_tol: float = 0.01, verbose: bool = True) -> Design:
    """``k_mu``: complex D-K on ``olic(case)`` (module docstring). Takes minutes (docs/decisions/0009)."""
    return _design("k_mu", case, 1.0, iterations=iterations, omega=omega, fit_orders=fit_orders,
                   order_tol=order_tol, reduce_orders=reduce_orders, reduce_tol=reduce_tol, verbose=verbose,
                   description="mu-synthesis controller k_mu: complex D-K iteration on olic (aero "
                               "uncertainty as complex scalars + 6x9 performance block), balanced truncation")


def design_k_x(case: "str | ActuatorCase" = "original", *, alpha: float = K_X_ALPHA,
               iterations: int = K_X_ITERATIONS, omega=None, fit_orders=FIT_ORDERS,
               order_tol: float = K_X_ORDER_TOL, reduce_orders=REDUCE_ORDERS, reduce_tol: float = 0.01,
               verbose: bool = True) -> Design:
    """``k_x``: the k_h/k_mu tradeoff, complex D-K for ``alpha`` × the aero uncertainty (module docstring)."""
    return _design("k_x", case, alpha, iterations=iterations, omega=omega, fit_orders=fit_orders,
                   order_tol=order_tol, reduce_orders=reduce_orders, reduce_tol=reduce_tol, verbose=verbose,
                   description=(f"tradeoff controller k_x: complex D-K iteration designed for {alpha:g} x the "
                                "aero uncertainty (better nominal, worse robust performance than k_mu)"))


# --------------------------------------------------------------------------------------------------
# analysis

def _peak(values, omega):
    k = int(np.argmax(values))
    return float(values[k]), float(omega[k]), k


def analyse(K: control.StateSpace, case: "str | ActuatorCase" = "original", omega=None, *,
            lower: bool = False, edge_check: bool = True, verbose: bool = False) -> dict:
    """NP, RS (complex, real) and RP (mixed) peaks of ``closed_loop(olic(case), K)`` on ``omega``
    (default :data:`ANALYSIS_OMEGA`, 200 points 1e-2 … 1e3 rad/s); upper bounds from :func:`mu_upper`
    (LMI), and with ``lower`` the :func:`mu_lower` bound at each peak frequency. With ``edge_check`` the RP
    bound is also evaluated at 1e-4, 1e-3 rad/s and 1e4 rad/s (outside the grid). Returns a dict of
    ``{name: {"peak", "omega", "lower", "seconds"}}`` plus ``"stable"`` and ``"controller_order"``.
    """
    case = get_case(case)
    omega = ANALYSIS_OMEGA if omega is None else np.asarray(omega, float)
    cl = closed_loop(olic(case), K)
    poles = np.linalg.eigvals(cl.A)
    out = {"stable": bool(np.all(poles.real < 0)), "max_pole_real": float(np.max(poles.real)),
           "controller_order": int(K.nstates), "omega": {"min": float(omega.min()), "max": float(omega.max()),
                                                         "points": int(omega.size)}}
    H = frequency_response(cl, omega)
    t = time.perf_counter()
    np_curve = np.linalg.svd(H[:, CL_PERF_OUT, CL_PERF_IN], compute_uv=False)[:, 0]
    pk, wk, _ = _peak(np_curve, omega)
    out["NP"] = {"peak": pk, "omega": wk, "seconds": time.perf_counter() - t}
    Hrs = H[:, CL_PERT, CL_PERT]
    for name, data, blk in (("RS_complex", Hrs, RS_COMPLEX_BLK), ("RS_real", Hrs, RS_REAL_BLK),
                            ("RP", H, RP_BLK)):
        t = time.perf_counter()
        with warnings.catch_warnings(record=True) as caught:
            warnings.simplefilter("always", MuSolverWarning)
            ub = mu_upper(data, blk)
        curve = ub.value
        pk, wk, k = _peak(curve, omega)
        rec = {"peak": pk, "omega": wk, "fallbacks": len(caught)}
        if lower:
            lb = mu_lower(data[k], blk)
            rec["lower"] = float(lb.value)
        if name == "RP" and edge_check:
            we = np.array([1e-4, 1e-3, 1e4])
            He = frequency_response(cl, we)
            rec["edge"] = {f"{w:g}": float(v) for w, v in zip(we, mu_upper(He, blk).value)}
        rec["seconds"] = time.perf_counter() - t
        out[name] = rec
        out[f"{name}_curve"] = curve.tolist()
        if verbose:
            log.info("  %-10s peak %.4f at %.3g rad/s%s (%.0f s)", name, pk, wk,
                     f", lower {rec['lower']:.4f}" if lower else "", rec["seconds"])
    out["NP_curve"] = np_curve.tolist()
    return out


def summary(analysis: dict) -> dict:
    """The peaks of an :func:`analyse` result without the curves (for provenance records)."""
    return {k: v for k, v in analysis.items() if not k.endswith("_curve")}


# --------------------------------------------------------------------------------------------------
# regeneration entry points (shuttle.controllers.DESIGNERS)

def _make(design: Design, case, analyse_result: bool) -> tuple[control.StateSpace, dict]:
    meta = dict(design.meta)
    if analyse_result:
        t = time.perf_counter()
        meta["analysis"] = summary(analyse(design.controller, case, lower=True, verbose=True))
        meta["analysis"]["seconds"] = time.perf_counter() - t
    return design.controller, meta


def make_k_mu(case: "str | ActuatorCase" = "original", *, analyse_result: bool = True):
    """Design ``k_mu`` and its provenance (``--regenerate k_mu``); analysed on ``case`` unless told not to."""
    return _make(design_k_mu(case), case, analyse_result)


def make_k_x(case: "str | ActuatorCase" = "original", *, analyse_result: bool = True):
    """Design ``k_x`` and its provenance (``--regenerate k_x``)."""
    return _make(design_k_x(case), case, analyse_result)


# --------------------------------------------------------------------------------------------------
# k_mu: mixed μ-synthesis from the complex D-K design

#: Grid of the mixed design (ω = 0 plus 200 log-spaced points 1e-5 … 10^3.5 rad/s: the complex design's RP
#: peak is a plateau below 0.05 rad/s, where the real parameters matter).
MIXED_OMEGA = np.r_[0.0, np.logspace(-5, 3.5, 200)]
#: The stages that make the stored k_mu, in order, each from the previous one's controller: trust-region
#: minimax steps on the eigenvalue-cluster model (:func:`mubounds.synthesis.minimax.mixed_mu_minimax`), first
#: modelling the 150 highest points within 5 % of the peak, then every point within 5 % (the optimum is
#: flat over four decades of ω, so late steps need them all). ``sampled_stable``: every accepted controller
#: keeps the 20 Hz sampled-data loop of the time responses stable, nominal and at the 2⁹ corners of the aero
#: box (:func:`shuttle.simulation.sampled_loop_radius`), and each step keeps the linearised moduli of the
#: loop's slowest-decaying eigenvalues (nominal and the 4 worst corners) ≤ 0.9999
#: (:func:`shuttle.simulation.sampled_loop_constraints`). Why this method: docs/decisions/0016.
MIXED_STAGES = (
    {"method": "minimax", "iterations": 60, "band": 0.05, "max_points": 150, "radius": 0.01,
     "sampled_stable": True},
    {"method": "minimax", "iterations": 40, "band": 0.05, "max_points": 250, "radius": 0.04,
     "sampled_stable": True},
)
_MIXED_METHODS = {"minimax": "mixed_mu_minimax", "descent": "mixed_mu_descent"}


def _labelled(K: control.StateSpace) -> control.StateSpace:
    return control.ss(K.A, K.B, K.C, K.D, inputs=list(MEASUREMENTS), outputs=list(CONTROLS))


def design_k_mu_mixed(case: "str | ActuatorCase" = "original", *, start: control.StateSpace | None = None,
                      stages=MIXED_STAGES, omega=None, verbose: bool = True):
    """``k_mu``: mixed μ-synthesis on ``olic(case)`` with the real aero structure ``RP_BLK``, from ``start``
    (default: the stored complex D-K controller ``k_mu_complex``), through ``stages`` (each a dict of
    keywords with ``"method"``: ``"minimax"`` → :func:`mubounds.synthesis.minimax.mixed_mu_minimax`,
    ``"descent"`` → :func:`mubounds.synthesis.mixed_mu_descent`); returns ``(K, meta)`` with the whole-axis
    certificate of the result (:func:`mubounds.mu_peak`) in ``meta``. Takes minutes (docs/decisions/0009)."""
    from mubounds import mu_peak
    from mubounds import synthesis

    from .controllers import controller_metadata, load_controller
    case = get_case(case)
    omega = MIXED_OMEGA if omega is None else np.asarray(omega, float)
    K = load_controller("k_mu_complex") if start is None else start
    start_name = "k_mu_complex" if start is None else (start.name or "given")
    P = olic(case)
    if verbose:
        for mod in ("direct", "minimax"):
            logging.getLogger(f"mubounds.synthesis.{mod}").setLevel(logging.INFO)
    t0 = time.perf_counter()
    stage_records = []
    for k, st in enumerate(stages):
        st = dict(st)
        method = st.pop("method", "minimax")
        if method not in _MIXED_METHODS:
            raise ValueError(f"stage {k}: method must be one of {sorted(_MIXED_METHODS)}, got {method!r}")
        kw = dict(st)
        if kw.pop("sampled_stable", False):
            # the 20 Hz implementation must stay stable: the continuous analysis cannot see it (decision 0016)
            kw["constraint"] = lambda Kc: sampled_loop_radius(_labelled(Kc), case) < 1.0
            kw["linear_constraints"] = lambda Kc: sampled_loop_constraints(_labelled(Kc), case)
        res = getattr(synthesis, _MIXED_METHODS[method])(P, RP_BLK, NMEAS, NCON, K, omega, **kw)
        K = res.controller
        stage_records.append({"method": method, "settings": st, "initial_grid_peak": res.initial_peak,
                              "grid_peak": res.peak, "accepted_steps": sum(r.accepted for r in res.records),
                              "seconds": res.seconds, "table": res.table()})
        if verbose:
            log.info("stage %d (%s): grid peak %.5f -> %.5f (%.0f s)", k, method, res.initial_peak, res.peak,
                     res.seconds)
    seconds = time.perf_counter() - t0
    K = control.ss(K.A, K.B, K.C, K.D, inputs=list(MEASUREMENTS), outputs=list(CONTROLS),
                   states=[f"k{i}" for i in range(K.nstates)], name="k_mu")
    cl = closed_loop(P, K)
    cert = mu_peak(cl, RP_BLK)
    meta = {
        "description": ("mu-synthesis controller k_mu: mixed (real aero + complex performance) mu-synthesis on "
                        "the controller's state-space entries from the complex D-K design k_mu_complex"),
        "method": ("mubounds.synthesis.mixed_mu_minimax: trust-region minimax steps on the peak mixed mu upper "
                   "bound (mu_upper, blk [[-1,0]]*9+[[6,9]]) over the grid; each step an SDP (Clarabel) on the "
                   "first-order model of every modelled point's top eigenvalue cluster of the D,G pencil, "
                   "controller entries and scalings together; a step is accepted if the closed loop is stable "
                   "and the recomputed grid peak dropped"),
        "command": f"python -m shuttle.controllers --regenerate k_mu --case {case.name}",
        "case": case.describe(),
        "start": start_name,
        "start_meta_saved": (controller_metadata("k_mu_complex").get("saved") if start is None else None),
        "blk": RP_BLK,
        "omega": {"zero": True, "min": float(omega[omega > 0].min()), "max": float(omega.max()),
                  "points": int(omega.size), "spacing": "log"},
        "stages": stage_records,
        "iterations": sum(len(r["table"].splitlines()) - 1 for r in stage_records),
        "accepted_steps": sum(r["accepted_steps"] for r in stage_records),
        "design_seconds": seconds,
        "grid_peak": stage_records[-1]["grid_peak"] if stage_records else None,
        "certified_RP_upper": float(cert.upper),
        "certified_RP_lower": float(cert.lower),
        "certified_RP_omega": float(cert.omega),
        "certified_complete": bool(cert.complete),
        "certified_intervals": int(len(cert.intervals)),
        "sampled_loop_radius": sampled_loop_radius(K, case),
        "reduced_order": int(K.nstates),
        "gamma": None,
    }
    return K, meta


def make_k_mu_complex(case: "str | ActuatorCase" = "original", *, analyse_result: bool = True):
    """The complex D-K ``k_mu_complex`` and its provenance (``--regenerate k_mu_complex``)."""
    K, meta = _make(design_k_mu(case), case, analyse_result)
    K = control.ss(K.A, K.B, K.C, K.D, inputs=list(K.input_labels), outputs=list(K.output_labels),
                   states=list(K.state_labels), name="k_mu_complex")
    meta["command"] = f"python -m shuttle.controllers --regenerate k_mu_complex --case {get_case(case).name}"
    return K, meta


def make_k_mu_mixed(case: "str | ActuatorCase" = "original", *, analyse_result: bool = True):
    """Design the mixed ``k_mu`` (``--regenerate k_mu``; needs the stored ``k_mu_complex``)."""
    K, meta = design_k_mu_mixed(case)
    if analyse_result:
        t = time.perf_counter()
        meta["analysis"] = summary(analyse(K, case, lower=True, verbose=True))
        meta["analysis"]["seconds"] = time.perf_counter() - t
    return K, meta
