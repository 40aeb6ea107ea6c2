"""Worst-case performance degradation under real aero uncertainty (guide figure 7-41, ``wcperf``).

Bounds on ``wc(α) = sup_{|δ_i| ≤ α} ‖F_u(M, diag δ)‖_∞`` for α in ``--alphas`` on the grid
``0 ∪ logspace(-2, 2, --wcperf-points)`` (:func:`mubounds.wcperf.worst_case_performance`); ``inf`` where a
real perturbation of that size destabilises the loop. Every α > 0 is tightened by branch and bound on the
real parameters (:data:`BNB`: requested gap, leaf problems and seconds per α); each result stores the
achieved ``gap`` per α and, per α branched on, ``bnb`` (status, nodes, seconds, verified). The worst-case δ
(``|δ_i| ≤ α_max``) feeds the time responses (:mod:`experiments.time_response`).

``python -m experiments.performance_degradation --out DIR --cases ...`` writes ``DIR/<case>/wcperf.json``
and ``DIR/<case>/wcperf.png``.
"""

from __future__ import annotations

import math
import time
from pathlib import Path

import numpy as np
from matplotlib.lines import Line2D

from . import plots, store
from .common import WCPERF_LEVELS, Settings, analysis_main, closed_loop, controller, controller_order, num

__all__ = ["KEY", "BNB", "at_alpha", "compute", "plot_case", "write_case"]

KEY = "wcperf"
#: branch and bound of every α > 0 (mubounds.wcperf.worst_case_performance's tighten options)
BNB = {"rtol": 0.02, "max_nodes": 400, "time_limit": 10.0}


def at_alpha(res: dict, alpha: float) -> dict:
    """``{"alpha", "upper", "lower"}`` at the listed α nearest to ``alpha`` (NaN if none)."""
    al = np.asarray(res.get("alpha", []), float)
    if al.size == 0:
        return {"alpha": alpha, "upper": math.nan, "lower": math.nan}
    j = int(np.argmin(np.abs(al - alpha)))
    gap = res.get("gap")
    out = {"alpha": float(al[j]), "upper": num(res["upper"][j]), "lower": num(res["lower"][j])}
    if gap is not None:
        out["gap"] = num(gap[j])
    return out


def compute(case, name, settings: Settings) -> dict:
    """wcperf of controller ``name`` on ``case``: the bounds per α (every α > 0 tightened by branch and
    bound, :data:`BNB`), the worst-case δ, where the loop is first destabilised or uncertified, and the
    bounds at :data:`experiments.common.WCPERF_LEVELS` (``at``)."""
    from mubounds.wcperf import worst_case_performance

    t0 = time.perf_counter()
    cl = closed_loop(case, name)
    w = settings.wcperf_omega()
    alphas = list(settings.alphas)
    wc = worst_case_performance(cl, 9, w, alphas, tighten=[a for a in alphas if a > 0], **BNB)
    lower = np.asarray(wc.lower, float)
    upper = np.asarray(wc.upper, float)
    destab = [float(a) for a, lo in zip(wc.alpha, lower) if not np.isfinite(lo)]
    unproven = [float(a) for a, up in zip(wc.alpha, upper) if not np.isfinite(up)]
    out = {"alpha": wc.alpha, "upper": upper, "lower": lower, "upper_omega": wc.upper_omega,
           "lower_omega": wc.lower_omega, "worst_delta": wc.worst_delta,
           "worst_delta_stable": bool(wc.worst_delta_stable),
           "destabilised_from_alpha": destab[0] if destab else None,
           "no_certificate_from_alpha": unproven[0] if unproven else None,
           "omega_grid": w, "controller_info": controller(name, case)[1], "gap": wc.gap,
           "bnb_options": dict(BNB), "certificates_verified": bool(wc.verify()),
           "bnb": {f"{a:g}": {"status": r.status.name, "nodes": r.nodes, "seconds": r.elapsed, "gap": r.gap,
                              "lower": r.lower, "upper": r.upper} for a, r in wc.tightened.items()}}
    out["at"] = {f"{a:g}": at_alpha(out, a) for a in WCPERF_LEVELS}
    a1 = out["at"]["1"]
    out["line"] = (f"wc(0.5) ≤ {out['at']['0.5']['upper']:.4g}, wc({a1['alpha']:g}) in "
                   f"[{a1['lower']:.4g}, {a1['upper']:.4g}] (gap {100 * a1['gap']:.2g}%)")
    out["seconds"] = time.perf_counter() - t0
    return out


def plot_case(case: str, results: dict, path: Path) -> Path:
    """wcperf bounds of every controller on one case versus α: upper bound (line with markers), lower
    bound (thin); ▲ at the top where the upper bound is ∞ (filled: a real δ of that size destabilises)."""
    from .figures import infinite_handles, wc_lines

    fig, ax = plots.figure(1, 1, figsize=(7.5, 4.2))
    ax = ax[0, 0]
    names = controller_order(results)
    for name in names:
        wc_lines(ax, results[name], name)
    ax.set_yscale("log")
    plots.log_labels(ax.yaxis)
    plots.unity(ax)
    ax.set_xlabel("size of the real aero perturbation α = max |δᵢ| (–)")
    ax.set_ylabel("worst-case performance (–)")
    ax.set_title(f"Performance degradation (wcperf), case {case}", loc="left")
    ax.grid(True, which="major", alpha=0.35, lw=0.6)
    extra = [Line2D([], [], color="k", lw=1.4, marker="o", ms=3.5, label="upper bound"),
             Line2D([], [], color="k", lw=0.7, label="lower bound")] + infinite_handles(results.values())
    plots.legend_below(fig, plots.handles(names, one=True, extra=extra), ncol=4)
    return plots.save(fig, path)


def write_case(case, results, out, settings):
    """``out/<case>/wcperf.json`` (:func:`experiments.store.write_results`) and ``out/<case>/wcperf.png``
    from ``{controller: result}``; returns both paths."""
    js = store.write_results(out, case, KEY, results, settings)
    return [js, plot_case(case, results, store.case_dir(out, case) / f"{KEY}.png")]


if __name__ == "__main__":
    raise SystemExit(analysis_main(KEY, description=__doc__.split("\n")[0]))
