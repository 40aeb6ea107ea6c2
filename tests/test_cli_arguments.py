"""The study's command lines reject bad arguments with their own message naming the argument (exit 2),
and a missing study directory is a message, not a traceback."""

from __future__ import annotations

import pytest

from experiments import compare, fixture, robust_performance


@pytest.mark.parametrize("argv, name", [
    (["--points", "-3"], "--points"), (["--points", "x"], "--points"), (["--wmin", "0"], "--wmin"),
    (["--wmin", "10", "--wmax", "1"], "--wmin"), (["--alphas", "0,-1"], "--alphas"),
    (["--workers", "0"], "--workers"), (["--t-final", "nan"], "--t-final"), (["--wcperf-points", "0"], "--wcperf-points"),
    (["--cases", "fast"], "--cases"),
])
def test_bad_study_arguments_are_named(argv, name, capsys, tmp_path):
    with pytest.raises(SystemExit) as exc:
        compare.main(argv + ["--out", str(tmp_path)])
    assert exc.value.code == 2 and f"argument {name}" in capsys.readouterr().err


def test_an_analysis_module_checks_its_arguments_too(capsys):
    with pytest.raises(SystemExit) as exc:
        robust_performance.ANALYSIS.main(["--points", "1"])
    assert exc.value.code == 2 and "argument --points" in capsys.readouterr().err


def test_report_only_on_a_missing_directory_is_a_message(tmp_path, capsys):
    missing = tmp_path / "nothing"
    assert compare.main(["--report-only", "--out", str(missing)]) == 2
    assert "no such study directory" in capsys.readouterr().out


def test_fixture_of_a_missing_directory_is_a_message(tmp_path, capsys):
    with pytest.raises(SystemExit) as exc:
        fixture.main([str(tmp_path / "nothing"), str(tmp_path / "x.tar.xz")])
    assert exc.value.code == 2 and "not a study output directory" in capsys.readouterr().err
