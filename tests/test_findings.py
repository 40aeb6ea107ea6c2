"""The report's findings layer: closed forms for the actuator phase lags, the comparisons on a stored
study (tests/data/study_results.tar.xz), and the number and table formats."""

from __future__ import annotations

import math
import re
import tarfile
from pathlib import Path

import pytest

from experiments.compare import controllers_in, load
from experiments.document import TEXT_WIDTH_CHARS, column_spec
from experiments.findings import CaseEffect, PairChange, actuator_phases, findings
from experiments.metrics import compare
from experiments.study_tables import f4, fp
from shuttle.actuators import CASES

FIXTURE = Path(__file__).parent / "data" / "study_results.tar.xz"


def _lag_closed_form(act, w):
    """Phase lag (deg) of ω_n²/(s² + 2ζω_n s + ω_n²) times the all-pass (s² − 2ζ_dω_d s + ω_d²)/(…)."""
    lag = math.atan2(2 * act.zeta * act.omega * w, act.omega ** 2 - w ** 2)
    dl = 2 * math.atan2(2 * act.delay_zeta * act.delay_omega * w, act.delay_omega ** 2 - w ** 2)
    return math.degrees(lag + (dl if act.delay else 0.0)), math.degrees(dl if act.delay else 0.0)


def test_actuator_phase_lags_match_the_closed_form():
    for p in actuator_phases():
        act = getattr(CASES[p.case], p.surface)
        lag, dlag = _lag_closed_form(act, p.omega)
        assert p.lag_deg == pytest.approx(lag, abs=1e-9) and p.delay_lag_deg == pytest.approx(dlag, abs=1e-9)
        # the delay is an all-pass: the gain is the surface's alone
        g = act.omega ** 2 / abs(act.omega ** 2 - p.omega ** 2 + 2j * act.zeta * act.omega * p.omega)
        assert p.gain_db == pytest.approx(20 * math.log10(g), abs=1e-9)


def test_common_scaling_of_zeta_and_omega_keeps_the_low_frequency_lag():
    """Lag ≈ 2ζω/ω_n for ω ≪ ω_n: scaling ζ and ω_n together leaves it, not the lag near ω_n."""
    ph = {(p.case, p.surface, p.omega): p.lag_deg for p in actuator_phases(("original", "slow_actuators"))}
    for s in ("elevon", "rudder"):
        for w in (0.1, 1.0):
            assert ph[("slow_actuators", s, w)] == pytest.approx(ph[("original", s, w)], rel=5e-3)
        assert ph[("slow_actuators", s, 10.0)] - ph[("original", s, 10.0)] > 2.0


def _pair(n, w, pct=-5.0):
    return PairChange(n, "rp", 1.0, 1.0, 0.1, 0.1, 0.0, pct, w, pct / 2, 0.0, w, pct, w)


def test_where_is_the_shortest_range_holding_half_the_frequencies():
    e = CaseEffect("x", tuple(_pair("a", w) for w in (1.0, 7.0, 7.5, 8.0, 40.0)))
    assert e.where(["a"]) == (7.0, 8.0)
    assert e.largest_band.band_pct == -5.0 and e.count("lower") == 5 and e.count("higher") == 0


@pytest.fixture(scope="module")
def stored(tmp_path_factory):
    out = tmp_path_factory.mktemp("fixture")
    with tarfile.open(FIXTURE) as tar:
        tar.extractall(out, filter="data")
    data = load(out, ("original", "no_delay", "slow_actuators"))
    names = controllers_in(data)
    return data, findings(data, compare(data, names), names)


def test_findings_of_the_stored_study(stored):
    data, F = stored
    assert set(F.cases) == {"original", "no_delay", "slow_actuators"}
    for (c, n, a), p in F.peaks.items():
        r = data[c][a][n]
        assert p.lower <= p.upper * (1 + 1e-9), (c, n, a)
        assert p.upper <= r["upper"] * (1 + 1e-12)  # branch and bound only tightens
        if r.get("certified", {}).get("complete"):  # the whole-axis bound holds at the grid peak
            assert p.axis_upper >= r["upper"] * (1 - 1e-6), (c, n, a)
        assert p.proven_below_one == (p.axis_upper < 1)
    for c, e in F.effects.items():
        lp = e.largest_peak
        assert all(abs(q.peak_pct) <= abs(lp.peak_pct) for q in e.pairs if math.isfinite(q.peak_pct))
        for q in e.pairs:  # the peak change is the relative change of the stored upper bounds
            r0, r1 = data["original"][q.analysis][q.controller], data[c][q.analysis][q.controller]
            assert q.peak_pct == pytest.approx(100 * (r1["upper"] - r0["upper"]) / r0["upper"], abs=1e-9)
    best = F.best("original", "rp")
    assert all(best.upper <= p.upper for (c, _, a), p in F.peaks.items() if c == "original" and a == "rp")


def test_number_formats():
    assert f4(1.0004622) == "1.0005" and f4(1.0017) == "1.002" and f4(0.99734) == "0.9973"
    assert f4(math.inf) == "∞" and f4(math.nan) == "–" and fp(-1.234, 1) == "−1.2%" and fp(-0.01, 1) == "0.0%"


def test_wide_tables_wrap_instead_of_overflowing():
    long = "a description of a controller design that is rather long " * 2
    spec = column_spec(["controller", "design", "states"], [["k_mu_complex", long, "22"]])
    widths = [float(x) for x in re.findall(r"p\{([0-9.]+)\\linewidth\}", spec)]
    assert spec.startswith("l") and spec.endswith("l") and len(widths) == 1
    natural = (len("k_mu_complex") + 3 + len("states") + 3) / TEXT_WIDTH_CHARS
    assert 0.3 < widths[0] <= 1 - natural
    assert column_spec(["a", "b"], [["1", "2"]]) == "ll"
