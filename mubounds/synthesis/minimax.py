r"""Mixed μ-synthesis by a trust-region minimax method on the peak of the mixed bound (no G fitting).

The objective is the grid peak ``f(K) = max_k β_k(K)`` of the mixed upper bound (the LMI optimum over
``P, G``) of ``M_k = F_l(P(jω_k), K(jω_k))``. At the LMI scalings of point ``k`` (``P = diag(p_i I)``,
``G_i = p_i h_i`` on the real scalars), ``β_k²`` is the top generalised eigenvalue of ``(A_k, P_w)``,
``A = Mᴴ P_z M + j(Mᴴ G − Gᴴ M)``; near the optimum it is *multiple*, so ``f`` is not smooth and a
gradient of a smoothed maximum stalls (the direct descent of :mod:`.direct` stops ~0.3 % above what
it reaches here on the shuttle). The cluster of the top ``r`` eigenvalues (``P_w``-orthonormal ``V``,
values ``Λ``) moves, to first order, as the eigenvalues of

.. math::

    Λ + H,\qquad H = Vᴴ\,dA\,V − \tfrac12(Λ\,Vᴴ dP_w V + Vᴴ dP_w V\,Λ),\qquad
    Vᴴ dA V = T + Tᴴ,\quad T = Xᴴ L\,dK\,R V,\quad X = P_z M V + jG V,

with ``L = P_12(I − K P_22)^{-1}``, ``R = (I − P_22 K)^{-1} P_21`` and, for the controller's matrix
``Θ = [[A_K, B_K], [C_K, D_K]]``, ``dK(jω) = [C_K Φ, I]\,dΘ\,[Φ B_K; I]`` (``Φ = (jωI − A_K)^{-1}``), so
``T = U\,dΘ\,W`` with ``U = Xᴴ L [C_K Φ, I]`` and ``W = [Φ B_K; I] R V``. The scalings enter through
``d ln p_i`` (``dA = p_i(Mᴴ E_{z_i} M + j h_i(Mᴴ E_i − E_iᴴ M))``, ``dP_w = p_i E_{w_i}``) and ``dh_i``.

**Step.** With the points within ``band`` of the peak, minimise ``t`` subject to
``(Λ_k + H_k(dΘ, ds_k, dh_k))/f² ⪯ t I`` for every such point, ``dΘ`` in a box trust region (relative to
each matrix's RMS entry, as in :mod:`.direct`) and the scalings' changes in their own box: a small SDP,
solved by Clarabel. The candidate ``K + dΘ`` is accepted if the closed loop is stable and the *recomputed*
grid peak of :func:`mubounds.upper.mu_upper` (fresh, optimal scalings) dropped; the radius grows when the
drop is at least half of the model's prediction and shrinks after a rejection. Every accepted value is
a certified upper bound at the grid points; between them only the whole-axis certificate
(:func:`mubounds.mu_peak`, ``certify=True``) says anything. The order stays ``K0``'s.
"""

from __future__ import annotations

import logging
import math
import time

import control
import numpy as np
import scipy.sparse as sp

from ..errors import MuInputError
from ..upper import mu_upper
from ..upper._lmi_model import real_symmetric_stack, svec
from .direct import (DescentRecord, DescentResult, _block_scalings, _checked_structure, _closed_loop_abscissa,
                     _controller, _JointBound, _Loop, _matrix_scales)
from .hinf import lower_lft

__all__ = ["cluster_model", "mixed_mu_minimax"]

log = logging.getLogger(__name__)


def _cluster_size(lam_desc: np.ndarray, tol: float, rmax: int) -> int:
    """Number of eigenvalues (descending ``lam_desc``) within the relative ``tol`` of the largest."""
    top = lam_desc[0]
    return int(min(rmax, max(1, np.sum(lam_desc >= top * (1.0 - tol)))))


