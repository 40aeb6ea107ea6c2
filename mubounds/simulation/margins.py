r"""Stability margins of a feedback loop broken at the plant input (the actuator commands).

The plant ``P`` is partitioned as in :mod:`.sampled_data`: its last ``ncon`` inputs are the controls ``u``
and its last ``nmeas`` outputs the measurements ``y``; only the ``u → y`` part ``P_uy = (A, B₂, C₂, D₂₂)``
(with *all* plant states, so that the loop's internal stability is checked) enters here. The controller
``K`` maps ``y → u`` with the positive-feedback convention of the LFT ``F_l(P, K)``: ``u = K y``.

**Broken loop.** Cutting the loop at the plant input, a signal ``u_p`` injected into the plant comes back
as ``u = K P_uy u_p``; closing it (``u_p = u``) gives the return difference ``I − K P_uy``. The broken-loop
transfer in the standard negative-feedback form ``I + L`` is therefore

.. math:: L(s) = -K(s)\,P_{uy}(s) \qquad (\text{continuous}),

.. math:: L(z) = -z^{-d}\,K_d(z)\,P_d(z) \qquad (\text{sampled-data}),

an ``ncon × ncon`` matrix. In the sampled-data loop the controller ``K_d`` is discrete with ``dt = T`` (ideal
sampler, zero-order hold), ``P_d = (e^{AT}, ∫₀ᵀ e^{As} ds B₂, C₂, D₂₂)`` is the exact ZOH discretisation of
``P_uy`` (:func:`.sampled_data.discretize_zoh`), and ``z^{-d}`` an optional computation delay of ``d`` full
samples on every command. The discrete margins are those of the loop at the sample instants: a gain or
phase change of the held command sequence. Frequencies are physical (rad/s, ``z = e^{jωT}``) and at most
the Nyquist frequency ``π/T``.

**Nominal stability** is required (margins of an unstable loop are undefined): the closed loop
``A_cl = A_L − B_L (I + D_L)⁻¹ C_L`` of the realisation of ``L`` (states ``[x; ξ; delay line]``) must have
all eigenvalues in the open left half-plane (continuous) or the open unit disc (sampled), otherwise
:class:`~mubounds.errors.UnstableSystemError` (a :class:`~mubounds.errors.MuInputError`) is raised with the
largest real part / the spectral radius.

**Loop-at-a-time margins** (channel ``i``, the other channels closed). With ``L`` partitioned at channel
``i`` (``o``: the other channels),

.. math:: L_i = L_{ii} - L_{io}\,(I + L_{oo})^{-1} L_{oi},

so that ``det(I + E_k L) = det(I + L_oo)·(1 + k L_i)`` for ``E_k = diag(1, …, k, …, 1)`` (``k`` at ``i``).
For the SISO ``L_i``:

* *Classical gain margins.* A real gain ``k > 0`` on channel ``i`` puts a closed-loop pole on the stability
  boundary at a phase crossover ``ω_pc`` (``L_i(jω_pc)`` real negative, including ``ω = 0`` and ``ω = ∞``,
  resp. ``ω = π/T``), for ``k = −1/L_i(jω_pc)``. The upper gain margin is ``20 log₁₀ k_up`` for the
  smallest such ``k_up > 1``, the lower one ``20 log₁₀ (1/k_lo)`` for the largest ``k_lo < 1`` (both in dB
  and ≥ 0; ``inf`` when there is none).
* *Classical phase margin.* At each gain crossover ``ω_gc`` (``|L_i(jω_gc)| = 1``),
  ``PM = 180° + ∠L_i(jω_gc)`` wrapped into ``(−180°, 180°]``; the reported one is the crossover with the
  smallest ``|PM|`` (a phase change of ``|PM|`` in one direction puts a pole on the boundary). ``inf`` when
  ``|L_i|`` never crosses 1.
* *Disk margin* (symmetric disk, skew ``σ = 0``), :func:`control.disk_margins`: the loop stays stable for
  every complex gain ``f = (1 + δ/2)/(1 − δ/2)`` on channel ``i`` with ``|δ| < α``, where

  .. math:: α = \frac{1}{\sup_ω |S_i - \tfrac12|} = \frac{2}{\|S_i - T_i\|_∞},\qquad
            S_i = (1 + L_i)^{-1},\; T_i = L_i (1 + L_i)^{-1}

  (python-control's definition: its ``DM`` is ``1/‖S + (σ − 1)/2‖``, i.e. ``2/‖S − T‖`` for ``σ = 0``). The
  disk meets the real axis at ``[(1 − α/2)/(1 + α/2), (1 + α/2)/(1 − α/2)]``: disk gain margin
  ``20 log₁₀ ((1 + α/2)/(1 − α/2))`` dB (``inf`` for ``α ≥ 2``) and disk phase margin ``2 arctan(α/2)``.
  On the grid ``α(ω) = 1/|S_i(jω) − 1/2|`` is evaluated directly (the same formula); the final
  ``(α, DGM, DPM)`` at the worst frequency are :func:`control.disk_margins`'.

**Multiloop disk margin**: every channel perturbed at once by its own ``f_i`` (``|δ_i| < α``). With
``F = diag(f_i)``, ``det(I + F L) = 0`` iff ``det(I − Δ (S − I/2)) = 0`` (``Δ = diag(δ_i)``, ``S = (I + L)⁻¹``),
so ``α = 1 / sup_ω μ_Δ(S − I/2)``, ``Δ`` one complex scalar per channel. :func:`control.disk_margins` computes
it from SLICOT's AB13MD *upper* bound on μ at each grid frequency (conservative pointwise: the reported
``multiloop_disk_margin`` is ≤ the exact value at that frequency); without slycot the certified upper bound
:func:`mubounds.mu_upper` is used instead. At the worst frequency a lower bound :func:`mubounds.mu_lower`
(a destabilising perturbation, re-checked) gives ``multiloop_disk_margin_upper = 1/μ_lower``: no margin can
be larger than that.

**Frequency grid.** Everything is computed on a log-spaced grid (default :data:`N_OMEGA` points over the
poles' range of the broken and closed loop, two decades beyond, and up to ``π/T`` for a sampled loop), the
crossovers then refined by :func:`scipy.optimize.brentq` on the sampled sign changes (of ``log|L_i|`` and
``Im L_i``) and the disk-margin minimum by a bounded scalar minimisation between the grid neighbours of
the grid minimum (and the ends ω = 0, ω = ∞). The crossover frequencies are therefore accurate to solver precision, but *a margin on a
grid is an estimate, not a certificate*: a crossover or peak between two grid points where the sampled
curve shows no sign change / no minimum is missed.
"""

