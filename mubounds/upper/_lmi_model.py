r"""The D,G-scaling LMI written as an affine matrix inequality in a real parameter vector.

Every scaling the bound may use is a real linear combination of fixed basis matrices:

* full block ``i`` (``r_i×c_i``): one ``d_i``; ``P_z ∋ d_i I_{c_i}``, ``P_w ∋ d_i I_{r_i}``;
* repeated scalar block (real or complex, size r): a Hermitian ``X_i = Σ x_k E_k`` (``r²`` real numbers,
  the same matrix on both sides of M);
* real scalar block: additionally ``G_i = Σ g_k E_k`` Hermitian (``r²`` numbers).

For a fixed ``β`` the LMI ``Mᴴ P_z M + j(Mᴴ G − Gᴴ M) − β² P_w ⪯ 0`` is then ``Σ_k x_k F_k(M, β) ⪯ 0``
with Hermitian m×m coefficients ``F_k``; :func:`real_symmetric` and :func:`svec` turn them into the real
vectors a conic solver takes. This module only models; :mod:`._dinkelbach` solves.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import lru_cache

import numpy as np

from ..certificate import Scalings
from ..structure import BlockStructure

__all__ = ["hermitian_basis", "Item", "LmiModel", "lmi_model", "real_symmetric", "real_symmetric_stack",
           "svec_indices", "svec"]


def hermitian_basis(r: int) -> list[np.ndarray]:
    """A real basis of the r×r Hermitian matrices: ``E_kk``, ``E_kl + E_lk``, ``j(E_kl − E_lk)`` (k < l)."""
    out = []
    for k in range(r):
        E = np.zeros((r, r), complex)
        E[k, k] = 1.0
        out.append(E)
    for k in range(r):
        for l in range(k + 1, r):
            E = np.zeros((r, r), complex)
            E[k, l] = E[l, k] = 1.0
            out.append(E)
            E = np.zeros((r, r), complex)
            E[k, l], E[l, k] = 1j, -1j
            out.append(E)
    return out


@dataclass(frozen=True)
class Item:
    """One basis element: ``kind`` ``"p"`` (a D entry) or ``"g"`` (a G entry) of block ``block``."""

    kind: str
    block: int
    E: np.ndarray  # r×r Hermitian, or the 1×1 identity for a full block's d
    diagonal: bool  # a diagonal entry of P (enters the trace normalisation and the positivity box)


class LmiModel:
    """Parametrisation of the scalings of one block structure (built once per structure, cached)."""

    def __init__(self, s: BlockStructure, use_g: bool):
        self.s = s
        self.use_g = use_g and s.has_real
        items: list[Item] = []
        for i, b in enumerate(s.blocks):
            if b.kind == "full":
                items.append(Item("p", i, np.eye(1, dtype=complex), True))
            else:
                for k, E in enumerate(hermitian_basis(b.rows)):
                    items.append(Item("p", i, E, k < b.rows))
        if self.use_g:
            for i, b in enumerate(s.blocks):
                if b.is_real:
                    for E in hermitian_basis(b.rows):
                        items.append(Item("g", i, E, False))
        self.items = tuple(items)
        self.n = len(items)
        self.p_index = np.array([k for k, it in enumerate(items) if it.kind == "p"], dtype=int)
        self.g_index = np.array([k for k, it in enumerate(items) if it.kind == "g"], dtype=int)
        self.box_index = np.array([k for k, it in enumerate(items)
                                   if it.kind == "p" and it.diagonal and s.blocks[it.block].rows == 1
                                   or it.kind == "p" and s.blocks[it.block].kind == "full"], dtype=int)
        # Repeated scalar blocks of size > 1: positivity of X_i is its own small PSD constraint.
        self.herm_blocks = [i for i, b in enumerate(s.blocks) if b.kind != "full" and b.rows > 1]
        # trace(P_w) = a_trace · x
        a = np.zeros(self.n)
        for k, it in enumerate(items):
            if it.kind == "p" and it.diagonal:
                a[k] = s.blocks[it.block].rows if s.blocks[it.block].kind == "full" else 1.0
        self.a_trace = a

    def weights(self, Z: np.ndarray) -> np.ndarray:
        r"""``a`` with ``a·x = ⟨Z, P_w(x)⟩`` for a Hermitian m×m ``Z`` (``Z = I``: ``a_trace``)."""
        s, a = self.s, np.zeros(self.n)
        for k, it in enumerate(self.items):
            if it.kind == "p":
                ws = s.w_slice(it.block)
                Zb = Z[ws, ws]
                a[k] = float(np.real(np.trace(Zb))) if s.blocks[it.block].kind == "full" else \
                    float(np.real(np.sum(Zb * it.E.T)))
        return a

    # -- coefficient matrices -------------------------------------------------------------------
    def coefficients(self, M: np.ndarray, beta: float) -> np.ndarray:
        r"""``F_k`` (n, m, m) Hermitian with ``Σ x_k F_k = Mᴴ P_z M + j(Mᴴ G − Gᴴ M) − β² P_w``."""
        s, m = self.s, self.s.m
        F = np.zeros((self.n, m, m), complex)
        b2 = beta * beta
        for k, it in enumerate(self.items):
            zs, ws = s.z_slice(it.block), s.w_slice(it.block)
            Mz = M[zs]
            if it.kind == "p":
                if s.blocks[it.block].kind == "full":
                    F[k] = Mz.conj().T @ Mz
                    F[k, ws, ws] -= b2 * np.eye(ws.stop - ws.start)
                else:
                    F[k] = Mz.conj().T @ it.E @ Mz
                    F[k, ws, ws] -= b2 * it.E
            else:
                X = np.zeros((m, m), complex)
                X[:, ws] = Mz.conj().T @ it.E
                F[k] = 1j * (X - X.conj().T)
        return F

    def block_matrix(self, x: np.ndarray, i: int, kind: str = "p") -> np.ndarray:
        """The r×r Hermitian matrix of block i's P (or G) part at parameters x."""
        r = self.s.blocks[i].rows if self.s.blocks[i].kind != "full" else 1
        out = np.zeros((r, r), complex)
        for k, it in enumerate(self.items):
            if it.block == i and it.kind == kind:
                out += x[k] * it.E
        return out

    def herm_block_basis(self, i: int) -> tuple[np.ndarray, list[np.ndarray]]:
        """Indices and real-symmetric basis matrices of block i's X_i (for its positivity constraint)."""
        idx = [k for k, it in enumerate(self.items) if it.block == i and it.kind == "p"]
        return np.array(idx, int), [real_symmetric(self.items[k].E) for k in idx]

    # -- conversion between parameters and scalings --------------------------------------------
    def scalings(self, x: np.ndarray) -> Scalings:
        s = self.s
        pz = np.zeros((s.p, s.p), complex)
        pw = np.zeros((s.m, s.m), complex)
        g = np.zeros((s.p, s.m), complex) if s.has_real else None
        for k, it in enumerate(self.items):
            zs, ws = s.z_slice(it.block), s.w_slice(it.block)
            if it.kind == "p":
                if s.blocks[it.block].kind == "full":
                    pz[zs, zs] += x[k] * np.eye(zs.stop - zs.start)
                    pw[ws, ws] += x[k] * np.eye(ws.stop - ws.start)
                else:
                    pz[zs, zs] += x[k] * it.E
                    pw[ws, ws] += x[k] * it.E
            else:
                g[zs, ws] += x[k] * it.E
        return Scalings(pz, pw, g)

    def params(self, sc: Scalings) -> np.ndarray:
        """Coordinates of structured scalings in this basis (the basis is orthogonal: ⟨E, E⟩ weights)."""
        s = self.s
        x = np.zeros(self.n)
        for k, it in enumerate(self.items):
            zs, ws = s.z_slice(it.block), s.w_slice(it.block)
            if it.kind == "p":
                blk = sc.pw[ws, ws]
                if s.blocks[it.block].kind == "full":
                    x[k] = float(np.real(np.trace(blk))) / blk.shape[0]
                else:
                    x[k] = float(np.real(np.vdot(it.E, blk))) / float(np.real(np.vdot(it.E, it.E)))
            elif sc.g is not None:
                blk = sc.g[zs, ws]
                x[k] = float(np.real(np.vdot(it.E, blk))) / float(np.real(np.vdot(it.E, it.E)))
        return x


