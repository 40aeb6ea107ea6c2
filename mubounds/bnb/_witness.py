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

A candidate is first *snapped*: ``Δ/λ`` for an admissible ``λ`` (real when the structure has real blocks) is
exactly singular when ``λ`` is an eigenvalue of ``MΔ``, so the witness carries no residual of its own search.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import scipy.linalg as sla

from ..balancing import block_norm_matrix, osborne_d_rebalanced
from ..structure import BlockStructure

__all__ = ["WitnessCheck", "balance", "balanced", "check_singular_witness", "snap", "block_nilpotent"]

_EPS = np.finfo(float).eps


@dataclass(frozen=True)
class WitnessCheck:
    ok: bool
    distance: float = np.nan      # |λ − 1| for the eigenvalue λ of MΔ nearest 1
    error: float = np.nan         # its first-order rounding error bound
    reason: str = ""

    def __bool__(self) -> bool:
        return self.ok


def balance(M: np.ndarray, s: BlockStructure) -> tuple[np.ndarray, np.ndarray]:
    """``(d_z, d_w)``: the diagonals of ``D_z`` (p,) and ``D_w`` (m,) balancing ``M`` (one ``d_i`` per block,
    which commutes with every structured Δ)."""
    N = block_norm_matrix(np.asarray(M), s)
    with np.errstate(all="ignore"):
        d, _ = osborne_d_rebalanced(N)
    d = np.asarray(d, float)
    if not np.all(np.isfinite(d)) or np.any(d <= 0):
        d = np.ones(len(s))
    return d[s.z_block], d[s.w_block]


def balanced(M: np.ndarray, scale) -> np.ndarray:
    """``D_z M D_w^{-1}``."""
    dz, dw = scale
    return dz[:, None] * np.asarray(M) / dw[None, :]


def _eigen(A: np.ndarray):
    """Eigenvalues of ``A`` with their first-order rounding error bounds ``p·ε·‖A‖_F·κ(λ)``."""
    try:
        w, vl, vr = sla.eig(A, left=True, right=True)
    except (np.linalg.LinAlgError, ValueError):
        return None
    if not np.all(np.isfinite(w)):
        return None
    nrm = float(np.linalg.norm(A))
    with np.errstate(all="ignore"):
        yx = np.abs(np.sum(vl.conj() * vr, axis=0))
        kappa = np.linalg.norm(vl, axis=0) * np.linalg.norm(vr, axis=0) / yx
    kappa = np.where(np.isfinite(kappa), kappa, np.inf)
    return w, A.shape[0] * _EPS * nrm * kappa


def check_singular_witness(M: np.ndarray, s: BlockStructure, delta: np.ndarray, value: float,
                           tol: float = 1e-6, scale=None) -> WitnessCheck:
    """``value`` is a valid lower bound of ``μ_Δ(M)`` from ``delta``: structured, ``max_i σ̄(Δ_i)·value ≤ 1 + tol``
    and ``I − MΔ`` singular in the scale-free sense of the module docstring. ``value = 0`` always checks."""
    if value == 0.0:
        return WitnessCheck(True, reason="")
    if not np.isfinite(value) or value < 0:
        return WitnessCheck(False, reason=f"invalid value {value!r}")
    delta = np.asarray(delta)
    if not np.all(np.isfinite(delta)) or not s.contains(delta, tol=1e-8):
        return WitnessCheck(False, reason="Δ does not have the block structure")
    err = float(np.max(s.block_norms(delta)) * value - 1.0)
    if err > tol:
        return WitnessCheck(False, reason=f"max block norm·value − 1 = {err:.3g}")
    scale = balance(M, s) if scale is None else scale
    eig = _eigen(balanced(M, scale) @ delta)
    if eig is None:
        return WitnessCheck(False, reason="the eigenvalues of MΔ could not be computed")
    w, bound = eig
    j = int(np.argmin(np.abs(w - 1.0)))
    dist, e = float(abs(w[j] - 1.0)), float(bound[j])
    ok = dist <= tol and e <= tol
    reason = "" if ok else (f"MΔ has no eigenvalue at 1 (nearest {complex(w[j]):.6g}): I − MΔ is not singular"
                            if dist > tol else f"the eigenvalue 1 of MΔ is ill-conditioned (error bound {e:.3g})")
    return WitnessCheck(ok, dist, e, reason)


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
