r"""Public entry point :func:`mu_upper`.

Both take one p×m matrix or an (nw, p, m) stack of frequency points and a block structure (μ-Tools rows or
:class:`~mubounds.structure.BlockStructure`); for a stack the result is a
:class:`~mubounds.results.BoundStack` whose ``value`` is the array of bounds. ``mu_upper`` computes what can
be computed for the whole stack at once in lockstep (Osborne balancing, the BFGS warm start with one batched
eigensolver call per iteration, the dual certificates in one joint Clarabel solve), then finishes each
point on its own, the neighbour's scalings kept as a certified candidate; ``mu_lower`` starts each point
from its neighbour's Δ.
"""

from __future__ import annotations

import warnings
from dataclasses import dataclass, replace

import numpy as np

from .balancing import osborne_scalings, perron_bound
from .certificate import (Scalings, bound_from_scalings, check_upper_certificate, identity_scalings,
                          scalings_from_blocks)
from .duality import DualBound, certify_gaps, supports as dual_supports
from .errors import MuInputError, MuSolverWarning
from .lmi import LmiOutcome, dinkelbach
from .smooth import smooth_scalings
from .results import UpperBound, certified_gap, stack
from .structure import as_structure, BlockStructure
from .upper import Status as StructuredStatus, solve_stack as structured_solve, supports as structured_supports
from .validation import as_matrix_stack, check_positive_float, check_positive_int

UPPER_METHODS = ("lmi", "osborne", "perron")
BACKENDS = ("structured", "clarabel", "cvxpy", "cvxpy-scs")
# Statuses of the structured solver after which the general (Clarabel) path is tried as well. A stall (an
# optimum approached only as a real block's d → 0 and G → ∞) is not one: there the general path found the
# same bound on 300 random real-scalar problems and at most 8.7e-5 lower on the shuttle's real robust-
# stability sweep, for 80% of that sweep's time (docs/decisions/0001).
_STRUCTURED_TROUBLE = (StructuredStatus.FAILURE, StructuredStatus.NO_START)


def _rescale(sc: Scalings, factor: float) -> Scalings:
    """Scalings of ``factor·M`` from those of M: P unchanged, G scaled (the LMI is homogeneous of degree 2)."""
    return Scalings(sc.pz, sc.pw, None if sc.g is None else sc.g * factor)


@dataclass(frozen=True)
class _Prepared:
    """What the whole stack computes in lockstep before each point's own iteration (all at unit σ̄)."""

    nrm: float
    sc_os: Scalings
    sweeps: int
    start: Scalings | None = None  # best of Osborne and BFGS (D, then D,G)
    d_only: Scalings | None = None  # the BFGS D-only minimiser (the mixed iteration's fallback start)
    cert: DualBound | None = None  # a dual certificate of ``start`` (complex structures)


def _prepare(data: np.ndarray, s: BlockStructure, method: str, fast: bool, rtol: float,
             first_start: Scalings | None) -> list[_Prepared]:
    r"""Osborne scalings of every point, and on the fast LMI path the BFGS minimisers and the dual
    certificates of complex structures, each computed for the whole stack at once: one batched
    eigensolver call per BFGS iteration (:func:`~mubounds.smooth.smooth_scalings` on the stack) and one
    joint Clarabel solve for the certificates (:func:`~mubounds.duality.certify_gaps`)."""
    nrm = np.linalg.norm(data, 2, axis=(1, 2))
    live = np.flatnonzero(nrm > 0)
    out: list[_Prepared | None] = [_Prepared(0.0, identity_scalings(s, real_g=s.has_real), 0)
                                   if v == 0 else None for v in nrm]
    if live.size == 0:
        return out
    Mn = data[live] / nrm[live][:, None, None]  # μ is homogeneous: work at unit σ̄ for solver conditioning
    sc_os, sweeps = osborne_scalings(Mn, s)
    if method != "lmi" or not fast:
        for j, i in enumerate(live):
            out[i] = _Prepared(float(nrm[i]), sc_os[j], sweeps)
        return out
    start, bst = list(sc_os), [bound_from_scalings(M, sc) for M, sc in zip(Mn, sc_os)]
    if first_start is not None and live[0] == 0:
        w = _rescale(first_start, 1.0 / nrm[0])
        bw = bound_from_scalings(Mn[0], w)
        if bw < bst[0]:
            start[0], bst[0] = w, bw
    # BFGS on the eigenvalue form gets close to the optimum in milliseconds; the SDP steps polish.
    # With real blocks: D first (a convex problem), then D and G from there.
    d_only = start
    for use_g in ((False, True) if s.has_real else (False,)):
        cand = smooth_scalings(Mn, s, start, use_g=use_g)
        for j, c in enumerate(cand):
            b = bound_from_scalings(Mn[j], c)
            if b < bst[j]:
                start[j], bst[j] = c, b
        if not use_g:
            d_only = list(start)
    certs = [None] * len(live)
    if not s.has_real and dual_supports(s):
        # Complex structures: the BFGS point usually sits at the optimum already; a dual certificate on its
        # top eigenspace (one tiny SDP per point, all in one solve) proves it, and no full-size SDP is needed.
        certs = certify_gaps(Mn, s, start, bst, rtol)
    for j, i in enumerate(live):
        out[i] = _Prepared(float(nrm[i]), sc_os[j], sweeps, start[j], d_only[j], certs[j])
    return out


