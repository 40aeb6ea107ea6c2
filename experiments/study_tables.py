"""The study's complete numbers as tables: the report's appendix, ``tables.md`` and the CSV files beside
``summary.json`` (``peaks.csv``, ``changes.csv``, ``wcperf.csv``, ``steps.csv``), all from one
:class:`~experiments.findings.Findings`, plus the number formats the report uses."""

from __future__ import annotations

import csv
import math
from dataclasses import dataclass
from pathlib import Path

from .common import BAND, MU_ANALYSES, num
from .findings import Findings

__all__ = ["Table", "appendix_tables", "write_csv", "overview_markdown", "f4", "fw", "fp"]

TEST = {"np": "NP σ̄", "rs_complex": "RS complex μ", "rs_real": "RS real μ", "rp": "RP μ"}
STEP_KEYS = ("overshoot_pct", "settling_time", "peak_ny", "peak_ele_rate", "peak_rud_rate", "peak_ele_accel",
             "peak_rud_accel")


def f4(x, digits: int = 4) -> str:
    """``digits`` significant digits; one more within 0.1% of 1, where the fourth digit decides a test."""
    x = num(x)
    if math.isnan(x):
        return "–"
    if math.isinf(x):
        return "∞" if x > 0 else "−∞"
    if abs(abs(x) - 1.0) < 1e-3 and x != 1.0:
        digits += 1
    return f"{x:.{digits}g}"


def fw(w) -> str:
    """A frequency in rad/s (3 significant digits; ω = 0 as 0)."""
    w = num(w)
    return "–" if math.isnan(w) else "0" if w == 0 else f"{w:.3g}"


def fp(p, digits: int = 2) -> str:
    """A signed percentage."""
    p = num(p)
    if math.isnan(p):
        return "–"
    if round(p, digits) == 0:
        return f"{0:.{digits}f}%"  # no sign on a change that rounds away
    return f"{p:+.{digits}f}%".replace("-", "−")


@dataclass(frozen=True)
class Table:
    """One table: ``args`` = (caption, header, rows) for :meth:`~experiments.document.Doc.table`."""

    args: tuple
    note: str = ""


def _peak_rows(F: Findings, case: str) -> list:
    rows = []
    for n in F.controllers:
        for a in MU_ANALYSES:
            p = F.peak(case, n, a)
            if p is not None:
                rows.append([n, TEST[a], f4(p.lower), f4(p.upper), fw(p.omega), f4(p.axis_upper),
                             "–" if not math.isfinite(p.gap) else fp(100 * p.gap, 1).lstrip("+")])
    return rows


def _change_rows(F: Findings, case: str) -> list:
    e = F.effects[case]
    return [[p.controller, TEST[p.analysis], f"{f4(p.peak_from)} → {f4(p.peak_to)}", fp(p.peak_pct, 1),
             f"{fp(p.band_pct, 1)} ({fw(p.band_omega)})", fp(p.band_mean, 1)] for p in e.pairs]


def _wc_rows(F: Findings, alphas) -> list:
    rows = []
    for c in F.cases:
        for n in F.controllers:
            w = F.wc(c, n)
            if w is not None:
                rows.append([c, n] + [f"{f4(w.at(a)[1], 3)}–{f4(w.at(a)[0], 3)}" for a in alphas])
    return rows


