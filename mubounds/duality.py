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
eigenvalue has multiplicity ``r``, the optimal ``W`` lives on that eigenspace (complementary slackness), so a
``W = V Y Vᴴ`` over the top ``k ≥ r`` eigenvectors ``V`` at the current scalings, with the ``k×k``
``Y ⪰ 0`` found by one tiny SDP (Clarabel), certifies the current bound to within ``rtol`` in milliseconds
— no full-size SDP needed. The value is recomputed from ``W`` in numpy; the equalities ``c_k = 0`` hold to
the SDP's accuracy, which is reported.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import lru_cache

import numpy as np
import scipy.sparse as sp

from .certificate import Scalings, power_of_two_near
from .lmi_model import hermitian_basis, svec
from .sdp import _clarabel_settings, _reraise_control_flow
from .structure import BlockStructure

# Largest relative G-orthogonality residual accepted: about the SDP's feasibility tolerance. A larger one
# means the multiplier of some g_k is not zero, and β_dual would not bound the D,G optimum.
G_RESIDUAL_MAX = 1e-7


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


@lru_cache(maxsize=16)
def _basis(k: int):
    """Hermitian basis (k², k, k), the PSD map ``y ↦ svec([[Re Y, −Im Y], [Im Y, Re Y]])`` and trace row."""
    B = np.array(hermitian_basis(k))
    emb = np.block([[B.real, -B.imag], [B.imag, B.real]])
    return B, svec(emb).T.copy(), np.einsum("jaa->j", B).real


def _psd_part(X: np.ndarray) -> np.ndarray:
    """The nearest positive semidefinite matrix to the Hermitian part of ``X`` (negative eigenvalues → 0)."""
    ev, U = np.linalg.eigh(0.5 * (X + X.conj().T))
    return (U * np.clip(ev, 0.0, None)) @ U.conj().T


def _functionals(A: np.ndarray, V: np.ndarray, s: BlockStructure, real: list[int], B: np.ndarray):
    """Coefficients of ``z_i``, ``w_i`` and ``c_k`` as linear functions of ``y`` (``Y = Σ y_j B_j``)."""
    AV = A @ V
    n, k = len(s), V.shape[1]
    # Σ over a block's rows of the outer products conj(v_r) v_rᵀ: one indicator product per side
    Zs = (np.eye(n)[s.z_block].T @ (AV.conj()[:, :, None] * AV[:, None, :]).reshape(len(AV), -1))
    Ws = (np.eye(n)[s.w_block].T @ (V.conj()[:, :, None] * V[:, None, :]).reshape(len(V), -1))
    Zs, Ws = Zs.reshape(n, k, k), Ws.reshape(n, k, k)
    Cs = []
    for i in real:
        z, w = s.z_slice(i).start, s.w_slice(i).start
        va, vw = AV[z].conj(), V[w]  # Vᴴ Aᴴ e_z and e_wᵀ V
        Cs.append(1j * (np.outer(va, vw) - np.outer(vw.conj(), va.conj())))
    coef = lambda X: np.einsum("iab,jba->ij", X, B).real  # noqa: E731  tr(X_i B_j)
    C = np.array(Cs) if Cs else np.zeros((0,) + B.shape[1:])
    return coef(Zs), coef(Ws), coef(C)


def _dual_problem(M: np.ndarray, s: BlockStructure, sc: Scalings, beta: float, k: int, rtol: float,
                  guess: np.ndarray | None):
    r"""Clarabel data ``(q, A, b, cones)`` of the certificate SDP at ``sc`` (see :func:`dual_bound`) and what
    turns its solution back into ``W``: ``(V, B, dw)``; ``None`` when the structure is not supported."""
    import clarabel

    if not supports(s) or not np.isfinite(beta) or beta <= 0:
        return None
    dz = np.sqrt(np.real(np.diag(sc.pz)))
    dw = np.sqrt(np.real(np.diag(sc.pw)))
    A = (dz[:, None] * M / dw[None, :]) / beta  # unit bound: the SDP's tolerances are then relative
    H = A.conj().T @ A
    # The target is the D,G optimum whenever the structure has real blocks: W must be G-orthogonal then,
    # whether or not these scalings use G.
    real = [i for i, b in enumerate(s.blocks) if b.is_real]
    if sc.g is not None and real:
        Gh = sc.g / dz[:, None] / dw[None, :] / beta
        X = A.conj().T @ Gh
        H = H + 1j * (X - X.conj().T)
    k = int(min(max(k, 1), s.m))
    V = np.linalg.eigh(0.5 * (H + H.conj().T))[1][:, ::-1][:, :k]
    if guess is not None:
        GV = np.linalg.eigh(dw[:, None] * guess * dw[None, :])[1]  # the guess in whitened coordinates
        Q, _ = np.linalg.qr(np.hstack([GV[:, ::-1][:, :k], V]))
        V = Q[:, : min(2 * k, s.m)]
        k = V.shape[1]
    B, psd_map, tr_row = _basis(k)
    cz, cw, cc = _functionals(A, V, s, real, B)
    nb, n = len(B), len(s)
    t = (1.0 - rtol) ** 2
    nv = nb + 1
    A_eq = np.zeros((1 + len(cc), nv))
    A_eq[0, :nb] = tr_row
    A_eq[1:, :nb] = cc
    b_eq = np.zeros(1 + len(cc))
    b_eq[0] = 1.0
    A_in = np.zeros((n, nv))
    A_in[:, :nb] = -(cz - t * cw)
    A_in[:, nb] = 1.0
    A_psd = np.zeros((psd_map.shape[0], nv))
    A_psd[:, :nb] = -psd_map
    q = np.zeros(nv)
    q[nb] = -1.0
    cones = [clarabel.ZeroConeT(len(b_eq)), clarabel.NonnegativeConeT(n), clarabel.PSDTriangleConeT(2 * k)]
    rows = np.concatenate([b_eq, np.zeros(n + psd_map.shape[0])])
    return q, np.vstack([A_eq, A_in, A_psd]), rows, cones, (V, B, dw)


