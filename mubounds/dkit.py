r"""D-K iteration (complex μ-synthesis) and the rational D-scaling fits it needs.

The generalised plant ``P`` maps ``[w; u] → [z; y]`` (the last ``nmeas`` outputs are the measurements, the
last ``ncon`` inputs the controls); ``w``/``z`` carry the channels of a block structure ``blk`` (μ-Tools rows:
the uncertainty blocks and, last, a full performance block). D-K alternates

* **K-step**: a fixed-γ H∞ synthesis (:func:`~mubounds.hinf.hinfsyn_bisect`, SLICOT ``SB10FD``, every γ
  verified) on the D-scaled plant ``D_L P D_R⁻¹`` with ``D_L = diag(d_1 I, …, d_n I, I_y)`` on the outputs
  and ``D_R⁻¹ = diag(d_1⁻¹ I, …, d_n⁻¹ I, I_u)`` on the inputs (identity on the measurement and control
  channels, so the controller of the scaled plant is a controller of ``P``). The γ optimum is bracketed to
  ``gamma_tol`` (relative) and the controller is synthesised ``gamma_margin`` (1 %) above it: near-optimal
  central controllers are numerically ill-conditioned (docs/decisions/0008).
* **D-step**: the complex μ upper bound :func:`~mubounds.upper.mu_upper` of the closed loop on a frequency
  grid gives per-block scalings ``d_i(ω)`` (``P = D²`` from the certificate), normalised by the last
  block's ``d`` (the performance block is the reference, d ≡ 1). Each ``d_i(ω)`` is fitted by a stable,
  minimum-phase rational ``d_i(s)`` (:func:`fit_magnitude`), the fit order being chosen per block as the
  smallest in ``fit_orders`` that keeps ``max_ω σ̄(D̂(jω) M(jω) D̂(jω)⁻¹)`` within ``order_tol`` of what the
  best fits give (``D̂`` commutes with Δ, so only ``|d_i(jω)|`` matters for that test).

Convergence is not monotone (fit errors, the γ margin, ill-conditioning), so the *best* iterate by the
evaluated peak μ is returned, not the last one. The first iterate (``D = I``) is the H∞ design on the
whole plant.

Real scalar blocks are treated as complex scalars in the synthesis (complex D-K; μ with the real structure
is the analysis' business). Repeated scalar blocks ``[r, 0]`` with ``r > 1`` would need matrix-valued D
fits and are not supported.

Nothing here knows about any particular plant.
"""

from __future__ import annotations

import math
import sys
import time
import warnings
from dataclasses import dataclass, field

import control
import numpy as np
from scipy.optimize import least_squares

from .upper import mu_upper
from .errors import MuInputError, MuSolverWarning
from .hinf import (PEAK_RTOL, HinfSynthesisError, default_omega, frequency_response,
                   hinf_fixed_gamma, hinfsyn_bisect, lower_lft, peak_gain)
from .structure import BlockStructure, as_structure, complex_scalar

__all__ = [
    "MagnitudeFit", "fit_magnitude", "DKRecord", "DKResult", "ReductionStep", "dk_iteration",
    "block_scalings", "fit_scalings", "scaled_plant", "reduce_controller", "balanced_truncation",
]

#: d-ratio clip: keeps log|d| finite when a certificate drives a block's scaling to (numerical) zero.
_D_CLIP = 1e8


# ==================================================================================================
# magnitude fitting

