"""The study's findings as typed values: what the report states, decided from the numbers, without wording.

:func:`findings` turns the per-case results (``data[case][analysis][controller]``, as loaded by
:func:`experiments.compare.load`) and the cross-case comparisons of :mod:`experiments.metrics` into frozen
dataclasses: each peak's tightest certified bracket, the effect of an actuator case on every
(controller, test) pair, the verdicts (robust performance proven or not, the best controller per case) and
the actuator phase lags that explain the effects. :mod:`experiments.report` only words them, so the
comparisons are testable on their own.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from .common import BAND, CASE_NAMES, CONTROLLERS, MU_ANALYSES, RESYNTH, num
from .metrics import REF, curve

__all__ = ["Peak", "PairChange", "CaseEffect", "WorstCase", "StepMetrics", "ActuatorPhase", "Findings",
           "findings", "actuator_phases", "MEAN_TOL", "PHASE_OMEGAS"]

MEAN_TOL = 0.5  # %: a band-mean change smaller than this counts as no change
PHASE_OMEGAS = (0.1, 1.0, 5.0, 10.0, 14.0, 21.0, 50.0)  # rad/s where the actuator phase lags are quoted


@dataclass(frozen=True)
class Peak:
    """The peak of one test: ``lower ≤ max_ω μ`` (a destabilising Δ at ``lower_omega``) and ``μ(ω) ≤ upper``
    at every grid point (the LMI bound, tightened by branch and bound on the real parameters where that ran);
    ``axis_upper`` bounds μ(ω) for every ω ∈ [0, ∞] (whole-axis certificate; ``nan`` when not certified)."""

    case: str
    controller: str
    analysis: str
    upper: float
    lower: float
    omega: float
    lower_omega: float
    axis_upper: float
    tightened: bool

    @property
    def gap(self) -> float:
        """Relative gap ``upper / lower − 1`` (``inf`` without a lower bound)."""
        return self.upper / self.lower - 1.0 if self.lower > 0 else math.inf

    @property
    def proven_below_one(self) -> bool:
        """The test passes for every frequency: the whole-axis bound is below 1."""
        return math.isfinite(self.axis_upper) and self.axis_upper < 1.0

    @property
    def grid_below_one(self) -> bool:
        """The test passes at every grid point (upper bound below 1 there)."""
        return self.upper < 1.0

    @property
    def fails(self) -> bool:
        """A Δ in the unit ball violates the test: the lower bound is at least 1."""
        return self.lower >= 1.0


@dataclass(frozen=True)
class PairChange:
    """One (controller, test) between a case and the original: the peak's change and the change of the
    upper-bound curve in the band ``BAND`` (largest where the original curve is ≥ 0.1 of its peak, and mean)."""

    controller: str
    analysis: str
    peak_from: float
    peak_to: float
    omega_from: float
    omega_to: float
    peak_pct: float
    band_pct: float
    band_omega: float
    band_mean: float
    rise: float
    rise_omega: float
    fall: float
    fall_omega: float

    @property
    def direction(self) -> str:
        """``"lower"``, ``"higher"`` or ``"unchanged"`` over the band (mean beyond ±MEAN_TOL %)."""
        if not math.isfinite(self.band_mean) or abs(self.band_mean) <= MEAN_TOL:
            return "unchanged"
        return "lower" if self.band_mean < 0 else "higher"


@dataclass(frozen=True)
class CaseEffect:
    """Every (controller, test) change of one case against the original."""

    case: str
    pairs: tuple

    def of(self, controller: str, analysis: str) -> PairChange | None:
        return next((p for p in self.pairs if p.controller == controller and p.analysis == analysis), None)

    def _largest(self, key, pairs=None) -> PairChange | None:
        ok = [p for p in (self.pairs if pairs is None else pairs) if math.isfinite(key(p))]
        return max(ok, key=lambda p: abs(key(p))) if ok else None

    @property
    def largest_peak(self) -> PairChange | None:
        """The pair whose peak moved most (relative)."""
        return self._largest(lambda p: p.peak_pct)

    @property
    def largest_band(self) -> PairChange | None:
        """The pair whose curve moved most in the band (where the curve is significant)."""
        return self._largest(lambda p: p.band_pct)

    def largest_band_of(self, controllers) -> PairChange | None:
        return self._largest(lambda p: p.band_pct, [p for p in self.pairs if p.controller in controllers])

    def band_range(self, controllers, analyses=MU_ANALYSES) -> tuple[float, float]:
        """Smallest and largest |band change| (%) over the given controllers' tests."""
        v = [abs(p.band_pct) for p in self.pairs if p.controller in controllers and p.analysis in analyses
             and math.isfinite(p.band_pct)]
        return (min(v), max(v)) if v else (math.nan, math.nan)

    def where(self, controllers, attr: str = "band_omega") -> tuple[float, float]:
        """The shortest frequency range (log scale) holding at least half of the given controllers'
        ``attr`` frequencies (where most of their curves change most)."""
        w = sorted(getattr(p, attr) for p in self.pairs if p.controller in controllers
                   and math.isfinite(getattr(p, attr)) and getattr(p, attr) > 0)
        if not w:
            return math.nan, math.nan
        k = (len(w) + 1) // 2
        lo = min(range(len(w) - k + 1), key=lambda i: math.log(w[i + k - 1] / w[i]))
        return w[lo], w[lo + k - 1]

    def count(self, direction: str, controllers=None) -> int:
        return sum(p.direction == direction for p in self.pairs if controllers is None or p.controller in controllers)

    def moved_peaks(self, threshold_pct: float = 2.0) -> tuple:
        """Pairs whose peak moved by more than ``threshold_pct`` %."""
        return tuple(p for p in self.pairs if math.isfinite(p.peak_pct) and abs(p.peak_pct) > threshold_pct)


