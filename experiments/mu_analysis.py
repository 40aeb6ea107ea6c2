"""The frequency-domain analyses of the guide (figures 7-36 to 7-40) as task functions.

* ``np``: nominal performance, σ̄ of closed-loop outputs 10–18 × inputs 10–15 (1-based) on the grid, the peak
  refined by golden section in log ω between the grid neighbours of the maximum; lower = upper = peak σ̄.
* ``rs_complex`` / ``rs_real``: μ of the 9×9 aero channel with ``[[1, 1]]*9`` / ``[[-1, 0]]*9``.
* ``rp``: μ of the whole 18×15 closed loop with ``[[-1, 0]]*9 + [[6, 9]]``.

Every μ analysis is :func:`mubounds.mu_sweep` (certified upper bounds, lower bounds with witnesses, peak
refinement) plus an evaluation at ω = 0 (the DC matrix): a real pole crossing at s = 0 makes real μ peak
exactly there, below any log grid. The reported peak is the larger of the sweep peak and the DC value.

The real RS sweep evaluates every grid point at full accuracy (``grid_steps=None``, :data:`SWEEP_OPTIONS`).

:class:`FrequencyAnalysis` makes any of the four a runnable analysis (``compute``, ``write_case``, ``main``);
the modules :mod:`experiments.nominal_performance`, :mod:`experiments.robust_stability_complex`,
:mod:`experiments.robust_stability_real` and :mod:`experiments.robust_performance` are one instance each.
"""

from __future__ import annotations

import functools
import math
import time
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from shuttle import BLK_PERF as NP_BLOCK  # σ̄ of the 9×6 performance channel as μ of one full block

from . import plots, store
from .common import (BLK_RP, BLK_RS_COMPLEX, BLK_RS_REAL, MU_ANALYSES, Settings, analysis_main, closed_loop,
                     controller, controller_order)

__all__ = ["FrequencyAnalysis", "BLOCKS", "SWEEP_OPTIONS", "BNB_ANALYSES", "BNB_OPTIONS", "BNB_BUDGET",
           "analysed_system", "certified_peak", "sigma_perf", "compute_np", "compute_mu", "bnb_peak", "plot_case"]

BLOCKS = {"rs_complex": BLK_RS_COMPLEX, "rs_real": BLK_RS_REAL, "rp": BLK_RP}
GOLDEN = (math.sqrt(5.0) - 1.0) / 2.0
#: per-analysis mu_sweep options (see the module docstring); None: the CLI's --grid-steps
SWEEP_OPTIONS = {"rs_real": {"grid_steps": None},
                 "rp": {}}


def analysed_system(kind: str, cl):
    """The part of the 18×15 closed loop that analysis ``kind`` bounds (the 9×9 aero channel for RS, the
    9×6 performance channel for NP)."""
    from shuttle import CL_PERF_IN, CL_PERF_OUT, CL_PERT, select
    if kind in ("rs_complex", "rs_real"):
        return select(cl, CL_PERT, CL_PERT, name="clp_RS")
    if kind == "np":
        return select(cl, CL_PERF_OUT, CL_PERF_IN, name="clp_NP")
    return cl


def certified_peak(sys, blk) -> dict:
    """The whole-axis certificate (:func:`mubounds.mu_peak`): a bound valid for every ω in [0, ∞]."""
    from mubounds import mu_peak

    cert = mu_peak(sys, blk, lower=False, check_stability=False)  # the sweep checked stability
    k = int(np.argmax(cert.intervals[:, 2])) if len(cert.intervals) else 0
    return {"upper": float(cert.upper), "complete": bool(cert.complete), "status": cert.status,
            "intervals": int(len(cert.intervals)), "verified": bool(cert.verify()),
            "worst_interval": [float(x) for x in cert.intervals[k, :2]] if len(cert.intervals) else [],
            "bands": cert.intervals,  # rows (ω_lo, ω_hi, level): the piecewise-constant certified bound
            "seconds": float(cert.elapsed)}


