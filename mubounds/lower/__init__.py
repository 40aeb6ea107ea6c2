r"""μ lower bounds with their witnesses: :func:`mu_lower` (public) over the per-matrix search of
:mod:`._point`."""

from __future__ import annotations

import numpy as np

from ..results import LowerBound, check_lower_witness, stack
from ..structure import BlockStructure, as_structure
from ..validation import as_matrix_stack, check_positive_float, check_positive_int
from ._point import LowerPoint, lower_bound_point

__all__ = ["mu_lower", "LowerPoint", "lower_bound_point"]


def _lower_point(M: np.ndarray, s: BlockStructure, rng, warm, *, restarts: int, max_iter: int,
                 time_limit: float) -> LowerBound:
    nrm = float(np.linalg.norm(M, 2))
    zero = np.zeros((s.m, s.p), complex)
    if nrm == 0.0:
        return LowerBound(0.0, zero, "zero matrix", s, M, 0, 1.0, "M = 0: every Δ leaves I − MΔ = I")
    pt = lower_bound_point(M / nrm, s, rng=rng, restarts=restarts, max_iter=max_iter, time_limit=time_limit,
                           warm_delta=None if warm is None else warm * nrm)
    value, delta = float(pt.value) * nrm, np.asarray(pt.delta, complex) / nrm
    if value > 0:
        chk = check_lower_witness(M, s, delta, value)
        if not chk:
            return LowerBound(0.0, zero, pt.method, s, M, pt.iterations, 1.0,
                              f"candidate {value:.6g} rejected: {chk.reason}")
        return LowerBound(value, delta, pt.method, s, M, pt.iterations, chk.singularity, pt.note)
    return LowerBound(0.0, zero, pt.method, s, M, pt.iterations, 1.0, pt.note or "no destabilising Δ found")


def mu_lower(M, blk, *, seed: int = 0, restarts: int = 4, max_iter: int = 200, time_limit: float = 2.0,
             warm_start: bool = True):
    r"""Lower bound on ``μ_Δ(M)`` with its witness: the worst-case perturbation ``delta`` (m×p, the block
    structure of ``blk``, ``max_i σ̄(Δ_i) = 1/value``) for which ``I − MΔ`` is singular.

    Power iteration (Packard–Doyle for complex structures, Young–Doyle for mixed ones) from ``restarts``
    random starts drawn from ``numpy.random.default_rng(seed)``, plus a real-parameter search for real
    blocks; every candidate is scaled to exact singularity and re-checked before it is returned
    (``value = 0`` with ``delta = 0`` when none is found). For a stack each point also starts from its
    neighbour's Δ.
    """
    s = as_structure(blk)
    data, single = as_matrix_stack(M, s)
    restarts = check_positive_int(restarts, "restarts")
    max_iter = check_positive_int(max_iter, "max_iter")
    time_limit = check_positive_float(time_limit, "time_limit")
    rng = np.random.default_rng(seed)
    points, warm = [], None
    for Mk in data:
        res = _lower_point(Mk, s, rng, warm if warm_start else None, restarts=restarts, max_iter=max_iter,
                           time_limit=time_limit)
        points.append(res)
        warm = res.delta if res.value > 0 else None
    return points[0] if single else stack(points)