def _active_points(mu: np.ndarray, peak: float, band: float, max_points: int) -> np.ndarray:
    """Grid points the step models: those within ``band`` of the peak (the highest ``max_points``), plus
    every local maximum of the curve within ``3·band`` (a secondary peak that a step lifts is seen)."""
    near = np.flatnonzero(mu >= peak * (1.0 - band))
    near = near[np.argsort(-mu[near])][:max_points]
    ext = np.r_[-np.inf, mu, -np.inf]
    local = np.flatnonzero((mu >= ext[:-2]) & (mu >= ext[2:]) & (mu >= peak * (1.0 - 3.0 * band)))
    return np.union1d(near, local)


def cluster_model(s, M, L, R, Phi_B, C_Phi, lp, h, r: int):
    r"""First-order model of one point's top-``r`` eigenvalue cluster (module docstring).

    ``M`` (p×m), ``L`` (p×ncon), ``R`` (nmeas×m), ``Phi_B = Φ B_K`` (n×nmeas), ``C_Phi = C_K Φ`` (ncon×n),
    scalings ``lp = ln p`` and ``h`` (per block, last block ``p = 1``). Returns ``(lam, HK, HS)``: the
    cluster's eigenvalues (r, descending), ``HK`` (r, r, n+ncon, n+nmeas) with ``H = Σ dΘ_ab HK[..., a, b]``
    and ``HS`` (r, r, q) for the scaling parameters ``[ds_0 … ds_{nb−2}, dh_i (real blocks)]``."""
    jb = _JointBound(s)
    lam, x, v, Mv, pb = jb(M[None], lp[None], h[None], r)
    lam, X, V, MV, pb = lam[0][::-1], x[0][:, ::-1], v[0][:, ::-1], Mv[0][:, ::-1], pb[0]
    Lh = X.conj().T @ L                                   # r×ncon
    RV = R @ V                                            # nmeas×r
    U = np.hstack([Lh @ C_Phi, Lh]) if C_Phi is not None else Lh
    W = np.vstack([Phi_B @ RV, RV]) if Phi_B is not None else RV
    T = np.einsum("pa,bq->pqab", U, W)
    HK = T + np.conj(T.transpose(1, 0, 2, 3))
    cols = []
    Lam = np.diag(lam)
    for i, b in enumerate(s.blocks[:-1]):
        zi, wi = s.z_slice(i), s.w_slice(i)
        Mz, Vw = MV[zi], V[wi]
        pi = pb[i]
        Q = pi * (Vw.conj().T @ Vw)
        dA = pi * (Mz.conj().T @ Mz)
        if b.is_real:
            S = Mz.conj().T @ Vw
            dA = dA + 1j * pi * h[i] * (S - S.conj().T)
        cols.append(dA - 0.5 * (Lam @ Q + Q @ Lam))
    for i, b in enumerate(s.blocks):
        if b.is_real:
            zi, wi = s.z_slice(i), s.w_slice(i)
            S = MV[zi].conj().T @ V[wi]
            cols.append(1j * pb[i] * (S - S.conj().T))
    HS = np.stack(cols, axis=-1) if cols else np.zeros((r, r, 0), complex)
    return lam, HK, HS


