"""Rigid-body lateral model of the Space Shuttle at Mach 0.9, with its aero-coefficient uncertainty.

The aircraft ``AC`` is the upper LFT of the nominal model :func:`acnom` with the structured perturbation

    pert_in = W_L · diag(δ_1, …, δ_9) · W_R · pert_out,      δ_k real, |δ_k| ≤ 1,

where ``pert_out = [β, θ_ele, θ_rud]`` and ``pert_in`` enters as increments of side force, yawing moment
and rolling moment. ``W_L · diag(δ) · W_R`` is then exactly the 3×3 matrix ``[r_ij δ_ij]`` of the
guide's "nominal coefficient plus perturbation" model (rows: side force, yawing, rolling moment;
columns: β, θ_ele, θ_rud).

All numbers are the 3–4 digit values of ``shared/reference/shuttle-model-data.md`` (they agree with the
seed's 2-digit listing to its printed precision).
"""

from __future__ import annotations

import control
import numpy as np

__all__ = ["STATES", "INPUTS", "OUTPUTS", "A", "B", "C", "D", "W_L", "W_R", "REFERENCE_POLES", "acnom",
           "aero_perturbation"]

#: State names of :func:`acnom`: sideslip (rad), roll rate (rad/s), yaw rate (rad/s), bank angle (rad).
STATES = ("beta", "p", "r", "phi")
#: Inputs: three perturbation channels, then elevon and rudder deflection (rad) and lateral gust (ft/s).
INPUTS = ("pert1i", "pert2i", "pert3i", "theta_ele", "theta_rud", "gust")
#: Outputs: three perturbation channels (β + tiny gust feedthrough, θ_ele, θ_rud), then p, r, n_y (ft/s²), φ.
OUTPUTS = ("pert1o", "pert2o", "pert3o", "p", "r", "ny", "phi")

A = np.array([
    [-0.0946, 0.141, -0.99, 0.0364],
    [-3.59, -0.428, 0.281, 0.0],
    [0.395, -0.0126, -0.0814, 0.0],
    [0.0, 1.0, -0.141, 0.0],
])
_Bp = np.array([
    [0.0128, 0.0, 0.0],
    [0.0, -0.0311, -3.12],
    [0.0, -0.19, -0.0644],
    [0.0, 0.0, 0.0],
])
_Bu = np.array([
    [-0.0124, 0.0102, -1.09e-7],
    [6.57, 1.26, -4.13e-6],
    [0.378, -0.256, 4.53e-7],
    [0.0, 0.0, 0.0],
])
B = np.hstack([_Bp, _Bu])
C = np.array([
    [1.0, 0.0, 0.0, 0.0],
    [0.0, 0.0, 0.0, 0.0],
    [0.0, 0.0, 0.0, 0.0],
    [0.0, 1.0, 0.0, 0.0],
    [0.0, 0.0, 1.0, 0.0],
    [-68.0, -1.74, -4.06, -3.72e-5],
    [0.0, 0.0, 0.0, 1.0],
])
D = np.array([
    # pert1i pert2i pert3i  theta_ele theta_rud  gust
    [0.0, 0.0, 0.0, 0.0, 0.0, 1.15e-6],      # pert1o = beta (+ gust feedthrough)
    [0.0, 0.0, 0.0, 1.0, 0.0, 0.0],          # pert2o = theta_ele
    [0.0, 0.0, 0.0, 0.0, 1.0, 0.0],          # pert3o = theta_rud
    [0.0, 0.0, 0.0, 0.0, 0.0, 0.0],          # p
    [0.0, 0.0, 0.0, 0.0, 0.0, 0.0],          # r
    [11.1, -11.1, -11.1, 26.7, -2.95, -7.81e-5],  # ny
    [0.0, 0.0, 0.0, 0.0, 0.0, 0.0],          # phi
])
for _m in (A, B, C, D):
    _m.flags.writeable = False  # module constants: a caller must copy before changing them

#: Left factor of the aero uncertainty (3×9): column k scales δ_k into pert1i/pert2i/pert3i.
#: Blocks of three columns act on β, θ_ele and θ_rud respectively (see :data:`W_R`).
W_L = np.hstack([
    np.diag([2.194, -1.517, -0.718]),
    np.diag([-1.327, 1.347, 0.5185]),
    np.diag([-0.3656, 0.8667, 0.2347]),
])
#: Right factor (9×3): δ_1..3 see β (pert1o), δ_4..6 see θ_ele (pert2o), δ_7..9 see θ_rud (pert3o).
W_R = np.kron(np.eye(3), np.ones((3, 1)))
W_L.flags.writeable = False
W_R.flags.writeable = False

#: Open-loop poles printed in the reference (Dutch roll pair, roll subsidence, spiral).
REFERENCE_POLES = (-0.0944 + 0.942j, -0.0944 - 0.942j, -0.393, -0.0218)


def acnom() -> control.StateSpace:
    """Nominal aircraft ``acnom``: 4 states, 6 inputs, 7 outputs (names in :data:`INPUTS`/:data:`OUTPUTS`).

    ``x' = A x + B [pert_in; θ_ele; θ_rud; gust]``, ``[pert_out; p; r; n_y; φ] = C x + D [...]``.
    A fresh system is returned on every call (its matrices are copies of the module constants).
    """
    return control.ss(A.copy(), B.copy(), C.copy(), D.copy(),
                      states=list(STATES), inputs=list(INPUTS), outputs=list(OUTPUTS), name="acnom")


def aero_perturbation(delta) -> np.ndarray:
    """The 3×3 feedback ``W_L · diag(δ) · W_R`` from ``[β, θ_ele, θ_rud]`` to ``pert_in`` for 9 real δ's.

    Entry (i, j) is ``r_ij δ_ij`` in the guide's notation (i: force/moment, j: β/θ_ele/θ_rud).
    """
    delta = np.asarray(delta, dtype=float).reshape(-1)
    if delta.shape != (9,):
        raise ValueError(f"delta must hold 9 real values, got shape {delta.shape}")
    return W_L @ np.diag(delta) @ W_R
