"""The shape of ``summary.json``: one Python constant, :data:`SUMMARY_SCHEMA`, that the document
``docs/summary-schema.md`` is generated from and :func:`problems` checks a summary against.

Every key is a :class:`Key`: its path from the top (``/``-separated; ``<case>``, ``<controller>`` … are
:data:`PLACEHOLDERS`, standing for a set of keys), its type (:data:`TYPES`), whether it is always present
and what it means. ``python -m experiments.summary_schema docs/summary-schema.md`` rewrites the document
(tests/test_store.py checks that it is up to date and that a stored study's summary.json matches).
"""

from __future__ import annotations

import argparse
import math
import re
from dataclasses import dataclass
from pathlib import Path

from .common import ALL_CONTROLLERS, CASE_NAMES, MU_ANALYSES, WCPERF_LEVELS

__all__ = ["Key", "Placeholder", "TYPES", "PLACEHOLDERS", "SUMMARY_SCHEMA", "STEP_METRICS", "problems",
           "markdown", "main"]


@dataclass(frozen=True)
class Key:
    """One documented key of summary.json: ``path`` from the top (``/``-separated, placeholders in ``<…>``),
    ``type`` (``|``-separated :data:`TYPES`), ``required`` (a literal key present in every non-empty object
    that holds it; not used for placeholders) and its ``meaning``."""

    path: str
    type: str
    meaning: str
    required: bool = True

    @property
    def name(self) -> str:
        """The last path segment (a literal key or a placeholder)."""
        return self.path.rsplit("/", 1)[-1]

    @property
    def parent(self) -> str:
        """The path of the object holding this key (``""``: the top)."""
        return self.path.rsplit("/", 1)[0] if "/" in self.path else ""


@dataclass(frozen=True)
class Placeholder:
    """A path segment standing for a set of keys: ``values`` (when fixed) or any key matching ``pattern``."""

    name: str
    meaning: str
    values: tuple = ()
    pattern: str | None = None

    def admits(self, key: str) -> bool:
        """Whether ``key`` is one of the keys this placeholder stands for."""
        return key in self.values or (self.pattern is not None and re.fullmatch(self.pattern, key) is not None)


#: type → its JSON form
TYPES = {
    "number": "a finite JSON number",
    "float": "a JSON number, or the string `\"inf\"` / `\"-inf\"` for ±∞, or `null` for NaN (undefined, "
             "not computed): `experiments.common.jsonable` writes it, `experiments.common.num` reads it back",
    "int": "a JSON integer",
    "bool": "`true` or `false`",
    "string": "a JSON string",
    "null": "`null`",
    "object": "a JSON object with the keys listed under it",
    "open": "a JSON object whose keys are not fixed here (see the meaning)",
    "list[number]": "a JSON array of finite numbers",
    "list[float]": "a JSON array of `float` values",
    "list[string]": "a JSON array of strings",
}

#: the step-response metrics (shuttle.simulation.StepMetrics without ``finite``, and the RMS values of
#: experiments.time_response): name → meaning
STEP_METRICS = {
    "overshoot_pct": "overshoot of φ over the 0.5 rad command, % (≥ 0)",
    "settling_time": "2 % settling time of φ, s (NaN: not settled at the end)",
    "phi_final": "φ at the last sample, rad",
    "peak_phi": "max |φ|, rad",
    "peak_ny": "max |n_y|, ft/s²",
    "peak_ele_rate": "max |elevon rate|, rad/s",
    "peak_rud_rate": "max |rudder rate|, rad/s",
    "peak_ele_accel": "max |elevon acceleration|, rad/s²",
    "peak_rud_accel": "max |rudder acceleration|, rad/s²",
    "rms_ele_rate": "RMS elevon rate, rad/s",
    "rms_rud_rate": "RMS rudder rate, rad/s",
    "rms_ele_accel": "RMS elevon acceleration, rad/s²",
    "rms_rud_accel": "RMS rudder acceleration, rad/s²",
}
_SIGNALS = ("phi", "ny", "turn_err", "bank_err", "theta_ele_dot", "theta_rud_dot", "theta_ele_ddot",
            "theta_rud_ddot")

