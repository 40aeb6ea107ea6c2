r"""μ lower bounds with exact witnesses (one matrix).

:func:`lower_bound_point` searches for a structured ``Q`` (every block ``σ̄(Q_i) ≤ 1``) such that ``Q M`` has a
large eigenvalue ``λ`` and returns ``Δ = Q / λ``: then ``Δ M`` has the eigenvalue 1, so ``I − Δ M`` (and
``I − M Δ``) is singular and ``μ_Δ(M) ≥ λ / max_i σ̄(Q_i)``.

* complex structures (no real blocks): Packard–Doyle power iteration with restarts; ``λ`` is any eigenvalue of
  largest modulus and the division by the complex ``λ`` (a phase rotation of every block) is exact;
* real and mixed structures: Young–Doyle mixed power iteration, the projection of a complex worst case of the
  complexified problem, random vertices and (real ``M``, real blocks only) a vertex coordinate search; each
  start is made exact by a Newton correction that drives ``Im λ`` to zero (over the real parameters and the
  phases of the complex blocks), then improved by an active-set ascent of the real eigenvalue along the
  manifold ``Im λ = 0``.

Every returned value is re-checked with :func:`~mubounds.results.check_lower_witness`; when nothing valid is
found the result is ``value = 0`` with ``Δ = 0``.
"""

from __future__ import annotations

import time
import warnings
from dataclasses import dataclass, field

import numpy as np
from scipy.linalg import lapack as _lapack

from ..results import check_lower_witness
from ..structure import BlockStructure

__all__ = ["LowerPoint", "lower_bound_point"]

_TINY = 1e-300
_WITNESS_TOL = 1e-9      # relative singularity / norm tolerance a returned witness must meet
_REAL_TOL = 1e-13        # |Im λ| ≤ _REAL_TOL·|λ| counts as a real eigenvalue
_N_RESTORE = 6           # real/mixed: candidate eigenvalues made exact
_N_ASCENT = 2            # real/mixed: distinct exact points improved by the ascent
_CONTINUE = True          # real/mixed: continue the mixed iteration from complexified worst cases
_START_PI = dict(vec_tol=1e-6, stall=10, stall_tol=1e-5)   # real/mixed: power iterations only seed
_SQP_ITERS = 30          # real/mixed: SLSQP iterations per ascent
_REALIGN_ROUNDS = 3      # mixed with full blocks: ascent / re-alignment rounds


@dataclass(frozen=True)
class LowerPoint:
    """A checked lower bound at one matrix: ``μ ≥ value`` with witness ``delta`` (m×p, structured,
    ``max_i σ̄(Δ_i) = 1/value``, ``I − Δ M`` singular). ``value == 0`` and ``delta == 0`` when no
    destabilising perturbation was found."""

    value: float
    delta: np.ndarray = field(repr=False)
    method: str
    iterations: int = 0
    note: str = ""


# ---------------------------------------------------------------------------------------------------------
# index bookkeeping
# ---------------------------------------------------------------------------------------------------------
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


# ---------------------------------------------------------------------------------------------------------
# power iterations
# ---------------------------------------------------------------------------------------------------------
def _unit(t, tiny):
    """t/|t| elementwise, 1 where |t| is negligible."""
    at = np.abs(t)
    out = np.ones_like(t)
    ok = at > tiny
    out[ok] = t[ok] / at[ok]
    return out


