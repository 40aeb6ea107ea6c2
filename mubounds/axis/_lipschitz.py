r"""A rigorous check of a whole-axis certificate that does not trust the pencil: Lipschitz steps.

With whitened data (``P̃ = I``: ``M̃ = D_z M D_w⁻¹``, ``G̃ = D_z⁻¹ G D_w⁻¹``) and ``Φ̃(ω) = M̃ᴴM̃ + j(M̃ᴴG̃ − G̃ᴴM̃) −
β²I``, the resolvent identity ``R(ω) − R(ω₀) = −j(ω − ω₀)R(ω)R(ω₀)`` (``R(ω) = (jωI − A)⁻¹``) and
``σ_min(jωI − A) ≥ s₀ − |ω − ω₀|`` (``s₀ = σ_min(jω₀I − A)``) give, for ``|ω − ω₀| ≤ h < s₀``,

.. math::  ‖M̃(ω) − M̃(ω₀)‖ ≤ e = \frac{h‖C̃‖‖B̃‖}{s₀(s₀ − h)}, \qquad
           λ_{\max}Φ̃(ω) ≤ λ_{\max}Φ̃(ω₀) + 2e(‖M̃(ω₀)‖ + ‖G̃‖) + e^2,

so a negative ``λ_max Φ̃(ω₀)`` proves ``μ ≤ β`` on a whole step ``[ω₀, ω₀ + h]`` of computable length. For
``ω ≥ Ω > ‖A‖`` the same with ``M̃(∞) = D̃`` and ``e = ‖C̃‖‖B̃‖/(Ω − ‖A‖)`` proves the tail. The walk from ω_lo to
Ω uses, at every step, the best of the certificate's scalings there (any interval's scalings may prove any
step); it fails only where none has a margin.
"""

from __future__ import annotations

import numpy as np

from ._kyp import whitened_q

__all__ = ["lipschitz_check"]

# Fraction of the margin a step may use (the rest absorbs rounding of the norms and eigenvalues).
USE = 0.5


def _step(lam: float, a: float, K: float, s0: float) -> float:
    """Largest h with 2e·a + e² ≤ USE·(−lam), e = hK/(s0(s0 − h))."""
    if not lam < 0 or s0 <= 0:
        return 0.0
    e = -a + np.sqrt(a * a + USE * (-lam))
    return float(e * s0 * s0 / (K + e * s0)) if K > 0 else np.inf


def lipschitz_check(A, B, C, D, scalings, level: float, lo: float, hi: float, max_steps: int = 20000,
                    intervals: np.ndarray | None = None):
    """``(ok, steps, where)``: whether ``μ(M(jω)) ≤ level`` is proven on all of [lo, hi] (hi may be inf) by
    the scalings, and where the walk stopped. With ``intervals`` (k×3, one row per scalings) each step tries
    only the scalings of the intervals around ω (and their neighbours), else all."""
    data = []
    for sc in scalings:
        Bt, Ct, Dt, Q = whitened_q(B, C, D, sc, level)
        p = Ct.shape[0]
        Gt = -1j * Q[:p, p:]
        data.append((Bt, Ct, Dt, Gt, np.linalg.norm(Ct, 2) * np.linalg.norm(Bt, 2), np.linalg.norm(Gt, 2)))
    nA = np.linalg.norm(A, 2) if A.size else 0.0
    b2 = level * level

    def lam_of(Mt, Gt):
        X = Mt.conj().T @ Gt
        F = Mt.conj().T @ Mt + 1j * (X - X.conj().T) - b2 * np.eye(Mt.shape[1])
        return float(np.linalg.eigvalsh(0.5 * (F + F.conj().T))[-1]), np.linalg.norm(Mt, 2)

    end = hi
    if not np.isfinite(hi):
        # the tail [Ω, ∞) from M(∞) = D: the best scalings there, Ω where their margin allows
        best = None
        for Bt, Ct, Dt, Gt, K, g in data:
            lam, nD = lam_of(Dt, Gt)
            if lam < 0:
                e = -(nD + g) + np.sqrt((nD + g) ** 2 + USE * (-lam))
                omega = nA + K / e if e > 0 else np.inf
                best = omega if best is None else min(best, omega)
        if best is None or not np.isfinite(best):
            return False, 0, np.inf
        end = max(best, lo)
    w, steps = lo, 0
    while w < end and steps < max_steps:
        steps += 1
        s0 = float(np.linalg.svd(1j * w * np.eye(A.shape[0]) - A, compute_uv=False)[-1]) if A.size else np.inf
        h = 0.0
        near = range(len(data))
        if intervals is not None:
            inside = np.flatnonzero((intervals[:, 0] <= w * (1 + 1e-12)) & (intervals[:, 1] >= w))
            near = sorted({j for i in inside for j in (i - 1, i, i + 1) if 0 <= j < len(data)}) or near
        for Bt, Ct, Dt, Gt, K, g in (data[j] for j in near):
            Mt = Ct @ np.linalg.solve(1j * w * np.eye(A.shape[0]) - A, Bt) + Dt if A.size else Dt
            lam, nM = lam_of(Mt, Gt)
            h = max(h, min(_step(lam, nM + g, K, s0), 0.999 * s0))
        if not h > 0:
            return False, steps, w
        w = w + h
    return bool(w >= end), steps, w