PLACEHOLDERS = {p.name: p for p in (
    Placeholder("<case>", "an actuator case: `original` (the guide's model), `no_delay` (both delays removed), "
                "`slow_actuators` (ζ and ω of both actuators at 90 %)", CASE_NAMES),
    Placeholder("<controller>", "a controller: the stored `k_h`, `k_x`, `k_mu_complex`, `k_mu` (designed on the "
                "original case) and `k_h_resynth` (k_h re-synthesised on each case)", ALL_CONTROLLERS),
    Placeholder("<analysis>", "a frequency-domain test: `np` nominal performance (σ̄ of the 9×6 performance "
                "channel), `rs_complex` / `rs_real` robust stability (complex / real μ of the 9×9 aero "
                "channel), `rp` robust performance (mixed μ of the 18×15 closed loop)", MU_ANALYSES),
    Placeholder("<level>", "an uncertainty level α at which wcperf is quoted, as `f\"{α:g}\"`",
                tuple(f"{a:g}" for a in WCPERF_LEVELS)),
    Placeholder("<alpha>", "an uncertainty level α > 0 of the run's `alphas`, as `f\"{α:g}\"`",
                pattern=r"[0-9.]+(e[-+]?[0-9]+)?"),
    Placeholder("<response>", "a step response: `nominal`, or `perturbed` (with the worst-case real δ)",
                ("nominal", "perturbed")),
    Placeholder("<metric>", "a step-response metric (the table below)", tuple(STEP_METRICS)),
    Placeholder("<signal>", "a sampled signal: `phi` (φ), `ny` (n_y), `turn_err` (r − 0.037φ), `bank_err` "
                "(φ − φ_ideal), `theta_ele_dot`, `theta_rud_dot` (surface rates), `theta_ele_ddot`, "
                "`theta_rud_ddot` (surface accelerations)", _SIGNALS),
    Placeholder("<package>", "an installed Python package (`shuttle.provenance.PACKAGES`)", pattern=r"[\w.-]+"),
    Placeholder("<stored>", "a stored controller file `shuttle/data/<stored>.npz`", pattern=r"[\w.-]+"),
)}


def _settings(prefix: str) -> tuple:
    """The keys of :meth:`experiments.common.Settings.as_dict` under ``prefix``."""
    return (
        Key(f"{prefix}/points", "int", "frequency points of the μ / σ̄ grid, log-spaced wmin..wmax"),
        Key(f"{prefix}/wmin", "number", "lowest grid frequency, rad/s"),
        Key(f"{prefix}/wmax", "number", "highest grid frequency, rad/s"),
        Key(f"{prefix}/refine", "bool", "peaks refined between grid points"),
        Key(f"{prefix}/lower", "bool", "μ lower bounds computed"),
        Key(f"{prefix}/grid_steps", "int|null", "Dinkelbach steps per grid point for RP and complex RS on the "
           "Clarabel/cvxpy backend (null: full accuracy; the structured solver ignores it)"),
        Key(f"{prefix}/wcperf_points", "int", "wcperf grid: 0 plus this many log-spaced points 1e-2..1e2 rad/s"),
        Key(f"{prefix}/alphas", "list[number]", "wcperf uncertainty levels α (0 first)"),
        Key(f"{prefix}/t_final", "number", "step-response length, s"),
        Key(f"{prefix}/progress", "bool", "mu_sweep progress bars were shown"),
        Key(f"{prefix}/sweep_executor", "string", "mu_sweep's executor inside a task (`serial` or `auto`)"),
    )