def _power_iteration(M, L: _Layout, b, w, q, max_iter, deadline, treat_real_as_complex=False,
                     vec_tol=1e-10, stall=40, stall_tol=1e-7):
    """Packard–Doyle (complex) / Young–Doyle (mixed) power iteration.

    Vectors: ``β a = M b`` (a on the z side), ``β w = Mᴴ z`` (w on the w side), with the alignment
    ``b_i = Q_i a_i``, ``z_i = Q_iᴴ w_i``: full blocks ``b_i = (|a_i|/|w_i|) w_i``, ``z_i = (|w_i|/|a_i|) a_i``;
    complex scalars ``q_i = (a_iᴴ w_i)/|a_iᴴ w_i|``; real scalars ``q_i ∈ [−1, 1]`` moved along the gradient
    ``Re(w_iᴴ a_i)`` of the eigenvalue and saturated. Works in permuted coordinates (scalar rows first, z and w
    aligned). Returns the direction read off the final vectors, the iteration count, the last β, whether it
    converged, and the final (b, w, q) in the original coordinates."""
    pz, pw, ns = L.perm_z, L.perm_w, L.ns
    Mp = M[np.ix_(pz, pw)]
    MpH = Mp.conj().T
    scl = max(float(np.max(np.abs(M))), _TINY)
    tiny = 1e-30
    rmask = L.is_real & (not treat_real_as_complex)
    has_real = bool(np.any(rmask))
    nf = L.m - ns
    lab_s, lab_fz, lab_fw = L.lab_s_p, L.lab_fz_p, L.lab_fw_p
    Ss, Fz, Fw = L.Ss, L.Fz, L.Fw
    step = max(L.p, L.m) / 4.0
    b = np.asarray(b, dtype=complex)[pw].copy()
    w = np.asarray(w, dtype=complex)[pw].copy()
    q = np.where(rmask, np.asarray(q, dtype=float), 0.0)
    a = np.zeros(L.p, dtype=complex)
    z = np.zeros(L.p, dtype=complex)
    beta = 0.0
    converged = False
    it = 0
    a_old = w_old = None
    beta_a = beta_w = 0.0
    na2 = nw2 = None
    best_beta, best_it = 0.0, 0
    for it in range(1, max_iter + 1):
        a = Mp @ b
        beta_a = float(np.sqrt(np.vdot(a, a).real))
        if beta_a <= 1e-13 * scl:
            beta = 0.0
            break
        a *= 1.0 / beta_a
        if ns:
            t = Ss @ (np.conj(w[:ns]) * a[:ns])                       # w_iᴴ a_i per block
            if has_real:
                q = np.where(rmask, np.minimum(np.maximum(q + step * t.real, -1.0), 1.0), 0.0)
                coef = np.where(rmask, q, t / (np.abs(t) + tiny))       # z_i = conj(q_i) w_i
            else:
                coef = t / (np.abs(t) + tiny)
            z[:ns] = coef[lab_s] * w[:ns]
        if nf:
            na2 = Fz @ (a[ns:].real ** 2 + a[ns:].imag ** 2)
            nw2 = Fw @ (w[ns:].real ** 2 + w[ns:].imag ** 2)
            z[ns:] = np.sqrt(nw2 / (na2 + tiny))[lab_fz] * a[ns:]
        w = MpH @ z
        beta_w = float(np.sqrt(np.vdot(w, w).real))
        if beta_w <= 1e-13 * scl:
            beta = 0.0
            break
        w *= 1.0 / beta_w
        if ns:
            t = Ss @ (np.conj(w[:ns]) * a[:ns])
            if has_real:
                q = np.where(rmask, np.minimum(np.maximum(q + step * t.real, -1.0), 1.0), 0.0)
                coef = np.where(rmask, q, np.conj(t) / (np.abs(t) + tiny))
            else:
                coef = np.conj(t) / (np.abs(t) + tiny)
            b[:ns] = coef[lab_s] * a[:ns]
        if nf:
            nw2 = Fw @ (w[ns:].real ** 2 + w[ns:].imag ** 2)
            b[ns:] = np.sqrt(na2 / (nw2 + tiny))[lab_fw] * w[ns:]
        beta = max(beta_a, beta_w)
        if a_old is not None:
            da = a - a_old
            dw = w - w_old
            if (np.vdot(da, da).real < vec_tol ** 2 and np.vdot(dw, dw).real < vec_tol ** 2
                    and abs(beta_a - beta_w) <= 1e-2 * vec_tol * beta):
                converged = True
                break
        a_old, w_old = a.copy(), w.copy()
        if beta > best_beta * (1.0 + stall_tol):
            best_beta, best_it = beta, it
        elif it - best_it >= stall:
            break
        if (it & 15) == 0 and time.perf_counter() > deadline:
            break
    # back to the original coordinates
    a_o = np.empty(L.p, dtype=complex)
    a_o[pz] = a
    w_o = np.empty(L.m, dtype=complex)
    w_o[pw] = w
    b_o = np.empty(L.m, dtype=complex)
    b_o[pw] = b
    a, w = a_o, w_o
    # read the direction off the final vectors
    d = np.ones(L.m, dtype=complex)
    C = {}
    if L.sw.size:
        t = L.bsum(L.lab_s, np.conj(w[L.sw]) * a[L.sz])
        coef = np.where(rmask, q, np.conj(_unit(t, tiny)))
        d[L.sw] = coef[L.lab_s]
    s = L.s
    for i in L.full_idx:
        ai, wi = a[s.z_slice(i)], w[s.w_slice(i)]
        na, nw = np.linalg.norm(ai), np.linalg.norm(wi)
        if na > tiny and nw > tiny:
            C[i] = np.outer(wi / nw, np.conj(ai / na))
        else:
            C[i] = np.zeros((s[i].rows, s[i].cols), dtype=complex)
            C[i][0, 0] = 1.0
    return _Cand(d, C, "power"), it, beta, converged, (b_o, w, q)