def sigma_perf(cl, w) -> np.ndarray:
    """σ̄ of the closed loop's 9×6 performance channel at the frequencies ``w`` (rad/s; 0 allowed)."""
    from mubounds import frequency_response
    H = frequency_response(cl, np.atleast_1d(np.asarray(w, float)))
    from shuttle import CL_PERF_IN, CL_PERF_OUT
    return np.linalg.svd(H[:, CL_PERF_OUT, CL_PERF_IN], compute_uv=False)[:, 0]


def compute_np(case: str, name: str, settings: Settings) -> dict:
    """Nominal performance: σ̄ curve, refined peak (and the DC value)."""
    t0 = time.perf_counter()
    cl = closed_loop(case, name)
    w = settings.omega()
    s = sigma_perf(cl, w)
    k = int(np.argmax(s))
    peak, peak_w, refined = float(s[k]), float(w[k]), False
    if settings.refine and 0 < k < len(w) - 1:
        a, b = math.log(w[k - 1]), math.log(w[k + 1])
        for _ in range(40):  # golden section on log ω
            x1, x2 = b - GOLDEN * (b - a), a + GOLDEN * (b - a)
            f1, f2 = sigma_perf(cl, [math.exp(x1), math.exp(x2)])
            if f1 > f2:
                b = x2
            else:
                a = x1
        x = 0.5 * (a + b)
        v = float(sigma_perf(cl, [math.exp(x)])[0])
        if v > peak:
            peak, peak_w, refined = v, math.exp(x), True
    dc = float(sigma_perf(cl, [0.0])[0])
    grid_peak, grid_w = float(s[k]), float(w[k])
    if dc > peak:
        peak, peak_w = dc, 0.0
    _, info = controller(name, case)
    cert = certified_peak(analysed_system("np", cl), NP_BLOCK)
    return {"upper": peak, "lower": peak, "omega": peak_w, "lower_omega": peak_w, "grid_peak": grid_peak,
            "certified": cert,
            "grid_peak_omega": grid_w, "dc": dc, "refined": refined, "peak_at_edge": k in (0, len(w) - 1),
            "controller_info": info, "curve": {"omega": w, "upper": s, "lower": s},
            "seconds": time.perf_counter() - t0}


def compute_mu(kind: str, case: str, name: str, settings: Settings) -> dict:
    """One μ analysis (``rs_complex``, ``rs_real`` or ``rp``) of ``closed_loop(olic(case), K)``."""
    from mubounds import frequency_response, mu_lower, mu_sweep, mu_upper

    t0 = time.perf_counter()
    blk = BLOCKS[kind]
    sys = analysed_system(kind, closed_loop(case, name))
    opts = {"grid_steps": settings.grid_steps, **SWEEP_OPTIONS.get(kind, {})}
    sw = mu_sweep(sys, blk, settings.omega(), lower=settings.lower, refine=settings.refine,
                  executor=settings.sweep_executor, progress=settings.progress,
                  label=f"{kind} {case}/{name}", **opts)
    H0 = frequency_response(sys, [0.0])[0]
    dc_up = float(mu_upper(H0, blk).value)
    dc_lo_pt = mu_lower(H0, blk) if settings.lower else None
    dc_lo = float(dc_lo_pt.value) if dc_lo_pt is not None else 0.0
    upper, omega = (dc_up, 0.0) if dc_up > sw.peak else (float(sw.peak), float(sw.peak_omega))
    if dc_lo > sw.peak_lower:
        lower, lower_w, witness = dc_lo, 0.0, dc_lo_pt.delta
    else:
        lower, lower_w, witness = float(sw.peak_lower), float(sw.peak_lower_omega), sw.peak_delta
    out = {"upper": upper, "lower": lower, "omega": omega, "lower_omega": lower_w,
           "sweep_peak": float(sw.peak), "sweep_peak_omega": float(sw.peak_omega),
           "sweep_peak_lower": float(sw.peak_lower), "sweep_peak_lower_omega": float(sw.peak_lower_omega),
           "dc_upper": dc_up, "dc_lower": dc_lo, "peak_at_dc": bool(dc_up > sw.peak),
           "refined": bool(sw.refined), "peak_at_edge": bool(sw.peak_at_edge),
           "fallback_points": [int(i) for i in sw.fallback_points], "sweep_seconds": float(sw.elapsed),
           "sweep_options": opts}
    if witness is not None and kind in ("rs_real", "rp"):
        d = np.real(np.diag(np.asarray(witness))[:9])
        out["worst_delta_real"] = d  # the destabilising real δ's (size 1/lower)
    out["certified"] = certified_peak(sys, blk)
    if kind in BNB_ANALYSES:
        out["bnb"] = bnb_peak(sys, blk, sw, out, {**BNB_OPTIONS, **BNB_BUDGET.get(kind, {})})
    t = time.perf_counter()
    out["certificates_verified"] = bool(sw.verify())
    out["verify_seconds"] = time.perf_counter() - t
    _, info = controller(name, case)
    out["controller_info"] = info
    out["curve"] = {"omega": sw.omega, "upper": sw.upper, "lower": sw.lower}
    out["seconds"] = time.perf_counter() - t0
    return out


