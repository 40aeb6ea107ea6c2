r"""A lower bound on the LMI optimum itself: the dual certificate that says how far a bound is from the best
the D,G scalings can give.

For a structure with one scaling ``d_i`` per block (full blocks and size-one scalars), let ``W ⪰ 0``
(m×m, ``tr W > 0``) with, for every real scalar block ``k``,

.. math::  c_k(W) = \langle j(M^H E_k - E_k^H M), W\rangle = 0 ,

``E_k`` the unit matrix at that block's ``(z_k, w_k)`` place. For any scalings of the LMI at ``β``,
``0 ≥ ⟨Mᴴ P_z M + j(Mᴴ G − Gᴴ M) − β² P_w, W⟩ = Σ_i d_i² (z_i(W) − β² w_i(W))`` with
``z_i = tr (M W Mᴴ)_{z_i z_i}`` and ``w_i = tr W_{w_i w_i}``; so no ``β`` below

.. math::  \beta_{\rm dual}(W) = \min_{i:\ w_i(W) > 0} \sqrt{z_i(W) / w_i(W)}

is certified by any D,G: ``β_dual ≤ inf_{P,G} β ≤`` every LMI bound. At an optimum whose top generalised
eigenvalue has multiplicity ``r`` the optimal ``W`` lives on that eigenspace (complementary slackness); the
solvers' step SDPs return such a ``W`` as their multiplier. Here it is only valued, from ``M`` itself in
numpy; the equalities ``c_k = 0`` hold to the solver's accuracy, which is reported.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .certificate import power_of_two_near
from .structure import BlockStructure

__all__ = ["G_RESIDUAL_MAX", "DualBound", "supports", "dual_value"]

# Largest relative G-orthogonality residual accepted, after the projection of :func:`dual_value`: rounding
# level. Any c_k ≠ 0 lets an unbounded g_k push β lower (docs/decisions/0007); W is then exactly
# G-orthogonal for a matrix within about this relative distance of M.
G_RESIDUAL_MAX = 1e-12


@dataclass(frozen=True)
class DualBound:
    r"""``value ≤`` the LMI optimum ``inf_{P,G} β(P, G)``, certified by ``W`` (m×m, ``W ⪰ 0``, ``tr W = 1``)."""

    value: float
    W: np.ndarray
    rank: int  # dimension of the eigenspace W was sought on
    g_residual: float  # max_k |c_k(W)| / (2 (z_k w_k)^{1/2}): 0 when W is exactly G-orthogonal


def supports(s: BlockStructure) -> bool:
    """True when every block has a single scaling (no repeated scalar blocks): the case handled here."""
    return all(not (b.is_scalar and b.rows > 1) for b in s.blocks)


def _psd_part(X: np.ndarray) -> np.ndarray:
    """The nearest positive semidefinite matrix to the Hermitian part of ``X`` (negative eigenvalues → 0)."""
    ev, U = np.linalg.eigh(0.5 * (X + X.conj().T))
    return (U * np.clip(ev, 0.0, None)) @ U.conj().T


def _g_orthogonal(Mt: np.ndarray, Wt: np.ndarray, zk: np.ndarray, wk: np.ndarray) -> np.ndarray:
    r"""``W' = R(I + F)R`` (``R = W^{1/2}``) with the least-norm Hermitian ``F`` in ``span{R C_k R}`` that makes
    every ``c_k(W') = ⟨C_k, W'⟩ = 0`` (``C_k = j(Mᴴ E_k − E_kᴴ M)``); ``W`` itself when ``I + F`` is not
    ``⪰ 0`` (then ``W'`` would not be a certificate) or the Gram system is singular."""
    ev, U = np.linalg.eigh(Wt)
    R = (U * np.sqrt(np.clip(ev, 0.0, None))) @ U.conj().T
    m = Wt.shape[0]
    B = np.zeros((len(zk), m, m), complex)
    for j, (z, w) in enumerate(zip(zk, wk)):
        C = np.zeros((m, m), complex)
        C[:, w] = 1j * np.conj(Mt[z])  # j Mᴴ E_k: column w_k is j (row z_k of M)ᴴ
        C = C + C.conj().T
        B[j] = R @ C @ R
    c = np.real(np.einsum("kab,ba->k", B, np.eye(m)))  # ⟨C_k, W⟩ = tr(R C_k R)
    gram = np.real(np.einsum("kab,lba->kl", B, B))
    try:
        alpha = np.linalg.lstsq(gram, -c, rcond=1e-14)[0]
    except np.linalg.LinAlgError:
        return Wt
    F = np.einsum("k,kab->ab", alpha, B)
    if np.linalg.eigvalsh(np.eye(m) + 0.5 * (F + F.conj().T))[0] < 0:
        return Wt
    return R @ (np.eye(m) + F) @ R


def dual_value(M: np.ndarray, s: BlockStructure, W: np.ndarray, rank: int | None = None) -> DualBound | None:
    r"""``β_dual(W) = min_{i: w_i > 0} (z_i(W)/w_i(W))^{1/2}`` computed from ``M`` and any Hermitian
    ``W ⪰ 0`` (projected onto the PSD cone and normalised to ``tr W = 1`` first). The G-orthogonality
    residual is reported scale-free, as ``max_k |c_k(W)| / (2 (z_k w_k)^{1/2})`` (≤ 1 by Cauchy–Schwarz).

    Everything is computed in balanced coordinates: with ``D`` structure-commuting (``d_i`` per block),
    ``M̃ = D_z M D_w⁻¹`` and ``W̃ = D_w W D_w`` give ``z̃_i = d_i² z_i``, ``w̃_i = d_i² w_i`` and
    ``c̃_k = d_k² c_k``, so the ratios and the residual are unchanged; ``d_i = w_i^{-1/2}`` makes every
    ``w̃_i = 1``, so blocks whose scalings span many decades lose no digits to the large ones. There ``W̃``
    is first made exactly G-orthogonal (:func:`_g_orthogonal`, when that keeps it ``⪰ 0``): a solver's
    multiplier satisfies ``c_k = 0`` only to its tolerance."""
    if not supports(s):
        return None
    W = 0.5 * (W + W.conj().T)
    if not np.all(np.isfinite(W)):
        return None
    n = len(s)
    wd = np.bincount(s.w_block, np.real(np.diag(W)), minlength=n)
    with np.errstate(divide="ignore"):
        d = np.where(wd > 0, 1.0 / np.sqrt(np.where(wd > 0, wd, 1.0)), 1.0)
    dz, dw = d[s.z_block], d[s.w_block]
    Wt = _psd_part(dw[:, None] * W * dw[None, :])
    # and M divided by a power of two near its largest entry (exact): z_i of 1e-200 entries would underflow
    f = power_of_two_near(float(np.max(np.abs(M), initial=0.0)))
    Mt = dz[:, None] * (M / f) / dw[None, :]
    tr = float(np.real(np.trace(Wt)))
    if not np.isfinite(tr) or tr <= 0:
        return None
    Wt = Wt / tr
    real = [i for i, b in enumerate(s.blocks) if b.is_real]
    if real:
        Wt = _g_orthogonal(Mt, Wt, np.array([s.z_slice(i).start for i in real]),
                           np.array([s.w_slice(i).start for i in real]))
        tr = float(np.real(np.trace(Wt)))
        if not np.isfinite(tr) or tr <= 0:
            return None
        Wt = Wt / tr
    # traces of the diagonal blocks of M̃ W̃ M̃ᴴ and of W̃
    z = np.bincount(s.z_block, np.real(np.sum((Mt @ Wt) * Mt.conj(), axis=1)), minlength=n)
    w = np.bincount(s.w_block, np.real(np.diag(Wt)), minlength=n)
    res = 0.0
    for i, b in enumerate(s.blocks):
        if b.is_real:
            zi, wi = s.z_slice(i).start, s.w_slice(i).start
            # ⟨j(Mᴴ E − Eᴴ M), W⟩ = −2 Im((M W)_{z,w}) for E the unit matrix at (z, w)
            c = -2.0 * float(np.imag(Mt[zi] @ Wt[:, wi]))
            res = max(res, abs(c) / max(2.0 * np.sqrt(max(z[i] * w[i], 0.0)), 1e-300))
    # Every block with w_i > 0 counts: dropping a small one assumes z_i ≥ β² w_i unchecked: docs/decisions/0007
    act = w > 0
    if not np.any(act):
        return None
    ratio = float(np.min(z[act] / w[act]))
    Wm = Wt / dw[:, None] / dw[None, :]  # the projected certificate back in M's coordinates
    Wm = Wm / float(np.real(np.trace(Wm)))
    return DualBound(f * float(np.sqrt(max(ratio, 0.0))), Wm, W.shape[0] if rank is None else rank, res)
