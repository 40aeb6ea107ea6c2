"""The study's files: the one place that reads and writes them.

* ``DIR/<case>/<analysis>.json`` — ``{"analysis", "case", "settings", "controllers": {name: result}}``, one
  per analysis and case: :func:`write_results` (the analyses' ``write_case``), :func:`read_results`, and
  :func:`load` for the whole study, ``data[case][analysis][controller]`` (what the figures, the metrics and
  the findings read);
* ``DIR/summary.json`` — the headline numbers for other programs: :func:`summary` builds them from ``data``,
  :func:`check_summary` checks them against the promised shape (:data:`SUMMARY_SCHEMA`,
  ``docs/summary-schema.md``), :func:`read_summary` reads them.

Files hold the JSON form of the results (:func:`experiments.common.jsonable`: ±∞ as ``"inf"``/``"-inf"``,
NaN as ``null``) and are read back as they are, so ``load`` returns what ``write_results`` was given, in JSON
form (``jsonable(x)``); numbers are read with :func:`experiments.common.num` (``"inf"`` → ∞) or through the
typed records of :mod:`experiments.records`. A file that is missing, is not JSON or does not have its
shape raises :class:`StoreError`, naming it.
"""

from __future__ import annotations

import json
import math
from pathlib import Path

from .common import ANALYSES, CASE_NAMES, MU_ANALYSES, controller_order, jsonable, num
from .records import FrequencyPeak, RecordError
from .summary_schema import SUMMARY_SCHEMA, problems as schema_problems

__all__ = ["StoreError", "SUMMARY_FILE", "SUMMARY_SCHEMA", "write_json", "read_json", "case_dir", "result_path",
           "write_results", "read_results", "load", "controllers_in", "summary", "check_summary", "read_summary",
           "jsonable", "num"]

SUMMARY_FILE = "summary.json"


class StoreError(Exception):
    """A study file that cannot be read: missing, not JSON, or without the expected shape. ``path`` is the
    file; the message names it."""

    def __init__(self, path, problem: str):
        self.path = Path(path)
        self.problem = problem
        super().__init__(f"{self.path}: {problem}")


# --------------------------------------------------------------------------------------------------
# JSON files

