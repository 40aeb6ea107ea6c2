r"""Branch and bound on the real parameters of a μ problem (SMAC's ``mubb`` idea, certified leaf by leaf).

Target form: with the best checked lower bound ``ℓ`` (a destabilising Δ) and the requested gap ``rtol``,
prove that no singular Δ has ``max_i σ̄(Δ_i) < k = 1/(ℓ(1 + 0.95·rtol))``. The real parameters of such a Δ
lie in the cube ``[−k, k]^n``; it is halved, leaf by leaf, until every leaf is either

* *safe*: the LMI bound of its shifted problem (:mod:`._box`) at complex radius ``κ = k`` is below 1, or
* *far*: its distance to the origin is at least the current ``k`` (nothing smaller lives there).

Leaves are taken nearest-first in batches (one stacked :func:`mu_upper` call), split along the parameter of
largest μ-sensitivity (:mod:`._sensitivity`), and every unresolved one also gets a cheap lower-bound search
of its shifted problem, mapped back and re-checked on ``M``: a better ``ℓ`` shrinks ``k``, and every leaf
proven at a larger ``k`` stays proven. A node limit or a time limit stops the search with the bound the
partition certifies so far (see :class:`~._result.BnbResult`).
"""

from __future__ import annotations

import logging
import time

import numpy as np

import inspect
import warnings

from ..errors import MuInputError, MuSolverWarning, MuTypeError
from ..lower import mu_lower
from ..results import LowerBound, check_lower_witness
from ..structure import BlockStructure, as_structure
from ..upper import mu_upper
from ..validation import as_matrix_stack, check_options, check_positive_float, check_positive_int
from ._box import Box, real_blocks, shifted, to_delta
from ._result import BnbResult, Leaf, Status
from ._sensitivity import branch_index, sensitivities
from ._witness import balance, block_nilpotent, check_singular_witness, snap

__all__ = ["mu_bnb"]

log = logging.getLogger(__name__)

_SHARE = 0.95          # the target sits this fraction of rtol above the lower bound (rounding room)
_CERT_TOL = 1e-7       # the relative residual the leaf certificates are re-checked at
_NODE_LOWER = dict(restarts=1, max_iter=60, time_limit=0.05, warm_start=False)


# a lower bound this much (relative) above the upper one is rounding of two exact values: it is lowered to
# the upper bound (a smaller value with the same Δ is still a valid lower bound); beyond it, a bug
_ORDER_TOL = 1e-9


def _gap(upper: float, lower: float) -> float:
    if upper <= 0:
        return 0.0          # μ = 0 is certified: nothing is left between the bounds
    return upper / lower - 1.0 if lower > 0 else np.inf


def _keywords(f) -> set[str]:
    return {n for n, p in inspect.signature(f).parameters.items() if p.kind is p.KEYWORD_ONLY}


def _zero_lower(M, s, note="") -> LowerBound:
    return LowerBound(0.0, np.zeros((s.m, s.p), complex), "none", s, M, 0, 0.0, note)


def _checked(M, s, lb: LowerBound, scale, what: str) -> LowerBound:
    """``lb`` if its witness passes the scale-free check (:mod:`._witness`) on ``M``, else the zero bound."""
    if lb.value == 0:
        return lb
    chk = check_singular_witness(M, s, lb.delta, lb.value, scale=scale)
    if chk:
        return lb
    log.warning("mu_bnb: %s lower bound %.6g discarded: %s", what, lb.value, chk.reason)
    return _zero_lower(M, s, f"{what} witness discarded: {chk.reason}")


def _as_lower(M, s, lower) -> LowerBound | None:
    if lower is None:
        return None
    if not isinstance(lower, LowerBound):
        raise MuTypeError(f"lower must be a LowerBound (e.g. from mu_lower), got {type(lower).__name__}")
    if lower.structure != s or lower.matrix.shape != M.shape or not np.array_equal(lower.matrix, M):
        raise MuInputError("lower must be a LowerBound of this M and blk")
    return lower