def _random_start(rng, L: _Layout):
    b = rng.standard_normal(L.m) + 1j * rng.standard_normal(L.m)
    w = rng.standard_normal(L.m) + 1j * rng.standard_normal(L.m)
    q = rng.uniform(-1.0, 1.0, L.nb)
    return b / np.linalg.norm(b), w / np.linalg.norm(w), q


def _warm_start(M, L: _Layout, delta):
    """Start vectors from a neighbouring witness: right/left eigenvectors of ΔM for its dominant eigenvalue."""
    try:
        delta = np.asarray(delta, dtype=complex)
        if delta.shape != (L.m, L.p) or not np.all(np.isfinite(delta)):
            return None
        norms = L.s.block_norms(delta)
        nmax = float(np.max(norms))
        if not nmax > 0:
            return None
        Q = delta / nmax
        lam, vl, vr = _eig_lr(Q @ M)
        k = int(np.argmax(np.abs(lam)))
        b, w = vr[:, k], vl[:, k]
        q = np.zeros(L.nb)
        for i in L.real_blocks:
            ws, zs = L.s.w_slice(i), L.s.z_slice(i)
            q[i] = float(np.real(Q[ws.start, zs.start]))
        return b / np.linalg.norm(b), w / np.linalg.norm(w), q, Q
    except (np.linalg.LinAlgError, ValueError):
        return None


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


# ---------------------------------------------------------------------------------------------------------
# complex structures: exact scaling by a complex eigenvalue
# ---------------------------------------------------------------------------------------------------------
def _complex_value(M, L: _Layout, cand: _Cand):
    """(value, Δ) for a complex structure: Δ = Q/λ with λ an eigenvalue of largest modulus of QM."""
    Q = _assemble_Q(L, cand)
    A = Q @ M
    lam = np.linalg.eigvals(A)
    if lam.size == 0:
        return 0.0, None
    k = int(np.argmax(np.abs(lam)))
    lk = lam[k]
    n0 = _block_norm_max(L, cand)
    if not (abs(lk) > 0 and n0 > 0 and np.isfinite(lk)):
        return 0.0, None
    return float(abs(lk) / n0), Q / lk


# ---------------------------------------------------------------------------------------------------------
# real / mixed structures: a real positive eigenvalue made exact, then improved
# ---------------------------------------------------------------------------------------------------------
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
    """Eigenvalues worth making real: largest |Re λ| − |Im λ|, with the sign to apply (+1 or −1 on Q)."""
    score = np.abs(lam.real) - np.abs(lam.imag)
    order = np.argsort(-score)
    out = []
    for j in order[:k]:
        if abs(lam[j]) > 0 and score[j] > -0.5 * abs(lam[j]):
            out.append((lam[j], 1.0 if lam[j].real >= 0 else -1.0))
    return out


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


# ---------------------------------------------------------------------------------------------------------
# public entry point
# ---------------------------------------------------------------------------------------------------------
def _checked(M, s, delta, value, method, iterations, note):
    if delta is None or not (np.isfinite(value) and value > 0):
        return None
    chk = check_lower_witness(M, s, delta, value, _WITNESS_TOL)
    if not chk.ok:
        return None
    return LowerPoint(float(value), delta, method, iterations, note)


def _zero(L, iterations, note):
    return LowerPoint(0.0, np.zeros((L.m, L.p), dtype=complex), "none", iterations, note)


