"""Cross-case comparisons computed from the per-case results (everything the report quotes).

``data[case][analysis][controller]`` is the per-case result (as loaded from ``DIR/<case>/<analysis>.json``).
"""

from __future__ import annotations

import math

import numpy as np

from .common import BAND, CASE_NAMES, MU_ANALYSES, RESYNTH, num

__all__ = ["REF", "SIGNIFICANT", "pct", "values", "curve", "aligned_upper", "relative_change", "band_change", "compare", "SIGNALS", "signal_diffs", "extremes"]

REF = "original"
SIGNIFICANT = 0.1  # band points where the reference curve is at least this fraction of its peak


def pct(a, b) -> float:
    """Relative change from a to b in %."""
    a, b = num(a), num(b)
    if not (math.isfinite(a) and math.isfinite(b)) or a == 0:
        return math.nan
    return 100.0 * (b - a) / a


def values(seq) -> np.ndarray:
    """A JSON list of numbers (``"inf"``/``"nan"`` strings allowed) as a float array."""
    return np.array([num(x) for x in seq], float)


def curve(res: dict):
    """``(ω, upper, lower)`` arrays of a frequency-domain result's curve."""
    c = res["curve"]
    return np.asarray(c["omega"], float), values(c["upper"]), values(c["lower"])


def aligned_upper(ref: dict, other: dict):
    """``(ω, u_ref, u_other)``: both upper curves on ref's grid (other interpolated in log ω if its grid differs)."""
    w0, u0, _ = curve(ref)
    w1, u1, _ = curve(other)
    if w0.shape != w1.shape or not np.allclose(w0, w1):
        u1 = np.interp(np.log(w0), np.log(w1), u1)
    return w0, u0, u1


def _rel_pct(u0: np.ndarray, u1: np.ndarray) -> np.ndarray:
    with np.errstate(all="ignore"):
        return 100.0 * (u1 - u0) / np.where(u0 > 0, u0, np.nan)


def relative_change(ref: dict, other: dict) -> tuple[np.ndarray, np.ndarray]:
    """``(ω, 100·(u₁ − u₀)/u₀)``: the upper curve of ``other`` relative to ``ref`` in % on ref's grid."""
    w0, u0, u1 = aligned_upper(ref, other)
    return w0, _rel_pct(u0, u1)


def band_change(ref: dict, other: dict, band=BAND, significant: float = SIGNIFICANT) -> dict:
    """Relative change of the upper curve, other vs ref, in % over the band: the largest in magnitude
    (signed, with its frequency) over all band points and over the band points where the reference curve
    is at least ``significant`` × its peak (a change of a curve far below its peak says little); the mean
    and the fraction of frequencies where other > ref over those significant band points; the largest
    change in % of the reference peak; the largest rise and fall (significant points)."""
    w0, u0, u1 = aligned_upper(ref, other)
    rel = _rel_pct(u0, u1)
    peak0 = float(np.nanmax(u0)) if u0.size else math.nan
    m = (w0 >= band[0]) & (w0 <= band[1]) & np.isfinite(rel)
    nan = {"max": math.nan, "max_abs": math.nan, "omega": math.nan, "mean": math.nan, "higher": math.nan,
           "points": 0, "max_sig": math.nan, "omega_sig": math.nan, "level_sig": math.nan,
           "level": math.nan, "max_vs_peak": math.nan, "rise": math.nan, "omega_rise": math.nan,
           "fall": math.nan, "omega_fall": math.nan}
    if not np.any(m):
        return nan
    r, w = rel[m], w0[m]
    k = int(np.argmax(np.abs(r)))
    out = dict(nan)
    ms = m & (u0 >= significant * peak0)
    sel = rel[ms] if np.any(ms) else r  # mean and sign statistics where the curve is significant
    out.update(max=float(r[k]), max_abs=float(abs(r[k])), omega=float(w[k]), mean=float(np.mean(sel)),
               higher=float(np.mean(sel > 0)), points=int(m.sum()), points_sig=int(ms.sum()),
               level=float(u0[m][k] / peak0),
               max_vs_peak=float(100.0 * np.max(np.abs(u1[m] - u0[m])) / peak0))
    mid = math.sqrt(band[0] * band[1])  # geometric middle of the band
    for tag, sub in (("low", m & (w0 < mid)), ("high", m & (w0 >= mid))):
        out[f"mean_{tag}"] = float(np.mean(rel[sub])) if np.any(sub) else math.nan
    out["mid"] = mid
    if np.any(ms):
        rs, ws = rel[ms], w0[ms]
        j = int(np.argmax(np.abs(rs)))
        out.update(max_sig=float(rs[j]), omega_sig=float(ws[j]), level_sig=float(u0[ms][j] / peak0))
        ip, ineg = int(np.argmax(rs)), int(np.argmin(rs))
        out.update(rise=float(max(rs[ip], 0.0)), omega_rise=float(ws[ip]), fall=float(min(rs[ineg], 0.0)),
                   omega_fall=float(ws[ineg]))
    return out


