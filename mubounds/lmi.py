r"""The LMI upper bound: the optimal D,G (or D) scalings by generalised Dinkelbach iteration.

The bound ``β(P, G) = λ_max(Mᴴ P_z M + j(Mᴴ G − Gᴴ M), P_w)^{1/2}`` is quasiconvex in the scalings. From
a start (Osborne, or the neighbouring frequency's scalings) each step solves the SDP of
:mod:`mubounds.sdp` at the current exact ``β_k`` and moves to its minimiser; ``β`` decreases strictly until
the SDP's ``λ* ≥ 0`` (the optimum: no scalings certify a smaller β). Typically 3–5 SDPs, against 12–13 for
bisection. Every iterate's bound is recomputed in numpy from its scalings, so an inaccurate SDP can only
cost tightness, never validity.
"""

from __future__ import annotations

import time
from dataclasses import dataclass

import numpy as np

from .certificate import Scalings, _sqrt_psd, bound_from_scalings
from .duality import G_RESIDUAL_MAX, DualBound, certify_gap, dual_value, supports as dual_supports
from .lmi_model import lmi_model
from .sdp import SdpFailure, solve_step
from .structure import BlockStructure

G_MAX = 10.0
# Try the small dual SDP after a step only when the step's own multiplier is already this close.
POLISH_GAP = 0.05
# Trust-region box c (c⁻¹ ≤ d̃ ≤ c for each step's scalings, relative to the current ones).
BOX_START, BOX_MIN, BOX_MAX = 4.0, 1.2, 10.0
# Statuses after which a step that does not improve β means β is optimal (to the solver's accuracy).
GOOD_STATUS = {"Solved", "AlmostSolved", "optimal", "optimal_inaccurate"}


@dataclass(frozen=True)
class LmiOutcome:
    value: float
    scalings: Scalings
    steps: int
    status: str
    failure: str | None  # None when the iteration converged without solver trouble
    dual: DualBound | None = None  # the best dual certificate met (a lower bound on the LMI optimum)


def _inv_psd(T: np.ndarray) -> np.ndarray:
    return np.linalg.inv(T)


def _normalise(sc: Scalings) -> Scalings:
    return sc.normalized()


# Fractions of the SDP step tried along the segment from the current scalings: the SDP minimises a
# linearisation (λ in units of the current P_w), and when it pushes a block's d to the edge of its box the
# full step can gain far less than a partial one; β is quasiconvex, so the best of a few fractions is cheap.
STEP_FRACTIONS = (1.0, 0.5, 0.25, 0.1)


def _line_search(M, model, x, x0, Tz, Tw, beta, use_g):
    best_val, best_sc = float("inf"), None
    for t in STEP_FRACTIONS:
        cand = model.scalings(x0 + t * (x - x0))
        P_w = Tw @ cand.pw @ Tw
        P_z = Tz @ cand.pz @ Tz
        G = beta * (Tz @ cand.g @ Tw) if use_g else None
        sc = _normalise(Scalings(0.5 * (P_z + P_z.conj().T), 0.5 * (P_w + P_w.conj().T), G))
        val = bound_from_scalings(M, sc)
        if val < best_val:
            best_val, best_sc = val, sc
        elif best_sc is not None:
            break  # quasiconvex along the segment: past the minimum
    return best_val, best_sc