from __future__ import annotations

import math
import warnings
from dataclasses import dataclass

import control
import numpy as np
import scipy.optimize

from ..errors import MuInputError, UnstableSystemError
from ..lower import mu_lower
from ..upper import mu_upper
from .sampled_data import (RATE_RTOL, _as_ss, _check_controller, _count, _is_discrete, _matrices,
                           discretize_zoh)

__all__ = ["ChannelMargins", "LoopMargins", "loop_margins", "sampled_loop_margins", "disk_gain_phase",
           "N_OMEGA"]

#: Default number of log-spaced grid frequencies.
N_OMEGA = 4000
#: ``|L|`` above this at ω = 0 or the Nyquist frequency is taken as a pole there (no crossover).
_POLE = 1e10
#: Two crossover frequencies closer than this (relative) are the same crossover.
_MERGE_RTOL = 1e-8


# --------------------------------------------------------------------------------------------------
# results

@dataclass(frozen=True)
class ChannelMargins:
    r"""Loop-at-a-time margins of one input channel (the others closed), see the module docstring.

    ``gain_margin_upper_db`` / ``gain_margin_lower_db``: the smallest gain increase / decrease (dB, ≥ 0,
    ``inf`` if none) that puts a closed-loop pole on the stability boundary, at the phase crossovers
    ``gain_margin_upper_frequency`` / ``gain_margin_lower_frequency`` (rad/s; ``nan`` if none, ``inf`` for
    ``ω = ∞``). ``phase_margin_deg`` (``180° + ∠L_i`` at the gain crossover ``phase_margin_frequency`` with the
    smallest ``|PM|``; ``inf`` if none). ``disk_margin`` (``α = 2/‖S_i − T_i‖∞``), its ``disk_gain_margin_db`` and
    ``disk_phase_margin_deg`` (from :func:`control.disk_margins`), at ``disk_margin_frequency``.
    ``phase_crossovers`` / ``gain_crossovers``: every refined crossover found (rad/s).
    """

    channel: int
    label: str
    gain_margin_upper_db: float
    gain_margin_upper_frequency: float
    gain_margin_lower_db: float
    gain_margin_lower_frequency: float
    phase_margin_deg: float
    phase_margin_frequency: float
    disk_margin: float
    disk_gain_margin_db: float
    disk_phase_margin_deg: float
    disk_margin_frequency: float
    phase_crossovers: tuple[float, ...]
    gain_crossovers: tuple[float, ...]

    @property
    def gain_margin_db(self) -> float:
        """The smaller of the upper and lower classical gain margins (dB)."""
        return min(self.gain_margin_upper_db, self.gain_margin_lower_db)


