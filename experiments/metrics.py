"""Cross-case comparisons computed from the per-case results (everything the report quotes).

``data[case][analysis][controller]`` is the per-case result (as loaded from ``DIR/<case>/<analysis>.json``).
"""

from __future__ import annotations

import math

import numpy as np

from .common import BAND, CASE_NAMES, MU_ANALYSES, RESYNTH, num

REF = "original"


def pct(a, b) -> float:
    """Relative change from a to b in %."""
    a, b = num(a), num(b)
    if not (math.isfinite(a) and math.isfinite(b)) or a == 0:
        return math.nan
    return 100.0 * (b - a) / a


def curve(res: dict):
    c = res["curve"]
    return (np.asarray(c["omega"], float), np.array([num(x) for x in c["upper"]]),
            np.array([num(x) for x in c["lower"]]))


def band_change(ref: dict, other: dict, band=BAND) -> dict:
    """Relative change of the upper curve, other vs ref, in % over the band: the largest in magnitude
    (signed, with its frequency), the mean, and the fraction of band frequencies where other > ref."""
    w0, u0, _ = curve(ref)
    w1, u1, _ = curve(other)
    if w0.shape != w1.shape or not np.allclose(w0, w1):
        u1 = np.interp(np.log(w0), np.log(w1), u1)
    rel = 100.0 * (u1 - u0) / np.where(u0 > 0, u0, np.nan)
    m = (w0 >= band[0]) & (w0 <= band[1]) & np.isfinite(rel)
    if not np.any(m):
        return {"max": math.nan, "max_abs": math.nan, "omega": math.nan, "mean": math.nan, "higher": math.nan,
                "points": 0}
    r, w = rel[m], w0[m]
    k = int(np.argmax(np.abs(r)))
    full = np.isfinite(rel)
    kf = int(np.nanargmax(np.abs(np.where(full, rel, np.nan)))) if np.any(full) else 0
    return {"max": float(r[k]), "max_abs": float(abs(r[k])), "omega": float(w[k]), "mean": float(np.mean(r)),
            "higher": float(np.mean(r > 0)), "points": int(m.sum()),
            "max_anywhere": float(rel[kf]) if np.any(full) else math.nan, "omega_anywhere": float(w0[kf])}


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


def _wc_curve_change(w0: dict, w1: dict) -> dict:
    """Largest relative change of the wcperf upper bound over the α values where both are finite."""
    a = np.asarray(w0["alpha"], float)
    u0 = np.array([num(x) for x in w0["upper"]])
    u1 = np.array([num(x) for x in w1["upper"]])
    if u0.shape != u1.shape:
        return {"pct": math.nan, "alpha": math.nan}
    rel = 100 * (u1 - u0) / u0
    ok = np.isfinite(rel) & (a > 0)
    if not np.any(ok):
        return {"pct": math.nan, "alpha": math.nan}
    k = int(np.argmax(np.where(ok, np.abs(rel), -1)))
    return {"pct": float(rel[k]), "alpha": float(a[k])}


def extremes(cmp: dict, case: str) -> dict:
    """Largest |peak change| and largest |band change| over every controller and μ analysis of ``case``."""
    best_peak, best_band = (0.0, None), (0.0, None)
    for n, per in cmp["cases"].get(case, {}).items():
        for a in MU_ANALYSES:
            e = per.get(a)
            if not e:
                continue
            if math.isfinite(e["peak_pct"]) and abs(e["peak_pct"]) >= abs(best_peak[0]):
                best_peak = (e["peak_pct"], (n, a))
            b = e["band"]["max"]
            if math.isfinite(b) and abs(b) >= abs(best_band[0]):
                best_band = (b, (n, a, e["band"]["omega"]))
    return {"peak": best_peak, "band": best_band}
