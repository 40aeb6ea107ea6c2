"""The study's figures across cases.

* :func:`report_figures`: the few figures the report shows, each chosen for one point (keys
  :data:`REPORT_FIGURES`), drawn at text width (7.5 in);
* the overlay figures ``compare_*.png`` (:func:`plot_mu_overlay`, :func:`plot_wcperf_overlay`,
  :func:`plot_time_overlay`): every controller, the three actuator cases by line style;
* the drawing shared with the per-case figures of :mod:`experiments.mu_analysis`,
  :mod:`experiments.performance_degradation` and :mod:`experiments.time_response` (:func:`mu_lines`,
  :func:`mu_dc_marks`, :func:`wc_lines`, :func:`step_lines`).

A controller has the same colour in every figure and a case the same line style (:mod:`experiments.plots`).
``data[case][analysis][controller]`` is what :func:`experiments.compare.load` returns.
"""

from __future__ import annotations

import logging
from pathlib import Path

import numpy as np
from matplotlib.lines import Line2D

from . import plots
from .common import CASE_NAMES, CONTROLLERS, MU_ANALYSES, controller_order
from .metrics import REF, SIGNIFICANT, curve, relative_change, values

__all__ = ["REPORT_FIGURES", "FREQ_RANGE", "CHANGE_ANALYSES", "PHASE_CHANGE_RANGE", "STEP_CONTROLLERS",
           "STEP_CASES", "STEP_SIGNALS", "controllers_with", "mu_lines", "mu_dc_marks", "dc_handles",
           "bound_handles", "freq_range", "change_lines", "change_limits", "change_panel",
           "change_handles", "dc_change", "wc_lines", "infinite_handles", "step_lines", "ideal_bank",
           "perturbed_label", "step_handles", "fig_original_mu", "fig_case_change", "actuator_responses",
           "fig_actuators", "fig_wcperf", "fig_step", "BUILDERS", "report_figure", "report_figures",
           "plot_mu_overlay", "plot_wcperf_overlay", "TIME_SIGNALS", "plot_time_overlay"]

logger = logging.getLogger(__name__)

#: the report's figures: key → file name
REPORT_FIGURES = {"original_mu": "fig_original_mu.png", "delay": "fig_delay.png", "slow": "fig_slow.png",
                  "actuators": "fig_actuators.png", "wcperf": "fig_wcperf.png", "step": "fig_step.png"}
#: the frequency range of the case-change figures (rad/s)
FREQ_RANGE = (1e-2, 1e3)
#: the analyses of the case-change figures (one column each)
CHANGE_ANALYSES = ("rp", "rs_real")
#: the controllers of the step-response figure and its columns
#: the y range of the actuator figure's phase-change row (deg): the band's values readable, the no-delay
#: curve leaves it above ~70 rad/s (the phase row above shows all of it)
PHASE_CHANGE_RANGE = (-25.0, 95.0)
STEP_CONTROLLERS = ("k_x", "k_mu_complex", "k_mu")
STEP_CASES = (REF, "slow_actuators")
STEP_SIGNALS = (("phi", "bank angle φ (rad)"), ("theta_ele_dot", "elevon rate (rad/s)"))


def controllers_with(data: dict, analysis: str) -> list[str]:
    """The controllers that have results of ``analysis`` in some case, in the study's order."""
    return controller_order({n for per in data.values() for n in per.get(analysis, {})})




# --------------------------------------------------------------------------------------------------
# drawing shared by the figures

def mu_lines(ax, res: dict, name: str, case: str = REF, lower: bool = True, lw: float = 1.5) -> None:
    """Upper bound (the case's line style) and, if ``lower``, the lower bound (thin, dotted) of one μ (or σ̄)
    result, in the controller's colour."""
    w, up, lo = curve(res)
    st = plots.style(name, case)
    ax.plot(w, up, lw=lw, **st)
    if lower:
        ax.plot(w, np.where(lo > 0, lo, np.nan), lw=0.9, ls=":", color=st["color"])


