r"""Real and mixed structures: a real positive eigenvalue of ``Q(θ) M`` made exact, then improved.

``θ`` holds the real scalars ``q_i ∈ [−1, 1]`` and the phases of the complex blocks; :func:`_restore` drives
``Im λ(θ)`` to zero by minimum-norm Newton steps (box-aware), :func:`_ascend_sqp` maximises ``Re λ`` along the
manifold ``Im λ = 0`` (SLSQP), :func:`_realign` re-aligns the full blocks to the current eigenvectors, and
:func:`_vertex_search` flips signs of real vertices (real ``M``, real blocks only).
"""

from __future__ import annotations

import time
import warnings

import numpy as np
from scipy.linalg import lapack as _lapack

from ._layout import _TINY, _Cand, _Layout, _assemble_Q, _block_norm_max, _rows_R, _unit

__all__ = ["is_near_real"]

_REAL_TOL = 1e-13        # |Im λ| ≤ _REAL_TOL·|λ| counts as a real eigenvalue
_SQP_ITERS = 30          # SLSQP iterations per ascent
_NEAR_REAL = 1e-8        # |Im λ| ≤ this·|λ|: already real up to the Newton step that makes it exact


def _eig_lr(A: np.ndarray):
    """Eigenvalues with left and right eigenvectors (``yᴴ A = λ yᴴ``, ``A x = λ x``) straight from LAPACK
    (``dgeev`` for a real A, ``zgeev`` otherwise)."""
    if A.dtype.kind == "f":
        wr, wi, vl, vr, info = _lapack.dgeev(A, compute_vl=1, compute_vr=1)
        if info != 0:
            raise np.linalg.LinAlgError("dgeev failed")
        lam = wr + 1j * wi
        VL = vl.astype(complex)
        VR = vr.astype(complex)
        for j in np.flatnonzero(wi > 0):
            if j + 1 < lam.size:
                VR[:, j] = vr[:, j] + 1j * vr[:, j + 1]
                VR[:, j + 1] = vr[:, j] - 1j * vr[:, j + 1]
                VL[:, j] = vl[:, j] + 1j * vl[:, j + 1]
                VL[:, j + 1] = vl[:, j] - 1j * vl[:, j + 1]
        return lam, VL, VR
    lam, vl, vr, info = _lapack.zgeev(A, compute_vl=1, compute_vr=1)
    if info != 0:
        raise np.linalg.LinAlgError("zgeev failed")
    return lam, vl, vr


class _RealProblem:
    """The eigenvalue λ(θ) of A(θ) = d(θ)[:, None] ∘ R for one candidate, with θ = (real q's, phases of the
    complex blocks relative to the candidate's)."""

    def __init__(self, M, L: _Layout, cand: _Cand, M_is_real: bool):
        self.L = L
        self.M = M
        self.C = cand.C
        self.R = _rows_R(M, L, cand.C)
        self.d0 = cand.d.copy()
        nr = L.real_blocks.size
        self.nr = nr
        self.npar = nr + L.phase_blocks.size
        self.real_arith = M_is_real and L.phase_blocks.size == 0
        if self.real_arith:
            self.R = self.R.real.copy()
        # unit base phase for complex scalars / full blocks (magnitude kept 1: optimal for complex blocks)
        base = np.ones(L.m, dtype=complex)
        pb = L.phase_blocks
        if pb.size:
            mask = ~L.w_real_rows
            base[mask] = _unit(self.d0[mask], 1e-300)
        self.base = base
        pos = np.zeros(L.nb, dtype=int)
        pos[L.real_blocks] = np.arange(nr)
        pos[L.phase_blocks] = nr + np.arange(L.phase_blocks.size)
        self.rr = np.flatnonzero(L.w_real_rows)
        self.cr = np.flatnonzero(~L.w_real_rows)
        self.rr_par = pos[L.lab_w[self.rr]]
        self.cr_par = pos[L.lab_w[self.cr]]

    def theta0(self, sign: float = 1.0) -> np.ndarray:
        L = self.L
        th = np.zeros(self.npar)
        for k, i in enumerate(L.real_blocks):
            th[k] = sign * np.clip(self.d0[L.s.w_slice(i).start].real, -1.0, 1.0)
        if sign < 0:
            th[self.nr:] = np.pi
        return th

    def d_of(self, th) -> np.ndarray:
        d = self.base.copy()
        if self.rr.size:
            d[self.rr] = th[self.rr_par]
        if self.cr.size:
            d[self.cr] = self.base[self.cr] * np.exp(1j * th[self.cr_par])
        return d

    def matrix(self, th):
        d = self.d_of(th)
        if self.real_arith:
            return d.real[:, None] * self.R, d
        return d[:, None] * self.R, d

    def eig(self, th, target=None, want_vectors=True):
        A, d = self.matrix(th)
        if want_vectors:
            lam, vl, vr = _eig_lr(A)
            return lam, vl, vr, d
        return np.linalg.eigvals(A), None, None, d

    def grad(self, lam_k, y, x, d):
        """∂λ/∂θ (complex) for the eigenvalue with left/right eigenvectors y, x."""
        L = self.L
        den = np.vdot(y, x)
        if abs(den) < 1e-300:
            return None
        v = np.conj(y) * (self.R @ x) / den
        g = np.zeros(self.npar, dtype=complex)
        if self.nr:
            g[: self.nr] = L.bsum(L.lab_w, v)[L.real_blocks]
        if self.npar > self.nr:
            g[self.nr:] = 1j * L.bsum(L.lab_w, d * v)[L.phase_blocks]
        return g


