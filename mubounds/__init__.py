"""mubounds: certified upper and lower bounds on the structured singular value μ.

Public entry points: :func:`mu_upper`, :func:`mu_lower` (and, for frequency sweeps, :func:`mu_sweep`).
"""

from .errors import MuError, MuInputError, MuSolverWarning, MuTypeError, UnstableSystemError
from .structure import Block, BlockStructure, as_structure, complex_scalar, full_block, real_scalar
from .certificate import Scalings
from .results import BoundStack, LowerBound, UpperBound
from .upper import mu_upper
from .lower import mu_lower
from .frequency import check_stable, frequency_response
from .sweep import SweepResult, mu_sweep
from .bnb import BnbResult, mu_bnb

__all__ = [
    "mu_upper", "mu_lower", "mu_sweep", "SweepResult", "frequency_response", "check_stable",
    "Block", "BlockStructure", "as_structure", "complex_scalar", "full_block", "real_scalar",
    "Scalings", "UpperBound", "LowerBound", "BoundStack",
    "MuError", "MuInputError", "MuTypeError", "MuSolverWarning", "UnstableSystemError",
    "mu_bnb", "BnbResult",
]
