"""The study report (assignment format: title, introduction, effect of the delay, effect of the actuators'
damping and natural frequency, summary with comments and suggestions, references), worded from the
findings.

Every number comes from :mod:`experiments.findings` (itself computed from the per-case results); which
way a sentence goes ("lower", "rises", "proven") is decided from those numbers. Each section opens with
its conclusion; the complete per-pair numbers are in the appendix tables and the CSV files
(:mod:`experiments.study_tables`).
"""

from __future__ import annotations

import datetime as _dt
import math

from .common import BAND, MU_ANALYSES, RESYNTH
from .document import Doc
from .findings import Findings
from .metrics import REF
from .report_reproducibility import reproducibility_section, reproducibility_sentence
from .study_tables import TEST, appendix_tables, f4, fp, fw

__all__ = ["build", "REFERENCES", "FIGURE_ORDER"]

LONG = {"np": "nominal performance σ̄", "rs_complex": "complex robust-stability μ",
        "rs_real": "real robust-stability μ", "rp": "robust-performance μ"}
GUIDE = {"rp_k_mu": 1.22, "rp_k_x": 1.56, "rs_real_k_h": 0.66, "rp_k_h": 14.0, "rsc_k_mu": 0.99}
DESIGN = {"k_h": "H∞ design without the uncertainty channels (the guide's recipe)",
          "k_x": "complex D-K iteration for a reduced aero-uncertainty level (trade-off)",
          "k_mu_complex": "complex D-K iteration (aero parameters treated as complex)",
          "k_mu": "mixed μ-synthesis (real aero parameters) from k_mu_complex",
          RESYNTH: "k_h's H∞ design repeated on each case's plant"}
#: the report's figures (keys of experiments.figures.report_figures), in the order they appear
FIGURE_ORDER = ("original_mu", "wcperf", "actuators", "delay", "slow", "step")
REFERENCES = [
    "J. C. Doyle, K. Lenz and A. Packard, “Design examples using μ-synthesis: Space Shuttle lateral axis FCS "
    "during reentry,” in Modelling, Robustness and Sensitivity Reduction in Control Systems, NATO ASI Series "
    "F, vol. 34, Springer-Verlag, 1987.",
    "G. J. Balas, J. C. Doyle, K. Glover, A. Packard and R. Smith, μ-Analysis and Synthesis Toolbox (μ-Tools) "
    "User's Guide, The MathWorks / MUSYN Inc., 1991–2001 (chapter “Space Shuttle Robustness Analysis”).",
    "M. K. H. Fan, A. L. Tits and J. C. Doyle, “Robustness in the presence of mixed parametric uncertainty and "
    "unmodeled dynamics,” IEEE Transactions on Automatic Control, vol. 36, no. 1, pp. 25–38, 1991.",
    "A. Packard and J. C. Doyle, “The complex structured singular value,” Automatica, vol. 29, no. 1, "
    "pp. 71–109, 1993.",
    "P. M. Young and J. C. Doyle, “A lower bound for the mixed μ problem,” IEEE Transactions on Automatic "
    "Control, vol. 42, no. 1, pp. 123–128, 1997.",
    "P. M. Young, M. P. Newlin and J. C. Doyle, “μ analysis with real parametric uncertainty,” in Proc. 30th "
    "IEEE Conference on Decision and Control, pp. 1251–1256, 1991.",
]


def _names(xs) -> str:
    xs = list(xs)
    return xs[0] if len(xs) == 1 else ", ".join(xs[:-1]) + " and " + xs[-1] if xs else "none"


class _Figures:
    """Figure numbers known before the figures are placed, so the text can refer to them."""

    def __init__(self, figs: dict):
        self.files = {k: figs[k] for k in FIGURE_ORDER if k in figs}
        self.number = {k: i + 1 for i, k in enumerate(self.files)}

    def ref(self, key: str) -> str:
        return f" (Figure {self.number[key]})" if key in self.number else ""

    def place(self, doc: Doc, key: str, caption: str, width: float = 1.0) -> None:
        if key in self.files:
            doc.figure(self.files[key], caption, width)


# --------------------------------------------------------------------------------------------------
# 1. introduction and the original case

