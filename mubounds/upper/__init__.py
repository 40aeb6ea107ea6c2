"""Upper bounds on μ: the public :func:`mu_upper` (:mod:`._dispatch`) over a registry of LMI solvers
(:data:`SOLVERS`: the structured interior-point method :mod:`._structured`, the general Dinkelbach path
:mod:`._dinkelbach` with its step SDP :mod:`._sdp` on the model :mod:`._lmi_model`)."""

from ._dispatch import BACKENDS, UPPER_METHODS, mu_upper
from ._registry import SOLVERS, PointSolution, Solver
from ._structured import Status, StructuredOutcome, solve_stack, supports

__all__ = ["mu_upper", "UPPER_METHODS", "BACKENDS", "SOLVERS", "Solver", "PointSolution", "Status",
           "StructuredOutcome", "solve_stack", "supports"]
