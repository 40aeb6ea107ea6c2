r"""Branch and bound at a sweep's peak: every grid frequency whose upper bound could still be the peak.

With ``ℓ*`` the sweep's best lower bound (a checked Δ at some frequency), the peak is within ``rtol`` once
every frequency's upper bound is at most ``ℓ*(1 + rtol)``; :func:`bnb_at_peak` runs :func:`~._search.mu_bnb`
with that ``goal`` at each grid point above it (and at the refined peak), the highest first. A better local
lower bound found on the way raises ``ℓ*``. Frequencies not reached within ``max_points`` keep their sweep
bound, so ``upper`` is always the maximum of certified bounds over the grid and the refined peak.
"""

from __future__ import annotations

import logging
import time
from dataclasses import dataclass, field

import numpy as np

import inspect

from ..errors import MuInputError, MuTypeError
from ..frequency import frequency_response
from ..structure import as_structure
from ..validation import check_options, check_positive_int
from ._search import mu_bnb

__all__ = ["PeakBnb", "bnb_at_peak"]

log = logging.getLogger(__name__)

# Headline numbers are copies of the certificates' (exact); an upper bound recomputed by another solve of the
# same LMI (the sweep's grid point against the branch and bound's root) agrees to the solver's certified gap.
_TIE, _SOLVER_TIE = 1e-12, 1e-5


@dataclass(frozen=True)
class PeakBnb:
    """``lower ≤ max_ω μ(ω)`` (checked witness at ``lower_omega``) and ``upper ≥ μ(ω)`` at every grid point
    and the refined peak; ``points`` maps each frequency branched on to its :class:`~._result.BnbResult`."""

    upper: float
    upper_omega: float
    lower: float
    lower_omega: float
    gap: float
    points: dict = field(repr=False)
    elapsed: float = 0.0

    def verify(self, sweep=None) -> bool:
        """Every branch-and-bound result re-checked, and the headline numbers theirs: ``lower ≤ upper``,
        ``upper`` at least every tightened point's bound, ``lower`` at least every point's verified lower
        bound, ``gap`` = ``upper/lower − 1``. With the ``sweep`` it was made from, also that ``upper`` is the
        largest grid (or refined peak) bound after tightening and ``lower`` one of the lower bounds found (a
        lower bound from elsewhere, ``known_lower``, is checked by whoever passed it)."""
        return self.failure(sweep) == ""

    def failure(self, sweep=None) -> str:
        """Why :meth:`verify` fails ("" when it holds)."""
        if not (np.isfinite(self.upper) and 0 <= self.lower <= self.upper * (1 + _TIE)):
            return f"bounds not ordered or not finite: lower {self.lower!r}, upper {self.upper!r}"
        want = 0.0 if self.upper <= 0 else (self.upper / self.lower - 1 if self.lower > 0 else np.inf)
        if not (self.gap == want or abs(self.gap - want) <= 1e-12 * max(1.0, abs(want))):
            return f"gap {self.gap!r} is not upper/lower − 1 = {want!r}"
        for w, r in self.points.items():
            if not r.verify():
                return f"the branch and bound at ω = {w:.6g} does not check"
            if self.upper < r.upper * (1 - _SOLVER_TIE):
                return f"upper is below the tightened bound at ω = {w:.6g}"
            if self.lower < r.lower * (1 - _TIE):
                return f"lower is below the verified lower bound found at ω = {w:.6g}"
        if sweep is not None:
            grid_w = np.r_[np.asarray(sweep.omega, float), float(sweep.peak_omega)]
            grid_up = np.r_[np.asarray(sweep.upper, float), float(sweep.peak)]
            for w, r in self.points.items():
                grid_up[grid_w == w] = np.minimum(grid_up[grid_w == w], r.upper)
            if self.upper < float(np.max(grid_up)) * (1 - _TIE):
                return "upper is below a grid bound that was not tightened"
            sources = [float(sweep.peak_lower)] + [r.lower for r in self.points.values()]
            if self.lower > max(sources) * (1 + _TIE) and not any(
                    abs(self.lower - v) <= _TIE * self.lower for v in sources):
                return "lower is none of the lower bounds found (sweep or branch and bound)"
        return ""