# --------------------------------------------------------------------------------------------------
# branch and bound at the peak (issue 17): a step of its own, after the sweep and the certificate

#: the analyses whose peak is tightened by branch and bound on the real parameters
BNB_ANALYSES = ("rs_real", "rp")
#: requested gap; leaf problems per grid point and per analysis (points not reached keep their sweep bound,
#: and the gap achieved is what is reported). Budgets in nodes, not seconds: the study's numbers must not
#: depend on the machine's load (docs/decisions/0015)
BNB_OPTIONS = {"rtol": 0.01, "max_nodes": 300, "time_limit": None, "node_budget": 400}
#: per-analysis overrides: the real RS peaks are flat over many grid points (each needs its own proof)
BNB_BUDGET = {"rs_real": {"node_budget": 700}}


def bnb_peak(sys, blk, sw, out: dict, options: dict = BNB_OPTIONS) -> dict:
    """:func:`mubounds.bnb.bnb_at_peak` on the sweep ``sw`` (and on ω = 0 when the DC bound is above the goal)
    when the peak's gap ``upper/lower − 1`` exceeds ``rtol``: the tightened bounds, the gap before and after,
    the frequencies branched on (each with its status, nodes and seconds) and whether every branch-and-bound
    certificate re-checks. ``upper`` is the largest certified bound over the grid, the refined peak and
    ω = 0, ``lower`` a checked Δ's."""
    from mubounds.bnb import bnb_at_peak

    up, lo = float(out["upper"]), float(out["lower"])
    before = up / lo - 1 if lo > 0 else math.inf
    res = {"upper": up, "lower": lo, "gap_before": before, "gap": before, "status": "not needed",
           "points": [], "seconds": 0.0, "verified": True, "options": dict(options)}
    if before <= options["rtol"]:
        return res
    pk = bnb_at_peak(sys, blk, sw, extra={0.0: float(out["dc_upper"])},
                     known_lower=(float(out["dc_lower"]), 0.0), **options)
    after = pk.gap
    res.update(upper=pk.upper, lower=pk.lower, omega=pk.upper_omega, lower_omega=pk.lower_omega, gap=after,
               status="converged" if after <= options["rtol"] else "budget reached",
               points=[{"omega": w, "upper": r.upper, "lower": r.lower, "status": r.status.name, "nodes": r.nodes,
                        "seconds": r.elapsed} for w, r in sorted(pk.points.items())],
               seconds=pk.elapsed, verified=bool(pk.verify()))
    return res


def _plot_bands(ax, bands: np.ndarray, w: np.ndarray, col) -> None:
    """The whole-axis certificate as steps: each interval's level over its ω range (clipped to the plot)."""
    for a, b, lev in bands:
        a, b = max(a, w[0]), min(b, w[-1])
        if b > a:
            ax.plot([a, b], [lev, lev], color=col, lw=2.4, alpha=0.35, solid_capstyle="butt")