@dataclass(frozen=True, eq=False)
class LoopMargins:
    r"""Margins of a loop broken at the plant input.

    ``loop_at_a_time``: one :class:`ChannelMargins` per control channel, in the plant's input order.
    ``multiloop_disk_margin`` (``α = 1/max_ω μ_Δ(S − I/2)`` on the grid, μ from an upper bound: method in
    ``multiloop_method``), its ``multiloop_disk_gain_margin_db`` / ``multiloop_disk_phase_margin_deg`` at
    ``multiloop_disk_margin_frequency``; ``multiloop_disk_margin_upper = 1/μ_lower`` there (a destabilising
    simultaneous perturbation of that size exists; equal to the margin for one channel).
    ``sampled``: sampled-data loop (discrete, ``dt`` = T s, ``delay_samples``) or continuous (``dt = None``).
    ``closed_loop_stability``: the nominal closed loop's largest eigenvalue real part (continuous, < 0) or
    spectral radius (sampled, < 1). ``omega``: the grid used (rad/s, read-only; the result compares by
    identity).
    """

    loop_at_a_time: tuple[ChannelMargins, ...]
    multiloop_disk_margin: float
    multiloop_disk_gain_margin_db: float
    multiloop_disk_phase_margin_deg: float
    multiloop_disk_margin_frequency: float
    multiloop_disk_margin_upper: float
    multiloop_method: str
    sampled: bool
    dt: float | None
    delay_samples: int
    closed_loop_stability: float
    omega: np.ndarray

    @property
    def gain_margin_db(self) -> float:
        """The smallest loop-at-a-time classical gain margin (dB, upper or lower) over the channels."""
        return min(c.gain_margin_db for c in self.loop_at_a_time)

    @property
    def phase_margin_deg(self) -> float:
        """The smallest loop-at-a-time ``|PM|`` (deg) over the channels."""
        return min(abs(c.phase_margin_deg) for c in self.loop_at_a_time)

    @property
    def disk_margin(self) -> float:
        """The smallest loop-at-a-time disk margin α over the channels."""
        return min(c.disk_margin for c in self.loop_at_a_time)


def disk_gain_phase(alpha: float) -> tuple[float, float]:
    r"""Gain (dB) and phase (deg) margins of the symmetric (``σ = 0``) disk of size ``alpha``:
    ``20 log₁₀((1 + α/2)/(1 − α/2))`` (``inf`` for ``α ≥ 2``) and ``2 arctan(α/2)`` (the values
    :func:`control.disk_margins` returns; ``inf``, ``180°`` for ``α = inf``)."""
    a = float(alpha)
    if a < 0 or math.isnan(a):
        raise MuInputError(f"alpha must be a non-negative disk size, got {alpha!r}")
    gm = math.inf if a >= 2 else 20.0 * math.log10((1 + a / 2) / (1 - a / 2))
    return gm, math.degrees(2.0 * math.atan(a / 2))


# --------------------------------------------------------------------------------------------------
# state-space building blocks (matrices; the loop is wrapped into a control.StateSpace at the end)

def _series(g1, g2):
    """Realisation of ``G2·G1`` (``G1`` first) from two ``(A, B, C, D)`` tuples."""
    a1, b1, c1, d1 = g1
    a2, b2, c2, d2 = g2
    n1, n2 = a1.shape[0], a2.shape[0]
    a = np.block([[a1, np.zeros((n1, n2))], [b2 @ c1, a2]])
    return a, np.vstack([b1, b2 @ d1]), np.hstack([d2 @ c1, c2]), d2 @ d1


def _delay_line(d: int, m: int):
    """``z^{-d} I_m`` as ``(A, B, C, D)`` with ``d·m`` states (a shift register)."""
    n = d * m
    a = np.zeros((n, n))
    a[m:, :-m] = np.eye(n - m)
    b = np.zeros((n, m))
    b[:m] = np.eye(m)
    c = np.zeros((m, n))
    c[:, -m:] = np.eye(m)
    return a, b, c, np.zeros((m, m))


def _return_difference_inverse(d, name: str) -> np.ndarray:
    rd = np.eye(d.shape[0]) + d
    if np.linalg.cond(rd) > 1e12:
        raise MuInputError(f"I + D_L = I − D_K·D22 is singular: the loop of {name} is ill-posed")
    return np.linalg.inv(rd)


