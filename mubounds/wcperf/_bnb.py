r"""Branch and bound on the real parameters of worst-case performance at one α, on a frequency grid.

A sub-box ``δ ∈ [c − ρ, c + ρ]`` of ``[−α, α]^n`` is a worst-case gain problem of its own: writing
``δ = c + ρ∘δ̂`` and ``D_c = diag(c, 0)``, ``A = I − M D_c``,

.. math:: F_u(M, \operatorname{diag}\delta) = F_u(\hat M, \operatorname{diag}\hat\delta), \qquad
          \hat M = \operatorname{diag}(\rho, I)\, A^{-1} M ,

so the skewed-μ LMI of ``M̂`` at ``α = 1`` bounds the gain over the leaf (:func:`leaf_matrix`; its scalings
come from a μ upper bound of ``diag(I, I/τ)M̂``, :mod:`._gain`). Target: with ``ℓ`` the best checked lower
bound (a stable δ's grid H∞ norm), every frequency's bound at most ``τ = ℓ(1 + 0.95·rtol)``. Each frequency
starts from its root box with the bound it already has; the leaf of largest bound (over all frequencies)
is halved first, along the parameter of largest μ-sensitivity (:mod:`mubounds.bnb._sensitivity`); each
leaf's bound is the smaller of its own certified gain and its parent's (a bound on a box is one on every
sub-box). Leaf centres are real δ's in the box: their grid gains (checked stable) can raise ``ℓ`` and so
``τ``. A node or time limit stops the search with valid bounds: a frequency's bound is the largest of its
leaves'. :meth:`GainBnb.verify` recomputes every certificate from the frequency response.
"""

from __future__ import annotations

import enum
import heapq
import itertools
import logging
import time
from dataclasses import dataclass, field

import numpy as np

from ..bnb._box import Box, center_delta
from ..bnb._result import _follow, _tiles
from ..bnb._sensitivity import branch_index, sensitivities
from ..structure import as_structure
from ..upper import mu_upper
from ._gain import certified_gain, perf_structure, scale_rows, scalings_from_mu
from ._perturbed import Achieved, StateSpace, best_stable, perturbed_gains

__all__ = ["Status", "GainLeaf", "GainBnb", "leaf_matrix", "gain_bnb"]

log = logging.getLogger(__name__)

_SHARE = 0.95       # the target sits this fraction of rtol above the lower bound
_BATCH = 32         # leaves per stacked μ solve


class Status(str, enum.Enum):
    """Why the search stopped (every status comes with valid bounds)."""

    CONVERGED = "converged: every grid frequency's bound is within the requested gap of the lower bound"
    ROOT = "the bounds already met the requested gap: nothing branched"
    NODE_LIMIT = "node limit reached: bounds valid, gap not reached"
    TIME_LIMIT = "time limit reached: bounds valid, gap not reached"
    UNBOUNDED = "a destabilising δ is known (wc = ∞) or no lower bound: nothing to tighten"


@dataclass(frozen=True)
class GainLeaf:
    """One cell of a frequency's partition: ``path`` of halvings from the root box, ``bound`` on the gain over
    it, certified by scalings ``(d, g)`` of the leaf matrix of the box at ``cert_path`` (a prefix of
    ``path``: an ancestor's certificate covers the leaf)."""

    path: tuple
    bound: float
    cert_path: tuple
    d: np.ndarray = field(repr=False)
    g: np.ndarray = field(repr=False)


@dataclass(frozen=True)
class GainBnb:
    """``lower ≤ wc(α) ≤ upper`` on the grid. ``upper_grid[k]`` bounds frequency ``k`` (``partitions[k]``,
    a tuple of :class:`GainLeaf`, certifies it where that frequency was branched on; other frequencies keep
    the bound passed in), ``witness`` the δ achieving ``lower``, ``nodes`` leaf problems solved."""

    alpha: float
    upper: float
    lower: float
    gap: float
    status: Status
    witness: Achieved | None = field(repr=False)
    upper_grid: np.ndarray = field(repr=False)
    partitions: dict = field(default_factory=dict, repr=False)
    nodes: int = 0
    elapsed: float = 0.0

    def verify(self, G: np.ndarray, n: int) -> bool:
        """Re-check every branched frequency from its response ``G[k]``: the leaves tile ``[−α, α]^n``, each
        certificate's recomputed gain is at most its leaf's bound, and ``upper_grid[k]`` is their maximum."""
        root = Box(np.zeros(n), np.full(n, self.alpha))
        for k, leaves in self.partitions.items():
            if not _tiles(root, [lf.path for lf in leaves]):
                return False
            worst = 0.0
            for lf in leaves:
                if tuple(lf.path[:len(lf.cert_path)]) != tuple(lf.cert_path):
                    return False
                Mh = leaf_matrix(G[k], n, _follow(root, lf.cert_path))
                if Mh is None or not certified_gain(Mh, n, 1.0, lf.d, lf.g) <= lf.bound * (1 + 1e-12):
                    return False
                worst = max(worst, lf.bound)
            if self.upper_grid[k] < worst * (1 - 1e-12):
                return False
        return bool(self.upper >= np.max(self.upper_grid) * (1 - 1e-12))


def leaf_matrix(M: np.ndarray, n: int, box: Box) -> np.ndarray | None:
    r"""``M̂ = diag(ρ, I) (I − M D_c)^{-1} M`` (None when ``I − M D_c`` is numerically singular)."""
    s = as_structure(perf_structure(M, n))
    A = np.eye(M.shape[0]) - M @ center_delta(s, box)
    if not np.isfinite(np.linalg.cond(A)) or np.linalg.cond(A) > 1e12:
        return None
    return scale_rows(np.linalg.solve(A, M), n, box.radius)