def _band(prefix: str) -> tuple:
    """The keys of :func:`experiments.metrics.band_change` under ``prefix``."""
    b = f"{prefix}/band"
    sig = "where the reference curve is ≥ 0.1 of its peak"
    return (
        Key(b, "object", "change of the upper-bound curve over the band 1–50 rad/s, in % of the reference curve "
           "(`experiments.metrics.band_change`)"),
        Key(f"{b}/max", "float", "largest change (signed) over the band points"),
        Key(f"{b}/max_abs", "float", "|max|"),
        Key(f"{b}/omega", "float", "rad/s of `max`"),
        Key(f"{b}/level", "float", "reference curve at `omega` / its peak"),
        Key(f"{b}/mean", "float", f"mean change {sig}"),
        Key(f"{b}/higher", "float", "fraction of those points where the curve rose"),
        Key(f"{b}/points", "int", "band points compared"),
        Key(f"{b}/points_sig", "int", f"band points {sig}", False),
        Key(f"{b}/max_sig", "float", f"largest change (signed) {sig}"),
        Key(f"{b}/omega_sig", "float", "rad/s of `max_sig`"),
        Key(f"{b}/level_sig", "float", "reference curve at `omega_sig` / its peak"),
        Key(f"{b}/max_vs_peak", "float", "largest |change| in % of the reference peak"),
        Key(f"{b}/rise", "float", f"largest rise (≥ 0) {sig}"),
        Key(f"{b}/omega_rise", "float", "rad/s of `rise`"),
        Key(f"{b}/fall", "float", f"largest fall (≤ 0) {sig}"),
        Key(f"{b}/omega_fall", "float", "rad/s of `fall`"),
        Key(f"{b}/mean_low", "float", "mean change below the band's geometric middle", False),
        Key(f"{b}/mean_high", "float", "mean change above the band's geometric middle", False),
        Key(f"{b}/mid", "float", "the band's geometric middle, rad/s", False),
    )


_C = "cases/<case>"
_P = f"{_C}/controllers/<controller>/<analysis>"
_W = f"{_C}/wcperf/<controller>"
_S = f"{_C}/step/<controller>"
_X = "comparison/cases/<case>/<controller>"
_R = "reproducibility"