def _closed_loop(loop) -> np.ndarray:
    """``A_cl = A − B (I + D)⁻¹ C``: the loop ``u = −L u`` closed."""
    a, b, c, d = loop
    return a - b @ _return_difference_inverse(d, "controller and plant") @ c


def _channel_loop(L: control.StateSpace, i: int) -> control.StateSpace:
    """``L_i = L_ii − L_io (I + L_oo)⁻¹ L_oi`` (the other channels closed, ``u_o = −y_o``) as a state space."""
    m = L.ninputs
    if m == 1:
        return L
    a, b, c, d = _matrices(L)
    o = [k for k in range(m) if k != i]
    e = _return_difference_inverse(d[np.ix_(o, o)], f"the channels other than {i}")
    bo, co = b[:, o], c[o]
    dio, doi = d[np.ix_([i], o)], d[np.ix_(o, [i])]
    return control.ss(a - bo @ e @ co, b[:, [i]] - bo @ e @ doi, c[[i]] - dio @ e @ co,
                      d[[i]][:, [i]] - dio @ e @ doi, L.dt)


# --------------------------------------------------------------------------------------------------
# validation

def _check_counts(P, K, nmeas, ncon):
    nmeas = _count(nmeas, "nmeas", P.noutputs, "outputs")
    ncon = _count(ncon, "ncon", P.ninputs, "inputs")
    _check_controller(K, nmeas, ncon)
    return nmeas, ncon


def _plant_uy(P, nmeas, ncon):
    a, b, c, d = _matrices(P)
    return a, b[:, -ncon:], c[-nmeas:], d[-nmeas:, -ncon:]


def _check_omega(omega, nyquist: float | None) -> np.ndarray | None:
    if omega is None:
        return None
    try:
        w = np.asarray(omega, dtype=float)
    except (TypeError, ValueError):
        raise MuInputError(f"omega must be a 1-D array of frequencies (rad/s), got {omega!r}") from None
    if w.ndim != 1 or w.size < 2:
        raise MuInputError(f"omega must be a 1-D array of at least 2 frequencies (rad/s), got shape {w.shape}")
    if not np.all(np.isfinite(w)) or np.any(w <= 0):
        raise MuInputError("omega must contain positive finite frequencies (rad/s)")
    w = np.unique(w)
    if w.size < 2:
        raise MuInputError("omega must contain at least 2 distinct frequencies")
    if nyquist is not None:
        if w[-1] > nyquist * (1 + 1e-12):
            raise MuInputError(f"omega goes up to {w[-1]:g} rad/s, beyond the Nyquist frequency π/T = "
                               f"{nyquist:g} rad/s of the sampled loop")
        w = np.unique(np.minimum(w, nyquist))
    return w


def _check_delay(delay_samples) -> int:
    if isinstance(delay_samples, bool) or not isinstance(delay_samples, (int, np.integer)):
        raise MuInputError(f"delay_samples must be a non-negative integer (whole samples), got {delay_samples!r}")
    if delay_samples < 0:
        raise MuInputError(f"delay_samples must be a non-negative integer, got {delay_samples}")
    return int(delay_samples)


def _nyquist(T: float) -> float:
    """``π/T`` rounded down so that ``ω·T ≤ π`` holds in floating point."""
    w = math.pi / T
    while w * T > math.pi:
        w = math.nextafter(w, 0.0)
    return w


def _default_grid(eigs: np.ndarray, nyquist: float | None, dt: float | None) -> np.ndarray:
    """Log-spaced grid two decades beyond the (continuous-equivalent) eigenvalue magnitudes."""
    if dt is None:
        mags = np.abs(eigs)
    else:
        nz = eigs[np.abs(eigs) > 0]
        mags = np.abs(np.log(nz.astype(complex))) / dt
    mags = mags[np.isfinite(mags) & (mags > 1e-12)]
    lo, hi = (mags.min() / 100.0, mags.max() * 100.0) if mags.size else (1e-2, 1e2)
    if nyquist is not None:
        hi = nyquist
        lo = min(lo, 1e-3 * nyquist)
    w = np.logspace(math.log10(lo), math.log10(hi), N_OMEGA)
    if nyquist is not None:
        w[-1] = nyquist
    return w


# --------------------------------------------------------------------------------------------------
# the shared implementation: margins of a given broken loop L (continuous or discrete state space)

