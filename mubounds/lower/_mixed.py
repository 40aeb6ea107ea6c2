r"""Real and mixed structures: candidate directions from batched power iterations, then made exact.

:func:`mixed_candidates` gathers, for every matrix of a stack at once, the directions worth making exact: the
Young–Doyle mixed power iteration from random (and warm) starts, the complex worst cases of the complexified
problem projected onto real parameters (and the mixed iteration continued from them), random vertices and
(real ``M``, real blocks only) a vertex coordinate search. :func:`refine_mixed` then works at one matrix:
the candidates' eigenvalues are screened, the best few made exact (a Newton correction drives ``Im λ`` to
zero) and the best distinct ones improved by an active-set ascent of the real eigenvalue along ``Im λ = 0``
(:mod:`._real`).
"""

from __future__ import annotations

import time

import numpy as np

from ._complex import complex_values
from ._layout import _Cand, _Layout, _cand_from_Q
from ._power import power_batch, random_starts, start_rounds
from ._real import (_ascend_sqp, _finish_real, _realign, _restore, _RealProblem, _targets, _vertex_search,
                    is_near_real)
from ._result import LowerPoint, _checked, _zero

__all__ = ["mixed_candidates", "refine_mixed"]

_N_RESTORE = 6           # candidate eigenvalues made exact
_N_ASCENT = 2            # distinct exact points improved by the ascent
_START_PI = dict(vec_tol=1e-6, stall=10, stall_tol=1e-5)   # the power iterations only seed the ascent
_REALIGN_ROUNDS = 3      # with full blocks: ascent / re-alignment rounds


def _method(origin: str) -> str:
    return "mixed-power" if origin == "mixed-power" else "real-search"


