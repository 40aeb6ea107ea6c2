"""The study's store (experiments.store): per-case result files and summary.json, their JSON round-trips
(∞ included), the typed peaks (experiments.records), the documented shape of summary.json
(experiments.summary_schema, docs/summary-schema.md) checked on a stored study (tests/data/study_results.tar.xz),
the errors for bad files, the one class of the four frequency-domain tests and the one process pool."""

from __future__ import annotations

import copy
import dataclasses
import json
import math
import os
import re
from pathlib import Path

import numpy as np
import pytest

from experiments import common, metrics, store
from experiments.fixture import unpack_fixture
from experiments.mu_analysis import FrequencyAnalysis
from experiments.records import BnbPeak, Certificate, FrequencyPeak, RecordError
from experiments.summary_schema import PLACEHOLDERS, STEP_METRICS, SUMMARY_SCHEMA, markdown, problems

ROOT = Path(__file__).resolve().parents[1]
FIXTURE = ROOT / "tests" / "data" / "study_results.tar.xz"
SCHEMA_DOC = ROOT / "docs" / "summary-schema.md"


@pytest.fixture(scope="module")
def study(tmp_path_factory):
    """The stored study unpacked: ``(directory, data, summary)``."""
    out = unpack_fixture(FIXTURE, tmp_path_factory.mktemp("store") / "results")
    return out, store.load(out), store.read_summary(out)


# --------------------------------------------------------------------------------------------------
# summary.json and its schema

def test_schema_document_is_generated_from_the_constant():
    assert SCHEMA_DOC.read_text() == markdown(), (
        "docs/summary-schema.md is out of date: python -m experiments.summary_schema docs/summary-schema.md")


def test_stored_summary_matches_the_documented_schema(study):
    _, _, s = study
    assert problems(s) == []
    assert store.check_summary(s) == []


def test_every_documented_key_of_the_results_occurs_in_the_stored_summary(study):
    """Each key the schema documents under ``cases`` and ``settings`` (what store.summary writes) is there."""
    _, _, s = study
    seen = set()

    def walk(value, path):
        seen.add(path)
        if isinstance(value, dict):
            for k, v in value.items():
                walk(v, f"{path}/{k}" if path else k)

    walk(s, "")
    pattern = {p: "(" + "|".join(re.escape(v) for v in ph.values) + ")" if ph.values else r"[^/]+"
               for p, ph in PLACEHOLDERS.items()}
    for key in SUMMARY_SCHEMA:
        if key.path.split("/")[0] not in ("cases", "settings"):
            continue
        rx = "/".join(pattern.get(seg, re.escape(seg)) for seg in key.path.split("/"))
        assert any(re.fullmatch(rx, p) for p in seen), key.path


def test_schema_names_match_the_code(study):
    """The settings, step metrics, signals and levels the schema lists are the code's."""
    _, data, s = study
    assert {k.name for k in SUMMARY_SCHEMA if k.parent == "settings"} == {
        f.name for f in dataclasses.fields(common.Settings)}
    from shuttle.simulation import StepMetrics
    rms = {"rms_ele_rate", "rms_rud_rate", "rms_ele_accel", "rms_rud_accel"}
    assert set(STEP_METRICS) == {f.name for f in dataclasses.fields(StepMetrics)} - {"finite"} | rms
    for e in s["cases"].values():
        for st in e["step"].values():
            assert set(st["nominal"]) == set(STEP_METRICS) | {"finite"}
        for wc in e["wcperf"].values():
            assert set(wc["at"]) == set(PLACEHOLDERS["<level>"].values)
    assert PLACEHOLDERS["<signal>"].values == metrics.SIGNALS


def test_schema_finds_what_departs_from_it(study):
    _, _, s = study
    s = copy.deepcopy(s)
    peaks = s["cases"]["original"]["controllers"]["k_h"]
    peaks["rp"]["upper"] = "inf"              # a peak is always a finite number
    del peaks["np"]["omega"]                   # required
    s["cases"]["original"]["wcperf"]["k_h"]["extra_key"] = 1
    s["cases"]["elsewhere"] = {}               # not a case
    s["settings"]["points"] = 1.5
    s["provenance"]["git"] = None              # allowed: outside git
    s["reproducibility"] = {}                  # allowed: not measured
    found = problems(s)
    assert found == ["cases/original/controllers/k_h/np/omega: missing",
                     "cases/original/controllers/k_h/rp/upper: expected number, got 'inf'",
                     "cases/original/wcperf/k_h/extra_key: not in the schema",
                     "cases/elsewhere: not in the schema",
                     "settings/points: expected int, got 1.5"]
    assert set(found) <= set(store.check_summary(s))
    assert "original/k_h/rp/upper = 'inf'" in store.check_summary(s)


