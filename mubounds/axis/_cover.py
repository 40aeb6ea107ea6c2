r"""The covering loop: constant-scaling certificates carved around centre frequencies until ``[ω_lo, ω_hi]`` is
covered.

Each round solves the point LMI at the centre of every uncovered piece (one batched :func:`mu_upper` call),
sets the carving level ``β_t = max(UB, (1 + ε)β_c)`` (``UB`` the running level: far from the peak the
intervals come out wide), takes the interval between the crossings of :func:`~._kyp.crossings` nearest to the
centre, validates it pointwise (``Φ ⪯ 0`` at its ends and at interior points, shrinking it towards the
centre where a check fails) and removes it from the uncovered set.
"""

from __future__ import annotations

import logging
import time
from dataclasses import dataclass

import numpy as np

from ..certificate import Scalings, lmi_max_eig
from ..frequency import response_of as response  # M(jω); ω = inf gives D
from ..structure import BlockStructure
from ..upper import mu_upper
from ._kyp import crossings, whitened_q

log = logging.getLogger(__name__)

__all__ = ["Interval", "cover", "holds", "interval_holds", "timed"]

# Interior points at which an interval is validated (besides its ends), and the shrink steps allowed.
CHECK_POINTS = 8
SHRINKS = 12
# Residual allowed at a validation point, relative to β² as in the pointwise certificate re-check.
CHECK_TOL = 1e-7


@dataclass(frozen=True)
class Interval:
    """``μ(M(jω)) ≤ level`` for every ``ω ∈ [lo, hi]`` (``hi = inf`` includes ω = ∞), certified by the
    constant ``scalings``; ``centre`` is where they were computed."""

    lo: float
    hi: float
    level: float
    centre: float
    scalings: Scalings


def timed(upper_options: dict, deadline: float) -> dict:
    """``upper_options`` with ``time_limit`` cut to what is left before ``deadline`` (a point LMI stopped early
    returns a weaker, still certified bound). Call only while time is left."""
    left = max(deadline - time.perf_counter(), 1e-6)  # mu_upper needs a positive limit
    if not np.isfinite(left):
        return upper_options
    own = upper_options.get("time_limit")
    return {**upper_options, "time_limit": left if own is None else min(float(own), left)}


def _sample(lo: float, hi: float, k: int, offset: float = 0.5) -> np.ndarray:
    """``k`` interior points of [lo, hi] (log-spaced when lo > 0 and hi finite), ends included."""
    if not np.isfinite(hi):
        hi_f = max(lo * 1e3, 1e3) if lo > 0 else 1e3
        pts = np.r_[lo, np.geomspace(max(lo, 1e-300) * (1 + 1e-3) if lo > 0 else 1e-3, hi_f, k), np.inf]
        return pts
    if hi <= lo:
        return np.array([lo])
    t = (np.arange(k) + offset) / k
    inner = lo * (hi / lo) ** t if lo > 0 else lo + (hi - lo) * t
    return np.r_[lo, inner, hi]


def holds(Ms: np.ndarray, sc: Scalings, level: float) -> np.ndarray:
    """``Φ ⪯ 0`` (to the re-check's tolerance) for each matrix of the stack ``Ms``: the pointwise certificate
    of ``level`` by ``sc``."""
    ok = np.empty(len(Ms), bool)
    for k, M in enumerate(Ms):
        try:
            ev, slack = lmi_max_eig(M, sc, level)
            ok[k] = ev <= CHECK_TOL + slack
        except np.linalg.LinAlgError:
            ok[k] = False
    return ok


def interval_holds(A, B, C, D, sc: Scalings, level: float, omega: np.ndarray) -> np.ndarray:
    """``Φ(jω) ⪯ 0`` (to the re-check's tolerance) at each ω: the pointwise certificate of ``level``."""
    return holds(response(A, B, C, D, omega), sc, level)


def _between(wc: float, x: float) -> float:
    """A point strictly between the centre ``wc`` and a failing point ``x`` (half-way in log ω)."""
    if not np.isfinite(wc):
        return 10.0 * x if x > 0 else 1.0
    if not np.isfinite(x):
        return 10.0 * wc if wc > 0 else 1.0
    if wc == 0.0 or x == 0.0:
        return 0.1 * max(wc, x)
    return float(np.sqrt(wc * x))