def mu_dc_marks(strip, items, lower: bool = True) -> list:
    """The values at ω = 0 of ``items`` = ``[(result, controller, case), ...]`` on the ω = 0 strip: upper
    bound filled, lower bound open (if ``lower``), in the controller's colour and the case's marker."""
    marks = []
    for res, name, case in items:
        dc = plots.dc_values(res)
        if dc is not None:
            marks.append((plots.color(name), plots.CASE_MARKERS.get(case, "o"), dc[0], dc[1] if lower else None))
    return plots.dc_marks(strip, marks)


def dc_handles(lower: bool = True, cases=(REF,)) -> list:
    """Legend entries for the ω = 0 markers."""
    def label(c):
        return "ω = 0" + (": upper" if lower else "") + ("" if len(cases) == 1 else f", {plots.CASE_LABELS[c]}")

    hs = [Line2D([], [], ls="none", marker=plots.CASE_MARKERS[c], color="k", ms=4.5, label=label(c)) for c in cases]
    if lower:
        hs.append(Line2D([], [], ls="none", marker=plots.CASE_MARKERS[cases[0]], color="k", mfc="none", ms=7,
                         label="ω = 0: lower"))
    return hs


def bound_handles(lower: bool = True) -> list:
    """Legend entries for upper (solid) and lower (dotted) bound curves."""
    hs = [Line2D([], [], color="k", lw=1.5, label="upper bound")]
    if lower:
        hs.append(Line2D([], [], color="k", lw=0.9, ls=":", label="lower bound"))
    return hs


def freq_range(results) -> tuple[float, float]:
    """The frequency range of the curves of ``results`` (rad/s)."""
    ws = [curve(r)[0] for r in results]
    return (min(float(w[0]) for w in ws), max(float(w[-1]) for w in ws)) if ws else FREQ_RANGE


def change_lines(ax, ref: dict, other: dict, name: str, case: str) -> tuple[float, float]:
    """The change of the upper curve, ``other`` vs ``ref``, in %: bold where the reference curve is at least
    :data:`~experiments.metrics.SIGNIFICANT` × its peak (where the change matters: the report's band
    statistics use those points), thin elsewhere. Returns the (min, max) of the bold part."""
    w, rel = relative_change(ref, other)
    _, u0, _ = curve(ref)
    sig = u0 >= SIGNIFICANT * np.nanmax(u0)
    st = plots.style(name, case)
    ax.plot(w, rel, lw=0.7, alpha=0.6, **st)
    ax.plot(w, np.where(sig, rel, np.nan), lw=1.4, **st)
    r = rel[sig & np.isfinite(rel)]
    return (float(r.min()), float(r.max())) if r.size else (0.0, 0.0)


def change_limits(ax, ranges) -> None:
    """y limits of a change panel: the bold parts of :func:`change_lines` (and 0), with a margin."""
    lo = min([0.0] + [r[0] for r in ranges])
    hi = max([0.0] + [r[1] for r in ranges])
    pad = 0.12 * (hi - lo) or 1.0
    ax.set_ylim(lo - pad, hi + pad)


def change_panel(ax, strip, pairs) -> None:
    """The change panel of ``pairs`` = ``[(ref, other, controller, case), ...]``: :func:`change_lines` on
    ``ax``, the change at ω = 0 on ``strip``, the line at 0, y limits covering the bold parts and ω = 0."""
    ranges, marks = [], []
    for ref, other, name, case in pairs:
        ranges.append(change_lines(ax, ref, other, name, case))
        d = dc_change(ref, other)
        marks.append((plots.color(name), plots.CASE_MARKERS.get(case, "o"), d, None))
        if np.isfinite(d):
            ranges.append((d, d))
    plots.dc_marks(strip, marks)
    change_limits(ax, ranges)
    for a in (ax, strip):
        a.axhline(0.0, color="0.3", lw=0.8)