#: Every key of summary.json (written by :func:`experiments.store.summary` and
#: ``experiments.compare.finish``), in document order.
SUMMARY_SCHEMA: tuple[Key, ...] = (
    # ---- cases: experiments.store.summary
    Key("cases", "object", "the results, one entry per actuator case that has any"),
    Key(_C, "object", "one case"),
    Key(f"{_C}/controllers", "object", "the peak of every frequency-domain test per controller"),
    Key(f"{_C}/controllers/<controller>", "object", "one controller's four tests"),
    Key(_P, "object", "the peak of one test (`experiments.records.FrequencyPeak.summary_entry`)"),
    Key(f"{_P}/upper", "number", "upper bound on the peak of μ (σ̄ for `np`) over the grid, the refined peak and "
       "ω = 0 (the LMI bound before branch and bound); 1e300 where there is none"),
    Key(f"{_P}/lower", "number", "lower bound on the peak: μ of a checked destabilising Δ (`np`: the same σ̄ "
       "as `upper`); 0 where there is none"),
    Key(f"{_P}/omega", "number", "frequency of `upper`, rad/s (0: at ω = 0)"),
    Key(f"{_P}/certified_upper", "number", "whole-axis certificate: a bound valid for every ω in [0, ∞] "
       "(`mubounds.mu_peak`); 1e300 where there is none"),
    Key(f"{_P}/certified_complete", "bool", "the certificate covers the whole axis"),
    Key(f"{_P}/bnb_upper", "number", "`rs_real` and `rp`: the upper bound after branch and bound on the real "
       "parameters at the peak (≤ `upper`)", False),
    Key(f"{_P}/bnb_lower", "number", "`rs_real` and `rp`: the lower bound after branch and bound (≥ `lower`)",
       False),
    Key(f"{_P}/gap", "number", "`rs_real` and `rp`: bnb_upper / bnb_lower − 1, achieved", False),
    Key(f"{_P}/gap_before", "number", "`rs_real` and `rp`: upper / lower − 1 before branch and bound", False),
    Key(f"{_P}/bnb_status", "string", "`rs_real` and `rp`: `not needed` (gap already ≤ 1 %), `converged` or "
       "`budget reached`", False),
    Key(f"{_P}/bnb_verified", "bool", "`rs_real` and `rp`: every branch-and-bound certificate re-checks", False),
    Key(f"{_C}/wcperf", "object", "worst-case performance under real aero uncertainty of size α "
       "(`experiments.performance_degradation`), where it ran", False),
    Key(_W, "object", "one controller"),
    Key(f"{_W}/alpha", "list[number]", "the uncertainty levels α (the run's `alphas`)"),
    Key(f"{_W}/upper", "list[float]", "upper bound on wc(α) = sup over |δᵢ| ≤ α of the perturbed H∞ norm, per "
       "α; `\"inf\"` where no certificate exists (a real δ of that size may destabilise)"),
    Key(f"{_W}/lower", "list[float]", "lower bound on wc(α) per α (a gain achieved by a real δ); `\"inf\"` "
       "where a real δ of size α destabilises the loop"),
    Key(f"{_W}/gap", "list[float]", "upper / lower − 1 per α after branch and bound (`\"inf\"` with the bounds)"),
    Key(f"{_W}/at", "object", "the bounds at the quoted levels"),
    Key(f"{_W}/at/<level>", "object", "the listed α nearest that level"),
    Key(f"{_W}/at/<level>/alpha", "number", "that α"),
    Key(f"{_W}/at/<level>/upper", "float", "upper bound on wc(α) (`\"inf\"`: none)"),
    Key(f"{_W}/at/<level>/lower", "float", "lower bound on wc(α) (`\"inf\"`: destabilised)"),
    Key(f"{_W}/at/<level>/gap", "float", "upper / lower − 1"),
    Key(f"{_W}/destabilised_from_alpha", "number|null", "the smallest α whose lower bound is ∞ (a real δ of that "
       "size destabilises); null: none"),
    Key(f"{_W}/worst_delta", "list[float]", "the worst-case real δ found (|δᵢ| ≤ the largest α), used by the "
       "perturbed step response"),
    Key(f"{_W}/bnb", "object", "the branch and bound of every α > 0 that needed one"),
    Key(f"{_W}/bnb/<alpha>", "object", "one α"),
    Key(f"{_W}/bnb/<alpha>/status", "string", "`mubounds.bnb` status: `CONVERGED`, `ROOT`, `NODE_LIMIT`, "
       "`TIME_LIMIT` or `UNBOUNDED`"),
    Key(f"{_W}/bnb/<alpha>/nodes", "int", "nodes explored"),
    Key(f"{_W}/bnb/<alpha>/seconds", "number", "time taken, s"),
    Key(f"{_W}/bnb/<alpha>/gap", "float", "upper / lower − 1 reached"),
    Key(f"{_W}/bnb/<alpha>/lower", "float", "lower bound reached"),
    Key(f"{_W}/bnb/<alpha>/upper", "float", "upper bound reached"),
    Key(f"{_C}/step", "object", "0.5 rad bank-angle step responses, sampled-data loop "
       "(`experiments.time_response`), where they ran", False),
    Key(_S, "object", "one controller"),
    Key(f"{_S}/delta_source", "string", "where the perturbed response's real δ comes from (wcperf's worst case "
       "or the seed's BADPERTZMU, and why)"),
    Key(f"{_S}/delta", "list[number]", "the 9 real aero perturbations δᵢ of the perturbed response"),
    Key(f"{_S}/perturbed_stable", "bool", "the loop is stable with that δ"),
    Key(f"{_S}/<response>", "object", "the response's metrics"),
    Key(f"{_S}/<response>/finite", "bool", "every signal stayed finite"),
    Key(f"{_S}/<response>/<metric>", "float", "the metric (null where undefined, e.g. not settled)"),
    Key(f"{_C}/gamma", "object", "H∞ γ of the controllers that have one (k_h, k_x, k_mu_complex, "
       "k_h_resynth)", False),
    Key(f"{_C}/gamma/<controller>", "number", "γ"),
    Key(f"{_C}/rs_real_dc", "object", "real-μ robust stability at ω = 0 beside the sweep's own peak", False),
    Key(f"{_C}/rs_real_dc/<controller>", "object", "one controller"),
    Key(f"{_C}/rs_real_dc/<controller>/upper", "float", "upper bound on real μ at ω = 0"),
    Key(f"{_C}/rs_real_dc/<controller>/lower", "float", "lower bound on real μ at ω = 0"),
    Key(f"{_C}/rs_real_dc/<controller>/sweep_peak", "float", "the sweep's peak upper bound over the grid (ω > 0)"),
    Key(f"{_C}/rs_real_dc/<controller>/sweep_peak_omega", "float", "its frequency, rad/s"),
    # ---- settings and run
    Key("settings", "object", "the settings of the run that computed the results (`experiments.common.Settings`)"),
    *_settings("settings"),
    Key("run", "object", "how the results and the report were made (`experiments.compare`)"),
    Key("run/compute_seconds", "number", "wall time of the tasks, s", False),
    Key("run/task_seconds_total", "number", "sum of the tasks' own times, s", False),
    Key("run/tasks", "int", "tasks computed", False),
    Key("run/errors", "list[string]", "failed tasks, `analysis/case/controller: error`", False),
    Key("run/parallel", "string", "`jobs`, `sweep`, `serial` or `dask ADDRESS`", False),
    Key("run/workers", "int", "worker processes", False),
    Key("run/controllers_missing", "list[string]", "requested stored controllers that do not exist", False),
    Key("run/settings", "object", "the settings again, as the run recorded them", False),
    *_settings("run/settings"),
    Key("run/python", "string", "Python version of the report build"),
    Key("run/wall_seconds", "number", "wall time of the whole study, s", False),
    Key("run/report_only", "bool", "the report was rebuilt from stored results (`--report-only`)", False),
    Key("run/report_seconds", "number", "wall time of that rebuild, s", False),
    Key("run/pdf", "open", "the PDF build (`experiments.pdf.PdfBuild.summary`: status, pages, body pages, LaTeX "
       "errors, overfull boxes, …) and `body_words`", False),
    # ---- comparison: experiments.metrics.compare
    Key("comparison", "object", "the cross-case comparisons (`experiments.metrics.compare`)"),
    Key("comparison/cases", "object", "every case against the original"),
    Key("comparison/cases/<case>", "object", "one case (not `original`)"),
    Key(_X, "object", "one controller"),
    Key(f"{_X}/<analysis>", "object", "one test's peak and curve"),
    Key(f"{_X}/<analysis>/from", "float", "peak upper bound on the original case"),
    Key(f"{_X}/<analysis>/to", "float", "peak upper bound on this case"),
    Key(f"{_X}/<analysis>/peak_pct", "float", "(to − from) / from, %"),
    Key(f"{_X}/<analysis>/lower_pct", "float", "the same for the peak lower bound, %"),
    Key(f"{_X}/<analysis>/omega_from", "float", "frequency of `from`, rad/s"),
    Key(f"{_X}/<analysis>/omega_to", "float", "frequency of `to`, rad/s"),
    *_band(f"{_X}/<analysis>"),
    Key(f"{_X}/wcperf", "object", "wcperf against the original case", False),
    Key(f"{_X}/wcperf/<level>", "object", "at one quoted level"),
    *(Key(f"{_X}/wcperf/<level>/{b}_{end}", "float", text.format(b))
      for b in ("upper", "lower") for end, text in (("from", "{} bound on wc(α), original case"),
                                                    ("to", "{} bound on wc(α), this case"),
                                                    ("pct", "change of the {} bound, %"))),
    Key(f"{_X}/wcperf/curve_max_pct", "object", "largest change of the upper bound over the α > 0 where both "
       "are finite"),
    Key(f"{_X}/wcperf/curve_max_pct/pct", "float", "that change, %"),
    Key(f"{_X}/wcperf/curve_max_pct/alpha", "float", "its α"),
    Key(f"{_X}/step", "object", "the step responses against the original case", False),
    Key(f"{_X}/step/<response>", "object", "one response"),
    Key(f"{_X}/step/<response>/<metric>", "object", "one metric"),
    Key(f"{_X}/step/<response>/<metric>/from", "float", "on the original case"),
    Key(f"{_X}/step/<response>/<metric>/to", "float", "on this case"),
    Key(f"{_X}/step/<response>/<metric>/pct", "float", "change, %"),
    Key(f"{_X}/step/<response>/signal_diff_pct", "object", "100 · max |y(t) − y_original(t)| / max |y_original| "
       "per signal"),
    Key(f"{_X}/step/<response>/signal_diff_pct/<signal>", "float", "that difference, %"),
    Key(f"{_X}/step/same_delta", "bool", "both perturbed responses use the same δ"),
    Key(f"{_X}/step/delta_from", "list[float]", "δ on the original case"),
    Key(f"{_X}/step/delta_to", "list[float]", "δ on this case"),
    Key(f"{_X}/step/source_from", "string", "where δ comes from on the original case"),
    Key(f"{_X}/step/source_to", "string", "where δ comes from on this case"),
    Key("comparison/resynth", "object", "k_h_resynth against the stored k_h on the same case"),
    Key("comparison/resynth/<case>", "object", "one case"),
    Key("comparison/resynth/<case>/<analysis>", "object", "one test"),
    Key("comparison/resynth/<case>/<analysis>/fixed", "float", "stored k_h's peak upper bound"),
    Key("comparison/resynth/<case>/<analysis>/resynth", "float", "k_h_resynth's peak upper bound"),
    Key("comparison/resynth/<case>/<analysis>/peak_pct", "float", "(resynth − fixed) / fixed, %"),
    *_band("comparison/resynth/<case>/<analysis>"),
    # ---- provenance: shuttle.provenance.provenance
    Key("provenance", "object", "the environment that computed the results (`shuttle.provenance`; a "
       "`--report-only` rebuild keeps it)"),
    Key("provenance/python", "string", "Python version"),
    Key("provenance/platform", "string", "`platform.platform()`"),
    Key("provenance/machine", "string", "`platform.machine()`"),
    Key("provenance/blas", "string", "the BLAS numpy was built against"),
    Key("provenance/packages", "object", "installed versions"),
    Key("provenance/packages/<package>", "string", "version (`not installed` for a missing one)"),
    Key("provenance/git", "object|null", "the code revision (null outside git)"),
    Key("provenance/git/commit", "string", "commit hash"),
    Key("provenance/git/dirty", "bool", "tracked files had uncommitted changes"),
    Key("provenance/controllers", "object", "the stored controller files"),
    Key("provenance/controllers/<stored>", "object", "one file"),
    Key("provenance/controllers/<stored>/file", "string", "its path in the repository"),
    Key("provenance/controllers/<stored>/sha256", "string", "SHA-256 of its bytes"),
    Key("provenance/controllers/<stored>/bytes", "int", "its size"),
    # ---- reproducibility: experiments.reproducibility.reproducibility
    Key(_R, "object", "which digits survive another environment (`experiments.reproducibility`; empty when "
       "nothing was measured)"),
    Key(f"{_R}/regenerated", "object", "k_h regenerated here (k_h_resynth on the original case) against the "
       "stored k_h", False),
    Key(f"{_R}/regenerated/case", "string", "the case (`original`)"),
    Key(f"{_R}/regenerated/analyses", "object", "per test"),
    Key(f"{_R}/regenerated/analyses/<analysis>", "object", "one test"),
    *(Key(f"{_R}/regenerated/analyses/<analysis>/{b}_{end}", "float", f"peak {b} bound, {text}")
      for b in ("upper", "lower") for end, text in (("stored", "stored k_h"), ("regenerated", "regenerated k_h"),
                                                    ("rel", "relative difference"))),
    Key(f"{_R}/regenerated/max_rel", "float", "largest relative difference"),
    Key(f"{_R}/regenerated/controller", "object", "the two controllers (`controller_drift`)", False),
    Key(f"{_R}/regenerated/controller/case", "string", "the case they were designed on"),
    Key(f"{_R}/regenerated/controller/gamma_stored", "number|null", "stored k_h's γ"),
    Key(f"{_R}/regenerated/controller/gamma_regenerated", "number|null", "regenerated k_h's γ"),
    Key(f"{_R}/regenerated/controller/response_rel_diff", "float", "max σ̄(K₁ − K₀) / max σ̄(K₀) over 1e-2..1e3 rad/s"),
    Key(f"{_R}/regenerated/controller/states_stored", "int", "stored k_h's order"),
    Key(f"{_R}/regenerated/controller/states_regenerated", "int", "regenerated k_h's order"),
    Key(f"{_R}/rounding", "object", "k_h designed from plant data perturbed by a few ulps "
       "(`rounding_sensitivity`)", False),
    Key(f"{_R}/rounding/trials", "int", "seeded draws"),
    Key(f"{_R}/rounding/ulps", "number", "perturbation size, units in the last place"),
    Key(f"{_R}/rounding/seed", "int", "random seed"),
    Key(f"{_R}/rounding/gammas", "list[number]", "γ of each redesigned k_h"),
    Key(f"{_R}/rounding/response_rel_diff", "float", "largest relative response difference to the stored k_h"),
    Key(f"{_R}/rounding/omega", "object", "per test: the stored k_h's peak frequency, where the bounds are compared"),
    Key(f"{_R}/rounding/omega/<analysis>", "number", "rad/s"),
    Key(f"{_R}/rounding/stored", "object", "per test: the stored k_h's bound at that frequency"),
    Key(f"{_R}/rounding/stored/<analysis>", "number", "the bound"),
    Key(f"{_R}/rounding/bound_rel_diff", "object", "per test: largest relative change of that bound"),
    Key(f"{_R}/rounding/bound_rel_diff/<analysis>", "float", "the change"),
    Key(f"{_R}/rounding/max_rel", "float", "largest of them"),
    Key(f"{_R}/max_rel", "float", "the larger of the two measurements' largest relative changes", False),
    Key(f"{_R}/digits", "int|null", "significant digits that survive it (null: nothing moved)", False),
)