def _dual_from(M: np.ndarray, s: BlockStructure, y: np.ndarray, back) -> DualBound | None:
    """The certificate from the SDP's ``y``: ``Y`` made PSD, mapped to M's coordinates, valued from M."""
    V, B, dw = back
    y = np.asarray(y, float)[: len(B)]
    if y.size != len(B) or not np.all(np.isfinite(y)):
        return None
    Y = _psd_part(np.einsum("j,jab->ab", y, B))  # the solver's Y may be indefinite by its tolerance
    # W in M's coordinates (P_w = D_w²): W = D_w⁻¹ V Y Vᴴ D_w⁻¹; its value is recomputed from M alone.
    Wm = (V @ Y @ V.conj().T) / dw[:, None] / dw[None, :]
    return dual_value(M, s, Wm, rank=V.shape[1])


def _solve(q, A, b, cones):
    """Clarabel on ``min qᵀx`` s.t. ``b − A x ∈ cones`` (no quadratic term); ``x`` or ``None``.
    Tolerance 1e-8 at unit β: the target is aimed ``rtol/2`` inside the bound, so an ``s`` short by 1e-8 still
    certifies, and the value is recomputed from W in any case (1e-10 cost 30% more iterations)."""
    import clarabel

    nv = len(q)
    A = sp.csc_matrix(A)
    # Stored zeros must go: with them in A (scipy's block_diag of dense blocks keeps every zero) Clarabel
    # 0.11 returned wrong solutions here (certificate gaps 0.3-0.7 instead of 3e-7), without an error.
    A.eliminate_zeros()
    try:
        sol = clarabel.DefaultSolver(sp.csc_matrix((nv, nv)), q, A, b, cones,
                                     _clarabel_settings(1e-8)).solve()
    except BaseException as exc:  # noqa: BLE001 - Clarabel's Rust panic is a BaseException
        _reraise_control_flow(exc)
        return None
    return np.asarray(sol.x, float)


def dual_bound(M: np.ndarray, s: BlockStructure, sc: Scalings, beta: float, k: int,
               rtol: float = 1e-6, guess: np.ndarray | None = None) -> DualBound | None:
    r"""Seek ``W`` on the top-``k`` eigenspace of the whitened pencil at ``sc`` that certifies
    ``β_dual ≥ β(1 − rtol)`` (one SDP: ``max s`` s.t. ``z_i − t w_i ≥ s``, ``c_k = 0``, ``tr Y = 1``,
    ``Y ⪰ 0``, ``t = (1 − rtol)²`` at unit β). Returns the certificate with its exact ``β_dual`` (which may
    fall short of the target), or ``None`` when the SDP gives no usable ``Y``. With ``guess`` (a dual
    matrix in M's coordinates, e.g. the last step SDP's multiplier) the subspace also holds its top-``k``
    eigenvectors: near a non-attained optimum (a d_i → 0) the dual lives off the top eigenspace."""
    prob = _dual_problem(M, s, sc, beta, k, rtol, guess)
    if prob is None:
        return None
    x = _solve(*prob[:4])
    return None if x is None else _dual_from(M, s, x, prob[4])


