"""How far the study's numbers move when k_h is regenerated in the environment at hand.

k_h is the H∞ central controller at a γ one bisection step above the optimum; near the optimum the
Riccati solutions are ill-conditioned, so another LAPACK/BLAS build or CPU kernel gives a slightly
different controller, and every number computed with it moves too. The study regenerates k_h on the
original case (``k_h_resynth``), analyses it beside the stored ``shuttle/data/k_h.npz`` and reports the
relative differences: digits below that level are environment noise, not results.

Where this environment reproduces the stored k_h bit for bit, that comparison shows nothing; so the run
also designs k_h from the plant data perturbed by a few units in the last place (seeded), which is in
effect what another build's rounding does, and compares the bounds of those controllers with the stored
k_h's at the same frequencies (:func:`rounding_sensitivity`).
"""

from __future__ import annotations

import math

import numpy as np

from .common import MU_ANALYSES, RESYNTH, controller, num

__all__ = ["controller_drift", "analysis_drift", "rounding_sensitivity", "meaningful_digits"]

REF_CASE = "original"


def _rel(a: float, b: float) -> float:
    a, b = num(a), num(b)
    if a == b:
        return 0.0
    if not (math.isfinite(a) and math.isfinite(b)):
        return math.inf
    return abs(b - a) / max(abs(a), abs(b))


def controller_drift(omega=None) -> dict:
    """Stored vs regenerated k_h on the original case: γ of both and the response difference
    ``max_ω σ̄(K₁(jω) − K₀(jω)) / max_ω σ̄(K₀(jω))`` on ``omega`` (default 200 points, 1e-2…1e3 rad/s)."""
    w = np.logspace(-2, 3, 200) if omega is None else np.asarray(omega, float)
    K0, info0 = controller("k_h", REF_CASE)
    K1, info1 = controller(RESYNTH, REF_CASE)
    return {"case": REF_CASE, "gamma_stored": info0.get("gamma"), "gamma_regenerated": info1.get("gamma"),
            "response_rel_diff": _response_diff(K0, K1, w),
            "states_stored": int(K0.nstates), "states_regenerated": int(K1.nstates)}


def _response_diff(K0, K1, w) -> float:
    """``max_ω σ̄(K₁(jω) − K₀(jω)) / max_ω σ̄(K₀(jω))``."""
    from mubounds.synthesis.hinf import frequency_response

    G0, G1 = frequency_response(K0, w), frequency_response(K1, w)
    scale = float(np.max(np.linalg.norm(G0, 2, axis=(1, 2))))
    diff = float(np.max(np.linalg.norm(G1 - G0, 2, axis=(1, 2))))
    return diff / scale if scale > 0 else math.inf


def _bounds_at(K, omegas: dict) -> dict:
    """NP σ̄ and the RS/RP μ upper bounds (rtol 1e-9) of ``closed_loop(olic(original), K)`` at ``omegas[a]``."""
    import shuttle
    from mubounds import frequency_response, mu_upper

    from .mu_analysis import BLOCKS, analysed_system, sigma_perf

    cl = shuttle.closed_loop(shuttle.olic(REF_CASE), K)
    out = {}
    for a, w in omegas.items():
        if a == "np":
            out[a] = float(sigma_perf(cl, [w])[0])
        else:
            H = frequency_response(analysed_system(a, cl), [w])[0]
            out[a] = float(mu_upper(H, BLOCKS[a], rtol=1e-9).value)
    return out


def rounding_sensitivity(omegas: dict, *, trials: int = 3, ulps: float = 4.0, seed: int = 0,
                         omega=None) -> dict:
    """k_h designed from ``olic_h`` with every state-space entry multiplied by ``1 + ulps·ε·u`` (ε = 2⁻⁵²,
    u uniform in [−1, 1], ``trials`` seeded draws), against the stored k_h: the largest relative change of the
    controller's response and of each bound at the stored k_h's peak frequency ``omegas[analysis]``."""
    import control
    import shuttle

    w = np.logspace(-2, 3, 200) if omega is None else np.asarray(omega, float)
    K0, _ = controller("k_h", REF_CASE)
    ref = _bounds_at(K0, omegas)
    P = shuttle.hinf_plant(REF_CASE)
    rng = np.random.default_rng(seed)
    eps = ulps * np.finfo(float).eps
    resp, gammas, rel = 0.0, [], {a: 0.0 for a in omegas}
    for _ in range(trials):
        mats = [np.asarray(getattr(P, m), float) for m in "ABCD"]
        Pk = control.ss(*(x * (1 + eps * rng.uniform(-1, 1, x.shape)) for x in mats))
        res = shuttle.design_k_h(REF_CASE, plant=Pk)
        gammas.append(float(res.gamma))
        resp = max(resp, _response_diff(K0, res.controller, w))
        for a, v in _bounds_at(res.controller, omegas).items():
            rel[a] = max(rel[a], _rel(ref[a], v))
    return {"trials": trials, "ulps": ulps, "seed": seed, "gammas": gammas, "response_rel_diff": resp,
            "omega": {a: float(v) for a, v in omegas.items()}, "stored": ref, "bound_rel_diff": rel,
            "max_rel": max(rel.values()) if rel else 0.0}


def analysis_drift(data: dict) -> dict:
    """Per analysis (``np``, ``rs_complex``, ``rs_real``, ``rp``) on the original case: stored and regenerated
    k_h's peak upper and lower bounds and their relative differences; ``max_rel`` over all of them.
    Empty when the run has no ``k_h_resynth`` on the original case."""
    per = {}
    for a in MU_ANALYSES:
        r0 = data.get(REF_CASE, {}).get(a, {}).get("k_h")
        r1 = data.get(REF_CASE, {}).get(a, {}).get(RESYNTH)
        if r0 is None or r1 is None:
            continue
        per[a] = {"upper_stored": num(r0["upper"]), "upper_regenerated": num(r1["upper"]),
                  "upper_rel": _rel(r0["upper"], r1["upper"]),
                  "lower_stored": num(r0["lower"]), "lower_regenerated": num(r1["lower"]),
                  "lower_rel": _rel(r0["lower"], r1["lower"])}
    if not per:
        return {}
    worst = max(max(v["upper_rel"], v["lower_rel"]) for v in per.values())
    return {"case": REF_CASE, "analyses": per, "max_rel": worst}


def reproducibility(data: dict, controller: dict | None = None, rounding: dict | None = None) -> dict:
    """The record the study stores and reports: ``regenerated`` (:func:`analysis_drift` with the
    :func:`controller_drift` as ``controller``), ``rounding`` (:func:`rounding_sensitivity`), the larger of
    their relative changes as ``max_rel`` and the significant ``digits`` that survive it (empty dict when
    neither was measured)."""
    regen = analysis_drift(data)
    if regen and controller:
        regen["controller"] = controller
    parts = [r["max_rel"] for r in (regen, rounding) if r]
    if not parts:
        return {}
    worst = max(parts)
    return {"regenerated": regen, "rounding": rounding or {}, "max_rel": worst, "digits": meaningful_digits(worst)}


def meaningful_digits(rel: float) -> int | None:
    """Significant digits that survive a relative perturbation ``rel`` (None when ``rel`` is 0: nothing
    was seen to move, which says nothing about other environments)."""
    if rel == 0:
        return None
    if not math.isfinite(rel) or rel >= 1:
        return 0
    return int(math.floor(-math.log10(2 * rel)))