def test_summary_rebuilds_the_stored_summary(study):
    """store.summary on the stored per-case results gives the stored summary's cases, exactly."""
    _, data, s = study
    rebuilt = store.summary(data, s["settings"], s["run"])
    assert common.jsonable(rebuilt) == {"cases": s["cases"], "settings": s["settings"], "run": s["run"]}


def test_summary_names_a_result_without_a_peak(study):
    _, data, s = study
    data = copy.deepcopy(data)
    del data["no_delay"]["rs_real"]["k_x"]["upper"]
    with pytest.raises(RecordError, match=r"no_delay/rs_real/k_x: FrequencyPeak: missing key 'upper'"):
        store.summary(data, s["settings"], s["run"])


# --------------------------------------------------------------------------------------------------
# per-case files: round trips

def test_every_analysis_result_round_trips(study, tmp_path):
    """load(write(x)) == x for every analysis and case of the stored study (JSON form)."""
    _, data, s = study
    for case, per in data.items():
        for analysis, results in per.items():
            path = store.write_results(tmp_path, case, analysis, results, s["settings"])
            assert path == tmp_path / case / f"{analysis}.json"
    assert store.load(tmp_path) == data
    assert store.read_results(tmp_path, "original", "rp") == data["original"]["rp"]
    assert store.controllers_in(data) == list(common.ALL_CONTROLLERS)


def test_infinity_survives_the_round_trip(tmp_path):
    """±∞ is written as "inf"/"-inf" (strict JSON), read back as that string and decoded by num; NaN → null."""
    res = {"k_x": {"upper": math.inf, "lower": -math.inf, "gap": math.nan, "curve": np.array([1.0, np.inf]),
                   "flag": np.bool_(True), "n": np.int64(3)}}
    path = store.write_results(tmp_path, "original", "wcperf", res, common.Settings())
    text = path.read_text()
    assert "Infinity" not in text and "NaN" not in text
    back = store.load(tmp_path)["original"]["wcperf"]
    assert back == common.jsonable(res) == {"k_x": {"upper": "inf", "lower": "-inf", "gap": None,
                                                     "curve": [1.0, "inf"], "flag": True, "n": 3}}
    assert common.num(back["k_x"]["upper"]) == math.inf and common.num(back["k_x"]["lower"]) == -math.inf
    assert math.isnan(common.num(back["k_x"]["gap"]))
    assert json.loads(text)["settings"] == common.Settings().as_dict()


def test_typed_peak_round_trips_with_infinity(tmp_path):
    peak = FrequencyPeak(upper=math.inf, lower=0.5, omega=0.0, lower_omega=2.0,
                         certified=Certificate(upper=math.inf, complete=False, bands=((0.0, math.inf, math.inf),)),
                         bnb=BnbPeak(upper=math.inf, lower=0.5, gap_before=math.inf, gap=math.inf,
                                     status="budget reached", verified=True))
    store.write_results(tmp_path, "no_delay", "rp", {"k_mu": peak.to_json()}, common.Settings())
    back = FrequencyPeak.from_json(store.load(tmp_path)["no_delay"]["rp"]["k_mu"])
    assert back == peak and back.upper == math.inf and back.certified.bands[0][1] == math.inf
    e = back.summary_entry()
    assert e["upper"] == e["certified_upper"] == e["bnb_upper"] == common.LARGE and e["gap"] == common.LARGE


def test_typed_peaks_round_trip_the_stored_results_exactly(study):
    _, data, _ = study
    n = 0
    for per in data.values():
        for analysis in common.MU_ANALYSES:
            for r in per[analysis].values():
                peak = FrequencyPeak.from_json(r)
                assert peak.to_json() == FrequencyPeak.peak_json(r)
                assert FrequencyPeak.from_json(peak.to_json()) == peak
                assert peak.certified.complete and (peak.bnb is not None) == (analysis in ("rs_real", "rp"))
                n += 1
    assert n == 3 * 4 * 5
    # keys a record does not know are kept
    cert = {"upper": 1.0, "complete": True, "future": [1, "inf"]}
    assert Certificate.from_json(cert).to_json() == cert


def test_records_reject_values_of_the_wrong_type():
    with pytest.raises(RecordError, match="FrequencyPeak: missing key 'omega'"):
        FrequencyPeak.from_json({"upper": 1.0, "lower": 0.5})
    with pytest.raises(RecordError, match=r"Certificate.complete: expected bool"):
        Certificate.from_json({"upper": 1.0, "complete": "yes"})
    with pytest.raises(RecordError, match=r"FrequencyPeak.upper: expected a number"):
        FrequencyPeak.from_json({"upper": [1.0], "lower": 0.5, "omega": 1.0})
    with pytest.raises(RecordError, match="expected a JSON object"):
        BnbPeak.from_json([1, 2])


