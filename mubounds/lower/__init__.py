r"""μ lower bounds with their witnesses: :func:`mu_lower` (public) over the per-matrix search of
:mod:`._point` and the batched stack search of :mod:`._stack`."""

from __future__ import annotations

import logging

import numpy as np

from ..errors import MuInputError, MuTypeError
from ..results import LowerBound, check_lower_bound, stack
from ..structure import BlockStructure, as_structure
from ..validation import as_matrix_stack, check_positive_float, check_positive_int
from ._point import lower_bound_point
from ._result import LowerPoint
from ._stack import lower_bound_stack

__all__ = ["mu_lower", "LowerPoint", "lower_bound_point", "lower_bound_stack"]

log = logging.getLogger(__name__)


def _finish(M: np.ndarray, s: BlockStructure, pt: LowerPoint, nrm: float) -> LowerBound:
    """The search's result on ``M/nrm`` scaled back to ``M`` and re-checked there
    (:func:`~mubounds.results.check_lower_bound`: the residual and the scale-free eigenvalue test); a witness
    that fails is not returned: the bound falls back to 0 (always valid) and ``note`` says why."""
    zero = np.zeros((s.m, s.p), complex)
    value, delta = float(pt.value) * nrm, np.asarray(pt.delta, complex) / nrm
    if value > 0:
        chk = check_lower_bound(M, s, delta, value)
        if not chk:
            log.info("mu_lower: candidate %.6g (%s) rejected by the witness check: %s", value, pt.method,
                        chk.reason)
            return LowerBound(0.0, zero, pt.method, s, M, pt.iterations, 1.0,
                              f"candidate {value:.6g} rejected, returned 0: {chk.reason}")
        return LowerBound(value, delta, pt.method, s, M, pt.iterations, chk.singularity, pt.note)
    return LowerBound(0.0, zero, pt.method, s, M, pt.iterations, 1.0, pt.note or "no destabilising Δ found")


def _lower_point(M: np.ndarray, s: BlockStructure, rng, *, restarts: int, max_iter: int,
                 time_limit: float, target: float = np.inf, edges: bool = True) -> LowerBound:
    nrm = float(np.linalg.norm(M, 2))
    if nrm == 0.0:
        return LowerBound(0.0, np.zeros((s.m, s.p), complex), "zero matrix", s, M, 0, 1.0,
                          "M = 0: every Δ leaves I − MΔ = I")
    pt = lower_bound_point(M / nrm, s, rng=rng, restarts=restarts, max_iter=max_iter, time_limit=time_limit,
                           target=target / nrm, edges=edges)
    return _finish(M, s, pt, nrm)


def _check_seed(seed) -> int:
    if isinstance(seed, bool) or not isinstance(seed, (int, np.integer)):
        raise MuTypeError(f"seed must be a non-negative integer, got {seed!r}")
    if seed < 0:
        raise MuInputError(f"seed must be a non-negative integer, got {seed!r}")
    return int(seed)


def _check_target(target, n: int) -> np.ndarray | None:
    if target is None:
        return None
    try:
        t = np.asarray(target, dtype=float)
    except (TypeError, ValueError):
        raise MuTypeError(f"target must be a number or an array of {n} numbers, got {target!r}") from None
    if t.ndim > 1 or (t.ndim == 1 and t.size != n):
        raise MuInputError(f"target must be a number or an array of {n} numbers (one per matrix), "
                           f"got shape {t.shape}")
    if np.any(np.isnan(t)) or np.any(t < 0):
        raise MuInputError("target must be non-negative (an upper bound on μ, inf for none)")
    return np.broadcast_to(t, (n,)).astype(float)


def mu_lower(M, blk, *, seed: int = 0, restarts: int = 4, max_iter: int = 200, time_limit: float = 2.0,
             warm_start: bool = True, target=None, rtol: float = 1e-6, edges: bool = True):
    r"""Lower bound on ``μ_Δ(M)`` with its witness: the worst-case perturbation ``delta`` (m×p, the block
    structure of ``blk``, ``max_i σ̄(Δ_i) = 1/value``) for which ``I − MΔ`` is singular.

    Power iteration (Packard–Doyle for complex structures, Young–Doyle for mixed ones) from ``restarts``
    random starts drawn from ``numpy.random.default_rng(seed)``, plus a real-parameter search for real
    blocks; every candidate is scaled to exact singularity and re-checked before it is returned
    (``value = 0`` with ``delta = 0`` when none is found). ``max_iter``: power iterations per start;
    ``time_limit`` is in seconds per matrix.

    A single matrix gets the full search. A stack (nw, p, m) is searched as a whole: the power iterations
    of all points run batched, and (with ``warm_start``) each point also starts from its neighbours'
    results. ``target`` (a number or one per matrix, e.g. the upper bounds) lets a point stop once its
    bound reaches ``target·(1 − rtol)``: nothing more is to be found there. Without it a complex stack point
    keeps the batched result; with it a complex point left below its target also gets the full search.

    With real blocks a single matrix also gets, with ``edges`` (default), the deterministic enumeration of
    the real-parameter box's edges, vertices and coordinate axes (:mod:`._edges`; exact for two real
    parameters, and for real ``M`` with real scalars), and every restart is an independent search from its
    own stream: more ``restarts`` never give a smaller bound (within ``time_limit``).
    """
    s = as_structure(blk)
    data, single = as_matrix_stack(M, s)
    seed = _check_seed(seed)
    restarts = check_positive_int(restarts, "restarts")
    max_iter = check_positive_int(max_iter, "max_iter")
    time_limit = check_positive_float(time_limit, "time_limit")
    rtol = check_positive_float(rtol, "rtol")
    if rtol >= 1:
        raise MuInputError(f"rtol must be below 1, got {rtol!r}")
    targets = _check_target(target, data.shape[0])
    rng = np.random.default_rng(seed)
    nrm = np.linalg.norm(data, 2, axis=(1, 2))
    scale = np.where(nrm > 0, nrm, 1.0)
    goal = None if targets is None else targets * (1.0 - rtol)
    if single:
        return _lower_point(data[0], s, rng, restarts=restarts, max_iter=max_iter, time_limit=time_limit,
                            target=np.inf if goal is None else float(goal[0]), edges=edges)
    goal = None if goal is None else goal / scale
    pts = lower_bound_stack(data / scale[:, None, None], s, rng=rng, restarts=restarts, max_iter=max_iter,
                            time_limit=time_limit, warm=warm_start, targets=goal)
    return stack([_finish(Mk, s, pt, float(sk)) for Mk, pt, sk in zip(data, pts, scale)])
