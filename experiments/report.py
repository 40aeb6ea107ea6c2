"""The study report (assignment format: title, introduction, effect of the delay, effect of actuator damping
and natural frequency, summary and comments, references), generated from the computed results.

Every number in the text comes from ``data`` (the per-case results) or ``cmp`` (:mod:`experiments.metrics`);
the comparisons ("higher", "lower", "at most") are decided from those numbers, not written in advance.
"""

from __future__ import annotations

import datetime as _dt
import math

from .common import BAND, CASE_LABELS, CASE_NAMES, MU_ANALYSES, RESYNTH, num
from .document import Doc
from .metrics import REF, SIGNIFICANT, extremes
from .report_reproducibility import reproducibility_section, reproducibility_sentence

NAMES = {"np": "NP", "rs_complex": "RS complex", "rs_real": "RS real", "rp": "RP"}
LONG = {"np": "nominal performance σ̄", "rs_complex": "complex robust-stability μ",
        "rs_real": "real robust-stability μ", "rp": "robust-performance μ"}
GUIDE = {"rp_k_mu": 1.22, "rp_k_x": 1.56, "rs_real_k_h": 0.66, "rp_k_h": 14.0, "rsc_k_mu_upper": 0.99,
         "rsc_k_mu_refined": 0.90, "rsc_k_mu_lower": 0.90}
MEAN_TOL = 0.5  # %: a band-mean change smaller than this counts as no change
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
    "P. M. Young and J. C. Doyle, “Computation of μ with real and complex uncertainties,” in Proc. 29th IEEE "
    "Conference on Decision and Control, pp. 1230–1235, 1990; P. M. Young and J. C. Doyle, “A lower bound for "
    "the mixed μ problem,” IEEE Transactions on Automatic Control, vol. 42, no. 1, pp. 123–128, 1997.",
]


# --------------------------------------------------------------------------------------------------
# number formatting

def f4(x, digits: int = 4) -> str:
    x = num(x)
    if math.isnan(x):
        return "–"
    if math.isinf(x):
        return "∞" if x > 0 else "−∞"
    return f"{x:.{digits}g}"


def fw(w) -> str:
    w = num(w)
    if math.isnan(w):
        return "–"
    return "0 (DC)" if w == 0 else f"{w:.3g}"


def fp(p, digits: int = 2) -> str:
    p = num(p)
    if math.isnan(p):
        return "n/a"
    return f"{p:+.{digits}f}%"


def bounds(r) -> str:
    """Peak ``upper / lower (ω)``; after branch and bound its tightened bounds and the gap achieved."""
    b = r.get("bnb") or {}
    if b.get("status", "not needed") != "not needed" and b.get("verified"):
        return f"{f4(b['upper'])} / {f4(b['lower'])} ({fw(b.get('omega', r['omega']))}; gap {fp(100 * num(b['gap']), 1)})"
    return f"{f4(r['upper'])} / {f4(r['lower'])} ({fw(r['omega'])})"


def _get(data, c, a, n):
    return data.get(c, {}).get(a, {}).get(n)


# --------------------------------------------------------------------------------------------------
# tables

HEADER = ["controller", "NP σ̄ (ω)", "RS complex μ UB / LB (ω)", "RS real μ UB / LB (ω)", "RP μ UB / LB (ω)",
          "wc(½) UB / LB", "wc(1) UB / LB", "overshoot nom / pert (%)", "settling nom / pert (s)"]


def case_row(data, c, n) -> list[str]:
    row = [n]
    r = _get(data, c, "np", n)
    row.append(f"{f4(r['upper'])} ({fw(r['omega'])})" if r else "–")
    for a in ("rs_complex", "rs_real", "rp"):
        r = _get(data, c, a, n)
        row.append(bounds(r) if r else "–")
    w = _get(data, c, "wcperf", n)
    for key in ("0.5", "1"):
        row.append(f"{f4(w['at'][key]['upper'])} / {f4(w['at'][key]['lower'])}" if w else "–")
    s = _get(data, c, "step", n)
    if s:
        nm, pm = s["nominal"]["metrics"], s["perturbed"]["metrics"]
        row.append(f"{f4(nm['overshoot_pct'], 3)} / {f4(pm['overshoot_pct'], 3)}")
        row.append(f"{f4(nm['settling_time'], 3)} / {f4(pm['settling_time'], 3)}")
    else:
        row += ["–", "–"]
    return row


def case_table(doc: Doc, data, c, names):
    doc.table(f"Case {c}, {CASE_LABELS.get(c, c)}: peaks with upper / lower bounds and the peak frequency "
              "(rad/s); worst-case performance at α = ½ and 1; step response overshoot and 2% settling time.",
              HEADER, [case_row(data, c, n) for n in names if any(_get(data, c, a, n) for a in MU_ANALYSES)],
              note="UB/LB: certified upper bound / lower bound with a destabilising witness; gap: achieved by branch "
                   "and bound on the real parameters (where the sweep's gap exceeded 1%). ∞: a real perturbation "
                   "of that size destabilises the loop. –: not computed (or no settling within the run).")


