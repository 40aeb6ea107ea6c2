r"""Fast D-scaling upper bounds from the block-norm matrix: Osborne balancing and Perron scaling.

Both pick one positive ``d_i`` per block (``D_z = blockdiag(d_i I_{c_i})``, ``D_w = blockdiag(d_i I_{r_i})``,
which commute with Δ) from the n×n nonnegative block-norm matrix ``N_ij = σ̄(M[z_i, w_j])``, then return the
always-valid bound

.. math::  \mu_\Delta(M) \le \bar\sigma(D_z M D_w^{-1}),

recomputed from ``M`` itself. Real blocks are treated as complex (``G = 0``), so the bound holds for any
structure. Both are cheap and are the baseline the LMI bounds are measured against (docs/decisions/0014).
"""

from __future__ import annotations

import numpy as np

from .certificate import Scalings, bound_from_scalings, scalings_from_blocks
from .structure import BlockStructure

__all__ = ["REGULARISATION", "block_norm_matrix", "osborne_d", "perron_d", "scalings_from_d", "rebalanced",
           "osborne_d_rebalanced", "perron_d_rebalanced", "osborne_scalings", "perron_bound"]

# Relative size of the all-ones term added to the block-norm matrix: makes a reducible matrix irreducible
# (Osborne's iteration and the Perron vectors then exist and are unique); it only steers the choice of d,
# the bound itself is always computed from the unregularised M.
REGULARISATION = 1e-7


def block_norm_matrix(M: np.ndarray, s: BlockStructure) -> np.ndarray:
    """``N_ij = σ̄(M[z_i, w_j])`` (n×n, nonnegative); for an (N, p, m) stack, the (N, n, n) stack."""
    Ms = np.asarray(M)[None] if np.ndim(M) == 2 else np.asarray(M)
    n = len(s)
    out = np.empty((len(Ms), n, n))
    for i in range(n):
        zi = Ms[:, s.z_slice(i)]
        for j in range(n):
            blk = zi[:, :, s.w_slice(j)]
            out[:, i, j] = (np.linalg.norm(blk, 2, axis=(1, 2)) if blk.shape[1] * blk.shape[2] > 1
                            else np.abs(blk[:, 0, 0]))
    return out[0] if np.ndim(M) == 2 else out


def _regularised(N: np.ndarray) -> np.ndarray:
    scale = np.max(N, axis=(-2, -1), keepdims=True, initial=0.0)
    return N + REGULARISATION * np.where(scale > 0, scale, 1.0) * np.ones_like(N)


def osborne_d(N: np.ndarray, sweeps: int = 50, tol: float = 1e-6) -> tuple[np.ndarray, int]:
    r"""Osborne's iteration: ``d`` minimising ``‖D N D^{-1}‖_F`` (rows and columns of equal 2-norm off the
    diagonal). Returns ``(d, sweeps used)``; ``d`` normalised to ``max d = 1``. ``N`` may be an (K, n, n)
    stack: all K are balanced together (one vector operation per coordinate), until every one converged."""
    A = _regularised(np.asarray(N, float)[None] if np.ndim(N) == 2 else np.asarray(N, float)) ** 2
    K, n = A.shape[0], A.shape[1]
    A = A * (1.0 - np.eye(n))  # off the diagonal only
    d = np.ones((K, n))
    k = 0
    for k in range(1, sweeps + 1):
        worst = 0.0
        for i in range(n):
            # squared row/column norms of D N D^{-1} at i, off the diagonal
            q = (d[:, i, None] / d) ** 2
            r = np.sum(A[:, i, :] * q, axis=1)
            c = np.sum(A[:, :, i] / q, axis=1)
            with np.errstate(divide="ignore", invalid="ignore"):
                f = np.where((r > 0) & (c > 0), (c / r) ** 0.25, 1.0)
            worst = max(worst, float(np.max(np.abs(f - 1.0))))
            d[:, i] *= f
        if worst < tol:
            break
    d = d / d.max(axis=1, keepdims=True)
    return (d[0] if np.ndim(N) == 2 else d), k


