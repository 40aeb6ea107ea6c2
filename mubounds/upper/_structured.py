r"""Structured primal-dual interior-point solver for the D,G bound, batched over a stack of matrices.

For ``M`` p×m and a structure with one scaling per block (full blocks, 1×1 real or complex scalars) the
bound is ``μ ≤ β`` whenever, with ``P_z = diag(p_i I_{c_i})``, ``P_w = diag(p_i I_{r_i})``, ``p_i > 0``, and
``G`` holding a real ``g_k`` at the ``(z_k, w_k)`` place of each real scalar block,

.. math::  A(p, g) - \beta^2 P_w \preceq 0, \qquad A = M^H P_z M + j(M^H G - G^H M).

Outer loop (generalised Dinkelbach): at the current scalings, whitened so that they are the identity and
``β_k = 1`` (``M̃ = D_z M D_w⁻¹/β_k``), solve the step SDP in the variables ``y = (p, g, t)``

.. math::  \min t \quad\text{s.t.}\quad S(y) = t I + P̃_w(p) - Ã(p, g) \succeq 0,\quad
           c^{-1} \le p_i \le c,\quad |g_k| \le \gamma_k,\quad \langle Z_{k-1}, P̃_w(p)\rangle = \text{const}

(``t < 0`` at a feasible point means the scalings ``(p, g)`` certify a smaller β; the last equality fixes
the scale of the homogeneous scalings with the previous step's dual), and move to the best point of a short
line search towards its minimiser. Each step SDP is solved by a dual-feasible primal-dual path-following
method (HKM direction, Mehrotra predictor-corrector) in the complex Hermitian form: the Schur complement
``H_ab = Re tr(S_a Z S_b S⁻¹)`` (plus the box terms) is an (n×n) system for ``n = #blocks + #real blocks``
variables, formed from ``Uᴴ Z U`` and ``Uᴴ S⁻¹ U`` on the shared low-rank basis of :class:`_Pencil`, and every
point of the stack is stepped in the same vectorised operations, each with its own step lengths,
converged points retired.

The step's dual iterate is complementary to the step's minimiser, i.e. to the new point: corrected in its
own metric to be exactly G-orthogonal (and, where it can be, to equalise the blocks' ratios) it is the
certificate :mod:`mubounds.duality` evaluates, ``β_dual(W) ≤ inf_{P,G} β`` (:func:`_certificate`). A point
stops when ``β_dual ≥ β(1 − rtol)``: its scalings are then provably within ``rtol`` of the LMI optimum.
Nothing here is trusted: the caller recomputes the bound from the scalings and the gap from ``W``.
"""

from __future__ import annotations

import time
from dataclasses import dataclass
from enum import Enum

import numpy as np

from ..certificate import eig_slack
from ..duality import dual_value, supports as _one_scaling_per_block
from ..structure import BlockStructure

__all__ = ["Status", "StructuredOutcome", "supports", "solve_stack"]

# Box of each step in whitened coordinates: a step moves each p_i by at most this factor (d_i by its root);
# 10, not 100: a wider box stalls above the optimum (docs/decisions/0003).
P_BOX = 10.0
# Box of the g's of a step (whitened): at least G_BOX, and at least G_GROW × the current |g|.
G_BOX, G_GROW = 1e3, 10.0
# Fraction of the distance to the boundary of the PSD cone taken by a step.
STEP_TO_BOUNDARY = 0.95
# Line search fractions along the step SDP's minimiser (β is quasiconvex along the segment).
FRACTIONS = (1.0, 0.5, 0.25)
MAX_IPM_ITER = 60
# A step's dual is tried as a certificate of the new point only when the step's t is below this.
CERTIFY_BELOW = 1e-3
_DEBUG = False


def supports(s: BlockStructure) -> bool:
    """Structures this solver handles: one scaling per block (no repeated scalar blocks)."""
    return _one_scaling_per_block(s)


class Status(str, Enum):
    """Why the structured solver stopped at a point (the value is the message)."""

    CONVERGED = "converged (dual certificate)"        # the bound is within rtol of the LMI optimum
    STALLED = "stalled: no certificate within rtol"   # no step gains; the optimum needs G → ∞ (see the gap)
    FAILURE = "interior-point failure"                # the first step failed: the start is all there is
    NO_START = "no finite start"
    MET_LOWER = "met lower bound"
    TIME_LIMIT = "time limit"
    MAX_STEPS = "max steps"

    def __str__(self) -> str:
        return self.value