def _step_sdp(models, peak2, yscale, ybox, sbox, prox, lin=None):
    r"""Solve ``min t + ½ prox‖u‖²`` s.t. ``(Λ_k + H_k x)/peak² ⪯ t I`` for every model, ``x = box·u``,
    ``|u| ≤ 1``.

    ``models`` are ``(lam, HK_flat (r,r,N), HS (r,r,q))``; ``x = [y (N), the scalings of each model (q_k)]``
    with ``dΘ = y · yscale``; the variables are normalised by their boxes so that a stiff parameter's tiny box
    does not make the problem ill-conditioned. ``lin = (G, c)``: linear constraints ``c + G·dΘ ≤ 0``.
    Returns ``(y, t)`` or ``None`` if Clarabel fails."""
    import clarabel

    N = yscale.size
    nq = [m[2].shape[-1] for m in models]
    off = N + np.concatenate([[0], np.cumsum(nq)]).astype(int)
    nv = int(off[-1]) + 1
    it = nv - 1
    blocks, rhs, cones = [], [], []
    for k, (lam, HK, HS) in enumerate(models):
        r = lam.size
        cols = np.concatenate([HK * (yscale * ybox), HS * sbox[k]], axis=-1) / peak2   # r×r×(N+q)
        E = real_symmetric_stack(np.moveaxis(cols, -1, 0))                 # (N+q)×2r×2r
        Sv = svec(E).T                                                     # svec×(N+q)
        rows = np.zeros((Sv.shape[0], nv))
        rows[:, :N] = Sv[:, :N]
        rows[:, off[k]:off[k + 1]] = Sv[:, N:]
        rows[:, it] = -svec(np.eye(2 * r))
        blocks.append(rows)
        rhs.append(-svec(real_symmetric_stack(np.diag(lam / peak2).astype(complex))))
        cones.append(clarabel.PSDTriangleConeT(2 * r))
    nb = nv - 1
    Ibox = sp.identity(nb, format="csr")
    Abox = sp.hstack([sp.vstack([Ibox, -Ibox]), sp.csr_matrix((2 * nb, 1))])
    extra_A, extra_b = [], []
    if lin is not None and len(lin[1]):
        G, c = lin
        rows = np.zeros((len(c), nv))
        rows[:, :N] = G.reshape(len(c), N) * (yscale * ybox)
        extra_A, extra_b = [sp.csr_matrix(rows)], [-np.asarray(c, float)]
    A = sp.vstack([sp.csr_matrix(np.vstack(blocks)), Abox] + extra_A).tocsc()
    A.eliminate_zeros()                                                    # stored zeros misled Clarabel 0.11
    b = np.concatenate(rhs + [np.ones(2 * nb)] + extra_b)
    cones.append(clarabel.NonnegativeConeT(2 * nb + sum(len(x) for x in extra_b)))
    P = sp.diags(np.r_[np.full(nb, prox), 0.0]).tocsc()
    q = np.zeros(nv)
    q[it] = 1.0
    st = clarabel.DefaultSettings()
    st.verbose = False
    st.max_iter = 200
    if hasattr(st, "max_threads"):
        st.max_threads = 1
    try:
        sol = clarabel.DefaultSolver(P, q, A, b, cones, st).solve()
    except BaseException as exc:  # noqa: BLE001 - Clarabel's Rust panic is a BaseException
        if isinstance(exc, (KeyboardInterrupt, SystemExit, GeneratorExit)):
            raise
        log.warning("minimax step: Clarabel raised %s: %s", type(exc).__name__, exc)
        return None
    x = np.asarray(sol.x, float)
    status = str(sol.status).split(".")[-1]
    if x.size != nv or not np.all(np.isfinite(x)):
        log.warning("minimax step: Clarabel returned no usable point (status %s)", status)
        return None
    if status not in ("Solved", "AlmostSolved"):  # still a candidate: only the recomputed bound decides
        log.info("minimax step: Clarabel status %s, trying its point", status)
    return np.clip(x[:N], -1.0, 1.0) * ybox, float(x[it])