def compare(data: dict, controllers: list[str]) -> dict:
    """All cross-case comparisons: ``out[case][controller][analysis]`` = peak change and band change vs
    the original case; ``out["resynth"][case][analysis]`` = k_h_resynth vs k_h on the same case;
    wcperf and step changes."""
    out: dict = {"cases": {}, "resynth": {}}
    cases = [c for c in CASE_NAMES if c in data]
    for c in cases:
        if c == REF or REF not in data:
            continue
        oc = out["cases"].setdefault(c, {})
        for n in controllers:
            for a in MU_ANALYSES:
                r0 = data[REF].get(a, {}).get(n)
                r1 = data[c].get(a, {}).get(n)
                if r0 is None or r1 is None:
                    continue
                oc.setdefault(n, {})[a] = {
                    "from": num(r0["upper"]), "to": num(r1["upper"]), "peak_pct": pct(r0["upper"], r1["upper"]),
                    "lower_pct": pct(r0["lower"], r1["lower"]),
                    "omega_from": num(r0["omega"]), "omega_to": num(r1["omega"]),
                    "band": band_change(r0, r1)}
            w0 = data[REF].get("wcperf", {}).get(n)
            w1 = data[c].get("wcperf", {}).get(n)
            if w0 and w1:
                e = oc.setdefault(n, {})["wcperf"] = {}
                for key in ("0.5", "1"):
                    a0, a1 = w0["at"][key], w1["at"][key]
                    e[key] = {"upper_from": num(a0["upper"]), "upper_to": num(a1["upper"]),
                              "upper_pct": pct(a0["upper"], a1["upper"]),
                              "lower_from": num(a0["lower"]), "lower_to": num(a1["lower"]),
                              "lower_pct": pct(a0["lower"], a1["lower"])}
                e["curve_max_pct"] = _wc_curve_change(w0, w1)
            s0 = data[REF].get("step", {}).get(n)
            s1 = data[c].get("step", {}).get(n)
            if s0 and s1:
                e = oc.setdefault(n, {})["step"] = {}
                for lab in ("nominal", "perturbed"):
                    m0, m1 = s0[lab]["metrics"], s1[lab]["metrics"]
                    e[lab] = {k: {"from": num(m0[k]), "to": num(m1[k]), "pct": pct(m0[k], m1[k])}
                              for k in m0 if k != "finite"}
                    e[lab]["signal_diff_pct"] = signal_diffs(s0[lab]["series"], s1[lab]["series"])
                e["same_delta"] = bool(np.allclose(np.asarray(s0["delta"], float), np.asarray(s1["delta"], float)))
                e["delta_from"], e["delta_to"] = s0["delta"], s1["delta"]
                e["source_from"], e["source_to"] = s0["delta_source"], s1["delta_source"]
    for c in cases:
        for a in MU_ANALYSES:
            r0 = data[c].get(a, {}).get("k_h")
            r1 = data[c].get(a, {}).get(RESYNTH)
            if r0 is None or r1 is None:
                continue
            out["resynth"].setdefault(c, {})[a] = {
                "fixed": num(r0["upper"]), "resynth": num(r1["upper"]), "peak_pct": pct(r0["upper"], r1["upper"]),
                "band": band_change(r0, r1)}
    return out


SIGNALS = ("phi", "ny", "turn_err", "bank_err", "theta_ele_dot", "theta_rud_dot", "theta_ele_ddot",
           "theta_rud_ddot")


def signal_diffs(a: dict, b: dict) -> dict:
    """``100 · max_t |y_b(t) − y_a(t)| / max_t |y_a(t)|`` per signal (same time grid; NaN if not)."""
    out = {}
    ta, tb = np.asarray(a["t"], float), np.asarray(b["t"], float)
    for s in SIGNALS:
        if s not in a or s not in b or ta.shape != tb.shape:
            out[s] = math.nan
            continue
        ya = values(a[s])
        yb = values(b[s])
        ref = np.nanmax(np.abs(ya)) if ya.size else math.nan
        with np.errstate(all="ignore"):
            out[s] = float(100.0 * np.nanmax(np.abs(yb - ya)) / ref) if ref and np.isfinite(ref) else math.nan
    return out


def _wc_curve_change(w0: dict, w1: dict) -> dict:
    """Largest relative change of the wcperf upper bound over the α values where both are finite."""
    a = np.asarray(w0["alpha"], float)
    u0 = values(w0["upper"])
    u1 = values(w1["upper"])
    if u0.shape != u1.shape:
        return {"pct": math.nan, "alpha": math.nan}
    with np.errstate(all="ignore"):
        rel = 100 * (u1 - u0) / u0
    ok = np.isfinite(rel) & (a > 0)
    if not np.any(ok):
        return {"pct": math.nan, "alpha": math.nan}
    k = int(np.argmax(np.where(ok, np.abs(rel), -1)))
    return {"pct": float(rel[k]), "alpha": float(a[k])}


def extremes(cmp: dict, case: str, key: str = "max_sig") -> dict:
    """Largest |peak change| and largest |band change| (``key``: ``"max_sig"`` where the curve is significant,
    ``"max"`` anywhere in the band) over every controller and μ analysis of ``case``."""
    wkey = "omega_sig" if key == "max_sig" else "omega"
    best_peak, best_band = (0.0, None), (0.0, None)
    for n, per in cmp["cases"].get(case, {}).items():
        for a in MU_ANALYSES:
            e = per.get(a)
            if not e:
                continue
            if math.isfinite(e["peak_pct"]) and abs(e["peak_pct"]) >= abs(best_peak[0]):
                best_peak = (e["peak_pct"], (n, a))
            b = e["band"][key]
            if math.isfinite(b) and abs(b) >= abs(best_band[0]):
                best_band = (b, (n, a, e["band"][wkey], e["band"]["level_sig" if key == "max_sig" else "level"]))
    return {"peak": best_peak, "band": best_band}
