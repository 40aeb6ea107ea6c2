"""mubounds: certified upper and lower bounds on the structured singular value μ.

Entry points: :func:`mu_upper` (:mod:`.upper`: a dispatcher over registered LMI solvers), :func:`mu_lower`
(:mod:`.lower`: power iterations, the real-parameter search), :func:`mu_sweep` (:mod:`.sweep`: bounds on a
frequency grid, the peak refined), :func:`mu_peak` (:mod:`.axis`: a bound certified on whole frequency
intervals covering [0, ∞]), :func:`mu_bnb` (:mod:`.bnb`: branch and bound on real parameters).
Underneath: :mod:`.structure`, :mod:`.certificate` (why a number is a bound), :mod:`.duality` (how far it is
from the LMI optimum), :mod:`.balancing`, :mod:`.frequency`. Above the analysis: :mod:`.synthesis` (H∞,
D-K and mixed μ-synthesis, controller reduction) and :mod:`.simulation` (sampled-data time responses).
"""

from .errors import MuError, MuInputError, MuSolverWarning, MuTypeError, UnstableSystemError
from .structure import Block, BlockStructure, as_structure, complex_scalar, full_block, real_scalar
from .certificate import Scalings
from .results import BoundStack, LowerBound, UpperBound
from .upper import mu_upper
from .lower import mu_lower
from .frequency import check_stable, frequency_response
from .sweep import SweepResult, mu_sweep
from .axis import PeakCertificate, mu_peak
from .bnb import BnbResult, mu_bnb

__all__ = [
    "mu_upper", "mu_lower", "mu_sweep", "SweepResult", "mu_peak", "PeakCertificate",
    "frequency_response", "check_stable",
    "Block", "BlockStructure", "as_structure", "complex_scalar", "full_block", "real_scalar",
    "Scalings", "UpperBound", "LowerBound", "BoundStack",
    "MuError", "MuInputError", "MuTypeError", "MuSolverWarning", "UnstableSystemError",
    "mu_bnb", "BnbResult",
]
