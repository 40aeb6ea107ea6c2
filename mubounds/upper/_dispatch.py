r"""The public upper bound :func:`mu_upper`: one dispatcher over the methods and the registered LMI solvers.

Every point is solved at unit ``‖M‖`` (μ is homogeneous), from Osborne's scalings (or ``start`` for the first
point when it is better); whatever a method returns is turned into a bound by recomputing it from the
scalings on ``M`` itself and re-checking the certificate (:func:`_finish`), and a dual certificate becomes
a gap only after it is valued from ``M`` again.
"""

from __future__ import annotations

import time
import warnings
from dataclasses import replace

import numpy as np

from ..balancing import osborne_scalings, perron_bound
from ..certificate import Scalings, bound_from_scalings, check_upper_certificate, identity_scalings
from ..errors import MuInputError, MuSolverWarning, MuTypeError
from ..results import UpperBound, certified_gap, stack
from ..structure import BlockStructure, as_structure
from ..validation import as_matrix_stack, check_per_point, check_positive_float, check_positive_int
from ._registry import SOLVERS, PointSolution

__all__ = ["mu_upper", "UPPER_METHODS", "BACKENDS"]

UPPER_METHODS = ("lmi", "osborne", "perron")
BACKENDS = tuple(SOLVERS)
GENERAL = "clarabel"  # the reference path: every structure, and where another solver reports trouble


def _rescale(sc: Scalings, factor: float) -> Scalings:
    """Scalings of ``factor·M`` from those of M: P unchanged, G scaled (the LMI is homogeneous of degree 2)."""
    return Scalings(sc.pz, sc.pw, None if sc.g is None else sc.g * factor)


def _finish(M, s, sc, used, fallback, iters, status, dual_w, sc_os, backend="") -> UpperBound:
    """The bound recomputed from the scalings (of ``M`` itself) and re-checked; Osborne's (then σ̄) if the
    check fails. ``dual_w``: a dual certificate (W ⪰ 0, or None); its lower bound on the LMI optimum is
    recomputed from ``M`` and reported as the relative gap."""
    value = bound_from_scalings(M, sc)
    gap = certified_gap(M, s, dual_w, value)  # W is scale-free: a certificate for M/‖M‖ is one for M
    res = UpperBound(value, sc, used, s, M, True, fallback, iters, status, gap, None if gap is None else dual_w,
                     backend)
    chk = res.verify()
    if not chk:
        # Should not happen (the value is computed from the scalings); fall back to Osborne's bound,
        # whose certificate is checked in turn (σ̄(M) with D = I as the last resort).
        sc_f, used = sc_os, "osborne"
        if not check_upper_certificate(M, s, sc_f, bound_from_scalings(M, sc_f)):
            sc_f, used = identity_scalings(s, real_g=s.has_real), "sigma"
        res = UpperBound(bound_from_scalings(M, sc_f), sc_f, used, s, M, True,
                         f"certificate re-check failed ({chk.reason}); returned the {used} bound", iters, status,
                         backend=backend)
    if res.fallback:
        warnings.warn(res.fallback, MuSolverWarning, stacklevel=4)
    return res


def _better(a: UpperBound, b: UpperBound) -> UpperBound:
    """The smaller certified bound, with the stronger of the two dual certificates (each W bounds the LMI
    optimum from below whichever scalings are kept; the gap is recomputed from M)."""
    best = a if a.value <= b.value else b
    other = b if best is a else a
    gaps = [(certified_gap(best.matrix, best.structure, r.dual, best.value), r.dual)
            for r in (best, other) if r.dual is not None]
    gaps = [(g, W) for g, W in gaps if g is not None]
    g, W = min(gaps, key=lambda t: t[0]) if gaps else (None, None)
    status = f"{a.solver_status}; general path ({b.backend}): {b.solver_status}"
    return replace(best, gap=g, dual=W, solver_status=status, iterations=a.iterations + b.iterations)


