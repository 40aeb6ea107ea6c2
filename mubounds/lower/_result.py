r"""The checked result of a lower-bound search at one matrix, and the check every returned value passes."""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from ..results import check_lower_witness

__all__ = ["LowerPoint"]

_WITNESS_TOL = 1e-9      # relative singularity / norm tolerance a returned witness must meet


@dataclass(frozen=True)
class LowerPoint:
    """A checked lower bound at one matrix: ``μ ≥ value`` with witness ``delta`` (m×p, structured,
    ``max_i σ̄(Δ_i) = 1/value``, ``I − Δ M`` singular). ``value == 0`` and ``delta == 0`` when no
    destabilising perturbation was found."""

    value: float
    delta: np.ndarray = field(repr=False)
    method: str
    iterations: int = 0
    note: str = ""


def _checked(M, s, delta, value, method, iterations, note) -> LowerPoint | None:
    """The candidate as a :class:`LowerPoint` if its witness passes the check at ``_WITNESS_TOL``."""
    if delta is None or not (np.isfinite(value) and value > 0):
        return None
    chk = check_lower_witness(M, s, delta, value, _WITNESS_TOL)
    if not chk.ok:
        return None
    return LowerPoint(float(value), delta, method, iterations, note)


def _zero(L, iterations, note) -> LowerPoint:
    return LowerPoint(0.0, np.zeros((L.m, L.p), dtype=complex), "none", iterations, note)


def _better(a: LowerPoint | None, b: LowerPoint | None) -> LowerPoint | None:
    """The larger of two checked results (either may be missing)."""
    if a is None or (b is not None and b.value > a.value):
        return b
    return a
