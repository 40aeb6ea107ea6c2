r"""The general path of the LMI bound: generalised Dinkelbach iteration, one step SDP per iteration solved by
Clarabel (or cvxpy), for every structure including repeated scalar blocks.

The bound ``β(P, G) = λ_max(Mᴴ P_z M + j(Mᴴ G − Gᴴ M), P_w)^{1/2}`` is quasiconvex in the scalings. From a
start (Osborne's, or given) each step solves the SDP of :mod:`._sdp` at the current exact ``β_k``, whitened
so that the current scalings are the identity, and moves to the best of a few points along the segment to
its minimiser; ``β`` decreases until the SDP's ``λ* ≥ −2 rtol`` (no scalings in the step's box certify a
smaller β) or, for structures with one scaling per block, until the step's multiplier ``W`` certifies
``β_dual(W) ≥ β(1 − rtol)`` (:func:`~mubounds.duality.dual_value`). Every iterate's bound is recomputed in
numpy from its scalings, so an inaccurate SDP can only cost tightness, never validity.
"""

from __future__ import annotations

import time
from dataclasses import dataclass

import numpy as np

from ..certificate import Scalings, _sqrt_psd, bound_from_scalings
from ..duality import G_RESIDUAL_MAX, DualBound, dual_value, supports as _one_scaling_per_block
from ..structure import BlockStructure
from ._lmi_model import lmi_model
from ._sdp import SdpFailure, solve_step

__all__ = ["LmiOutcome", "dinkelbach"]

# Box of each step (whitened): a step moves each scaling by at most this factor (docs/decisions/0003).
BOX = 10.0
# Box of the whitened g's: at least G_MAX, and twice the current largest |g|.
G_MAX = 10.0
# Fractions of the SDP step tried along the segment (β is quasiconvex along it: the first rise stops it).
STEP_FRACTIONS = (1.0, 0.5, 0.25, 0.1)
# Statuses after which a step that does not improve β means β is optimal (to the solver's accuracy).
GOOD_STATUS = {"Solved", "AlmostSolved", "optimal", "optimal_inaccurate"}
FALLBACK_BACKENDS = ("cvxpy", "cvxpy-scs")


@dataclass(frozen=True)
class LmiOutcome:
    value: float
    scalings: Scalings
    steps: int
    status: str
    failure: str | None  # None when the iteration ended without solver trouble
    dual: DualBound | None = None  # the best dual certificate met (a lower bound on the LMI optimum)


def _line_search(M, model, x, x0, Tz, Tw, beta, use_g):
    best_val, best_sc = float("inf"), None
    for t in STEP_FRACTIONS:
        cand = model.scalings(x0 + t * (x - x0))
        P_w, P_z = Tw @ cand.pw @ Tw, Tz @ cand.pz @ Tz
        G = beta * (Tz @ cand.g @ Tw) if use_g else None
        sc = Scalings(0.5 * (P_z + P_z.conj().T), 0.5 * (P_w + P_w.conj().T), G).normalized()
        val = bound_from_scalings(M, sc)
        if val < best_val:
            best_val, best_sc = val, sc
        elif best_sc is not None:
            break
    return best_val, best_sc


def _step(model, F, gmax, norm, backend, errors, deadline):
    """The step SDP by ``backend``, then each fallback backend in turn; ``None`` if every one raises."""
    for be in (backend, *[b for b in FALLBACK_BACKENDS if b != backend]):
        left = deadline - time.perf_counter()
        if left <= 0:
            errors.append("time limit")
            break
        try:
            return solve_step(model, F, gmax, be, box=BOX, norm=norm, time_limit=left)
        except SdpFailure as exc:
            errors.append(str(exc))
    return None


def dinkelbach(M: np.ndarray, s: BlockStructure, start: Scalings, *, lower: float = 0.0, rtol: float = 1e-6,
               max_steps: int = 30, deadline: float = np.inf, backend: str = "clarabel") -> LmiOutcome:
    r"""Minimise the certified bound over structured ``P ≻ 0`` (and ``G`` with real blocks) from ``start``.

    Stops when the step's multiplier certifies ``β_dual ≥ β(1 − rtol)``, when the SDP predicts less than
    ``rtol`` (``λ* > −2 rtol``: its ``λ*`` is the predicted relative decrease of ``β²``), when a step does
    not improve β, when β ≤ ``lower·(1 + rtol)`` (it meets a known lower bound), after ``max_steps`` SDPs or
    at ``deadline`` (``time.perf_counter()``). A step whose SDP raises is retried with the fallback backends;
    if all fail the best bound so far is kept and ``failure`` says why.
    """
    use_g = s.has_real
    model = lmi_model(s, use_g)
    best_sc = start.normalized()
    if use_g and best_sc.g is None:
        best_sc = Scalings(best_sc.pz, best_sc.pw, np.zeros((s.p, s.m), complex))
    best = bound_from_scalings(M, best_sc)
    steps, status, failure, best_dual, W = 0, "start", None, None, None
    certify = _one_scaling_per_block(s)
    while best > 0 and np.isfinite(best):
        if best <= lower * (1 + rtol):
            status = "met lower bound"
            break
        if steps >= max_steps:
            status = "step limit"
            break
        if time.perf_counter() > deadline:
            status = "time limit"
            break
        Tz, Tw = _sqrt_psd(best_sc.pz), _sqrt_psd(best_sc.pw)
        Tzi, Twi = np.linalg.inv(Tz), np.linalg.inv(Tw)
        Mh = Tz @ M @ Twi / best
        G0 = Tzi @ best_sc.g @ Twi / best if use_g else None
        gmax = max(G_MAX, 2.0 * float(np.max(np.abs(G0), initial=0.0))) if use_g else G_MAX
        x0 = model.params(Scalings(np.eye(s.p), np.eye(s.m), G0))
        # ⟨Z, P̃_w⟩ = tr Z with the last multiplier carried to the current coordinates (I at the first step)
        Z = np.eye(s.m) if W is None else Tw @ W @ Tw
        a = model.weights(Z)
        norm = (a, float(a @ x0))
        steps += 1
        errors: list[str] = []
        res = _step(model, model.coefficients(Mh, 1.0), gmax, norm, backend, errors, deadline)
        if res is None and errors[-1:] == ["time limit"]:
            status = "time limit"
            break
        if res is None:
            failure = "; ".join(errors)
            status = "solver trouble: " + failure
            break
        val, cand = _line_search(M, model, res.x, x0, Tz, Tw, best, use_g)
        improved = val < best * (1 - rtol)
        if val < best:
            best, best_sc = val, cand
        status = res.status
        if res.dual is not None and np.all(np.isfinite(res.dual)):
            W = Twi @ res.dual @ Twi  # the multiplier in M's coordinates
            W = W / max(float(np.real(np.trace(W))), 1e-300)
            if certify:
                db = dual_value(M, s, W)
                if db is not None and db.g_residual <= G_RESIDUAL_MAX:
                    if best_dual is None or db.value > best_dual.value:
                        best_dual = db
                    if db.value >= best * (1.0 - rtol):
                        status = "converged (dual certificate)"
                        break
        good = res.status in GOOD_STATUS  # λ* of an unfinished solve (e.g. at its time limit) predicts nothing
        if good and res.lam > -2.0 * rtol:
            status = "converged"
            break
        if not improved:
            status = "converged" if good else "time limit" if time.perf_counter() > deadline else \
                f"stalled ({res.status})"
            break
    return LmiOutcome(best, best_sc, steps, status, failure, best_dual)
