"""Nominal and worst-case perturbed bank-angle step responses (guide figures 7-45/7-46, ``simgui``).

A 0.5 rad φ-command step, gust zero, sampled-data loop (plant 200 Hz, controller ZOH at 20 Hz:
:func:`shuttle.simulation.step_response`). The perturbed response uses the real worst-case perturbation of
size 1 found by wcperf for that controller and case (:mod:`experiments.performance_degradation`) when the
loop is stable with it; otherwise the seed's ``BADPERTZMU``. Plotted: φ, n_y, r − 0.037φ, φ − φ_ideal and
the elevon/rudder surface rates; metrics: overshoot, 2 % settling time, peaks of n_y, surface rates and
accelerations.

``python -m experiments.time_response --out DIR --cases ...`` runs wcperf first (for the worst δ), then
writes ``DIR/<case>/step.json`` and ``DIR/<case>/time_response_<controller>.png``.
"""

from __future__ import annotations

import dataclasses
import math
import time
from pathlib import Path

import numpy as np

from . import plots, store
from .common import Settings, analysis_main, closed_loop, controller, controller_order, perturbed_stable

__all__ = ["KEY", "SIGNALS", "PLOTTED", "JSON_DECIMATE", "choose_delta", "compute", "plot_controller",
           "write_case"]

KEY = "step"
SIGNALS = ("phi", "ny", "turn_err", "bank_err", "theta_ele_dot", "theta_rud_dot",
           "theta_ele", "theta_rud", "theta_ele_ddot", "theta_rud_ddot", "u_ele", "u_rud")
PLOTTED = (("phi", "φ (rad)"), ("ny", "n_y (ft/s²)"), ("turn_err", "r − 0.037φ (rad/s)"),
           ("bank_err", "φ − φ_ideal (rad)"), ("theta_ele_dot", "elevon rate (rad/s)"),
           ("theta_rud_dot", "rudder rate (rad/s)"))
JSON_DECIMATE = 4  # 200 Hz → 50 Hz in the JSON files (metrics use every sample)


def choose_delta(cl, wcperf: dict | None):
    """``(δ, source, stable)``: wcperf's worst δ scaled to size 1 if the loop is stable with it, else the
    seed's BADPERTZMU (its stability reported)."""
    from shuttle.simulation import BADPERTZMU

    notes = []
    if wcperf and wcperf.get("worst_delta") is not None:
        wd = np.asarray([float(x) for x in wcperf["worst_delta"]], float)
        amax = float(wcperf.get("alpha_max") or 1.0)
        if np.all(np.isfinite(wd)) and amax > 0 and np.any(wd != 0):
            v = np.where(wd >= 0, 1.0, -1.0)
            ok, m = perturbed_stable(cl, v)
            src = "wcperf worst-case δ" + ("" if amax == 1.0 else f" (signs at α = {amax:g}, scaled to size 1)")
            if ok:
                return v, src, True, m
            notes.append(f"{src} destabilises the loop (max Re pole {m:.3g})")
    d = np.array(BADPERTZMU, float)
    ok, m = perturbed_stable(cl, d)
    src = "seed BADPERTZMU" + (f" ({'; '.join(notes)})" if notes else " (no wcperf δ)")
    return d, src, ok, m


def compute(case, name, settings: Settings, wcperf=None) -> dict:
    """Nominal and perturbed step responses of controller ``name`` on ``case`` (δ from
    :func:`choose_delta` with the wcperf task's ``{"worst_delta", "alpha_max"}``): metrics (with the RMS
    surface rates and accelerations) and the sampled :data:`SIGNALS`."""
    from shuttle.simulation import step_metrics, step_response

    t0 = time.perf_counter()
    K, info = controller(name, case)
    cl = closed_loop(case, name)
    delta, source, stable, maxre = choose_delta(cl, wcperf)
    out = {"delta": delta, "delta_source": source, "perturbed_stable": stable, "perturbed_max_pole_real": maxre,
           "controller_info": info}
    for label, d in (("nominal", None), ("perturbed", delta)):
        with np.errstate(all="ignore"):
            r = step_response(K, case, d, t_final=settings.t_final)
            m = step_metrics(r)
        mets = dataclasses.asdict(m)
        for sig, key in (("theta_ele_dot", "rms_ele_rate"), ("theta_rud_dot", "rms_rud_rate"),
                         ("theta_ele_ddot", "rms_ele_accel"), ("theta_rud_ddot", "rms_rud_accel")):
            y = np.asarray(getattr(r, sig), float)
            mets[key] = float(np.sqrt(np.mean(y ** 2))) if y.size and np.all(np.isfinite(y)) else math.nan
        out[label] = {"metrics": mets,
                      "series": {"t": np.asarray(r.t, float), **{s: np.asarray(getattr(r, s), float)
                                                                for s in SIGNALS}}}
    nm, pm = out["nominal"]["metrics"], out["perturbed"]["metrics"]
    out["line"] = (f"overshoot {nm['overshoot_pct']:.3g}% / {pm['overshoot_pct']:.3g}%, settling "
                   f"{nm['settling_time']:.3g} / {pm['settling_time']:.3g} s (nominal / perturbed)")
    out["seconds"] = time.perf_counter() - t0
    return out


def _decimated(res: dict) -> dict:
    """``res`` with its time series kept at every :data:`JSON_DECIMATE`-th sample (for the JSON file)."""
    r = dict(res)
    for label in ("nominal", "perturbed"):
        if label in r:
            sub = dict(r[label])
            sub["series"] = {k: np.asarray(v)[::JSON_DECIMATE] for k, v in sub["series"].items()}
            r[label] = sub
    return r


def plot_controller(case: str, name: str, res: dict, path: Path) -> Path:
    """One controller's step response on one case: the :data:`PLOTTED` signals, nominal (solid) and
    perturbed (dotted) in the controller's colour, φ_ideal in grey; the perturbation and the overshoots
    in the title."""
    from .figures import ideal_bank, step_handles, step_lines

    fig, axes = plots.figure(3, 2, figsize=(7.5, 7.0), sharex=True)
    for ax, (sig, lab) in zip(axes.ravel(), PLOTTED):
        if sig == "phi":
            ideal_bank(ax, res)
        step_lines(ax, res, sig, name)
        ax.set_ylabel(lab)
        ax.grid(True, alpha=0.35, lw=0.6)
    for ax in axes[-1]:
        ax.set_xlabel("time t (s)")
    nm, pm = res["nominal"]["metrics"], res["perturbed"]["metrics"]
    fig.suptitle(f"{name}, case {case}: 0.5 rad bank-angle step; overshoot {nm['overshoot_pct']:.3g} % nominal, "
                 f"{pm['overshoot_pct']:.3g} % perturbed\nperturbation: {res['delta_source']}\n"
                 f"δ = {np.round(np.asarray(res['delta'], float), 2).tolist()}", fontsize=8)
    plots.legend_below(fig, plots.handles([name], extra=step_handles(ideal=True)), ncol=4)
    return plots.save(fig, path)


def write_case(case, results, out, settings):
    """``out/<case>/step.json`` (the series decimated, :func:`experiments.store.write_results`) and
    ``out/<case>/time_response_<controller>.png`` per controller; returns the paths."""
    d = store.case_dir(out, case)
    paths = [store.write_results(out, case, KEY, {n: _decimated(r) for n, r in results.items()}, settings)]
    for name in controller_order(results):
        paths.append(plot_controller(case, name, results[name], d / f"time_response_{name}.png"))
    return paths


if __name__ == "__main__":
    raise SystemExit(analysis_main(KEY, description=__doc__.split("\n")[0]))