def _introduction(doc: Doc, F: Findings, st: dict, rep: dict) -> None:
    doc.h(1, "1. Introduction: the robustness problem")
    doc.p("The plant is the Space Shuttle's rigid-body lateral-directional model at Mach 0.9 (sideslip, roll "
          "rate, yaw rate, bank angle) driven through elevon and rudder actuators: second-order surface dynamics "
          "and, in the guide's model, a second-order all-pass approximation of the digital implementation delay. "
          "The controller must track bank-angle commands, keep lateral acceleration n_y and the turn-coordination "
          "error small, and do so without excessive surface rates and accelerations, against wind gusts and "
          "sensor noise. Nine aerodynamic coefficients are uncertain; each is its nominal value plus a real "
          "perturbation δ_i with |δ_i| ≤ 1, pulled out as Δ = diag(δ_1 … δ_9).")
    doc.p("Closing the loop with a controller K gives an 18×15 system M(s): channels 1–9 carry the uncertainty, "
          "channels 10–18 × 10–15 map the 6 normalised exogenous signals to the 9 weighted errors. Following the "
          "guide, four frequency-domain tests ask for a peak below 1: nominal performance (NP, σ̄ of the 9×6 "
          "performance channel), robust stability against complex and against real aero perturbations (RS, μ of "
          "the 9×9 channel with 9 complex or 9 real scalars) and robust performance (RP, μ of M with 9 real "
          "scalars and a 6×9 complex block). The worst-case performance wc(α) against real perturbations of size "
          "α and a 0.5 rad bank-angle step (sampled-data loop, controller at 20 Hz) complete the picture.")
    doc.p("Every upper bound is the D,G-scaling LMI bound of Fan, Tits and Doyle, recomputed from its scalings; "
          "every lower bound comes with a destabilising Δ whose I − MΔ is checked singular. The grid has "
          f"{st.get('points', '?')} log-spaced frequencies from {f4(st.get('wmin'))} to {f4(st.get('wmax'))} "
          "rad/s plus ω = 0 (real μ can peak exactly there); a whole-axis certificate then covers [0, ∞] with "
          "intervals on which one set of scalings proves the bound, so no peak hides between grid points, and "
          "where the real-parameter LMI leaves a gap above 1%, branch and bound on the real parameters narrows it "
          f"(largest remaining gap {100 * F.largest_gap:.1f}%). " + reproducibility_sentence(rep or {}))
    doc.table("The three actuator cases (assignment 3.1–3.3); ζ, ω in rad/s.",
              ["case", "delay approximation", "elevon ζ, ω", "rudder ζ, ω"], _case_rows(F))
    doc.table("The controllers: designed on the original case and analysed unchanged on every case, except "
              "k_h_resynth, which is re-designed per case.",
              ["controller", "design", "states"], [[n, DESIGN.get(n, ""), _order(F, n)] for n in F.controllers])


def _case_rows(F: Findings) -> list:
    from shuttle import CASES
    rows = []
    for c in F.cases:
        e, r = CASES[c].elevon, CASES[c].rudder
        rows.append([c, "yes" if e.delay else "no", f"{e.zeta:.3g}, {e.omega:.3g}", f"{r.zeta:.3g}, {r.omega:.3g}"])
    return rows


def _order(F: Findings, n: str) -> str:
    return str(F.orders.get(n, "–"))


def _original(doc: Doc, F: Findings, fg: _Figures) -> None:
    doc.h(2, "The original case: where the controllers stand")
    rp = {n: F.peak(REF, n, "rp") for n in F.stored if F.peak(REF, n, "rp")}
    if not rp:
        return
    best = min(rp.values(), key=lambda p: p.upper)
    others = sorted((p for p in rp.values() if p is not best), key=lambda p: p.upper)
    verdict = ("achieves robust performance" if best.proven_below_one else
               "misses robust performance by a hair" if best.lower < 1.0 + 0.01 and best.lower >= 1 else
               "comes closest to robust performance")
    txt = (f"On the guide's model {best.controller} {verdict}: its RP μ is at most {f4(best.axis_upper)} at "
           f"every frequency and at least {f4(best.lower)}{_lower_at(best)}")
    if best.fails:
        txt += ", so a real perturbation inside the unit ball degrades its performance beyond the specification"
    txt += (". The others reach " + _names(f"{f4(p.upper)} ({p.controller})" for p in others) + ".")
    doc.p(txt + _ranking_sentence(F))
    doc.table("Original case: certified upper bound of each test's peak, with the peak frequency in rad/s "
              "(lower bounds and whole-axis bounds in Appendix A).", ["controller"] + [TEST[a] for a in MU_ANALYSES],
              [[n] + [_cell(F.peak(REF, n, a)) for a in MU_ANALYSES] for n in F.stored])
    doc.table("Original case: worst-case performance at α = ½ and α = 1 (upper bound, with the gap to the lower "
              "bound), and the 0.5 rad step nominal / with the worst-case Δ found.",
              ["controller", "wc(½)", "wc(1)", "overshoot (%)", "settling (s)", "rudder accel. (rad/s²)"],
              [_wc_step_row(F, REF, n) for n in F.stored])
    fg.place(doc, "original_mu", "Original case: upper (solid) and lower (dotted) bounds of the four tests for "
                                 "each controller; the 1–50 rad/s band shaded; the values at ω = 0 on the strip "
                                 "at the left.")
    _guide(doc, F)
    w = [F.wc(REF, n) for n in F.stored if F.wc(REF, n)]
    if w:
        worst = [x for x in w if x.destabilised_from is not None]
        txt = ("The worst-case performance grows with the size α of the real perturbation" + fg.ref("wcperf"))
        if worst:
            txt += ("; " + _names(f"{x.controller} is destabilised from α = {f4(x.destabilised_from, 3)}"
                                  for x in worst))
        ok = [x for x in w if x.destabilised_from is None]
        if ok:
            txt += "; " + _names(f"{x.controller} stays below {f4(x.at(1.0)[0], 3)} at α = 1" for x in ok)
        doc.p(txt + ".")
    fg.place(doc, "wcperf", "Worst-case performance against real perturbations of size α (upper bound solid, "
                            "lower bound thin); the three cases.")


def _lower_at(p) -> str:
    return f" (Δ found at {fw(p.lower_omega)} rad/s)" if math.isfinite(p.lower_omega) else ""


