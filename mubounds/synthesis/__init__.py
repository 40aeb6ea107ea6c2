"""μ-synthesis: mixed real/complex D,G-K iteration (:mod:`.mixed`) and direct descent of the mixed bound
over the controller (:mod:`.direct`, what made the shuttle's k_mu).

Complex D-K iteration stays in :mod:`mubounds.dkit` (its pieces — D fits, the verified K-step, balanced
truncation — are reused here).
"""

from .direct import DescentRecord, DescentResult, fixed_scaling_bound, mixed_mu_descent
from .mixed import (DGKRecord, DGKResult, ShiftFit, dgk_iteration, fit_shift, mixed_scaled_plant,
                    mixed_scalings, mixed_structure)

__all__ = ["DescentRecord", "DescentResult", "fixed_scaling_bound", "mixed_mu_descent", "DGKRecord", "DGKResult", "ShiftFit", "dgk_iteration", "fit_shift", "mixed_scaled_plant",
           "mixed_scalings", "mixed_structure"]