# --------------------------------------------------------------------------------------------------
# checking

_BY_PATH = {k.path: k for k in SUMMARY_SCHEMA}
_CHILDREN: dict[str, list[Key]] = {}
for _key in SUMMARY_SCHEMA:
    _CHILDREN.setdefault(_key.parent, []).append(_key)


def _is(value, token: str) -> bool:
    """Whether ``value`` (parsed JSON) has the type ``token`` of :data:`TYPES`."""
    if token.startswith("list[") and token.endswith("]"):
        return isinstance(value, list) and all(_is(v, token[5:-1]) for v in value)
    if token == "number":
        return isinstance(value, (int, float)) and not isinstance(value, bool) and math.isfinite(value)
    if token == "float":
        return value is None or value in ("inf", "-inf") or (isinstance(value, (int, float))
                                                             and not isinstance(value, bool))
    if token == "int":
        return isinstance(value, int) and not isinstance(value, bool)
    if token in ("object", "open"):
        return isinstance(value, dict)
    return type(value) is {"bool": bool, "string": str, "null": type(None)}[token]


def _matches(value, type_: str) -> bool:
    return any(_is(value, t) for t in type_.split("|"))


def _child(parent: str, key: str) -> Key | None:
    """The schema key for ``key`` inside the object at schema path ``parent``: a literal first, else a
    placeholder that admits it."""
    kids = _CHILDREN.get(parent, [])
    for k in kids:
        if k.name == key:
            return k
    for k in kids:
        p = PLACEHOLDERS.get(k.name)
        if p is not None and p.admits(key):
            return k
    return None


