"""Matplotlib (Agg) helpers shared by every figure of the study.

* one colour per controller (:data:`COLORS`, :func:`color`), the same in every figure; k_h_resynth (k_h
  re-designed per case) is a lighter shade of k_h's blue and is left out where it is k_h
  (:func:`drawn`: the original case);
* one line style (and ω = 0 marker) per actuator case (:data:`CASE_STYLES`, :data:`CASE_MARKERS`), so
  that controller colour and case style combine (:func:`style`);
* the 1–50 rad/s band (:func:`band`), the line at 1 (:func:`unity`), a log frequency axis
  (:func:`freq_axis`);
* ω = 0, which a log axis cannot show: a narrow strip left of the frequency axes sharing its y axis
  (:func:`dc_axes`) with one marker per curve (:func:`dc_marks`);
* fonts sized for a figure of about 7.5 in printed at text width (:data:`STYLE`), :func:`save` at 150 dpi.
"""

from __future__ import annotations

from pathlib import Path

import matplotlib

__all__ = ["STYLE", "DPI", "COLORS", "OTHER", "CASE_STYLES", "CASE_MARKERS", "CASE_LABELS", "TITLES",
           "SHORT_TITLES", "YLABELS", "FREQ_LABEL", "BAND_STYLE", "UNITY_STYLE", "color", "style", "drawn",
           "band", "band_label", "unity", "log_labels", "freq_axis", "dc_axes", "log_floor", "dc_marks",
           "dc_values", "limit_divergent", "handles", "legend_below", "figure", "blank", "save"]

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
from matplotlib.lines import Line2D  # noqa: E402
from matplotlib.patches import Patch  # noqa: E402
from matplotlib.ticker import FuncFormatter  # noqa: E402

from .common import BAND, RESYNTH, num  # noqa: E402
from .metrics import REF  # noqa: E402

#: fonts ≥ 8 pt for figures of about 7.5 × 4–6 in (printed at ~16 cm: text width on A4)
STYLE = {"font.size": 9, "axes.titlesize": 9, "axes.labelsize": 9, "xtick.labelsize": 8,
         "ytick.labelsize": 8, "legend.fontsize": 8, "figure.titlesize": 10, "legend.framealpha": 0.9,
         "axes.grid": False, "savefig.dpi": 150, "figure.dpi": 100}
matplotlib.rcParams.update(STYLE)
DPI = 150

#: one colour per controller in every figure (Okabe–Ito, colour-blind safe); k_h_resynth: k_h's family
COLORS = {"k_h": "#0072B2", "k_h_resynth": "#56B4E9", "k_x": "#D55E00", "k_mu_complex": "#CC79A7",
          "k_mu": "#009E73"}
OTHER = "0.35"
#: line styles only (the colour says which controller): solid original, dashed no_delay, dash-dot slow
CASE_STYLES = {"original": {"ls": "-"}, "no_delay": {"ls": "--"}, "slow_actuators": {"ls": "-."}}
#: the marker of a case's value at ω = 0 (filled: upper bound, open: lower bound)
CASE_MARKERS = {"original": "o", "no_delay": "s", "slow_actuators": "^"}
CASE_LABELS = {"original": "original", "no_delay": "no delay", "slow_actuators": "slow actuators"}
TITLES = {"np": "Nominal performance (σ̄ of the 9×6 performance channel)",
          "rs_complex": "Robust stability, complex aero uncertainty (μ)",
          "rs_real": "Robust stability, real aero uncertainty (μ)",
          "rp": "Robust performance, real aero + 6×9 complex block (μ)"}
SHORT_TITLES = {"np": "nominal performance (σ̄)", "rs_complex": "robust stability, complex δ (μ)",
                "rs_real": "robust stability, real δ (μ)", "rp": "robust performance (μ)"}
YLABELS = {"np": "σ̄ (–)", "rs_complex": "μ (–)", "rs_real": "μ (–)", "rp": "μ (–)"}
FREQ_LABEL = "frequency ω (rad/s)"
BAND_STYLE = {"color": "0.88", "lw": 0, "zorder": 0}
#: the line at 1: grey and solid (dashes and dots mark the cases and the lower bounds)
UNITY_STYLE = {"color": "0.45", "lw": 1.0, "ls": "-", "zorder": 1}


