r"""The result of a branch and bound: both bounds, the achieved gap, and the partition that certifies them.

The certificate of ``μ ≤ upper`` is the partition of the root cube ``[−k_0, k_0]^n`` of the real parameters
into leaves (each named by its path of halvings, so the cover is exact), each leaf with a margin ``m_ℓ``:
every singular ``Δ`` whose real part lies in the leaf has ``max_i σ̄(Δ_i) ≥ m_ℓ``. Any singular ``Δ`` has
its real part in some leaf or outside the cube (norm > ``k_0``), so

.. math:: \mu_\Delta(M) \le 1 \big/ \min\bigl(k_0, \min_\ell m_\ell\bigr) = \texttt{upper}.

Leaf kinds: ``"safe"`` — the LMI certifies ``μ_Δ̂(M̂_ℓ) ≤ u < 1`` for the leaf's shifted problem (margin ``κ/u``
with complex blocks, ``∞`` without: no singular Δ there at all); ``"far"`` — no solve, margin the leaf's
distance to the origin; ``"open"`` — unresolved, margin ``max(distance, 1/root bound)``.
"""

from __future__ import annotations

import enum
from dataclasses import dataclass, field

import numpy as np

from ..certificate import check_upper_certificate
from ..results import LowerBound, UpperBound
from ..structure import BlockStructure
from ._box import Box, shifted
from ._witness import balance, block_nilpotent, check_singular_witness

__all__ = ["Status", "Leaf", "BnbCheck", "BnbResult"]


class Status(str, enum.Enum):
    """Why the search stopped (every status still comes with valid bounds)."""

    CONVERGED = "converged: the requested relative gap (or the goal) is certified"
    ROOT = "the root LMI bound already meets the requested gap"
    NODE_LIMIT = "node limit reached: bounds valid, gap not reached"
    TIME_LIMIT = "time limit reached: bounds valid, gap not reached"
    NO_REAL = "no real parameters: the LMI bound of the root is returned"
    NO_LOWER = "no destabilising Δ found: the upper bound is certified for the cube searched"
    ZERO = ("μ = 0 exactly: MΔ is nilpotent for every structured Δ (acyclic block pattern of M), or the "
            "certified upper bound (root LMI or partition) is 0")


@dataclass(frozen=True)
class Leaf:
    """One cell of the partition: its ``path`` of halvings ``((parameter, side), …)`` from the root cube,
    the ``box`` it names, the complex radius ``kappa`` it was tested at, its ``kind``, its ``margin`` and
    (``"safe"`` leaves) the ``bound`` on the shifted problem with its scalings."""

    path: tuple
    box: Box
    kind: str
    margin: float
    kappa: float = 0.0
    bound: UpperBound | None = field(default=None, repr=False)


@dataclass(frozen=True)
class BnbCheck:
    ok: bool
    reason: str = ""

    def __bool__(self) -> bool:
        return self.ok