@dataclass(frozen=True)
class StructuredOutcome:
    """One point's result, at unit ‖M‖ scale: ``d`` (per block, ``P = d²``), ``g`` (per real block, M's
    coordinates), ``value`` (the bound these scalings certify, as computed here), ``W`` (the best dual
    certificate, or ``None``), ``dual`` (its β_dual as computed here), ``status``, ``steps`` (outer),
    ``iterations`` (interior-point iterations over all steps)."""

    d: np.ndarray
    g: np.ndarray
    value: float
    W: np.ndarray | None
    dual: float
    status: Status
    steps: int
    iterations: int


class _Layout:
    """Index maps of a structure: block indicator rows, the real blocks' (z, w) places."""

    def __init__(self, s: BlockStructure):
        n = len(s)
        self.n_blocks = n
        self.zind = np.eye(n)[s.z_block].T  # (n, p)
        self.wind = np.eye(n)[s.w_block].T  # (n, m)
        self.real = [i for i, b in enumerate(s.blocks) if b.is_real]
        self.zk = np.array([s.z_slice(i).start for i in self.real], int)
        self.wk = np.array([s.w_slice(i).start for i in self.real], int)
        self.nr = len(self.real)
        # Variables: the p's of all blocks but one, the g's, and t; the bound is homogeneous in the scalings,
        # so their scale is fixed by tr P̃_w = m: p_fix = (m − Σ_{i≠fix} r_i p_i)/r_fix (r_i = block i's
        # columns of M). Not p_fix = 1: that shrinks one block against all others (docs/decisions/0001).
        self.nf = n - 1
        self.r = self.wind.sum(axis=1)
        # the dependent block: the one with the fewest rows and columns (its terms join every free p's)
        self.fix = int(max(range(n), key=lambda i: (-(self.r[i] + self.zind[i].sum()), i)))
        self.free = np.array([i for i in range(n) if i != self.fix], int)
        self.nv = self.nf + self.nr + 1
        self.m = s.m
        self.triples = self._triples(s.p, s.m)

    def _triples(self, p: int, m: int):
        """The coefficient matrices ``Φ_a`` of :class:`_Pencil` as entries ``(u, v, φ)`` with their variable
        (``agg``: entries × variables) and ``φφᵀ``."""
        u, v, phi, var = [], [], [], []
        fixed = []  # entries of p_fix's terms, which each free p carries with its own factor −∂p_fix/∂p_i
        for i in range(self.nf):  # p_i, and p_fix's dependence on it (its constant part: _Pencil.assemble)
            for blk, coef in ((self.free[i], 1.0), (self.fix, -1.0)):
                for w in np.flatnonzero(self.wind[blk]):
                    u.append(w); v.append(w); phi.append(coef); var.append(i); fixed.append(blk == self.fix)  # noqa: E702
                for zz in np.flatnonzero(self.zind[blk]):
                    u.append(m + zz); v.append(m + zz); phi.append(-coef); var.append(i); fixed.append(blk == self.fix)  # noqa: E702
        for j, (zk, wk) in enumerate(zip(self.zk, self.wk)):
            u += [m + zk, wk]; v += [wk, m + zk]; phi += [-1j, 1j]; var += [self.nf + j] * 2  # noqa: E702
            fixed += [False, False]
        for w in range(m):
            u.append(w); v.append(w); phi.append(1.0); var.append(self.nv - 1); fixed.append(False)  # noqa: E702
        phi = np.array(phi, complex)
        agg = np.zeros((len(u), self.nv))
        agg[np.arange(len(u)), var] = 1.0
        return np.array(u), np.array(v), phi, agg, np.array(fixed, bool), np.array(var, int)

    def normalisation(self, omega: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """``(rfix, c0)`` of the normalisation ``Σ_i ω_i p_i = Σ_i ω_i`` per point (ω (K, n) > 0):
        ``p_fix = c0 − Σ_{i≠fix} rfix_i p_i``."""
        wf = omega[:, self.fix]
        return omega[:, self.free] / wf[:, None], omega.sum(axis=1) / wf

    def full_p(self, yp: np.ndarray, rfix: np.ndarray, c0: np.ndarray, constant: bool = True) -> np.ndarray:
        """All blocks' p (K, n) from the free ones (K, n − 1): ``p_fix = c0 − Σ rfix_i p_i`` (without ``c0``
        for a search direction)."""
        out = np.empty((len(yp), self.n_blocks))
        out[:, self.free] = yp
        out[:, self.fix] = (c0 if constant else 0.0) - np.sum(yp * rfix, axis=1)
        return out


def _herm(X):
    return 0.5 * (X + np.conj(np.swapaxes(X, -1, -2)))


class _Pencil:
    r"""The step SDP's matrix ``S(y) = t I + P̃_w(p) − Ã(p, g)`` of a batch, on the shared low-rank basis.

    Every ``S_a = ∂S/∂y_a`` is ``U Φ_a Uᴴ`` with ``U = [I_m, M̃ᴴ]`` (m × (m + p)) and ``Φ_a`` a sparse
    coefficient matrix: ``+1`` on the w-columns and ``−1`` on the z-columns of block i for ``p_i``,
    ``−j/+j`` at the (z_k, w_k)/(w_k, z_k) places for ``g_k``, ``+1`` on all w-columns for ``t``. So every
    trace ``tr(S_a X)`` and the whole Schur complement come from ``X̂ = Uᴴ X U`` alone."""

    def __init__(self, Mh: np.ndarray, lay: _Layout, rfix: np.ndarray, c0: np.ndarray):
        self.Mh, self.lay, self.rfix, self.c0 = Mh, lay, rfix, c0
        self.MhH = np.conj(np.swapaxes(Mh, -1, -2))
        self.u, self.v, phi, self.agg, fixed, var = lay.triples
        mult = np.ones((len(Mh), len(phi)))
        mult[:, fixed] = rfix[:, var[fixed]]
        self.phi = phi[None] * mult                          # (K, T): per point through the normalisation
        self.pp = self.phi[:, :, None] * self.phi[:, None, :]

    def hat(self, X: np.ndarray) -> np.ndarray:
        """``Uᴴ X U`` (K, m+p, m+p) for X (K, m, m)."""
        XM = X @ self.MhH
        top = np.concatenate([X, XM], axis=2)
        bottom = np.concatenate([self.Mh @ X, self.Mh @ XM], axis=2)
        return np.concatenate([top, bottom], axis=1)

    def adjoint(self, Xh: np.ndarray) -> np.ndarray:
        """``Re tr(S_a X)`` for every variable a (K, nv), from ``X̂ = Uᴴ X U``."""
        return np.real(Xh[:, self.v, self.u] * self.phi) @ self.agg

    def schur(self, Zh: np.ndarray, Sh: np.ndarray) -> np.ndarray:
        """``H_ab = Re tr(S_a Z S_b S⁻¹)`` (K, nv, nv) from ``Ẑ`` and ``(S⁻¹)^``."""
        Zg = Zh[:, self.v][:, :, self.u]          # Ẑ[v_e, u_f]
        Sg = Sh[:, self.v][:, :, self.u]          # Ŝ[v_f, u_e] after the transpose
        T = np.real(self.pp * Zg * np.swapaxes(Sg, -1, -2))
        return self.agg.T @ T @ self.agg

    def assemble(self, y: np.ndarray, constant: bool = True) -> np.ndarray:
        """``S(y) = S_{p_n} + Σ_a y_a S_a`` (K, m, m), the fixed ``p_n = 1`` included unless ``constant`` is
        False (the linear part alone: a search direction's ``dS``)."""
        lay = self.lay
        pfull = lay.full_p(y[:, : lay.nf], self.rfix, self.c0, constant)
        pz = pfull @ lay.zind
        pw = pfull @ lay.wind + y[:, -1:]
        S = -(self.MhH @ (pz[:, :, None] * self.Mh))
        S[:, np.arange(lay.m), np.arange(lay.m)] += pw
        if lay.nr:
            g = y[:, lay.nf: lay.nf + lay.nr]
            G1 = np.zeros_like(S)
            G1[:, :, lay.wk] = np.swapaxes(g[:, :, None] * np.conj(self.Mh[:, lay.zk, :]), -1, -2)
            S -= 1j * (G1 - np.conj(np.swapaxes(G1, -1, -2)))
        return S

    def subset(self, keep: np.ndarray) -> "_Pencil":
        out = object.__new__(_Pencil)
        out.__dict__.update(self.__dict__)
        out.Mh, out.MhH = self.Mh[keep], self.MhH[keep]
        out.rfix, out.c0, out.phi, out.pp = self.rfix[keep], self.c0[keep], self.phi[keep], self.pp[keep]
        return out


def _box(lay: _Layout, g0: np.ndarray, rfix: np.ndarray, c0: np.ndarray):
    """The box rows ``s = h + A y ≥ 0`` per point: ``A`` (K, L, nv), ``h`` (K, L)."""
    n, nr = lay.nf, lay.nr
    K = g0.shape[0]
    L = 2 * n + 2 + 2 * nr
    A = np.zeros((K, L, lay.nv))
    A[:, np.arange(n), np.arange(n)] = 1.0            # p_i − 1/c ≥ 0
    A[:, n + np.arange(n), np.arange(n)] = -1.0       # c − p_i ≥ 0
    A[:, 2 * n, :n] = -rfix                           # p_fix − 1/c ≥ 0, p_fix = c0 − Σ rfix_i p_i
    A[:, 2 * n + 1, :n] = rfix                        # c − p_fix ≥ 0
    A[:, 2 * n + 2 + np.arange(nr), n + np.arange(nr)] = -1.0          # γ − g ≥ 0
    A[:, 2 * n + 2 + nr + np.arange(nr), n + np.arange(nr)] = 1.0      # γ + g ≥ 0
    gam = np.maximum(G_BOX, G_GROW * np.abs(g0))
    h = np.concatenate([np.full((K, n), -1.0 / P_BOX), np.full((K, n), P_BOX),
                        (c0 - 1.0 / P_BOX)[:, None], (P_BOX - c0)[:, None], gam, gam], axis=1)
    return A, h


def _max_step(Li: np.ndarray, D: np.ndarray) -> np.ndarray:
    """Largest α ≤ 1 with ``X + αD ⪰ 0`` for ``X = Lc Lcᴴ``, given ``Li = Lc⁻¹`` (batched): from
    ``λ_min(Lc⁻¹ D Lc⁻ᴴ)``."""
    ev = np.linalg.eigvalsh(_herm(Li @ D @ np.conj(np.swapaxes(Li, -1, -2))))[:, 0]
    with np.errstate(divide="ignore"):
        return np.where(ev < 0, np.minimum(1.0, -1.0 / ev), 1.0)


def _max_step_lp(x: np.ndarray, dx: np.ndarray) -> np.ndarray:
    with np.errstate(divide="ignore", invalid="ignore"):
        r = np.where(dx < 0, -x / dx, np.inf)
    return np.minimum(1.0, np.min(r, axis=1, initial=np.inf))


def _ipm(pen: _Pencil, A: np.ndarray, h: np.ndarray, y0: np.ndarray, tol: np.ndarray, deadline: float):
    r"""Step SDP ``max −t`` s.t. ``S(y) ⪰ 0`` (:class:`_Pencil`) and ``s(y) = h + A y ≥ 0``, from the interior
    point ``y0``, batched over the first axis. Dual-feasible (``S`` recomputed from ``y``) primal-dual HKM
    with Mehrotra's predictor-corrector; the primal iterate ``(Z, z)`` satisfies ``tr(S_a Z) + A_aᵀ z = e_t``
    in the limit. A point stops when its complementarity and primal residual are below its ``tol``, or at
    a failed factorisation (then at its last strictly interior iterate).
    Returns ``(y, Z, iterations, ok)``; ``ok`` False where a factorisation failed."""
    K, nv = y0.shape
    m = pen.lay.m
    L = A.shape[1]
    e_t = np.zeros(nv)
    e_t[-1] = 1.0  # the primal equalities tr(S_a Z) + A_aᵀ z = e_t (𝒜(Z) = b with b = −e_t, F = −S)
    y = y0.copy()
    # a perfectly centred start for the given y: Z = μ₀ S⁻¹, z = μ₀/s, with tr Z + … of order one
    S0 = pen.assemble(y)
    S0inv = np.linalg.inv(S0)
    s0 = h + np.einsum("kla,ka->kl", A, y)
    mu0 = 1.0 / np.real(np.einsum("kii->k", S0inv))
    Z = _herm(mu0[:, None, None] * S0inv)
    z = mu0[:, None] / s0
    active = np.ones(K, bool)
    ok = np.ones(K, bool)
    iters = np.zeros(K, int)
    nu = m + L
    y_good, Z_good = y.copy(), Z.copy()  # the last iterate whose S and Z factorised (strictly interior)
    eye = np.eye(m)
    for _ in range(MAX_IPM_ITER):
        idx = np.flatnonzero(active)
        if idx.size == 0 or time.perf_counter() > deadline:
            break
        P = pen.subset(idx) if idx.size < K else pen
        S = P.assemble(y[idx])
        Ai = A[idx]
        s = h[idx] + np.einsum("kla,ka->kl", Ai, y[idx])
        Zi, zi = Z[idx], z[idx]
        try:
            Cs = np.linalg.cholesky(S)
            Lz = np.linalg.cholesky(Zi)
        except np.linalg.LinAlgError:
            bad = []
            for j, k in enumerate(idx):
                try:
                    np.linalg.cholesky(S[j])
                    np.linalg.cholesky(Zi[j])
                except np.linalg.LinAlgError:
                    bad.append(k)
            ok[bad] = False
            active[bad] = False
            continue
        if np.any(s <= 0):
            bad = idx[np.any(s <= 0, axis=1)]
            ok[bad] = False
            active[bad] = False
            continue
        y_good[idx], Z_good[idx] = y[idx], Zi
        Ci = np.linalg.solve(Cs, eye)
        Sinv = np.conj(np.swapaxes(Ci, -1, -2)) @ Ci
        Lzi = np.linalg.solve(Lz, eye)
        Zh = P.hat(Zi)
        rp = P.adjoint(Zh) + np.einsum("kl,kla->ka", zi, Ai) - e_t
        gap = np.real(np.einsum("kij,kji->k", Zi, S)) + np.sum(zi * s, axis=1)
        # Accuracy the outer loop needs: the step's t to a fraction of its own size (a loose early step
        # still gives most of its decrease), and at the last step, where t → 0, the certificate to rtol.
        t_now = np.abs(y[idx, -1])
        done = ((gap <= np.maximum(tol[idx], 1e-3 * t_now))
                & (np.max(np.abs(rp), axis=1) <= np.maximum(10 * tol[idx], 1e-2 * t_now)))
        if np.any(done):
            active[idx[done]] = False
            keep = ~done
            if not np.any(keep):
                break
            idx, S, s, Zi, zi, Ci, Lzi, Sinv, Zh, gap, Ai = (
                x[keep] for x in (idx, S, s, Zi, zi, Ci, Lzi, Sinv, Zh, gap, Ai))
            P = pen.subset(idx)
        iters[idx] += 1
        mu = gap / nu
        Sh = P.hat(Sinv)
        H = P.schur(Zh, Sh) + np.einsum("kla,kl,klb->kab", Ai, zi / s, Ai)
        ASinv = P.adjoint(Sh) + np.einsum("kl,kla->ka", 1.0 / s, Ai)  # tr(S_a S⁻¹) + A_aᵀ s⁻¹

        def direction(rhs, corr_main=None, corr_lp=None, sigma_mu=None):
            dy = np.linalg.solve(H, rhs[..., None])[..., 0]
            dS = P.assemble(dy, constant=False)
            ds = np.einsum("kla,ka->kl", Ai, dy)
            dZ = -Zi - Zi @ dS @ Sinv
            dz = -zi - zi * ds / s
            if sigma_mu is not None:
                dZ = dZ + sigma_mu[:, None, None] * Sinv
                dz = dz + sigma_mu[:, None] / s
            if corr_main is not None:
                dZ = dZ - corr_main
                dz = dz - corr_lp
            return dy, dS, ds, _herm(dZ), dz

        # Newton on 𝒜(Z + dZ) = b, dS = Σ dy_a S_a, Z dS + dZ S = σμI − ZS (− dZ_p dS_p):
        # H dy = −e_t + σμ 𝒜'(S⁻¹) − 𝒜'(dZ_p dS_p S⁻¹) with 𝒜'(X)_a = tr(S_a X) + A_aᵀ x
        try:
            dy, dS, ds, dZ, dz = direction(np.broadcast_to(-e_t, (len(idx), nv)))
            ap = np.minimum(_max_step(Lzi, dZ), _max_step_lp(zi, dz))
            ad = np.minimum(_max_step(Ci, dS), _max_step_lp(s, ds))
            g_aff = (np.real(np.einsum("kij,kji->k", Zi + ap[:, None, None] * dZ, S + ad[:, None, None] * dS))
                     + np.sum((zi + ap[:, None] * dz) * (s + ad[:, None] * ds), axis=1))
            sigma = np.clip((g_aff / np.maximum(gap, 1e-300)) ** 3, 0.0, 1.0)
            cm = dZ @ dS @ Sinv
            cl = dz * ds / s
            rhs2 = -e_t[None] + (sigma * mu)[:, None] * ASinv - (P.adjoint(P.hat(cm)) + np.einsum("kl,kla->ka", cl, Ai))
            dy, dS, ds, dZ, dz = direction(rhs2, cm, cl, sigma * mu)
            ap = STEP_TO_BOUNDARY * np.minimum(_max_step(Lzi, dZ), _max_step_lp(zi, dz))
            ad = STEP_TO_BOUNDARY * np.minimum(_max_step(Ci, dS), _max_step_lp(s, ds))
        except np.linalg.LinAlgError:
            ok[idx] = False
            active[idx] = False
            continue
        fin = np.all(np.isfinite(dy), axis=1) & np.isfinite(ap) & np.isfinite(ad)
        if not np.all(fin):
            ok[idx[~fin]] = False
            active[idx[~fin]] = False
            ap, ad = np.where(fin, ap, 0.0), np.where(fin, ad, 0.0)
            dy, dZ, dz = np.nan_to_num(dy), np.nan_to_num(dZ), np.nan_to_num(dz)
        y[idx] += ad[:, None] * dy
        Z[idx] = _herm(Zi + ap[:, None, None] * dZ)
        z[idx] = zi + ap[:, None] * dz
    return y_good, Z_good, iters, ok


def _bounds(Mh: np.ndarray, lay: _Layout, p: np.ndarray, g: np.ndarray) -> np.ndarray:
    """β/β_k for whitened data: ``λ_max(P̃_w^{-1/2} Ã(p, g) P̃_w^{-1/2})^{1/2}`` (batched; inf where p ≤ 0)."""
    K, _, m = Mh.shape
    pz = p @ lay.zind
    pw = p @ lay.wind
    with np.errstate(invalid="ignore", divide="ignore"):
        Mw = Mh * np.sqrt(np.maximum(pz, 0.0))[:, :, None] / np.sqrt(pw)[:, None, :]
        Ah = np.conj(np.swapaxes(Mw, -1, -2)) @ Mw
        if lay.nr:
            # j(Mhᴴ G − Gᴴ Mh) whitened by P̃_w^{-1/2} on both sides
            G1 = np.zeros((K, m, m), complex)
            for j, (zk, wk) in enumerate(zip(lay.zk, lay.wk)):
                G1[:, :, wk] += g[:, j, None] * np.conj(Mh[:, zk, :])
            X = 1j * (G1 - np.conj(np.swapaxes(G1, -1, -2)))
            Ah = Ah + X / np.sqrt(pw)[:, :, None] / np.sqrt(pw)[:, None, :]
    bad = ~np.all(p > 0, axis=1) | ~np.all(np.isfinite(Ah), axis=(1, 2))
    Ah[bad] = 0.0
    Ah = _herm(Ah)
    # With the rounding allowance of the final re-check (the same matrix up to β_k², see
    # mubounds.certificate): the iteration then never trades bound for an ill-conditioned certificate.
    lam = np.linalg.eigvalsh(Ah)[:, -1] + eig_slack(Ah)
    out = np.sqrt(np.maximum(lam, 0.0))
    out[bad] = np.inf
    return out


def _certificates(Mn: np.ndarray, s: BlockStructure, lay: _Layout, Mh: np.ndarray, Z: np.ndarray,
                  dw: np.ndarray, beta_k: np.ndarray, beta: np.ndarray, rtol: float) -> list:
    r"""Dual certificates for the bounds ``beta`` of a batch ``Mn`` from the steps' dual iterates ``Z`` (in the
    steps' whitened coordinates, ``M̃ = D_z Mn D_w⁻¹/β_k``): per point ``(W, β_dual)`` with
    ``W = D_w⁻¹ Z' D_w⁻¹`` in M's coordinates, valued by :func:`mubounds.duality.dual_value` from ``Mn``
    itself, or ``(None, 0)``.

    ``Z`` is corrected in its own metric, ``Z' = Z^{1/2}(I + F)Z^{1/2}`` with the least-norm Hermitian ``F``
    that makes every block's ratio ``z_i/w_i`` equal to a target ``β_t² ≤ β²`` (in units of ``β_k²``) and
    ``Z'`` exactly G-orthogonal (``⟨j(M̃ᴴ E_k − E_kᴴ M̃), Z'⟩ = 0`` for every real block), all in these
    well-scaled coordinates. ``Z' ⪰ 0`` exactly when ``I + F ⪰ 0``: that holds when ``β_t`` is below the LMI
    optimum and ``Z`` is near an optimal dual (even a nearly singular one); weak duality makes a target
    above the optimum fail it. Targets ``β(1 − rtol/1000)``, ``β(1 − rtol/2)``, and with real blocks
    G-orthogonality alone (the ratio equations can be too many for a low-rank Z). Batched over the points;
    each point stops at its first target that certifies within rtol."""
    K, _, m = Mh.shape
    out: list = [(None, 0.0)] * K
    ev, U = np.linalg.eigh(_herm(Z))
    R = (U * np.sqrt(np.clip(ev, 0.0, None))[:, None, :]) @ np.conj(np.swapaxes(U, -1, -2))  # Z^{1/2}
    MH = np.conj(np.swapaxes(Mh, -1, -2))
    Zf = np.einsum("kap,ip,kpb->kiab", MH, lay.zind, Mh)       # M̃ᴴ E_{z_i} M̃ (K, n, m, m)
    Wf = lay.wind[:, :, None] * np.eye(m)[None]                 # E_{w_i}
    C = np.zeros((K, lay.nr, m, m), complex)
    for j, (zk, wk) in enumerate(zip(lay.zk, lay.wk)):
        C[:, j, :, wk] = MH[:, :, zk]
    C = 1j * (C - np.conj(np.swapaxes(C, -1, -2)))
    Rb = R[:, None]
    RZ, RW, RC = Rb @ Zf @ Rb, Rb @ Wf[None] @ Rb, Rb @ C @ Rb
    todo = np.flatnonzero(ev[:, -1] > 0)
    best = np.zeros(K)
    for frac in (1e-3 * rtol, 0.5 * rtol) + ((None,) if lay.nr else ()):
        if todo.size == 0:
            break
        if frac is None:
            Phi = RC[todo]
        else:
            bt2 = (beta[todo] / beta_k[todo] * (1.0 - frac)) ** 2
            Phi = np.concatenate([RZ[todo] - bt2[:, None, None, None] * RW[todo], RC[todo]], axis=1)
        c = np.real(np.einsum("kxii->kx", Phi))
        gram = np.real(np.einsum("kxij,kyji->kxy", Phi, Phi))
        alpha = (np.linalg.pinv(gram, hermitian=True) @ c[..., None])[..., 0]  # least norm, as lstsq
        IF = _herm(np.eye(m) - np.einsum("kx,kxij->kij", alpha, Phi))
        psd = np.linalg.eigvalsh(IF)[:, 0] >= 0
        Zc = _herm(R[todo] @ IF @ R[todo])
        for j in np.flatnonzero(psd):
            k = todo[j]
            db = dual_value(Mn[k], s, Zc[j] / dw[k][:, None] / dw[k][None, :])
            if db is not None and db.g_residual <= 1e-12 and db.value > best[k]:
                best[k] = db.value
                out[k] = (db.W, db.value)
        todo = todo[best[todo] < beta[todo] * (1.0 - rtol)]
    return out


def solve_stack(Mn: np.ndarray, s: BlockStructure, d0: np.ndarray, g0: np.ndarray | None = None, *,
                rtol: float = 1e-6, max_steps: int = 30, time_limit: float = 30.0,
                lower: np.ndarray | None = None) -> list[StructuredOutcome]:
    r"""Minimise the D,G bound for every matrix of the stack ``Mn`` (K, p, m), from per-block scalings
    ``d0`` (K, n) and ``g0`` (K, #real blocks; zeros by default). Stops a point when its dual certificate
    shows the bound within ``rtol`` of the LMI optimum, when a step predicts less than ``rtol`` (the
    optimum is not attained, e.g. G → ∞), when the bound meets ``lower``, after ``max_steps`` steps or at
    ``time_limit`` seconds for the whole stack."""
    t_end = time.perf_counter() + time_limit
    lay = _Layout(s)
    K = len(Mn)
    d = np.array(d0, float).reshape(K, lay.n_blocks)
    g = np.zeros((K, lay.nr)) if g0 is None else np.array(g0, float).reshape(K, lay.nr)
    lower = np.zeros(K) if lower is None else np.asarray(lower, float)
    dz_of = lambda dd: dd @ lay.zind  # noqa: E731  per-row scaling
    dw_of = lambda dd: dd @ lay.wind  # noqa: E731
    def whitened(idx, b):
        """``M̃ = D_z Mn D_w⁻¹/b`` and ``g̃ = g/(d² b)`` at the current scalings of the points ``idx``."""
        Mh = Mn[idx] * dz_of(d[idx])[:, :, None] / dw_of(d[idx])[:, None, :] / b[:, None, None]
        return Mh, (g[idx] / d[idx][:, lay.real] ** 2 / b[:, None] if lay.nr else g[idx])

    Mh0, gt0 = whitened(np.arange(K), np.ones(K))
    beta = _bounds(Mh0, lay, np.ones((K, lay.n_blocks)), gt0)
    best_w: list = [None] * K
    best_dual = np.zeros(K)
    status = [Status.MAX_STEPS] * K
    steps = np.zeros(K, int)
    iters = np.zeros(K, int)
    retried = np.zeros(K, bool)
    t_prev = np.ones(K)
    omega = np.tile(lay.r, (K, 1))  # first normalisation: tr P̃_w = m
    active = np.isfinite(beta) & (beta > 0)
    for k in np.flatnonzero(~active):
        status[k] = Status.NO_START
    while np.any(active):
        idx = np.flatnonzero(active)
        met = beta[idx] <= lower[idx] * (1 + rtol)
        for k in idx[met]:
            status[k], active[k] = Status.MET_LOWER, False
        idx = idx[~met]
        if idx.size == 0:
            break
        if time.perf_counter() > t_end:
            for k in idx:
                status[k] = Status.TIME_LIMIT
            break
        over = steps[idx] >= max_steps
        active[idx[over]] = False
        idx = idx[~over]
        if idx.size == 0:
            break
        steps[idx] += 1
        dwk = dw_of(d[idx])
        Mh, gt = whitened(idx, beta[idx])
        rfix, c0 = lay.normalisation(omega[idx])
        pen = _Pencil(Mh, lay, rfix, c0)
        A, h = _box(lay, gt, rfix, c0)
        # start t: λ_min(S) = t at the current point; near the optimum a small t starts the (perfectly
        # centred) interior-point path at a small μ, which saves iterations (docs/decisions/0001)
        t0 = np.clip(10.0 * t_prev[idx], 1e-4, 1.0)[:, None]
        y0 = np.concatenate([np.ones((len(idx), lay.nf)), gt, t0], axis=1)
        # accuracy of the step SDP (the IPM also loosens it while the step promises much); a point whose
        # last step found nothing to gain but no certificate either gets one step 100× tighter (docs/decisions/0005)
        tol = np.where(retried[idx], 1e-4, 1e-2) * rtol
        y, Z, it, ok = _ipm(pen, A, h, y0, tol, t_end)
        iters[idx] += it
        t_star = y[:, -1]
        t_prev[idx] = np.abs(t_star)
        # line search between the current point (p = 1, g̃) and the SDP's minimiser
        cands = []
        for f in FRACTIONS:
            p_f = 1.0 + f * (lay.full_p(y[:, : lay.nf], rfix, c0) - 1.0)
            g_f = gt + f * (y[:, lay.nf: -1] - gt)
            cands.append((p_f, g_f, _bounds(Mh, lay, p_f, g_f)))
        vals = np.array([c[2] for c in cands])  # (F, K') in units of β_k
        jbest = np.argmin(vals, axis=0)
        beta_k = beta[idx].copy()
        vbest = vals[jbest, np.arange(len(idx))]
        improved = vbest < 1.0 - 1e-14
        for j, k in enumerate(idx):
            p_acc = np.ones(lay.n_blocks)
            if improved[j]:
                p_f, g_f, _ = cands[jbest[j]]
                p_acc = p_f[j]
                if lay.nr:
                    g[k] = g_f[j] * beta[k] * d[k][lay.real] ** 2  # G = β_k D G̃ D with the current D
                d[k] = d[k] * np.sqrt(p_acc)
                beta[k] *= vbest[j]
            # the next step's normalisation ⟨Z, P̃_w⟩ = const, the KKT condition of the pencil problem, with
            # this step's dual carried to the next whitening (w_i scales with the step's p_i)
            wz = np.real(np.diag(Z[j])) @ lay.wind.T * p_acc
            omega[k] = np.maximum(wz, 1e-3 * max(float(wz.max()), 1e-300))
        # the step's optimal dual is complementary to its minimiser, i.e. to the new point: it certifies the
        # new bound once that is (nearly) optimal; a step still promising much leaves a point not yet optimal
        near = np.flatnonzero(np.abs(t_star) < CERTIFY_BELOW)
        if near.size:
            certs = _certificates(Mn[idx[near]], s, lay, Mh[near], Z[near], dwk[near], beta_k[near],
                                  beta[idx[near]], rtol)
            for (W, bd), k in zip(certs, idx[near]):
                if W is not None and bd > best_dual[k]:
                    best_w[k], best_dual[k] = W, bd
        for j, k in enumerate(idx):
            v = vbest[j]
            if best_dual[k] >= beta[k] * (1 - rtol):
                status[k], active[k] = Status.CONVERGED, False
            elif not improved[j] and not ok[j] and steps[k] == 1:
                status[k], active[k] = Status.FAILURE, False  # later: a stall at its accuracy limit
            elif (t_star[j] > -rtol or v > 1.0 - 0.1 * rtol) and not retried[k]:
                retried[k] = True  # the step predicts or achieves next to nothing: one more, tighter
            elif t_star[j] > -rtol or v > 1.0 - 0.1 * rtol:
                # an optimum approached only as G → ∞ gains ever less per step: docs/decisions/0005
                status[k], active[k] = Status.STALLED, False
    return [StructuredOutcome(d[k].copy(), g[k].copy(), float(beta[k]), best_w[k], float(best_dual[k]), status[k],
                              int(steps[k]), int(iters[k])) for k in range(K)]