def _lmi_point(M, s, nrm, sol: PointSolution, sc_os, backend) -> UpperBound:
    fallback, used = None, "lmi"
    if sol.failure:
        fallback = f"LMI solver failed ({sol.failure}); returned the best certified scalings found"
        used = "osborne" if sol.iterations <= 1 else "lmi"
    return _finish(M, s, _rescale(sol.scalings, nrm), used, fallback, sol.iterations, sol.status, sol.dual,
                   sc_os, backend)


def _solve_lmi(data, s, nrm, live, Mn, starts, sc_os, backend, opts) -> dict[int, UpperBound]:
    solver = SOLVERS[backend]
    if not solver.supports(s):
        solver = SOLVERS[GENERAL]  # e.g. repeated scalar blocks for the structured solver
    sols = solver.solve(Mn, s, starts, **opts)
    out = {k: _lmi_point(data[k], s, nrm[k], sol, sc_os[j], solver.name) for j, (k, sol) in enumerate(zip(live, sols))}
    trouble = [j for j, sol in enumerate(sols) if sol.trouble and solver.name != GENERAL]
    if trouble:
        # the general path as a cross-check where the solver could not produce or prove its bound
        alt = SOLVERS[GENERAL].solve(Mn[trouble], s, [starts[j] for j in trouble],
                                     **{**opts, "lower": opts["lower"][trouble]})
        for j, sol in zip(trouble, alt):
            k = live[j]
            out[k] = _better(out[k], _lmi_point(data[k], s, nrm[k], sol, sc_os[j], GENERAL))
    return out


def mu_upper(M, blk, method: str = "lmi", *, backend: str = "structured", rtol: float = 1e-6,
             max_steps: int = 30, time_limit: float | None = None, lower=None, start: Scalings | None = None,
             **unknown):
    r"""Certified upper bound on the structured singular value ``μ_Δ(M)``.

    ``method="lmi"`` (default) minimises β over the scalings of the Fan–Tits–Doyle inequality

    .. math:: M^H P_z M + j(M^H G - G^H M) - \beta^2 P_w \preceq 0

    (``G = 0``, the D-scaling bound ``inf_D σ̄(D_z M D_w⁻¹)``, when every block is complex) by generalised
    Dinkelbach iteration: each step an SDP at the current β, stopped by the dual certificate ``W ⪰ 0``
    (``β_dual(W) ≤ inf_{P,G} β``, :mod:`mubounds.duality`) once the bound is within ``rtol`` of the LMI
    optimum. ``result.gap`` is that certified distance, ``result.dual`` its W (``result.check_gap()``
    recomputes it). The step SDPs are solved by ``backend`` (:data:`SOLVERS <mubounds.upper.SOLVERS>`):
    ``"structured"`` (default) the batched structured interior-point method, all points of a stack stepped
    together, for structures with one scaling per block; ``"clarabel"`` Clarabel's API, every structure
    (repeated scalar blocks go there); ``"cvxpy"`` / ``"cvxpy-scs"`` the same SDP modelled in cvxpy. Where
    the structured solver reports trouble the Clarabel path runs too and the better certified bound is kept.
    ``method="osborne"`` / ``"perron"``: σ̄(D_z M D_w⁻¹) with D from Osborne balancing / Perron vectors of
    the block-norm matrix (fast, always valid, real blocks treated as complex).

    ``M`` is p×m or an (nw, p, m) stack; ``blk`` μ-Tools rows such as ``[[-1, 0]] * 9 + [[6, 9]]``.
    ``lower`` (a float or an array per point) lets the iteration stop once it meets a known lower bound;
    ``start``: scalings to start the first point from (e.g. a previous, coarser solve); ``max_steps``
    Dinkelbach steps per point; ``time_limit`` seconds of wall-clock time for the whole call, re-checks
    included (None: no limit; the points then stop by their certificates or ``max_steps``).
    Returns an :class:`UpperBound` (``value``, ``scalings``, ``verify()``) or, for a stack, a
    :class:`BoundStack` of them whose ``value`` is an array. Any other keyword in ``unknown`` (e.g. a
    misspelt key of the ``upper_options`` that :func:`mu_peak`, :func:`mu_sweep` or :func:`mu_bnb` pass on)
    raises :class:`~mubounds.errors.MuInputError` naming it and the valid ones.
    """
    if unknown:
        raise MuInputError(f"mu_upper (or the upper_options passed on to it) got unknown option(s) "
                           f"{sorted(unknown)}; valid: {sorted(OPTIONS)}")
    t0 = time.perf_counter()
    s = as_structure(blk)
    data, single = as_matrix_stack(M, s)
    if method not in UPPER_METHODS:
        raise MuInputError(f"method must be one of {UPPER_METHODS}, got {method!r}")
    if backend not in BACKENDS:
        raise MuInputError(f"backend must be one of {BACKENDS}, got {backend!r}")
    rtol = check_positive_float(rtol, "rtol")
    max_steps = check_positive_int(max_steps, "max_steps")
    time_limit = np.inf if time_limit is None else check_positive_float(time_limit, "time_limit")
    lows = np.zeros(len(data)) if lower is None else check_per_point(lower, len(data), "lower")
    _check_start(start, s)
    points = _bounds(data, s, method, backend, start, dict(rtol=rtol, max_steps=max_steps,
                                                           deadline=t0 + time_limit), lows)
    return points[0] if single else stack(points)


