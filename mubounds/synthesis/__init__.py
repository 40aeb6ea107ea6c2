"""Synthesis: controllers designed against a generalised plant, in layers (each module imports only those
before it).

* :mod:`.hinf` — fixed-γ H∞ synthesis (SLICOT ``SB10FD``) and the verified γ bisection.
* :mod:`.dscale_fit` — stable, minimum-phase rational fits of D-scaling magnitudes.
* :mod:`.dscalings` — per-block D-scalings from μ certificates, their fits per block, the scaled plant.
* :mod:`.reduction` — balanced truncation of a controller and its closed-loop peak μ.
* :mod:`.dk` — complex D-K iteration (the K-step, the loop, its records).
* :mod:`.mixed` — mixed real/complex D,G-K iteration; :mod:`.direct` — direct descent of a smoothed maximum
  of the mixed bound over the controller; :mod:`.minimax` — trust-region minimax steps on the eigenvalue
  clusters of the mixed bound (what makes the shuttle's k_mu).
"""

from .hinf import (HinfResult, HinfStep, HinfSynthesisError, default_omega, hinf_fixed_gamma, hinfsyn_bisect,
                   lower_lft, peak_gain)
from .dscale_fit import MagnitudeFit, fit_magnitude
from .dscalings import block_scalings, fit_scalings, scaled_plant
from .reduction import ReductionStep, balanced_truncation, reduce_controller
from .dk import DKRecord, DKResult, dk_iteration
from .direct import DescentRecord, DescentResult, fixed_scaling_bound, mixed_mu_descent
from .minimax import cluster_model, mixed_mu_minimax
from .mixed import (DGKRecord, DGKResult, ShiftFit, dgk_iteration, fit_shift, mixed_scaled_plant,
                    mixed_scalings, mixed_structure)

__all__ = [
    "HinfResult", "HinfStep", "HinfSynthesisError", "default_omega", "hinf_fixed_gamma", "hinfsyn_bisect",
    "lower_lft", "peak_gain",
    "MagnitudeFit", "fit_magnitude", "block_scalings", "fit_scalings", "scaled_plant",
    "ReductionStep", "balanced_truncation", "reduce_controller", "DKRecord", "DKResult", "dk_iteration",
    "DescentRecord", "DescentResult", "fixed_scaling_bound", "mixed_mu_descent", "DGKRecord", "DGKResult",
    "ShiftFit", "dgk_iteration", "fit_shift", "mixed_scaled_plant", "mixed_scalings", "mixed_structure",
    "cluster_model", "mixed_mu_minimax",
]