def _witness(M, s, delta, method, note, scale=None) -> LowerBound | None:
    """A singular Δ as a checked lower bound ``1/max_i σ̄(Δ_i)`` (None if it does not check): snapped to the
    eigenvalue of ``MΔ`` nearest 1, then checked scale-free (``I − MΔ`` singular on the balanced problem,
    :func:`._witness.check_singular_witness`) and by the generic residual test."""
    if not np.all(np.isfinite(delta)):
        return None
    delta = snap(M, s, delta, scale)
    nmax = float(np.max(s.block_norms(delta)))
    if not (nmax > 0 and np.isfinite(nmax)):
        return None
    value = 1.0 / nmax
    chk = check_singular_witness(M, s, delta, value, scale=scale)
    if not chk or not check_lower_witness(M, s, delta, value):
        return None
    return LowerBound(value, delta, method, s, M, 0, chk.distance, note)


def mu_bnb(M, blk, *, rtol: float = 0.01, max_nodes: int = 2000, time_limit: float | None = 60.0,
           batch: int = 16, seed: int = 0, lower: LowerBound | None = None,
           upper=None, node_lower: bool = True, goal: float | None = None, upper_options: dict | None = None,
           lower_options: dict | None = None) -> BnbResult:
    r"""Bounds ``lower ≤ μ_Δ(M) ≤ upper`` within the relative gap ``rtol`` by branch and bound on the real
    parameters of ``blk`` (one p×m matrix ``M``; mixed or purely real structures).

    The upper bound is certified by a partition of the real-parameter cube whose every leaf carries the D,G
    scalings of its shifted problem (``result.verify()`` re-checks them from ``M``); the lower bound is a
    checked destabilising Δ (``result.witness``). Stops at ``upper ≤ lower·(1 + rtol)``, after
    ``max_nodes`` shifted LMI problems, or after ``time_limit`` seconds (None: none), always with valid
    bounds and ``result.gap``, the gap achieved. ``lower``: a known :class:`~mubounds.results.LowerBound`
    of this ``M`` to start from; ``upper``: a known :class:`~mubounds.results.UpperBound` of it (else
    :func:`mu_upper` is called); ``node_lower``: search each unresolved leaf for a destabilising Δ too;
    ``goal``: enough to prove ``μ ≤ goal`` (e.g. ``(1 + rtol)`` times a lower bound found at another
    frequency): the target is then ``max(goal, lower·(1 + 0.95·rtol))``, and the root's own lower-bound
    search is the cheap one of the leaves. ``batch``: leaves solved per
    stacked LMI call; ``seed``: the random stream of the lower-bound searches; ``upper_options`` /
    ``lower_options``: keywords for the root's :func:`mu_upper` / :func:`mu_lower` (unknown keys raise
    :class:`~mubounds.errors.MuInputError`).

    Every lower bound (the root search, ``lower``, the leaves') is re-checked scale-free before it is used
    (:mod:`._witness`: ``MΔ`` has the eigenvalue 1 on the balanced problem), and ``lower ≤ upper`` always.
    When ``MΔ`` is nilpotent for every structured Δ (an acyclic block pattern of ``M``), or the certified
    upper bound (root LMI or partition) is 0, ``μ = 0`` exactly: ``lower = upper = gap = 0`` with
    :attr:`Status.ZERO` (never a ``gap = inf`` for want of a lower bound that cannot exist).
    """
    t0 = time.perf_counter()
    s = as_structure(blk)
    data, single = as_matrix_stack(M, s)
    if not single:
        raise MuInputError("M must be one p×m matrix for mu_bnb (call it per frequency, e.g. at a sweep's peak)")
    M = data[0]
    rtol = check_positive_float(rtol, "rtol")
    max_nodes = check_positive_int(max_nodes, "max_nodes")
    batch = check_positive_int(batch, "batch")
    if isinstance(seed, bool) or not isinstance(seed, (int, np.integer)) or seed < 0:
        raise MuInputError(f"seed must be a non-negative integer, got {seed!r}")
    if not isinstance(node_lower, (bool, np.bool_)):
        raise MuTypeError(f"node_lower must be True or False, got {node_lower!r}")
    uopts = check_options(upper_options, _keywords(mu_upper) - {"lower", "start"}, "upper_options")
    lopts = check_options(lower_options, _keywords(mu_lower) - {"target"}, "lower_options")
    deadline = np.inf if time_limit is None else t0 + check_positive_float(time_limit, "time_limit")
    lo_given = _as_lower(M, s, lower)
    goal = 0.0 if goal is None else check_positive_float(goal, "goal")
    root = mu_upper(M, s, **uopts) if upper is None else upper
    if not hasattr(root, "scalings") or not hasattr(root, "verify"):
        raise MuTypeError(f"upper must be an UpperBound (e.g. from mu_upper), got {type(upper).__name__}")
    if not (np.isfinite(root.value) and root.value >= 0):
        raise MuInputError(f"upper must be a finite non-negative bound, got {root.value!r}")
    scale = balance(M, s)       # the structure's block scalings balancing M: every singularity test uses them
    if block_nilpotent(M, s):
        zero = _zero_lower(M, s, "μ = 0: MΔ is nilpotent for every structured Δ")
        res = BnbResult(0.0, 0.0, 0.0, Status.ZERO, zero, root, s, M, 0.0, (), 0, time.perf_counter() - t0)
        log.info("mu_bnb: mu = 0 exactly (block-nilpotent M)")
        return res
    # with a goal only the proof matters (the lower bound that sets it was found elsewhere): a cheap search
    lkw = dict(_NODE_LOWER if goal > 0 else {}, **lopts)
    lkw.setdefault("seed", seed)
    best = _checked(M, s, mu_lower(M, s, target=root.value, **lkw), scale, "root search")
    if lo_given is not None and lo_given.value > best.value:
        given = _checked(M, s, lo_given, scale, "given")
        if given.value > best.value:
            best = given

    def result(up, status, k0=0.0, leaves=(), nodes=0):
        nonlocal best
        up = min(up, root.value)
        if up >= root.value:
            leaves, k0 = (), 0.0      # the partition proves nothing the root does not
        if best.value > up:
            if best.value <= up * (1 + _ORDER_TOL):
                # rounding between two (near-)exact bounds: the same Δ proves the smaller value
                best = LowerBound(up, best.delta, best.method, s, M, best.iterations, best.singularity,
                                  best.note)
            else:
                msg = (f"mu_bnb: a lower bound {best.value:.6g} above the certified upper bound {up:.6g} "
                       f"({best.method}) is not a valid witness and is discarded")
                warnings.warn(msg, MuSolverWarning, stacklevel=3)
                log.warning(msg)
                best = _zero_lower(M, s, "discarded: above the upper bound")
        if up == 0:
            status = Status.ZERO        # μ = 0 certified (root LMI or partition): no gap is left
        res = BnbResult(up, best.value, _gap(up, best.value), status, best, root, s, M, k0, tuple(leaves),
                        nodes, time.perf_counter() - t0)
        log.info("mu_bnb: %.6g <= mu <= %.6g (gap %.3g), %s, %d nodes, %.2f s", res.lower, res.upper,
                 res.gap, status.name, nodes, res.elapsed)
        return res

    rb = real_blocks(s)
    if rb.size == 0:
        return result(root.value, Status.NO_REAL)
    if root.value <= max(goal, 0.0) or root.value <= 0 or _gap(root.value, best.value) <= rtol:
        return result(root.value, Status.ROOT)
    # the cube: around the best witness's size (or the goal), half the root bound's when neither is known
    beta = max(goal, best.value * (1 + _SHARE * rtol))
    beta = beta if beta > 0 else 0.5 * root.value
    k0 = 1.0 / beta
    n = rb.size
    rootbox = Box(np.zeros(n), np.full(n, k0))
    inv_root = 1.0 / root.value
    open_: list = [((), rootbox)]       # (path, box): unresolved leaves
    done: list[Leaf] = []
    nodes = 0
    k = k0
    status = Status.CONVERGED
    while open_:
        # leaves that cannot hold anything below the current target need no solve
        keep = []
        for path, box in open_:
            if box.distance >= k:
                done.append(Leaf(path, box, "far", box.distance))
            else:
                keep.append((path, box))
        open_ = sorted(keep, key=lambda e: e[1].distance)
        if not open_:
            break
        if nodes >= max_nodes or time.perf_counter() > deadline:
            status = Status.NODE_LIMIT if nodes >= max_nodes else Status.TIME_LIMIT
            break
        take, open_ = open_[:min(batch, max_nodes - nodes)], open_[min(batch, max_nodes - nodes):]
        mats, conds = zip(*(shifted(M, s, box, k, scale) for _, box in take))
        ok = [j for j, c in enumerate(conds) if np.isfinite(c)]
        bounds = {}
        if ok:
            res = mu_upper(np.array([mats[j] for j in ok]), s, rtol=1e-4)
            bounds = dict(zip(ok, res))
        nodes += len(take)
        unresolved = []
        for j, (path, box) in enumerate(take):
            up = bounds.get(j)
            u = up.value * (1 + _CERT_TOL) if up is not None else np.inf
            if u < 1:
                margin = np.inf if s.all_real else (k / u if u > 0 else np.inf)
                done.append(Leaf(path, box, "safe", margin, k, up))
            else:
                unresolved.append((j, path, box, up))
        # lower bounds inside the unresolved leaves (their shifted problems, mapped back and checked on M)
        if node_lower and unresolved:
            cand = _node_witnesses(M, s, k, [(box, mats[j], conds[j]) for j, _, box, _ in unresolved], seed,
                                   scale)
            if cand is not None and cand.value > best.value:
                best = cand
                k = min(k, 1.0 / max(goal, best.value * (1 + _SHARE * rtol)))
                log.debug("mu_bnb: lower bound %.6g after %d nodes", best.value, nodes)
        for j, path, box, up in unresolved:
            sens = None if up is None or not np.isfinite(conds[j]) else sensitivities(mats[j], s, up.scalings)
            i = branch_index(box, sens)
            lo_box, hi_box = box.split(i)
            open_ += [(path + ((i, 0),), lo_box), (path + ((i, 1),), hi_box)]
    leaves = done + [Leaf(p, b, "open", max(b.distance, inv_root)) for p, b in open_]
    margin = min([k0] + [lf.margin for lf in leaves])
    up = 1.0 / margin
    if status is Status.CONVERGED and best.value == 0:
        status = Status.NO_LOWER
    return result(up, status, k0, leaves, nodes)


def _node_witnesses(M, s, k, items, seed, scale=None) -> LowerBound | None:
    """The best checked destabilising Δ found by a cheap search in each leaf's shifted problem: the leaf's
    centre itself when ``I − M D_c`` is (nearly) singular, else ``Δ = D_c + S Δ̂`` for ``mu_lower``'s
    ``Δ̂``."""
    best = None
    live = [(box, Mh) for box, Mh, c in items if np.isfinite(c)]
    for box, _, c in items:
        if not np.isfinite(c):
            w = _witness(M, s, to_delta(s, box, k, np.zeros((s.m, s.p))), "bnb-centre", "leaf centre", scale)
            if w is not None and (best is None or w.value > best.value):
                best = w
    if live:
        los = mu_lower(np.array([Mh for _, Mh in live]), s, seed=seed, **_NODE_LOWER)
        for (box, _), lo in zip(live, los):
            if lo.value > 0:
                w = _witness(M, s, to_delta(s, box, k, lo.delta), "bnb-leaf", f"leaf search ({lo.method})",
                             scale)
                if w is not None and (best is None or w.value > best.value):
                    best = w
    return best
