r"""D-scalings of D-K iteration: per-block ``d_i(ω)`` from the μ upper bound certificates
(:func:`block_scalings`), their rational fits with the order chosen per block (:func:`fit_scalings`, on
:func:`~mubounds.synthesis.dscale_fit.fit_magnitude`) and the D-scaled plant ``D_L P D_R⁻¹``
(:func:`scaled_plant`). The algorithm is described in :mod:`mubounds.synthesis.dk`.
"""

from __future__ import annotations

import math

import control
import numpy as np

from ..errors import MuInputError
from ..structure import BlockStructure, as_structure, complex_scalar
from .dscale_fit import MagnitudeFit, _log_mag, fit_magnitude

__all__ = ["block_scalings", "fit_scalings", "scaled_plant"]

#: d-ratio clip: keeps log|d| finite when a certificate drives a block's scaling to (numerical) zero.
_D_CLIP = 1e8


def _dk_structure(blk) -> BlockStructure:
    s = as_structure(blk)
    blocks = []
    for b in s.blocks:
        if b.kind == "real":
            b = complex_scalar(b.rows)
        if b.kind == "complex" and b.rows > 1:
            raise MuInputError("dk_iteration: repeated scalar blocks [r, 0] with r > 1 need matrix D-scalings "
                               "and are not supported")
        blocks.append(b)
    if len(blocks) < 2:
        raise MuInputError("dk_iteration needs at least two blocks (nothing to scale with one)")
    return BlockStructure(blocks)


def block_scalings(bounds, blk) -> np.ndarray:
    """Per-point, per-block ``d_i`` (nω × nblocks) from a :func:`mu_upper` stack (``P = D²`` certificates),
    normalised by the last block's d and clipped to ``[1e-8, 1e8]``. The last column is 1."""
    s = as_structure(blk)
    out = np.empty((len(bounds), len(s)))
    for k, pt in enumerate(bounds):
        pw = np.real(np.diag(pt.scalings.pw))
        d = np.array([math.sqrt(max(float(np.mean(pw[s.w_slice(i)])), 0.0)) for i in range(len(s))])
        ref = d[-1]
        if not ref > 0:
            ref = max(float(np.max(d)), 1e-300) / _D_CLIP
        out[k] = np.clip(d / ref, 1.0 / _D_CLIP, _D_CLIP)
    return out


def _scaled_sigma(H, s: BlockStructure, dmag) -> np.ndarray:
    """``σ̄(D M D⁻¹)`` per point for magnitudes ``dmag`` (nω × nblocks)."""
    dz = np.concatenate([np.repeat(dmag[:, [i]], b.cols, axis=1) for i, b in enumerate(s.blocks)], axis=1)
    dw = np.concatenate([np.repeat(dmag[:, [i]], b.rows, axis=1) for i, b in enumerate(s.blocks)], axis=1)
    return np.linalg.svd(dz[:, :, None] * H / dw[:, None, :], compute_uv=False)[:, 0]


def _theta_of(fits):
    return [np.concatenate([[math.log(f.gain)], np.log(f.zeros), np.log(f.poles)]) for f in fits]


def _fits_of(thetas, omega, d, weight):
    out = []
    for i, th in enumerate(thetas):
        n = (th.size - 1) // 2
        err = _log_mag(th[0], th[1:n + 1], th[n + 1:], omega) - np.log(d[:, i])
        out.append(MagnitudeFit(gain=float(np.exp(th[0])), zeros=np.exp(th[1:n + 1]), poles=np.exp(th[n + 1:]),
                                max_log_error=float(np.max(np.abs(err))),
                                weighted_rms=float(np.sqrt(np.sum(weight * err ** 2) / np.sum(weight))),
                                omega=omega, mag=d[:, i], weight=weight))
    return out