def _cell(p) -> str:
    return "–" if p is None else f"{f4(p.upper)} ({fw(p.omega)})"


def _wc_step_row(F: Findings, c: str, n: str) -> list:
    w, s = F.wc(c, n), F.steps.get((c, n))
    row = [n]
    for a in (0.5, 1.0):
        if w is None:
            row.append("–")
            continue
        u, lo = w.at(a)
        row.append(f4(u) if not (math.isfinite(u) and lo > 0) else f"{f4(u)} ({fp(100 * (u / lo - 1), 1)})")
    if s:
        row += [f"{f4(s.nominal['overshoot_pct'], 3)} / {f4(s.perturbed['overshoot_pct'], 3)}",
                f"{f4(s.nominal['settling_time'], 3)} / {f4(s.perturbed['settling_time'], 3)}",
                f"{f4(s.nominal['peak_rud_accel'], 3)} / {f4(s.perturbed['peak_rud_accel'], 3)}"]
    else:
        row += ["–"] * 3
    return row


def _ranking_sentence(F: Findings) -> str:
    rsr = [F.peak(REF, n, "rs_real") for n in F.stored if F.peak(REF, n, "rs_real")]
    proven = [p.controller for p in rsr if p.proven_below_one]
    failed = [p for p in rsr if p.fails]
    txt = ""
    if proven:
        txt += f" Robust stability against the real aero uncertainty is proven for {_names(proven)}"
    if failed:
        txt += ("; " if txt else " ") + _names(
            f"{p.controller} is destabilised by a real Δ of size 1/{f4(p.lower)} = {f4(1 / p.lower, 3)}"
            + (" at ω = 0" if p.omega == 0 else f" at {fw(p.omega)} rad/s") for p in failed)
    return txt + "." if txt else ""


def _guide(doc: Doc, F: Findings) -> None:
    rows = []

    def add(label, guide, p):
        if p is not None:
            rows.append([label, guide, f"{f4(p.lower)}–{f4(p.upper)} at {fw(p.omega)}"])

    add("k_mu RP peak", f"{GUIDE['rp_k_mu']}", F.peak(REF, "k_mu", "rp"))
    add("k_x RP peak", f"{GUIDE['rp_k_x']}", F.peak(REF, "k_x", "rp"))
    add("k_h RP peak", f"≈ {GUIDE['rp_k_h']:g} (low frequency)", F.peak(REF, "k_h", "rp"))
    add("k_h real RS peak", f"≈ {GUIDE['rs_real_k_h']} (on the grid)", F.peak(REF, "k_h", "rs_real"))
    add("k_mu complex RS peak", f"≈ {GUIDE['rsc_k_mu']} (0.9 refined)", F.peak(REF, "k_mu", "rs_complex"))
    if not rows:
        return
    doc.table("The guide's published values and ours (original case): lower–upper bound at the peak frequency "
              "(rad/s).", ["quantity", "guide", "this study"], rows,
              note="The guide's k_x and k_mu are not published as data; ours are this project's designs, so only "
                   "the qualitative picture can agree.")
    kh = F.peak(REF, "k_h", "rs_real")
    grid = F.dc_sweep.get("k_h")
    if kh is not None and grid and kh.omega == 0:
        kr, mr = F.peak(REF, "k_h", "rp"), F.best(REF, "rp", [n for n in F.stored if n != "k_h"])
        kn, mn = F.peak(REF, "k_h", "np"), F.peak(REF, mr.controller, "np") if mr else None
        agree = []
        if kr and mr and kr.upper > 5 * mr.upper:
            agree.append(f"k_h, designed without the uncertainty, has by far the worst robust performance "
                         f"({f4(kr.upper)} against {f4(mr.upper)})")
        if kn and mn and mn.upper > kn.upper:
            agree.append(f"the μ designs pay for robustness with nominal performance ({mr.controller}'s NP σ̄ "
                         f"{f4(mn.upper)} against k_h's {f4(kn.upper)})")
        doc.p((f"As in the guide, {_names(agree)}. " if agree else "") + f"One difference "
              f"matters: on a grid starting at 0.01 rad/s k_h's real RS μ peaks at {f4(grid[0])}, close to the "
              f"guide's ≈ 0.66, but at ω = 0 it is {f4(kh.upper)}: a real pole crosses into the right half-plane "
              f"through s = 0 for a real perturbation of size {f4(1 / kh.lower, 3)}. Real μ is discontinuous at "
              f"ω = 0, and only evaluating it there reveals that k_h is not robustly stable.")


# --------------------------------------------------------------------------------------------------
# 2., 3. the actuator cases

def _lag(F: Findings, c: str, surface: str, w: float) -> float:
    p = F.phase(c, surface, w)
    return p.lag_deg if p else math.nan


def _delay_lag(F: Findings, w: float) -> float:
    p = F.phase(REF, "elevon", w)
    return p.delay_lag_deg if p else math.nan


def _effect_table(doc: Doc, F: Findings, c: str) -> None:
    e = F.effects[c]
    rows = []
    for n in F.controllers:
        cells = []
        for a in MU_ANALYSES:
            p = e.of(n, a)
            cells.append("–" if p is None else f"{fp(p.peak_pct, 1)} / {fp(p.band_pct, 1)}")
        if any(x != "–" for x in cells):
            rows.append([n] + cells)
    doc.table(f"{c} against the original case: change of each peak / largest change of the upper-bound curve "
              f"in the {BAND[0]:g}–{BAND[1]:g} rad/s band (where the curve is at least 0.1 of its peak), in %.",
              ["controller"] + [TEST[a] for a in MU_ANALYSES], rows)