@dataclass(frozen=True)
class WorstCase:
    """wcperf of one controller on one case: bounds on the worst-case performance at each size α."""

    case: str
    controller: str
    alpha: tuple
    upper: tuple
    lower: tuple
    destabilised_from: float | None

    def at(self, alpha: float) -> tuple[float, float]:
        k = int(np.argmin(np.abs(np.asarray(self.alpha) - alpha)))
        return self.upper[k], self.lower[k]


@dataclass(frozen=True)
class StepMetrics:
    """The 0.5 rad bank-angle step, nominal and with the worst-case Δ found (``perturbed``)."""

    case: str
    controller: str
    nominal: dict
    perturbed: dict
    perturbed_stable: bool


@dataclass(frozen=True)
class ActuatorPhase:
    """Phase lag (degrees, positive = lag) and gain (dB) of one surface's u → θ at ``omega`` (rad/s), and the
    delay approximation's share of the lag."""

    case: str
    surface: str
    omega: float
    lag_deg: float
    delay_lag_deg: float
    gain_db: float


@dataclass(frozen=True)
class Findings:
    """Everything the report states, keyed for lookup."""

    cases: tuple
    controllers: tuple
    peaks: dict
    effects: dict
    worst: dict
    steps: dict
    phases: tuple
    resynth: dict
    orders: dict
    dc_sweep: dict
    curves: dict

    def peak(self, case: str, controller: str, analysis: str) -> Peak | None:
        return self.peaks.get((case, controller, analysis))

    def best(self, case: str, analysis: str, controllers=None) -> Peak | None:
        """The controller with the smallest certified upper bound of ``analysis`` on ``case``."""
        ps = [p for (c, n, a), p in self.peaks.items() if c == case and a == analysis
              and (controllers is None or n in controllers)]
        return min(ps, key=lambda p: p.upper) if ps else None

    def wc(self, case: str, controller: str) -> WorstCase | None:
        return self.worst.get((case, controller))

    def phase(self, case: str, surface: str, omega: float) -> ActuatorPhase | None:
        return next((p for p in self.phases if p.case == case and p.surface == surface and p.omega == omega), None)

    def peaks_below(self, case: str, omega: float) -> tuple[int, int]:
        """How many of the case's peaks lie below ``omega`` (rad/s), and how many there are."""
        ps = [p for (c, _, _), p in self.peaks.items() if c == case]
        return sum(p.omega < omega for p in ps), len(ps)

    def ref_level(self, controller: str, analysis: str, omega: float) -> float:
        """The original case's upper-bound curve at ``omega`` as a fraction of its peak."""
        w, u = self.curves.get((REF, controller, analysis), ((), ()))
        if len(w) == 0:
            return math.nan
        return float(np.interp(np.log(omega), np.log(w), u) / np.max(u))

    @property
    def largest_gap(self) -> float:
        """The largest relative gap of a real-μ test's peak (RS real, RP) after branch and bound."""
        return max((p.gap for p in self.peaks.values() if p.analysis in ("rs_real", "rp")), default=math.nan)

    @property
    def stored(self) -> tuple:
        """The controllers designed once on the original case (all but the per-case re-design)."""
        return tuple(n for n in self.controllers if n != RESYNTH)


# --------------------------------------------------------------------------------------------------

