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
    def __init__(self, M: np.ndarray, s: BlockStructure, use_g: bool):
        self.M, self.s = M, s
        self.n = len(s)
        self.z_of = np.concatenate([[i] * b.cols for i, b in enumerate(s.blocks)]).astype(int)
        self.w_of = np.concatenate([[i] * b.rows for i, b in enumerate(s.blocks)]).astype(int)
        # real blocks get a scalar g̃_i (times I for a repeated one): the (z, w) places of those diagonals
        self.real = [i for i, b in enumerate(s.blocks) if b.is_real] if use_g else []
        zr, wr, kr = [], [], []
        for k, i in enumerate(self.real):
            zs, ws = s.z_slice(i), s.w_slice(i)
            zr += list(range(zs.start, zs.stop))
            wr += list(range(ws.start, ws.stop))
            kr += [k] * (zs.stop - zs.start)
        self.zr, self.wr, self.kr = np.array(zr, int), np.array(wr, int), np.array(kr, int)
        self.nx = self.n - 1  # the last block's d is fixed to 1 (the bound is scale invariant)

    def unpack(self, z):
        x = np.zeros(self.n)
        x[: self.nx] = z[: self.nx]
        g = np.zeros(self.n)
        g[self.real] = z[self.nx:]
        return x, g

    def value_grad(self, z):
        M, n = self.M, self.n
        x = np.zeros(n)
        # the line search may try wild steps: keep e^x finite (the optimum is far inside this range)
        x[: self.nx] = np.clip(z[: self.nx], -40.0, 40.0)
        dz, dw = np.exp(x[self.z_of]), np.exp(x[self.w_of])
        A = (dz[:, None] * M) / dw[None, :]
        H = A.conj().T @ A
        gt = z[self.nx:]
        if self.real:
            Gt = np.zeros_like(M)
            Gt[self.zr, self.wr] = gt[self.kr]
            X = A.conj().T @ Gt
            H = H + 1j * (X - X.conj().T)
        w, V = np.linalg.eigh(H)
        lam, v = float(w[-1]), V[:, -1]
        u = A @ v
        Ahu = A.conj().T @ u
        t1 = np.bincount(self.z_of, np.abs(u) ** 2, minlength=n)
        t2 = np.bincount(self.w_of, (np.conj(Ahu) * v).real, minlength=n)
        grad_x = 2.0 * (t1 - t2)
        grad = np.empty(self.nx + len(self.real))
        if self.real:
            y = Gt @ v
            Ahy = A.conj().T @ y
            t3 = np.bincount(self.z_of, (np.conj(u) * y).imag, minlength=n)
            t4 = np.bincount(self.w_of, (np.conj(v) * Ahy).imag, minlength=n)
            grad_x -= 2.0 * (t3 - t4)
            grad[self.nx:] = -2.0 * np.bincount(self.kr, (np.conj(u[self.zr]) * v[self.wr]).imag,
                                                minlength=len(self.real))
        grad[: self.nx] = grad_x[: self.nx]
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


def bfgs(fg, z0: np.ndarray, maxiter: int = 100, ftol: float = 1e-10) -> np.ndarray:
    r"""BFGS with a weak Wolfe line search (Armijo ``c₁ = 10⁻⁴``, curvature ``c₂ = 0.9``, bracketing by
    bisection and doubling), as Lewis and Overton use it on nonsmooth eigenvalue functions: it converges
    on the kinks where ``λ_max`` is multiple, where a strong Wolfe search stalls. Stops after ``maxiter``
    iterations, when a step lowers ``f`` by less than ``ftol·|f|`` twice in a row, or when the line search
    cannot find a Wolfe point (the kink is resolved to rounding). Written out here because scipy's
    ``minimize`` costs more in overhead than the 15×15 eigenvalue problems it would drive.
    """
    z = np.asarray(z0, float).copy()
    f, g = fg(z)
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
            fn, gn = fg(z + a * p)
            if not fn <= f + 1e-4 * a * gp:
                hi = a
            elif float(gn @ p) < 0.9 * gp:
                lo = a
            else:
                break
            a = 0.5 * (lo + hi) if np.isfinite(hi) else 2.0 * a
        else:
            if lo > 0.0:  # Armijo holds at lo: take it, then stop (nothing better along p to rounding)
                fn, gn = fg(z + lo * p)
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


def smooth_scalings(M: np.ndarray, s: BlockStructure, start: Scalings | None = None, *, use_g: bool = True,
                    maxiter: int | None = None) -> Scalings:
    """BFGS minimiser of ``β²(x, g̃)`` from ``start`` (diagonal parts taken); returns structured scalings.
    ``maxiter`` defaults to ``max(100, 20·n)`` for n variables: on the kinks of λ_max BFGS converges only
    linearly, at a rate that slows with n (36 complex scalars needed ~400 iterations to 1e-7)."""
    prob = _Eig(M, s, use_g and s.has_real)
    z0 = prob.start_from(start)
    if z0.size == 0:
        return prob.scalings(z0)
    try:
        with np.errstate(all="ignore"):  # the line search may probe wild steps; we clip and re-check
            z = bfgs(prob.value_grad, z0, maxiter=max(100, 20 * z0.size) if maxiter is None else maxiter)
        z = z if np.all(np.isfinite(z)) else z0
    except (np.linalg.LinAlgError, ValueError, FloatingPointError):
        z = z0
    # keep the d's within a sane range (the SDP polish works in coordinates relative to them)
    z[: prob.nx] = np.clip(z[: prob.nx], -30, 30)
    return prob.scalings(z)