def _carve(A, B, C, D, sc: Scalings, level: float, wc: float, piece: tuple[float, float]) -> tuple[float, float]:
    """The validated interval around ``wc`` inside ``piece`` certified by ``sc`` at ``level``; ``(wc, wc)``
    when even a small one does not validate."""
    Bt, Ct, Dt, Q = whitened_q(B, C, D, sc, level)
    cr = crossings(A, Bt, Ct, Dt, Q)
    below, above = cr[cr < wc], cr[cr > wc]
    lo = max(piece[0], float(below.max()) if below.size else 0.0)
    hi = min(piece[1], float(above.min()) if above.size else np.inf)
    for _ in range(SHRINKS):
        pts = _sample(lo, hi, CHECK_POINTS)
        ok = interval_holds(A, B, C, D, sc, level, pts)
        if ok.all():
            return lo, hi
        bad = pts[~ok]
        up, dn = bad[bad > wc], bad[bad < wc]
        if up.size:
            hi = _between(wc, float(up.min()))
        if dn.size:
            lo = _between(wc, float(dn.max()))
        if np.any(bad == wc):
            break
    return wc, wc


def _subtract(pieces: list[tuple[float, float]], lo: float, hi: float) -> list[tuple[float, float]]:
    out = []
    for a, b in pieces:
        if hi < a or lo > b:
            out.append((a, b))
            continue
        if a < lo:
            out.append((a, lo))
        if hi < b:
            out.append((hi, b))
    return [(a, b) for a, b in out if b > a or (a == b and a in (0.0, np.inf))]


def _centre(a: float, b: float, done_zero: bool, done_inf: bool) -> float:
    if a == 0.0 and not done_zero:
        return 0.0
    if b == np.inf:
        return np.inf if not done_inf else (10.0 * a if a > 0 else 1.0)
    if a == 0.0:
        return 0.5 * b
    return float(np.sqrt(a * b))


def _covered(pieces: list[tuple[float, float]], w: float) -> bool:
    return not any(a <= w <= b for a, b in pieces)


def cover(A, B, C, D, s: BlockStructure, omega_range, *, eps: float, max_intervals: int, deadline: float,
          level0: float, upper_options: dict, seeds=()) -> tuple[list[Interval], list[tuple[float, float]], list]:
    """Cover ``omega_range`` with validated intervals; returns ``(intervals, uncovered, centres)`` with
    ``centres`` the ``(ω, β_c)`` of every point bound used. ``seeds``: ``(ω, UpperBound)`` already solved
    (the grid, the refined peak), carved first, highest bound first, each only where still uncovered."""
    pieces = [tuple(map(float, omega_range))]
    intervals: list[Interval] = []
    centres: list[tuple] = []
    level = float(level0)

    def carve(piece_list, wc, u):
        nonlocal level
        centres.append((wc, float(u.value)))
        lev = max(level, (1.0 + eps) * float(u.value))
        host = [p for p in piece_list if p[0] <= wc <= p[1]]
        if not host:
            return piece_list, False
        a, b = host[0]
        lo, hi = _carve(A, B, C, D, u.scalings, lev, wc, (a, b))
        if hi > lo or (lo == hi and lo in (0.0, np.inf) and
                       interval_holds(A, B, C, D, u.scalings, lev, np.array([lo])).all()):
            intervals.append(Interval(lo, hi, lev, wc, u.scalings))
            level = max(level, lev)
            rest = [p for p in piece_list if p != (a, b)] + _subtract([(a, b)], lo, hi)
            return sorted(rest), True
        return piece_list, False

    # the deadline is checked before every carving: one carving (a Hamiltonian eigenproblem and SHRINKS
    # pointwise checks) is the most it is overrun by, besides a point LMI cut by its own time limit
    for wc, u in sorted(seeds, key=lambda t: -t[1].value):
        if len(intervals) >= max_intervals or time.perf_counter() > deadline or not pieces:
            break
        if not _covered(pieces, wc):
            pieces, _ = carve(pieces, wc, u)
    done_zero = pieces[0][0] > 0 if pieces else True
    done_inf = not pieces or np.isfinite(pieces[-1][1]) or any(w == np.inf for w, _ in seeds)
    while pieces and len(intervals) < max_intervals and time.perf_counter() < deadline:
        todo = pieces[: max_intervals - len(intervals)]
        wcs = [_centre(a, b, done_zero, done_inf) for a, b in todo]
        done_zero = done_zero or 0.0 in wcs
        done_inf = done_inf or np.inf in wcs
        ups = mu_upper(response(A, B, C, D, np.array(wcs)), s, **timed(upper_options, deadline))
        for (a, b), wc, u in zip(todo, wcs, ups):
            if time.perf_counter() > deadline:
                break
            pieces, ok = carve(pieces, wc, u)
            if not ok and (a, b) in pieces:
                # nothing validated around this centre: split the piece so the next round tries new ones
                mid = _centre(a, b, True, True)
                if a < mid < b:
                    pieces = sorted([p for p in pieces if p != (a, b)] + [(a, mid), (mid, b)])
                log.debug("no interval at %g (piece %g..%g)", wc, a, b)
    return intervals, pieces, centres
