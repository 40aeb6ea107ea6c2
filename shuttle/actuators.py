"""Elevon and rudder actuators, and the actuator *cases* the study compares.

Each actuator maps the electrical command ``u`` to the surface deflection through

    u  →  W_delay(s)  →  ω² / (s² + 2ζωs + ω²)  →  θ,

    W_delay(s) = (s² − 2ζ_d ω_d s + ω_d²) / (s² + 2ζ_d ω_d s + ω_d²),   ω_d = 173 rad/s, ζ_d = 0.866,

a second-order all-pass (Padé-like) model of the digital implementation's delay followed by the
second-order surface dynamics. The model has 1 input and 3 outputs ``[θ, θ̇, θ̈]`` (the performance
weights penalise all three) and 4 states (2 without the delay).

An :class:`ActuatorCase` fixes both actuators. The three cases of the assignment are in :data:`CASES`;
any other one is a one-liner, e.g.::

    ActuatorCase.scaled(0.8)                                   # both ω and ζ at 80 %, delay kept
    ActuatorCase.original().with_delay(rudder=False)           # delay on the elevon only
    dataclasses.replace(ORIGINAL, elevon=Actuator(15.0, 0.7))  # any parameters
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass

import control
import numpy as np

__all__ = ["DELAY_OMEGA", "DELAY_ZETA", "ACTUATOR_OUTPUTS", "delay_model", "surface_model", "Actuator",
           "ActuatorCase", "ORIGINAL", "NO_DELAY", "SLOW_ACTUATORS", "CASES", "get_case"]

#: Delay approximation used by the guide for both surfaces.
DELAY_OMEGA = 173.0
DELAY_ZETA = 0.866
#: Nominal surface parameters (rad/s, dimensionless).
ELEVON_OMEGA, ELEVON_ZETA = 14.0, 0.72
RUDDER_OMEGA, RUDDER_ZETA = 21.0, 0.75

#: Output names of an actuator model.
ACTUATOR_OUTPUTS = ("theta", "theta_dot", "theta_ddot")

def _check_positive(**values):
    for key, val in values.items():
        if not (isinstance(val, (int, float, np.floating, np.integer)) and np.isfinite(val) and val > 0):
            raise ValueError(f"{key} must be a positive finite number, got {val!r}")



def delay_model(omega: float = DELAY_OMEGA, zeta: float = DELAY_ZETA) -> control.StateSpace:
    """SISO all-pass ``(s² − 2ζωs + ω²)/(s² + 2ζωs + ω²)`` (|W(jν)| = 1 for all ν), 2 states.

    Written as ``1 − 4ζω s/(s² + 2ζωs + ω²)`` in a realisation whose two states have comparable size
    (``A = [[0, ω], [−ω, −2ζω]]``, ``b = c = ±2√(ζω)``): the companion form would put ω² = 3·10⁴ in A
    and make the interconnection needlessly badly scaled for the Riccati solvers.
    """
    _check_positive(omega=omega, zeta=zeta)
    g = 2.0 * np.sqrt(zeta * omega)
    a = np.array([[0.0, omega], [-omega, -2.0 * zeta * omega]])
    # c (sI − A)⁻¹ b = (−g)(g) s / (s² + 2ζωs + ω²) = −4ζω s / (...)
    return control.ss(a, [[0.0], [g]], [[0.0, -g]], [[1.0]],
                      states=["d1", "d2"], inputs=["u"], outputs=["v"], name="delay")


def surface_model(omega: float, zeta: float) -> control.StateSpace:
    """Surface dynamics ``ω²/(s² + 2ζωs + ω²)`` with outputs ``[θ, θ̇, θ̈]``; states ``[θ, θ̇]``.

    ``θ̈ = −ω²θ − 2ζωθ̇ + ω² v`` has a direct feedthrough ``ω²`` from the input ``v``; that term is what
    makes the actuator-acceleration penalty give the H∞ problem a full-rank D12.
    """
    _check_positive(omega=omega, zeta=zeta)
    w2 = omega * omega
    a = np.array([[0.0, 1.0], [-w2, -2.0 * zeta * omega]])
    b = np.array([[0.0], [w2]])
    c = np.vstack([np.eye(2), a[1:2]])
    d = np.array([[0.0], [0.0], [w2]])
    return control.ss(a, b, c, d, states=["theta", "theta_dot"], inputs=["v"],
                      outputs=list(ACTUATOR_OUTPUTS), name="surface")


@dataclass(frozen=True)
class Actuator:
    """One surface actuator: natural frequency ``omega`` (rad/s), damping ``zeta``, delay present or not."""

    omega: float
    zeta: float
    delay: bool = True
    delay_omega: float = DELAY_OMEGA
    delay_zeta: float = DELAY_ZETA

    def __post_init__(self):
        _check_positive(omega=self.omega, zeta=self.zeta, delay_omega=self.delay_omega,
                        delay_zeta=self.delay_zeta)

    @property
    def nstates(self) -> int:
        return 4 if self.delay else 2

    def scaled(self, omega_factor: float, zeta_factor: float | None = None) -> "Actuator":
        """Same actuator with ω·omega_factor and ζ·zeta_factor (default: the same factor); delay untouched."""
        zf = omega_factor if zeta_factor is None else zeta_factor
        return dataclasses.replace(self, omega=self.omega * omega_factor, zeta=self.zeta * zf)

    def model(self, name: str = "actuator") -> control.StateSpace:
        """State space of ``u → [θ, θ̇, θ̈]``: the delay (if present) in series before the surface.

        States ``[θ, θ̇, d1, d2]`` with the delay, ``[θ, θ̇]`` without.
        """
        surf = surface_model(self.omega, self.zeta)
        if not self.delay:
            return control.ss(surf.A, surf.B, surf.C, surf.D, states=["theta", "theta_dot"],
                              inputs=["u"], outputs=list(ACTUATOR_OUTPUTS), name=name)
        dl = delay_model(self.delay_omega, self.delay_zeta)
        # Series u → delay (v = Cd z + Dd u) → surface: x' = As x + Bs v, z' = Ad z + Bd u.
        a = np.block([[surf.A, surf.B @ dl.C], [np.zeros((2, 2)), dl.A]])
        b = np.vstack([surf.B @ dl.D, dl.B])
        c = np.hstack([surf.C, surf.D @ dl.C])
        d = surf.D @ dl.D
        return control.ss(a, b, c, d, states=["theta", "theta_dot", "d1", "d2"], inputs=["u"],
                          outputs=list(ACTUATOR_OUTPUTS), name=name)


@dataclass(frozen=True)
class ActuatorCase:
    """Both actuators of one study case. ``name`` only labels printouts and stored controllers."""

    elevon: Actuator
    rudder: Actuator
    name: str = "custom"

    @classmethod
    def original(cls) -> "ActuatorCase":
        """The guide's actuators: elevon (14 rad/s, 0.72), rudder (21 rad/s, 0.75), both with the delay."""
        return cls(Actuator(ELEVON_OMEGA, ELEVON_ZETA), Actuator(RUDDER_OMEGA, RUDDER_ZETA), "original")

    @classmethod
    def scaled(cls, omega_factor: float, zeta_factor: float | None = None, *, delay: bool = True,
               name: str | None = None) -> "ActuatorCase":
        """Original actuators with ω and ζ of BOTH surfaces multiplied (ζ by ``zeta_factor``, default same)."""
        base = cls.original().with_delay(elevon=delay, rudder=delay)
        zf = omega_factor if zeta_factor is None else zeta_factor
        label = name or f"scaled(omega={omega_factor:g}, zeta={zf:g}{'' if delay else ', no delay'})"
        return cls(base.elevon.scaled(omega_factor, zf), base.rudder.scaled(omega_factor, zf), label)

    def with_delay(self, elevon: bool | None = None, rudder: bool | None = None,
                   name: str | None = None) -> "ActuatorCase":
        """Copy with the delay switched on/off per surface (``None`` keeps it as it is)."""
        ele = self.elevon if elevon is None else dataclasses.replace(self.elevon, delay=bool(elevon))
        rud = self.rudder if rudder is None else dataclasses.replace(self.rudder, delay=bool(rudder))
        return ActuatorCase(ele, rud, name or self.name)

    @property
    def nstates(self) -> int:
        """States of both actuator models together (8 with both delays, 4 without)."""
        return self.elevon.nstates + self.rudder.nstates

    def describe(self) -> dict:
        """Plain-dict description (for printouts and the provenance of stored controllers)."""
        return {"name": self.name, "elevon": dataclasses.asdict(self.elevon),
                "rudder": dataclasses.asdict(self.rudder)}


ORIGINAL = ActuatorCase.original()
NO_DELAY = ORIGINAL.with_delay(elevon=False, rudder=False, name="no_delay")
SLOW_ACTUATORS = ActuatorCase.scaled(0.9, name="slow_actuators")

#: The assignment's three cases, in the order the study reports them.
CASES: dict[str, ActuatorCase] = {c.name: c for c in (ORIGINAL, NO_DELAY, SLOW_ACTUATORS)}


def get_case(case: "str | ActuatorCase") -> ActuatorCase:
    """Resolve a case name (``"original"``, ``"no_delay"``, ``"slow_actuators"``; ``-``/space accepted for
    ``_``, case-insensitive) or pass an :class:`ActuatorCase` through unchanged."""
    if isinstance(case, ActuatorCase):
        return case
    if isinstance(case, str):
        key = case.strip().lower().replace("-", "_").replace(" ", "_")
        if key in CASES:
            return CASES[key]
        raise ValueError(f"unknown actuator case {case!r}; known cases: {', '.join(CASES)} "
                         "(or pass an ActuatorCase, e.g. ActuatorCase.scaled(0.8))")
    raise TypeError(f"case must be a case name or an ActuatorCase, got {type(case).__name__}")