class _Response:
    """Frequency response of a state space at physical frequencies (``s = jω`` or ``z = e^{jωT}``)."""

    def __init__(self, sys: control.StateSpace, dt: float | None):
        self.sys, self.dt = sys, dt

    def point(self, w: np.ndarray) -> np.ndarray:
        w = np.asarray(w, float)
        x = 1j * w if self.dt is None else np.exp(1j * w * self.dt)
        return np.asarray(self.sys(x, squeeze=False, warn_infinite=False))

    def siso(self, w) -> np.ndarray | complex:
        return self.point(np.atleast_1d(w))[0, 0]

    def endpoints(self, nyquist: float | None) -> list[tuple[float, complex]]:
        """``(ω, L(ω))`` at ω = 0 and at ω = ∞ (continuous: ``D``) or ω = π/T (z = −1), where finite: a value
        above :data:`_POLE` is a pole there (an integrator, up to rounding) and is left out."""
        out = []
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            vals = [(0.0, self.siso(0.0)[0])]
            if self.dt is None:
                vals.append((math.inf, _matrices(self.sys)[3][0, 0]))
            else:
                vals.append((nyquist, self.siso(nyquist)[0]))
        return [(w, complex(v)) for w, v in vals if np.isfinite(v) and abs(v) < _POLE]


def _merge(freqs: list[float]) -> list[float]:
    out: list[float] = []
    for f in sorted(freqs):
        if not out or not (abs(f - out[-1]) <= _MERGE_RTOL * max(abs(f), 1e-300) or f == out[-1]):
            out.append(f)
    return out


def _brent(fun, a: float, b: float) -> float:
    return scipy.optimize.brentq(fun, a, b, xtol=1e-14 * max(abs(a), 1e-300), rtol=4 * np.finfo(float).eps,
                                 maxiter=200)


def _isolated(x: np.ndarray, k: int) -> bool:
    """``x[k] = 0`` at a grid point whose neighbours are not 0 (not a stretch where ``x`` vanishes, e.g. the
    imaginary part of a static loop)."""
    return (k == 0 or x[k - 1] != 0) and (k == x.size - 1 or x[k + 1] != 0)


def _crossovers(resp: _Response, omega: np.ndarray, g: np.ndarray, nyquist):
    """Refined gain crossovers ``[(ω, L)]`` (``|L| = 1``) and phase crossovers ``[(ω, L)]`` (``L < 0`` real)."""
    gain, phase = [], []
    with np.errstate(divide="ignore", invalid="ignore"):
        m = np.log(np.abs(g))
    im = g.imag
    f_gain = lambda w: float(np.log(abs(resp.siso(w)[0])))
    f_phase = lambda w: float(resp.siso(w)[0].imag)
    for k in range(omega.size - 1):
        if np.isfinite(m[k]) and np.isfinite(m[k + 1]) and m[k] * m[k + 1] < 0:
            gain.append(_brent(f_gain, omega[k], omega[k + 1]))
        elif m[k] == 0 and _isolated(m, k):
            gain.append(float(omega[k]))
        if im[k] * im[k + 1] < 0 and (g.real[k] < 0 or g.real[k + 1] < 0):
            w = _brent(f_phase, omega[k], omega[k + 1])
            val = resp.siso(w)[0]
            if np.isfinite(val) and val.real < 0 and abs(val.imag) <= 1e-6 * abs(val):   # not a pole
                phase.append(w)
        elif im[k] == 0 and g.real[k] < 0 and _isolated(im, k):
            phase.append(float(omega[k]))
    if m[-1] == 0 and _isolated(m, m.size - 1):
        gain.append(float(omega[-1]))
    gain = [(w, complex(resp.siso(w)[0])) for w in _merge(gain)]
    ends = [(w, v) for w, v in resp.endpoints(nyquist) if v.real < 0 and abs(v.imag) <= 1e-9 * abs(v)]
    phase = [(w, complex(resp.siso(w)[0])) for w in _merge(phase)]
    pts = {w for w, _ in phase}
    phase += [(w, v) for w, v in ends
              if not any(abs(w - p) <= _MERGE_RTOL * max(w, 1e-300) for p in pts) and w not in pts]
    return gain, sorted(phase, key=lambda t: t[0])