def plot_case(kind: str, case: str, results: dict, path: Path) -> Path:
    """The guide's figure for one case: every controller's upper (solid) and lower (dotted) bound, the
    whole-axis certified bound as pale steps, the values at ω = 0 on the strip left of the log axis, the
    1–50 rad/s band; the legend (below) gives each peak. k_h_resynth is left out on the original case
    (it is k_h there)."""
    from matplotlib.lines import Line2D

    from .figures import bound_handles, dc_handles, freq_range, mu_dc_marks, mu_lines
    from .metrics import REF

    fig = plots.blank((7.5, 4.9))
    strip, ax = plots.dc_axes(fig, fig.add_gridspec(1, 1)[0, 0])
    names = plots.drawn(controller_order(results), case)
    lower = kind != "np"  # σ̄ is exact
    hs = []
    for name in names:
        r = results[name]
        mu_lines(ax, r, name, lower=lower)
        bands = (r.get("certified") or {}).get("bands")
        if bands is not None and len(bands):
            _plot_bands(ax, np.asarray(bands, float), np.asarray(r["curve"]["omega"], float), plots.color(name))
        at = "ω = 0" if float(r["omega"]) == 0 else f"{float(r['omega']):.3g} rad/s"
        hs.append(Line2D([], [], color=plots.color(name), lw=2,
                         label=f"{name}: peak {float(r['upper']):.4g} at {at}"))
    mu_dc_marks(strip, [(results[n], n, REF) for n in names], lower=lower)
    plots.freq_axis(ax, xlim=freq_range([results[n] for n in names]))
    plots.log_floor(ax)
    plots.unity(ax)
    plots.unity(strip)
    strip.set_ylabel(plots.YLABELS[kind])
    ax.set_title(f"{plots.TITLES[kind]}, case {case}", loc="left")
    hs += (bound_handles() if lower else []) + [Line2D([], [], color="0.5", lw=2.4, alpha=0.5,
                                                       label="certified for all ω")] + dc_handles(lower)
    plots.legend_below(fig, plots.handles(band=True, one=True, extra=hs), ncol=3)
    return plots.save(fig, path)


# --------------------------------------------------------------------------------------------------
# the four tests as runnable analyses

@dataclass(frozen=True)
class FrequencyAnalysis:
    """One frequency-domain test of the study as a runnable analysis (the contract of
    :data:`experiments.common.ANALYSES`): ``key`` (``np``, ``rs_complex``, ``rs_real`` or ``rp``), ``title``
    (the command line's description) and ``computation(case, controller, settings) -> dict``
    (:func:`compute_np`, or :func:`compute_mu` with the key: :meth:`of`)."""

    key: str
    title: str
    computation: Callable[[str, str, Settings], dict]

    def __post_init__(self):
        if self.key not in MU_ANALYSES:
            raise ValueError(f"unknown frequency-domain test {self.key!r}; choose from {', '.join(MU_ANALYSES)}")

    @classmethod
    def of(cls, key: str, title: str) -> FrequencyAnalysis:
        """The analysis ``key`` with its computation: :func:`compute_np` for ``np``, :func:`compute_mu`
        for the μ tests."""
        return cls(key, title, compute_np if key == "np" else functools.partial(compute_mu, key))

    def compute(self, case: str, controller: str, settings: Settings) -> dict:
        """The result for ``controller`` on ``case`` (a task of :func:`experiments.common.run_task`)."""
        return self.computation(case, controller, settings)

    def write_case(self, case: str, results: dict, out: Path, settings: Settings) -> list[Path]:
        """``out/<case>/<key>.json`` (:func:`experiments.store.write_results`) and ``out/<case>/<key>.png``
        (:func:`plot_case`) from ``{controller: result}``; returns both paths."""
        js = store.write_results(out, case, self.key, results, settings)
        png = plot_case(self.key, case, results, store.case_dir(out, case) / f"{self.key}.png")
        return [js, png]

    def main(self, argv=None) -> int:
        """``python -m <module> --out DIR …``: this test for every case and controller
        (:func:`experiments.common.analysis_main`)."""
        return analysis_main(self.key, argv, description=self.title)
