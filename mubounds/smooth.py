r"""A first-order warm start for the LMI: BFGS on the log-scalings (and G) of the eigenvalue form.

With one positive ``d_i = e^{x_i}`` per block (``D_z``, ``D_w`` block-diagonal), ``A = D_z M D_w^{-1}`` and
``G̃ = D_z^{-1} G D_w^{-1}`` (for a real scalar block ``g_i = g̃_i d_i²``), the D,G bound is

.. math::  \beta^2 = \lambda_{\max}\big(A^H A + j(A^H \tilde G - \tilde G^H A)\big),

the same generalised eigenvalue as the LMI. For ``G = 0`` it is ``σ̄(D_z M D_w^{-1})²``, convex in ``x``
(Sezginer–Overton) though nonsmooth. Its gradient needs only the top eigenvector ``v`` (``u = Av``,
``y = G̃v``):

.. math::

    \partial_{x_i}\beta^2 = 2\,\mathrm{Re}\big(\|u_{z_i}\|^2 - u^H A_{:,w_i} v_{w_i}\big)
      - 2\,\mathrm{Im}\big(u_{z_i}^H y_{z_i} - (A_{:,w_i} v_{w_i})^H y\big), \qquad
    \partial_{\tilde g_i}\beta^2 = -2\,\mathrm{Im}\big(\bar u_{z_i} v_{w_i}\big).

BFGS on this costs milliseconds and lands close to the optimum; a few SDP steps then polish it (and add
the full Hermitian D of repeated scalar blocks). Nothing here is a bound by itself: the result is turned
into :class:`~mubounds.certificate.Scalings` and its bound recomputed exactly.
"""

from __future__ import annotations

import numpy as np

from .certificate import Scalings, scalings_from_blocks
from .structure import BlockStructure


class _Eig:
    """``β²`` and its gradient for a stack of matrices (N, p, m), evaluated at one point per matrix."""

    def __init__(self, M: np.ndarray, s: BlockStructure, use_g: bool):
        self.M, self.s = M, s
        self.n = len(s)
        self.z_of, self.w_of = s.z_block, s.w_block
        # per-block sums as products with 0/1 indicator matrices (one matmul for the whole stack)
        self.Iz, self.Iw = np.eye(self.n)[s.z_block], np.eye(self.n)[s.w_block]
        # real blocks get a scalar g̃_i (times I for a repeated one): the (z, w) places of those diagonals
        self.real = [i for i, b in enumerate(s.blocks) if b.is_real] if use_g else []
        zr, wr, kr = [], [], []
        for k, i in enumerate(self.real):
            zs, ws = s.z_slice(i), s.w_slice(i)
            zr += list(range(zs.start, zs.stop))
            wr += list(range(ws.start, ws.stop))
            kr += [k] * (zs.stop - zs.start)
        self.zr, self.wr, self.kr = np.array(zr, int), np.array(wr, int), np.array(kr, int)
        self.Ik = (self.kr[:, None] == np.arange(len(self.real))[None, :]).astype(float)
        self.nx = self.n - 1  # the last block's d is fixed to 1 (the bound is scale invariant)

    def unpack(self, z):
        x = np.zeros(self.n)
        x[: self.nx] = z[: self.nx]
        g = np.zeros(self.n)
        g[self.real] = z[self.nx:]
        return x, g

    def value_grad(self, idx: np.ndarray, Z: np.ndarray):
        """``(β²_k, ∇β²_k)`` for the matrices ``idx`` at the rows of ``Z``."""
        M, n, nx = self.M[idx], self.n, self.nx
        x = np.zeros((len(idx), n))
        # the line search may try wild steps: keep e^x finite (the optimum is far inside this range)
        x[:, :nx] = np.clip(Z[:, :nx], -40.0, 40.0)
        dz, dw = np.exp(x[:, self.z_of]), np.exp(x[:, self.w_of])
        A = M * (dz[:, :, None] / dw[:, None, :])
        Ah = A.conj().transpose(0, 2, 1)
        H = Ah @ A
        if self.real:
            gt = Z[:, nx:][:, self.kr]  # g̃ at each real (z, w) place
            # + j(Aᴴ G̃ − G̃ᴴ A): G̃ is nonzero only at the real blocks' (z, w) places, so Aᴴ G̃ has only
            # the columns w, (Aᴴ)_{:, z} g̃; added in place (and its conjugate transpose) without forming G̃.
            Xw = 1j * Ah[:, :, self.zr] * gt[:, None, :]
            H[:, :, self.wr] += Xw
            H[:, self.wr, :] += Xw.conj().transpose(0, 2, 1)
        w, V = np.linalg.eigh(H)
        lam, v = w[:, -1], V[:, :, -1]
        u = (A @ v[:, :, None])[:, :, 0]
        Ahu = (Ah @ u[:, :, None])[:, :, 0]
        grad_x = 2.0 * (np.abs(u) ** 2 @ self.Iz - (np.conj(Ahu) * v).real @ self.Iw)
        grad = np.empty((len(idx), nx + len(self.real)))
        if self.real:
            y = np.zeros_like(u)
            y[:, self.zr] = gt * v[:, self.wr]
            Ahy = (Ah @ y[:, :, None])[:, :, 0]
            grad_x -= 2.0 * ((np.conj(u) * y).imag @ self.Iz - (np.conj(v) * Ahy).imag @ self.Iw)
            grad[:, nx:] = -2.0 * (np.conj(u[:, self.zr]) * v[:, self.wr]).imag @ self.Ik
        grad[:, :nx] = grad_x[:, :nx]
        return lam, grad

    def scalings(self, z) -> Scalings:
        x, g = self.unpack(z)
        d2 = np.exp(2 * x)
        gb = [g[i] * d2[i] for i in range(self.n)] if self.real else None
        return scalings_from_blocks(self.s, list(d2), gb if self.real else None)

    def start_from(self, sc: Scalings | None):
        z = np.zeros(self.nx + len(self.real))
        if sc is None:
            return z
        s = self.s
        d2 = np.array([max(float(np.real(np.mean(np.diag(sc.pw[s.w_slice(i), s.w_slice(i)])))), 1e-300)
                       for i in range(self.n)])
        x = 0.5 * np.log(d2)
        x -= x[-1]
        z[: self.nx] = x[: self.nx]
        if self.real and sc.g is not None:
            for k, i in enumerate(self.real):
                gi = float(np.real(np.mean(np.diag(sc.g[s.z_slice(i), s.w_slice(i)]))))
                z[self.nx + k] = gi / d2[i]  # g̃ = g/d², invariant under a common factor
        return z