def dual_bounds(Ms, s: BlockStructure, scs, betas, k: int, rtol: float = 1e-6) -> list[DualBound | None]:
    """:func:`dual_bound` for many points at once: their SDPs are independent, so they are stacked into one
    block-diagonal Clarabel problem (the sum of their objectives) and solved in one call; each certificate
    is then valued from its own matrix, so a point the joint solve leaves inaccurate only fails its check."""
    probs = [_dual_problem(M, s, sc, b, k, rtol, None) for M, sc, b in zip(Ms, scs, betas)]
    live = [i for i, p in enumerate(probs) if p is not None]
    out: list[DualBound | None] = [None] * len(probs)
    if not live:
        return out
    x = _solve(np.concatenate([probs[i][0] for i in live]),
               sp.block_diag([probs[i][1] for i in live], format="csc") if len(live) > 1 else probs[live[0]][1],
               np.concatenate([probs[i][2] for i in live]), [c for i in live for c in probs[i][3]])
    if x is None:
        return out
    at = 0
    for i in live:
        nv = len(probs[i][0])
        out[i] = _dual_from(Ms[i], s, x[at: at + nv], probs[i][4])
        at += nv
    return out


def dual_value(M: np.ndarray, s: BlockStructure, W: np.ndarray, rank: int | None = None) -> DualBound | None:
    r"""``β_dual(W) = min_{i: w_i > 0} (z_i(W)/w_i(W))^{1/2}`` computed from ``M`` and any Hermitian
    ``W ⪰ 0`` (projected onto the PSD cone and normalised to ``tr W = 1`` first). The G-orthogonality
    residual is reported scale-free, as ``max_k |c_k(W)| / (2 (z_k w_k)^{1/2})`` (≤ 1 by Cauchy–Schwarz).

    Everything is computed in balanced coordinates: with ``D`` structure-commuting (``d_i`` per block),
    ``M̃ = D_z M D_w⁻¹`` and ``W̃ = D_w W D_w`` give ``z̃_i = d_i² z_i``, ``w̃_i = d_i² w_i`` and
    ``c̃_k = d_k² c_k``, so the ratios and the residual are unchanged; ``d_i = w_i^{-1/2}`` makes every
    ``w̃_i = 1``, so blocks whose scalings span many decades lose no digits to the large ones."""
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
    # Every block with w_i > 0 counts: dropping a small one (as a relative threshold did) assumes its
    # z_i ≥ β² w_i unchecked, and with badly scaled blocks that claimed optimality 5× above the optimum.
    act = w > 0
    ratio = float(np.min(z[act] / w[act]))
    Wm = Wt / dw[:, None] / dw[None, :]  # the projected certificate back in M's coordinates
    Wm = Wm / float(np.real(np.trace(Wm)))
    return DualBound(f * float(np.sqrt(max(ratio, 0.0))), Wm, W.shape[0] if rank is None else rank, res)


def _certifies(db: DualBound | None, beta: float, rtol: float) -> bool:
    return db is not None and db.g_residual <= G_RESIDUAL_MAX and db.value >= beta * (1.0 - rtol)


def certify_gap(M: np.ndarray, s: BlockStructure, sc: Scalings, beta: float, rtol: float,
                ranks=(4, 8, 12, 16), guess: np.ndarray | None = None) -> DualBound | None:
    """The first certificate (over the eigenspace dimensions ``ranks``) that shows
    ``β_dual ≥ β(1 − rtol)``, or ``None``: the bound ``β`` is then within ``rtol`` of the LMI optimum."""
    tried = set()
    for k in ranks:
        k = min(k, s.m)
        if k in tried:
            continue
        tried.add(k)
        db = dual_bound(M, s, sc, beta, k, 0.5 * rtol, guess)  # aim inside the tolerance: Y is rounded after
        if _certifies(db, beta, rtol):
            return db
    return None


def certify_gaps(Ms, s: BlockStructure, scs, betas, rtol: float, ranks=(4, 8, 12, 16)) -> list[DualBound | None]:
    """:func:`certify_gap` for many points: each eigenspace dimension in turn for all points it has not
    certified yet, in one joint solve (:func:`dual_bounds`). The smallest dimensions come first: a tiny
    PSD cone costs Clarabel much less per iteration, and the top eigenvalue's multiplicity is usually 2–3."""
    out: list[DualBound | None] = [None] * len(Ms)
    todo = list(range(len(Ms)))
    for k in dict.fromkeys(min(r, s.m) for r in ranks):
        if not todo:
            break
        got = dual_bounds([Ms[i] for i in todo], s, [scs[i] for i in todo], [betas[i] for i in todo], k,
                          0.5 * rtol)  # aim inside the tolerance: Y is rounded after
        for i, db in zip(todo, got):
            if _certifies(db, betas[i], rtol):
                out[i] = db
        todo = [i for i in todo if out[i] is None]
    return out