def _classical(resp: _Response, omega, g, nyquist):
    gain, phase = _crossovers(resp, omega, g, nyquist)
    up = (math.inf, math.nan)
    lo = (math.inf, math.nan)
    for w, v in phase:
        k = -1.0 / v.real
        db = 20.0 * math.log10(k)
        if k > 1 and db < up[0]:
            up = (db, w)
        elif k < 1 and -db < lo[0]:
            lo = (-db, w)
    pm = (math.inf, math.nan)
    for w, v in gain:
        p = 180.0 + math.degrees(math.atan2(v.imag, v.real))
        p = p - 360.0 if p > 180.0 else p
        if abs(p) < abs(pm[0]):
            pm = (p, w)
    return up, lo, pm, tuple(w for w, _ in phase), tuple(w for w, _ in gain)


def _mu_block(n: int):
    return [[1, 0]] * n


def _dm_values(sys: control.StateSpace, omega: np.ndarray) -> tuple[np.ndarray, str]:
    """Disk margin ``α(ω) = 1/μ(S(jω) − I/2)`` at each frequency, and the method used. One channel:
    ``1/|S − 1/2|`` directly (what :func:`control.disk_margins` computes for a SISO loop, without its
    per-point overhead); several: :func:`control.disk_margins` (AB13MD), or :func:`mubounds.mu_upper`
    without slycot."""
    resp = _Response(sys, sys.dt if _is_discrete(sys) else None)
    if sys.ninputs == 1:
        with np.errstate(divide="ignore", invalid="ignore"):
            return 1.0 / np.abs(1.0 / (1.0 + resp.point(omega)[0, 0]) - 0.5), "python-control disk_margins"
    try:
        dm = control.disk_margins(sys, omega, skew=0.0, returnall=True)[0]
        return np.asarray(dm, float), "python-control disk_margins (SLICOT AB13MD μ upper bound)"
    except control.ControlMIMONotImplemented:
        Lw = np.moveaxis(resp.point(omega), 2, 0)
        eye = np.eye(sys.ninputs)
        M = np.linalg.inv(eye + Lw) - eye / 2
        mu = np.atleast_1d(mu_upper(M, _mu_block(sys.ninputs)).value)
        with np.errstate(divide="ignore"):
            return 1.0 / np.asarray(mu, float), "mubounds.mu_upper (certified μ upper bound per frequency)"


def _disk_at(sys: control.StateSpace, w: float):
    """(α, DGM dB, DPM deg) at one frequency by :func:`control.disk_margins` (the closed form
    :func:`disk_gain_phase` on the μ-based α without slycot); ``w = inf`` (continuous): the static loop
    ``L(∞) = D``."""
    if math.isinf(w):
        sys, w = control.ss(np.zeros((0, 0)), np.zeros((0, sys.ninputs)), np.zeros((sys.noutputs, 0)),
                            _matrices(sys)[3]), 1.0
    try:
        dm, dgm, dpm = control.disk_margins(sys, np.array([w]), skew=0.0)
        return float(dm), float(dgm), float(dpm)
    except control.ControlMIMONotImplemented:
        alpha = float(_dm_values(sys, np.array([w]))[0][0])
        return (alpha,) + disk_gain_phase(alpha)


def _disk(sys: control.StateSpace, omega: np.ndarray, nyquist):
    """(α, DGM dB, DPM deg, ω*, method): the smallest α(ω) over the grid (refined between the neighbours of
    its minimum) and the ends ω = 0 and ω = ∞ (continuous; π/T is on a sampled grid's end)."""
    dm, method = _dm_values(sys, omega)
    k = int(np.argmin(dm))
    best_w, best = float(omega[k]), float(dm[k])
    a, b = float(omega[max(k - 1, 0)]), float(omega[min(k + 1, omega.size - 1)])
    if b > a:
        one = lambda w: float(_dm_values(sys, np.array([w]))[0][0])
        r = scipy.optimize.minimize_scalar(one, bounds=(a, b), method="bounded",
                                           options={"xatol": 1e-10 * b})
        if r.success and r.fun < best:
            best_w, best = float(r.x), float(r.fun)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        for w in ((0.0,) if nyquist is not None else (0.0, math.inf)):
            v = _disk_at(sys, w)[0]
            if np.isfinite(v) and v < best:
                best_w, best = w, v
    return (*_disk_at(sys, best_w), best_w, method)


def _multiloop_upper(L: control.StateSpace, dt, w: float, alpha: float) -> float:
    """``1/μ_lower(S(jω) − I/2)``: the size of a verified destabilising simultaneous disk perturbation."""
    n = L.ninputs
    Lw = _matrices(L)[3] if math.isinf(w) else _Response(L, dt).point(np.array([w]))[:, :, 0]
    M = np.linalg.inv(np.eye(n) + Lw) - np.eye(n) / 2
    lb = mu_lower(M, _mu_block(n), target=1.0 / alpha if alpha > 0 else None, time_limit=1.0)
    return 1.0 / lb.value if lb.value > 0 else math.inf