def color(name: str) -> str:
    """The controller's colour (the same in every figure)."""
    return COLORS.get(name, OTHER)


def style(name: str, case: str = REF) -> dict:
    """Line colour of the controller and line style of the case."""
    return {"color": color(name), **CASE_STYLES.get(case, {"ls": ":"})}


def drawn(names, case: str) -> list[str]:
    """The controllers worth a curve on ``case``: k_h_resynth is left out on the original case, where it
    is k_h (its curves would sit exactly on top of k_h's)."""
    return [n for n in names if not (n == RESYNTH and case == REF)]


def band(ax, label: bool = False) -> None:
    """Shade the 1–50 rad/s band (where the actuator cases differ)."""
    ax.axvspan(*BAND, **BAND_STYLE, label=band_label() if label else None)


def band_label() -> str:
    return f"{BAND[0]:g}–{BAND[1]:g} rad/s band"


def unity(ax, label: bool = False) -> None:
    """The line at 1 (μ = 1: the robustness limit; wcperf = 1: the performance specification)."""
    ax.axhline(1.0, **UNITY_STYLE, label="1" if label else None)


def log_labels(axis) -> None:
    """Plain numbers on a log axis (``axis``: ``ax.yaxis`` or ``ax.xaxis``): the decades, and 2 and 5 × a
    decade when the axis spans less than 1.5 decades (so that a narrow range still has labels)."""
    axis.set_major_formatter(FuncFormatter(lambda v, _: f"{v:g}"))

    def minor(v, _):
        lo, hi = axis.get_view_interval()
        if not (v > 0 and lo > 0) or np.log10(hi / lo) > 1.5:
            return ""
        return f"{v:g}" if round(v / 10.0 ** np.floor(np.log10(v) + 1e-9)) in (2, 5) else ""

    axis.set_minor_formatter(FuncFormatter(minor))


def freq_axis(ax, xlim=None, label: bool = True, ylog: bool = True) -> None:
    """Log frequency axis (with the band shaded and a grid), log y unless ``ylog`` is False."""
    ax.set_xscale("log")
    if ylog:
        ax.set_yscale("log")
        log_labels(ax.yaxis)
    band(ax)
    if xlim is not None:
        ax.set_xlim(*xlim)
    if label:
        ax.set_xlabel(FREQ_LABEL)
    ax.grid(True, which="major", alpha=0.35, lw=0.6)
    ax.grid(True, which="minor", alpha=0.12, lw=0.5)


def dc_axes(fig, spec, sharex=None, width: float = 0.4, gap: float = 0.12):
    """``(strip, ax)`` in the subplot spec ``spec``: the frequency axes ``ax`` and, left of it, a narrow
    strip (about ``width`` in wide, ``gap`` in apart) sharing its y axis, for the values at ω = 0 (x tick
    "0"; the y tick labels and the y label go on the strip)."""
    ax = fig.add_subplot(spec, sharex=sharex)
    inches = spec.get_position(fig).width * fig.get_figwidth()  # before layout: about the axes' width
    w, g = width / inches, gap / inches
    strip = ax.inset_axes([-w - g, 0.0, w, 1.0], sharey=ax)
    strip.set_xlim(-1.0, 1.0)
    strip.set_xticks([0.0], ["0"])
    strip.tick_params(axis="x", length=0)
    strip.grid(True, axis="y", which="major", alpha=0.35, lw=0.6)
    strip.spines["right"].set_linestyle((0, (2, 2)))
    ax.spines["left"].set_linestyle((0, (2, 2)))
    ax.tick_params(axis="y", which="both", labelleft=False)
    return strip, ax


def log_floor(ax, decades: float = 3.5) -> None:
    """Limit a log y axis to ``decades`` below its top (values far below the peaks say nothing), 1 kept
    in view (call it when the curves are drawn)."""
    lo, hi = ax.get_ylim()
    hi = max(hi, 1.25)
    ax.set_ylim(max(lo, hi * 10.0 ** -decades), hi)