def _span(lo: float, hi: float) -> str:
    return f"{fw(lo)} rad/s" if fw(lo) == fw(hi) else f"{fw(lo)}–{fw(hi)} rad/s"


def _band_clause(e, mu_designs) -> str:
    """'by a–b% (…), for most curves most at w1–w2 rad/s (largest: …)'."""
    lo, hi = e.band_range(mu_designs)
    top = e.largest_band_of(mu_designs)
    w1, w2 = e.where(mu_designs)
    where = f"; most curves change most at {_span(w1, w2)}" if math.isfinite(w1) else ""
    return (f"by {_pct_span([lo, hi])} in the {BAND[0]:g}–{BAND[1]:g} rad/s band (largest: the "
            f"{LONG[top.analysis]} of {top.controller}, {fp(top.band_pct, 1)} at {fw(top.band_omega)} rad/s){where}")


def _count(k: int, n: int) -> str:
    return "all" if k == n else "none" if k == 0 else f"{k}"


def _pct_span(v) -> str:
    lo, hi = f"{min(v):.0f}", f"{max(v):.0f}"
    return f"{lo}%" if lo == hi else f"{lo}–{hi}%"


def _db(x: float) -> str:
    return f"{x:+.2f} dB".replace("-", "−")


def _effect_section(doc: Doc, F: Findings, case: str, title: str):
    """The section's heading; the case's effects and the μ designs (``(None, [])`` when the case did not run)."""
    doc.h(1, title)
    e = F.effects.get(case)
    mu_designs = [n for n in F.stored if n != "k_h"]
    if e is None:
        doc.p(f"The case {case} was not part of this run.")
    elif e.largest_peak is None or e.largest_band_of(mu_designs) is None:
        doc.p(f"No peak or band change of {case} could be compared with the original case in this run.")
    return e, mu_designs


def _delay(doc: Doc, F: Findings, fg: _Figures) -> None:
    e, mu_designs = _effect_section(doc, F, "no_delay", "2. Effect of the actuator delay")
    if e is None or e.largest_peak is None or e.largest_band_of(mu_designs) is None:
        return
    lp = e.largest_peak
    nlow, nall = F.peaks_below(REF, BAND[0])
    npairs = sum(p.controller in mu_designs for p in e.pairs)
    nlower = e.count("lower", mu_designs)
    lag0, lag1 = _lag(F, "no_delay", "elevon", 10.0), _lag(F, REF, "elevon", 10.0)
    doc.p(f"Removing the delay approximation moves no peak by more than {abs(lp.peak_pct):.1f}% (the "
          f"{LONG[lp.analysis]} of {lp.controller}), but changes the curves of the μ designs "
          f"{_band_clause(e, mu_designs)}. Of their {npairs} curves {_count(nlower, npairs)} are lower over "
          f"the band on average and {_count(e.count('higher', mu_designs), npairs)} higher"
          + (": the delay costs robustness where the actuators act, not at the peaks." if nlower > npairs / 2 else "."))
    doc.p(f"The reason is in the phase{fg.ref('actuators')}. The delay approximation is an all-pass: it "
          f"changes no gain, only adds phase lag, {_delay_lag(F, 1.0):.1f}° at 1 rad/s, "
          f"{_delay_lag(F, 10.0):.0f}° at 10 rad/s, {_delay_lag(F, 14.0):.0f}° at the elevon's natural frequency "
          f"(14 rad/s) and {_delay_lag(F, 50.0):.0f}° at 50 rad/s. {nlow} of the {nall} peaks of the original "
          f"case lie below {BAND[0]:g} rad/s, where the extra lag is below {_delay_lag(F, 1.0):.1f}°, so they "
          f"cannot move. In the band the delay adds {(lag1 - lag0) / lag0:.0%} to the elevon's own lag "
          f"({lag0:.0f}° without, {lag1:.0f}° with it at 10 rad/s), where the curves of the μ designs are still "
          f"a sizeable fraction of their peaks, and they move with it{fg.ref('delay')}.")
    kh = e.band_range(["k_h"])
    if math.isfinite(kh[1]):
        doc.p(f"k_h hardly notices (its curves change by at most {kh[1]:.1f}% in the band): its robustness is "
              f"limited by peaks at low frequency, where the delay does nothing.")
    rp = F.peak("no_delay", "k_mu", "rp")
    rp0 = F.peak(REF, "k_mu", "rp")
    if rp is not None and rp0 is not None and rp.grid_below_one and not rp0.grid_below_one:
        doc.p(f"For k_mu this margin is the difference between failing and meeting robust performance on the "
              f"grid: without the delay its RP μ is at most {f4(rp.upper)} at every grid point (at least "
              f"{f4(rp.lower)}), against {f4(rp0.upper)} with it"
              + (f"; the whole-axis certificate ({f4(rp.axis_upper)}) does not yet prove it between grid points"
                 if not rp.proven_below_one else "; the whole-axis certificate proves it for every frequency")
              + ".")
    _effect_table(doc, F, "no_delay")
    fg.place(doc, "actuators", "Elevon and rudder actuator models u → θ, gain and phase, for the three cases; the "
                               "delay approximation adds phase lag only, the 90% actuators lag more near their "
                               "natural frequencies.")
    fg.place(doc, "delay", "Robust performance and real robust-stability μ (upper bounds) with (solid) and "
                           "without (dashed) the delay, and the relative change of each curve (thin where the "
                           "curve is below 0.1 of its peak); the 1–50 rad/s band shaded.")