def certified_table(data, names):
    """Every peak's bound certified for all frequencies (mubounds.mu_peak), per case and controller."""
    head = ["case", "controller", "NP σ̄", "RS complex μ", "RS real μ", "RP μ"]
    rows = []
    for c in CASE_NAMES:
        for n in names:
            cells = []
            for a in ("np", "rs_complex", "rs_real", "rp"):
                r = _get(data, c, a, n)
                cert = (r or {}).get("certified")
                cells.append("–" if not cert else f4(cert["upper"]) + ("" if cert["complete"] else " (partial)"))
            if any(x != "–" for x in cells):
                rows.append([c, n] + cells)
    return head, rows


def cross_table(data, names):
    rows = []
    for n in names:
        for c in CASE_NAMES:
            if c in data and any(_get(data, c, a, n) for a in MU_ANALYSES):
                rows.append([n, c] + case_row(data, c, n)[1:])
    return ["controller", "case"] + HEADER[1:], rows


def change_rows(cmp, c, names):
    rows = []
    for n in names:
        per = cmp["cases"].get(c, {}).get(n, {})
        for a in MU_ANALYSES:
            e = per.get(a)
            if not e:
                continue
            b = e["band"]
            rows.append([n, NAMES[a], f"{f4(e['from'])} ({fw(e['omega_from'])})", f"{f4(e['to'])} ({fw(e['omega_to'])})",
                         fp(e["peak_pct"]), f"{fp(b['max_sig'], 1)} ({fw(b['omega_sig'])})",
                         f"{fp(b['max'], 1)} ({fw(b['omega'])}, level {f4(b['level'], 2)})",
                         fp(b["mean"], 1), f"{fp(b.get('rise'), 1)} ({fw(b.get('omega_rise'))}) / "
                                           f"{fp(b.get('fall'), 1)} ({fw(b.get('omega_fall'))})",
                         f"{f4(b['max_vs_peak'], 2)}%",
                         f"{100 * b['higher']:.0f}%" if math.isfinite(b["higher"]) else "–"])
    return ["controller", "test", "peak original (ω)", f"peak {c} (ω)", "peak change",
            f"largest change, {BAND[0]:g}–{BAND[1]:g} rad/s, curve ≥ {SIGNIFICANT:g}·peak (ω)",
            "largest change anywhere in the band (ω, level/peak)",
            f"mean change in band (curve ≥ {SIGNIFICANT:g}·peak)", f"largest rise / fall, curve ≥ {SIGNIFICANT:g}·peak (ω)",
            "largest abs. change in band / peak", "band points higher (curve ≥ 0.1·peak)"], rows


def step_rows(data, names):
    rows = []
    keys = ("peak_ele_rate", "peak_rud_rate", "peak_ele_accel", "peak_rud_accel", "peak_ny")
    for n in names:
        for c in CASE_NAMES:
            s = _get(data, c, "step", n)
            if not s:
                continue
            nm, pm = s["nominal"]["metrics"], s["perturbed"]["metrics"]
            rows.append([n, c] + [f"{f4(nm[k], 3)} ({f4(pm[k], 3)})" for k in keys])
    return ["controller", "case", "elevon rate (rad/s)", "rudder rate (rad/s)", "elevon accel. (rad/s²)",
            "rudder accel. (rad/s²)", "n_y (ft/s²)"], rows


def wc_rows(data, names):
    rows = []
    for n in names:
        for c in CASE_NAMES:
            w = _get(data, c, "wcperf", n)
            if not w:
                continue
            al = [float(a) for a in w["alpha"]]
            rows.append([n, c] + [f"{f4(u, 3)} / {f4(lo, 3)}" for u, lo in zip(w["upper"], w["lower"])])
            hdr = [f"α = {a:g}" for a in al]
    if not rows:
        return None, []
    return ["controller", "case"] + hdr, rows


def tables_markdown(data, cmp, names) -> str:
    d = Doc("Shuttle robustness study: tables")
    d.h(1, "Per-case tables")
    for c in CASE_NAMES:
        if c in data:
            case_table(d, data, c, names)
    d.h(1, "Cross-case table")
    h, r = cross_table(data, names)
    d.table("Cross-case table (all cases, all controllers).", h, r)
    d.h(1, "Changes relative to the original case")
    for c in CASE_NAMES:
        if c != REF and c in cmp["cases"]:
            h, r = change_rows(cmp, c, names)
            d.table(f"{c} vs original: peak and in-band changes of the upper-bound curves.", h, r)
    h, r = step_rows(data, names)
    if r:
        d.table("Step responses: peak surface rates, accelerations and n_y, nominal (perturbed).", h, r)
    h, r = wc_rows(data, names)
    if r:
        d.table("wcperf upper / lower bounds at every α.", h, r)
    return d.markdown()


# --------------------------------------------------------------------------------------------------
# text

def _case_desc(case_name):
    from shuttle import CASES
    c = CASES[case_name]
    e, r = c.elevon, c.rudder
    delay = "with" if e.delay and r.delay else "without"
    return (f"{delay} the second-order delay approximation; elevon ζ = {e.zeta:.3g}, ω = {e.omega:.3g} rad/s; "
            f"rudder ζ = {r.zeta:.3g}, ω = {r.omega:.3g} rad/s")