@lru_cache(maxsize=64)
def lmi_model(s: BlockStructure, use_g: bool) -> LmiModel:
    return LmiModel(s, use_g)


def real_symmetric(H: np.ndarray) -> np.ndarray:
    """``[[Re H, −Im H], [Im H, Re H]]``: Hermitian H ⪯ 0 iff this real symmetric matrix ⪯ 0."""
    R, I = H.real, H.imag
    return np.block([[R, -I], [I, R]])


def real_symmetric_stack(F: np.ndarray) -> np.ndarray:
    R, I = F.real, F.imag
    top = np.concatenate([R, -I], axis=-1)
    bot = np.concatenate([I, R], axis=-1)
    return np.concatenate([top, bot], axis=-2)


@lru_cache(maxsize=64)
def svec_indices(n: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Row/column indices and weights of Clarabel's svec: upper triangle, column-major, off-diagonals ×√2."""
    cols, rows = np.tril_indices(n)  # (i ≤ j) ordered by column j, then row i
    w = np.where(rows == cols, 1.0, np.sqrt(2.0))
    return rows, cols, w


def svec(S: np.ndarray) -> np.ndarray:
    """svec of a real symmetric matrix (or of a stack (k, n, n) → (k, n(n+1)/2))."""
    n = S.shape[-1]
    i, j, w = svec_indices(n)
    return S[..., i, j] * w