def write_json(path: Path, data) -> Path:
    """Write ``jsonable(data)`` to ``path`` as strict JSON (no NaN/Infinity literals), atomically (a
    temporary file renamed over it), creating its directory; returns ``path``."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    text = json.dumps(jsonable(data), indent=1, allow_nan=False)
    tmp = path.with_suffix(path.suffix + ".tmp")
    tmp.write_text(text + "\n")
    tmp.replace(path)
    return path


def _no_constant(name: str):
    raise ValueError(f"non-standard JSON constant {name}")


def read_json(path: Path):
    """The parsed JSON of ``path``; :class:`StoreError` if it is missing, unreadable or not strict JSON."""
    path = Path(path)
    try:
        text = path.read_text(encoding="utf-8")
    except FileNotFoundError:
        raise StoreError(path, "no such file") from None
    except (OSError, UnicodeDecodeError) as exc:
        raise StoreError(path, f"cannot be read ({exc})") from None
    try:
        return json.loads(text, parse_constant=_no_constant)
    except json.JSONDecodeError as exc:
        raise StoreError(path, f"malformed JSON: {exc.msg} at line {exc.lineno}, column {exc.colno}") from None
    except ValueError as exc:
        raise StoreError(path, f"malformed JSON: {exc}") from None


# --------------------------------------------------------------------------------------------------
# per-case results

def case_dir(out: Path, case: str) -> Path:
    """``out/<case>``, created if needed (per-case JSON and figures go there)."""
    d = Path(out) / case
    d.mkdir(parents=True, exist_ok=True)
    return d


def result_path(out: Path, case: str, analysis: str) -> Path:
    """``out/<case>/<analysis>.json``."""
    return Path(out) / case / f"{analysis}.json"


def write_results(out: Path, case: str, analysis: str, results: dict, settings) -> Path:
    """Write ``{controller: result}`` of one analysis on one case to ``out/<case>/<analysis>.json`` (with
    the analysis, the case and ``settings`` — a :class:`experiments.common.Settings` or its dict — and the
    controllers in the study's order); returns the path."""
    settings = settings.as_dict() if hasattr(settings, "as_dict") else dict(settings)
    return write_json(result_path(out, case, analysis),
                      {"analysis": analysis, "case": case, "settings": settings,
                       "controllers": {n: results[n] for n in controller_order(results)}})


def _controllers(path: Path) -> dict:
    """The ``controllers`` object of the result file ``path`` (:class:`StoreError` if it has none)."""
    doc = read_json(path)
    if not isinstance(doc, dict) or not isinstance(doc.get("controllers"), dict):
        raise StoreError(path, "not a per-case result file (no \"controllers\" object)")
    return doc["controllers"]


def read_results(out: Path, case: str, analysis: str) -> dict:
    """``{controller: result}`` (JSON form) from ``out/<case>/<analysis>.json``; :class:`StoreError` if the
    file is missing or malformed."""
    return _controllers(result_path(out, case, analysis))


def load(out: Path, cases=CASE_NAMES, analyses=tuple(ANALYSES)) -> dict:
    """``data[case][analysis][controller]`` (JSON form) from every ``out/<case>/<analysis>.json`` there is
    (analyses a case lacks are left out); :class:`StoreError` if ``out`` is not a directory or a file is
    malformed."""
    if not Path(out).is_dir():
        raise StoreError(out, "no such study directory")
    data: dict = {}
    for c in cases:
        for a in analyses:
            p = result_path(out, c, a)
            if p.is_file():
                data.setdefault(c, {})[a] = _controllers(p)
    return data


def controllers_in(data: dict) -> list[str]:
    """Every controller with a result anywhere in ``data``, in the study's order."""
    names = set()
    for per in data.values():
        for res in per.values():
            names.update(res)
    return controller_order(names)


# --------------------------------------------------------------------------------------------------
# summary.json

def _peak(case: str, analysis: str, name: str, result: dict) -> FrequencyPeak:
    """The typed peak of one result; a result without a peak's shape raises :class:`RecordError` naming
    ``case/analysis/name``."""
    try:
        return FrequencyPeak.from_json(result)
    except RecordError as exc:
        raise RecordError(f"{case}/{analysis}/{name}: {exc}") from None


def summary(data: dict, settings: dict, run: dict) -> dict:
    """summary.json's ``cases``, ``settings`` and ``run`` from ``data`` (:func:`load`): per case the peak of
    every frequency-domain test per controller (:meth:`experiments.records.FrequencyPeak.summary_entry`),
    the wcperf bounds, the step-response metrics, the controllers' γ and real RS at ω = 0. The shape is
    :data:`SUMMARY_SCHEMA`."""
    cases = {}
    for c in CASE_NAMES:
        if c not in data:
            continue
        ctrls: dict = {}
        for a in MU_ANALYSES:
            for n, r in data[c].get(a, {}).items():
                ctrls.setdefault(n, {})[a] = _peak(c, a, n, r).summary_entry()
        entry = {"controllers": {n: ctrls[n] for n in controller_order(ctrls)}}
        wc = data[c].get("wcperf", {})
        if wc:
            entry["wcperf"] = {n: {"alpha": r["alpha"], "upper": r["upper"], "lower": r["lower"],
                                   "at": r["at"], "destabilised_from_alpha": r.get("destabilised_from_alpha"),
                                   "worst_delta": r["worst_delta"],
                                   **({"gap": r["gap"], "bnb": r.get("bnb", {})} if "gap" in r else {})}
                               for n, r in wc.items()}
        st = data[c].get("step", {})
        if st:
            entry["step"] = {n: {"delta_source": r["delta_source"], "delta": r["delta"],
                                 "perturbed_stable": r["perturbed_stable"],
                                 "nominal": r["nominal"]["metrics"], "perturbed": r["perturbed"]["metrics"]}
                             for n, r in st.items()}
        gam = {}
        for a in MU_ANALYSES:
            for n, r in data[c].get(a, {}).items():
                info = r.get("controller_info") or {}
                if "gamma" in info:
                    gam[n] = info["gamma"]
        if gam:
            entry["gamma"] = gam
        rs = data[c].get("rs_real", {})
        if rs:
            entry["rs_real_dc"] = {n: {"upper": r["dc_upper"], "lower": r["dc_lower"],
                                       "sweep_peak": r["sweep_peak"], "sweep_peak_omega": r["sweep_peak_omega"]}
                                   for n, r in rs.items()}
        cases[c] = entry
    return {"cases": cases, "settings": settings, "run": run}


def check_summary(s: dict) -> list[str]:
    """Problems with the promised shape of summary.json (empty list: fine): every controller has the four
    tests with finite float ``upper``, ``lower``, ``omega``, and the whole summary matches
    :data:`SUMMARY_SCHEMA` (:func:`experiments.summary_schema.problems`)."""
    bad = []
    for c, e in s.get("cases", {}).items():
        for n, per in e.get("controllers", {}).items():
            for a in MU_ANALYSES:
                v = per.get(a)
                if not isinstance(v, dict):
                    bad.append(f"{c}/{n}/{a} missing")
                    continue
                for k in ("upper", "lower", "omega"):
                    if not (isinstance(v.get(k), float) and math.isfinite(v[k])):
                        bad.append(f"{c}/{n}/{a}/{k} = {v.get(k)!r}")
    return bad + schema_problems(jsonable(s))


def read_summary(out: Path) -> dict:
    """The parsed ``out/summary.json``; :class:`StoreError` if it is missing, malformed or not an object."""
    path = Path(out) / SUMMARY_FILE
    s = read_json(path)
    if not isinstance(s, dict):
        raise StoreError(path, "not a study summary (not a JSON object)")
    return s