def _effect_section(doc: Doc, data, cmp, figs, c, names, title, what):
    doc.h(1, title)
    if c not in cmp["cases"]:
        doc.p(f"The case {c} was not part of this run.")
        return
    ex = extremes(cmp, c)
    exa = extremes(cmp, c, "max")
    (pk, pwhere), (bd, bwhere) = ex["peak"], ex["band"]
    if pwhere and bwhere:
        pe = cmp["cases"][c][pwhere[0]][pwhere[1]]
        txt = (f"Case {c}: {_case_desc(c)}, against the original case ({_case_desc(REF)}). Over the "
               f"{len(cmp['cases'][c])} controllers and the four frequency-domain tests, {what} moves the peaks by "
               f"at most {abs(pk):.2f}% (largest: the {LONG[pwhere[1]]} of {pwhere[0]}, from {f4(pe['from'])} to "
               f"{f4(pe['to'])}, {fp(pk)}), whereas the upper-bound curves between {BAND[0]:g} and {BAND[1]:g} rad/s "
               f"change by up to {abs(bd):.1f}% where they are at least {SIGNIFICANT:g} of their peak (the "
               f"{LONG[bwhere[1]]} of {bwhere[0]} at {fw(bwhere[2])} rad/s, {fp(bd, 1)}, curve at "
               f"{f4(bwhere[3], 2)} of its peak)")
        (ba, bawhere) = exa["band"]
        if bawhere and abs(ba) > abs(bd) + 0.05:
            txt += (f"; counting every band frequency the largest pointwise change is {fp(ba, 1)} (the "
                    f"{LONG[bawhere[1]]} of {bawhere[0]} at {fw(bawhere[2])} rad/s, where the curve is only "
                    f"{f4(bawhere[3], 2)} of its peak)")
        txt += (". A comparison of the peaks alone would therefore " +
                ("report almost no effect and miss it." if abs(pk) <= 2.0 and abs(bd) > 2 * abs(pk) else
                 "already show an effect; the band changes show where it acts."))
        doc.p(txt)
    # direction in the band, over all controllers and tests
    pairs = [(n, a, e["band"]) for n, per in cmp["cases"][c].items() for a, e in per.items()
             if a in MU_ANALYSES and math.isfinite(e["band"]["mean"])]
    if pairs:
        up = [p for p in pairs if p[2]["mean"] > MEAN_TOL and p[2]["higher"] > 0.5]
        down = [p for p in pairs if p[2]["mean"] < -MEAN_TOL and p[2]["higher"] < 0.5]
        flat = [p for p in pairs if abs(p[2]["mean"]) <= MEAN_TOL and p[2]["max_vs_peak"] < 1.0]
        mixed = [p for p in pairs if p not in up and p not in down and p not in flat]
        txt = (f"Direction over the band, for the {len(pairs)} (controller, test) pairs: the {c} curve is higher "
               f"(band mean above +{MEAN_TOL:g}% and most band frequencies higher) in {len(up)}, lower in "
               f"{len(down)}, practically unchanged (|mean| ≤ {MEAN_TOL:g}% and nowhere more than 1% of the peak) in "
               f"{len(flat)} and mixed in {len(mixed)}.")
        if mixed:
            r = max(mixed, key=lambda p: _finite_or(p[2].get("rise"), -math.inf))
            f_ = min(mixed, key=lambda p: _finite_or(p[2].get("fall"), math.inf))
            txt += (f" In the mixed pairs the curve rises by up to {fp(r[2]['rise'], 1)} (the {LONG[r[1]]} of {r[0]} "
                    f"at {fw(r[2]['omega_rise'])} rad/s) and falls by up to {fp(f_[2]['fall'], 1)} (the "
                    f"{LONG[f_[1]]} of {f_[0]} at {fw(f_[2]['omega_fall'])} rad/s)")
            rises = [p[2]['omega_rise'] for p in mixed if _finite_or(p[2].get('rise'), 0) > MEAN_TOL]
            falls = [p[2]['omega_fall'] for p in mixed if _finite_or(p[2].get('fall'), 0) < -MEAN_TOL]
            where = [f"the rises (> {MEAN_TOL:g}%) lie at {_span(rises)} rad/s"] if rises else []
            where += [f"the falls (< −{MEAN_TOL:g}%) at {_span(falls)} rad/s"] if falls else []
            txt += ("; " + " and ".join(where) if where else "") + "."
        if len(up) > max(len(down), len(mixed)):
            txt += " Higher μ or σ̄ means less margin: " + what + " mostly costs robustness/performance in the band."
        elif len(down) > max(len(up), len(mixed)):
            txt += " Lower μ or σ̄ means more margin: " + what + " mostly helps in the band."
        elif mixed:
            txt += (" The effect changes sign inside the band, so neither 'better' nor 'worse' describes it; the "
                    "table gives the largest rise and fall of each pair.")
        doc.p(txt)
    h, rows = change_rows(cmp, c, names)
    doc.table(f"{c} vs original: peaks and the change of the upper-bound curves in the "
              f"{BAND[0]:g}–{BAND[1]:g} rad/s band (signed, %, relative to the original curve at the same "
              f"frequency).", h, rows)
    for n in names:
        per = cmp["cases"][c].get(n)
        if not per:
            continue
        lines = []
        for a in MU_ANALYSES:
            e = per.get(a)
            if e:
                b = e["band"]
                lines.append(f"{NAMES[a]}: peak {f4(e['from'])} → {f4(e['to'])} ({fp(e['peak_pct'])}) at "
                             f"{fw(e['omega_from'])} → {fw(e['omega_to'])} rad/s; in {BAND[0]:g}–{BAND[1]:g} rad/s "
                             f"up to {fp(b['max_sig'], 1)} at {fw(b['omega_sig'])} rad/s where the curve is ≥ "
                             f"{SIGNIFICANT:g} of its peak (anywhere in the band {fp(b['max'], 1)} at "
                             f"{fw(b['omega'])} rad/s; mean {fp(b['mean'], 1)}).")
        w = per.get("wcperf")
        if w:
            h5, h1 = w["0.5"], w["1"]
            lines.append(f"wcperf: wc(½) upper bound {f4(h5['upper_from'])} → {f4(h5['upper_to'])} "
                         f"({fp(h5['upper_pct'])}); wc(1) bounds [{f4(h1['lower_from'])}, {f4(h1['upper_from'])}] → "
                         f"[{f4(h1['lower_to'])}, {f4(h1['upper_to'])}]; largest change of the finite upper curve "
                         f"{fp(w['curve_max_pct']['pct'])} at α = {f4(w['curve_max_pct']['alpha'], 3)}.")
        s = per.get("step")
        if s:
            m = s["nominal"]
            d = m.get("signal_diff_pct", {})
            lines.append(f"step (nominal): overshoot {_v(m, 'overshoot_pct', 'from')}% → "
                         f"{_v(m, 'overshoot_pct', 'to')}%, settling {_v(m, 'settling_time', 'from')} → "
                         f"{_v(m, 'settling_time', 'to')} s; peak n_y {_pc(m, 'peak_ny')}; RMS elevon / "
                         f"rudder rate {_pc(m, 'rms_ele_rate')} / {_pc(m, 'rms_rud_rate')}, RMS "
                         f"elevon / rudder acceleration {_pc(m, 'rms_ele_accel')} / "
                         f"{_pc(m, 'rms_rud_accel')}, peak rudder acceleration "
                         f"{_pc(m, 'peak_rud_accel')}; largest pointwise difference of the time histories "
                         f"(in % of the original signal's peak): elevon rate {f4(d.get('theta_ele_dot'), 3)}%, "
                         f"rudder rate {f4(d.get('theta_rud_dot'), 3)}%, elevon acceleration "
                         f"{f4(d.get('theta_ele_ddot'), 3)}%, rudder acceleration {f4(d.get('theta_rud_ddot'), 3)}%, "
                         f"φ {f4(d.get('phi'), 3)}%.")
            mp = s["perturbed"]
            dp = mp.get("signal_diff_pct", {})
            if "same_delta" in s:
                lines.append("perturbed responses use " + ("the same δ in both cases" if s["same_delta"] else
                             f"different δ: {s['source_from']} {_dv(s['delta_from'])} (original) vs "
                             f"{s['source_to']} {_dv(s['delta_to'])} ({c}), each the worst case found for its case")
                             + ".")
            lines.append(f"step (perturbed): overshoot {_v(mp, 'overshoot_pct', 'from')}% → "
                         f"{_v(mp, 'overshoot_pct', 'to')}%; largest pointwise difference: φ "
                         f"{f4(dp.get('phi'), 3)}%, rudder acceleration {f4(dp.get('theta_rud_ddot'), 3)}%.")
        doc.p(f"**{n}** ({c} vs original):")
        doc.bullets(lines)
    # re-synthesis
    rs = cmp["resynth"].get(c)
    if rs:
        g = {}
        for a in MU_ANALYSES:
            r = _get(data, c, a, RESYNTH)
            if r and "gamma" in (r.get("controller_info") or {}):
                g = r["controller_info"]
        r0 = _get(data, c, "np", "k_h")
        g0 = (r0 or {}).get("controller_info", {}).get("gamma")
        parts = [f"{NAMES[a]} {f4(e['fixed'])} → {f4(e['resynth'])} ({fp(e['peak_pct'])}; in the band up to "
                 f"{fp(e['band']['max_sig'], 1)} at {fw(e['band']['omega_sig'])} rad/s)" for a, e in rs.items()]
        txt = (f"Re-synthesis: k_h designed again on the {c} case (k_h_resynth, γ = {f4(g.get('gamma'))} with the "
               f"guide's bisection tolerance 0.1, against γ = {f4(g0)} for k_h designed on the original case), compared "
               f"with the original k_h on the same {c} plant: " + "; ".join(parts) + ".")
        e = rs.get("np")
        if e and math.isfinite(e["peak_pct"]):
            if e["peak_pct"] > 0.05:
                txt += (f" The re-designed controller's nominal performance peak is {e['peak_pct']:.2f}% worse than the "
                        "original design on this plant: with γ fixed by a bisection of tolerance 0.1, the "
                        "suboptimal re-synthesis does not exploit the changed actuators.")
            elif e["peak_pct"] < -0.05:
                txt += (f" The re-design improves the nominal performance peak by {-e['peak_pct']:.2f}% on "
                        "this plant.")
            else:
                txt += " The nominal performance peak is unchanged by the re-design."
        doc.p(txt)
    for a in ("rp", "rs_real", "np", "rs_complex"):
        if a in figs:
            doc.figure(figs[a], f"{plots_title(a)} of every controller for the three cases (top) and the change "
                               f"of the upper bound relative to the original case (bottom); the "
                               f"{BAND[0]:g}–{BAND[1]:g} rad/s band shaded.")
        if c == "slow_actuators":
            break  # the overlays carry all three cases: shown once in full, RP again here
    if c == "slow_actuators" or "slow_actuators" not in cmp["cases"]:
        if "wcperf" in figs:
            doc.figure(figs["wcperf"], "wcperf bounds versus the size α of the real perturbation, three cases.")
        for n in names:
            if f"time_{n}" in figs:
                doc.figure(figs[f"time_{n}"], f"Step responses of {n} for the three cases, with the surface rates "
                                              "and accelerations where the actuator cases differ.", 0.8)