@dataclass(frozen=True)
class MagnitudeFit:
    r"""A stable, minimum-phase SISO fit ``d(s) = gain · ∏ (s + zeros_i) / ∏ (s + poles_i)``.

    ``zeros`` and ``poles`` are positive reals (the roots sit at ``−zeros``, ``−poles``), so ``d`` and ``1/d``
    are stable and minimum phase by construction. ``max_log_error`` is ``max_ω |ln|d(jω)| − ln mag|`` over
    the fitted data (``exp(max_log_error) − 1`` is the worst relative magnitude error), ``weighted_rms`` the
    weighted RMS of the same log error (the least-squares objective).
    """

    gain: float
    zeros: np.ndarray
    poles: np.ndarray
    max_log_error: float
    weighted_rms: float
    omega: np.ndarray = field(repr=False)
    mag: np.ndarray = field(repr=False)
    weight: np.ndarray = field(repr=False)

    @property
    def order(self) -> int:
        return int(self.poles.size)

    @property
    def max_rel_error(self) -> float:
        """Worst relative magnitude error over the data, ``exp(max_log_error) − 1``."""
        return math.expm1(self.max_log_error)

    def magnitude(self, omega) -> np.ndarray:
        """``|d(jω)|``."""
        return np.exp(_log_mag(np.log(self.gain), np.log(self.zeros), np.log(self.poles),
                               np.asarray(omega, float)))

    def response(self, omega) -> np.ndarray:
        """``d(jω)`` (complex)."""
        s = 1j * np.asarray(omega, float)
        out = np.full(s.shape, self.gain, dtype=complex)
        for z, p in zip(self.zeros, self.poles):
            out *= (s + z) / (s + p)
        return out

    def system(self) -> control.StateSpace:
        """``d(s)`` as a cascade of first-order sections (well conditioned for roots spread over decades)."""
        return _cascade(self.gain, self.zeros, self.poles)

    def inverse(self) -> control.StateSpace:
        """``1/d(s)`` (also stable: the zeros of d are in the open left half plane)."""
        return _cascade(1.0 / self.gain, self.poles, self.zeros)

    def transfer_function(self) -> control.TransferFunction:
        num = self.gain * np.poly(-self.zeros) if self.order else np.array([self.gain])
        den = np.poly(-self.poles) if self.order else np.array([1.0])
        return control.tf(np.real(num), np.real(den))


def _log_mag(logk, logz, logp, omega):
    w2 = omega[:, None] ** 2
    return (logk + 0.5 * np.sum(np.log(w2 + np.exp(2 * logz)[None, :]), axis=1)
            - 0.5 * np.sum(np.log(w2 + np.exp(2 * logp)[None, :]), axis=1))


def _cascade(gain, zeros, poles) -> control.StateSpace:
    """``gain · ∏ (s + z_i)/(s + p_i)``; section i: ``1 + (z_i − p_i)/(s + p_i)``, B and C balanced."""
    n = len(poles)
    if n == 0:
        return control.ss(np.zeros((0, 0)), np.zeros((0, 1)), np.zeros((1, 0)), [[gain]])
    zeros, poles = np.sort(np.asarray(zeros, float)), np.sort(np.asarray(poles, float))
    g = abs(gain) ** (1.0 / n)
    sgn = math.copysign(1.0, gain)
    a = np.zeros((n, n)); b = np.zeros((n, 1)); c = np.zeros((1, n)); d = 1.0
    # cascade: u → section 0 → section 1 → … ; y_k = c_k x_k + g u_k, u_{k+1} = y_k
    cb, cc = [], []
    for z, p in zip(zeros, poles):
        r = g * (z - p)
        s = math.sqrt(abs(r)) if r != 0 else 1.0
        cb.append(s); cc.append(r / s)
    # state equation of section k: x_k' = −p_k x_k + b_k u_k, with u_k = Σ_{j<k} (∏_{j<l<k} g) c_j x_j + g^k u
    for k in range(n):
        a[k, k] = -poles[k]
        for j in range(k):
            a[k, j] = cb[k] * cc[j] * g ** (k - 1 - j)
        b[k, 0] = cb[k] * g ** k
    for j in range(n):
        c[0, j] = cc[j] * g ** (n - 1 - j)
    d = g ** n
    return control.ss(a, b, sgn * c, [[sgn * d]])