def _slow(doc: Doc, F: Findings, fg: _Figures) -> None:
    e, mu_designs = _effect_section(doc, F, "slow_actuators", "3. Effect of the actuators' damping and natural frequency")
    if e is None or e.largest_band_of(mu_designs) is None:
        return
    moved = sorted(e.moved_peaks(2.0), key=lambda p: -abs(p.peak_pct))
    rest = [p for p in e.pairs if p not in moved and math.isfinite(p.peak_pct)]
    small = max((abs(p.peak_pct) for p in rest), default=0.0)
    txt = (f"With ζ and ω of both actuators at 90%, {len(rest)} of the {len(e.pairs)} peaks move by less than "
           f"{max(small, 0.1):.1f}%")
    if moved:
        txt += ("; the exceptions are " + _names(
            f"the {LONG[p.analysis]} of {p.controller} ({f4(p.peak_from)} → {f4(p.peak_to)}, {fp(p.peak_pct, 1)}"
            + (f", the peak now at {fw(p.omega_to)} rad/s" if abs(math.log10(max(p.omega_to, 1e-9) /
                                                                             max(p.omega_from, 1e-9))) > 0.3 else "")
            + ")" for p in moved))
    txt += f". The curves of the μ designs change {_band_clause(e, mu_designs)}."
    doc.p(txt)
    l1o, l1s = _lag(F, REF, "elevon", 1.0), _lag(F, "slow_actuators", "elevon", 1.0)
    l10o, l10s = _lag(F, REF, "elevon", 10.0), _lag(F, "slow_actuators", "elevon", 10.0)
    g10o, g10s = F.phase(REF, "elevon", 10.0), F.phase("slow_actuators", "elevon", 10.0)
    r1, r2 = e.where(mu_designs, "rise_omega")
    f1, f2 = e.where(mu_designs, "fall_omega")
    rise = max((p.rise for p in e.pairs if p.controller in mu_designs and math.isfinite(p.rise)), default=math.nan)
    fall = min((p.fall for p in e.pairs if p.controller in mu_designs and math.isfinite(p.fall)), default=math.nan)
    doc.p(f"Scaling ζ and ω by the same factor keeps 2ζ/ω, the slope of the phase at low frequency: at 1 rad/s "
          f"the elevon lags {l1o:.2f}° with the nominal and {l1s:.2f}° with the slower actuator, so the peaks "
          f"below 1 rad/s stay where they are{fg.ref('actuators')}. Near its natural frequency the slower, less "
          f"damped actuator lags more ({l10s:.0f}° against {l10o:.0f}° at 10 rad/s) and passes more gain "
          f"({_db(g10s.gain_db)} against {_db(g10o.gain_db)}), then rolls off earlier: the μ designs' curves "
          f"rise by up to {rise:.0f}% at {_span(r1, r2)} and fall by up to {abs(fall):.0f}% at {_span(f1, f2)}"
          f"{fg.ref('slow')}.")
    rp, rp0 = F.peak("slow_actuators", "k_mu", "rp"), F.peak(REF, "k_mu", "rp")
    p = e.of("k_mu", "rp")
    if rp is not None and rp0 is not None and p is not None and p in moved:
        doc.p(f"k_mu is the controller this hurts: mixed μ-synthesis flattened its RP curve against the original "
              f"actuators (at {fw(p.omega_to)} rad/s it was already {F.ref_level('k_mu', 'rp', p.omega_to):.1%} of its peak), "
              f"so the rise in the band becomes its new peak, {f4(rp.upper)} at {fw(rp.omega)} rad/s "
              f"(whole-axis {f4(rp.axis_upper)}). The price of optimising against one actuator model is "
              f"sensitivity to the actuator model.")
    _effect_table(doc, F, "slow_actuators")
    fg.place(doc, "slow", "Robust performance and real robust-stability μ (upper bounds) with the nominal "
                          "(solid) and the 90% actuators (dash-dot), and the relative change of each curve; the "
                          "1–50 rad/s band shaded.")


# --------------------------------------------------------------------------------------------------
# 4. summary

#: The recommendation rule for the implemented loop (issue: "the loop that flies").
FLIES_ALPHA, FLIES_ZETA = 1.0, 0.05


def _g(x, digits: int = 3) -> str:
    return "∞" if x is None else f"{x:.{digits}g}"


