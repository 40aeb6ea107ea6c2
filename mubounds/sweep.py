r"""μ over frequency: upper and lower bounds on a grid, the peak refined between grid points.

``mu_sweep(sys, blk, omega)`` evaluates ``μ_Δ(M(jω))`` bounds (``M(e^{jωT})``, ``0 ≤ ω ≤ π/T``, for a
discrete-time system of period T) at every ω (warm-starting each point from
its neighbour, in contiguous chunks on an executor), then refines the peak of the upper bound by a
Brent bounded search (golden section with parabolic steps) in ``log ω`` between the grid neighbours of the maximum, so the reported peak does not
depend on a coarse grid. The worst-case Δ is the lower-bound witness at the frequency of the largest lower
bound: ``I − M(jω*)Δ`` is singular and ``σ̄(Δ) = 1/μ_lower``.
"""

from __future__ import annotations

import inspect
import logging
import time
from concurrent.futures import Executor
from dataclasses import dataclass, field

import numpy as np

from .upper import mu_upper
from .lower import mu_lower
from .errors import MuInputError
from .frequency import check_stable, frequency_response, sampling_period
from .parallel import chunks, default_executor
from .peak_search import bounded_max
from .results import LowerBound, UpperBound
from .structure import BlockStructure, as_structure
from .validation import as_matrix_stack, check_frequencies, check_options

__all__ = ["SweepResult", "Progress", "mu_sweep"]

log = logging.getLogger(__name__)

# Relative slack when a headline number is compared with the certificate it came from (they are copies).
_TIE = 1e-12



def _same_response(a: np.ndarray, b: np.ndarray) -> bool:
    """``b`` is the recomputed response ``a`` up to the rounding of two evaluations (relative 1e-9)."""
    return bool(np.allclose(a, b, rtol=1e-9, atol=1e-12 * max(1.0, float(np.abs(a).max()))))


@dataclass(frozen=True)
class SweepResult:
    """Bounds per frequency and the peak. ``upper``/``lower`` are arrays over ``omega``; ``peak`` is the
    (refined) largest upper bound at ``peak_omega``; ``peak_lower`` the largest lower bound found (at
    ``peak_lower_omega``, witness ``peak_delta``). ``fallback_points`` lists the grid indices whose upper bound
    fell back to a weaker certified method. ``certificate`` (with ``certify=True``): the whole-axis bound of
    :func:`mubounds.mu_peak`, valid for every ω ≥ 0 (every ω ∈ [0, π/T] of a discrete system), not only on
    the grid. ``dt``: the sampling period T of a discrete-time system (``M(e^{jωT})``), 0.0 otherwise."""

    omega: np.ndarray
    upper: np.ndarray
    lower: np.ndarray
    upper_points: tuple = field(repr=False)
    lower_points: tuple = field(repr=False)
    peak: float = 0.0
    peak_omega: float = 0.0
    peak_upper_point: UpperBound | None = field(default=None, repr=False)
    peak_lower: float = 0.0
    peak_lower_omega: float = 0.0
    peak_delta: np.ndarray | None = field(default=None, repr=False)
    peak_lower_point: LowerBound | None = field(default=None, repr=False)
    refined: bool = False
    peak_at_edge: bool = False
    fallback_points: np.ndarray = field(default_factory=lambda: np.zeros(0, int))
    elapsed: float = 0.0
    certificate: "PeakCertificate | None" = field(default=None, repr=False)
    dt: float = 0.0

    def verify(self, sys=None) -> bool:
        """Re-check every certificate (upper scalings and lower witnesses) and that the headline numbers are
        theirs; with ``sys``, also that the certificates are of ``M(jω)`` (``M(e^{jωT})``) of that system."""
        return self.failure(sys) == ""

    def failure(self, sys=None) -> str:
        """Why :meth:`verify` fails ("" when it holds)."""
        w = np.asarray(self.omega, float)
        ups, los = list(self.upper_points), list(self.lower_points)
        if len(ups) != w.size or (los and len(los) != w.size) or np.shape(self.upper) != w.shape:
            return "grid, bounds and certificates differ in length"
        # an upper bound may be reported above its certificate's value, never below; a lower bound never above
        if np.any(np.asarray(self.upper, float) < np.array([p.value for p in ups]) * (1 - _TIE)):
            return "a grid upper bound is below its certificate's value"
        if los and np.any(np.asarray(self.lower, float) > np.array([p.value for p in los]) * (1 + _TIE)):
            return "a grid lower bound is above its witness's value"
        if not los and np.any(np.asarray(self.lower, float) != 0):
            return "lower bounds without witnesses"
        pk, pl = self.peak_upper_point, self.peak_lower_point
        if pk is None or self.peak < pk.value * (1 - _TIE) or self.peak < np.max(self.upper, initial=0.0) * (1 - _TIE):
            return "peak is below its certificate or below a grid bound"
        if los and (pl is None or self.peak_lower > pl.value * (1 + _TIE)
                    or not np.array_equal(np.asarray(self.peak_delta), np.asarray(pl.delta))):
            return "peak_lower is not its witness's value (or peak_delta is another Δ)"
        for p in ups + los + [q for q in (pk, pl) if q is not None]:
            if not p.verify():
                return "a point's certificate does not check"
        if sys is not None:
            from .frequency import frequency_response

            at = np.r_[w, self.peak_omega] if not los else np.r_[w, self.peak_omega, self.peak_lower_omega]
            grid = np.unique(at)
            got = frequency_response(sys, grid)[np.searchsorted(grid, at)]
            mats = [p.matrix for p in ups] + [pk.matrix] + ([pl.matrix] if los else [])
            for k, (a, b) in enumerate(zip(got, mats)):
                if not _same_response(a, b):
                    return f"the certificate at ω = {at[k]:.6g} is not of this system's M"
            for a, p in zip(got, los):
                if not _same_response(a, p.matrix):
                    return "a lower bound's witness is not of this system's M"
        if self.certificate is not None:
            if not (self.certificate.verify(sys=sys) if sys is not None else self.certificate.verify()):
                return "the whole-axis certificate does not check"
        return ""


