r"""Power iterations for μ lower bounds, many at once: Packard–Doyle for complex structures, Young–Doyle for
mixed ones.

:func:`power_batch` steps ``B`` independent iterations together (any mix of matrices and starts: the random
restarts of one matrix, or every point of a frequency stack), as batched matrix–vector products and block
sums through the index maps of :class:`~._layout._Layout`; an iteration that has converged or stalled is
retired from the working arrays, so the cost follows the iterations still running. The per-iteration Python
overhead is paid once per step of the whole batch instead of once per start and point.

Vectors: ``β a = M b`` (z side), ``β w = Mᴴ z`` (w side), with the alignment ``b_i = Q_i a_i``,
``z_i = Q_iᴴ w_i``: full blocks ``b_i = (‖a_i‖/‖w_i‖) w_i``, ``z_i = (‖w_i‖/‖a_i‖) a_i``; complex scalars
``q_i = (a_iᴴ w_i)/|a_iᴴ w_i|``; real scalars ``q_i ∈ [−1, 1]`` moved along the gradient ``Re(w_iᴴ a_i)`` of
the eigenvalue and saturated. At a fixed point ``β`` is an eigenvalue of ``Q M`` (Packard–Doyle) or a
stationary real eigenvalue (Young–Doyle).
"""

from __future__ import annotations

import time
from dataclasses import dataclass

import numpy as np

from ._layout import _Layout, _unit
from ._real import _eig_lr

__all__ = ["PowerResult", "random_starts", "start_rounds", "warm_start", "directions", "power_batch"]

_TINY_VEC = 1e-30        # a block vector this small carries no direction


@dataclass
class PowerResult:
    """Final state of ``B`` iterations in the original coordinates: ``Q`` (B, m, p) the structured direction
    read off the vectors (every block ``σ̄(Q_i) ≤ 1``), ``b``/``w`` (B, m) and ``q`` (B, nb) to restart from,
    ``beta`` (B,), ``iterations`` (B,) and ``converged`` (B,)."""

    Q: np.ndarray
    b: np.ndarray
    w: np.ndarray
    q: np.ndarray
    beta: np.ndarray
    iterations: np.ndarray
    converged: np.ndarray


def random_starts(rng: np.random.Generator, L: _Layout, n: int):
    """``n`` random unit start vectors ``b``, ``w`` (n, m) and real scalars ``q`` (n, nb) in [−1, 1]."""
    b = rng.standard_normal((n, L.m)) + 1j * rng.standard_normal((n, L.m))
    w = rng.standard_normal((n, L.m)) + 1j * rng.standard_normal((n, L.m))
    q = rng.uniform(-1.0, 1.0, (n, L.nb))
    return (b / np.linalg.norm(b, axis=1, keepdims=True), w / np.linalg.norm(w, axis=1, keepdims=True), q)


