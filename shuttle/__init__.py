"""Space Shuttle lateral-axis robustness study (the toolbox guide's chapter, three actuator cases).

Model and interconnections::

    from shuttle import olic, olsim, closed_loop, load_controller
    P = olic("no_delay")                     # 17 inputs, 23 outputs, 19 states
    clp = closed_loop(P, load_controller("k_h"))   # 18×15 closed loop

Cases: :data:`CASES` (``original``, ``no_delay``, ``slow_actuators``) or any :class:`ActuatorCase`.
``python -m shuttle`` prints a summary of the three cases.
"""

from .actuators import CASES, ORIGINAL, NO_DELAY, SLOW_ACTUATORS, Actuator, ActuatorCase, get_case
from .aircraft import W_L, W_R, acnom
from .interconnection import (BLK_PERF, BLK_RP, BLK_RS_COMPLEX, BLK_RS_REAL, CL_PERF_IN, CL_PERF_OUT, CL_PERT,
                               closed_loop, hinf_plant, olic, olsim, select)

# The controller functions are imported on first use, so that `python -m shuttle.controllers` does not
# find its own module already imported by the package (runpy warns about that).
_LAZY = {"load_controller", "save_controller", "design_k_h", "controller_metadata",
         "available_controllers", "ControllerNotFoundError"}


def __getattr__(name):
    if name in _LAZY:
        from . import controllers
        return getattr(controllers, name)
    raise AttributeError(f"module 'shuttle' has no attribute {name!r}")


__all__ = [
    "acnom", "W_L", "W_R",
    "Actuator", "ActuatorCase", "CASES", "ORIGINAL", "NO_DELAY", "SLOW_ACTUATORS", "get_case",
    "olic", "olsim", "closed_loop", "select", "hinf_plant", "CL_PERT", "CL_PERF_OUT", "CL_PERF_IN",
    "BLK_RS_COMPLEX", "BLK_RS_REAL", "BLK_PERF", "BLK_RP",
    *sorted(_LAZY),
]
