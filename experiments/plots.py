"""Matplotlib (Agg) helpers shared by the experiment figures: colours per controller, line styles per
case, the 1–50 rad/s band, saving."""

from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402

from .common import BAND  # noqa: E402

COLORS = {"k_h": "C0", "k_x": "C1", "k_mu": "C2", "k_h_resynth": "C3", "k_mu_complex": "C4"}
CASE_STYLES = {"original": dict(color="k", ls="-"), "no_delay": dict(color="C0", ls="--"),
               "slow_actuators": dict(color="C3", ls="-.")}
TITLES = {"np": "Nominal performance (σ̄ of the 9×6 performance channel)",
          "rs_complex": "Robust stability, complex aero uncertainty (μ)",
          "rs_real": "Robust stability, real aero uncertainty (μ)",
          "rp": "Robust performance, real aero + 6×9 complex block (μ)"}
YLABELS = {"np": "σ̄", "rs_complex": "μ", "rs_real": "μ", "rp": "μ"}


def color(name: str) -> str:
    return COLORS.get(name, "C7")


def band(ax, label: bool = False) -> None:
    ax.axvspan(*BAND, color="0.85", alpha=0.5, lw=0, zorder=0,
               label=f"{BAND[0]:g}–{BAND[1]:g} rad/s" if label else None)


def figure(nrows=1, ncols=1, **kw):
    kw.setdefault("figsize", (7.0 * min(ncols, 2) ** 0.8, 4.2 * nrows ** 0.85))
    kw.setdefault("squeeze", False)
    return plt.subplots(nrows, ncols, **kw)


def save(fig, path: Path) -> Path:
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path