def _flies(doc: Doc, sd: dict) -> None:
    """The 20 Hz implementation: certified and found bounds per (case, controller), margins, implementations."""
    pairs = sd["pairs"]
    doc.h(2, "The loop that flies: the 20 Hz implementation")
    doc.p("Every μ value above is of the continuous analysis model, whose actuators carry the guide's all-pass "
          "“delay” (a 20 ms low-frequency lag). The Shuttle runs the controllers at 20 Hz: a zero-order hold "
          "delays by 25 ms and sampling folds everything above 62.8 rad/s. Here each stored controller runs as its "
          "Tustin emulation at 20 Hz on olsim with the all-pass and the hold (the guide's own simulation loop), and "
          "the nine aero parameters range over the box. α* is the largest box scale for which every δ gives a "
          "stable 20 Hz loop: its lower end is certified for every δ of the box by one μ test on the unit circle "
          "(the one-period matrix as an LFT in δ: its first-order part exact, its second-order remainder a full "
          "block on the parameter channel, bounded through Gramians; μ̄ = m at the box of the upper end proves "
          "the box scaled by 1/m), or by branch and bound on boxes where that proves more; its upper end is a "
          "destabilising δ whose loop was checked. ζ is the "
          "least damping of the modes above 1 rad/s over the box, found (checked δ) and certified where proved: "
          "the same LFT's μ bound on the boundary arcs of a union of disks centred on the real axis (each inside "
          "the region of damping above a target, one about z = 1 for the slow modes) keeps every eigenvalue of "
          "every δ inside it, and the certified ζ is the least damping of that region's points above 1 rad/s. "
          "The no_delay case is a loop without the digital implementation's delay, analysed with the hold "
          "only as it would fly.")
    rows = []
    for q in pairs:
        e0 = q["margins"]["nominal"]["20Hz"]["u_ele"]
        e1 = q["margins"]["least_damped"]["20Hz"]["u_ele"]
        rows.append([q["case"].replace("_", " "), q["controller"], f"{_g(q['alpha_lower'])}–{_g(q['alpha_upper'], 4)}",
                     f"{q['zeta_found']:.3f}", "–" if q["zeta_certified"] is None else f"{q['zeta_certified']:.3f}",
                     f"{_g(e0['gm_db'])} dB / {_g(e0['pm_deg'])}°", f"{_g(e1['gm_db'])} dB / {_g(e1['pm_deg'])}°",
                     f"{_g(q['margins']['nominal']['20Hz']['multiloop_disk_gm_db'])} dB"])
    doc.table("The 20 Hz loops (Tustin controllers): robust-stability margin α* (certified – destabilising), least "
              "damping above 1 rad/s over the box (found, certified), elevon margins nominal and at the least-damped "
              "δ, multiloop disk gain margin nominal.",
              ["case", "controller", "α*", "ζ found", "ζ cert.", "elevon GM/PM", "at worst δ", "disk GM"], rows,
              note=f"α* lower ends by the unit-circle μ test or by branch and bound (at most {sd.get('node_budget')} "
                   "boxes); “–” no certificate.")
    ok = [q for q in pairs if q["alpha_lower"] >= FLIES_ALPHA and (q["zeta_certified"] or -1) >= FLIES_ZETA]
    stable = [q for q in pairs if q not in ok and q["alpha_lower"] >= FLIES_ALPHA]
    fail = [q for q in pairs if q["alpha_upper"] is not None and q["alpha_upper"] < FLIES_ALPHA]
    weak = [q for q in pairs if q not in ok and q not in fail and q["zeta_found"] < FLIES_ZETA]
    best_lower = max((q["alpha_lower"] for q in pairs), default=0.0)
    pts = []
    if ok:
        pts.append("Certified robustly stable over the whole box with ζ ≥ 0.05 at 20 Hz (every δ of the box): "
                   + ", ".join(f"{q['controller']} ({q['case']}, α* ≥ {_g(q['alpha_lower'], 4)}, "
                               f"ζ ≥ {q['zeta_certified']:.3f}, found {q['zeta_found']:.3f})" for q in ok)
                   + ". By the rule of this report these can be recommended for flight.")
    if stable:
        pts.append("Certified robustly stable over the whole aero box at 20 Hz (every δ of the box, not samples), "
                   "damping not certified to 0.05 over it: "
                   + ", ".join(f"{q['controller']} ({q['case']}, α* ∈ [{_g(q['alpha_lower'], 4)}, "
                               f"{_g(q['alpha_upper'], 4)}], ζ certified "
                               + ("none" if q["zeta_certified"] is None else f"≥ {q['zeta_certified']:.3f}")
                               + f", found {q['zeta_found']:.3f})" for q in stable)
                   + ". The rule of this report (certified over the box, ζ ≥ 0.05) does not recommend these.")
    if not ok and not stable:
        pts.append(f"No stored controller's 20 Hz loop is certified robustly stable over the whole aero box: the "
                   f"certificates prove boxes up to α = {best_lower:.3g} of it. "
                   "By the rule of this report (certified over the box, ζ ≥ 0.05) none can be recommended for "
                   "flight yet; the verdicts below are on found δ only.")
    if fail:
        pts.append("Destabilised inside the box at 20 Hz (a checked δ): "
                   + ", ".join(f"{q['controller']} on {q['case']} at α = {_g(q['alpha_upper'], 4)}" for q in fail)
                   + ".")
    if weak:
        pts.append("Lightly damped at 20 Hz (ζ < 0.05 at a checked δ): "
                   + ", ".join(f"{q['controller']} on {q['case']} (ζ = {q['zeta_found']:.3f})" for q in weak) + ".")
    rest = [q for q in pairs if q not in ok and q not in stable and q not in fail and q not in weak]
    if rest:
        pts.append("Not contradicted by any δ found (stable to α ≥ 1, ζ ≥ 0.05 at the worst δ found), not "
                   "certified: " + ", ".join(f"{q['controller']} ({q['case']}, α* ≤ {_g(q['alpha_upper'], 4)}, "
                                             f"ζ {q['zeta_found']:.3f})" for q in rest) + ".")
    doc.bullets(pts)
    imp = [r for r in sd.get("implementations", []) if r["case"] == "original"]
    if imp:
        methods = sorted({(r["discretisation"], r["reading"]) for r in imp})
        names = sorted({r["controller"] for r in imp})
        look = {(r["controller"], r["discretisation"], r["reading"]): r for r in imp}
        rows = [[n] + [f"{look[(n, m, r)]['zeta_worst_found']:.4f}" if (n, m, r) in look else "–"
                       for m, r in methods] for n in names]
        doc.table("How much the verdict depends on the implementation (original case): least damping above 1 rad/s "
                  "at the worst δ found, per controller discretisation and reading of the implemented loop.",
                  ["controller"] + [f"{m}, {r.replace('_', ' ')}" for m, r in methods], rows,
                  note="guide: olsim with its all-pass plus the hold; hold only: the all-pass replaced by the hold. "
                       "Checked points, not certificates (decision 0017: Tustin).")