def fit_magnitude(omega, mag, order: int, weight=None, *, starts: int = 4, seed: int = 0,
                  root_range: float = 10.0, max_nfev: int = 200) -> MagnitudeFit:
    r"""Fit ``|d(jω)| ≈ mag`` by ``d(s) = k ∏_{i≤order} (s + z_i)/(s + p_i)`` with ``k, z_i, p_i > 0``.

    Weighted nonlinear least squares on ``ln|d(jω)| − ln mag`` (``scipy.optimize.least_squares`` with the
    analytic Jacobian) over ``θ = (ln k, ln z, ln p)``: the exponential parametrisation keeps the fit and its
    inverse stable and minimum phase by construction. The roots are confined to
    ``[min ω / root_range, max ω · root_range]``. Starts: the best fit of order ``order − 1`` with a
    cancelling pole-zero pair added at several frequencies (so a higher order never fits worse), a
    log-spaced pattern, and ``starts`` random ones (``numpy.random.default_rng(seed)``); the best is kept.

    ``weight`` (≥ 0, per point; default uniform) says where the fit matters, e.g. near the μ peak.
    Returns a :class:`MagnitudeFit`.
    """
    omega = np.asarray(omega, float).ravel()
    mag = np.asarray(mag, float).ravel()
    if omega.shape != mag.shape or omega.size == 0:
        raise MuInputError("omega and mag must be non-empty arrays of the same length")
    if np.any(omega <= 0) or not np.all(np.isfinite(omega)):
        raise MuInputError("omega must be positive and finite (rad/s)")
    if np.any(mag <= 0) or not np.all(np.isfinite(mag)):
        raise MuInputError("mag must be positive and finite")
    if isinstance(order, bool) or not isinstance(order, (int, np.integer)) or order < 0:
        raise MuInputError(f"order must be a non-negative integer, got {order!r}")
    w = np.ones_like(omega) if weight is None else np.asarray(weight, float).ravel()
    if w.shape != omega.shape or np.any(w < 0) or not np.all(np.isfinite(w)) or not np.any(w > 0):
        raise MuInputError("weight must be non-negative, finite, not all zero, one per frequency")
    w = w / np.max(w)
    y = np.log(mag)
    rng = np.random.default_rng(seed)
    lo, hi = math.log(omega.min() / root_range), math.log(omega.max() * root_range)
    best = _fit_order0(y, w)
    for n in range(1, int(order) + 1):
        best = _fit_order(omega, y, w, n, best, lo, hi, rng, starts, max_nfev)
    logk, logz, logp = best
    err = _log_mag(logk, logz, logp, omega) - y
    return MagnitudeFit(gain=float(np.exp(logk)), zeros=np.exp(logz), poles=np.exp(logp),
                        max_log_error=float(np.max(np.abs(err))),
                        weighted_rms=float(np.sqrt(np.sum(w * err ** 2) / np.sum(w))),
                        omega=omega, mag=mag, weight=w)


def _fit_order0(y, w):
    return float(np.sum(w * y) / np.sum(w)), np.zeros(0), np.zeros(0)


def _fit_order(omega, y, w, n, prev, lo, hi, rng, starts, max_nfev):
    sw = np.sqrt(w)
    w2 = omega[:, None] ** 2

    def resid(th):
        return sw * (_log_mag(th[0], th[1:n + 1], th[n + 1:], omega) - y)

    def jac(th):
        ez, ep = np.exp(2 * th[1:n + 1]), np.exp(2 * th[n + 1:])
        j = np.empty((omega.size, 2 * n + 1))
        j[:, 0] = sw
        j[:, 1:n + 1] = sw[:, None] * ez / (w2 + ez)
        j[:, n + 1:] = -sw[:, None] * ep / (w2 + ep)
        return j

    eps = 1e-6
    lb = np.concatenate([[-np.inf], np.full(2 * n, lo)])
    ub = np.concatenate([[np.inf], np.full(2 * n, hi)])
    guesses = []
    pk, pz, pp = prev
    # previous fit + a cancelling pair at several places
    for x in np.linspace(lo + 0.15 * (hi - lo), hi - 0.15 * (hi - lo), 4):
        guesses.append(np.concatenate([[pk], pz, [x + 0.05], pp, [x - 0.05]]))
    # log-spaced pattern: alternating zeros and poles over the range
    grid = np.linspace(lo + 0.1 * (hi - lo), hi - 0.1 * (hi - lo), 2 * n)
    guesses.append(np.concatenate([[np.mean(y)], grid[0::2], grid[1::2]]))
    guesses.append(np.concatenate([[np.mean(y)], grid[1::2], grid[0::2]]))
    for _ in range(starts):
        guesses.append(np.concatenate([[np.mean(y)], rng.uniform(lo, hi, 2 * n)]))
    best, best_cost = None, math.inf
    for g in guesses:
        g = np.clip(g, lb + eps, ub - eps)
        try:
            sol = least_squares(resid, g, jac=jac, bounds=(lb, ub), method="trf", max_nfev=max_nfev,
                                x_scale=1.0, xtol=1e-10, ftol=1e-12, gtol=1e-10)
        except (ValueError, np.linalg.LinAlgError):  # pragma: no cover - defensive
            continue
        cost = float(np.sum(sol.fun ** 2))
        if cost < best_cost:
            best, best_cost = sol.x, cost
    if best is None:  # pragma: no cover - defensive
        best = guesses[0]
    return float(best[0]), np.asarray(best[1:n + 1]), np.asarray(best[n + 1:])