def problems(summary: dict) -> list[str]:
    """Every way ``summary`` (parsed summary.json) departs from :data:`SUMMARY_SCHEMA`: keys not in it,
    values of another type, required keys missing from a non-empty object. Empty: it matches."""
    out: list[str] = []

    def walk(value, schema_path: str, where: str, type_: str) -> None:
        if not _matches(value, type_):
            out.append(f"{where or '/'}: expected {type_}, got {value!r:.60}")
            return
        if not isinstance(value, dict) or "object" not in type_.split("|"):
            return
        for key, v in value.items():
            k = _child(schema_path, key)
            if k is None:
                out.append(f"{where}/{key}: not in the schema" if where else f"{key}: not in the schema")
                continue
            walk(v, k.path, f"{where}/{key}" if where else key, k.type)
        if value:
            out.extend(f"{where}/{k.name}: missing" if where else f"{k.name}: missing"
                       for k in _CHILDREN.get(schema_path, [])
                       if k.required and k.name not in PLACEHOLDERS and k.name not in value)

    walk(summary, "", "", "object")
    return out


# --------------------------------------------------------------------------------------------------
# the document

_INTRO = """\
# summary.json

`python -m experiments.compare --out DIR` (and `--report-only`) writes `DIR/summary.json`: the study's
headline numbers for other programs. `experiments.store.summary` builds `cases` and `settings` from the
per-case results `DIR/<case>/<analysis>.json`; `experiments.compare` adds `run`, `comparison`, `provenance`
and `reproducibility`. `experiments.store.check_summary` checks a summary against this schema, and
`tests/test_store.py` checks a stored study's summary.json.

This document is generated from `experiments.summary_schema.SUMMARY_SCHEMA` (the one source):
`python -m experiments.summary_schema docs/summary-schema.md`.

## Numbers and ∞

JSON has no ∞ or NaN. A `float` value is a JSON number, the string `"inf"` (or `"-inf"`) for ±∞, or `null`
for NaN (undefined or not computed); read it with `experiments.common.num` (`float("inf")` does the same for
the strings). ∞ is meaningful: a wcperf lower bound `"inf"` means a real perturbation of that size
destabilises the loop, an upper bound `"inf"` that no bound could be certified. The peaks under
`cases/<case>/controllers` are `number`s, always finite: ∞ is written there as 1e300
(`experiments.common.LARGE`) and a missing lower bound or frequency as 0.

## Reading the tables

A path runs from the top of the file, `/`-separated; a segment in `<…>` is a placeholder for a set of keys.
*always*: the key is present in every non-empty object that holds it (an empty object, e.g. an unmeasured
`reproducibility`, stands for "not measured"); *optional*: present when its meaning says; *per key*: a
placeholder, one entry per key it stands for. The keys most programs read are the peaks
`cases/<case>/controllers/<controller>/<analysis>/{upper, lower, omega}` and the worst-case performance
`cases/<case>/wcperf/<controller>/at/{"0.5", "1"}/{upper, lower}`.
"""