def change_handles(case: str) -> list:
    """Legend entries for :func:`change_lines` (in the line style of ``case``)."""
    ls = plots.CASE_STYLES[case]["ls"]
    return [Line2D([], [], color="k", lw=1.4, ls=ls, label=f"change (μ ≥ {100 * SIGNIFICANT:g} % of peak)"),
            Line2D([], [], color="k", lw=0.7, ls=ls, alpha=0.6, label=f"change (μ < {100 * SIGNIFICANT:g} % of peak)")]


def dc_change(ref: dict, other: dict) -> float:
    """Relative change of the upper bound at ω = 0 in % (NaN if a value is missing)."""
    a, b = plots.dc_values(ref), plots.dc_values(other)
    if a is None or b is None or not a[0]:
        return np.nan
    return 100.0 * (b[0] - a[0]) / a[0]


def wc_lines(ax, res: dict, name: str, case: str = REF, lower: bool = True, marker: str = "o") -> None:
    """wcperf bounds versus α: upper (the case's line style, markers), lower (thin); an upper bound ∞ at
    the α where it is infinite as a triangle at the top of the axes (filled: a real δ of that size
    destabilises the loop, the lower bound is ∞ too; open: no finite certificate)."""
    al, up, lo = np.asarray(res["alpha"], float), values(res["upper"]), values(res["lower"])
    st = plots.style(name, case)
    ax.plot(al, np.where(np.isfinite(up), up, np.nan), marker=marker, ms=3.5, lw=1.4, **st)
    if lower:
        ax.plot(al, np.where(np.isfinite(lo), lo, np.nan), lw=0.7, alpha=0.8, **st)
    for a, lw in zip(al[~np.isfinite(up)], lo[~np.isfinite(up)]):
        ax.plot([a], [0.97], marker="^", ms=7, color=st["color"], mfc=st["color"] if not np.isfinite(lw) else
                "none", transform=ax.get_xaxis_transform(), clip_on=False, ls="none", zorder=5)


def infinite_handles(results) -> list:
    """Legend entries for the ∞ markers of :func:`wc_lines` present in ``results`` (wcperf results)."""
    kinds = set()
    for r in results:
        up, lo = values(r["upper"]), values(r["lower"])
        kinds.update("destab" if not np.isfinite(b) else "open" for a, b in zip(up, lo) if not np.isfinite(a))
    hs = []
    if "destab" in kinds:
        hs.append(Line2D([], [], ls="none", marker="^", color="k", ms=7, label="upper = ∞: destabilised"))
    if "open" in kinds:
        hs.append(Line2D([], [], ls="none", marker="^", color="k", mfc="none", ms=7,
                         label="upper = ∞: no certificate"))
    return hs


def step_lines(ax, res: dict, sig: str, name: str, ls: str = "-", perturbed: str = "dotted") -> None:
    """One signal of a step result in the controller's colour: nominal (line style ``ls``) and perturbed
    (``perturbed="dotted"``: dotted; ``"faint"``: style ``ls``, thin and pale); the axis limits keep the
    nominal response readable when the perturbed one diverges."""
    nom, per = res["nominal"]["series"], res["perturbed"]["series"]
    st = {"color": plots.color(name), "ls": ls}
    yn, yp = values(nom[sig]), values(per[sig])
    ax.plot(values(nom["t"]), yn, lw=1.4, **st)
    pst = {"color": st["color"], "ls": ":", "lw": 1.5} if perturbed == "dotted" else {**st, "lw": 0.9, "alpha": 0.45}
    with np.errstate(all="ignore"):
        ax.plot(values(per["t"]), yp, **pst)
    plots.limit_divergent(ax, yn, yp)