# --------------------------------------------------------------------------------------------------
# bad files

def test_bad_files_raise_the_stores_error_naming_them(tmp_path):
    missing = tmp_path / "original" / "rp.json"
    with pytest.raises(store.StoreError, match=re.escape(str(missing))) as err:
        store.read_results(tmp_path, "original", "rp")
    assert err.value.path == missing and "no such file" in str(err.value)

    bad = tmp_path / "no_delay" / "np.json"
    bad.parent.mkdir()
    bad.write_text('{"controllers": {"k_h": {"upper": 1.0,}}}')
    with pytest.raises(store.StoreError, match=re.escape(str(bad)) + ": malformed JSON: .* line 1"):
        store.load(tmp_path)

    bad.write_text('{"controllers": {"k_h": {"upper": NaN}}}')
    with pytest.raises(store.StoreError, match="non-standard JSON constant NaN"):
        store.read_results(tmp_path, "no_delay", "np")

    bad.write_text('[1, 2, 3]')
    with pytest.raises(store.StoreError, match="not a per-case result file"):
        store.load(tmp_path, ["no_delay"])

    with pytest.raises(store.StoreError, match="no such study directory"):
        store.load(tmp_path / "nowhere")
    with pytest.raises(store.StoreError, match=re.escape(str(tmp_path / "summary.json"))):
        store.read_summary(tmp_path)
    (tmp_path / "summary.json").write_text("[]")
    with pytest.raises(store.StoreError, match="not a study summary"):
        store.read_summary(tmp_path)


def test_load_skips_analyses_a_case_lacks(study, tmp_path):
    _, data, s = study
    store.write_results(tmp_path, "slow_actuators", "np", data["slow_actuators"]["np"], s["settings"])
    assert store.load(tmp_path) == {"slow_actuators": {"np": data["slow_actuators"]["np"]}}


# --------------------------------------------------------------------------------------------------
# the analyses and the pool

def test_the_four_frequency_domain_modules_are_one_class():
    for key in common.MU_ANALYSES:
        mod = common.module(key)
        assert isinstance(mod.ANALYSIS, FrequencyAnalysis) and mod.ANALYSIS.key == key
        assert mod.compute == mod.ANALYSIS.compute and mod.write_case == mod.ANALYSIS.write_case
    with pytest.raises(ValueError, match="unknown frequency-domain test"):
        FrequencyAnalysis.of("wcperf", "not one of them")


def test_frequency_analysis_writes_its_case(study, tmp_path):
    _, data, s = study
    a = common.module("rs_real").ANALYSIS
    js, png = a.write_case("no_delay", data["no_delay"]["rs_real"], tmp_path, common.Settings())
    assert js == tmp_path / "no_delay" / "rs_real.json" and png.stat().st_size > 1000
    assert store.load(tmp_path)["no_delay"]["rs_real"] == data["no_delay"]["rs_real"]


def test_frequency_analysis_command_line(capsys):
    with pytest.raises(SystemExit) as done:
        common.module("rp").ANALYSIS.main(["--help"])
    assert done.value.code == 0
    out = capsys.readouterr().out
    assert "python -m experiments.robust_performance" in out and "Robust performance" in out


def test_one_forked_pool_runs_the_calls():
    pids = common.parallel_calls([(os.getpid, ()), (os.getpid, ()), (os.getpid, ())], workers=2)
    assert len(pids) == 3 and os.getpid() not in pids
    assert common.parallel_calls([(os.getpid, ())] * 2, parallel="serial") == [os.getpid()] * 2
    with common.forked_pool(2) as pool:
        assert pool.submit(os.getpid).result() != os.getpid()


def test_experiments_have_no_import_cycles():
    """The modules of experiments/ import one another one way (function-level imports included)."""
    import ast

    mods = {p.stem: p for p in (ROOT / "experiments").glob("*.py")}
    graph = {}
    for name, path in mods.items():
        deps = set()
        for node in ast.walk(ast.parse(path.read_text())):
            if isinstance(node, ast.ImportFrom) and node.level == 1:
                deps.update([node.module.split(".")[0]] if node.module else [a.name for a in node.names])
            elif isinstance(node, ast.ImportFrom) and (node.module or "").startswith("experiments."):
                deps.add(node.module.split(".")[1])
        graph[name] = deps & set(mods) - {name}
    done: set = set()

    def visit(name, stack):
        assert name not in stack, " → ".join(stack[stack.index(name):] + [name])
        if name not in done:
            for dep in graph[name]:
                visit(dep, stack + [name])
            done.add(name)

    for name in graph:
        visit(name, [])