# ==================================================================================================
# scalings, scaled plant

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


# ==================================================================================================
# K-step

def _accept(P, nmeas, ncon, gamma, hinf_omega):
    """SB10FD at γ plus the acceptance test of :func:`hinfsyn_bisect`; returns (K, peak) or None."""
    try:
        K = hinf_fixed_gamma(P, nmeas, ncon, gamma)
    except HinfSynthesisError:
        return None
    cl = lower_lft(P, K)
    if cl.nstates and not np.max(np.linalg.eigvals(cl.A).real) < 0:
        return None
    pk, _ = peak_gain(cl, hinf_omega)
    return (K, pk) if pk <= (1 + PEAK_RTOL) * gamma else None


def _k_step(P, nmeas, ncon, guess, *, gamma_tol, gamma_margin, hinf_omega, log):
    """Bracket the verified γ optimum to ``gamma_tol`` (relative) around ``guess`` and synthesise
    ``gamma_margin`` above it. Returns (K, gamma_synthesised, gamma_optimum_estimate, HinfResult)."""
    if guess is None:  # no estimate: coarse search first
        res = hinfsyn_bisect(P, nmeas, ncon, 0.0, 10.0, tol=2.5, omega=hinf_omega)
        guess = res.gamma
        lo = res.gamma_lower
    else:
        lo = 0.6 * guess
    gmin, gmax = max(lo, 1e-6), max(1.02 * guess, 1.02 * lo + 1e-9)
    for _ in range(8):
        res = hinfsyn_bisect(P, nmeas, ncon, gmin, gmax, tol=gamma_tol * gmax, omega=hinf_omega)
        if res.gamma > gmin or gmin <= 1e-6:
            break
        gmax, gmin = gmin * 1.001, gmin * 0.5  # the whole bracket was feasible: look lower
    g_opt = res.gamma
    target = max(res.gamma, (1.0 + gamma_margin) * res.gamma_lower) if res.gamma_lower > 0 else res.gamma
    K, g_syn = res.controller, res.gamma
    if target > res.gamma * (1 + 1e-9):
        acc = _accept(P, nmeas, ncon, target, hinf_omega)
        if acc is not None:
            K, g_syn = acc[0], target
    log(f"    K-step: gamma in ({res.gamma_lower:.5g}, {res.gamma:.5g}] after {len(res.log)} tests; "
        f"synthesised at {g_syn:.5g}")
    return K, g_syn, g_opt, res


# ==================================================================================================
# reduction

@dataclass(frozen=True)
class ReductionStep:
    """Balanced truncation of a controller to ``order`` states and its effect on the peak μ upper bound
    (``mu_peak`` is ``inf`` when the reduced controller does not stabilise the plant)."""

    order: int
    mu_peak: float
    mu_peak_frequency: float
    stable: bool
    controller: control.StateSpace = field(repr=False)


def balanced_truncation(K: control.StateSpace, order: int) -> control.StateSpace:
    """Balanced truncation of ``K`` to ``order`` states (SLICOT ``AB09MD``/``AB09AD`` through
    ``control.balred``; an unstable part is kept whole, so the result may have more states than asked).
    Channel names are kept."""
    if order >= K.nstates:
        return K
    Kr = control.balred(K, order, method="truncate")
    return control.ss(Kr.A, Kr.B, Kr.C, Kr.D, inputs=list(K.input_labels), outputs=list(K.output_labels),
                      name=f"{K.name}_r{Kr.nstates}")


