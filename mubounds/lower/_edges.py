r"""Exact search of the edges of the real-parameter box (deterministic: no random starts).

Fix the complex blocks at a direction ``Q_c`` (zero, or a witness's) and every real parameter but one at a
vertex ``σ``; the free one, ``x ∈ [−1, 1]``, enters ``det(I − t Q(x) M)`` affinely (a non-repeated real
scalar), so

.. math:: \det(I - tQ(x)M) = a(t) + x\,b(t), \qquad a = \det(I - tQ_0M),\; b = \det(I - tQ_1M) - a,

polynomials in ``t`` (``Q_0``/``Q_1``: the free parameter at 0/1; each a product ``Π(1 − tλ_k)`` over the
eigenvalues). A real ``x`` solves it exactly when ``Im(a(t)\overline{b(t)}) = 0``, a real polynomial: its
real roots ``t`` with ``x = −a/b ∈ [−1, 1]`` are every singular point of the edge, ``μ ≥ 1/|t|``
(``Δ = tQ(x)``). With two real parameters and complex ``M`` the smallest singular Δ lies on an edge (at least
one parameter is at ``±‖δ‖_∞``), so this is exact there; vertices (``x = ±1``), the real eigenvalues of the
vertex matrices (real ``M``: the exact real μ), and the coordinate axes are tested too. Candidates are made
exact by :func:`~._real._restore` and improved by the ascent in :func:`~._mixed.refine_mixed`.
"""

from __future__ import annotations

import itertools
import time

import numpy as np

from ._layout import _Layout, _cand_from_Q

__all__ = ["edge_candidates"]

_MAX_VERTICES = 1024       # all 2^n vertices up to n = 10 real blocks; a fixed sample beyond
_KEEP = 8                  # best distinct edge points handed on to be made exact
_REAL_ROOT = 1e-7          # |Im t| ≤ this·|t|: a real root (made exact afterwards)


def _charpoly(lam: np.ndarray) -> np.ndarray:
    """Ascending coefficients of ``Π_k (1 − t λ_k)`` for a batch of eigenvalue rows (B, m) → (B, m+1)."""
    B, m = lam.shape
    c = np.zeros((B, m + 1), complex)
    c[:, 0] = 1.0
    for k in range(m):
        c[:, 1:] = c[:, 1:] - lam[:, k, None] * c[:, :-1]
    return c


def _patterns(nr: int) -> np.ndarray:
    if 2 ** nr <= _MAX_VERTICES:
        return np.array(list(itertools.product([-1.0, 1.0], repeat=nr)))
    rng = np.random.default_rng(0)   # a fixed sample: the result must not depend on the caller's stream
    return np.unique(rng.choice([-1.0, 1.0], size=(_MAX_VERTICES, nr)), axis=0)


def edge_candidates(M: np.ndarray, L: _Layout, Qc: np.ndarray | None, deadline: float) -> list:
    """The best distinct singular points on the box's edges, vertices and axes as candidates (``_Cand``
    with its eigenvalue ``lam``), best first."""
    with np.errstate(all="ignore"):     # huge t-powers of tiny eigenvalues: such candidates are dropped
        return _edge_candidates(M, L, Qc, deadline)


def _edge_candidates(M, L, Qc, deadline) -> list:
    s = L.s
    rb = L.real_blocks
    nr = rb.size
    if nr == 0:
        return []
    Qc = np.zeros((L.m, L.p), complex) if Qc is None else Qc
    E = np.zeros((nr, L.m, L.p))
    for k, i in enumerate(rb):
        E[k, s.w_slice(i), s.z_slice(i)] = np.eye(s[i].rows)
    found = []       # (value, signed Q)

    def add_real_eigs(Qs, lam):
        for Q, row in zip(Qs, lam):
            ok = (np.abs(row.imag) <= 1e-10 * np.abs(row)) & (np.abs(row) > 0) & np.isfinite(row)
            for v in row[ok].real:
                found.append((abs(v), Q * np.sign(v), abs(v)))

    # coordinate axes: one real block alone at 1, everything else zero
    add_real_eigs(E, np.linalg.eigvals(E @ M))
    pats = _patterns(nr)
    V = Qc[None] + np.tensordot(pats, E, 1)                    # vertex directions
    lamV = np.linalg.eigvals(V @ M)
    add_real_eigs(V, lamV)
    free = [k for k, i in enumerate(rb) if s[i].rows == 1]
    for k in free:
        if time.perf_counter() > deadline:
            break
        up = np.flatnonzero(pats[:, k] > 0)                      # one vertex per edge: x = 1 there
        Q0 = V[up] - E[k][None]                                  # the free parameter at 0
        a = _charpoly(np.linalg.eigvals(Q0 @ M))
        b = _charpoly(lamV[up]) - a
        O = a[:, :, None] * np.conj(b)[:, None, :]
        m1 = a.shape[1]
        idx = np.add.outer(np.arange(m1), np.arange(m1)).ravel()
        onehot = np.zeros((m1 * m1, 2 * m1 - 1))
        onehot[np.arange(m1 * m1), idx] = 1.0
        poly = O.imag.reshape(len(up), -1) @ onehot             # coefficients of Im(a(t) b(t)̄), ascending
        for j, v in enumerate(up):
            c = poly[j]
            scale = np.max(np.abs(c))
            if not np.all(np.isfinite(c)) or not scale > 1e-13 * np.max(np.abs(O[j])):
                continue    # Im(a b̄) ≡ 0 (e.g. real M: the vertices decide) or out of range
            c = np.where(np.abs(c) > 1e-14 * scale, c, 0.0)
            nz = np.flatnonzero(c)
            if nz.size < 2:
                continue
            roots = np.roots(c[: nz[-1] + 1][::-1])
            for t in roots:
                if t == 0 or abs(t.imag) > _REAL_ROOT * abs(t):
                    continue
                t = float(t.real)
                pw = t ** np.arange(m1)
                at, bt = complex(a[j] @ pw), complex(b[j] @ pw)
                if not (np.isfinite(at) and np.isfinite(bt)):
                    continue
                if abs(bt) > 1e-9 * (abs(at) + abs(bt)):
                    x = -at / bt
                    if abs(x.imag) > 1e-6 * max(1.0, abs(x)) or abs(x.real) > 1.0 + 1e-9:
                        continue
                    x = float(np.clip(x.real, -1.0, 1.0))
                else:                                             # a ≈ b ≈ 0: every x, take the centre
                    x = 0.0
                Q = Q0[j] + x * E[k]
                found.append((1.0 / abs(t), Q * np.sign(t), 1.0 / abs(t)))
    found.sort(key=lambda e: -e[0])
    out, seen = [], []
    for val, Q, lam in found:
        if len(out) >= _KEEP:
            break
        if any(abs(val - v) <= 1e-9 * val for v in seen):
            continue
        seen.append(val)
        cand = _cand_from_Q(L, Q, "edge")
        cand.lam = complex(lam)
        out.append(cand)
    return out