def lower_bound_point(M: np.ndarray, s: BlockStructure, *, rng: np.random.Generator,
                      restarts: int = 4, max_iter: int = 200, time_limit: float = 2.0,
                      warm_delta: np.ndarray | None = None) -> LowerPoint:
    """A checked μ lower bound for one validated complex p×m matrix ``M``.

    ``restarts`` random starts (plus ``warm_delta``, a witness from a neighbouring frequency, if given) of
    the power iteration, at most ``max_iter`` iterations each, all within ``time_limit`` seconds. The
    result passes :func:`~mubounds.results.check_lower_witness` at a relative tolerance of 1e-9, or is 0.
    """
    t0 = time.perf_counter()
    deadline = t0 + float(time_limit)
    M = np.asarray(M, dtype=complex)
    L = _Layout(s)
    restarts = max(int(restarts), 1)
    max_iter = max(int(max_iter), 1)
    if not np.any(M):
        return _zero(L, 0, "M = 0")
    if s.complex_only:
        return _lower_complex(M, s, L, rng, restarts, max_iter, deadline, warm_delta)
    return _lower_real_mixed(M, s, L, rng, restarts, max_iter, deadline, warm_delta)


def _lower_complex(M, s, L, rng, restarts, max_iter, deadline, warm_delta) -> LowerPoint:
    # closed forms for a single block
    if len(s) == 1:
        b = s[0]
        if b.kind == "full":
            U, sv, Vh = np.linalg.svd(M)
            if sv[0] > 0:
                delta = np.outer(Vh[0].conj(), U[:, 0].conj()) / sv[0]
                r = _checked(M, s, delta, sv[0], "exact-svd", 0, "one full block: μ = σ̄(M)")
                if r is not None:
                    return r
        else:
            lam = np.linalg.eigvals(M)
            k = int(np.argmax(np.abs(lam)))
            if abs(lam[k]) > 0:
                delta = np.eye(b.rows, dtype=complex) / lam[k]
                r = _checked(M, s, delta, abs(lam[k]), "exact-eig", 0, "one repeated complex scalar: μ = ρ(M)")
                if r is not None:
                    return r
    best = None
    total = 0
    starts = []
    if warm_delta is not None:
        ws = _warm_start(M, L, warm_delta)
        if ws is not None:
            starts.append(("warm", ws[:3]))
            cv, cd = _complex_value(M, L, _cand_from_Q(L, ws[3], "warm"))
            r = _checked(M, s, cd, cv, "warm", 0, "warm start witness")
            best = r

    def _starts():
        yield from starts
        for _ in range(restarts):
            yield "random", _random_start(rng, L)

    for k, (origin, (b, w, q)) in enumerate(_starts()):
        if k > 0 and time.perf_counter() > deadline:
            break
        cand, its, beta, conv, _ = _power_iteration(M, L, b, w, q, max_iter, deadline)
        total += its
        val, delta = _complex_value(M, L, cand)
        r = _checked(M, s, delta, val, "power", total,
                     f"Packard–Doyle power iteration ({origin} start, {'converged' if conv else 'not converged'})")
        if r is not None and (best is None or r.value > best.value):
            best = r
    if best is None:
        return _zero(L, total, "power iteration found no destabilising perturbation")
    return LowerPoint(best.value, best.delta, best.method, total, best.note)