def _refine(H, s: BlockStructure, omega, thetas, bounds, q_schedule, max_iter, target):
    r"""Adjust all fit parameters jointly to lower ``max_ω σ̄(D̂ H D̂⁻¹)(ω) / target(ω)`` (smooth surrogate:
    the log-sum-exp ``(1/q) ln Σ_{ω,k} (σ_k(ω)/target(ω))^q`` over all singular values at all points, for
    increasing q). Returns the parameters and the exact peak ratio they give (never worse than the start)."""
    from scipy.optimize import minimize

    nb = len(thetas)
    sizes = [th.size for th in thetas]
    offs = np.concatenate([[0], np.cumsum(sizes)]).astype(int)
    zidx = [np.arange(s.p)[s.z_slice(i)] for i in range(len(s))]
    widx = [np.arange(s.m)[s.w_slice(i)] for i in range(len(s))]
    w2 = omega[:, None] ** 2

    def logd(th):
        x = np.zeros((omega.size, len(s)))
        for i in range(nb):
            t = th[offs[i]:offs[i + 1]]
            n = (t.size - 1) // 2
            x[:, i] = _log_mag(t[0], t[1:n + 1], t[n + 1:], omega)
        return x

    def scaled(x):
        xz = np.concatenate([np.repeat(x[:, [i]], b.cols, axis=1) for i, b in enumerate(s.blocks)], axis=1)
        xw = np.concatenate([np.repeat(x[:, [i]], b.rows, axis=1) for i, b in enumerate(s.blocks)], axis=1)
        return np.exp(xz)[:, :, None] * H * np.exp(-xw)[:, None, :]

    lt = np.log(target)[:, None]

    def peak(th):
        return float(np.max(np.linalg.svd(scaled(logd(th)), compute_uv=False)[:, 0] / target))

    def fun(th, q):
        x = logd(th)
        u, sv, vh = np.linalg.svd(scaled(x), full_matrices=False)
        ls = np.log(np.maximum(sv, 1e-300)) - lt
        top = np.max(ls)
        e = np.exp(q * (ls - top))
        tot = np.sum(e)
        f = top + math.log(tot) / q
        pi = e / tot                                       # (nω, k)
        au = np.abs(u) ** 2                                # (nω, p, k)
        av = np.abs(vh) ** 2                               # (nω, k, m)
        gx = np.zeros((omega.size, len(s)))
        for i in range(nb):
            dz = np.sum(au[:, zidx[i], :], axis=1)         # (nω, k)
            dw = np.sum(av[:, :, widx[i]], axis=2)         # (nω, k)
            gx[:, i] = np.sum(pi * (dz - dw), axis=1)
        g = np.zeros_like(th)
        for i in range(nb):
            t = th[offs[i]:offs[i + 1]]
            n = (t.size - 1) // 2
            ez, ep = np.exp(2 * t[1:n + 1]), np.exp(2 * t[n + 1:])
            g[offs[i]] = np.sum(gx[:, i])
            if n:
                g[offs[i] + 1:offs[i] + 1 + n] = gx[:, i] @ (ez / (w2 + ez))
                g[offs[i] + 1 + n:offs[i + 1]] = -(gx[:, i] @ (ep / (w2 + ep)))
        return f, g

    th = np.concatenate(thetas)
    best_th, best_pk = th.copy(), peak(th)
    bnds = []
    for t in thetas:
        n = (t.size - 1) // 2
        bnds += [(None, None)] + [bounds] * (2 * n)
    for q in q_schedule:
        sol = minimize(fun, th, args=(q,), jac=True, method="L-BFGS-B", bounds=bnds,
                       options={"maxiter": max_iter, "ftol": 1e-12, "gtol": 1e-9})
        th = sol.x
        pk = peak(th)
        if pk < best_pk:
            best_th, best_pk = th.copy(), pk
    return [best_th[offs[i]:offs[i + 1]].copy() for i in range(nb)], best_pk


