r"""Sub-boxes of the real parameters and the shifted, scaled μ problem of each.

A node is a box of the real parameters, ``δ_i ∈ [c_i − ρ_i, c_i + ρ_i]`` (absolute units, one per real
block, repeated blocks ``δ_i I``), together with a radius ``κ`` for the complex blocks (``σ̄(Δ_j) ≤ κ``).
Writing ``Δ = D_c + S Δ̂`` with ``D_c = blockdiag(c_i I, 0)`` (m×p), ``S = diag(ρ_i I, κ I)`` (m×m) and
``Δ̂`` in the unit ball of the same structure,

.. math::

    I - M\Delta = (I - M D_c)\,\bigl(I - \hat M \hat\Delta\bigr), \qquad
    \hat M = (I - M D_c)^{-1} M S ,

so when ``I − M D_c`` is invertible, ``I − MΔ`` is singular exactly when ``I − M̂Δ̂`` is. A certified
``μ_Δ̂(M̂) ≤ u < 1`` therefore proves that no singular ``Δ`` has its real part in the box and every complex
block of ``σ̄ < κ/u`` (:func:`shifted`; :func:`to_delta` maps a ``Δ̂`` back).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..structure import BlockStructure
from ._witness import balance, balanced

__all__ = ["Box", "real_blocks", "center_delta", "scaling", "shifted", "to_delta"]


@dataclass(frozen=True)
class Box:
    """Real parameters ``δ ∈ [center − radius, center + radius]`` (one entry per real block, absolute)."""

    center: np.ndarray
    radius: np.ndarray

    @property
    def distance(self) -> float:
        r"""``min_{δ ∈ box} ‖δ‖_∞``: every Δ with its real part in the box has at least this norm."""
        gap = np.abs(self.center) - self.radius
        return float(np.max(np.maximum(gap, 0.0), initial=0.0))

    @property
    def reach(self) -> float:
        r"""``max_{δ ∈ box} ‖δ‖_∞``."""
        return float(np.max(np.abs(self.center) + self.radius, initial=0.0))

    def split(self, i: int) -> tuple["Box", "Box"]:
        """The two halves along parameter ``i`` (exact in binary floating point)."""
        r = self.radius.copy()
        r[i] *= 0.5
        lo, hi = self.center.copy(), self.center.copy()
        lo[i] -= r[i]
        hi[i] += r[i]
        return Box(lo, r), Box(hi, r.copy())

    def clipped(self, k: float) -> "Box | None":
        """The part inside the cube ``[−k, k]^n`` (None if empty): nothing outside it needs covering."""
        a = np.maximum(self.center - self.radius, -k)
        b = np.minimum(self.center + self.radius, k)
        if np.any(b <= a):
            return None
        return Box(0.5 * (a + b), 0.5 * (b - a))


def real_blocks(s: BlockStructure) -> np.ndarray:
    """Indices of the real scalar blocks (the branched parameters, in block order)."""
    return np.array([i for i, b in enumerate(s.blocks) if b.is_real], dtype=int)


def center_delta(s: BlockStructure, box: Box) -> np.ndarray:
    """``D_c``: the real blocks at the box centre, complex blocks zero (m×p)."""
    rb = list(real_blocks(s))
    parts = [box.center[rb.index(i)] if b.is_real else np.zeros((b.rows, b.cols)) for i, b in enumerate(s.blocks)]
    return s.assemble(parts)


def scaling(s: BlockStructure, box: Box, kappa: float) -> np.ndarray:
    """The diagonal of ``S`` (m,): ``ρ_i`` on the columns of real block i, ``κ`` on the complex ones."""
    out = np.full(s.m, float(kappa))
    for k, i in enumerate(real_blocks(s)):
        out[s.w_slice(i)] = box.radius[k]
    return out


def shifted(M: np.ndarray, s: BlockStructure, box: Box, kappa: float, scale=None) -> tuple[np.ndarray, float]:
    r"""``M̂ = (I − M D_c)^{-1} M S`` and the condition number of ``I − M D_c`` (``inf`` if singular).

    Both are computed on the balanced problem (``scale = (d_z, d_w)`` from :func:`._witness.balance`, computed
    if not given): ``D_z (I − M D_c) D_z^{-1} = I − M_b D_c`` with ``M_b = D_z M D_w^{-1}`` (``D_c`` and ``S``
    commute with the block scalings), so the condition number — the test whether the leaf's centre is
    (nearly) singular — does not depend on how ``M`` is scaled, and ``M̂ = D_z^{-1}(I − M_b D_c)^{-1} M_b S D_w``
    is the same matrix, solved without the scaling's rounding."""
    dz, dw = balance(M, s) if scale is None else scale
    Mb = balanced(M, (dz, dw))
    A = np.eye(s.p) - Mb @ center_delta(s, box)
    with np.errstate(all="ignore"):
        cond = float(np.linalg.cond(A))
    if not np.isfinite(cond) or cond > 1e12:
        return np.full((s.p, s.m), np.nan, complex), np.inf
    X = np.linalg.solve(A, Mb * scaling(s, box, kappa)[None, :])
    return X / dz[:, None] * dw[None, :], cond


def to_delta(s: BlockStructure, box: Box, kappa: float, delta_hat: np.ndarray) -> np.ndarray:
    """``Δ = D_c + S Δ̂`` (a singular ``I − M̂Δ̂`` gives a singular ``I − MΔ``)."""
    return center_delta(s, box) + scaling(s, box, kappa)[:, None] * delta_hat