def _box_free(th, nr, step_dir):
    """Mask of parameters free to move along step_dir: real q's at ±1 moving outward are fixed."""
    free = np.ones(th.size, dtype=bool)
    if nr:
        at_hi = th[:nr] >= 1.0 - 1e-12
        at_lo = th[:nr] <= -1.0 + 1e-12
        out = (at_hi & (step_dir[:nr] > 0)) | (at_lo & (step_dir[:nr] < 0))
        free[:nr] = ~out
    return free


def _clip(th, nr):
    if nr:
        th[:nr] = np.clip(th[:nr], -1.0, 1.0)
    return th


def _pick(lam, target):
    return int(np.argmin(np.abs(lam - target)))


def _restore(P: _RealProblem, th, lam_target, max_newton=12):
    """Newton on Im λ(θ) = 0 (minimum-norm steps, box-aware) from the eigenvalue nearest lam_target.
    Returns (θ, λ real > 0, y, x, d) or None. A point is accepted once |Im λ| ≤ 1e-13·|λ|, or, when
    rounding stops the iteration short of that, at the end if |Im λ| ≤ 1e-10·|λ| (the witness check that
    follows measures the actual singularity)."""
    nr = P.nr
    th = th.copy()
    target = lam_target
    best = None
    for it in range(max_newton + 1):
        lam, vl, vr, d = P.eig(th)
        k = _pick(lam, target)
        lk = lam[k]
        if not np.isfinite(lk) or abs(lk) == 0:
            break
        rel = abs(lk.imag) / abs(lk)
        if lk.real > 0 and (best is None or rel < best[0]):
            best = (rel, (th.copy(), float(lk.real), vl[:, k], vr[:, k], d))
        if rel <= _REAL_TOL or it == max_newton:
            break
        g = P.grad(lk, vl[:, k], vr[:, k], d)
        if g is None:
            break
        gI = g.imag
        step = np.zeros_like(th)
        free = np.ones(th.size, dtype=bool)
        ok = False
        for _ in range(th.size + 1):
            gf = np.where(free, gI, 0.0)
            nn = float(gf @ gf)
            if nn <= 1e-30 * max(abs(lk), 1.0) ** 2:
                break
            step = -lk.imag / nn * gf
            newfree = free & _box_free(th, nr, step)
            if np.array_equal(newfree, free):
                ok = True
                break
            free = newfree
        if not ok:
            break
        th = _clip(th + step, nr)
        target = lk + complex(g @ step)
    if best is not None and best[0] <= 1e-10:
        return best[1]
    return None


def _stationary(P: _RealProblem, point, tol=1e-7) -> bool:
    """KKT test at a restored point: the gradient of Re λ, projected on the tangent of Im λ = 0 and on the
    box's active faces, is negligible."""
    th, lam, y, x, d = point
    g = P.grad(lam, y, x, d)
    if g is None:
        return True
    gR, gI = g.real, g.imag
    free = np.ones(th.size, dtype=bool)
    dirn = gR
    for _ in range(th.size + 1):
        gRf = np.where(free, gR, 0.0)
        gIf = np.where(free, gI, 0.0)
        nI = float(gIf @ gIf)
        dirn = gRf - (gRf @ gIf) / nI * gIf if nI > 1e-24 * max(float(gR @ gR), 1e-300) else gRf
        newfree = free & _box_free(th, P.nr, dirn)
        if np.array_equal(newfree, free):
            break
        free = newfree
    return float(np.max(np.abs(dirn), initial=0.0)) <= tol * max(abs(lam), 1e-300)


def _ascend_sqp(P: _RealProblem, start, deadline, max_iter=None):
    """SLSQP on  max Re λ(θ)  s.t.  Im λ(θ) = 0, real q's in [−1, 1] (λ tracked by continuity), followed by
    an exact Newton restoration. Returns the better of the start and the result, and the iteration count."""
    from scipy.optimize import minimize

    nr = P.nr
    max_iter = _SQP_ITERS if max_iter is None else max_iter
    th0, lam0 = start[0], start[1]
    if _stationary(P, start):
        return start, 0
    state = {"lam": lam0 + 0j}
    cache: dict = {}

    def ev(th):
        key = th.tobytes()
        hit = cache.get(key)
        if hit is not None:
            return hit
        lam, vl, vr, d = P.eig(th)
        k = _pick(lam, state["lam"])
        g = P.grad(lam[k], vl[:, k], vr[:, k], d)
        if g is None:
            g = np.zeros(P.npar, dtype=complex)
        state["lam"] = lam[k]
        out = (lam[k], g)
        if len(cache) > 64:
            cache.clear()
        cache[key] = out
        return out

    bounds = [(-1.0, 1.0)] * nr + [(None, None)] * (P.npar - nr)
    cons = [] if P.real_arith else [{"type": "eq", "fun": lambda th: np.array([ev(th)[0].imag]),
                                     "jac": lambda th: ev(th)[1].imag[None, :]}]
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            res = minimize(lambda th: -ev(th)[0].real, th0, jac=lambda th: -ev(th)[1].real, bounds=bounds,
                           constraints=cons, method="SLSQP", options={"maxiter": max_iter, "ftol": 1e-12})
    except (ValueError, np.linalg.LinAlgError, FloatingPointError):
        return start, 0
    th = _clip(np.asarray(res.x, dtype=float).copy(), nr)
    if P.npar == nr:
        sc = float(np.max(np.abs(th)))
        if sc > 0:
            th = th / sc
    lam_t, _ = ev(th)
    out = _restore(P, th, lam_t)
    its = int(getattr(res, "nit", 0))
    if out is not None and out[1] > lam0:
        return out, its
    return start, its


