r"""The loop that flies: the Shuttle's 20 Hz implementation of a continuous controller, in one place.

* **Plant side**: ``olsim(case)`` driven through a zero-order hold at ``T = 1/20 s``, sampled at the same
  instants (ideal sampler), integrated exactly (:mod:`mubounds.sampled`, :mod:`mubounds.simulation`).
* **Controller**: the stored continuous controller discretised at ``T`` by one of :data:`DISCRETISATIONS`;
  the default is the bilinear (Tustin) emulation, what a flight-control engineer implements (decision
  record 0017: with the ZOH equivalent k_mu's 20 Hz loop has a mode at ζ = 0.0004 at an aero corner).
* **Computation delay** ``τ ∈ [0, T]`` between a sample and its command (0 by default, as the guide's
  simulation).
* **Two readings** (:data:`READINGS`). The guide's μ model carries a second-order all-pass (ω = 173 rad/s,
  ζ = 0.866) in each actuator "to model the digital implementation": its low-frequency phase delay is
  ``4ζ/ω = 20 ms``, while a hold delays by ``T/2 = 25 ms`` (phase ``−ωT/2``) and sampling folds everything
  above ``π/T = 62.8 rad/s``. ``"guide"``: olsim with the all-pass *and* the hold, as the guide simulates;
  ``"hold_only"``: the all-pass replaced by the real hold.
"""

from __future__ import annotations

import math

import control

from mubounds.errors import MuInputError
from mubounds.sampled import SampledLoop, sampled_loop

from .actuators import ActuatorCase, get_case
from .interconnection import olsim

__all__ = ["CONTROLLER_RATE", "PERIOD", "DISCRETISATIONS", "DEFAULT_DISCRETISATION", "PREWARP_FREQUENCY",
           "READINGS", "ALLPASS_DELAY", "HOLD_DELAY", "discretise", "implemented_plant", "implemented_loop"]

CONTROLLER_RATE = 20.0                   # Hz (seed, "Time Simulations")
PERIOD = 1.0 / CONTROLLER_RATE
#: Controller discretisations: ZOH equivalent (step invariant), Tustin, Tustin prewarped at
#: :data:`PREWARP_FREQUENCY`. (Matched pole-zero is defined for SISO transfer functions only; the 5-input
#: controllers would need it per channel, a non-minimal realisation: not offered.)
DISCRETISATIONS = ("tustin", "zoh", "tustin_prewarp")
DEFAULT_DISCRETISATION = "tustin"
#: rad/s: where the μ designs' least-damped 20 Hz mode sits (5.7 rad/s), so prewarping keeps it in place.
PREWARP_FREQUENCY = 5.7
READINGS = ("guide", "hold_only")
ALLPASS_DELAY = 4 * 0.866 / 173.0        # s: low-frequency phase delay 4ζ/ω of the guide's all-pass
HOLD_DELAY = PERIOD / 2                  # s: the zero-order hold's


def discretise(controller: control.StateSpace, method: str = DEFAULT_DISCRETISATION) -> control.StateSpace:
    """The continuous ``controller`` at ``T = 1/20 s`` by ``method`` (one of :data:`DISCRETISATIONS`);
    a controller already discrete at ``T`` is returned as it is."""
    if method not in DISCRETISATIONS:
        raise MuInputError(f"method must be one of {DISCRETISATIONS}, got {method!r}")
    if controller.dt not in (0, None):
        if controller.dt is True or not math.isclose(float(controller.dt), PERIOD, rel_tol=1e-9):
            raise MuInputError(f"controller is discrete at dt = {controller.dt}, not at T = {PERIOD} s")
        return controller
    if method == "tustin_prewarp":
        return control.sample_system(controller, PERIOD, method="bilinear", prewarp_frequency=PREWARP_FREQUENCY)
    return control.sample_system(controller, PERIOD, method={"tustin": "bilinear"}.get(method, method))


def implemented_plant(case: "str | ActuatorCase" = "original", reading: str = "guide") -> control.StateSpace:
    """The continuous plant the hold drives: ``olsim(case)`` (``"guide"``) or the same actuators without the
    all-pass (``"hold_only"``)."""
    if reading not in READINGS:
        raise MuInputError(f"reading must be one of {READINGS}, got {reading!r}")
    case = get_case(case)
    if reading == "hold_only":
        case = case.with_delay(elevon=False, rudder=False, name=f"{case.name}, hold only")
    return olsim(case)


def implemented_loop(controller: control.StateSpace, case: "str | ActuatorCase" = "original", *,
                     reading: str = "guide", discretisation: str = DEFAULT_DISCRETISATION,
                     computation_delay: float = 0.0) -> SampledLoop:
    """The 20 Hz sampled-data loop of ``controller`` on ``case`` with the nine real aero parameters of olsim's
    first channels, for :func:`mubounds.sampled.sampled_stability_margin` and
    :func:`mubounds.sampled.sampled_damping` (``reading``, ``discretisation``, ``computation_delay`` as in the
    module docstring)."""
    return sampled_loop(implemented_plant(case, reading), discretise(controller, discretisation), 9,
                        computation_delay=computation_delay)