def reduce_controller(plant, K, blk, nmeas, ncon, omega, orders, *, mu_method="lmi", mu_options=None,
                      verbose=True, keep_real: bool = False) -> tuple[ReductionStep, ...]:
    """Balanced truncation of ``K`` to each of ``orders`` and the peak μ upper bound of the closed loop
    with ``plant`` on ``omega``: complex μ (``blk`` with real blocks complexified), or with ``keep_real``
    the mixed μ of ``blk`` as given (for D,G-K designs)."""
    s = as_structure(blk) if keep_real else _dk_structure(blk)
    out = []
    for n in orders:
        try:
            Kr = balanced_truncation(K, int(n))
        except Exception as exc:  # noqa: BLE001 - SLICOT errors: report and go on
            _say(verbose, f"    reduction to {n}: failed ({exc})")
            continue
        mu, _, wk, stable = _evaluate(plant, Kr, s, omega, mu_method, mu_options or {})
        out.append(ReductionStep(int(Kr.nstates), float(np.max(mu)) if stable else math.inf,
                                 wk, stable, Kr))
        _say(verbose, f"    reduced to {Kr.nstates:3d} states: peak mu {out[-1].mu_peak:.4f}"
                      f"{'' if stable else ' (UNSTABLE closed loop)'}")
    return tuple(out)


# ==================================================================================================
# the iteration

@dataclass(frozen=True)
class DKRecord:
    """One D-K iterate. ``gamma`` is the γ the controller was synthesised at (``gamma_opt`` the smallest
    verified one), ``mu_peak`` the evaluated peak complex μ upper bound of ``F_l(P, K)`` on the D-step grid
    (at ``mu_peak_frequency``), ``fit_orders`` the D-fit orders used to build the scaled plant (empty for
    the first, unscaled iterate) and ``fit_peak`` the peak ``σ̄(D̂ M D̂⁻¹)`` that the chosen fits give with
    the previous controller (what γ can at best improve on). ``seconds`` covers D-fit + K-step + evaluation."""

    iteration: int
    gamma: float
    gamma_opt: float
    mu_peak: float
    mu_peak_frequency: float
    order: int
    fit_orders: tuple[int, ...]
    fit_peak: float
    seconds: float
    mu_warnings: int = 0

    def as_dict(self) -> dict:
        return {"iteration": self.iteration, "gamma": self.gamma, "gamma_opt": self.gamma_opt,
                "mu_peak": self.mu_peak, "mu_peak_frequency": self.mu_peak_frequency, "order": self.order,
                "fit_orders": list(self.fit_orders), "fit_peak": self.fit_peak, "seconds": self.seconds,
                "mu_warnings": self.mu_warnings}


@dataclass(frozen=True)
class DKResult:
    """Outcome of :func:`dk_iteration`.

    ``controller`` is the iterate with the smallest evaluated peak μ (``best_iteration``), ``mu`` its μ upper
    bound on ``omega``; ``controllers[k]`` / ``records[k]`` all iterates; ``fits[k]`` the D fits used for
    iterate k (empty for k = 0). ``reductions``: balanced truncations of the best controller (if asked).
    """

    controller: control.StateSpace = field(repr=False)
    best_iteration: int
    records: tuple[DKRecord, ...]
    omega: np.ndarray = field(repr=False)
    mu: np.ndarray = field(repr=False)
    controllers: tuple = field(repr=False)
    fits: tuple = field(repr=False)
    reductions: tuple[ReductionStep, ...] = field(default=(), repr=False)
    seconds: float = 0.0

    @property
    def mu_peak(self) -> float:
        return self.records[self.best_iteration].mu_peak

    @property
    def gamma(self) -> float:
        return self.records[self.best_iteration].gamma

    def table(self) -> str:
        return "\n".join([_HEADER] + [_row(r) for r in self.records])


_HEADER = (f"{'it':>3} {'gamma':>9} {'gamma_opt':>9} {'fit_peak':>9} {'mu_peak':>9} {'at w':>9} "
           f"{'order':>5} {'time':>7}  fit orders")


def _row(r: DKRecord) -> str:
    fp = "-" if not math.isfinite(r.fit_peak) else f"{r.fit_peak:.4f}"
    return (f"{r.iteration:>3} {r.gamma:>9.4f} {r.gamma_opt:>9.4f} {fp:>9} {r.mu_peak:>9.4f} "
            f"{r.mu_peak_frequency:>9.3g} {r.order:>5} {r.seconds:>6.1f}s  "
            f"{' '.join(map(str, r.fit_orders)) or '-'}")


def _say(verbose, msg):
    if verbose:
        print(msg, flush=True, file=sys.stdout)