def _upper_point(M: np.ndarray, s: BlockStructure, method: str, warm: Scalings | None, prep: _Prepared, *,
                 backend: str, rtol: float, max_steps: int, time_limit: float, lower: float) -> UpperBound:
    nrm = prep.nrm
    if nrm == 0.0:
        return UpperBound(0.0, prep.sc_os, method, s, M, True, None, 0, "zero matrix")
    Mn = M / nrm
    sc_os = prep.sc_os
    fallback, status, iters, used, dual_w = None, "", prep.sweeps, method, None
    if method == "osborne":
        sc = sc_os
    elif method == "perron":
        _, sc, iters = perron_bound(Mn, s)
    else:
        fast = prep.start is not None
        start, warm_sc = (prep.start if fast else sc_os), None
        if prep.cert is not None:
            return _finish(M, s, _rescale(start, nrm), "lmi", None, 0, "dual certificate", prep.cert.W,
                           sc_os, nrm)
        if warm is not None:
            w = _rescale(warm, 1.0 / nrm)
            # A neighbour's scalings are only a certified candidate: with real blocks a neighbour's D,G can
            # steer the iteration into a stall well above the optimum (seen: 45% on a real robust-stability
            # curve), so the iteration starts from this point's own Osborne/BFGS scalings.
            if bound_from_scalings(Mn, w) < bound_from_scalings(Mn, start):
                warm_sc = w
        if warm_sc is not None and not s.has_real:
            start = warm_sc  # without G the D problem is convex: a better start only helps
        opts = dict(lower=lower / nrm, rtol=rtol, max_steps=max_steps, time_limit=time_limit, backend=backend)
        out = dinkelbach(Mn, s, start, **opts)
        d_only = prep.d_only
        # BFGS uses one d per block, so with repeated scalar blocks its D is no yardstick for the D optimum.
        repeated = any(b.is_scalar and b.rows > 1 for b in s.blocks)
        if s.has_real and (not fast or repeated or out.value > bound_from_scalings(Mn, d_only) * (1 - 1e-3)):
            # G bought (almost) nothing: the D,G iteration may have followed an ill-conditioned path
            # (a real block's d → 0, G → ∞) and stalled above even the plain D optimum. Redo it from the
            # D optimum, which makes the mixed bound never exceed the complex one.
            pre = dinkelbach(Mn, s, d_only if fast else start, use_g=False, **opts)
            if pre.failure is None:
                again = dinkelbach(Mn, s, pre.scalings, **opts)
                best = min((out, pre, again), key=lambda o: o.value)
                duals = [o.dual for o in (out, pre, again) if o.dual is not None]
                out = LmiOutcome(best.value, best.scalings, out.steps + pre.steps + again.steps, best.status,
                                 out.failure if best is out else None,
                                 max(duals, key=lambda d: d.value) if duals else None)
        if out.dual is not None:
            # a lower bound on the LMI optimum: it stays valid whichever scalings are returned
            dual_w = out.dual.W
        if warm_sc is not None and bound_from_scalings(Mn, warm_sc) < out.value:
            out = LmiOutcome(bound_from_scalings(Mn, warm_sc), warm_sc, out.steps, "neighbour's scalings",
                             out.failure)
        sc, iters, status = out.scalings, out.steps, out.status
        if out.failure:
            fallback = f"LMI solver failed ({out.failure}); returned the best certified scalings found"
            if out.steps <= 1:
                used = "osborne"
    return _finish(M, s, _rescale(sc, nrm), used, fallback, iters, status, dual_w, sc_os, nrm,
                   backend if used == "lmi" else "")