def dc_marks(strip, marks) -> list:
    """The values at ω = 0 on the strip: one slot per ``(colour, marker, upper, lower)``, spread across the
    strip's width in the given order (equal values of different curves stay distinguishable); the upper
    value a filled marker, the lower (``None``: not drawn) an open ring around it. Non-finite values are
    skipped. Returns the marker lines."""
    marks = [m for m in marks if np.isfinite(num(m[2]))]
    xs = np.linspace(-0.7, 0.7, len(marks)) if len(marks) > 1 else [0.0]
    out = []
    for x, (col, mk, up, lo) in zip(xs, marks):
        out += strip.plot([x], [num(up)], ls="none", marker=mk, ms=4, color=col, zorder=4, clip_on=False)
        if lo is not None and np.isfinite(num(lo)):
            out += strip.plot([x], [num(lo)], ls="none", marker=mk, ms=6.5, mew=1.0, color=col, mfc="none",
                              zorder=4, clip_on=False)
    return out


def dc_values(res: dict) -> tuple[float, float] | None:
    """``(upper, lower)`` at ω = 0 of an analysis result (``dc_upper``/``dc_lower`` of the μ analyses,
    ``dc`` of nominal performance), None if the result has none."""
    if "dc_upper" in res:
        return num(res["dc_upper"]), num(res.get("dc_lower", np.nan))
    if "dc" in res:
        return num(res["dc"]), num(res["dc"])
    return None


def limit_divergent(ax, nominal, perturbed, factor: float = 50.0) -> bool:
    """If the perturbed response diverges (non-finite, or more than ``factor`` × the nominal peak), limit
    the y axis to ±5 × the nominal peak and say so in the panel; True if it did."""
    nom = np.abs(np.asarray(nominal, float))
    nmax = float(np.nanmax(nom)) if nom.size and np.any(np.isfinite(nom)) else 0.0
    pm = np.abs(np.asarray(perturbed, float))
    if np.all(np.isfinite(pm)) and not (nmax > 0 and pm.size and np.nanmax(pm) > factor * nmax):
        return False
    lim = 5 * max(nmax, 1e-6)
    ax.set_ylim(-lim, lim)
    ax.text(0.98, 0.05, "perturbed response diverges", transform=ax.transAxes, ha="right", fontsize=8,
            color="0.2")
    return True


def handles(names=(), cases=(), band: bool = False, one: bool = False, extra=()) -> list:
    """Legend entries: controllers (their colour), cases (their line style, in black), the band, the line
    at 1, and ``extra`` (ready-made handles)."""
    hs = [Line2D([], [], color=color(n), lw=2.0, label=n) for n in names]
    hs += [Line2D([], [], color="k", lw=1.2, label=CASE_LABELS.get(c, c), **CASE_STYLES[c]) for c in cases]
    hs += list(extra)
    if band:
        hs.append(Patch(color=BAND_STYLE["color"], label=band_label()))
    if one:
        hs.append(Line2D([], [], **UNITY_STYLE, label="1"))
    return hs


def legend_below(fig, hs, ncol: int | None = None) -> None:
    """One legend for the whole figure, below the panels (it hides no curve)."""
    fig.legend(handles=hs, loc="outside lower center", ncol=ncol or min(len(hs), 4), frameon=False,
               handlelength=2.6, columnspacing=1.4)


def figure(nrows=1, ncols=1, **kw):
    """``(fig, axes)`` (axes a 2-d array), 7.5 in wide unless ``figsize`` is given, constrained layout."""
    kw.setdefault("figsize", (7.5, min(2.9 * nrows + 0.8, 9.5)))
    kw.setdefault("squeeze", False)
    kw.setdefault("layout", "constrained")
    return plt.subplots(nrows, ncols, **kw)


def blank(figsize=(7.5, 5.0)):
    """An empty figure with constrained layout (for grids of :func:`dc_axes` panels)."""
    return plt.figure(figsize=figsize, layout="constrained")


def save(fig, path: Path) -> Path:
    """Write ``fig`` as a PNG at :data:`DPI`, its size as designed (the layout engine keeps legends and
    titles inside), and close it."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    if fig.get_layout_engine() is None:
        fig.tight_layout()
    fig.savefig(path, dpi=DPI)
    plt.close(fig)
    return path