def _evaluate(plant, K, s, omega, mu_method, mu_options):
    """Closed loop, its stability, the μ upper bound stack on omega, peak frequency."""
    cl = lower_lft(plant, K)
    stable = (not cl.nstates) or bool(np.max(np.linalg.eigvals(cl.A).real) < 0)
    H = frequency_response(cl, omega)
    if not stable:
        return np.full(len(omega), math.inf), None, math.nan, False
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always", MuSolverWarning)
        ub = mu_upper(H, s, method=mu_method, **mu_options)
    mu = ub.value
    k = int(np.argmax(mu))
    return mu, (H, ub, len([w for w in caught if issubclass(w.category, MuSolverWarning)])), \
        float(omega[k]), True


def check_synthesis_inputs(plant, s: BlockStructure, nmeas: int, ncon: int, omega, iterations, hinf_omega):
    """The checks every μ-synthesis entry point makes: the plant's error × disturbance channels fit ``s``,
    ``omega`` holds ≥ 3 positive frequencies, ``iterations`` is a non-negative integer; returns ``(omega,
    hinf_omega)`` as arrays (``hinf_omega`` defaults to :func:`~mubounds.hinf.default_omega` (400))."""
    nz, nw = plant.noutputs - nmeas, plant.ninputs - ncon
    if (nz, nw) != (s.p, s.m):
        raise MuInputError(f"plant has {nz} errors × {nw} disturbances but blk needs {s.p} × {s.m}")
    omega = np.asarray(omega, float).ravel()
    if omega.size < 3 or np.any(omega <= 0):
        raise MuInputError("omega must hold at least 3 positive frequencies")
    if isinstance(iterations, bool) or not isinstance(iterations, (int, np.integer)) or iterations < 0:
        raise MuInputError(f"iterations must be a non-negative integer, got {iterations!r}")
    return omega, default_omega(400) if hinf_omega is None else np.asarray(hinf_omega, float)


