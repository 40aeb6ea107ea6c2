r"""Nominal and perturbed bank-angle step responses (the seed's "Time Simulations", ``simgui``).

``olsim(case)`` (13 inputs, 24 outputs, unweighted) with its 9 aero-perturbation channels closed by a
constant real ``Δ = diag(δ₁ … δ₉)`` (``w_pert = Δ z_pert``; ``δ = None`` is the nominal plant), a step of
``amplitude`` rad (0.5 in the seed) in the bank-angle command (olsim input 11, 1-based), gust zero, and the
controller on olsim outputs 20–24 → inputs 12–13. By default the simulation is sampled-data as on the
Shuttle: plant integrated exactly at 200 Hz, controller at 20 Hz as :mod:`shuttle.implementation` makes it
(Tustin by default; :func:`mubounds.simulation.simulate_sampled_data`); ``sampled=False`` gives the
continuous loop. :func:`sampled_loop_radius` and :func:`sampled_loop_constraints` keep the ZOH-equivalent
controller: the synthesis constraint of k_mu (decision 0016), a stricter loop than the one flown.

Recorded signals: olsim outputs 10–13 ``φ, n_y, r − 0.037φ, φ − φ_ideal`` and 14–19 the elevon and
rudder ``[θ, θ̇, θ̈]`` (rad, rad/s, rad/s²; n_y in ft/s²), plus the commands ``u_ele, u_rud``.

The seed's worst-case real perturbations (``wcperfc``): :data:`BADPERTZ` (for ``k_x``) and
:data:`BADPERTZMU` (for ``k_h`` and ``k_mu``).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import control
import numpy as np

from mubounds.errors import MuInputError
from mubounds.simulation import (SimulationResult, sampled_data_eigen_gradients, sampled_data_radius,
                                 simulate_continuous, simulate_sampled_data, upper_lft_constant)

from .actuators import ActuatorCase, get_case
from .implementation import CONTROLLER_RATE, DEFAULT_DISCRETISATION, discretise
from .interconnection import NCON, NMEAS, olsim

__all__ = ["BADPERTZ", "BADPERTZMU", "PLANT_RATE", "CONTROLLER_RATE", "StepResponse", "StepMetrics",
           "sampled_loop_radius", "sampled_loop_constraints",
           "step_response", "step_metrics"]

BADPERTZ = np.array([1, 1, 1, -0.87, 1, 1, -0.28, -1, -1], dtype=float)
BADPERTZMU = np.array([-1, -1, -1, 1, 1, 1, -1, -1, -1], dtype=float)
BADPERTZ.setflags(write=False)
BADPERTZMU.setflags(write=False)

PLANT_RATE = 200.0       # Hz, olsim integration (seed: simgui parameter window)
N_PERT = 9
SETTLING_BAND = 0.02     # ±2 % of the command


@dataclass(frozen=True)
class StepResponse:
    """A bank-angle step response. Time series are 1-D arrays over ``t`` (200 Hz plant samples)."""

    t: np.ndarray
    phi: np.ndarray
    ny: np.ndarray
    turn_err: np.ndarray          # r − 0.037 φ
    bank_err: np.ndarray          # φ − φ_ideal
    theta_ele: np.ndarray
    theta_ele_dot: np.ndarray
    theta_ele_ddot: np.ndarray
    theta_rud: np.ndarray
    theta_rud_dot: np.ndarray
    theta_rud_ddot: np.ndarray
    u_ele: np.ndarray             # commands as applied (held between controller samples)
    u_rud: np.ndarray
    t_samples: np.ndarray         # controller update times
    case: str
    delta: np.ndarray | None      # the 9 aero perturbations (None: nominal)
    amplitude: float
    sampled: bool
    sim: SimulationResult         # the full generic result (all channels, states)


@dataclass(frozen=True)
class StepMetrics:
    """Scalar step-response figures; NaN where undefined (non-finite signals, zero amplitude, not settled).

    ``overshoot_pct``: ``100 (max φ − A)/A`` (≥ 0) for a command ``A``. ``settling_time``: first time after
    which φ stays within ``±2 % |A|`` of ``A`` up to ``t_final`` (NaN if it is outside at ``t_final``).
    ``phi_final``: φ at the last sample. Peaks are of the absolute values.
    """

    overshoot_pct: float
    settling_time: float
    phi_final: float
    peak_phi: float
    peak_ny: float
    peak_ele_rate: float
    peak_rud_rate: float
    peak_ele_accel: float
    peak_rud_accel: float
    finite: bool


def _delta(delta) -> np.ndarray | None:
    if delta is None:
        return None
    d = np.asarray(delta, dtype=float)
    if d.shape == (N_PERT, N_PERT):
        if np.any(d - np.diag(np.diag(d))):
            raise MuInputError("delta must be diagonal (9 independent real aero perturbations)")
        d = np.diag(d).copy()
    if d.shape != (N_PERT,):
        raise MuInputError(f"delta must be a length-9 real vector (or a 9×9 diagonal matrix), "
                           f"got shape {np.shape(delta)}")
    if not np.all(np.isfinite(d)):
        raise MuInputError("delta contains NaN or Inf")
    d.setflags(write=False)
    return d


def _controller(controller) -> control.StateSpace:
    if isinstance(controller, str):
        from .controllers import load_controller
        return load_controller(controller)
    return controller


def step_response(controller, case: "str | ActuatorCase" = "original", delta=None, *, amplitude: float = 0.5,
                  t_final: float = 10.0, sampled: bool = True,
                  discretisation: str = DEFAULT_DISCRETISATION) -> StepResponse:
    """Bank-angle step response of ``olsim(case)`` closed with ``controller`` (a StateSpace or stored name).

    ``delta``: the 9 real aero perturbations closed as ``diag(delta)`` on olsim channels 1–9 (``None``:
    nominal), e.g. :data:`BADPERTZMU`. ``amplitude``: φ_cmd step (rad) at t = 0; gust zero. ``sampled``:
    200 Hz plant / 20 Hz controller (True) or continuous loop (False); ``discretisation``: how the 20 Hz
    controller is made from the continuous one (:func:`shuttle.implementation.discretise`, Tustin by default).
    """
    case = get_case(case)
    K = _controller(controller)
    d = _delta(delta)
    try:
        amp = float(amplitude)
    except (TypeError, ValueError):
        raise MuInputError(f"amplitude must be a number (rad), got {amplitude!r}") from None
    if not math.isfinite(amp):
        raise MuInputError(f"amplitude must be finite, got {amplitude!r}")
    P = olsim(case)
    w = np.array([0.0, amp])  # [gust, phi_cmd]: step at t = 0, held
    # nominal = Δ = 0: the perturbation channels are removed (w_pert = 0, z_pert not recorded)
    delta_mat = np.diag(np.zeros(N_PERT) if d is None else d)
    kw = dict(nmeas=NMEAS, ncon=NCON, delta=delta_mat, plant_rate=PLANT_RATE)
    if sampled:
        sim = simulate_sampled_data(P, discretise(K, discretisation), t_final, w, controller_rate=CONTROLLER_RATE,
                                    **kw)
    else:
        sim = simulate_continuous(P, K, t_final, w, **kw)
    o = sim.output
    return StepResponse(
        t=sim.t, phi=o("phi"), ny=o("ny"), turn_err=o("turn_err"), bank_err=o("bank_err"),
        theta_ele=o("theta_ele"), theta_ele_dot=o("theta_ele_dot"), theta_ele_ddot=o("theta_ele_ddot"),
        theta_rud=o("theta_rud"), theta_rud_dot=o("theta_rud_dot"), theta_rud_ddot=o("theta_rud_ddot"),
        u_ele=sim.u[0], u_rud=sim.u[1], t_samples=sim.t_samples, case=case.name, delta=d, amplitude=amp,
        sampled=bool(sampled), sim=sim)


def sampled_loop_radius(controller, case: "str | ActuatorCase" = "original", *, vertices: bool = True) -> float:
    """Largest spectral radius of the 20 Hz sampled-data loop (:data:`CONTROLLER_RATE`) of ``olsim(case)``
    with ``controller``, nominal and, with ``vertices``, at each of the 2⁹ corners δ ∈ {−1, 1}⁹ of the aero
    box (< 1: the loop the time responses simulate is stable there; a check, not a proof between corners)."""
    case = get_case(case)
    K = _controller(controller)
    P = olsim(case)
    rho = sampled_data_radius(P, K, CONTROLLER_RATE)
    if vertices:
        for signs in np.ndindex(*(2,) * N_PERT):
            d = np.diag(2.0 * np.array(signs, float) - 1.0)
            rho = max(rho, sampled_data_radius(upper_lft_constant(P, d), K, CONTROLLER_RATE))
    return rho


def sampled_loop_constraints(controller, case: "str | ActuatorCase" = "original", *, limit: float = 0.9999,
                             threshold: float = 0.99, corners: int = 4):
    """Linearisable form of :func:`sampled_loop_radius` for synthesis: ``(|λ| − limit, ∂|λ|/∂Θ)`` for the
    20 Hz loop's eigenvalues of modulus ≥ ``threshold``, nominal and at the ``corners`` aero-box corners
    with the largest radius (:func:`mubounds.simulation.sampled_data_eigen_gradients`)."""
    case = get_case(case)
    K = _controller(controller)
    P = olsim(case)
    plants = [P]
    radii = []
    for signs in np.ndindex(*(2,) * N_PERT):
        Pv = upper_lft_constant(P, np.diag(2.0 * np.array(signs, float) - 1.0))
        radii.append((sampled_data_radius(Pv, K, CONTROLLER_RATE), len(radii), Pv))
    plants += [pv for _, _, pv in sorted(radii, key=lambda r: (-r[0], r[1]))[:corners]]
    vals, grads = [], []
    for Pk in plants:
        m, g = sampled_data_eigen_gradients(Pk, K, CONTROLLER_RATE, threshold)
        vals.append(m - limit)
        grads.append(g)
    return np.concatenate(vals), np.concatenate(grads)


def _peak(x) -> float:
    x = np.asarray(x, float)
    return float(np.max(np.abs(x))) if x.size and np.all(np.isfinite(x)) else math.nan


def step_metrics(result: StepResponse) -> StepMetrics:
    """Overshoot (%), 2 % settling time, φ(t_final), and peaks of |φ|, |n_y|, surface rates/accelerations.

    NaN-safe: a non-finite signal gives NaN for every figure that depends on it (``finite`` is False);
    a zero amplitude gives NaN overshoot and settling time.
    """
    t = np.asarray(result.t, float)
    phi = np.asarray(result.phi, float)
    amp = float(result.amplitude)
    ok = bool(np.all(np.isfinite(phi)))
    overshoot = settling = math.nan
    if ok and amp != 0 and phi.size:
        overshoot = max(0.0, 100.0 * (float(np.max(phi * np.sign(amp))) - abs(amp)) / abs(amp))
        outside = np.abs(phi - amp) > SETTLING_BAND * abs(amp)
        if not outside[-1]:
            idx = np.flatnonzero(outside)
            settling = 0.0 if idx.size == 0 else float(t[idx[-1] + 1])
    finite = ok and all(np.all(np.isfinite(s)) for s in
                        (result.ny, result.theta_ele_dot, result.theta_rud_dot, result.theta_ele_ddot,
                         result.theta_rud_ddot, result.u_ele, result.u_rud))
    return StepMetrics(
        overshoot_pct=overshoot, settling_time=settling,
        phi_final=float(phi[-1]) if phi.size and np.isfinite(phi[-1]) else math.nan,
        peak_phi=_peak(phi), peak_ny=_peak(result.ny),
        peak_ele_rate=_peak(result.theta_ele_dot), peak_rud_rate=_peak(result.theta_rud_dot),
        peak_ele_accel=_peak(result.theta_ele_ddot), peak_rud_accel=_peak(result.theta_rud_ddot),
        finite=finite)
