r"""Complex structures: a direction ``Q`` gives the exact witness ``Δ = Q/λ`` with ``λ`` an eigenvalue of
largest modulus of ``Q M`` (dividing by the complex ``λ`` rotates every block's phase, which a complex block
allows), so ``μ ≥ |λ| / max_i σ̄(Q_i)``."""

from __future__ import annotations

import numpy as np

from ._layout import _Layout
from ._result import LowerPoint, _checked

__all__ = ["max_block_norms", "complex_values", "best_complex"]


def max_block_norms(L: _Layout, Q: np.ndarray) -> np.ndarray:
    """``max_i σ̄(Q_i)`` for a stack of structured directions (B, m, p)."""
    n0 = np.max(np.abs(Q[:, L.sw, L.sz]), axis=1, initial=0.0)
    for i in L.full_idx:
        Qi = Q[:, L.s.w_slice(i), L.s.z_slice(i)]
        n0 = np.maximum(n0, np.linalg.norm(Qi, 2, axis=(1, 2)))
    return n0


def complex_values(M: np.ndarray, src: np.ndarray, L: _Layout, Q: np.ndarray):
    """Values ``|λ_max(Q_j M_{src_j})| / max_i σ̄(Q_{j,i})`` (0 where there is none) and the dominant
    eigenvalues, for a stack of directions."""
    lam = np.linalg.eigvals(Q @ M[src])
    lk = lam[np.arange(lam.shape[0]), np.argmax(np.abs(lam), axis=1)]
    n0 = max_block_norms(L, Q)
    ok = np.isfinite(lk) & (np.abs(lk) > 0) & (n0 > 0)
    val = np.where(ok, np.abs(lk) / np.where(n0 > 0, n0, 1.0), 0.0)
    return val, np.where(ok, lk, 1.0)


def best_complex(M, s, Q, val, lk, labels, iterations) -> LowerPoint | None:
    """The largest candidate among ``Q`` (B, m, p) at one matrix whose witness ``Q_j/λ_j`` checks;
    ``labels[j]`` is its (method, note)."""
    for j in np.argsort(-val, kind="stable"):
        if not val[j] > 0:
            break
        method, note = labels[j]
        r = _checked(M, s, Q[j] / lk[j], float(val[j]), method, iterations, note)
        if r is not None:
            return r
    return None