def bnb_at_peak(sys, blk, sweep, *, rtol: float = 0.01, max_points: int | None = None,
                extra: dict | None = None, known_lower=None, time_budget: float | None = None,
                node_budget: int | None = None, **options) -> PeakBnb:
    """Tighten a :class:`~mubounds.sweep.SweepResult`'s peak by branch and bound (``options`` go to
    :func:`mu_bnb`, e.g. ``max_nodes``, ``time_limit`` per point). ``extra``: more frequencies with a
    certified upper bound each, ``{ω: upper}`` (e.g. ``{0.0: μ bound of the DC matrix}``), treated like grid
    points; ``known_lower``: a checked lower bound found elsewhere, ``(value, ω)``; ``time_budget``: seconds for
    the whole call (no new point is started after it; each point keeps its own ``time_limit``);
    ``node_budget``: leaf problems for the whole call (each point gets at most what is left of it) — unlike
    a time budget, the result does not depend on the machine's speed or load."""
    t0 = time.perf_counter()
    s = as_structure(blk)
    allowed = {n for n, p in inspect.signature(mu_bnb).parameters.items() if p.kind is p.KEYWORD_ONLY}
    options = check_options(options, allowed - {"rtol", "goal"}, "options (the keywords passed on to mu_bnb)")
    if max_points is not None:
        max_points = check_positive_int(max_points, "max_points")
    lower, lower_w = float(sweep.peak_lower), float(sweep.peak_lower_omega)
    if known_lower is not None:
        try:
            kv, kw = float(known_lower[0]), float(known_lower[1])
        except (TypeError, ValueError, IndexError):
            raise MuTypeError(f"known_lower must be a pair (value, ω), got {known_lower!r}") from None
        if not (np.isfinite(kv) and kv >= 0 and np.isfinite(kw) and kw >= 0):
            raise MuInputError(f"known_lower must be a finite pair (value ≥ 0, ω ≥ 0), got {known_lower!r}")
        if kv > lower:
            lower, lower_w = kv, kw
    if extra is not None and not isinstance(extra, dict):
        raise MuTypeError(f"extra must be a dict {{ω: upper bound}}, got {type(extra).__name__}")
    extra = dict(extra or {})
    try:
        ex = np.array([list(extra), list(extra.values())], dtype=float)
    except (TypeError, ValueError):
        raise MuTypeError("extra must map frequencies to upper bounds (numbers)") from None
    if not np.all(np.isfinite(ex)) or np.any(ex < 0):
        raise MuInputError("extra must map finite frequencies ω ≥ 0 to finite upper bounds ≥ 0 (NaN/Inf given)")
    omegas = np.r_[np.asarray(sweep.omega, float), float(sweep.peak_omega), list(extra)]
    uppers = np.r_[np.asarray(sweep.upper, float), float(sweep.peak), list(extra.values())]
    order = np.argsort(-uppers, kind="stable")
    done: dict = {}
    if node_budget is not None:
        node_budget = check_positive_int(node_budget, "node_budget")
    nodes = 0
    for j in order:
        goal = lower * (1 + 0.95 * rtol)
        if uppers[j] <= goal or (max_points is not None and len(done) >= max_points):
            break
        if time_budget is not None and time.perf_counter() - t0 > time_budget:
            break
        w = float(omegas[j])
        if w in done:
            continue
        opts = dict(options)
        if node_budget is not None:
            if nodes >= node_budget:
                break
            opts["max_nodes"] = min(opts.get("max_nodes", node_budget), node_budget - nodes)
        r = mu_bnb(frequency_response(sys, [w])[0], s, rtol=rtol, goal=goal if lower > 0 else None, **opts)
        nodes += r.nodes
        done[w] = r
        uppers[j] = min(uppers[j], r.upper)
        if r.lower > lower:
            lower, lower_w = r.lower, w
        log.info("bnb_at_peak: ω = %.4g: %.5g ≤ μ ≤ %.5g (%s)", w, r.lower, r.upper, r.status.name)
    # a frequency met twice keeps its tightest bound
    for w, r in done.items():
        uppers[omegas == w] = np.minimum(uppers[omegas == w], r.upper)
    k = int(np.argmax(uppers))
    upper = float(uppers[k])
    gap = 0.0 if upper <= 0 else (upper / lower - 1 if lower > 0 else np.inf)   # μ = 0 certified: no gap
    return PeakBnb(upper, float(omegas[k]), lower, lower_w, gap, done, time.perf_counter() - t0)