def _finish(M, s, sc, used, fallback, iters, status, dual_w, sc_os, nrm, backend="clarabel") -> UpperBound:
    """The bound recomputed from the scalings and re-checked; Osborne's (then σ̄) if the check fails.
    ``dual_w``: a dual certificate (W ⪰ 0, or None); its lower bound on the LMI optimum is recomputed here
    from ``M`` itself and reported as the relative gap."""
    value = bound_from_scalings(M, sc)
    gap = certified_gap(M, s, dual_w, value)  # W is scale-free: a certificate for M/‖M‖ is one for M
    res = UpperBound(value, sc, used, s, M, True, fallback, iters, status, gap, None if gap is None else dual_w,
                     backend)
    chk = res.verify()
    if not chk:
        # Should not happen (the value is computed from the scalings); fall back to Osborne's bound,
        # whose certificate is checked in turn (σ̄(M) with D = I as the last resort).
        sc_f, used = _rescale(sc_os, nrm), "osborne"
        if not check_upper_certificate(M, s, sc_f, bound_from_scalings(M, sc_f)):
            sc_f, used = identity_scalings(s, real_g=s.has_real), "sigma"
        res = UpperBound(bound_from_scalings(M, sc_f), sc_f, used, s, M, True,
                         f"certificate re-check failed ({chk.reason}); returned the {used} bound", iters, status,
                         backend=backend)
    if res.fallback:
        warnings.warn(res.fallback, MuSolverWarning, stacklevel=4)
    return res


def _block_scalings(s: BlockStructure, sc: Scalings) -> tuple[np.ndarray, np.ndarray]:
    """Per-block ``d_i`` and per-real-block ``g_k`` of one-scaling-per-block scalings."""
    d = np.array([np.sqrt(max(float(np.real(sc.pw[s.w_slice(i).start, s.w_slice(i).start])), 0.0))
                  for i in range(len(s))])
    real = [i for i, b in enumerate(s.blocks) if b.is_real]
    g = np.array([0.0 if sc.g is None else float(np.real(sc.g[s.z_slice(i).start, s.w_slice(i).start]))
                  for i in real])
    return d, g


def _structured_stack(data, s, start, *, rtol, max_steps, time_limit, lows) -> list[UpperBound]:
    """``mu_upper`` by the structured solver for the whole stack (at unit ‖M‖ per point, from Osborne's
    scalings, or ``start`` for the first point when it is better), each result re-certified by
    :func:`_finish`; the points it reports trouble at are solved by the general path too."""
    preps = _prepare(data, s, "lmi", False, rtol, None)
    live = [k for k, pr in enumerate(preps) if pr.nrm > 0]
    out: list[UpperBound | None] = [None] * len(data)
    for k, pr in enumerate(preps):
        if pr.nrm == 0:
            out[k] = UpperBound(0.0, pr.sc_os, "lmi", s, data[k], True, None, 0, "zero matrix", backend="structured")
    if not live:
        return out
    Mn = np.array([data[k] / preps[k].nrm for k in live])
    d0, g0 = map(np.array, zip(*(_block_scalings(s, preps[k].sc_os) for k in live)))
    if start is not None and live[0] == 0:
        w = _rescale(start, 1.0 / preps[0].nrm)
        if bound_from_scalings(Mn[0], w) < bound_from_scalings(Mn[0], preps[0].sc_os):
            d0[0], g0[0] = _block_scalings(s, w)
    outcomes = structured_solve(Mn, s, d0, g0, rtol=rtol, max_steps=max_steps, time_limit=time_limit,
                                lower=np.array([lows[k] / preps[k].nrm for k in live]))
    trouble = []
    real = [i for i, b in enumerate(s.blocks) if b.is_real]
    for j, k in enumerate(live):
        o, pr = outcomes[j], preps[k]
        g_blocks = None
        if real:
            g_blocks = [0.0] * len(s)
            for gk, i in zip(o.g, real):
                g_blocks[i] = float(gk)
        sc = scalings_from_blocks(s, o.d ** 2, g_blocks)
        res = _finish(data[k], s, _rescale(sc, pr.nrm), "lmi", None, o.iterations, f"structured: {o.status}",
                      o.W, pr.sc_os, pr.nrm, backend="structured")
        out[k] = res
        if o.status in _STRUCTURED_TROUBLE:
            trouble.append(k)
    if trouble:
        # the general path as a cross-check where the structured solver could not prove its bound
        fast = _prepare(data[trouble], s, "lmi", True, rtol, None)
        for j, k in enumerate(trouble):
            alt = _upper_point(data[k], s, "lmi", None, fast[j], backend="clarabel", rtol=rtol, max_steps=max_steps,
                               time_limit=time_limit, lower=float(lows[k]))
            out[k] = _better(out[k], alt)
    return out


