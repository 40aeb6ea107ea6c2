"""Weighting functions of the shuttle problem (H∞ framework: every signal is a weighted unit-L2 signal).

Exogenous signals ``h = W_h η_h``, ``‖η_h‖₂ ≤ 1``:

* lateral gust (ft/s):          W_gust   = 30 (0.5 s + 1)/(s + 1)
* sensor noise on p and on r:    W_p = W_r = 0.0003 (100 s + 1)/(2 s + 1)   (0.0003 → 0.015 rad/s)
* sensor noise on n_y:           W_ny     = 0.25 (20 s + 1)/(0.1 s + 1)
* sensor noise on φ:             W_phi    = 0.0007 (100 s + 1)/(0.5 s + 1)
* bank-angle command (rad):      W_phicmd = 0.5 (0.5 s + 1)/(2 s + 1)

Errors (kept below 1 in the H∞ sense):

* ideal bank-angle response:     φ_ideal = 1.44/(s² + 1.68 s + 1.44) φ_cmd   (ω = 1.2, ζ = 0.7)
* n_y:                           0.8 (s + 1)/(10 s + 1)
* turn coordination r − 0.037 φ: 500 (s + 1)/(100 s + 1)
* bank tracking φ − φ_ideal:     250 (s + 1)/(100 s + 1)
* actuators: constant ``diag(4, 1, 0.005, 2, 0.2, 0.009)`` on
  ``[θ_ele, θ̇_ele, θ̈_ele, θ_rud, θ̇_rud, θ̈_rud]``.

Every function returns a fresh SISO (or, for :func:`w_noise`, diagonal) ``control.StateSpace``. The
coefficients are kept in :data:`TRANSFER_FUNCTIONS` (numerator, denominator; descending powers of s).
"""

from __future__ import annotations

import control
import numpy as np

__all__ = ["TURN_COORDINATION", "TRANSFER_FUNCTIONS", "NOISE_ORDER", "W_ACT", "weight", "w_gust", "w_noise_p",
           "w_noise_r", "w_noise_ny", "w_noise_phi", "w_noise", "w_phi_cmd", "ideal_model", "w_perf_ny",
           "w_perf_turn", "w_perf_bank"]

#: Turn-coordination constant: the error is ``r − TURN_COORDINATION·φ``.
TURN_COORDINATION = 0.037

#: name → (numerator, denominator), descending powers of s.
TRANSFER_FUNCTIONS: dict[str, tuple[tuple[float, ...], tuple[float, ...]]] = {
    "gust": ((30 * 0.5, 30.0), (1.0, 1.0)),
    "noise_p": ((0.0003 * 100, 0.0003), (2.0, 1.0)),
    "noise_r": ((0.0003 * 100, 0.0003), (2.0, 1.0)),
    "noise_ny": ((0.25 * 20, 0.25), (0.1, 1.0)),
    "noise_phi": ((0.0007 * 100, 0.0007), (0.5, 1.0)),
    "phi_cmd": ((0.5 * 0.5, 0.5), (2.0, 1.0)),
    "ideal": ((1.44,), (1.0, 1.68, 1.44)),
    "perf_ny": ((0.8, 0.8), (10.0, 1.0)),
    "perf_turn": ((500.0, 500.0), (100.0, 1.0)),
    "perf_bank": ((250.0, 250.0), (100.0, 1.0)),
}

#: Noise channel order used everywhere (olic inputs 10–13, measured outputs 20–23).
NOISE_ORDER = ("p", "r", "ny", "phi")

#: Actuator error weight on ``[θ_ele, θ̇_ele, θ̈_ele, θ_rud, θ̇_rud, θ̈_rud]``.
W_ACT = np.diag([4.0, 1.0, 0.005, 2.0, 0.2, 0.009])
W_ACT.flags.writeable = False


def weight(name: str) -> control.StateSpace:
    """The weight called ``name`` (a key of :data:`TRANSFER_FUNCTIONS`) as a SISO state space."""
    try:
        num, den = TRANSFER_FUNCTIONS[name]
    except KeyError:
        raise ValueError(f"unknown weight {name!r}; known: {', '.join(TRANSFER_FUNCTIONS)}") from None
    sys = control.ss(control.tf(list(num), list(den)))
    n = sys.nstates
    return control.ss(sys.A, sys.B, sys.C, sys.D, inputs=["u"], outputs=["y"],
                      states=[f"x{i}" for i in range(n)], name=f"W_{name}")


def w_gust() -> control.StateSpace:
    """Gust weight ``30 (0.5 s + 1)/(s + 1)`` (ft/s per unit η)."""
    return weight("gust")


def w_noise_p() -> control.StateSpace:
    """Roll-rate gyro noise ``0.0003 (100 s + 1)/(2 s + 1)`` (rad/s)."""
    return weight("noise_p")


def w_noise_r() -> control.StateSpace:
    """Yaw-rate gyro noise, identical to :func:`w_noise_p`."""
    return weight("noise_r")


def w_noise_ny() -> control.StateSpace:
    """Accelerometer noise ``0.25 (20 s + 1)/(0.1 s + 1)`` (ft/s²)."""
    return weight("noise_ny")


def w_noise_phi() -> control.StateSpace:
    """Bank-angle (navigation package) noise ``0.0007 (100 s + 1)/(0.5 s + 1)`` (rad)."""
    return weight("noise_phi")


def w_noise() -> control.StateSpace:
    """``diag(W_p, W_r, W_ny, W_phi)`` (4 states), channel order :data:`NOISE_ORDER`."""
    parts = [weight(f"noise_{k}") for k in NOISE_ORDER]
    sys = control.append(*parts)
    return control.ss(sys.A, sys.B, sys.C, sys.D, inputs=[f"eta_{k}" for k in NOISE_ORDER],
                      outputs=[f"n_{k}" for k in NOISE_ORDER], name="W_noise")


def w_phi_cmd() -> control.StateSpace:
    """Bank-angle command weight ``0.5 (0.5 s + 1)/(2 s + 1)`` (rad)."""
    return weight("phi_cmd")


def ideal_model() -> control.StateSpace:
    """Ideal bank-angle response ``1.44/(s² + 1.68 s + 1.44)`` (2 states)."""
    return weight("ideal")


def w_perf_ny() -> control.StateSpace:
    """Lateral-acceleration error weight ``0.8 (s + 1)/(10 s + 1)`` (1.25 ft/s² tolerated at low frequency)."""
    return weight("perf_ny")


def w_perf_turn() -> control.StateSpace:
    """Turn-coordination error weight ``500 (s + 1)/(100 s + 1)`` on ``r − 0.037 φ``."""
    return weight("perf_turn")


def w_perf_bank() -> control.StateSpace:
    """Bank-tracking error weight ``250 (s + 1)/(100 s + 1)`` on ``φ − φ_ideal``."""
    return weight("perf_bank")