def _summary(doc: Doc, F: Findings, fg: _Figures, sampled: dict | None = None) -> None:
    doc.h(1, "4. Summary and comments")
    if sampled:
        _flies(doc, sampled)
        doc.p("On the continuous analysis model:")
    pts = []
    for c in F.cases:
        b = F.best(c, "rp", F.stored)
        if b:
            state = ("proven below 1 for every frequency" if b.proven_below_one else
                     "below 1 on the grid, not yet proven between grid points" if b.grid_below_one else
                     "not achieved")
            pts.append(f"{c}: the best robust performance is {b.controller}'s, RP μ ≤ {f4(b.upper)} "
                       f"({state}; lower bound {f4(b.lower)}).")
    for c, what in (("no_delay", "Removing the delay"), ("slow_actuators", "The 90% actuators")):
        e = F.effects.get(c)
        if e and e.largest_peak and e.largest_band:
            lp = e.largest_peak
            txt = (f"{what}: the curves in the {BAND[0]:g}–{BAND[1]:g} rad/s band move by up to "
                   f"{abs(e.largest_band.band_pct):.0f}%, the peaks by at most {abs(lp.peak_pct):.1f}%")
            txt += (": compare curves in the band, not peaks." if abs(lp.peak_pct) < 2 else
                    f" (the {LONG[lp.analysis]} of {lp.controller}), where a flat curve lets the band set the peak.")
            pts.append(txt)
    doc.bullets(pts)
    _step_paragraph(doc, F, fg)
    fg.place(doc, "step", "The 0.5 rad bank-angle step: bank angle and elevon rate, nominal (solid) and with the "
                          "worst-case Δ found for each case (dotted), on the original and the 90% actuators.")
    doc.p("Comments and suggestions (on the continuous analysis model; the 20 Hz loop: the section above):"
          if sampled else "Comments and suggestions:")
    doc.bullets(_suggestions(F))


def _step_paragraph(doc: Doc, F: Findings, fg: _Figures) -> None:
    """The time responses: what the worst-case Δ does to the μ designs, what slower actuators do to the
    surfaces."""
    mu = [n for n in F.stored if n != "k_h" and (REF, n) in F.steps]
    if not mu:
        return
    st = {n: F.steps[(REF, n)] for n in mu}
    unsettled = [n for n in mu if not math.isfinite(st[n].nominal["settling_time"])]
    settle = ("every μ design settles the 0.5 rad bank-angle step within "
              f"{max(s.nominal['settling_time'] for s in st.values()):.1f} s" if not unsettled else
              f"{_names(unsettled)} do{'es' if len(unsettled) == 1 else ''} not settle to 2% within the simulated time")
    worst = max(mu, key=lambda n: st[n].perturbed["peak_ny"] / st[n].nominal["peak_ny"])
    w = st[worst]
    txt = (f"The time responses{fg.ref('step')} confirm the worst-case analysis. Nominally {settle}; with the "
           f"worst-case Δ found, {worst}'s lateral acceleration peaks at {f4(w.perturbed['peak_ny'], 3)} ft/s² "
           f"against {f4(w.nominal['peak_ny'], 3)} nominally")
    slow = [n for n in mu if ("slow_actuators", n) in F.steps]
    if slow:
        ch = [100 * (F.steps[("slow_actuators", n)].nominal["peak_rud_accel"] / st[n].nominal["peak_rud_accel"] - 1)
              for n in slow]
        word = "lower" if max(ch) < 0 else "raise" if min(ch) > 0 else "change"
        txt += (f". The 90% actuators {word} the μ designs' peak rudder acceleration by "
                f"{_pct_span([abs(c) for c in ch])}, the surfaces' own dynamics "
                "filtering the command more")
    doc.p(txt + ".")


