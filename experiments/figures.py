"""The study's figures across cases: the overlay figures ``compare_*.png`` (one panel per controller,
the three actuator cases by line style) and the report figures (:func:`report_figures`)."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from . import plots
from .common import CASE_NAMES, controller_order, num
from .metrics import REF, curve


def controllers_with(data: dict, analysis: str) -> list[str]:
    """The controllers that have results of ``analysis`` in some case, in the study's order."""
    return controller_order({n for per in data.values() for n in per.get(analysis, {})})


def plot_mu_overlay(data: dict, a: str, out: Path) -> Path | None:
    """One column per controller: the three cases' curves (top) and their change vs original in % (bottom),
    the 1–50 rad/s band shaded."""
    names = controllers_with(data, a)
    if not names:
        return None
    fig, axes = plots.figure(2, len(names), figsize=(4.2 * len(names), 7.0), sharex=True)
    for j, n in enumerate(names):
        ax, axd = axes[0, j], axes[1, j]
        plots.band(ax, label=(j == 0))
        plots.band(axd)
        ref = data.get(REF, {}).get(a, {}).get(n)
        for c in CASE_NAMES:
            r = data.get(c, {}).get(a, {}).get(n)
            if r is None:
                continue
            w, u, lo = curve(r)
            st = plots.CASE_STYLES[c]
            ax.loglog(w, u, lw=1.4, label=f"{c}: {num(r['upper']):.4g} @ {num(r['omega']):.3g}", **st)
            if a != "np":
                ax.loglog(w, np.where(lo > 0, lo, np.nan), lw=0.7, alpha=0.6, color=st["color"], ls=":")
            if ref is not None and c != REF:
                w0, u0, _ = curve(ref)
                axd.semilogx(w, 100 * (u - u0) / u0, lw=1.2, **st, label=f"{c} vs original")
        ax.axhline(1.0, color="0.5", lw=0.7)
        ax.set_title(f"{n}", fontsize=10)
        ax.grid(True, which="both", alpha=0.3)
        ax.legend(fontsize=6.5, loc="lower left")
        axd.axhline(0, color="0.5", lw=0.7)
        axd.set_xlabel("frequency (rad/s)")
        axd.grid(True, which="both", alpha=0.3)
        if j == 0:
            ax.set_ylabel(plots.YLABELS[a] + " (upper solid, lower dotted)")
            axd.set_ylabel("change of the upper curve vs original (%)")
            axd.legend(fontsize=7)
    fig.suptitle(plots.TITLES[a] + ": the three actuator cases", fontsize=11)
    return plots.save(fig, out / f"compare_{a}.png")


def plot_wcperf_overlay(data: dict, out: Path) -> Path | None:
    names = controllers_with(data, "wcperf")
    if not names:
        return None
    fig, axes = plots.figure(1, len(names), figsize=(4.2 * len(names), 4.0))
    for j, n in enumerate(names):
        ax = axes[0, j]
        for c in CASE_NAMES:
            r = data.get(c, {}).get("wcperf", {}).get(n)
            if r is None:
                continue
            al = np.asarray(r["alpha"], float)
            up = np.array([num(x) for x in r["upper"]])
            lo = np.array([num(x) for x in r["lower"]])
            st = plots.CASE_STYLES[c]
            ax.semilogy(al, np.where(np.isfinite(up), up, np.nan), marker="o", ms=3, label=f"{c} upper", **st)
            ax.semilogy(al, np.where(np.isfinite(lo), lo, np.nan), marker="x", ms=4, lw=0.8, alpha=0.7,
                        color=st["color"], ls=":", label=f"{c} lower")
        ax.axhline(1.0, color="0.5", lw=0.7)
        ax.set_title(n, fontsize=10)
        ax.set_xlabel("α (max |δ_i|)")
        ax.grid(True, which="both", alpha=0.3)
        if j == 0:
            ax.set_ylabel("worst-case performance")
            ax.legend(fontsize=6.5)
    fig.suptitle("Performance degradation (wcperf): the three actuator cases", fontsize=11)
    return plots.save(fig, out / "compare_wcperf.png")


def plot_time_overlay(data: dict, name: str, out: Path) -> Path | None:
    sigs = (("phi", "φ (rad)"), ("ny", "n_y (ft/s²)"), ("turn_err", "r − 0.037φ (rad/s)"),
            ("bank_err", "φ − φ_ideal (rad)"), ("theta_ele_dot", "elevon rate (rad/s)"),
            ("theta_rud_dot", "rudder rate (rad/s)"), ("theta_ele_ddot", "elevon acceleration (rad/s²)"),
            ("theta_rud_ddot", "rudder acceleration (rad/s²)"))
    runs = {c: data[c]["step"][name] for c in CASE_NAMES if name in data.get(c, {}).get("step", {})}
    if not runs:
        return None
    fig, axes = plots.figure(4, 2, figsize=(10.5, 11), sharex=True)
    for ax, (s, lab) in zip(axes.ravel(), sigs):
        lim = 0.0
        for c, r in runs.items():
            st = plots.CASE_STYLES[c]
            nom = r["nominal"]["series"]
            t = np.asarray(nom["t"], float)
            y = np.array([num(v) for v in nom[s]])
            lim = max(lim, float(np.nanmax(np.abs(y))))
            ax.plot(t, y, lw=1.3, label=f"{c} nominal", **st)
            per = r["perturbed"]["series"]
            yp = np.array([num(v) for v in per[s]])
            ax.plot(np.asarray(per["t"], float), yp, lw=0.8, alpha=0.55, color=st["color"], ls=":",
                    label=f"{c} perturbed")
        ax.set_ylim(-1.3 * lim if s != "phi" else -0.05, 1.3 * lim if s != "phi" else 0.65)
        ax.set_ylabel(lab)
        ax.grid(True, alpha=0.3)
    for ax in axes[-1]:
        ax.set_xlabel("time (s)")
    axes[0, 0].legend(fontsize=6.5, ncol=2)
    fig.suptitle(f"{name}: 0.5 rad bank-angle step, the three actuator cases (nominal solid, perturbed dotted)",
                 fontsize=10)
    return plots.save(fig, out / f"compare_time_{name}.png")