def dinkelbach(M: np.ndarray, s: BlockStructure, start: Scalings, *, use_g: bool | None = None,
               lower: float = 0.0, rtol: float = 1e-6, max_steps: int = 30, time_limit: float = 30.0,
               backend: str = "clarabel", fallback_backends: tuple[str, ...] = ("cvxpy", "cvxpy-scs")) -> LmiOutcome:
    r"""Minimise the certified bound over structured ``P ≻ 0`` (and ``G`` when ``use_g``) from ``start``.

    Stops when a step improves β by less than ``rtol`` (relative), when β ≤ ``lower·(1 + rtol)`` (the
    bound meets a known lower bound), after ``max_steps`` SDPs or after ``time_limit`` seconds. A step whose
    SDP fails is retried once with each backend in ``fallback_backends``; if all fail the best bound so
    far is kept and ``failure`` says why.
    """
    use_g = s.has_real if use_g is None else (use_g and s.has_real)
    model = lmi_model(s, use_g)
    best_sc = _normalise(start)
    if use_g and best_sc.g is None:
        best_sc = Scalings(best_sc.pz, best_sc.pw, np.zeros((s.p, s.m), complex))
    best = bound_from_scalings(M, best_sc)
    t0 = time.perf_counter()
    steps, status, failure, best_dual = 0, "start", None, None
    box = BOX_START
    certify = dual_supports(s) and (use_g or not s.has_real)
    while steps < max_steps and best > 0 and np.isfinite(best):
        if best <= lower * (1 + rtol):
            status = "met lower bound"
            break
        if time.perf_counter() - t0 > time_limit:
            status = "time limit"
            break
        prev = best
        Tz, Tw = _sqrt_psd(best_sc.pz), _sqrt_psd(best_sc.pw)
        Tzi, Twi = _inv_psd(Tz), _inv_psd(Tw)
        Mh = Tz @ M @ Twi / best
        g0, G0 = 0.0, None
        if use_g:
            G0 = Tzi @ best_sc.g @ Twi / best
            g0 = float(np.max(np.abs(G0), initial=0.0))
        x0 = model.params(Scalings(np.eye(s.p), np.eye(s.m), G0 if use_g else None))
        F = model.coefficients(Mh, 1.0)
        gmax = max(G_MAX, 2.0 * g0)
        steps += 1
        improved, solved, errors = False, False, []
        # A backend that raises hands the step to the next one. One that ends without a solution it trusts
        # (e.g. Clarabel's InsufficientProgress) and without improving β has, after the first step, met the
        # limit of its accuracy near the optimum: stop there. On the first step ask the next backend.
        chain = [backend, *[b for b in fallback_backends if b != backend]]
        for be in chain:
            try:
                res = solve_step(model, F, gmax, be, box=box)
            except SdpFailure as exc:
                errors.append(str(exc))
                continue
            status = res.status
            val, cand_sc = _line_search(M, model, res.x, x0, Tz, Tw, best, use_g)
            if val < best:
                improved = val < best * (1 - rtol)
                best, best_sc = val, cand_sc
            if improved or res.status in GOOD_STATUS:
                solved = True
                break
            if steps > 1:
                solved = True
                status = f"stalled ({res.status})"
                break
            errors.append(f"{be} ended with status {res.status}")
            if time.perf_counter() - t0 > time_limit:
                break
        if not solved and errors and not improved:
            failure = "; ".join(errors)
            status = "solver trouble: " + "; ".join(errors)
            break
        if certify and res.dual is not None:
            # The step's multiplier W (mapped back to M's coordinates) is a dual certificate: no D,G gives
            # a bound below β_dual(W). Once it meets the new β, the confirming SDP is not needed.
            W = Twi @ res.dual @ Twi
            db = dual_value(M, s, W)
            if db is not None and db.g_residual <= G_RESIDUAL_MAX and db.value < best * (1.0 - rtol):
                # The multiplier belongs to the step at the old β; re-balanced on its own top eigenvectors
                # (plus the new point's), one tiny SDP often certifies the new β already.
                if db.value > best * (1.0 - POLISH_GAP):
                    db = certify_gap(M, s, best_sc, best, rtol, ranks=(4,), guess=W) or db
            if db is not None and db.g_residual <= G_RESIDUAL_MAX:
                if best_dual is None or db.value > best_dual.value:
                    best_dual = db
                if db.value >= best * (1.0 - rtol):
                    status = "converged (dual certificate)"
                    break
        # |λ*| is the step's predicted relative decrease of β² (exact for the LMI at β_k, in units of the
        # current P_w), so |λ*| < 2 rtol predicts less than rtol on β: stop. (-rtol cost five more steps of
        # 1e-8 each, the box shrinking, on a point whose optimal G is at infinity; ±3e-7 to the reference.)
        if res.lam > -2.0 * rtol or not improved and box <= BOX_MIN:
            if not status.startswith("stalled"):
                status = "converged"
            break
        # Trust region: compare the achieved relative decrease of β² with the SDP's prediction −λ*.
        achieved = 1.0 - (best / prev) ** 2
        ratio = achieved / max(-res.lam, 1e-300)
        if ratio < 0.1:
            box = max(BOX_MIN, box ** 0.5)
        elif ratio > 0.5:
            box = min(BOX_MAX, box * box)
    return LmiOutcome(best, best_sc, steps, status, failure, best_dual)