def _peak(case, name, analysis, r) -> Peak:
    b = r.get("bnb") or {}
    cert = r.get("certified") or {}
    axis = num(cert["upper"]) if cert.get("complete") else math.nan
    if b.get("verified") and b.get("status", "not needed") != "not needed":
        w = num(b.get("omega", r["omega"]))
        return Peak(case, name, analysis, num(b["upper"]), num(b["lower"]), w, w, axis, True)
    return Peak(case, name, analysis, num(r["upper"]), num(r["lower"]), num(r["omega"]),
                num(r.get("lower_omega", r["omega"])), axis, False)


def _pairs(cmp_case: dict) -> tuple:
    out = []
    for n, per in cmp_case.items():
        for a in MU_ANALYSES:
            e = per.get(a)
            if e:
                b = e["band"]
                out.append(PairChange(n, a, e["from"], e["to"], e["omega_from"], e["omega_to"], e["peak_pct"],
                                      num(b["max_sig"]), num(b["omega_sig"]), num(b["mean"]), num(b["rise"]),
                                      num(b["omega_rise"]), num(b["fall"]), num(b["omega_fall"])))
    return tuple(out)


def actuator_phases(cases=CASE_NAMES, omegas=PHASE_OMEGAS) -> tuple:
    """Phase lag of u → θ of both surfaces of each case at ``omegas``, from the models in
    :mod:`shuttle.actuators` (the delay all-pass's share evaluated on its own)."""
    from mubounds import frequency_response
    from shuttle.actuators import delay_model, get_case

    w = np.asarray(omegas, float)
    out = []
    for c in cases:
        ac = get_case(c)
        for surface, act in (("elevon", ac.elevon), ("rudder", ac.rudder)):
            h = frequency_response(act.model(), w)[:, 0, 0]  # output θ
            hd = (frequency_response(delay_model(act.delay_omega, act.delay_zeta), w)[:, 0, 0] if act.delay
                  else np.ones_like(h))
            lag = -np.degrees(np.unwrap(np.angle(h)))
            dlag = -np.degrees(np.unwrap(np.angle(hd)))
            gain = 20 * np.log10(np.abs(h))
            out += [ActuatorPhase(c, surface, float(x), float(a), float(d), float(m))
                    for x, a, d, m in zip(w, lag, dlag, gain)]
    return tuple(out)


def findings(data: dict, cmp: dict, controllers) -> Findings:
    """The findings of one study from its per-case results and :func:`experiments.metrics.compare`."""
    cases = tuple(c for c in CASE_NAMES if c in data)
    peaks, worst, steps, orders, curves = {}, {}, {}, {}, {}
    for c in cases:
        for a in MU_ANALYSES:
            for n, r in data[c].get(a, {}).items():
                peaks[(c, n, a)] = _peak(c, n, a, r)
                w, u, _ = curve(r)
                curves[(c, n, a)] = (w, u)
                info = r.get("controller_info") or {}
                if "order" in info:
                    orders.setdefault(n, int(info["order"]))
        for n, w in data[c].get("wcperf", {}).items():
            fa = w.get("destabilised_from_alpha")
            worst[(c, n)] = WorstCase(c, n, tuple(float(x) for x in w["alpha"]), tuple(num(x) for x in w["upper"]),
                                      tuple(num(x) for x in w["lower"]), None if fa is None else float(fa))
        for n, s in data[c].get("step", {}).items():
            steps[(c, n)] = StepMetrics(c, n, {k: num(v) for k, v in s["nominal"]["metrics"].items()},
                                        {k: num(v) for k, v in s["perturbed"]["metrics"].items()},
                                        bool(s.get("perturbed_stable", True)))
    effects = {c: CaseEffect(c, _pairs(cmp["cases"][c])) for c in cases if c != REF and c in cmp["cases"]}
    resynth = {c: {a: e["peak_pct"] for a, e in per.items()} for c, per in cmp.get("resynth", {}).items()}
    order = tuple(n for n in tuple(CONTROLLERS) + (RESYNTH,) if n in controllers)
    order += tuple(n for n in controllers if n not in order)
    rs = data.get(REF, {}).get("rs_real", {})
    dc_sweep = {n: (num(r["sweep_peak"]), num(r["sweep_peak_omega"])) for n, r in rs.items() if "sweep_peak" in r}
    return Findings(cases, order, peaks, effects, worst, steps, actuator_phases(cases), resynth, orders, dc_sweep,
                    curves)


def band_label() -> str:
    return f"{BAND[0]:g}–{BAND[1]:g} rad/s"