def mixed_mu_minimax(plant: control.StateSpace, blk, nmeas: int, ncon: int, K0: control.StateSpace, omega, *,
                     iterations: int = 40, radius: float = 0.01, min_radius: float = 1e-5,
                     band: float = 0.05, max_points: int = 150, cluster_tol: float = 0.02, cluster_max: int = 3,
                     scaling_box: float = 0.5, prox: float = 1e-3, sensitivity_box: bool = True,
                     stability_margin: float = 1e-6, constraint=None, linear_constraints=None,
                     mu_options: dict | None = None, certify: bool = False, callback=None) -> DescentResult:
    r"""Minimise the grid peak of the mixed μ upper bound of ``F_l(plant, K)`` over the state-space entries
    of ``K`` by trust-region steps on the eigenvalue-cluster model (module docstring), from the
    stabilising ``K0``; keeps K0's order. Returns a :class:`~mubounds.synthesis.direct.DescentResult`
    (``surrogate`` in its records is the model's predicted peak).

    omega : grid (rad/s, ≥ 0); include the low frequencies where real parameters matter.
    radius : initial trust-region half-width relative to each matrix's RMS entry (plus the entry itself).
    band, max_points : the model holds the points within ``band`` (relative) of the peak, at most
        ``max_points`` of them (the highest).
    cluster_tol, cluster_max : eigenvalues within ``cluster_tol`` of a point's largest form its cluster
        (at most ``cluster_max``).
    scaling_box : bound on the model's change of ``ln p_i`` (and, relative to ``1 + |h_i|``, of ``h_i``).
    sensitivity_box : also bound each parameter's change by ``radius`` over its first-order effect on the
        modelled eigenvalues (relative to the peak²).
    prox : weight of the proximal term ``½ prox ‖x/box‖²`` (keeps the step unique).
    constraint : optional ``constraint(K) -> bool`` every candidate must also satisfy (besides a stable
        continuous closed loop), e.g. stability of the loop as it will be implemented; ``K0`` must satisfy it.
    linear_constraints : optional ``linear_constraints(K) -> (c, G)`` with values ``c`` (k,) and gradients
        ``G`` (k, n+ncon, n+nmeas) w.r.t. ``[[A_K, B_K], [C_K, D_K]]`` of smooth functions that must stay
        ≤ 0: the step keeps their linearisation ≤ 0 (so that it moves along ``constraint`` instead of
        being rejected by it).
    callback : called as ``callback(iteration, K, peak)`` after every accepted step.
    """
    t_start = time.perf_counter()
    s = _checked_structure(plant, blk, nmeas, ncon)
    for name, val in (("iterations", iterations), ("max_points", max_points), ("cluster_max", cluster_max)):
        if not isinstance(val, (int, np.integer)) or val < 1:
            raise MuInputError(f"{name} must be a positive integer, got {val!r}")
    for name, val in (("radius", radius), ("band", band), ("scaling_box", scaling_box)):
        if not (isinstance(val, (int, float)) and math.isfinite(val) and val > 0):
            raise MuInputError(f"{name} must be a positive number, got {val!r}")
    omega = np.asarray(omega, float).ravel()
    if omega.size < 1 or not np.all(np.isfinite(omega)) or np.any(omega < 0):
        raise MuInputError("omega must be a non-empty array of finite frequencies ≥ 0")
    mu_options = dict(mu_options or {})
    loop = _Loop(plant, nmeas, ncon, omega)
    n = K0.nstates
    Theta = np.block([[np.array(K0.A, float).reshape(n, n), np.array(K0.B, float).reshape(n, nmeas)],
                      [np.array(K0.C, float).reshape(ncon, n), np.array(K0.D, float).reshape(ncon, nmeas)]])
    parts = [(slice(0, n), slice(0, n)), (slice(0, n), slice(n, None)), (slice(n, None), slice(0, n)),
             (slice(n, None), slice(n, None))]
    scale_m = np.zeros_like(Theta)
    for (a, b), r_ in zip(parts, _matrix_scales([Theta[a, b] for a, b in parts])):
        scale_m[a, b] = r_
    yscale = scale_m.ravel()

    def unpack(th):
        T = th.reshape(Theta.shape)
        return T[:n, :n], T[:n, n:], T[n:, :n], T[n:, n:]

    theta = Theta.ravel().copy()
    if _closed_loop_abscissa(plant, *unpack(theta), nmeas, ncon) >= -stability_margin:
        raise MuInputError("mixed_mu_minimax: K0 does not stabilise the plant")
    if constraint is not None and not constraint(_controller(K0, [np.array(m) for m in unpack(theta)])):
        raise MuInputError("mixed_mu_minimax: K0 does not satisfy the constraint")

    def evaluate(th):
        M = loop.response(*unpack(th))
        ub = mu_upper(M, s, **mu_options)
        return np.asarray(ub.value, float), ub

    mu, ub = evaluate(theta)
    initial_peak = peak = float(np.max(mu))
    records = []
    r = radius
    log.info("minimax: %d states, %d parameters, %d points, initial grid peak %.5f", n, theta.size,
             omega.size, peak)
    for it in range(iterations):
        t0 = time.perf_counter()
        ak, bk, ck, dk = unpack(theta)
        M, L, R, PhiB = loop.response(ak, bk, ck, dk, parts=True)
        CPhi = None
        if n:
            CPhi = np.linalg.solve((loop.jw[:, None, None] * np.eye(n) - ak[None]).transpose(0, 2, 1),
                                   np.broadcast_to(ck.T, (omega.size, n, ncon)).astype(complex)
                                   ).transpose(0, 2, 1)
        lp, h = _block_scalings(ub, s)
        act = _active_points(mu, peak, band, max_points)
        models, sboxes = [], []
        jb = _JointBound(s)
        lam_all = jb(M[act], lp[act], h[act], min(cluster_max, s.m))[0][:, ::-1]
        for j, k in enumerate(act):
            rk = _cluster_size(lam_all[j], cluster_tol, cluster_max)
            lam, HK, HS = cluster_model(s, M[k], L[k], R[k], None if PhiB is None else PhiB[k],
                                        None if CPhi is None else CPhi[k], lp[k], h[k], rk)
            models.append((lam, HK.reshape(rk, rk, -1), HS))
            hb = [scaling_box * (1.0 + abs(h[k, i])) for i, b in enumerate(s.blocks) if b.is_real]
            sboxes.append(np.r_[np.full(len(s) - 1, scaling_box), hb][:HS.shape[-1]])
        ybox = r * (1.0 + np.abs(theta) / yscale)
        if sensitivity_box:
            # no parameter alone may move a modelled eigenvalue by more than r·peak² to first order: a slow
            # controller pole makes its A_K entries orders of magnitude stiffer than the matrix's RMS suggests
            sens = np.max(np.stack([np.sqrt(np.sum(np.abs(m[1]) ** 2, axis=(0, 1))) for m in models]), axis=0)
            ybox = np.minimum(ybox, r / np.maximum(sens * yscale / peak ** 2, 1e-300))
        lin = None
        if linear_constraints is not None:
            c_val, c_grad = linear_constraints(_controller(K0, [np.array(m) for m in unpack(theta)]))
            lin = (np.asarray(c_grad, float).reshape(len(c_val), -1), np.asarray(c_val, float))
        sol = _step_sdp(models, peak ** 2, yscale, ybox, sboxes, prox, lin)
        new_peak, accepted, predicted, new_at = math.inf, False, math.nan, -1
        if sol is not None:
            y, tstar = sol
            predicted = peak * math.sqrt(max(tstar, 0.0))
            cand = theta + y * yscale
            feasible = _closed_loop_abscissa(plant, *unpack(cand), nmeas, ncon) < -stability_margin
            if feasible and constraint is not None:
                feasible = bool(constraint(_controller(K0, [np.array(m) for m in unpack(cand)])))
                if not feasible:
                    log.info("  it %d: candidate violates the constraint", it)
            if feasible:
                mu_c, ub_c = evaluate(cand)
                new_peak = float(np.max(mu_c))
                new_at = int(np.argmax(mu_c))
                accepted = new_peak < peak * (1 - 1e-7)
        records.append(DescentRecord(it, peak, float(omega[int(np.argmax(mu))]), predicted, new_peak, r,
                                     accepted, time.perf_counter() - t0))
        log.info("  it %d: peak %.5f (%d points, clusters %s), model %.5f, new %.5f at %.3g rad/s%s, "
                 "radius %.3g, %s", it, peak, act.size, "".join(str(m[0].size) for m in models[:12]), predicted,
                 new_peak, omega[new_at] if new_at >= 0 else math.nan,
                 "" if new_at in act else " (not modelled)", r, "accepted" if accepted else "rejected")
        if accepted:
            gain, expected = peak - new_peak, peak - predicted
            theta, mu, ub, peak = cand, mu_c, ub_c, new_peak
            if expected > 0 and gain >= 0.5 * expected:
                r = min(2.0 * r, 1.0)
            elif expected > 0 and gain < 0.1 * expected:
                r *= 0.5
            if callback is not None:
                callback(it, _controller(K0, unpack(theta)), peak)
        else:
            r *= 0.25
            if r < min_radius:
                break
    K = _controller(K0, [np.array(m) for m in unpack(theta)])
    cert = None
    if certify:
        from ..axis import mu_peak
        cert = mu_peak(lower_lft(plant, K), s)
    return DescentResult(K, peak, initial_peak, tuple(records), omega, time.perf_counter() - t_start, cert)