def _suggestions(F: Findings) -> list:
    out = []
    c = "slow_actuators"
    b, w = F.best(c, "rp", F.stored), None
    if b:
        wcs = {n: F.wc(c, n).at(1.0)[0] for n in F.stored if F.wc(c, n)}
        w = min(wcs, key=wcs.get) if wcs else None
        txt = (f"With slower actuators fly {b.controller}: its RP μ stays {f4(b.upper)}"
               + (f" and its wc(1) {f4(wcs[b.controller], 3)}" if b.controller in wcs else ""))
        k = F.peak(c, "k_mu", "rp")
        if k is not None and k.controller != b.controller:
            txt += f", while k_mu rises to {f4(k.upper)}"
        if w and w != b.controller:
            txt += f" ({w} has the smaller wc(1), {f4(wcs[w], 3)})"
        npk, npm = F.peak(c, b.controller, "np"), F.peak(c, "k_mu", "np")
        if npk is not None and npm is not None and npm.controller != b.controller:
            txt += (f"; the price is nominal performance (NP σ̄ {f4(npk.upper)} against {f4(npm.upper)})"
                    if npk.upper > npm.upper else f", and its nominal performance is the better one too (NP σ̄ "
                                                  f"{f4(npk.upper)} against {f4(npm.upper)})")
        out.append(txt + ". Better still, re-run mixed μ-synthesis with the actuators' ω and ζ as additional "
                         "real uncertain parameters, so that one controller covers both actuator sets.")
    rs = F.resynth
    if rs:
        worst = max((abs(v) for per in rs.values() for v in per.values() if math.isfinite(v)), default=math.nan)
        out.append(f"Re-synthesis buys little for the H∞ design: k_h re-designed on each case moves its peaks by at "
                   f"most {worst:.1f}%, because k_h's robustness is set at low frequency, where the cases agree. For "
                   "the μ designs the band is where the cases differ, and re-synthesis (or the robust design above) "
                   "is where the margin is.")
    e = F.effects.get("no_delay")
    if e:
        out.append("The delay approximation is worth modelling: it costs the μ designs up to "
                   f"{abs(e.largest_band_of([n for n in F.stored if n != 'k_h']).band_pct):.0f}% of μ in the band; "
                   "a faster controller sample rate, which shortens the delay, would recover part of it.")
    dc = [n for n in F.stored if (F.peak(REF, n, "rs_real") or None) and F.peak(REF, n, "rs_real").omega == 0
          and F.peak(REF, n, "rs_real").fails]
    if dc:
        out.append(f"Evaluate real μ at ω = 0, not only on a logarithmic grid: {_names(dc)} is destabilised by a "
                   "real perturbation through s = 0, which no positive frequency shows.")
    rp = [p for (c, n, a), p in F.peaks.items() if a == "rp" and n in F.stored and n != "k_h"]
    failing = [p for p in rp if p.fails]
    open_ = [p for p in rp if p.grid_below_one and not p.proven_below_one]
    if failing:
        out.append(f"In {len(failing)} of the {len(rp)} (case, μ design) pairs the lower bound on RP μ is at least "
                   "1: a real perturbation inside the unit ball violates the performance specification, a property "
                   "of the design that no analysis will remove. The next design step is a controller with RP μ "
                   "below 1 with margin on every case.")
    if open_:
        out.append(_names(f"{p.controller} on {p.case}" for p in open_) + " meet"
                   + ("s" if len(open_) == 1 else "") + " robust performance at every grid point, but the whole-axis "
                   "certificate, which uses the LMI bound without branch and bound ("
                   + _names(f4(p.axis_upper) for p in open_) + "), does not prove it between grid points: branch "
                   "and bound on frequency intervals is the analysis still missing there.")
    return out


# --------------------------------------------------------------------------------------------------

def build(data, cmp, figs, run_info, out, *, F: Findings, provenance=None, reproducibility=None, sampled=None):
    """The report as a :class:`~experiments.document.Doc` and the complete tables as Markdown."""
    st = run_info.get("settings") or {}
    fg = _Figures(figs)
    doc = Doc("Space Shuttle lateral-axis flight control: robustness with and without the actuator delay and "
              "with slower actuators",
              f"Generated by python -m experiments.compare on {_dt.date.today().isoformat()} (project mubounds); "
              "every number computed in this run")
    _introduction(doc, F, st, reproducibility)
    _original(doc, F, fg)
    _delay(doc, F, fg)
    _slow(doc, F, fg)
    _summary(doc, F, fg, sampled)
    doc.label("body-end")
    doc.h(1, "5. References")
    doc.refs(REFERENCES)
    doc.appendix()
    doc.h(1, "Appendix A. Complete results")
    doc.p("Every (case, controller, test) with its bounds; the same numbers are in the CSV files beside "
          "summary.json (peaks.csv, changes.csv, wcperf.csv, steps.csv).")
    tables = appendix_tables(F)
    for t in tables:
        doc.table(*t.args, note=t.note)
    reproducibility_section(doc, provenance, reproducibility or {})
    wall = run_info.get("compute_seconds")
    if wall is not None:
        doc.p(f"Run: {run_info.get('tasks', '?')} analysis tasks in {wall:.0f} s of computation "
              f"({run_info.get('parallel')}, {run_info.get('workers')} workers).")
    tmd = Doc("Shuttle robustness study: complete tables")
    for t in tables:
        tmd.table(*t.args, note=t.note)
    return doc, tmd.markdown()