@dataclass(frozen=True)
class BnbResult:
    r"""``lower ≤ μ_Δ(M) ≤ upper`` from a branch and bound over the real parameters.

    ``gap = upper/lower − 1`` (``inf`` without a lower bound, ``0`` when ``upper = 0``); ``witness`` is the checked
    :class:`~mubounds.results.LowerBound` (its Δ makes ``I − MΔ`` singular), ``root`` the LMI bound of ``M``
    itself, ``leaves`` the partition of ``[−k0, k0]^n`` certifying ``upper`` (see the module docstring),
    ``nodes`` the number of shifted LMI problems solved, ``status`` a :class:`Status`.
    """

    upper: float
    lower: float
    gap: float
    status: Status
    witness: LowerBound = field(repr=False)
    root: UpperBound = field(repr=False)
    structure: BlockStructure = field(repr=False)
    matrix: np.ndarray = field(repr=False)
    k0: float = 0.0
    leaves: tuple = field(default=(), repr=False)
    nodes: int = 0
    elapsed: float = 0.0

    def verify(self, tol: float = 1e-7) -> BnbCheck:
        """Re-check everything from ``M``: the witness, the root certificate, every leaf's shifted matrix
        (recomputed) against its scalings, the margins, that the leaves' paths tile the root cube, and that
        ``upper`` follows from them."""
        M, s = self.matrix, self.structure
        w = self.witness
        if not (np.isfinite(self.lower) and np.isfinite(self.upper) and 0 <= self.lower <= self.upper):
            return BnbCheck(False, f"the bounds are not ordered: lower {self.lower!r} > upper {self.upper!r}")
        if (w.structure != s or np.shape(w.matrix) != np.shape(M) or not np.array_equal(w.matrix, M)
                or np.shape(w.delta) != (s.m, s.p)):
            return BnbCheck(False, "the lower-bound witness belongs to another problem")
        if abs(w.value - self.lower) > 1e-12 * max(self.lower, 1e-300):
            return BnbCheck(False, "lower differs from its witness's value")
        chk = check_singular_witness(M, s, w.delta, self.lower, tol=1e-6, scale=balance(M, s))
        if not chk:
            return BnbCheck(False, f"lower-bound witness does not check: {chk.reason}")
        if self.status is Status.ZERO:
            if not (self.lower == 0 and self.upper == 0 and self.gap == 0):
                return BnbCheck(False, "μ = 0 claimed with nonzero bounds or gap")
            if block_nilpotent(M, s):
                return BnbCheck(True)
            # otherwise the root LMI or the partition must prove upper = 0 (the checks below)
        if not self.root.verify():
            return BnbCheck(False, "root certificate does not check")
        if not self.leaves:
            ok = self.upper >= self.root.value * (1 - 1e-12)
            return BnbCheck(ok, "" if ok else "upper below the root bound without a partition")
        n = len(self.leaves[0].box.center)
        root = Box(np.zeros(n), np.full(n, self.k0))
        if not _tiles(root, [lf.path for lf in self.leaves]):
            return BnbCheck(False, "the leaves do not tile the root cube")
        margin = self.k0
        scale = balance(M, s)
        for lf in self.leaves:
            box = _follow(root, lf.path)
            if not (np.allclose(box.center, lf.box.center, rtol=0, atol=0)
                    and np.allclose(box.radius, lf.box.radius, rtol=0, atol=0)):
                return BnbCheck(False, f"leaf {lf.path} does not name its box")
            m = _leaf_margin(M, s, lf, box, self.root.value, tol, scale)
            if m is None or m < lf.margin * (1 - 1e-12):
                return BnbCheck(False, f"leaf {lf.path} ({lf.kind}): margin not certified")
            margin = min(margin, lf.margin)
        ok = self.upper * margin >= 1 - 1e-12
        return BnbCheck(ok, "" if ok else "upper does not follow from the leaves' margins")


def _follow(root: Box, path) -> Box:
    b = root
    for i, side in path:
        b = b.split(int(i))[int(side)]
    return b


def _tiles(root: Box, paths) -> bool:
    """The paths are the leaves of one binary tree of halvings: prefix-free and every split complete."""
    children: dict = {}
    leaves = set()
    for p in paths:
        p = tuple((int(i), int(sd)) for i, sd in p)
        if p in leaves:
            return False
        leaves.add(p)
        for k in range(len(p)):
            parent, (i, sd) = p[:k], p[k]
            if parent in leaves:
                return False
            children.setdefault(parent, {}).setdefault(i, set()).add(sd)
    for parent, by_dim in children.items():
        if len(by_dim) != 1 or next(iter(by_dim.values())) != {0, 1}:
            return False
    # each internal node split along exactly one parameter with both halves present; a leaf has no children
    return all(p not in children for p in leaves) and (() in children or leaves == {()})


def _leaf_margin(M, s, lf: Leaf, box: Box, root_value: float, tol: float, scale=None) -> float | None:
    """The margin the leaf's kind certifies, recomputed from ``M`` (None if it does not check)."""
    if lf.kind == "far":
        return box.distance
    if lf.kind == "open":
        return max(box.distance, 1.0 / root_value if root_value > 0 else np.inf)
    if lf.kind != "safe" or lf.bound is None:
        return None
    Mh, cond = shifted(M, s, box, lf.kappa, scale)
    if not np.isfinite(cond):
        return None
    u = lf.bound.value
    if not (u < 1) or not check_upper_certificate(Mh, s, lf.bound.scalings, u, tol):
        return None
    if s.all_real:
        return np.inf
    return lf.kappa / u if u > 0 else np.inf