def _margins(L: control.StateSpace, omega: np.ndarray, *, dt: float | None, labels, delay_samples: int,
             stability: float) -> LoopMargins:
    """All margins of the broken loop ``L`` (negative-feedback convention ``I + L``) on the grid ``omega``."""
    nyquist = None if dt is None else _nyquist(dt)
    channels = []
    for i in range(L.ninputs):
        Li = _channel_loop(L, i)
        resp = _Response(Li, dt)
        g = resp.point(omega)[0, 0]
        up, lo, pm, pcs, gcs = _classical(resp, omega, g, nyquist)
        alpha, dgm, dpm, wd, _ = _disk(Li, omega, nyquist)
        channels.append(ChannelMargins(
            channel=i, label=labels[i], gain_margin_upper_db=up[0], gain_margin_upper_frequency=up[1],
            gain_margin_lower_db=lo[0], gain_margin_lower_frequency=lo[1], phase_margin_deg=pm[0],
            phase_margin_frequency=pm[1], disk_margin=alpha, disk_gain_margin_db=dgm,
            disk_phase_margin_deg=dpm, disk_margin_frequency=wd, phase_crossovers=pcs, gain_crossovers=gcs))
    if L.ninputs == 1:
        c = channels[0]
        ml = (c.disk_margin, c.disk_gain_margin_db, c.disk_phase_margin_deg, c.disk_margin_frequency,
              "python-control disk_margins (one channel: the loop-at-a-time disk margin)")
        upper = c.disk_margin
    else:
        ml = _disk(L, omega, nyquist)
        upper = max(_multiloop_upper(L, dt, ml[3], ml[0]), ml[0])
    w = np.array(omega, float)
    w.setflags(write=False)
    return LoopMargins(loop_at_a_time=tuple(channels), multiloop_disk_margin=ml[0],
                       multiloop_disk_gain_margin_db=ml[1], multiloop_disk_phase_margin_deg=ml[2],
                       multiloop_disk_margin_frequency=ml[3], multiloop_disk_margin_upper=upper,
                       multiloop_method=ml[4], sampled=dt is not None, dt=dt, delay_samples=delay_samples,
                       closed_loop_stability=stability, omega=w)


# --------------------------------------------------------------------------------------------------
# public entry points

def loop_margins(plant, controller, *, nmeas: int, ncon: int, omega=None) -> LoopMargins:
    r"""Stability margins of the continuous loop ``u = K y`` broken at the plant input.

    ``L(s) = −K(s) P_uy(s)`` (return difference ``I + L = I − K P_uy``); loop-at-a-time classical gain and
    phase margins and disk margins per control channel, and the multiloop disk margin (module docstring).
    Computed on a frequency grid with the crossovers refined by root finding: estimates, not certificates.

    Parameters
    ----------
    plant : continuous ``control.StateSpace`` (or TransferFunction); its last ``ncon`` inputs are the
        controls, its last ``nmeas`` outputs the measurements.
    controller : continuous ``control.StateSpace`` (or TransferFunction), ``nmeas`` inputs → ``ncon`` outputs.
    nmeas, ncon : number of measurements / controls.
    omega : optional grid (rad/s, positive); default :data:`N_OMEGA` log-spaced points two decades beyond
        the loop's eigenvalue magnitudes.

    Raises :class:`MuInputError` (bad dimensions, discrete systems, bad grid, ill-posed loop) and
    :class:`UnstableSystemError` (a MuInputError) when the nominal closed loop is not stable.
    """
    P = _as_ss(plant, "plant")
    K = _as_ss(controller, "controller")
    if _is_discrete(P):
        raise MuInputError(f"plant must be continuous-time (dt = 0), got dt = {P.dt}")
    if _is_discrete(K):
        raise MuInputError(f"controller must be continuous-time for loop_margins (got dt = {K.dt}); use "
                           f"sampled_loop_margins for a discrete controller")
    nmeas, ncon = _check_counts(P, K, nmeas, ncon)
    w = _check_omega(omega, None)
    loop = _series(_plant_uy(P, nmeas, ncon), _matrices(K))
    loop = (loop[0], loop[1], -loop[2], -loop[3])
    eig = np.linalg.eigvals(_closed_loop(loop)) if loop[0].size else np.zeros(0)
    abscissa = float(np.max(eig.real)) if eig.size else -math.inf
    if eig.size and abscissa >= -1e-12 * max(1.0, float(np.max(np.abs(eig)))):
        raise UnstableSystemError(f"the nominal closed loop of plant and controller is unstable: its largest "
                                  f"eigenvalue real part is {abscissa:.6g} ≥ 0, so its margins are undefined")
    L = control.ss(*loop)
    if w is None:
        w = _default_grid(np.concatenate([np.linalg.eigvals(loop[0]) if loop[0].size else np.zeros(0), eig]),
                          None, None)
    return _margins(L, w, dt=None, labels=tuple(P.input_labels[-ncon:]), delay_samples=0, stability=abscissa)


