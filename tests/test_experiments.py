"""End-to-end run of the study (experiments.compare) on a coarse grid, and the JSON helpers.

The study itself is `python -m experiments.compare --out DIR` (100 points, all cases, a few minutes); here it
runs on 8 points, all three cases, a 5-point wcperf grid and 3 α values, without peak refinement, for every stored
controller (k_x/k_mu are skipped with a message if they are not designed yet).
"""

from __future__ import annotations

import hashlib
import importlib.metadata
import json
import math
import platform
import re
from pathlib import Path

import numpy as np
import pytest

import shuttle.controllers

from experiments import common
from experiments.compare import check_summary, main as compare_main

ANALYSES = ("np", "rs_complex", "rs_real", "rp")
CASES = ("original", "no_delay", "slow_actuators")


@pytest.fixture(scope="module")
def study(tmp_path_factory):
    """The study at a tiny size (~110 s on the 2-core machine): every test that uses it is marked slow."""
    out = tmp_path_factory.mktemp("study")
    rc = compare_main(["--out", str(out), "--points", "8", "--cases", ",".join(CASES), "--no-refine",
                       "--wcperf-points", "4", "--alphas", "0,0.5,1", "--t-final", "4", "--grid-steps", "1", "--quiet",
                       "--sampled-budget", "0"])
    return out, rc


@pytest.mark.slow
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


def _check_np_peak(case, name, np_entry):
    """σ̄ of the performance channel at the reported NP peak frequency, from the state-space closed loop in
    numpy (not the study's code path), equals the reported peak, and the certified whole-axis bound is above."""
    from shuttle import CL_PERF_IN, CL_PERF_OUT, closed_loop, load_controller, olic

    cl = closed_loop(olic(case), load_controller(name))
    A, B, C, D = (np.asarray(x) for x in (cl.A, cl.B, cl.C, cl.D))
    B, C, D = B[:, CL_PERF_IN], C[CL_PERF_OUT], D[CL_PERF_OUT, CL_PERF_IN]
    w = np_entry["omega"]
    H = C @ np.linalg.solve(1j * w * np.eye(A.shape[0]) - A, B) + D
    sigma = float(np.linalg.svd(H, compute_uv=False)[0])
    assert np_entry["upper"] == pytest.approx(sigma, rel=1e-9), (case, name)
    assert np_entry["certified_upper"] >= sigma * (1 - 1e-9), (case, name)


@pytest.mark.slow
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
                bnb = {"bnb_upper", "bnb_lower", "gap", "gap_before", "bnb_status", "bnb_verified"}
                assert set(v) == {"upper", "lower", "omega", "certified_upper", "certified_complete"} | (
                    bnb if a in ("rs_real", "rp") else set()), (case, n, a)
                if a in ("rs_real", "rp"):  # branch and bound never loosens the peak's bounds
                    assert v["bnb_verified"] and v["bnb_status"] in {"not needed", "converged", "budget reached"}
                    assert v["lower"] <= v["bnb_lower"] * (1 + 1e-12) <= v["bnb_upper"] * (1 + 1e-9)
                    assert v["bnb_upper"] <= v["upper"] * (1 + 1e-12) and v["gap"] <= v["gap_before"] + 1e-12
                    assert v["gap"] == pytest.approx(v["bnb_upper"] / v["bnb_lower"] - 1, abs=1e-9)
                assert all(isinstance(v[k], float) and math.isfinite(v[k]) for k in ("upper", "lower", "omega",
                                                                                     "certified_upper")), (case, n, a, v)
                assert v["lower"] <= v["upper"] * (1 + 1e-6) + 1e-12, (case, n, a, v)
                # the whole-axis bound holds at the pointwise peak too (the 8-point grid here can miss the
                # peak by far: k_h's complex RS 1.26 on the grid, 3.24 certified)
                assert v["certified_complete"], (case, n, a)
                assert v["certified_upper"] >= v["upper"] * (1 - 1e-6), (case, n, a, v)
            if n in common.available_controllers(common.CONTROLLERS):   # NP is σ̄ at its peak: recompute it here
                _check_np_peak(case, n, per["np"])
    assert check_summary(s) == []
    for case in CASES:  # wcperf: the achieved gap per α, and the branch and bound of every α > 0
        for n, wc in s["cases"][case]["wcperf"].items():
            assert len(wc["gap"]) == len(wc["alpha"]) and set(wc["at"]["1"]) >= {"upper", "lower", "gap"}
            for a, lo, up, gap in zip(wc["alpha"], wc["lower"], wc["upper"], wc["gap"]):
                if isinstance(lo, float) and isinstance(up, float):   # finite bounds ("inf" when destabilised)
                    assert lo <= up * (1 + 1e-12) and gap == pytest.approx(up / lo - 1, abs=1e-12), (case, n, a)
            assert set(wc["bnb"]) <= {f"{a:g}" for a in wc["alpha"] if a > 0}
            for b in wc["bnb"].values():
                assert b["status"] in {"CONVERGED", "ROOT", "NODE_LIMIT", "TIME_LIMIT", "UNBOUNDED"}
    # The original-case re-synthesis reproduces the stored k_h's numbers, to the precision an H∞ design near
    # the optimal γ has across environments: rounding-level perturbations of the plant move the bounds by
    # ≤ 6.1e-6 (the study's own probe, summary["reproducibility"]["rounding"]), another LAPACK build moved them
    # by 1e-6; 1e-4 leaves a 10× margin and still catches a design change (one γ step moves them by > 1e-3).
    o = s["cases"]["original"]["controllers"]
    for a in ANALYSES:
        for k in ("upper", "lower", "omega"):
            assert o[common.RESYNTH][a][k] == pytest.approx(o["k_h"][a][k], rel=1e-4, abs=1e-12), (a, k)