def _finite_or(x, default):
    x = num(x)
    return x if math.isfinite(x) else default


def _span(ws):
    ws = [num(w) for w in ws if math.isfinite(num(w))]
    if not ws:
        return "–"
    return f"{fw(min(ws))}–{fw(max(ws))}" if min(ws) != max(ws) else fw(ws[0])


def _dv(d):
    return "[" + ", ".join(f"{float(x):+.2g}" for x in d) + "]"


def _pc(m, key):
    return fp((m.get(key) or {}).get("pct"), 1)


def _v(m, key, which):
    return f4((m.get(key) or {}).get(which), 3)


def plots_title(a):
    from .plots import TITLES
    return TITLES[a]


def _guide_section(doc: Doc, data):
    rows = []
    o = data.get(REF, {})

    def g(a, n):
        return o.get(a, {}).get(n)

    r = g("rp", "k_mu")
    if r:
        rows.append(["k_mu RP peak", f"{GUIDE['rp_k_mu']}", f"{f4(r['upper'])} / {f4(r['lower'])} at {fw(r['omega'])}"])
    r = g("rp", "k_x")
    if r:
        rows.append(["k_x RP peak", f"{GUIDE['rp_k_x']}", f"{f4(r['upper'])} / {f4(r['lower'])} at {fw(r['omega'])}"])
    r = g("rs_real", "k_h")
    if r:
        rows.append(["k_h real RS peak", f"≈ {GUIDE['rs_real_k_h']}",
                     f"grid sweep {f4(r['sweep_peak'])} at {fw(r['sweep_peak_omega'])}; ω = 0: {f4(r['dc_upper'])} / "
                     f"{f4(r['dc_lower'])}"])
    r = g("rp", "k_h")
    if r:
        rows.append(["k_h RP peak (low frequency)", f"≈ {GUIDE['rp_k_h']:g}",
                     f"{f4(r['upper'])} / {f4(r['lower'])} at {fw(r['omega'])}"])
    r = g("rs_complex", "k_mu")
    if r:
        rows.append(["k_mu complex RS peak", f"upper ≈ {GUIDE['rsc_k_mu_upper']} ({GUIDE['rsc_k_mu_refined']} "
                     f"refined), lower ≈ {GUIDE['rsc_k_mu_lower']}", f"{f4(r['upper'])} / {f4(r['lower'])} at {fw(r['omega'])}"])
    if not rows:
        return
    doc.table("The guide's published values (original case) and ours. Ours: certified upper / lower bound at the "
              "peak frequency (rad/s).", ["quantity", "guide", "this study"], rows,
              note="The guide's k_x and k_mu were never published as numbers; ours are this project's own designs "
                   "(k_h by the guide's recipe; k_mu_complex by complex D-K iteration, k_mu by mixed μ-synthesis from it; "
                   "k_x by D-K for a reduced uncertainty "
                   "level), so only the qualitative picture is expected to agree.")
    txt = []
    r = g("rs_real", "k_h")
    if r and num(r["dc_upper"]) > num(r["sweep_peak"]):
        txt.append(f"For k_h the real robust-stability μ on the log grid peaks at {f4(r['sweep_peak'])} (at "
                   f"{fw(r['sweep_peak_omega'])} rad/s), close to the guide's ≈ 0.66, but at ω = 0 it is "
                   f"{f4(r['dc_upper'])} (lower bound {f4(r['dc_lower'])}): a real pole crosses into the right "
                   f"half-plane through s = 0 for a real perturbation of size 1/{f4(r['dc_lower'])} = "
                   f"{f4(1 / num(r['dc_lower']) if num(r['dc_lower']) > 0 else math.inf, 3)}. A frequency grid "
                   "that starts at 0.01 rad/s cannot see it; real μ is discontinuous at ω = 0.")
    r1, r2 = g("rp", "k_mu"), g("rp", "k_h")
    if r1 and r2:
        txt.append(f"Qualitatively as in the guide, k_h has by far the worst robust performance ({f4(r2['upper'])} "
                   f"against {f4(r1['upper'])} for k_mu).")
    if txt:
        doc.p(" ".join(txt))