class Progress:
    """Progress of a sweep, reported to ``report(label, done, total)`` — a callable given as ``progress=`` —
    or, with ``progress=True``, as log lines of this module at INFO (every tenth of the way); silent when
    disabled. The engine never writes to the terminal itself."""

    def __init__(self, total: int, label: str, enabled):
        self.total, self.label, self.done = total, label, 0
        self.report = enabled if callable(enabled) else (self._log if enabled else None)
        self._logged = -1
        self.t0 = time.perf_counter()
        self._draw()

    def advance(self, k: int = 1) -> None:
        self.done += k
        self._draw()

    def _log(self, label: str, done: int, total: int) -> None:
        tenth = int(10 * done / max(total, 1))
        if tenth > self._logged:
            self._logged = tenth
            log.info("%s: %d/%d (%.1f s)", label, done, total, time.perf_counter() - self.t0)

    def _draw(self) -> None:
        if self.report is not None:
            self.report(self.label, min(self.done, self.total), self.total)


def _keywords(f) -> set[str]:
    """The keyword-only parameters of ``f`` (what an options dict may set)."""
    return {n for n, p in inspect.signature(f).parameters.items() if p.kind is p.KEYWORD_ONLY}


def _evaluate_chunk(M: np.ndarray, blk: BlockStructure, upper_opts: dict, lower_opts: dict | None):
    """Bounds on a contiguous chunk (runs in a worker process)."""
    up = mu_upper(M, blk, **upper_opts)
    # the upper bounds are the lower search's targets: a point whose lower bound meets them is done
    lo = mu_lower(M, blk, **{"target": up.value, **lower_opts}) if lower_opts is not None else None
    return up.points, (lo.points if lo is not None else None)