def ideal_bank(ax, res: dict) -> None:
    """φ_ideal = φ − (φ − φ_ideal): the ideal model's bank-angle response (thin grey)."""
    nom = res["nominal"]["series"]
    ax.plot(values(nom["t"]), values(nom["phi"]) - values(nom["bank_err"]), color="0.45", lw=0.9,
            ls=(0, (1, 1.5)), zorder=1)


def perturbed_label(results) -> str:
    """"perturbed (worst-case δ)" if every step result of ``results`` used wcperf's worst-case δ, else
    "perturbed" (the seed's BADPERTZMU stands in where that δ destabilises the loop)."""
    worst = all(str(r.get("delta_source", "")).startswith("wcperf worst-case") for r in results)
    return "perturbed (worst-case δ)" if worst else "perturbed"


def step_handles(perturbed: str = "dotted", ideal: bool = False, label: str = "perturbed") -> list:
    """Legend entries for :func:`step_lines` (``label``: the perturbed response's, see
    :func:`perturbed_label`) and :func:`ideal_bank`."""
    dotted = perturbed == "dotted"
    hs = [Line2D([], [], color="k", lw=1.4, label="nominal"),
          Line2D([], [], color="k", lw=1.5 if dotted else 0.9, ls=":" if dotted else "-",
                 alpha=1.0 if dotted else 0.45, label=label)]
    if ideal:
        hs.append(Line2D([], [], color="0.45", lw=0.9, ls=(0, (1, 1.5)), label="φ_ideal"))
    return hs


# --------------------------------------------------------------------------------------------------
# the report's figures

