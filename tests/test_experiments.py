"""End-to-end run of the study (experiments.compare) on a coarse grid, and the JSON helpers.

The study itself is `python -m experiments.compare --out DIR` (100 points, all cases, a few minutes); here it
runs on 8 points, all three cases, a 5-point wcperf grid and 3 α values, without peak refinement, for every stored
controller (k_x/k_mu are skipped with a message if they are not designed yet).
"""

from __future__ import annotations

import json
import math

import pytest

from experiments import common
from experiments.compare import check_summary, main as compare_main

ANALYSES = ("np", "rs_complex", "rs_real", "rp")
CASES = ("original", "no_delay", "slow_actuators")


@pytest.fixture(scope="module")
def study(tmp_path_factory):
    out = tmp_path_factory.mktemp("study")
    rc = compare_main(["--out", str(out), "--points", "8", "--cases", ",".join(CASES), "--no-refine",
                       "--wcperf-points", "4", "--alphas", "0,0.5,1", "--t-final", "4", "--grid-steps", "1", "--quiet"])
    return out, rc


def test_compare_runs_and_writes_everything(study):
    out, rc = study
    assert rc == 0
    for name in ("summary.json", "report.md", "report.tex", "tables.md"):
        assert (out / name).is_file() and (out / name).stat().st_size > 0, name
    have = common.available_controllers(common.CONTROLLERS)
    assert "k_h" in have
    names = have + [common.RESYNTH]
    for case in CASES:
        for a in ANALYSES + ("wcperf", "step"):
            assert (out / case / f"{a}.json").is_file(), (case, a)
        for a in ANALYSES + ("wcperf",):
            assert (out / case / f"{a}.png").stat().st_size > 1000, (case, a)
        for n in names:
            assert (out / case / f"time_response_{n}.png").is_file(), (case, n)
    for a in ANALYSES + ("wcperf",):
        assert (out / f"compare_{a}.png").is_file(), a
    for n in names:
        assert (out / f"compare_time_{n}.png").is_file(), n


def test_summary_shape(study):
    out, _ = study
    text = (out / "summary.json").read_text()
    assert "NaN" not in text and "Infinity" not in text
    s = json.loads(text)
    assert set(s["cases"]) == set(CASES)
    names = set(common.available_controllers(common.CONTROLLERS)) | {common.RESYNTH}
    for case in CASES:
        ctrls = s["cases"][case]["controllers"]
        assert set(ctrls) == names
        for n, per in ctrls.items():
            assert set(per) == set(ANALYSES), (case, n)
            for a, v in per.items():
                assert set(v) == {"upper", "lower", "omega"}
                assert all(isinstance(v[k], float) and math.isfinite(v[k]) for k in v), (case, n, a, v)
                assert v["lower"] <= v["upper"] * (1 + 1e-6) + 1e-12, (case, n, a, v)
            assert per["np"]["lower"] == per["np"]["upper"]
    assert check_summary(s) == []
    # the original-case re-synthesis reproduces the stored k_h: identical numbers
    o = s["cases"]["original"]["controllers"]
    assert o[common.RESYNTH] == o["k_h"]


def test_report_structure(study):
    out, _ = study
    md = (out / "report.md").read_text()
    for heading in ("Introduction to the robustness analysis problem", "Effect of the actuator delay",
                    "damping factor and natural frequency", "Summary and comments", "References"):
        assert heading in md, heading
    for ref in ("Doyle, K. Lenz and A. Packard", "Fan, A. L. Tits", "The complex structured singular value",
                "Young and J. C. Doyle", "User's Guide"):
        assert ref in md, ref
    assert "compare_rp.png" in md and "original/rp.png" in md
    tex = (out / "report.tex").read_text()
    assert tex.startswith(r"\documentclass") and tex.rstrip().endswith(r"\end{document}")
    assert r"\includegraphics" in tex and r"\begin{tabular}" in tex
    assert all(ord(ch) < 128 for ch in tex), "report.tex must be plain ASCII for pdflatex"
    assert tex.count(r"\begin{table}") == tex.count(r"\end{table}")
    for line in tex.splitlines():  # math delimiters balanced on every line
        assert line.replace(r"\$", "").count("$") % 2 == 0, line


def test_jsonable_strict():
    data = {"a": float("inf"), "b": float("nan"), "c": [1.0, -float("inf")], "d": common.np.arange(3)}
    j = common.jsonable(data)
    assert j == {"a": "inf", "b": None, "c": [1.0, "-inf"], "d": [0, 1, 2]}
    json.dumps(j, allow_nan=False)
    assert common.finite(float("inf")) == common.LARGE and common.finite(float("nan"), 0.0) == 0.0


def test_tasks_on_a_dask_cluster_match_the_serial_run():
    """The study's tasks run on any executor; on a Dask LocalCluster the numbers are the serial ones."""
    distributed = pytest.importorskip("distributed")
    settings = common.Settings(points=8, refine=False, grid_steps=1, progress=False)
    tasks = [common.Task("np", "original", "k_h"), common.Task("rs_complex", "no_delay", "k_h")]
    serial = common.run_tasks(tasks, settings, parallel="serial")
    with distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True,
                                  dashboard_address=None) as cluster, distributed.Client(cluster) as client:
        on_dask = common.run_tasks(tasks, settings, executor=client.get_executor())
    assert on_dask.keys() == serial.keys()
    for key, res in serial.items():
        assert "error" not in res and "error" not in on_dask[key]
        assert on_dask[key]["pid"] != res["pid"]  # really computed elsewhere
        for field in ("upper", "lower", "omega"):
            if field in res:
                assert on_dask[key][field] == res[field], (key, field)