def perron_d(N: np.ndarray) -> np.ndarray:
    r"""Perron scaling ``d_i = sqrt(y_i / x_i)`` from the right (``N x = ρ x``) and left (``Nᵀ y = ρ y``) Perron
    vectors, which makes both Perron vectors of ``D N D^{-1}`` equal."""
    A = _regularised(N)
    if A.shape[0] == 1:
        return np.ones(1)
    w, V = np.linalg.eig(A)
    k = int(np.argmax(w.real))
    x = np.abs(V[:, k].real)
    w2, U = np.linalg.eig(A.T)
    y = np.abs(U[:, int(np.argmax(w2.real))].real)
    tiny = 1e-300
    d = np.sqrt((y + tiny) / (x + tiny))
    return d / d.max()


def scalings_from_d(s: BlockStructure, d: np.ndarray, with_g: bool = False) -> Scalings:
    """Scalings with ``P = d_i² I`` on block i (and ``G = 0`` if ``with_g``)."""
    p = [float(di) ** 2 for di in d]
    g = [0.0 for _ in d] if with_g else None
    return scalings_from_blocks(s, p, g)


def rebalanced(N: np.ndarray, balance, rounds: int = 12, tol: float = 1e-3) -> tuple[np.ndarray, int]:
    r"""``balance``'s ``d`` computed again on the balanced matrix until it stops moving: the regularisation
    is relative to the largest entry, so one pass cannot balance entries more than ~7 decades apart; each
    further pass works on ``D N D⁻¹`` (``N_ij d_i/d_j``), whose spread the previous one reduced, which makes
    the result invariant under structure-commuting scalings over many decades. ``balance(Ns)`` maps a
    (K, n, n) stack to ``(d (K, n), work)``. Returns ``(d, total work)``."""
    N = np.asarray(N, float)
    single = N.ndim == 2
    Ns = N[None] if single else N
    d = np.ones(Ns.shape[:2])
    total = 0
    for _ in range(rounds):
        f, k = balance(Ns * d[:, :, None] / d[:, None, :])
        total += k
        d = d * f
        d = d / d.max(axis=1, keepdims=True)
        if float(np.max(np.abs(np.log(f / f.max(axis=1, keepdims=True))), initial=0.0)) < tol:
            break
    return (d[0] if single else d), total


def osborne_d_rebalanced(N: np.ndarray) -> tuple[np.ndarray, int]:
    """Osborne's ``d`` made scale-free by :func:`rebalanced`: ``(d, sweeps)``."""
    return rebalanced(N, osborne_d)


def perron_d_rebalanced(N: np.ndarray) -> np.ndarray:
    """The Perron ``d`` made scale-free by :func:`rebalanced`."""
    return rebalanced(N, lambda Ns: (np.array([perron_d(Nk) for Nk in Ns]), 1))[0]


def osborne_scalings(Ms: np.ndarray, s: BlockStructure) -> tuple[list[Scalings], int]:
    """Osborne scalings of every matrix of an (N, p, m) stack, balanced together (and rebalanced until
    scale-free, :func:`osborne_d_rebalanced`): ``(scalings, sweeps)``."""
    d, k = osborne_d_rebalanced(block_norm_matrix(Ms, s))
    return [scalings_from_d(s, di, with_g=s.has_real) for di in d], k


def perron_bound(M: np.ndarray, s: BlockStructure) -> tuple[float, Scalings, int]:
    """Perron-scaled bound σ̄(D_z M D_w⁻¹) (Perron vectors rebalanced until scale-free):
    ``(bound, scalings, 1)``."""
    d = perron_d_rebalanced(block_norm_matrix(M, s))
    sc = scalings_from_d(s, d, with_g=s.has_real)
    return bound_from_scalings(M, sc), sc, 1