def fit_scalings(H, blk, omega, d, mu, fit_orders=(0, 1, 2, 3, 4), *, order_tol: float = 0.02,
                 weight_power: float = 2.0, weight_floor: float = 0.02, starts: int = 3, seed: int = 0,
                 refine: bool = True, q_schedule=(20.0, 80.0, 300.0), refine_iter: int = 150,
                 root_range: float = 10.0, target_floor: float = 0.3):
    r"""Fit every block's ``d_i(ω)`` (all blocks but the last, which is the reference) and choose orders.

    ``H`` (nω, p, m) is the closed loop on ``omega``, ``d`` the per-block scalings of :func:`block_scalings`,
    ``mu`` the pointwise upper bound.

    1. For every block and order in ``fit_orders`` a :func:`fit_magnitude` fit of ``d_i`` with weight
       ``(μ(ω)/max μ)^weight_power + weight_floor`` (log least squares).
    2. With ``refine`` the parameters of all blocks are then adjusted *jointly* to lower what the K-step
       will see: the ratio ``max_ω σ̄(D̂(jω) H D̂(jω)⁻¹) / t(ω)`` with ``t = max(μ, target_floor·max μ)``
       (a smooth log-sum-exp surrogate over all singular values, analytic gradient, L-BFGS-B, the roots
       kept in the fit's range). The ratio, not the peak alone: the K-step can only trade between
       frequencies if the scaled curve hugs μ(ω) everywhere that matters; the pointwise optimal D is often
       not unique and has kinks that low orders cannot follow, while the ratio only cares about the
       achieved σ̄.
    3. Orders: all blocks start at the highest order; each block in turn steps its order down while the
       (refined) ratio stays ≤ ``(1 + order_tol)·max(1, ratio with all orders highest)``; a last refinement
       with the full ``q_schedule`` polishes the chosen fits.

    Returns ``(fits, fit_peak, fit_ratio)``: one :class:`MagnitudeFit` per block but the last (errors
    measured against ``d``), the peak ``max_ω σ̄(D̂ H D̂⁻¹)`` with the chosen fits and the ratio above.
    """
    s = as_structure(blk)
    H = np.asarray(H)
    omega = np.asarray(omega, float)
    orders = sorted({int(o) for o in fit_orders})
    if not orders or orders[0] < 0:
        raise MuInputError(f"fit_orders must be non-negative integers, got {fit_orders!r}")
    mu = np.asarray(mu, float)
    weight = (mu / np.max(mu)) ** weight_power + weight_floor
    weight = weight / np.max(weight)
    nb = len(s) - 1
    ls = [[fit_magnitude(omega, d[:, i], n, weight, starts=starts, seed=seed + 97 * i + n,
                         root_range=root_range) for n in orders] for i in range(nb)]
    rbounds = (math.log(omega.min() / root_range), math.log(omega.max() * root_range))

    target = np.maximum(mu, target_floor * np.max(mu))

    def evaluate(thetas, final=True):
        if refine:
            qs = q_schedule if final else q_schedule[-1:]
            return _refine(H, s, omega, thetas, rbounds, qs, refine_iter if final else refine_iter // 2,
                           target)
        x = np.ones((omega.size, len(s)))
        for i, f in enumerate(_fits_of(thetas, omega, d, weight)):
            x[:, i] = f.magnitude(omega)
        return thetas, float(np.max(_scaled_sigma(H, s, x) / target))

    choice = [len(orders) - 1] * nb
    thetas, ratio = evaluate(_theta_of([ls[i][-1] for i in range(nb)]))
    limit = max(1.0, ratio) * (1.0 + order_tol)
    for i in range(nb):
        for j in range(len(orders) - 2, -1, -1):   # step the order down while the ratio allows it
            trial = list(thetas)
            trial[i] = _theta_of([ls[i][j]])[0]
            th2, r2 = evaluate(trial, final=False)
            if r2 > limit:
                break
            thetas, ratio, choice[i] = th2, r2, j
    if refine:
        thetas, ratio = evaluate(thetas)
    fits = _fits_of(thetas, omega, d, weight)
    x = np.ones((omega.size, len(s)))
    for i, f in enumerate(fits):
        x[:, i] = f.magnitude(omega)
    return fits, float(np.max(_scaled_sigma(H, s, x))), ratio


def _diag_system(entries) -> control.StateSpace:
    """Block-diagonal SISO entries (each a StateSpace, or None for a unit gain) as one square system."""
    sys_list = [e if e is not None else control.ss([], [], [], [[1.0]]) for e in entries]
    n = sum(e.nstates for e in sys_list)
    k = len(sys_list)
    a = np.zeros((n, n)); b = np.zeros((n, k)); c = np.zeros((k, n)); d = np.zeros((k, k))
    o = 0
    for i, e in enumerate(sys_list):
        ns = e.nstates
        if ns:
            a[o:o + ns, o:o + ns] = e.A
            b[o:o + ns, i:i + 1] = e.B
            c[i:i + 1, o:o + ns] = e.C
        d[i, i] = float(np.asarray(e.D).ravel()[0])
        o += ns
    return control.ss(a, b, c, d)


def scaled_plant(plant: control.StateSpace, blk, nmeas: int, ncon: int, fits) -> control.StateSpace:
    r"""``D_L P D_R⁻¹`` for the fitted scalings ``fits`` (one :class:`MagnitudeFit` per block but the last;
    the last block and the measurement / control channels are unscaled)."""
    s = as_structure(blk)
    if len(fits) != len(s) - 1:
        raise MuInputError(f"need {len(s) - 1} fits (all blocks but the last), got {len(fits)}")
    left, right = [], []
    for i, b in enumerate(s.blocks):
        f = fits[i] if i < len(fits) else None
        left += [None if f is None else f.system()] * b.cols
        right += [None if f is None else f.inverse()] * b.rows
    left += [None] * nmeas
    right += [None] * ncon
    DL, DR = _diag_system(left), _diag_system(right)
    Ps = DL * plant * DR
    return control.ss(Ps.A, Ps.B, Ps.C, Ps.D, name=f"{plant.name}_scaled")