def _lower_real_mixed(M, s, L, rng, restarts, max_iter, deadline, warm_delta) -> LowerPoint:
    M_is_real = not np.any(M.imag)
    total = 0
    cands: list[_Cand] = []
    starts = []
    if warm_delta is not None:
        ws = _warm_start(M, L, warm_delta)
        if ws is not None:
            starts.append(ws[:3])
            cands.append(_cand_from_Q(L, ws[3], "warm"))

    def _starts():
        yield from starts
        for _ in range(restarts):
            yield _random_start(rng, L)

    # 1. Young–Doyle mixed power iteration
    for k, (b, w, q) in enumerate(_starts()):
        if k > 0 and time.perf_counter() > deadline:
            break
        cand, its, _, _, _ = _power_iteration(M, L, b, w, q, max_iter, deadline, **_START_PI)
        total += its
        cand.origin = "mixed-power"
        cands.append(cand)
    # 2. projection of complex worst cases of the complexified problem
    n_cx = max(1, (restarts + 1) // 2)
    for k in range(n_cx):
        if time.perf_counter() > deadline:
            break
        b, w, q = _random_start(rng, L)
        cand, its, _, _, last = _power_iteration(M, L, b, w, q, max_iter, deadline, treat_real_as_complex=True,
                                                 **_START_PI)
        total += its
        Q = _assemble_Q(L, _Cand(cand.d, cand.C, ""))
        # the real rows carry complex q's here: rebuild them
        for i in L.real_blocks:
            ws_, zs_ = s.w_slice(i), s.z_slice(i)
            Q[ws_, zs_] = cand.d[ws_.start] * np.eye(s[i].rows)
        lam = np.linalg.eigvals(Q @ M)
        if lam.size == 0 or not np.any(np.abs(lam) > 0):
            continue
        lk = lam[int(np.argmax(np.abs(lam)))]
        rot = np.conj(lk) / abs(lk)
        d = cand.d * rot                     # Δ = Q/λ has the phases of d·conj(λ)
        for proj, name in ((np.sign, "sign"), (lambda v: v, "real part")):
            dd = d.copy()
            rr = L.w_real_rows
            vals = proj(dd[rr].real)
            if name == "sign":
                vals = np.where(vals == 0, 1.0, vals)
            dd[rr] = vals
            cands.append(_Cand(dd, cand.C, f"complexified ({name})"))
        if _CONTINUE and time.perf_counter() < deadline:   # the mixed iteration continued from this point
            qproj = np.zeros(L.nb)
            for i in L.real_blocks:
                qproj[i] = d[s.w_slice(i).start].real
            cand2, its, _, _, _ = _power_iteration(M, L, last[0] * rot, last[1], qproj, max_iter, deadline,
                                                   **_START_PI)
            total += its
            cand2.origin = "mixed-power"
            cands.append(cand2)
    # 3. random vertices
    for _ in range(max(1, min(4, restarts // 4))):
        d = np.exp(2j * np.pi * rng.uniform(size=L.nb))[L.lab_w]
        d[L.w_real_rows] = rng.choice([-1.0, 1.0], size=L.nb)[L.lab_w[L.w_real_rows]]
        C = {}
        for i in L.full_idx:
            u = rng.standard_normal(s[i].rows) + 1j * rng.standard_normal(s[i].rows)
            v = rng.standard_normal(s[i].cols) + 1j * rng.standard_normal(s[i].cols)
            C[i] = np.outer(u / np.linalg.norm(u), np.conj(v / np.linalg.norm(v)))
        cands.append(_Cand(d, C, "random vertex"))
    # 4. vertex coordinate search (real M, real blocks only)
    if M_is_real and s.all_real and time.perf_counter() < deadline:
        seed = cands[0] if cands else None
        q0 = (np.array([seed.d[s.w_slice(i).start].real for i in range(L.nb)]) if seed is not None
              else np.ones(L.nb))
        qv, _, ev = _vertex_search(M, L, q0, deadline)
        total += ev
        cands.append(_Cand(qv[L.lab_w].astype(complex), {}, "vertex search"))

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
        if cand.origin == "warm":     # the neighbour's own (nearly) real positive eigenvalue, first
            near = np.flatnonzero((np.abs(lam.imag) <= 1e-8 * np.abs(lam)) & (lam.real > 0))
            if near.size:
                tg = [(lam[near[np.argmax(lam[near].real)]], 1.0)] + tg
        for lt, sign in tg:
            score = np.inf if cand.origin == "warm" else abs(lt.real) - abs(lt.imag)
            screened.append((score, P, lt, sign, cand.origin))
    screened.sort(key=lambda e: -e[0])
    # make the best few exact (Im λ = 0)
    points = []   # (value, P, restored point, origin)
    for k, (_, P, lt, sign, origin) in enumerate(screened[:_N_RESTORE]):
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
    # improve the best distinct ones; keep the best checked witness
    best = None
    seen: list[float] = []
    for val, P, res, origin in points:
        if len(seen) >= _N_ASCENT:
            break
        if any(abs(val - v) <= 1e-9 * val for v in seen):
            continue
        seen.append(val)
        method = "mixed-power" if origin == "mixed-power" else "real-search"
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