@pytest.mark.slow
def test_provenance_and_reproducibility_recorded(study):
    """summary.json and the report say which environment made the numbers and which digits survive another."""
    out, _ = study
    s = json.loads((out / "summary.json").read_text())
    prov = s["provenance"]
    for pkg in ("numpy", "scipy", "slycot", "control", "clarabel", "cvxpy", "matplotlib"):
        assert prov["packages"][pkg] == importlib.metadata.version(pkg), pkg
    assert prov["python"] == platform.python_version()
    data_dir = Path(shuttle.controllers.DATA_DIR)
    assert set(prov["controllers"]) == {p.stem for p in data_dir.glob("*.npz")}
    for name, c in prov["controllers"].items():
        assert c["sha256"] == hashlib.sha256((data_dir / f"{name}.npz").read_bytes()).hexdigest(), name
    rep = s["reproducibility"]
    assert set(rep["regenerated"]["analyses"]) == set(ANALYSES)
    rnd = rep["rounding"]
    assert rnd["trials"] >= 1 and set(rnd["bound_rel_diff"]) == set(ANALYSES)
    assert 0 < rnd["response_rel_diff"] < 1e-4  # a few ulps in the plant: a change, and a small one
    assert rep["max_rel"] == max(rep["regenerated"]["max_rel"], rnd["max_rel"]) < 1e-4
    assert rep["digits"] >= 3
    md = (out / "report.md").read_text()
    assert "Appendix B. Reproducibility and provenance" in md
    assert f"about {rep['digits']} significant digits" in md
    assert prov["controllers"]["k_h"]["sha256"][:16] in md and prov["packages"]["slycot"] in md


@pytest.mark.slow
def test_report_structure(study):
    out, _ = study
    md = (out / "report.md").read_text()
    for heading in ("Introduction: the robustness problem", "Effect of the actuator delay",
                    "damping and natural frequency", "Summary and comments", "References", "Appendix A"):
        assert heading in md, heading
    for ref in ("Doyle, K. Lenz and A. Packard", "Fan, A. L. Tits", "The complex structured singular value",
                "Young and J. C. Doyle", "User's Guide"):
        assert ref in md, ref
    body = md.split("## 5. References")[0]
    assert not re.search(r"\bnan\b", body, re.IGNORECASE) and "n/a" not in body  # every number computed
    assert "![Figure 1" in md
    tex = (out / "report.tex").read_text()
    assert tex.startswith(r"\documentclass") and tex.rstrip().endswith(r"\end{document}")
    assert r"\includegraphics" in tex and r"\begin{tabular}" in tex and r"\label{body-end}" in tex
    assert r"\resizebox" not in tex  # tables are never shrunk to fit
    assert all(ord(ch) < 128 for ch in tex), "report.tex must be plain ASCII for pdflatex"
    assert tex.count(r"\begin{table}") == tex.count(r"\end{table}")
    for line in tex.splitlines():  # math delimiters balanced on every line
        assert line.replace(r"\$", "").count("$") % 2 == 0, line


@pytest.mark.slow
def test_csv_tables_beside_the_summary(study):
    """peaks.csv holds every (case, controller, test) of summary.json with the same bounds."""
    import csv

    out, _ = study
    s = json.loads((out / "summary.json").read_text())
    rows = list(csv.DictReader((out / "peaks.csv").open()))
    want = {(c, n, a) for c, e in s["cases"].items() for n, per in e["controllers"].items() for a in per}
    assert {(r["case"], r["controller"], r["test"]) for r in rows} == want
    for r in rows:
        v = s["cases"][r["case"]]["controllers"][r["controller"]][r["test"]]
        up = v.get("bnb_upper", v["upper"]) if v.get("bnb_status", "not needed") != "not needed" else v["upper"]
        assert float(r["upper"]) == pytest.approx(up, rel=1e-12)
        assert float(r["lower"]) <= float(r["upper"]) * (1 + 1e-9)
    for name in ("changes.csv", "wcperf.csv", "steps.csv"):
        assert len((out / name).read_text().splitlines()) > 1, name


def test_jsonable_strict():
    data = {"a": float("inf"), "b": float("nan"), "c": [1.0, -float("inf")], "d": common.np.arange(3)}
    j = common.jsonable(data)
    assert j == {"a": "inf", "b": None, "c": [1.0, "-inf"], "d": [0, 1, 2]}
    json.dumps(j, allow_nan=False)
    assert common.finite(float("inf")) == common.LARGE and common.finite(float("nan"), 0.0) == 0.0


@pytest.mark.slow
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
        # the same code and libraries in another process of this environment; the upper bounds to the
        # structured solver's tolerance (its batched products round with the batch size, see test_sweep)
        for field in ("upper", "lower", "omega"):
            if field in res:
                assert on_dask[key][field] == pytest.approx(res[field], rel=2e-6), (key, field)