def appendix_tables(F: Findings) -> list[Table]:
    """The complete per-pair numbers, one legible table per case and topic."""
    out = []
    for c in F.cases:
        out.append(Table((f"Case {c}: every test's peak. Lower bound (a destabilising Δ), upper bound on the grid "
                          "(after branch and bound where it ran), its frequency, the upper bound certified for "
                          "every ω ∈ [0, ∞], and the relative gap.",
                          ["controller", "test", "lower", "upper", "ω (rad/s)", "all ω", "gap"], _peak_rows(F, c))))
    for c in F.effects:
        out.append(Table((f"{c} against the original case: the peak of the LMI upper-bound curve on the grid "
                          f"(original → {c}; before branch and bound), its change, the largest change of the curve in {BAND[0]:g}–{BAND[1]:g} rad/s where the curve is at least "
                          "0.1 of its peak (at ω, rad/s), and the mean change there.",
                          ["controller", "test", "peak", "change", "largest in band (ω)", "band mean"],
                          _change_rows(F, c))))
    alphas = sorted({a for w in F.worst.values() for a in w.alpha})
    for part in (alphas[: (len(alphas) + 1) // 2], alphas[(len(alphas) + 1) // 2:]):
        if part:
            out.append(Table((f"Worst-case performance, lower–upper bound, at α = {', '.join(f'{a:g}' for a in part)}.",
                              ["case", "controller"] + [f"α = {a:g}" for a in part], _wc_rows(F, part)),
                             "∞: a real perturbation of that size destabilises the loop."))
    rows = []
    for (c, n), s in F.steps.items():
        rows.append([c, n] + [f"{f4(s.nominal[k], 3)} / {f4(s.perturbed[k], 3)}" for k in STEP_KEYS[:2]]
                    + [f"{f4(s.nominal[k], 3)} / {f4(s.perturbed[k], 3)}" for k in ("peak_ele_rate", "peak_rud_accel")])
    if rows:
        out.append(Table(("The 0.5 rad bank-angle step, nominal / with the worst-case Δ found.",
                          ["case", "controller", "overshoot (%)", "settling (s)", "elevon rate (rad/s)",
                           "rudder accel. (rad/s²)"], rows),
                         "–: no settling to 2% within the simulated time."))
    return out


def write_csv(F: Findings, out: Path) -> list[Path]:
    """``peaks.csv``, ``changes.csv``, ``wcperf.csv`` and ``steps.csv`` in ``out`` (full precision)."""
    out = Path(out)
    files = {
        "peaks.csv": (["case", "controller", "test", "lower", "upper", "omega", "lower_omega", "axis_upper",
                       "branch_and_bound"],
                      [[p.case, p.controller, p.analysis, p.lower, p.upper, p.omega, p.lower_omega, p.axis_upper,
                        p.tightened] for p in F.peaks.values()]),
        "changes.csv": (["case", "controller", "test", "peak_original", "peak_case", "omega_original", "omega_case",
                         "peak_change_pct", "band_largest_change_pct", "band_largest_omega", "band_mean_change_pct"],
                        [[c, p.controller, p.analysis, p.peak_from, p.peak_to, p.omega_from, p.omega_to, p.peak_pct,
                          p.band_pct, p.band_omega, p.band_mean] for c, e in F.effects.items() for p in e.pairs]),
        "wcperf.csv": (["case", "controller", "alpha", "lower", "upper"],
                       [[w.case, w.controller, a, lo, u] for w in F.worst.values()
                        for a, u, lo in zip(w.alpha, w.upper, w.lower)]),
        "steps.csv": (["case", "controller", "response"] + list(STEP_KEYS),
                      [[s.case, s.controller, lab] + [getattr(s, lab).get(k, math.nan) for k in STEP_KEYS]
                       for s in F.steps.values() for lab in ("nominal", "perturbed")]),
    }
    paths = []
    for name, (head, rows) in files.items():
        p = out / name
        with p.open("w", newline="") as fh:
            wr = csv.writer(fh)
            wr.writerow(head)
            wr.writerows(rows)
        paths.append(p)
    return paths


def overview_markdown(F: Findings) -> str:
    """One Markdown table of every case and controller: the four tests' upper bounds and wc(1) (the CLI's
    closing printout)."""
    head = ["case", "controller"] + [TEST[a] for a in MU_ANALYSES] + ["wc(1)"]
    lines = ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    for c in F.cases:
        for n in F.controllers:
            ps = [F.peak(c, n, a) for a in MU_ANALYSES]
            if any(ps):
                w = F.wc(c, n)
                cells = [c, n] + ["–" if p is None else f4(p.upper) for p in ps] + ["–" if w is None else f4(w.at(1.0)[0])]
                lines.append("| " + " | ".join(cells) + " |")
    return "\n".join(lines)