@dataclass(order=True)
class _Open:
    key: float                           # −bound: the heap pops the largest bound first
    tie: int
    k: int = field(compare=False)
    path: tuple = field(compare=False)
    box: Box = field(compare=False)
    leaf: GainLeaf = field(compare=False)
    split: int = field(compare=False, default=-1)


def gain_bnb(G: np.ndarray, w: np.ndarray, ss: StateSpace, alpha: float, upper_grid: np.ndarray,
             roots: dict, lower: Achieved, *, rtol: float = 0.02, max_nodes: int = 400,
             time_limit: float | None = 10.0) -> GainBnb:
    r"""Tighten ``wc(α)`` (module docstring). ``upper_grid``: a certified bound per frequency over the whole
    box; ``roots[k] = (d, g)``: its scalings in the leaf form of the root box (``certified_gain`` of
    ``diag(α, I)M`` at α = 1), used as the root leaf's certificate; ``lower``: the best checked δ so far."""
    t0 = time.perf_counter()
    n = ss.n
    deadline = np.inf if time_limit is None else t0 + time_limit
    s = as_structure(perf_structure(G[0], n))
    U = np.array(upper_grid, float)
    best = lower

    def target():
        return best.value * (1 + _SHARE * rtol)

    def done(status, parts, nodes):
        up = float(np.max(U))
        lo = best.value if best is not None else 0.0
        gap = up / lo - 1 if lo > 0 and np.isfinite(lo) else np.inf
        res = GainBnb(alpha, up, lo, gap, status, best, U, parts, nodes, time.perf_counter() - t0)
        log.info("wc bnb α = %g: %.5g ≤ wc ≤ %.5g (gap %.3g), %s, %d nodes, %.2f s", alpha, lo, up, gap,
                 status.name, nodes, res.elapsed)
        return res

    if best is None or not best.stable or not best.value > 0:
        return done(Status.UNBOUNDED, {}, 0)
    rootbox = Box(np.zeros(n), np.full(n, float(alpha)))
    todo = [int(k) for k in np.flatnonzero(U > target())]
    if not todo:
        return done(Status.ROOT, {}, 0)
    counter = itertools.count()
    heap: list = []
    closed: dict = {k: [] for k in todo}
    nodes = 0
    # root leaves: their own μ solve gives the split direction (and maybe a better bound)
    trivial = (np.ones(n), np.zeros(n))          # certifies nothing: bound inf
    pending = [(k, (), rootbox, GainLeaf((), float(U[k]) if k in roots else np.inf, (), *roots.get(k, trivial)))
               for k in todo]
    status = Status.CONVERGED
    while True:
        if pending:
            nodes += len(pending)
            for item in _evaluate(G, n, s, pending, target()):
                heapq.heappush(heap, _Open(-item[3].bound, next(counter), *item))
            cand = best_stable(G, w, ss, np.array([box.center for _, _, box, _ in pending]))
            if cand is not None and (not cand.stable or cand.value > best.value):
                best = cand
                if not best.stable:
                    status = Status.UNBOUNDED
                    break
            pending = []
        while heap and -heap[0].key <= target():   # resolved: their bound meets the target
            e = heapq.heappop(heap)
            closed[e.k].append(e.leaf)
        if not heap:
            break
        if nodes >= max_nodes or time.perf_counter() > deadline:
            status = Status.NODE_LIMIT if nodes >= max_nodes else Status.TIME_LIMIT
            break
        for _ in range(min(_BATCH // 2, len(heap))):
            e = heapq.heappop(heap)
            if -e.key <= target():
                closed[e.k].append(e.leaf)
                continue
            for side, child in enumerate(e.box.split(e.split)):
                pending.append((e.k, e.path + ((e.split, side),), child, e.leaf))
    for e in heap:
        closed[e.k].append(e.leaf)
    parts = {}
    for k, leaves in closed.items():
        U[k] = max(lf.bound for lf in leaves)
        parts[int(k)] = tuple(leaves)
    if status is Status.UNBOUNDED:
        U[:] = np.inf
        return done(status, {}, nodes)
    return done(status, parts, nodes)


def _evaluate(G, n, s, pending, tau):
    """Certified bounds of new leaves (one stacked μ solve of ``diag(I, I/τ)M̂`` per batch, its scalings
    turned into the skewed LMI's), each no worse than its parent's, and the split direction of each."""
    out = []
    mats = [leaf_matrix(G[k], n, box) for k, _, box, _ in pending]
    rows = np.r_[np.ones(n), np.full(G.shape[1] - n, 1.0 / tau)]
    live = [j for j, Mh in enumerate(mats) if Mh is not None]
    ups = {}
    for lo in range(0, len(live), _BATCH):
        chunk = live[lo:lo + _BATCH]
        res = mu_upper(np.array([rows[:, None] * mats[j] for j in chunk]), s, rtol=1e-4)
        ups.update(zip(chunk, res))
    for j, (k, path, box, parent) in enumerate(pending):
        leaf, split = GainLeaf(path, parent.bound, parent.cert_path, parent.d, parent.g), -1
        up = ups.get(j)
        if up is not None:
            d, g = scalings_from_mu(up.scalings, n, 1.0)
            gam = certified_gain(mats[j], n, 1.0, d, g)
            if gam < leaf.bound:
                leaf = GainLeaf(path, gam, path, d, g)
            split = branch_index(box, sensitivities(rows[:, None] * mats[j], s, up.scalings))
        else:
            split = branch_index(box, None)
        out.append((k, path, box, leaf, split))
    return out