def mu_sweep(sys_or_data, blk, omega=None, *, lower: bool = True, refine: bool = True,
             method: str = "lmi", executor: Executor | str | None = "auto", progress=False,
             label: str = "mu sweep", check_stability: bool = True, refine_evals: int = 16, seed: int = 0,
             grid_steps: int | None = 2, polish: int = 3,
             upper_options: dict | None = None, lower_options: dict | None = None,
             certify: bool = False) -> SweepResult:
    r"""Bounds on ``μ_Δ(M(jω))`` over a frequency grid, with the peak refined between grid points.

    ``sys_or_data``: a python-control system (its nominal stability is checked first: μ is meaningless
    otherwise; a discrete-time one, ``dt = T > 0``, gives ``μ_Δ(M(e^{jωT}))`` on ``omega ⊂ [0, π/T]``,
    default 100 log points over the five decades below π/T), a python-control ``FRD`` (bounds at its own
    frequencies) or an (nw, p, m) frequency-response array on ``omega`` (no refinement for either: nothing is known between the points). ``blk``: the
    block structure. With the default structured LMI solver every point is solved to full accuracy (its
    dual certificate within rtol). With ``upper_options={"backend": "clarabel"}`` (or cvxpy) grid points get
    at most ``grid_steps`` Dinkelbach steps from Osborne's scalings (each a certified bound, not the
    optimum); the ``polish`` largest local maxima and the refined peak are then solved to full accuracy
    (``grid_steps=None``: every point at full accuracy).
    ``executor``: ``"auto"`` (a process pool on all cores for grids of ≥ 16 points),
    ``"serial"``/``None``, or any ``concurrent.futures.Executor`` (e.g. ``dask.distributed``'s
    ``client.get_executor()``); results are identical whichever runs them. ``certify``: attach the whole-axis
    certificate (:func:`mubounds.mu_peak`) as ``result.certificate``: a bound valid for every ω ≥ 0 (every
    ω ∈ [0, π/T] of a discrete system).
    ``lower``: compute lower bounds (``lower_options`` are :func:`mu_lower`'s keywords, ``seed`` its random
    stream); ``method``: the upper-bound method of :func:`mu_upper`; ``progress``: ``True`` (log lines at
    INFO) or a callable ``f(label, done, total)`` (see :class:`Progress`), ``label`` its name;
    ``check_stability``: refuse an unstable nominal loop; ``refine_evals``: evaluations of the peak
    refinement.
    """
    s = as_structure(blk)
    t0 = time.perf_counter()
    import control

    T = 0.0
    if isinstance(sys_or_data, control.FrequencyResponseData):
        # measured or computed responses: bounds at its own frequencies, nothing between them to refine
        w_frd = np.asarray(sys_or_data.omega, float)
        if omega is not None and not np.array_equal(check_frequencies(omega), w_frd):
            raise MuInputError("omega must be omitted or equal to the FRD's own frequencies (an FRD holds no "
                               "response between them)")
        T = sampling_period(sys_or_data)
        w = check_frequencies(w_frd, "FRD frequencies", dt=T)
        resp = getattr(sys_or_data, "frdata", None)  # python-control ≥ 0.10.1; `fresp` before
        resp = sys_or_data.fresp if resp is None else resp
        data = np.moveaxis(np.asarray(resp, complex).reshape(sys_or_data.noutputs, sys_or_data.ninputs, -1), -1, 0)
        refine = False
    elif isinstance(sys_or_data, (control.StateSpace, control.TransferFunction)):
        T = sampling_period(sys_or_data)
        if omega is None:
            omega = np.geomspace(1e-5 * np.pi / T, np.pi / T, 100) if T else np.logspace(-2, 3, 100)
        w = check_frequencies(omega, dt=T)
        if check_stability:
            check_stable(sys_or_data, "closed loop")
        data = frequency_response(sys_or_data, w)
    else:
        if omega is None:
            raise MuInputError("omega is required when frequency-response data is given")
        w = check_frequencies(omega)
        data = np.asarray(sys_or_data)
        if data.ndim != 3 or data.shape[0] != w.size:
            raise MuInputError(f"frequency-response data must be (nw, p, m) with nw = len(omega) = {w.size}, "
                               f"got shape {data.shape}")
        refine = False
    data, _ = as_matrix_stack(data, s, "frequency response")
    if certify and not isinstance(sys_or_data, (control.StateSpace, control.TransferFunction)):
        raise MuInputError("certify=True needs a state-space or transfer-function system (a whole-axis "
                           "certificate needs the model between the grid points)")
    if not (executor in ("auto", "serial", None) or isinstance(executor, Executor)):
        raise MuInputError(f"executor must be 'auto', 'serial', None or a concurrent.futures.Executor, "
                           f"got {executor!r}")
    upper_options = check_options(upper_options, _keywords(mu_upper) - {"start"}, "upper_options")
    lower_options = check_options(lower_options, _keywords(mu_lower) - {"seed", "target", "warm_start"}, "lower_options")
    full_opts = dict(method=method, **upper_options)
    uopts = dict(full_opts)
    # every grid point at full accuracy with the structured solver (docs/decisions/0006)
    if grid_steps is not None and method == "lmi" and full_opts.get("backend", "structured") != "structured":
        uopts["max_steps"] = min(int(grid_steps), uopts.get("max_steps", 30))
    lopts = dict(seed=seed, **lower_options) if lower else None

    if executor == "auto":
        executor = default_executor() if len(w) >= 16 else None
    elif executor == "serial":
        executor = None
    # The partition into contiguous chunks (warm starts run inside a chunk) does not depend on the
    # executor, so serial, process-pool and Dask runs compute exactly the same numbers.
    parts = chunks(len(w), max(1, min(len(w) // 8, 16)))
    bar = Progress(len(w) + (refine_evals if refine else 0), label, progress)
    ups: list = [None] * len(w)
    los: list = [None] * len(w)
    if executor is None:
        for r in parts:
            u, l = _evaluate_chunk(data[r.start:r.stop], s, uopts, lopts)
            ups[r.start:r.stop] = u
            if l is not None:
                los[r.start:r.stop] = l
            bar.advance(len(r))
    else:
        futs = {executor.submit(_evaluate_chunk, data[r.start:r.stop], s, uopts, lopts): r for r in parts}
        from concurrent.futures import as_completed

        for fut in as_completed(futs):
            r = futs[fut]
            u, l = fut.result()
            ups[r.start:r.stop] = u
            if l is not None:
                los[r.start:r.stop] = l
            bar.advance(len(r))
    upper = np.array([p.value for p in ups])
    if uopts != full_opts and polish > 0:
        # full accuracy where it matters: the largest local maxima of the grid curve
        is_max = np.r_[True, upper[1:] >= upper[:-1]] & np.r_[upper[:-1] >= upper[1:], True]
        for i in sorted(np.flatnonzero(is_max), key=lambda i: -upper[i])[:polish]:
            ups[i] = mu_upper(data[i], s, start=ups[i].scalings, **full_opts)
            upper[i] = ups[i].value
    lowv = np.array([p.value for p in los]) if lower else np.zeros_like(upper)
    k = int(np.argmax(upper))
    peak, peak_w, peak_pt = float(upper[k]), float(w[k]), ups[k]
    at_edge = k in (0, len(w) - 1)
    refined = False
    best_lower_pt = los[int(np.argmax(lowv))] if lower else None
    best_lower_w = float(w[int(np.argmax(lowv))]) if lower else 0.0

    if refine and len(w) >= 3 and not at_edge and w[k - 1] > 0:
        def f(x, start=peak_pt.scalings):
            Mx = frequency_response(sys_or_data, [np.exp(x)])[0]
            u = mu_upper(Mx, s, start=start, **uopts)
            bar.advance()
            return u.value, u

        x, v, pt = bounded_max(f, np.log(w[k - 1]), np.log(w[k + 1]), refine_evals)
        bar.done = bar.total - 1
        bar.advance()
        if pt is not None and v > peak:
            Mx = frequency_response(sys_or_data, [np.exp(x)])[0]
            pt = mu_upper(Mx, s, start=pt.scalings, **full_opts)  # the reported peak: full accuracy
            if pt.value > peak:
                peak, peak_w, peak_pt, refined = float(pt.value), float(np.exp(x)), pt, True
        if lower:
            Mp = frequency_response(sys_or_data, [peak_w])[0]
            lp = mu_lower(Mp, s, warm_start=False, **{"target": peak, **(lopts or {})})
            if lp.value > best_lower_pt.value:
                best_lower_pt, best_lower_w = lp, peak_w
    elif progress:
        bar.done = bar.total - 1
        bar.advance()
    fb = np.array([i for i, p in enumerate(ups) if p.fallback], dtype=int)
    cert = None
    if certify:
        from .axis import mu_peak

        cert = mu_peak(sys_or_data, s, lower=False, check_stability=False, upper_options=upper_options)
    return SweepResult(
        omega=w, upper=upper, lower=lowv, upper_points=tuple(ups), lower_points=tuple(los) if lower else (),
        peak=peak, peak_omega=peak_w, peak_upper_point=peak_pt,
        peak_lower=float(best_lower_pt.value) if lower else 0.0, peak_lower_omega=best_lower_w,
        peak_delta=best_lower_pt.delta if lower else None, peak_lower_point=best_lower_pt,
        refined=refined, peak_at_edge=at_edge, fallback_points=fb, elapsed=time.perf_counter() - t0,
        certificate=cert, dt=T)