#: the keywords mu_upper accepts besides M and blk
OPTIONS = ("method", "backend", "rtol", "max_steps", "time_limit", "lower", "start")


def _check_start(start, s: BlockStructure) -> None:
    if start is None:
        return
    if not isinstance(start, Scalings):
        raise MuTypeError(f"start must be Scalings (e.g. a previous result's .scalings), got {type(start).__name__}")
    shapes = {"pz": (s.p, s.p), "pw": (s.m, s.m), "g": (s.p, s.m)}
    for name, shape in shapes.items():
        x = getattr(start, name)
        if x is None and name == "g":
            continue
        if np.shape(x) != shape:
            raise MuInputError(f"start.{name} must be {shape[0]}×{shape[1]} for this structure, got shape {np.shape(x)}")
        if not np.all(np.isfinite(x)):
            raise MuInputError(f"start.{name} has NaN or Inf entries")


def _bounds(data: np.ndarray, s: BlockStructure, method: str, backend: str, start, opts, lows) -> list[UpperBound]:
    nrm = np.linalg.norm(data, 2, axis=(1, 2))
    out: list[UpperBound | None] = [None] * len(data)
    zero = identity_scalings(s, real_g=s.has_real)
    for k in np.flatnonzero(nrm == 0):
        out[k] = UpperBound(0.0, zero, method, s, data[k], True, None, 0, "zero matrix")
    live = np.flatnonzero(nrm > 0)
    if live.size == 0:
        return out
    Mn = data[live] / nrm[live][:, None, None]  # μ is homogeneous: work at unit σ̄ for conditioning
    sc_os, sweeps = osborne_scalings(Mn, s)
    sc_os_m = [_rescale(sc, nrm[k]) for sc, k in zip(sc_os, live)]
    if method == "osborne":
        for j, k in enumerate(live):
            out[k] = _finish(data[k], s, sc_os_m[j], "osborne", None, sweeps, "balanced", None, sc_os_m[j])
        return out
    if method == "perron":
        for j, k in enumerate(live):
            _, sc, it = perron_bound(Mn[j], s)
            out[k] = _finish(data[k], s, _rescale(sc, nrm[k]), "perron", None, it, "Perron vector", None,
                             sc_os_m[j])
        return out
    starts = list(sc_os)
    tb = time.perf_counter()
    b_os = bound_from_scalings(Mn[0], starts[0])
    # time_limit covers the whole call: the re-checks of _finish (about three eigenvalue tests per point)
    # are reserved out of the solver's share
    reserve = 3.0 * len(live) * (time.perf_counter() - tb)
    opts = {**opts, "deadline": opts["deadline"] - reserve}
    if start is not None and live[0] == 0:
        w = _rescale(start, 1.0 / nrm[0])
        if bound_from_scalings(Mn[0], w) < b_os:
            starts[0] = w
    opts = {**opts, "lower": np.asarray(lows, float)[live] / nrm[live]}
    for k, res in _solve_lmi(data, s, nrm, live, Mn, starts, sc_os_m, backend, opts).items():
        out[k] = res
    return out