def _cell(text: str) -> str:
    return text.replace("|", "\\|")


def markdown() -> str:
    """``docs/summary-schema.md``: the introduction, the types, the placeholders and one table per
    top-level key of :data:`SUMMARY_SCHEMA`."""
    lines = [_INTRO, "## Types", "", "| type | JSON |", "|---|---|"]
    lines += [f"| `{t}` | {_cell(m)} |" for t, m in TYPES.items()]
    lines += ["", "`a|b`: either.", "", "## Placeholders", "", "| placeholder | stands for |", "|---|---|"]
    for p in PLACEHOLDERS.values():
        lines.append(f"| `{p.name}` | {_cell(p.meaning)} |")
    lines += ["", "### Step-response metrics (`<metric>`)", "", "| metric | meaning |", "|---|---|"]
    lines += [f"| `{k}` | {_cell(m)} |" for k, m in STEP_METRICS.items()]
    for top in [k for k in SUMMARY_SCHEMA if not k.parent]:
        lines += ["", f"## `{top.path}`", "", f"{top.meaning[0].upper()}{top.meaning[1:]}.", "",
                  "| key | type | present | meaning |", "|---|---|---|---|"]
        for k in SUMMARY_SCHEMA:
            if k.path.startswith(top.path + "/"):
                present = "per key" if k.name in PLACEHOLDERS else "always" if k.required else "optional"
                lines.append(f"| `{_cell(k.path)}` | `{_cell(k.type)}` | {present} | {_cell(k.meaning)} |")
    return "\n".join(lines) + "\n"


def main(argv=None) -> int:
    """``python -m experiments.summary_schema [FILE]``: write :func:`markdown` to FILE (default: stdout)."""
    p = argparse.ArgumentParser(prog="python -m experiments.summary_schema", description=__doc__.split("\n")[0])
    p.add_argument("file", nargs="?", type=Path, help="where to write the document (docs/summary-schema.md)")
    args = p.parse_args(argv)
    text = markdown()
    if args.file is None:
        print(text, end="")
    else:
        args.file.write_text(text)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