def _better(a: UpperBound, b: UpperBound) -> UpperBound:
    """The smaller certified bound, with the stronger of the two dual certificates (each W bounds the LMI
    optimum from below whichever scalings are kept; the gap is recomputed from M)."""
    best = a if a.value <= b.value else b
    other = b if best is a else a
    duals = [r.dual for r in (best, other) if r.dual is not None]
    gaps = [(certified_gap(best.matrix, best.structure, W, best.value), W) for W in duals]
    gaps = [(g, W) for g, W in gaps if g is not None]
    g, W = min(gaps, key=lambda t: t[0]) if gaps else (None, None)
    status = f"{a.solver_status}; general path ({b.backend}): {b.solver_status}"
    return replace(best, gap=g, dual=W, solver_status=status, iterations=a.iterations + b.iterations)


def mu_upper(M, blk, method: str = "lmi", *, backend: str = "structured", rtol: float = 1e-6,
             max_steps: int = 30, time_limit: float = 30.0, lower=None, warm_start: bool = True,
             fast: bool = True, start: Scalings | None = None):
    r"""Certified upper bound on the structured singular value ``μ_Δ(M)``.

    ``method="lmi"`` (default) minimises β over the scalings of the Fan–Tits–Doyle inequality

    .. math:: M^H P_z M + j(M^H G - G^H M) - \beta^2 P_w \preceq 0

    (``G = 0``, the D-scaling bound ``inf_D σ̄(D_z M D_w⁻¹)``, when every block is complex), by generalised
    Dinkelbach iteration with one SDP per step. ``backend="structured"`` (default): every point of the
    stack by the batched structured primal-dual interior-point method of :mod:`mubounds.upper` (structures
    with one scaling per block), which stops on its dual certificate; where it reports trouble, or for
    repeated scalar blocks, the general path below runs as well and the better certified bound is kept.
    ``"clarabel"``: each step an SDP solved by Clarabel's API directly; ``"cvxpy"``: the same SDP modelled
    once in cvxpy and solved by Clarabel; ``"cvxpy-scs"``.
    ``method="osborne"`` / ``"perron"``: σ̄(D_z M D_w⁻¹) with D from Osborne balancing / Perron vectors of
    the block-norm matrix (fast, always valid, real blocks treated as complex).

    ``M`` is p×m or an (nw, p, m) stack; ``blk`` μ-Tools rows such as ``[[-1, 0]] * 9 + [[6, 9]]``.
    ``lower`` (a float or an array per point) lets the iteration stop once it meets a known lower bound.
    ``start``: scalings to start the first point from (e.g. a previous, coarser solve).
    ``fast`` (default) starts from a BFGS minimiser of the eigenvalue form (:mod:`mubounds.smooth`); for
    structures with one scaling per block a dual certificate (:mod:`mubounds.duality`: ``W ⪰ 0`` with
    ``β_dual(W) ≤ inf_{P,G} β``, one tiny SDP on the top eigenspace, or the step SDP's own multiplier)
    decides when the bound is within ``rtol`` of the LMI optimum, so complex structures usually need no
    full-size SDP and Dinkelbach needs no confirming one; ``result.gap`` reports the certified distance
    and ``result.dual`` carries its certificate W (``result.check_gap()`` recomputes it).
    ``fast=False`` is the plain reference iteration from the Osborne scalings. ``fast`` and ``warm_start``
    apply to the general path only.
    Returns an :class:`UpperBound` (``value``, ``scalings``, ``verify()``) or, for a stack, a
    :class:`BoundStack` of them whose ``value`` is an array.
    """
    s = as_structure(blk)
    data, single = as_matrix_stack(M, s)
    if method not in UPPER_METHODS:
        raise MuInputError(f"method must be one of {UPPER_METHODS}, got {method!r}")
    if backend not in BACKENDS:
        raise MuInputError(f"backend must be one of {BACKENDS}, got {backend!r}")
    rtol = check_positive_float(rtol, "rtol")
    max_steps = check_positive_int(max_steps, "max_steps")
    time_limit = check_positive_float(time_limit, "time_limit")
    lows = np.zeros(len(data)) if lower is None else np.broadcast_to(np.asarray(lower, float), (len(data),))
    if method == "lmi" and backend == "structured":
        if structured_supports(s):
            points = _structured_stack(data, s, start, rtol=rtol, max_steps=max_steps, time_limit=time_limit,
                                       lows=lows)
            return points[0] if single else stack(points)
        backend = "clarabel"  # repeated scalar blocks: the general path
    preps = _prepare(data, s, method, fast, rtol, start)
    points, warm = [], start
    for k, Mk in enumerate(data):
        res = _upper_point(Mk, s, method, warm if warm_start else None, preps[k], backend=backend, rtol=rtol,
                           max_steps=max_steps, time_limit=time_limit, lower=float(lows[k]))
        points.append(res)
        warm = res.scalings if res.value > 0 else None
    return points[0] if single else stack(points)