def _bfgs_run(z, f, g, maxiter: int, ftol: float):
    """One BFGS minimisation from ``z`` (value ``f``, gradient ``g``) as a coroutine: it yields each trial
    point and is sent back ``(f, ∇f)`` there; its return value is the minimiser. Written as a coroutine so
    that :func:`bfgs_batch` can evaluate the trial points of many minimisations in one batched call."""
    n = z.size
    Hi = np.eye(n)
    small = 0
    for it in range(maxiter):
        p = -Hi @ g
        gp = float(g @ p)
        if not gp < 0.0:
            Hi = np.eye(n)
            p, gp = -g, -float(g @ g)
        if gp > -1e-300:
            break
        lo, hi, a = 0.0, np.inf, 1.0
        if it == 0:
            a = min(1.0, 1.0 / max(float(np.max(np.abs(g))), 1e-300))
        for _ in range(40):
            fn, gn = yield z + a * p
            if not fn <= f + 1e-4 * a * gp:
                hi = a
            elif float(gn @ p) < 0.9 * gp:
                lo = a
            else:
                break
            a = 0.5 * (lo + hi) if np.isfinite(hi) else 2.0 * a
        else:
            if lo > 0.0:  # Armijo holds at lo: take it, then stop (nothing better along p to rounding)
                fn, gn = yield z + lo * p
                if fn < f:
                    z = z + lo * p
            break
        sv, yv = a * p, gn - g
        small = small + 1 if f - fn <= ftol * abs(f) else 0
        z, f, g = z + sv, fn, gn
        if small >= 2:
            break
        sy = float(sv @ yv)
        if sy > 1e-300:
            if it == 0:
                Hi = np.eye(n) * (sy / float(yv @ yv))
            rho = 1.0 / sy
            Hy = Hi @ yv
            Hi = Hi - rho * (np.outer(sv, Hy) + np.outer(Hy, sv)) + (rho * rho * float(yv @ Hy) + rho) * np.outer(sv, sv)
    return z


