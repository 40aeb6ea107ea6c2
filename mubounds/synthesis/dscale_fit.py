r"""Rational fits of D-scaling magnitudes: a stable, minimum-phase SISO ``d(s)`` whose ``|d(jω)|`` matches
given magnitudes in the weighted log least-squares sense (:func:`fit_magnitude`, :class:`MagnitudeFit`).

The D-step of D-K iteration (:mod:`.dscalings`, :mod:`.dk`) and of the mixed D,G-K iteration (:mod:`.mixed`)
fits each block's ``d_i(ω)`` with it. Nothing here knows about any particular plant.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import control
import numpy as np
from scipy.optimize import least_squares

from ..errors import MuInputError

__all__ = ["MagnitudeFit", "fit_magnitude"]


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
