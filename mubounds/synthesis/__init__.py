"""μ-synthesis: mixed real/complex D,G-K iteration (:mod:`.mixed`).

Complex D-K iteration stays in :mod:`mubounds.dkit` (its pieces — D fits, the verified K-step, balanced
truncation — are reused here).
"""

from .mixed import (DGKRecord, DGKResult, ShiftFit, dgk_iteration, fit_shift, mixed_scaled_plant,
                    mixed_scalings, mixed_structure)

__all__ = ["DGKRecord", "DGKResult", "ShiftFit", "dgk_iteration", "fit_shift", "mixed_scaled_plant",
           "mixed_scalings", "mixed_structure"]