def bfgs_batch(fg, Z0: np.ndarray, maxiter: int = 100, ftol: float = 1e-10) -> np.ndarray:
    r"""BFGS with a weak Wolfe line search (Armijo ``c₁ = 10⁻⁴``, curvature ``c₂ = 0.9``, bracketing by
    bisection and doubling), as Lewis and Overton use it on nonsmooth eigenvalue functions: it converges
    on the kinks where ``λ_max`` is multiple, where a strong Wolfe search stalls.

    Runs N independent minimisations in lockstep: ``fg(idx, Z)`` returns ``(f, ∇f)`` of problems ``idx`` at
    the rows of ``Z``, so one call evaluates the trial points of every problem still running (one batched
    eigensolver call for a whole frequency sweep instead of one small call per point). Each problem stops
    after ``maxiter`` iterations, when a step lowers ``f`` by less than ``ftol·|f|`` twice in a row, or when
    its line search cannot find a Wolfe point in 40 trials (the kink is resolved to rounding; the last
    Armijo point is kept). Written out because scipy's ``minimize`` costs more in overhead than the
    eigenvalue problems it would drive.
    """
    Z = np.array(Z0, float, copy=True)
    F, G = fg(np.arange(len(Z)), Z)
    runs, pending = {}, {}
    for i in range(len(Z)):
        runs[i] = _bfgs_run(Z[i].copy(), float(F[i]), np.array(G[i], float), maxiter, ftol)
        try:
            pending[i] = next(runs[i])
        except StopIteration as stop:
            Z[i] = stop.value
    while pending:
        idx = np.fromiter(pending, int, len(pending))
        Fn, Gn = fg(idx, np.array([pending[i] for i in idx]))
        for j, i in enumerate(idx):
            try:
                pending[i] = runs[i].send((float(Fn[j]), Gn[j]))
            except StopIteration as stop:
                Z[i] = stop.value
                del pending[i]
    return Z


def bfgs(fg, z0: np.ndarray, maxiter: int = 100, ftol: float = 1e-10) -> np.ndarray:
    """:func:`bfgs_batch` for one problem: ``fg(z)`` returns ``(f, ∇f)``."""
    def batched(idx, Z):
        f, g = fg(Z[0])
        return np.array([f], float), np.asarray(g, float)[None, :]

    return bfgs_batch(batched, np.asarray(z0, float)[None, :], maxiter, ftol)[0]


def smooth_scalings(M: np.ndarray, s: BlockStructure, start=None, *, use_g: bool = True,
                    maxiter: int | None = None):
    """BFGS minimiser of ``β²(x, g̃)`` from ``start`` (diagonal parts taken); returns structured scalings.
    ``M`` may be one p×m matrix (``start``: Scalings or None; returns Scalings) or an (N, p, m) stack
    (``start``: a sequence of N of them; returns a list), minimised in lockstep.
    ``maxiter`` defaults to ``max(100, 20·n)`` for n variables: on the kinks of λ_max BFGS converges only
    linearly, at a rate that slows with n (36 complex scalars needed ~400 iterations to 1e-7)."""
    single = np.ndim(M) == 2
    Ms = np.asarray(M)[None] if single else np.asarray(M)
    starts = [start] if single else (list(start) if start is not None else [None] * len(Ms))
    prob = _Eig(Ms, s, use_g and s.has_real)
    Z0 = np.array([prob.start_from(sc) for sc in starts]).reshape(len(Ms), -1)
    if Z0.shape[1] == 0:
        out = [prob.scalings(z) for z in Z0]
        return out[0] if single else out
    try:
        with np.errstate(all="ignore"):  # the line search may probe wild steps; we clip and re-check
            Z = bfgs_batch(prob.value_grad, Z0,
                           maxiter=max(100, 20 * Z0.shape[1]) if maxiter is None else maxiter)
        bad = ~np.all(np.isfinite(Z), axis=1)
        Z[bad] = Z0[bad]
    except (np.linalg.LinAlgError, ValueError, FloatingPointError):
        Z = Z0
    # keep the d's within a sane range (the SDP polish works in coordinates relative to them)
    Z[:, : prob.nx] = np.clip(Z[:, : prob.nx], -30, 30)
    out = [prob.scalings(z) for z in Z]
    return out[0] if single else out