def sampled_loop_margins(plant, controller_d, *, nmeas: int, ncon: int, delay_samples: int = 0, omega=None,
                         dt: float | None = None) -> LoopMargins:
    r"""Stability margins of the sampled-data loop broken at the plant input.

    The discrete controller ``controller_d`` (``dt = T``) reads the sampled measurements and its commands
    reach the plant through ``delay_samples`` whole samples of delay and a zero-order hold, so that at the
    sample instants ``L(z) = −z^{-d} K_d(z) P_d(z)`` with ``P_d`` the exact ZOH discretisation of ``P_uy`` at
    ``T``. Margins as :func:`loop_margins` (module docstring), at physical frequencies ``ω ≤ π/T`` rad/s
    (``z = e^{jωT}``). Grid-based estimates, crossovers refined by root finding.

    Parameters
    ----------
    plant : continuous ``control.StateSpace`` (or TransferFunction), controls / measurements last.
    controller_d : discrete ``control.StateSpace`` (or TransferFunction) with a numeric ``dt = T > 0``,
        ``nmeas`` inputs → ``ncon`` outputs.
    nmeas, ncon : number of measurements / controls.
    delay_samples : computation delay ``d ≥ 0`` in whole samples (``z^{-d}`` on every command).
    omega : optional grid (rad/s, positive, ``≤ π/T``); default :data:`N_OMEGA` log-spaced points up to
        ``π/T``.
    dt : optional expected sample period T (s): when given, ``controller_d.dt`` must equal it.

    Raises :class:`MuInputError` (bad dimensions, continuous controller, ``dt`` mismatch, non-integer
    delay, bad grid, ill-posed loop) and :class:`UnstableSystemError` (a MuInputError) when the nominal
    sampled closed loop has spectral radius ≥ 1.
    """
    P = _as_ss(plant, "plant")
    K = _as_ss(controller_d, "controller_d")
    if _is_discrete(P):
        raise MuInputError(f"plant must be continuous-time (dt = 0; it is discretised here), got dt = {P.dt}")
    if not _is_discrete(K) or K.dt is True:
        raise MuInputError(f"controller_d must be discrete-time with a numeric sample period dt = T > 0, "
                           f"got dt = {K.dt}")
    T = float(K.dt)
    if dt is not None:
        try:
            expected = float(dt)
        except (TypeError, ValueError):
            raise MuInputError(f"dt must be a positive sample period (s), got {dt!r}") from None
        if not math.isclose(expected, T, rel_tol=RATE_RTOL):
            raise MuInputError(f"controller_d has dt = {T:g} s but dt = {expected:g} s was expected")
    d = _check_delay(delay_samples)
    nmeas, ncon = _check_counts(P, K, nmeas, ncon)
    w = _check_omega(omega, _nyquist(T))
    a, b2, c2, d22 = _plant_uy(P, nmeas, ncon)
    phi, gam = discretize_zoh(a, b2, T)
    loop = _series((phi, gam, c2, d22), _matrices(K))
    if d:
        loop = _series(loop, _delay_line(d, ncon))
    loop = (loop[0], loop[1], -loop[2], -loop[3])
    eig = np.linalg.eigvals(_closed_loop(loop)) if loop[0].size else np.zeros(0)
    radius = float(np.max(np.abs(eig))) if eig.size else 0.0
    if radius >= 1.0 - 1e-12:
        raise UnstableSystemError(f"the nominal sampled-data closed loop is unstable: its spectral radius is "
                                  f"{radius:.6g} ≥ 1, so its margins are undefined")
    L = control.ss(*loop, T)
    if w is None:
        w = _default_grid(np.concatenate([np.linalg.eigvals(loop[0]) if loop[0].size else np.zeros(0), eig]),
                          _nyquist(T), T)
    return _margins(L, w, dt=T, labels=tuple(P.input_labels[-ncon:]), delay_samples=d, stability=radius)