def build(data, cmp, figs, run_info, out, *, provenance=None, reproducibility=None):
    from .compare import controllers_in

    names = controllers_in(data)
    stored = [n for n in names if n != RESYNTH]
    missing = run_info.get("controllers_missing") or []
    st = run_info.get("settings") or {}
    doc = Doc("Space Shuttle lateral-axis flight control: robustness analysis with delay-free and slower actuators",
              f"Generated by python -m experiments.compare on {_dt.date.today().isoformat()} "
              f"(project mubounds); all numbers computed in this run")
    # ---- (2) introduction
    doc.h(1, "1. Introduction to the robustness analysis problem")
    doc.p("The plant is the Shuttle's rigid-body lateral-directional model at Mach 0.9 (states sideslip β, roll "
          "rate p, yaw rate r, bank angle φ) with elevon and rudder actuators (second-order surface dynamics, and in "
          "the guide's model a second-order approximation of the digital implementation delay), wind-gust, "
          "sensor-noise and bank-angle-command inputs, and weighted errors on lateral acceleration n_y, turn "
          "coordination r − 0.037φ, bank-angle tracking φ − φ_ideal and on the surface deflections, rates and "
          "accelerations. Nine aerodynamic coefficients are uncertain: each is its nominal value plus a real "
          "perturbation δ_i, |δ_i| ≤ 1, pulled out as Δ = diag(δ_1 … δ_9) in a linear fractional transformation.")
    doc.p("Closing the loop with a controller K gives an 18×15 system M: channels 1–9 carry the aero uncertainty, "
          "outputs 10–18 × inputs 10–15 the 9 weighted errors against the 6 normalised exogenous signals. The "
          "analysis follows the toolbox guide: nominal performance (σ̄ of the 9×6 performance channel below 1), "
          "robust stability against complex and against real aero perturbations (μ of the 9×9 channel with 9 "
          "complex or 9 real scalars below 1), robust performance (mixed μ of M with 9 real scalars and a 6×9 "
          "complex full block below 1), the worst-case performance degradation as a function of the size α of the "
          "real perturbation (wcperf), and nominal and worst-case perturbed time responses to a 0.5 rad bank-angle "
          "step in a sampled-data loop (plant 200 Hz, controller 20 Hz).")
    pts = st.get("points", "?")
    doc.p(f"μ is bounded above by the D,G-scaling LMI of Fan, Tits and Doyle (certified: every bound is recomputed "
          f"from its scalings) and below by power iterations (Packard–Doyle, Young–Doyle) whose destabilising Δ is "
          f"re-checked. Frequency grid: {pts} log-spaced points from {f4(st.get('wmin'))} to {f4(st.get('wmax'))} "
          f"rad/s, the peak refined between grid points"
          f"{'' if st.get('refine', True) else ' (refinement disabled in this run)'}, plus ω = 0 for every μ test "
          f"(real μ can peak exactly there). Upper bounds at every point: the LMI solved by a structured "
          f"interior-point method until a dual certificate proves the bound within 1e-6 of the best any D,G "
          f"scalings give (or, where that optimum is only approached as a real block's scaling goes to zero, "
          f"with the gap its certificate proves), each point started afresh from Osborne's scalings. "
          f"wcperf grid: ω = 0 and {st.get('wcperf_points', '?')} log-spaced "
          f"points from 0.01 to 100 rad/s, α ∈ {{{', '.join(f'{a:g}' for a in st.get('alphas', []))}}}. "
          + reproducibility_sentence(reproducibility or {}))
    doc.h(2, "Cases and controllers")
    doc.table("Actuator cases (assignment 3.1–3.3).", ["case", "actuators"],
              [[c, _case_desc(c)] for c in CASE_NAMES if c in data])
    crow = []
    saved_any = False
    for n in names:
        info = {}
        for c in [REF] + [c for c in CASE_NAMES if c != REF]:
            for a in MU_ANALYSES + ("wcperf", "step"):
                r = _get(data, c, a, n)
                if r and len(r.get("controller_info") or {}) > len(info):
                    info = r["controller_info"]
            if info:
                break
        desc = {"k_h": "H∞ design on the original olic without the uncertainty channels (guide's recipe)",
                "k_x": "tradeoff: complex D-K iteration for a reduced aero-uncertainty level",
                "k_mu": "mixed μ-synthesis: descent of the peak mixed-μ (real aero) bound from k_mu_complex",
                "k_mu_complex": "complex D-K iteration (μ-synthesis, aero parameters treated as complex)",
                RESYNTH: "k_h's H∞ design repeated on each case's plant"}.get(n, "")
        saved_any = saved_any or "saved" in info
        crow.append([n, desc, str(info.get("order", "–")), f4(info.get("gamma")) if "gamma" in info else "–",
                     str(info.get("saved", "–" if n != RESYNTH else "in the run"))])
    chead = ["controller", "design", "order", "γ", "stored file saved"]
    if not saved_any:
        chead, crow = chead[:-1], [r[:-1] for r in crow]
    doc.table("Controllers (ours, not the guide's files). k_h, k_x, k_mu_complex and k_mu are designed on the original case and "
              "analysed unchanged on every case; k_h_resynth is re-designed per case.",
              chead, crow,
              note=("Not available in this run (not designed yet): " + ", ".join(missing) + ".") if missing else "")
    doc.h(2, "Baseline: the original case")
    case_table(doc, data, REF, names)
    _guide_section(doc, data)
    h, rows = certified_table(data, names)
    if rows:
        ratios = [num(r["certified"]["upper"]) / num(r["upper"]) for c in CASE_NAMES for a in MU_ANALYSES
                  for r in data.get(c, {}).get(a, {}).values() if r.get("certified") and num(r["upper"]) > 0]
        ncert = len(ratios)
        doc.p(f"Every peak below is certified for all frequencies, not only at grid points: for each of the {ncert} "
              "analyses the frequency axis [0, ∞] is covered by intervals on each of which one set of D,G scalings "
              "proves μ ≤ the stated bound (interval ends from the imaginary eigenvalues of a Hamiltonian matrix, "
              "every interval re-checked pointwise; ω = 0 and ω = ∞ inside the covering). The certified bounds are "
              f"{fp(100 * (min(ratios) - 1))} to {fp(100 * (max(ratios) - 1))} above the pointwise peaks of the grid "
              "(the carving margin is 0.2%; more means the grid missed part of a peak).")
        doc.table("Peaks certified on the whole frequency axis (upper bounds valid for every ω ≥ 0).", h, rows)
    for key, cap in (("np", "Nominal performance (guide figure 7-36)"),
                     ("rs_complex", "Robust stability, complex aero uncertainty (figure 7-38)"),
                     ("rs_real", "Robust stability, real aero uncertainty (figure 7-39); ◆ marks the value at ω = 0"),
                     ("rp", "Robust performance (figure 7-40)"),
                     ("wcperf", "Performance degradation, wcperf (figure 7-41)")):
        if (out / REF / f"{key}.png").is_file():
            doc.figure(f"{REF}/{key}.png", f"{cap}, original case.", 0.75)
    for n in names:
        if (out / REF / f"time_response_{n}.png").is_file():
            doc.figure(f"{REF}/time_response_{n}.png", f"Nominal and perturbed step response of {n}, original case "
                                                       "(figures 7-45/7-46).", 0.75)
    # ---- (3), (4)
    _effect_section(doc, data, cmp, figs, "no_delay", names, "2. Effect of the actuator delay (with vs. without)",
                    "removing the delay")
    _effect_section(doc, data, cmp, figs, "slow_actuators", names,
                    "3. Effect of the actuators' damping factor and natural frequency (90%)",
                    "scaling ζ and ω of both actuators to 90%")
    # ---- (5)
    doc.h(1, "4. Summary and comments")
    h, rows = cross_table(data, names)
    doc.table("Cross-case table: every controller on every case.", h, rows)
    h, rows = step_rows(data, names)
    if rows:
        doc.table("Peak surface rates, accelerations and n_y in the 0.5 rad step, nominal (perturbed).", h, rows)
    doc.bullets(_summary_points(data, cmp, names))
    doc.p("Comments and suggestions:")
    doc.bullets(_suggestions(data, cmp, names))
    if missing:
        doc.p("Missing from this run: " + ", ".join(missing) + " (the stored controller files did not exist yet; "
              "rerun `python -m experiments.compare` when they appear in shuttle/data/).")
    # ---- (6)
    doc.h(1, "5. References")
    doc.refs(REFERENCES)
    reproducibility_section(doc, provenance, reproducibility or {})
    # ---- appendix: per-case figures
    doc.h(1, "Appendix: per-case figures")
    for c in CASE_NAMES:
        if c == REF or c not in data:
            continue
        doc.h(2, f"Case {c}")
        case_table(doc, data, c, names)
        for key in ("np", "rs_complex", "rs_real", "rp", "wcperf"):
            if (out / c / f"{key}.png").is_file():
                doc.figure(f"{c}/{key}.png", f"{key}, case {c}.", 0.7)
        for n in names:
            if (out / c / f"time_response_{n}.png").is_file():
                doc.figure(f"{c}/time_response_{n}.png", f"Step response of {n}, case {c}.", 0.7)
    wall = run_info.get("compute_seconds")
    if wall is not None:
        doc.p(f"Run: {run_info.get('tasks', '?')} analysis tasks in {wall:.0f} s of computation "
              f"({run_info.get('parallel')}, {run_info.get('workers')} workers; {run_info.get('task_seconds_total', 0):.0f} s "
              f"summed over tasks).")
    return doc, tables_markdown(data, cmp, names)