def mixed_candidates(M, L: _Layout, rng, restarts: int, max_iter: int, deadline: float, warm=None):
    """Candidate directions for every matrix of the stack ``M`` (N, p, m): a list (per matrix) of
    :class:`~._layout._Cand`, and the power-iteration steps spent per matrix. ``warm`` (optional, per
    matrix): the :func:`~._power.warm_start` tuple or ``None``; a warm direction comes first."""
    N = M.shape[0]
    s = L.s
    cands = [[] for _ in range(N)]
    total = np.zeros(N, dtype=int)
    # 1. Young–Doyle mixed power iteration: the warm starts and `restarts` random ones per matrix, together
    src0, b0, w0, q0 = [], [], [], []
    for k in range(N):
        if warm is not None and warm[k] is not None:
            cands[k].append(_cand_from_Q(L, warm[k][3], "warm"))
            src0.append(k), b0.append(warm[k][0]), w0.append(warm[k][1]), q0.append(warm[k][2])
    for n in start_rounds(restarts, N, deadline):
        b, w, q = random_starts(rng, L, N * n)
        src = np.repeat(np.arange(N), n)
        if src0:    # the warm starts run with the first round
            src = np.r_[src0, src]
            b, w, q = np.r_[np.array(b0), b], np.r_[np.array(w0), w], np.r_[np.array(q0), q]
            src0 = []
        pr = power_batch(M, src, L, b, w, q, max_iter, deadline, **_START_PI)
        np.add.at(total, src, pr.iterations)
        for j, k in enumerate(src):
            cands[k].append(_cand_from_Q(L, pr.Q[j], "mixed-power"))
    # 2. complex worst cases of the complexified problem, rotated so that Δ = Q/λ has the phases of Q·conj(λ)
    for n in start_rounds(max(1, (restarts + 1) // 2), N, deadline):
        if time.perf_counter() > deadline:
            break
        src = np.repeat(np.arange(N), n)
        b, w, q = random_starts(rng, L, src.size)
        pc = power_batch(M, src, L, b, w, q, max_iter, deadline, treat_real_as_complex=True, **_START_PI)
        np.add.at(total, src, pc.iterations)
        val, lk = complex_values(M, src, L, pc.Q)
        rot = np.conj(lk) / np.abs(lk)
        Qr = pc.Q * rot[:, None, None]
        rr = L.is_real[L.lab_s]                      # scalar rows of real blocks
        qproj = np.zeros((src.size, L.nb))
        qproj[:, L.lab_s[rr]] = Qr[:, L.sw[rr], L.sz[rr]].real
        for j, k in enumerate(src):
            if not val[j] > 0:
                continue
            for name in ("sign", "real part"):
                Qp = Qr[j].copy()
                v = Qp[L.sw[rr], L.sz[rr]].real
                Qp[L.sw[rr], L.sz[rr]] = np.where(v < 0, -1.0, 1.0) if name == "sign" else v
                cands[k].append(_cand_from_Q(L, Qp, f"complexified ({name})"))
        # ... and the mixed iteration continued from these points
        ok = val > 0
        if np.any(ok) and time.perf_counter() < deadline:
            pm = power_batch(M, src[ok], L, pc.b[ok] * rot[ok, None], pc.w[ok], qproj[ok], max_iter, deadline,
                             **_START_PI)
            np.add.at(total, src[ok], pm.iterations)
            for j, k in enumerate(src[ok]):
                cands[k].append(_cand_from_Q(L, pm.Q[j], "mixed-power"))
    # 3. random vertices
    n_vert = max(1, min(4, restarts // 4))
    for k in range(N):
        for _ in range(n_vert):
            d = np.exp(2j * np.pi * rng.uniform(size=L.nb))[L.lab_w]
            d[L.w_real_rows] = rng.choice([-1.0, 1.0], size=L.nb)[L.lab_w[L.w_real_rows]]
            C = {}
            for i in L.full_idx:
                u = rng.standard_normal(s[i].rows) + 1j * rng.standard_normal(s[i].rows)
                v = rng.standard_normal(s[i].cols) + 1j * rng.standard_normal(s[i].cols)
                C[i] = np.outer(u / np.linalg.norm(u), np.conj(v / np.linalg.norm(v)))
            cands[k].append(_Cand(d, C, "random vertex"))
    # 4. vertex coordinate search (real M, real blocks only)
    if s.all_real:
        for k in range(N):
            if np.any(M[k].imag) or time.perf_counter() > deadline:
                continue
            seed = cands[k][0]
            q0 = np.array([seed.d[s.w_slice(i).start].real for i in range(L.nb)])
            qv, _, ev = _vertex_search(M[k], L, q0, deadline)
            total[k] += ev
            cands[k].append(_Cand(qv[L.lab_w].astype(complex), {}, "vertex search"))
    return cands, total


def _distinct_real(screened):
    """The screened targets without repeats of an already-real eigenvalue (the same ``|λ|`` to 1e-9 from
    another candidate would only spend the restoration budget on one point twice)."""
    out, seen = [], []
    for e in screened:
        lt = e[2]
        if is_near_real(lt) and e[4] != "warm":
            if any(abs(abs(lt) - v) <= 1e-9 * abs(lt) for v in seen):
                continue
            seen.append(abs(lt))
        out.append(e)
    return out


def refine_mixed(M, s, L: _Layout, cands, deadline, total, *, n_restore: int = _N_RESTORE,
                 n_ascent: int = _N_ASCENT, target: float = np.inf) -> LowerPoint:
    """Screen the candidates' eigenvalues, make the best ``n_restore`` exact (Im λ = 0), improve the best
    ``n_ascent`` distinct ones by the real-eigenvalue ascent and return the best checked witness. The
    ascent is skipped once a checked value reaches ``target`` (nothing above it can exist when it is an
    upper bound)."""
    M_is_real = not np.any(M.imag)
    # screen: the eigenvalues of every candidate, best-looking targets first
    screened = []
    for k, cand in enumerate(cands):
        if k >= 8 and time.perf_counter() > deadline:
            break
        P = _RealProblem(M, L, cand, M_is_real)
        try:
            lam = P.eig(P.theta0(), want_vectors=False)[0]
        except (np.linalg.LinAlgError, ValueError):
            continue
        tg = _targets(lam)
        if cand.lam is not None:      # an exact-looking eigenvalue from the edge enumeration: that one first
            tg = [(lam[int(np.argmin(np.abs(lam - cand.lam)))], 1.0)]
        if cand.origin == "warm":     # the neighbour's own (nearly) real positive eigenvalue, first
            near = np.flatnonzero((np.abs(lam.imag) <= 1e-8 * np.abs(lam)) & (lam.real > 0))
            if near.size:
                tg = [(lam[near[np.argmax(lam[near].real)]], 1.0)] + tg
        for j, (lt, sign) in enumerate(tg):
            # the warm witness's own eigenvalue first; one already real needs no restoration: it ranks with
            # the edges' exact points, ahead of complex ones that may never become real
            exact = cand.lam is not None or is_near_real(lt)
            score = (np.inf if cand.origin == "warm" and j == 0 else 1e6 + abs(lt) if exact
                     else abs(lt.real) - abs(lt.imag))
            screened.append((score, P, lt, sign, cand.origin))
    screened.sort(key=lambda e: -e[0])
    screened = _distinct_real(screened)
    # make the best few exact (Im λ = 0)
    points = []   # (value, P, restored point, origin)
    for k, (_, P, lt, sign, origin) in enumerate(screened[:n_restore]):
        if k > 0 and time.perf_counter() > deadline:
            break
        res = _restore(P, P.theta0(sign), lt * sign)
        total += 1
        if res is None:
            continue
        val, _ = _finish_real(M, L, P, res[0], res[1])
        if val > 0:
            points.append((val, P, res, origin))
    if not points:
        return _zero(L, total, "no real destabilising perturbation found")
    points.sort(key=lambda e: -e[0])
    best = None
    if points[0][0] >= target:    # already at the target: the restored point itself, if it checks
        val, P, res, origin = points[0]
        v2, delta = _finish_real(M, L, P, res[0], res[1])
        best = _checked(M, s, delta, v2, _method(origin), total, f"start: {origin}, at the target")
        if best is not None:
            return best
    # improve the best distinct ones; keep the best checked witness
    seen: list[float] = []
    for val, P, res, origin in points:
        if len(seen) >= n_ascent or (best is not None and best.value >= target):
            break
        if any(abs(val - v) <= 1e-9 * val for v in seen):
            continue
        seen.append(val)
        method = _method(origin)
        refined = False
        cur_P, cur = P, res
        for _rnd in range(_REALIGN_ROUNDS if L.full_idx else 1):
            if time.perf_counter() > deadline:
                break
            nxt, its = _ascend_sqp(cur_P, cur, deadline)
            total += its
            improved = nxt is not cur
            if L.full_idx:      # re-align the full blocks to the current eigenvectors, then ascend again
                re = _realign(M, L, cur_P, nxt)
                if re is not None and re[1][1] > nxt[1] * (1.0 + 1e-9):
                    cur_P, nxt = re
                    improved = True
            if not improved or nxt[1] <= cur[1] * (1.0 + 1e-9):
                if improved:
                    cur = nxt
                    refined = True
                break
            cur = nxt
            refined = True
        for P_, rr, tag in ((cur_P, cur, refined), (P, res, False)):
            v2, delta = _finish_real(M, L, P_, rr[0], rr[1])
            r = _checked(M, s, delta, v2, method, total,
                         f"start: {origin}" + (", refined by real-eigenvalue ascent" if tag else ""))
            if r is not None:
                if best is None or r.value > best.value:
                    best = r
                break
    if best is None:
        return _zero(L, total, "no candidate passed the witness check")
    return LowerPoint(best.value, best.delta, best.method, total, best.note)