def fig_original_mu(data: dict):
    """The original case, 2×2 panels (nominal performance σ̄, complex and real robust stability μ, robust
    performance μ): each controller's upper bound (solid) and lower bound (dotted), the values at ω = 0 on
    a strip left of each log axis, the line at 1 and the 1–50 rad/s band. Point: which controller meets
    which requirement, and where in frequency (k_h's real-μ peaks sit at ω = 0)."""
    per = data.get(REF, {})
    present = [a for a in MU_ANALYSES if per.get(a)]
    if not present:
        return None
    fig = plots.blank((7.5, 6.6))
    gs = fig.add_gridspec(2, 2)
    names: list[str] = []
    for k, a in enumerate(MU_ANALYSES):
        res = per.get(a, {})
        strip, ax = plots.dc_axes(fig, gs[k // 2, k % 2])
        shown = plots.drawn(controller_order(res), REF)
        names += [n for n in shown if n not in names]
        lower = a != "np"  # σ̄ is exact: lower = upper
        for n in shown:
            mu_lines(ax, res[n], n, lower=lower)
        mu_dc_marks(strip, [(res[n], n, REF) for n in shown], lower=lower)
        plots.freq_axis(ax, xlim=freq_range(res.values()), label=k >= 2)
        plots.log_floor(ax)
        plots.unity(ax)
        plots.unity(strip)
        ax.set_title(plots.SHORT_TITLES[a], loc="left")
        strip.set_ylabel(plots.YLABELS[a])
    plots.legend_below(fig, plots.handles(controller_order(names), band=True, one=True,
                                          extra=bound_handles() + dc_handles()), ncol=5)
    return fig


def fig_case_change(data: dict, case: str, analyses=CHANGE_ANALYSES):
    """One column per analysis of ``analyses``. Top: the upper bound of each stored controller on the
    original case (solid) and on ``case`` (its line style), the values at ω = 0 on the strip. Bottom: the
    change of the upper curve, ``case`` vs original, in % (at ω = 0 on the strip). Point: where in
    frequency (the 1–50 rad/s band) the actuator change moves μ, by how much, and for which controller."""
    if REF not in data or case not in data:
        return None
    cols = [a for a in analyses if data[REF].get(a) and data[case].get(a)]
    if not cols:
        return None
    fig = plots.blank((7.5, 5.6) if len(cols) > 1 else (7.5, 5.2))
    gs = fig.add_gridspec(2, len(cols), height_ratios=[1.7, 1.0])
    names: list[str] = []
    for j, a in enumerate(cols):
        r0, r1 = data[REF][a], data[case][a]
        ctrl = [n for n in CONTROLLERS if n in r0 and n in r1]
        names += [n for n in ctrl if n not in names]
        top_s, top = plots.dc_axes(fig, gs[0, j])
        bot_s, bot = plots.dc_axes(fig, gs[1, j], sharex=top)
        for n in ctrl:
            for c, r in ((REF, r0), (case, r1)):
                mu_lines(top, r[n], n, c, lower=False)
        mu_dc_marks(top_s, [(r[n], n, c) for n in ctrl for c, r in ((REF, r0), (case, r1))], lower=False)
        change_panel(bot, bot_s, [(r0[n], r1[n], n, case) for n in ctrl])
        plots.freq_axis(top, xlim=FREQ_RANGE, label=False)
        plots.freq_axis(bot, xlim=FREQ_RANGE, ylog=False)
        plots.log_floor(top)
        top.tick_params(labelbottom=False)
        plots.unity(top)
        plots.unity(top_s)
        top.set_title(f"{plots.SHORT_TITLES[a]}, upper bound", loc="left")
        top_s.set_ylabel(plots.YLABELS[a])
        bot_s.set_ylabel("change vs\noriginal (%)")
    plots.legend_below(fig, plots.handles(names, cases=(REF, case), band=True, one=True,
                                          extra=dc_handles(lower=False, cases=(REF, case)) + change_handles(case)),
                       ncol=4)
    return fig


def actuator_responses(w: np.ndarray) -> dict:
    """``{case: {"elevon": θ/u, "rudder": θ/u}}`` (complex, at the frequencies ``w`` in rad/s): each
    actuator model's deflection output, the second-order delay all-pass included where the case has it."""
    from mubounds import frequency_response
    from shuttle.actuators import CASES

    return {c: {s: frequency_response(getattr(case, s).model(), w)[:, 0, 0] for s in ("elevon", "rudder")}
            for c, case in CASES.items()}


def fig_actuators(data: dict | None = None, w: np.ndarray | None = None):
    """Bode plot of the elevon and rudder actuator models θ/u for the three cases (the delay all-pass
    included): magnitude (dB), phase (deg) and the phase relative to the original case (deg), 0.1–1000
    rad/s, the 1–50 rad/s band shaded. Point: the mechanism — the delay removes phase (|θ/u| unchanged,
    it is all-pass) and the slower actuators add phase lag and move the resonance, in the band where
    the loops cross over."""
    w = np.logspace(-1, 3, 400) if w is None else np.asarray(w, float)
    resp = actuator_responses(w)
    fig, axes = plots.figure(3, 2, figsize=(7.5, 6.6), sharex=True, height_ratios=[1.0, 1.1, 0.9])
    phase = {c: {s: np.degrees(np.unwrap(np.angle(h))) for s, h in per.items()} for c, per in resp.items()}
    for j, s in enumerate(("elevon", "rudder")):
        mag, ph, dph = axes[:, j]
        for c in resp:
            st = {"color": "k", "lw": 1.3, **plots.CASE_STYLES[c]}
            mag.plot(w, 20 * np.log10(np.abs(resp[c][s])), **st)
            ph.plot(w, phase[c][s], **st)
            dph.plot(w, phase[c][s] - phase[REF][s], **st)
        for ax in axes[:, j]:
            plots.freq_axis(ax, xlim=(w[0], w[-1]), label=ax is dph, ylog=False)
        mag.set_title(f"{s} actuator θ/u", loc="left")
        mag.text(0.03, 0.07, "no delay: the same |θ/u| as\noriginal (the delay is all-pass)",
                 transform=mag.transAxes, fontsize=8, color="0.25")
        mag.set_yticks(np.arange(-80, 1, 20))
        ph.set_yticks(np.arange(-540, 1, 90))
        dph.set_ylim(*PHASE_CHANGE_RANGE)
    axes[0, 0].set_ylabel("magnitude (dB)")
    axes[1, 0].set_ylabel("phase (deg)")
    axes[2, 0].set_ylabel("phase − phase of\noriginal (deg)")
    plots.legend_below(fig, plots.handles(cases=list(resp), band=True), ncol=4)
    return fig


def fig_wcperf(data: dict):
    """Worst-case performance versus the size α of the real perturbation (upper bound: line with markers;
    lower bound: thin line). Left: every controller on the original case, log y, ▲ where the upper bound
    is ∞. Right: the controllers whose bound stays finite, the three cases by line style, linear y. Point:
    how fast each controller's worst-case performance degrades with α, where a real δ destabilises the
    loop, and how much the actuator case changes that."""
    wc = {c: data[c]["wcperf"] for c in CASE_NAMES if data.get(c, {}).get("wcperf")}
    if REF not in wc:
        return None
    fig, axes = plots.figure(1, 2, figsize=(7.5, 3.9))
    left, right = axes[0]
    names = controller_order(wc[REF])
    for n in names:
        wc_lines(left, wc[REF][n], n)
    finite = [n for n in controller_order({n for per in wc.values() for n in per}) if _finite_everywhere(wc, n)]
    for n in finite:
        for c, per in wc.items():
            if n in per:
                wc_lines(right, per[n], n, c, marker=plots.CASE_MARKERS[c])
    left.set_yscale("log")
    plots.log_labels(left.yaxis)
    left.set_title(f"{plots.CASE_LABELS[REF]} case, every controller", loc="left")
    off = [n for n in names if n not in finite]
    right.set_title("three cases" + (f" (without {', '.join(off)})" if off else ""), loc="left")
    for ax in (left, right):
        plots.unity(ax)
        ax.set_xlabel("size of the real perturbation α = max |δᵢ| (–)")
        ax.grid(True, which="major", alpha=0.35, lw=0.6)
        ax.set_xlim(-0.03, 1.03)
    left.set_ylabel("worst-case performance (–)")
    right.set_ylabel("worst-case performance (–)")
    cases = list(wc)
    case_hs = [Line2D([], [], color="k", marker=plots.CASE_MARKERS[c], ms=3.5, label=plots.CASE_LABELS[c],
                      **plots.CASE_STYLES[c]) for c in cases]
    extra = [Line2D([], [], color="k", lw=0.7, label="lower bound (thin)")] + infinite_handles(wc[REF].values())
    plots.legend_below(fig, plots.handles(names, one=True, extra=case_hs + extra), ncol=5)
    return fig


def _finite_everywhere(wc: dict, name: str) -> bool:
    return all(np.all(np.isfinite(values(per[name]["upper"]))) for per in wc.values() if name in per)


def fig_step(data: dict):
    """The 0.5 rad bank-angle step: bank angle φ and elevon rate of k_x, k_mu_complex and k_mu, nominal
    (solid) and with the worst-case real perturbation (dotted), the ideal model's φ in grey; columns: the
    original and the slow-actuator case. Point: what the slower actuators do to the response and
    to the surface rate it asks for, nominal and under each case's worst-case δ."""
    cols = [c for c in STEP_CASES if data.get(c, {}).get("step")]
    if not cols:
        return None
    fig, axes = plots.figure(len(STEP_SIGNALS), len(cols), figsize=(7.5, 5.2), sharex=True, sharey="row")
    names = []
    for j, c in enumerate(cols):
        res = data[c]["step"]
        shown = [n for n in STEP_CONTROLLERS if n in res]
        names += [n for n in shown if n not in names]
        for i, (sig, label) in enumerate(STEP_SIGNALS):
            ax = axes[i, j]
            if sig == "phi" and shown:
                ideal_bank(ax, res[shown[0]])
            for n in shown:
                step_lines(ax, res[n], sig, n)
            ax.grid(True, alpha=0.35, lw=0.6)
            if j == 0:
                ax.set_ylabel(label)
        axes[0, j].set_title(f"{plots.CASE_LABELS[c]} case", loc="left")
        axes[-1, j].set_xlabel("time t (s)")
    label = perturbed_label([data[c]["step"][n] for c in cols for n in names if n in data[c]["step"]])
    plots.legend_below(fig, plots.handles(names, extra=step_handles(ideal=True, label=label)), ncol=6)
    return fig


#: key → the function drawing that report figure from ``data``
BUILDERS = {"original_mu": fig_original_mu, "delay": lambda d: fig_case_change(d, "no_delay"),
            "slow": lambda d: fig_case_change(d, "slow_actuators"), "actuators": fig_actuators,
            "wcperf": fig_wcperf, "step": fig_step}


def report_figure(key: str, data: dict):
    """The matplotlib figure of report figure ``key`` (not saved), None if ``data`` lacks what it needs."""
    return BUILDERS[key](data)


def report_figures(data: dict, out: Path) -> dict[str, str]:
    """Write the report's figures (:data:`REPORT_FIGURES`) into ``out``; ``{key: file name}`` of those
    written (a figure whose data are missing is left out, with a log message)."""
    out = Path(out)
    written = {}
    for key, name in REPORT_FIGURES.items():
        fig = report_figure(key, data)
        if fig is None:
            logger.info("report figure %s: no data, not drawn", key)
            continue
        written[key] = plots.save(fig, out / name).name
    logger.info("report figures: %s", ", ".join(written.values()))
    return written


# --------------------------------------------------------------------------------------------------
# the overlay figures: every controller, the three cases

def plot_mu_overlay(data: dict, a: str, out: Path) -> Path | None:
    """One row per controller: left, the three cases' upper (case line style) and lower (dotted) bounds
    with the values at ω = 0 on the strip; right, the change of the upper curve vs original in %; the
    1–50 rad/s band shaded."""
    names = controllers_with(data, a)
    if not names:
        return None
    fig = plots.blank((7.5, 1.75 * len(names) + 1.1))
    gs = fig.add_gridspec(len(names), 2, width_ratios=[1.15, 1.0])
    cases = [c for c in CASE_NAMES if any(n in data.get(c, {}).get(a, {}) for n in names)]
    first = None
    for i, n in enumerate(names):
        strip, ax = plots.dc_axes(fig, gs[i, 0], sharex=first)
        dstrip, axd = plots.dc_axes(fig, gs[i, 1], sharex=first)
        first = first or ax
        ref = data.get(REF, {}).get(a, {}).get(n)
        runs = [(data[c][a][n], c) for c in cases if n in data[c].get(a, {})]
        for r, c in runs:
            mu_lines(ax, r, n, c, lower=a != "np", lw=1.3)
        mu_dc_marks(strip, [(r, n, c) for r, c in runs], lower=False)
        if ref is not None:
            change_panel(axd, dstrip, [(ref, r, n, c) for r, c in runs if c != REF])
        last = i == len(names) - 1
        plots.freq_axis(ax, xlim=freq_range([r for r, _ in runs]), label=last)
        plots.freq_axis(axd, label=last, ylog=False)
        plots.log_floor(ax)
        plots.unity(ax)
        plots.unity(strip)
        if not last:
            ax.tick_params(labelbottom=False)
            axd.tick_params(labelbottom=False)
        ax.set_title(n, loc="left", color=plots.color(n), fontweight="bold")
        strip.set_ylabel(plots.YLABELS[a])
        dstrip.set_ylabel("change (%)")
        if i == 0:
            axd.set_title("upper curve vs original", loc="left")
    fig.suptitle(plots.TITLES[a] + ": the three actuator cases")
    plots.legend_below(fig, plots.handles(cases=cases, band=True, one=True,
                                          extra=bound_handles(a != "np") + dc_handles(False, cases)
                                          + change_handles(REF)), ncol=4)
    return plots.save(fig, out / f"compare_{a}.png")


def plot_wcperf_overlay(data: dict, out: Path) -> Path | None:
    """One panel per controller: wcperf bounds versus α for the three cases (line style and marker)."""
    names = controllers_with(data, "wcperf")
    if not names:
        return None
    rows = (len(names) + 1) // 2
    fig, axes = plots.figure(rows, 2, figsize=(7.5, 2.7 * rows + 0.8), sharex=True)
    cases = [c for c in CASE_NAMES if data.get(c, {}).get("wcperf")]
    results = []
    for ax, n in zip(axes.ravel(), names):
        for c in cases:
            r = data[c]["wcperf"].get(n)
            if r is not None:
                wc_lines(ax, r, n, c, marker=plots.CASE_MARKERS[c])
                results.append(r)
        ax.set_yscale("log")
        plots.log_labels(ax.yaxis)
        plots.unity(ax)
        ax.grid(True, which="major", alpha=0.35, lw=0.6)
        ax.set_title(n, loc="left", color=plots.color(n), fontweight="bold")
    for ax in axes.ravel()[len(names):]:
        ax.set_visible(False)
    for ax in axes[:, 0]:
        ax.set_ylabel("worst-case performance (–)")
    for ax in axes.ravel()[max(len(names) - 2, 0):len(names)]:
        ax.set_xlabel("α = max |δᵢ| (–)")
        ax.tick_params(labelbottom=True)
    case_hs = [Line2D([], [], color="k", marker=plots.CASE_MARKERS[c], ms=3.5, label=plots.CASE_LABELS[c],
                      **plots.CASE_STYLES[c]) for c in cases]
    fig.suptitle("Performance degradation (wcperf): the three actuator cases")
    plots.legend_below(fig, case_hs + [Line2D([], [], color="k", lw=0.7, label="lower bound (thin)")]
                       + infinite_handles(results) + plots.handles(one=True), ncol=3)
    return plots.save(fig, out / "compare_wcperf.png")


#: the signals of the time-response overlay, with their axis labels
TIME_SIGNALS = (("phi", "φ (rad)"), ("ny", "n_y (ft/s²)"), ("turn_err", "r − 0.037φ (rad/s)"),
                ("bank_err", "φ − φ_ideal (rad)"), ("theta_ele_dot", "elevon rate (rad/s)"),
                ("theta_rud_dot", "rudder rate (rad/s)"), ("theta_ele_ddot", "elevon accel. (rad/s²)"),
                ("theta_rud_ddot", "rudder accel. (rad/s²)"))


def plot_time_overlay(data: dict, name: str, out: Path) -> Path | None:
    """Controller ``name``'s 0.5 rad bank-angle step in the three cases (line style): eight signals, the
    nominal response bold, the perturbed one (worst-case δ) thin and pale."""
    runs = {c: data[c]["step"][name] for c in CASE_NAMES if name in data.get(c, {}).get("step", {})}
    if not runs:
        return None
    fig, axes = plots.figure(4, 2, figsize=(7.5, 8.2), sharex=True)
    for ax, (s, lab) in zip(axes.ravel(), TIME_SIGNALS):
        for c, r in runs.items():
            step_lines(ax, r, s, name, ls=plots.CASE_STYLES[c]["ls"], perturbed="faint")
        ax.set_ylabel(lab)
        ax.grid(True, alpha=0.35, lw=0.6)
    for ax in axes[-1]:
        ax.set_xlabel("time t (s)")
    fig.suptitle(f"{name}: 0.5 rad bank-angle step, the three actuator cases", color=plots.color(name))
    plots.legend_below(fig, plots.handles(cases=list(runs))
                       + step_handles("faint", label=perturbed_label(runs.values())), ncol=5)
    return plots.save(fig, out / f"compare_time_{name}.png")
