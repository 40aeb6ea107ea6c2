r"""A scale-free check that a structured Δ is destabilising, and the exact zero certificate of μ.

The generic check of :func:`~mubounds.results.check_lower_witness`, ``σ_min(I − ΔM) ≤ tol(1 + ‖M‖‖Δ‖)``, is a
backward-error test: once ``‖M‖‖Δ‖`` is large (a badly scaled ``M``, or a huge Δ) it accepts matrices that are
nowhere near singular (``det(I − MΔ) = 1`` for a nilpotent ``MΔ``). Here instead:

* ``M`` is first balanced with the diagonal scalings the structure allows (one ``d_i`` per block, Osborne's
  iteration made scale-free, :func:`mubounds.balancing.osborne_d_rebalanced`): ``M̂ = D_z M D_w^{-1}`` with
  ``D_w Δ = Δ D_z`` for every structured Δ, so ``I − M̂Δ = D_z (I − MΔ) D_z^{-1}``: the same determinant,
  the same eigenvalues of ``M̂Δ`` and ``MΔ``, and μ unchanged.
* ``det(I − MΔ) = 0`` exactly when ``MΔ`` has the eigenvalue 1: the eigenvalue ``λ`` of ``M̂Δ`` nearest 1 must
  be within a relative ``tol`` of it, *and* its first-order error bound ``p·ε·‖M̂Δ‖_F·κ(λ)`` (``κ`` the
  eigenvalue's condition number from its left and right eigenvectors) must be below ``tol`` too, so a
  rounding-level eigenvalue of a huge, nearly defective ``M̂Δ`` is not taken for a singular ``I − MΔ``.

The check itself lives in :mod:`mubounds.results` (every lower bound of :func:`mubounds.mu_lower` passes it
too); this module re-exports it. A candidate is first *snapped*: ``Δ/λ`` for an admissible ``λ`` (real when
the structure has real blocks) is exactly singular when ``λ`` is an eigenvalue of ``MΔ``, so the witness
carries no residual of its own search.
"""

from __future__ import annotations

import numpy as np

from ..results import WitnessCheck, balance, balanced, check_singular_witness, witness_eigen as _eigen
from ..structure import BlockStructure

__all__ = ["WitnessCheck", "balance", "balanced", "check_singular_witness", "snap", "block_nilpotent"]


def snap(M: np.ndarray, s: BlockStructure, delta: np.ndarray, scale=None, window: float = 1e-3) -> np.ndarray:
    """``Δ/λ`` for the admissible eigenvalue ``λ`` of ``MΔ`` nearest 1 (real when ``s`` has real blocks),
    when it is within ``window`` of 1 and well conditioned; else ``Δ`` unchanged."""
    scale = balance(M, s) if scale is None else scale
    eig = _eigen(balanced(M, scale) @ np.asarray(delta))
    if eig is None:
        return delta
    w, bound = eig
    if s.has_real:
        real = np.abs(w.imag) <= 1e-9 * np.maximum(np.abs(w), 1.0)
        w, bound = w[real].real, bound[real]
    if w.size == 0:
        return delta
    j = int(np.argmin(np.abs(w - 1.0)))
    if abs(w[j] - 1.0) > window or not bound[j] < 1e-8 or w[j] == 0:
        return delta
    return np.asarray(delta) / w[j]


def block_nilpotent(M: np.ndarray, s: BlockStructure) -> bool:
    r"""True when ``MΔ`` is nilpotent for *every* structured Δ, so ``μ_Δ(M) = 0`` exactly: the directed graph
    with an edge ``j → i`` for every block ``M[z_i, w_j]`` that is not exactly zero (self-loops included) has
    no cycle — a permutation of the blocks then makes ``MΔ`` strictly block upper triangular."""
    M = np.asarray(M)
    n = len(s)
    adj = np.array([[bool(np.any(M[s.z_slice(i), s.w_slice(j)] != 0)) for j in range(n)] for i in range(n)])
    alive = np.ones(n, bool)
    while alive.any():
        # a block nothing alive feeds (no incoming edge from an alive block): remove it
        sub = adj[np.ix_(alive, alive)]
        free = ~sub.any(axis=1)
        if not free.any():
            return False
        idx = np.flatnonzero(alive)
        alive[idx[free]] = False
    return True