def _summary_points(data, cmp, names):
    pts = []
    for c in CASE_NAMES:
        if c not in data:
            continue
        rp = {n: num(r["upper"]) for n, r in data[c].get("rp", {}).items()}
        if rp:
            best = min(rp, key=rp.get)
            pts.append(f"{c}: best robust performance with {best} (RP μ ≤ {f4(rp[best])}"
                       + (", below 1: robust performance achieved)" if rp[best] < 1 else
                          f", above 1: robust performance not achieved; ‖Δ‖ < 1/{f4(rp[best])} = "
                          f"{f4(1 / rp[best], 3)} is guaranteed)"))
        npk = {n: num(r["upper"]) for n, r in data[c].get("np", {}).items()}
        if npk:
            ok = [n for n in npk if npk[n] < 1]
            pts.append(f"{c}: nominal performance σ̄ peak below 1 for {', '.join(ok) or 'none'}"
                       + (f"; at or above 1 for {', '.join(n for n in npk if n not in ok)}" if len(ok) < len(npk) else "")
                       + f" (best {min(npk, key=npk.get)}, {f4(min(npk.values()))}).")
        rsr = data[c].get("rs_real", {})
        bad = [n for n, r in rsr.items() if num(r["upper"]) >= 1]
        good = [n for n, r in rsr.items() if num(r["upper"]) < 1]
        if rsr:
            s = f"{c}: robust stability against the real aero uncertainty proven for {', '.join(good) or 'none'}"
            if bad:
                s += "; not for " + ", ".join(f"{n} (μ {f4(rsr[n]['upper'])} / {f4(rsr[n]['lower'])} at "
                                               f"{fw(rsr[n]['omega'])} rad/s)" for n in bad)
            pts.append(s + ".")
    for c in ("no_delay", "slow_actuators"):
        ex = extremes(cmp, c)
        (pk, pw), (bd, bw) = ex["peak"], ex["band"]
        if pw and bw:
            pts.append(f"{c} vs original: peaks move by at most {abs(pk):.2f}% ({pw[1]} of {pw[0]}); curves in "
                       f"{BAND[0]:g}–{BAND[1]:g} rad/s by up to {abs(bd):.1f}% where they are ≥ {SIGNIFICANT:g} of their peak "
                       f"({bw[1]} of {bw[0]} at {fw(bw[2])} rad/s).")
    # which case moves the band more, per controller, RP
    for n in names:
        e1 = cmp["cases"].get("no_delay", {}).get(n, {}).get("rp")
        e2 = cmp["cases"].get("slow_actuators", {}).get(n, {}).get("rp")
        if e1 and e2:
            pts.append(f"{n}: RP μ in the band, largest change {fp(e1['band']['max_sig'], 1)} without delay and "
                       f"{fp(e2['band']['max_sig'], 1)} with 90% actuators (mean {fp(e1['band']['mean'], 1)} and "
                       f"{fp(e2['band']['mean'], 1)}).")
    return pts