def dk_iteration(plant: control.StateSpace, blk, nmeas: int, ncon: int, omega, *, iterations: int = 4,
                 fit_orders=(0, 1, 2, 3, 4), gamma_tol: float = 0.004, gamma_margin: float = 0.01,
                 order_tol: float = 0.02, weight_power: float = 2.0, fit_starts: int = 3,
                 target_floor: float = 0.3,
                 mu_method: str = "lmi", mu_options: dict | None = None, hinf_omega=None,
                 initial_fits=None, initial_controller: control.StateSpace | None = None,
                 reduce_orders=(), stop_tol: float | None = None,
                 verbose: bool = True) -> DKResult:
    r"""Complex μ-synthesis by D-K iteration (module docstring).

    Parameters
    ----------
    plant : generalised plant ``[w; u] → [z; y]``, ``w``/``z`` the channels of ``blk`` in order.
    blk : μ-Tools rows; the last block is the reference (performance) block, d ≡ 1. Real scalars are
        treated as complex.
    nmeas, ncon : number of measurements (last outputs) and controls (last inputs).
    omega : D-step grid (rad/s); the μ evaluation that picks the best iterate uses it too.
    iterations : D-K iterations after the first (unscaled) H∞ design: ``iterations + 1`` controllers.
    fit_orders : candidate D-fit orders per block (see :func:`fit_scalings`).
    gamma_tol : relative width of the final γ bracket; ``gamma_margin``: synthesise this far above it.
    order_tol : tolerated relative loss of the fitted scaled peak when lowering a block's fit order.
    mu_method, mu_options : passed to :func:`mu_upper` in the D-step (``"lmi"`` for real work).
    hinf_omega : grid of the γ acceptance test (default :func:`~mubounds.hinf.default_omega` (400)).
    initial_fits : D fits to start from instead of ``D = I`` (one per block but the last).
    initial_controller : use this controller as iterate 0 instead of the unscaled H∞ design (continuation
        from an earlier design, e.g. one for a smaller uncertainty); its record has γ = nan.
    reduce_orders : balanced-truncation orders to try on the best controller (reported in the result).
    stop_tol : stop early when the peak μ improves by less than this (relative) over the best so far.
    verbose : print progress and the per-iteration table (flushed).
    """
    t_start = time.perf_counter()
    if not isinstance(plant, control.StateSpace):
        raise MuInputError(f"plant must be a control.StateSpace, got {type(plant).__name__}")
    s = _dk_structure(blk)
    omega, hinf_omega = check_synthesis_inputs(plant, s, nmeas, ncon, omega, iterations, hinf_omega)
    nz, nw = plant.noutputs - nmeas, plant.ninputs - ncon
    mu_options = dict(mu_options or {})
    log = (lambda m: _say(verbose, m))

    records, controllers, all_fits = [], [], []
    best = None
    fits = list(initial_fits) if initial_fits is not None else None
    fit_peak, guess = math.nan, None
    mu_best = None
    log(f"D-K iteration: plant {plant.noutputs}x{plant.ninputs} ({plant.nstates} states), blk "
        f"{s.as_rows().tolist()}, {omega.size} D-step points, mu method {mu_method}")
    for it in range(iterations + 1):
        t0 = time.perf_counter()
        if fits is None:
            Ps = plant
            orders_used: tuple[int, ...] = ()
        else:
            Ps = scaled_plant(plant, s, nmeas, ncon, fits)
            orders_used = tuple(f.order for f in fits)
        if it == 0 and initial_controller is not None:
            log("  iteration 0: the given initial controller")
            K, g_syn, g_opt = initial_controller, math.nan, math.nan
        else:
            log(f"  iteration {it}: K-step on the {'scaled' if fits else 'unscaled'} plant "
                f"({Ps.nstates} states)")
            K, g_syn, g_opt, _ = _k_step(Ps, nmeas, ncon, guess, gamma_tol=gamma_tol,
                                         gamma_margin=gamma_margin, hinf_omega=hinf_omega, log=log)
        K = control.ss(K.A, K.B, K.C, K.D, inputs=list(plant.output_labels[nz:]),
                       outputs=list(plant.input_labels[nw:]), name=f"K_dk{it}")
        log(f"    D-step: mu upper bound over {omega.size} points ...")
        t1 = time.perf_counter()
        mu, data, wpk, stable = _evaluate(plant, K, s, omega, mu_method, mu_options)
        nwarn = data[2] if data else 0
        peak = float(np.max(mu))
        log(f"    peak mu {peak:.4f} at {wpk:.3g} rad/s ({time.perf_counter() - t1:.1f} s"
            f"{f', {nwarn} solver fallbacks' if nwarn else ''})")
        improved = best is None or peak < records[best].mu_peak
        prev_best = math.inf if best is None else records[best].mu_peak
        if improved:
            best, mu_best = it, mu
        controllers.append(K)
        all_fits.append(tuple(fits) if fits else ())
        stop = None
        if not stable:
            stop = "closed loop unstable"
        elif stop_tol is not None and it > 0 and peak > prev_best * (1 - stop_tol):
            stop = f"peak mu improved by less than {stop_tol:g} (relative)"
        used_fit_peak = fit_peak
        if stop is None and it < iterations:
            H, ub, _ = data
            d = block_scalings(ub, s)
            t2 = time.perf_counter()
            fits, fit_peak, ratio = fit_scalings(H, s, omega, d, mu, fit_orders, order_tol=order_tol,
                                                 weight_power=weight_power, starts=fit_starts, seed=it,
                                                 target_floor=target_floor)
            guess = fit_peak
            log(f"    D-fit orders {[f.order for f in fits]}: fitted scaled peak {fit_peak:.4f}, "
                f"max ratio to mu {ratio:.4f} ({time.perf_counter() - t2:.1f} s)")
        records.append(DKRecord(it, float(g_syn), float(g_opt), peak, wpk, int(K.nstates), orders_used,
                                float(used_fit_peak), time.perf_counter() - t0, nwarn))
        log(_HEADER)
        for r in records:
            log(_row(r))
        if stop is not None:
            log(f"    stopping: {stop}")
            break
    reductions = ()
    if reduce_orders:
        log(f"  balanced truncation of iterate {best} ({controllers[best].nstates} states):")
        reductions = reduce_controller(plant, controllers[best], s, nmeas, ncon, omega, reduce_orders,
                                       mu_method=mu_method, mu_options=mu_options, verbose=verbose)
    total = time.perf_counter() - t_start
    log(f"  best iterate {best}: peak mu {records[best].mu_peak:.4f}, order {controllers[best].nstates}; "
        f"total {total:.1f} s")
    return DKResult(controller=controllers[best], best_iteration=best, records=tuple(records), omega=omega,
                    mu=np.asarray(mu_best), controllers=tuple(controllers), fits=tuple(all_fits),
                    reductions=reductions, seconds=total)