def _targets(lam, k=2):
    """Eigenvalues worth making real, with the sign to apply (+1 or −1 on Q): the ``k`` of largest
    ``|Re λ| − |Im λ|``, then every eigenvalue already real (``|Im λ| ≤ _NEAR_REAL·|λ|``: it needs no
    restoration, and a smaller real one beats a large complex one that cannot be made real)."""
    score = np.abs(lam.real) - np.abs(lam.imag)
    order = np.argsort(-score)
    out = []
    for j in order[:k]:
        if abs(lam[j]) > 0 and score[j] > -0.5 * abs(lam[j]):
            out.append((lam[j], 1.0 if lam[j].real >= 0 else -1.0))
    for j in order[k:]:
        if abs(lam[j]) > 0 and abs(lam[j].imag) <= _NEAR_REAL * abs(lam[j]):
            out.append((lam[j], 1.0 if lam[j].real >= 0 else -1.0))
    return out


def is_near_real(lt) -> bool:
    """An eigenvalue real to ``_NEAR_REAL`` (relative): screened ahead of the ones still to be made real."""
    return abs(lt) > 0 and abs(lt.imag) <= _NEAR_REAL * abs(lt)


def _finish_real(M, L: _Layout, P: _RealProblem, th, lam):
    """Δ = Q(θ)/λ and its value λ / max block norm."""
    d = P.d_of(th)
    cand = _Cand(d, P.C, "")
    n0 = _block_norm_max(L, cand)
    if not (n0 > 0 and lam > 0):
        return 0.0, None
    Q = _assemble_Q(L, cand)
    return float(lam / n0), Q / lam


def _realign(M, L: _Layout, P: _RealProblem, point):
    """Full blocks re-aligned to the eigenvectors of a restored point (``C_i = ŷ_i û_iᴴ`` keeps the phase of
    block i's contribution to λ and maximises its modulus), then made exact again. Returns (P', point') or
    None."""
    th, lam, y, x, d = point
    s = L.s
    C = {}
    d_new = P.d_of(th).copy()
    for i in L.full_idx:
        ws, zs = s.w_slice(i), s.z_slice(i)
        yi = y[ws]
        ui = M[zs] @ x
        ny, nu = np.linalg.norm(yi), np.linalg.norm(ui)
        if ny <= 0 or nu <= 0:
            C[i] = P.C[i]
            continue
        c_old = d[ws.start] * np.vdot(yi, P.C[i] @ ui)
        C[i] = np.outer(yi / ny, np.conj(ui / nu))
        d_new[ws] = c_old / abs(c_old) if abs(c_old) > 0 else d[ws.start]
    P2 = _RealProblem(M, L, _Cand(d_new, C, "realigned"), not np.any(M.imag))
    th2 = P2.theta0()
    lam2 = P2.eig(th2, want_vectors=False)[0]
    k = _pick(lam2, lam + 0j)
    out = _restore(P2, th2, lam2[k])
    if out is None:
        return None
    return P2, out


def _vertex_search(M, L: _Layout, q0, deadline, max_sweeps=4):
    """Real M, real scalar blocks only: greedy sign flips maximising the largest |real eigenvalue| of QM."""
    Rr = _rows_R(M, L, {}).real
    lab = L.lab_w

    def f(q):
        lam = np.linalg.eigvals(q[lab][:, None] * Rr)
        re = lam[np.abs(lam.imag) <= _REAL_TOL * np.maximum(np.abs(lam), _TINY)].real
        if re.size == 0:
            return 0.0, 1.0
        j = int(np.argmax(np.abs(re)))
        return float(abs(re[j])), (1.0 if re[j] > 0 else -1.0)

    q = np.where(q0 >= 0, 1.0, -1.0)
    best, sg = f(q)
    evals = 1
    for _ in range(max_sweeps):
        improved = False
        for i in range(q.size):
            if time.perf_counter() > deadline:
                return q * sg, best, evals
            q[i] = -q[i]
            v, s2 = f(q)
            evals += 1
            if v > best * (1 + 1e-12):
                best, sg, improved = v, s2, True
            else:
                q[i] = -q[i]
        if not improved:
            break
    return q * sg, best, evals