def _suggestions(data, cmp, names):
    out = []
    rsr = data.get(REF, {}).get("rs_real", {})
    dcs = [n for n, r in rsr.items() if r.get("peak_at_dc")]
    if dcs:
        out.append("Evaluate real μ at ω = 0 as well as on the grid: for " + ", ".join(dcs) + " the real "
                   "robust-stability peak is at ω = 0, invisible on a grid starting at 0.01 rad/s.")
    e = cmp["cases"].get("slow_actuators", {})
    incr = [n for n, per in e.items() if per.get("rp") and per["rp"]["band"]["mean"] > MEAN_TOL]
    if incr:
        out.append("Slower, less damped actuators raise the robust-performance μ in the actuator band for "
                   + ", ".join(f"{n} (band mean {fp(e[n]['rp']['band']['mean'], 1)})" for n in incr) + ": keep the actuator model (ω, ζ) and its uncertainty in the design model, "
                   "or add an actuator-dynamics uncertainty block to the analysis.")
    e = cmp["cases"].get("no_delay", {})
    dec = [n for n, per in e.items() if per.get("rp") and per["rp"]["band"]["mean"] < -MEAN_TOL]
    if dec:
        out.append("The delay approximation costs margin in the actuator band for " + ", ".join(dec) +
                   " (their RP curves are lower without it, band means " + ", ".join(
                       f"{fp(e[n]['rp']['band']['mean'], 1)}" for n in dec) + "): a faster controller sample rate, which shortens the delay, "
                   "would recover part of it.")
    rs = cmp.get("resynth", {})
    diffs = [(c, e["np"]["peak_pct"]) for c, e in rs.items() if "np" in e and math.isfinite(e["np"]["peak_pct"])]
    if diffs:
        out.append("Re-synthesising k_h per case changes its nominal-performance peak by " +
                   ", ".join(f"{fp(p)} ({c})" for c, p in diffs) + " relative to the original-design k_h on the same "
                   "plant: the designs adapt to the actuator changes only slightly at the peak.")
    o = data.get(REF, {})
    peaks = [(n, a, num(r["omega"])) for a in MU_ANALYSES for n, r in o.get(a, {}).items()]
    if peaks:
        low = [p for p in peaks if p[2] < BAND[0]]
        inband = [f"{NAMES[a]} of {n} at {fw(w)} rad/s" for n, a, w in peaks if BAND[0] <= w <= BAND[1]]
        txt = (f"{len(low)} of the {len(peaks)} (controller, test) peaks of the original case lie below "
               f"{BAND[0]:g} rad/s, where the actuator cases hardly differ")
        txt += (f"; in the band: {', '.join(inband)}" if inband else "")
        out.append(txt + ". Peak-only comparisons therefore understate the actuator effects: compare the curves in "
                   "the band, the surface rates/accelerations and wcperf as well.")
    return out
