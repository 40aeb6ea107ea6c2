r"""Index maps of a block structure, and a structured direction ``Q`` built on them.

A direction is stored as ``d`` (one scalar per w-row: the real ``q_i``, the complex scalar ``q_i`` or the phase
of a full block) and ``C[i]`` (the unit-norm matrix of full block ``i``), so that ``Q_i = d_i C_i`` and
``Q M = d[:, None] ∘ R`` with ``R`` from :func:`_rows_R`.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..structure import BlockStructure

__all__ = []

_TINY = 1e-300


class _Layout:
    """Index maps of a structure, for vectorised block operations."""

    def __init__(self, s: BlockStructure):
        self.s = s
        self.p, self.m, self.nb = s.p, s.m, len(s)
        kinds = [b.kind for b in s.blocks]
        self.kind = np.array(kinds)
        self.is_real = self.kind == "real"
        self.is_cplx = self.kind == "complex"
        self.is_full = self.kind == "full"
        lab_z = np.empty(self.p, dtype=int)
        lab_w = np.empty(self.m, dtype=int)
        sz, sw, fz, fw = [], [], [], []
        for i, b in enumerate(s.blocks):
            zs, ws = s.z_slice(i), s.w_slice(i)
            lab_z[zs] = i
            lab_w[ws] = i
            if b.is_scalar:
                sz.extend(range(zs.start, zs.stop))
                sw.extend(range(ws.start, ws.stop))
            else:
                fz.extend(range(zs.start, zs.stop))
                fw.extend(range(ws.start, ws.stop))
        self.lab_z, self.lab_w = lab_z, lab_w
        self.sz, self.sw = np.array(sz, dtype=int), np.array(sw, dtype=int)   # scalar rows, z ↔ w aligned
        self.fz, self.fw = np.array(fz, dtype=int), np.array(fw, dtype=int)
        self.lab_s = lab_w[self.sw]
        self.lab_fz, self.lab_fw = lab_z[self.fz], lab_w[self.fw]
        self.real_blocks = np.flatnonzero(self.is_real)
        self.phase_blocks = np.flatnonzero(~self.is_real)        # complex scalars and full blocks
        self.w_real_rows = self.is_real[lab_w]
        self.full_idx = [i for i in range(self.nb) if self.is_full[i]]
        # permuted coordinates for the power iteration: scalar rows first (z and w aligned), then full blocks
        self.ns = self.sz.size
        self.perm_z = np.concatenate([self.sz, self.fz]).astype(int)
        self.perm_w = np.concatenate([self.sw, self.fw]).astype(int)
        self.lab_s_p = self.lab_s
        self.lab_fz_p = self.lab_fz
        self.lab_fw_p = self.lab_fw
        self.Ss = np.zeros((self.nb, self.ns))
        self.Ss[self.lab_s, np.arange(self.ns)] = 1.0
        self.Fz = np.zeros((self.nb, self.fz.size))
        self.Fz[self.lab_fz, np.arange(self.fz.size)] = 1.0
        self.Fw = np.zeros((self.nb, self.fw.size))
        self.Fw[self.lab_fw, np.arange(self.fw.size)] = 1.0

    def bsum(self, lab, v):
        """Per-block sums of a complex vector (labels ``lab``)."""
        return (np.bincount(lab, v.real, minlength=self.nb)
                + 1j * np.bincount(lab, v.imag, minlength=self.nb))


@dataclass
class _Cand:
    """A direction ``Q``: ``d`` holds the per-row scalar of every w-row (real q_i, complex scalar q_i, or the
    phase of a full block) and ``C[i]`` the unit-norm matrix of full block ``i``; ``Q_i = d_i C_i``."""

    d: np.ndarray
    C: dict
    origin: str
    lam: complex | None = None     # a known (nearly) real eigenvalue of Q M to make exact first


def _rows_R(M, L: _Layout, C: dict) -> np.ndarray:
    """R with ``Q M = d[:, None] * R``: scalar rows copy rows of M, full-block rows are ``C_i M[z_i]``."""
    R = np.empty((L.m, M.shape[1]), dtype=complex)
    if L.sw.size:
        R[L.sw] = M[L.sz]
    s = L.s
    for i in L.full_idx:
        R[s.w_slice(i)] = C[i] @ M[s.z_slice(i)]
    return R


def _assemble_Q(L: _Layout, cand: _Cand) -> np.ndarray:
    s = L.s
    Q = np.zeros((L.m, L.p), dtype=complex)
    for i, b in enumerate(s.blocks):
        ws, zs = s.w_slice(i), s.z_slice(i)
        if b.is_scalar:
            val = cand.d[ws.start]
            if b.is_real:
                val = val.real
            Q[ws, zs] = val * np.eye(b.rows)
        else:
            Q[ws, zs] = cand.d[ws.start] * cand.C[i]
    return Q


def _block_norm_max(L: _Layout, cand: _Cand) -> float:
    n = 0.0
    for i, b in enumerate(L.s.blocks):
        ws = L.s.w_slice(i)
        if b.is_scalar:
            n = max(n, abs(cand.d[ws.start]))
        else:
            n = max(n, abs(cand.d[ws.start]) * np.linalg.norm(cand.C[i], 2) if cand.C[i].size else 0.0)
    return float(n)


def _unit(t, tiny):
    """t/|t| elementwise, 1 where |t| is negligible."""
    at = np.abs(t)
    out = np.ones_like(t)
    ok = at > tiny
    out[ok] = t[ok] / at[ok]
    return out


def _cand_from_Q(L: _Layout, Q: np.ndarray, origin: str) -> _Cand:
    d = np.ones(L.m, dtype=complex)
    C = {}
    s = L.s
    for i, blk in enumerate(s.blocks):
        ws, zs = s.w_slice(i), s.z_slice(i)
        Qi = Q[ws, zs]
        if blk.is_scalar:
            v = Qi[0, 0]
            d[ws] = v.real if blk.is_real else v
        else:
            n = np.linalg.norm(Qi, 2)
            C[i] = Qi / n if n > 0 else Qi.copy()
            d[ws] = 1.0 if n > 0 else 0.0
    return _Cand(d, C, origin)

