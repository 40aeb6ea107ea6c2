r"""The registry of LMI solvers: each entry solves the D,G bound for a stack of matrices at unit ``‖M‖`` from
given scalings and returns, per point, scalings, a dual certificate (or none) and a status.

Every solver minimises the same β over the same scalings; nothing a solver returns is trusted: the
dispatcher (:mod:`._dispatch`) recomputes the bound from the scalings and the gap from the certificate.
"""

from __future__ import annotations

import time
from dataclasses import dataclass
from typing import Callable

import numpy as np

from ..certificate import Scalings, scalings_from_blocks
from ..structure import BlockStructure
from . import _dinkelbach, _structured

__all__ = ["PointSolution", "Solver", "SOLVERS", "block_parts"]


@dataclass(frozen=True)
class PointSolution:
    """One point's result from a solver, at unit ``‖M‖``. ``trouble``: the solver could not produce or
    prove a bound (the dispatcher then runs the general path too); ``failure``: why, when it failed."""

    scalings: Scalings
    iterations: int
    status: str
    dual: np.ndarray | None
    trouble: bool = False
    failure: str | None = None


@dataclass(frozen=True)
class Solver:
    """``solve(Mn, s, starts, *, rtol, max_steps, deadline, lower) -> list[PointSolution]``."""

    name: str
    supports: Callable[[BlockStructure], bool]
    solve: Callable[..., list[PointSolution]]
    summary: str


def block_parts(s: BlockStructure, sc: Scalings) -> tuple[np.ndarray, np.ndarray]:
    """Per-block ``d_i`` (``P = d_i² I`` on block i) and per-real-block ``g_k`` of one-scaling-per-block
    scalings."""
    d = np.array([np.sqrt(max(float(np.real(sc.pw[s.w_slice(i).start, s.w_slice(i).start])), 0.0))
                  for i in range(len(s))])
    g = np.array([0.0 if sc.g is None else float(np.real(sc.g[s.z_slice(i).start, s.w_slice(i).start]))
                  for i, b in enumerate(s.blocks) if b.is_real])
    return d, g


def _structured_solve(Mn, s, starts, *, rtol, max_steps, deadline, lower) -> list[PointSolution]:
    d0, g0 = map(np.array, zip(*(block_parts(s, sc) for sc in starts)))
    outs = _structured.solve_stack(Mn, s, d0, g0, rtol=rtol, max_steps=max_steps,
                                   time_limit=max(deadline - time.perf_counter(), 0.0), lower=lower)
    real = [i for i, b in enumerate(s.blocks) if b.is_real]
    sols = []
    for o in outs:
        g_blocks = None
        if real:
            g_blocks = [0.0] * len(s)
            for gk, i in zip(o.g, real):
                g_blocks[i] = float(gk)
        sols.append(PointSolution(scalings_from_blocks(s, o.d ** 2, g_blocks), o.iterations,
                                  f"structured: {o.status}", o.W,
                                  o.status in (_structured.Status.FAILURE, _structured.Status.NO_START)))
    return sols


def _general(backend: str):
    def solve(Mn, s, starts, *, rtol, max_steps, deadline, lower) -> list[PointSolution]:
        sols = []
        for M, sc, lo in zip(Mn, starts, lower):
            o = _dinkelbach.dinkelbach(M, s, sc, lower=float(lo), rtol=rtol, max_steps=max_steps,
                                       deadline=deadline, backend=backend)
            sols.append(PointSolution(o.scalings, o.steps, o.status, None if o.dual is None else o.dual.W,
                                      o.failure is not None, o.failure))
        return sols
    return solve


SOLVERS: dict[str, Solver] = {
    "structured": Solver("structured", _structured.supports, _structured_solve,
                         "batched structured primal-dual interior-point method (one scaling per block)"),
    "clarabel": Solver("clarabel", lambda s: True, _general("clarabel"),
                       "Dinkelbach steps, each SDP by Clarabel's API"),
    "cvxpy": Solver("cvxpy", lambda s: True, _general("cvxpy"),
                    "Dinkelbach steps, each SDP modelled in cvxpy and solved by Clarabel"),
    "cvxpy-scs": Solver("cvxpy-scs", lambda s: True, _general("cvxpy-scs"),
                        "Dinkelbach steps, each SDP modelled in cvxpy and solved by SCS"),
}