def start_rounds(n: int, N: int, deadline: float, batch: int = 256):
    """Split ``n`` starts per matrix (N matrices) into rounds of at most ``batch`` iterations in all (at
    least one start per matrix), stopping after any round that ends past ``deadline``."""
    per = max(1, batch // max(N, 1))
    done = 0
    while done < n and (done == 0 or time.perf_counter() < deadline):
        k = min(per, n - done)
        yield k
        done += k


def warm_start(M, L: _Layout, delta):
    """Start vectors from a neighbouring witness: right/left eigenvectors of ΔM for its dominant eigenvalue,
    with the direction ``Q = Δ / max_i σ̄(Δ_i)``; ``None`` for an unusable Δ (wrong shape, NaN, zero)."""
    try:
        delta = np.asarray(delta, dtype=complex)
        if delta.shape != (L.m, L.p) or not np.all(np.isfinite(delta)):
            return None
        nmax = float(np.max(L.s.block_norms(delta)))
        if not nmax > 0:
            return None
        Q = delta / nmax
        lam, vl, vr = _eig_lr(Q @ M)
        k = int(np.argmax(np.abs(lam)))
        b, w = vr[:, k], vl[:, k]
        q = np.zeros(L.nb)
        for i in L.real_blocks:
            q[i] = float(np.real(Q[L.s.w_slice(i).start, L.s.z_slice(i).start]))
        return b / np.linalg.norm(b), w / np.linalg.norm(w), q, Q
    except (np.linalg.LinAlgError, ValueError):
        return None


def directions(L: _Layout, a, w, q, real_mask) -> np.ndarray:
    """The structured directions (B, m, p) read off final vectors ``a`` (B, p), ``w`` (B, m): real scalars
    ``q_i``, complex scalars the phase of ``w_iᴴ a_i``, full blocks ``ŵ_i âᵢᴴ`` (``e₁e₁ᵀ`` when a vector
    vanishes)."""
    B = a.shape[0]
    Q = np.zeros((B, L.m, L.p), dtype=complex)
    if L.sw.size:
        t = (np.conj(w[:, L.sw]) * a[:, L.sz]) @ L.Ss.T
        coef = np.where(real_mask, q, np.conj(_unit(t, _TINY_VEC)))
        Q[:, L.sw, L.sz] = coef[:, L.lab_s]
    s = L.s
    for i in L.full_idx:
        ws, zs = s.w_slice(i), s.z_slice(i)
        ai, wi = a[:, zs], w[:, ws]
        na, nw = np.linalg.norm(ai, axis=1), np.linalg.norm(wi, axis=1)
        ok = (na > _TINY_VEC) & (nw > _TINY_VEC)
        C = np.zeros((B, ws.stop - ws.start, zs.stop - zs.start), dtype=complex)
        C[ok] = (wi[ok] / nw[ok, None])[:, :, None] * np.conj(ai[ok] / na[ok, None])[:, None, :]
        C[~ok, 0, 0] = 1.0
        Q[:, ws, zs] = C
    return Q


def power_batch(M, src, L: _Layout, b, w, q, max_iter: int, deadline: float, treat_real_as_complex=False,
                vec_tol=1e-10, stall=40, stall_tol=1e-7) -> PowerResult:
    """``B = len(src)`` power iterations: iteration ``j`` on the matrix ``M[src[j]]`` (M: (N, p, m)) from
    ``b[j]``, ``w[j]``, ``q[j]``. Each stops when its vectors move less than ``vec_tol`` (converged), when
    ``β`` has not grown by ``stall_tol`` (relative) in ``stall`` steps, at ``max_iter`` steps, or for all at
    ``deadline``."""
    src = np.asarray(src, dtype=int)
    B = src.size
    pz, pw, ns = L.perm_z, L.perm_w, L.ns
    rmask = L.is_real & (not treat_real_as_complex)
    has_real = bool(np.any(rmask))
    nf = L.m - ns
    lab_s, lab_fz, lab_fw = L.lab_s, L.lab_fz, L.lab_fw
    SsT, FzT, FwT = L.Ss.T, L.Fz.T, L.Fw.T
    step = max(L.p, L.m) / 4.0
    tiny = _TINY_VEC
    # permuted coordinates: scalar rows first (z and w aligned), then the full blocks
    Mp = M[:, pz][:, :, pw]
    scl_all = np.maximum(np.max(np.abs(Mp), axis=(1, 2)), 1e-300)
    # working arrays of the running iterations (compacted as iterations retire)
    act = np.arange(B)
    Mw = Mp[src]
    MwH = np.conj(np.swapaxes(Mw, 1, 2))
    scl = scl_all[src]
    bb = np.asarray(b, dtype=complex)[:, pw].copy()
    ww = np.asarray(w, dtype=complex)[:, pw].copy()
    qq = np.where(rmask, np.asarray(q, dtype=float), 0.0)
    aa = np.zeros((B, L.p), dtype=complex)
    z = np.zeros((B, L.p), dtype=complex)
    a_old = w_old = None
    best_beta = np.zeros(B)
    best_it = np.zeros(B, dtype=int)
    # final states
    out_a = np.zeros((B, L.p), dtype=complex)
    out_w = np.zeros((B, L.m), dtype=complex)
    out_b = np.zeros((B, L.m), dtype=complex)
    out_q = np.zeros((B, L.nb))
    out_beta = np.zeros(B)
    out_it = np.zeros(B, dtype=int)
    out_conv = np.zeros(B, dtype=bool)

    def retire(mask, it, beta, conv):
        nonlocal act, Mw, MwH, scl, bb, ww, qq, aa, z, a_old, w_old, best_beta, best_it
        j = act[mask]
        out_a[j], out_w[j], out_b[j], out_q[j] = aa[mask], ww[mask], bb[mask], qq[mask]
        out_beta[j], out_it[j], out_conv[j] = beta[mask], it, conv[mask]
        keep = ~mask
        act, Mw, MwH, scl = act[keep], Mw[keep], MwH[keep], scl[keep]
        bb, ww, qq, aa, z = bb[keep], ww[keep], qq[keep], aa[keep], z[keep]
        best_beta, best_it = best_beta[keep], best_it[keep]
        if a_old is not None:
            a_old, w_old = a_old[keep], w_old[keep]

    it = 0
    for it in range(1, max_iter + 1):
        aa = (Mw @ bb[:, :, None])[:, :, 0]
        beta_a = np.linalg.norm(aa, axis=1)
        dead = beta_a <= 1e-13 * scl
        if np.any(dead):     # M b = 0: no direction to follow
            retire(dead, it, np.zeros(act.size), np.zeros(act.size, dtype=bool))
            beta_a = beta_a[~dead]
            if act.size == 0:
                break
        aa /= beta_a[:, None]
        if ns:
            t = (np.conj(ww[:, :ns]) * aa[:, :ns]) @ SsT                    # w_iᴴ a_i per block
            if has_real:
                qq = np.where(rmask, np.clip(qq + step * t.real, -1.0, 1.0), 0.0)
                coef = np.where(rmask, qq, t / (np.abs(t) + tiny))         # z_i = conj(q_i) w_i
            else:
                coef = t / (np.abs(t) + tiny)
            z[:, :ns] = coef[:, lab_s] * ww[:, :ns]
        if nf:
            na2 = (aa[:, ns:].real ** 2 + aa[:, ns:].imag ** 2) @ FzT
            nw2 = (ww[:, ns:].real ** 2 + ww[:, ns:].imag ** 2) @ FwT
            z[:, ns:] = np.sqrt(nw2 / (na2 + tiny))[:, lab_fz] * aa[:, ns:]
        ww = (MwH @ z[:, :, None])[:, :, 0]
        beta_w = np.linalg.norm(ww, axis=1)
        dead = beta_w <= 1e-13 * scl
        if np.any(dead):
            retire(dead, it, np.zeros(act.size), np.zeros(act.size, dtype=bool))
            keep = ~dead
            beta_a, beta_w = beta_a[keep], beta_w[keep]
            if nf:
                na2 = na2[keep]
            if act.size == 0:
                break
        ww /= beta_w[:, None]
        if ns:
            t = (np.conj(ww[:, :ns]) * aa[:, :ns]) @ SsT
            if has_real:
                qq = np.where(rmask, np.clip(qq + step * t.real, -1.0, 1.0), 0.0)
                coef = np.where(rmask, qq, np.conj(t) / (np.abs(t) + tiny))
            else:
                coef = np.conj(t) / (np.abs(t) + tiny)
            bb[:, :ns] = coef[:, lab_s] * aa[:, :ns]
        if nf:
            nw2 = (ww[:, ns:].real ** 2 + ww[:, ns:].imag ** 2) @ FwT
            bb[:, ns:] = np.sqrt(na2 / (nw2 + tiny))[:, lab_fw] * ww[:, ns:]
        beta = np.maximum(beta_a, beta_w)
        done = np.zeros(act.size, dtype=bool)
        conv = np.zeros(act.size, dtype=bool)
        if a_old is not None:
            da = np.sum(np.abs(aa - a_old) ** 2, axis=1)
            dw = np.sum(np.abs(ww - w_old) ** 2, axis=1)
            conv = (da < vec_tol ** 2) & (dw < vec_tol ** 2) & (np.abs(beta_a - beta_w) <= 1e-2 * vec_tol * beta)
            done |= conv
        a_old, w_old = aa.copy(), ww.copy()
        grew = beta > best_beta * (1.0 + stall_tol)
        best_beta = np.where(grew, beta, best_beta)
        best_it = np.where(grew, it, best_it)
        done |= ~conv & ~grew & (it - best_it >= stall)
        if it == max_iter or ((it & 15) == 0 and time.perf_counter() > deadline):
            done[:] = True
        if np.any(done):
            retire(done, it, beta, conv)
            if act.size == 0:
                break
    a_o = np.empty_like(out_a)
    a_o[:, pz] = out_a
    w_o = np.empty_like(out_w)
    w_o[:, pw] = out_w
    b_o = np.empty_like(out_b)
    b_o[:, pw] = out_b
    Q = directions(L, a_o, w_o, out_q, rmask)
    return PowerResult(Q, b_o, w_o, out_q, out_beta, out_it, out_conv)
