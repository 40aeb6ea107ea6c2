r"""Controller reduction: balanced truncation of a controller (:func:`balanced_truncation`) and its effect
on the closed loop's peak μ upper bound (:func:`reduce_controller`, :class:`ReductionStep`); with the
closed-loop μ evaluation every synthesis step uses (``_evaluate``).
"""

from __future__ import annotations

import logging
import math
import warnings
from dataclasses import dataclass, field

import control
import numpy as np

from ..errors import MuSolverWarning
from ..structure import as_structure
from ..upper import mu_upper
from .dscalings import _dk_structure
from .hinf import frequency_response, lower_lft

__all__ = ["ReductionStep", "balanced_truncation", "reduce_controller"]


log = logging.getLogger(__name__)


def _say(verbose, msg):
    """Progress of a synthesis step: INFO when ``verbose``, DEBUG otherwise (the engine logs, never prints)."""
    log.log(logging.INFO if verbose else logging.DEBUG, msg)


def _evaluate(plant, K, s, omega, mu_method, mu_options):
    """Closed loop, its stability, the μ upper bound stack on omega, peak frequency."""
    cl = lower_lft(plant, K)
    stable = (not cl.nstates) or bool(np.max(np.linalg.eigvals(cl.A).real) < 0)
    H = frequency_response(cl, omega)
    if not stable:
        return np.full(len(omega), math.inf), None, math.nan, False
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always", MuSolverWarning)
        ub = mu_upper(H, s, method=mu_method, **mu_options)
    mu = ub.value
    k = int(np.argmax(mu))
    return mu, (H, ub, len([w for w in caught if issubclass(w.category, MuSolverWarning)])), \
        float(omega[k]), True


@dataclass(frozen=True)
class ReductionStep:
    """Balanced truncation of a controller to ``order`` states and its effect on the peak μ upper bound
    (``mu_peak`` is ``inf`` when the reduced controller does not stabilise the plant)."""

    order: int
    mu_peak: float
    mu_peak_frequency: float
    stable: bool
    controller: control.StateSpace = field(repr=False)


def balanced_truncation(K: control.StateSpace, order: int) -> control.StateSpace:
    """Balanced truncation of ``K`` to ``order`` states (SLICOT ``AB09MD``/``AB09AD`` through
    ``control.balred``; an unstable part is kept whole, so the result may have more states than asked).
    Channel names are kept."""
    if order >= K.nstates:
        return K
    Kr = control.balred(K, order, method="truncate")
    return control.ss(Kr.A, Kr.B, Kr.C, Kr.D, inputs=list(K.input_labels), outputs=list(K.output_labels),
                      name=f"{K.name}_r{Kr.nstates}")


def reduce_controller(plant, K, blk, nmeas, ncon, omega, orders, *, mu_method="lmi", mu_options=None,
                      verbose=True, keep_real: bool = False) -> tuple[ReductionStep, ...]:
    """Balanced truncation of ``K`` to each of ``orders`` and the peak μ upper bound of the closed loop
    with ``plant`` on ``omega``: complex μ (``blk`` with real blocks complexified), or with ``keep_real``
    the mixed μ of ``blk`` as given (for D,G-K designs)."""
    s = as_structure(blk) if keep_real else _dk_structure(blk)
    out = []
    for n in orders:
        try:
            Kr = balanced_truncation(K, int(n))
        except Exception as exc:  # noqa: BLE001 - SLICOT errors: report and go on
            _say(verbose, f"    reduction to {n}: failed ({exc})")
            continue
        mu, _, wk, stable = _evaluate(plant, Kr, s, omega, mu_method, mu_options or {})
        out.append(ReductionStep(int(Kr.nstates), float(np.max(mu)) if stable else math.inf,
                                 wk, stable, Kr))
        _say(verbose, f"    reduced to {Kr.nstates:3d} states: peak mu {out[-1].mu_peak:.4f}"
                      f"{'' if stable else ' (UNSTABLE closed loop)'}")
    return tuple(out)
