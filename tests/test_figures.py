"""The study's figures (experiments.figures, experiments.plots) on a small synthetic study.

The data have the shape of ``experiments.compare.load`` (``data[case][analysis][controller]``): every curve
differs per controller and case, so a drawn line can be traced back to the result it shows and its colour
and line style checked against the controller and the case.
"""

from __future__ import annotations

import math
import struct

import matplotlib.pyplot as plt
import numpy as np
import pytest
from matplotlib.colors import same_color, to_hex, to_rgb
from matplotlib.lines import Line2D

from experiments import figures, mu_analysis, performance_degradation, plots, time_response
from experiments.common import ALL_CONTROLLERS, CASE_NAMES, CONTROLLERS, MU_ANALYSES, RESYNTH
from experiments.metrics import relative_change


W = np.logspace(-2, 3, 41)
ALPHA = [0.0, 0.5, 1.0]
CASE_FACTOR = {"original": 1.0, "no_delay": 0.93, "slow_actuators": 1.08}
DC_UPPER = {"k_h": 1.26, "k_x": 0.84, "k_mu_complex": 0.82, "k_mu": 0.8}


def _level(name: str, case: str, analysis: str) -> float:
    base = 0.4 + 0.15 * CONTROLLERS.index("k_h" if name == RESYNTH else name) + 0.02 * MU_ANALYSES.index(analysis)
    if name == RESYNTH and case != "original":  # re-designed per case; on the original case it is k_h
        base *= 0.97
    return base


def _mu(name: str, case: str, analysis: str) -> dict:
    lev = _level(name, case, analysis)
    bump = 1.0 + (CASE_FACTOR[case] - 1.0) * np.exp(-np.log(W / 7.0) ** 2)  # the cases differ in the band
    up = lev * bump / np.sqrt(1.0 + (W / 3.0) ** 2)
    res = {"upper": float(up.max()), "lower": 0.97 * float(up.max()), "omega": float(W[np.argmax(up)]),
           "curve": {"omega": W.tolist(), "upper": up.tolist(), "lower": (0.97 * up).tolist()},
           "certified": {"upper": 1.01 * float(up.max()), "complete": True,
                         "bands": [[0.0, 1.0, 1.01 * float(up.max())], [1.0, math.inf, 0.5 * lev]]}}
    if analysis == "np":
        res["dc"] = float(up[0])
    else:
        dc = DC_UPPER["k_h" if name == RESYNTH else name]
        res.update(dc_upper=dc, dc_lower=0.98 * dc)
    return res


def _wcperf(name: str, case: str) -> dict:
    if name == "k_h":
        up, lo = [0.38, 270.0, "inf"], [0.38, 269.0, "inf"]  # destabilised at α = 1
    else:
        f = CASE_FACTOR[case] * (1 + 0.1 * CONTROLLERS.index(name))
        up, lo = [0.4 * f, 0.6 * f, 1.1 * f], [0.4 * f, 0.59 * f, 1.08 * f]
    return {"alpha": ALPHA, "upper": up, "lower": lo, "destabilised_from_alpha": 1.0 if name == "k_h" else None,
            "at": {}, "worst_delta": [1.0] * 9}


def _step(name: str, case: str) -> dict:
    t = np.linspace(0.0, 4.0, 81)
    tau = 0.6 + 0.1 * ALL_CONTROLLERS.index(name) + 0.05 * (CASE_FACTOR[case] - 1.0)

    def series(k):
        phi = 0.5 * (1 - np.exp(-t / (k * tau)))
        s = {"t": t.tolist(), "phi": phi.tolist(), "bank_err": (phi - 0.5 * (1 - np.exp(-t / 0.5))).tolist()}
        for sig in ("ny", "turn_err", "theta_ele_dot", "theta_rud_dot", "theta_ele_ddot", "theta_rud_ddot"):
            s[sig] = (np.exp(-t / (k * tau)) * np.sin(5 * t) / k).tolist()
        return s

    metrics = {"overshoot_pct": 1.0, "settling_time": 2.0}
    return {"delta": [1.0] * 9, "delta_source": "wcperf worst-case δ", "perturbed_stable": True,
            "nominal": {"series": series(1.0), "metrics": metrics},
            "perturbed": {"series": series(1.3), "metrics": metrics}}


@pytest.fixture(scope="module")
def data() -> dict:
    out: dict = {}
    for c in CASE_NAMES:
        per = out[c] = {a: {n: _mu(n, c, a) for n in ALL_CONTROLLERS} for a in MU_ANALYSES}
        per["wcperf"] = {n: _wcperf(n, c) for n in CONTROLLERS}
        per["step"] = {n: _step(n, c) for n in ALL_CONTROLLERS}
    return out


@pytest.fixture
def captured(monkeypatch):
    """The figures the overlay functions would save (not rendered, closed at the end)."""
    figs = []

    def keep(fig, path):
        figs.append(fig)
        return path

    monkeypatch.setattr(plots, "save", keep)
    yield figs
    for f in figs:
        plt.close(f)


def _all_axes(fig):
    """Every axes of ``fig``, the ω = 0 strips (inset axes) included."""
    out = []
    for ax in fig.axes:
        out += [ax] + list(ax.child_axes)
    return out


def _curve_lines(fig, data: dict) -> list[tuple[Line2D, list[tuple[str, str]]]]:
    """``(line, [(controller, case), ...])`` for every line of ``fig`` that draws a stored upper-bound
    curve, with every (controller, case) whose curve it is (k_h_resynth's is k_h's on the original case)."""
    known = [(np.asarray(r["curve"]["upper"]), n, c) for c, per in data.items() for a in MU_ANALYSES
             for n, r in per[a].items()]
    found = []
    for ax in _all_axes(fig):
        for ln in ax.get_lines():
            y = np.asarray(ln.get_ydata(), float)
            who = [(n, c) for up, n, c in known if y.shape == up.shape and np.array_equal(y, up)]
            if who:
                found.append((ln, who))
    return found


def _png_size(path) -> tuple[int, int]:
    head = path.read_bytes()[:24]
    assert head[:8] == b"\x89PNG\r\n\x1a\n"
    return struct.unpack(">II", head[16:24])


def test_report_figures_writes_every_key(data, tmp_path):
    files = figures.report_figures(data, tmp_path)
    assert set(files) == set(figures.REPORT_FIGURES)
    for key, name in files.items():
        w, h = _png_size(tmp_path / name)
        # designed at 7.5 in × 150 dpi (the tight bounding box trims or adds a little)
        assert 1000 <= w <= 1300 and 450 <= h <= 1300, (key, w, h)


def test_report_figures_leave_out_what_has_no_data(data, tmp_path, captured):
    only_original = {"original": {a: data["original"][a] for a in MU_ANALYSES}}
    files = figures.report_figures(only_original, tmp_path)
    assert len(captured) == 2
    # the actuator models need no study data; the case comparisons, wcperf and step responses do
    assert set(files) == {"original_mu", "actuators"}


def test_controller_colour_and_case_style_in_every_figure(data, captured, tmp_path):
    figs = [figures.report_figure(k, data) for k in ("original_mu", "delay", "slow")]
    for a in MU_ANALYSES:
        figures.plot_mu_overlay(data, a, tmp_path)
    mu_analysis.plot_case("rp", "no_delay", data["no_delay"]["rp"], tmp_path / "rp.png")
    figs += captured
    styles = {"original": "-", "no_delay": "--", "slow_actuators": "-."}
    seen = set()
    for fig in figs:
        for ln, who in _curve_lines(fig, data):
            match = [(n, c) for n, c in who if same_color(ln.get_color(), plots.COLORS[n])
                     and ln.get_linestyle() in (styles[c], "-")]  # per-case figures: all solid
            assert match, (who, ln.get_color(), ln.get_linestyle())
            seen.update(match)
    # every controller in every case was found somewhere (the check above is not vacuous)
    assert {n for n, _ in seen} == set(ALL_CONTROLLERS) and {c for _, c in seen} == set(CASE_NAMES)


def test_colours_distinct_and_resynth_in_the_k_h_family():
    cols = [to_rgb(plots.color(n)) for n in ALL_CONTROLLERS]
    assert len(set(cols)) == len(cols)
    r, g, b = to_rgb(plots.color(RESYNTH))
    assert b > r and b > g  # a blue, as k_h
    assert same_color(plots.style("k_x", "no_delay")["color"], plots.COLORS["k_x"])
    assert plots.style("k_x", "no_delay")["ls"] == "--" and "color" not in plots.CASE_STYLES["no_delay"]


def test_resynth_left_out_where_it_is_k_h(data):
    fig = figures.report_figure("original_mu", data)
    colours = {to_hex(ln.get_color()) for ln, _ in _curve_lines(fig, data)}
    assert to_hex(plots.COLORS["k_h"]) in colours
    assert to_hex(plots.COLORS[RESYNTH]) not in colours
    assert plots.drawn(ALL_CONTROLLERS, "no_delay") == list(ALL_CONTROLLERS)
    plt.close(fig)


def _strip_markers(fig) -> list[Line2D]:
    return [ln for ax in fig.axes for strip in ax.child_axes for ln in strip.get_lines() if ln.get_marker() != "None"]


def test_dc_values_drawn_on_the_strip(data):
    fig = figures.report_figure("original_mu", data)
    marks = _strip_markers(fig)
    for n, dc in DC_UPPER.items():
        filled = [m for m in marks if same_color(m.get_color(), plots.COLORS[n]) and m.get_ydata()[0] == dc
                  and m.get_markerfacecolor() != "none"]
        assert len(filled) == 3, n  # rs_complex, rs_real, rp
    lower = [m for m in marks if m.get_markerfacecolor() == "none" and m.get_ydata()[0] == 0.98 * DC_UPPER["k_h"]]
    assert len(lower) == 3
    plt.close(fig)


def test_no_dc_marker_without_a_dc_value(data):
    bare = {"original": {a: {n: {k: v for k, v in r.items() if k not in ("dc_upper", "dc_lower", "dc")}
                             for n, r in data["original"][a].items()} for a in MU_ANALYSES}}
    fig = figures.report_figure("original_mu", bare)
    assert _strip_markers(fig) == []
    plt.close(fig)


def test_dc_marks_spread_equal_values():
    fig, ax = plt.subplots()
    lines = plots.dc_marks(ax, [("r", "o", 1.0, None), ("b", "o", 1.0, 0.9), ("g", "o", math.inf, None)])
    xs = [ln.get_xdata()[0] for ln in lines]
    assert len(lines) == 3  # the infinite value is skipped; the second mark has its lower ring
    assert xs[0] != xs[1] == xs[2]
    plt.close(fig)


def test_wcperf_marks_infinite_upper_bound(data):
    fig = figures.report_figure("wcperf", data)
    left = fig.axes[0]
    tops = [ln for ln in left.get_lines() if ln.get_marker() == "^"]
    assert len(tops) == 1 and same_color(tops[0].get_color(), plots.COLORS["k_h"])
    assert tops[0].get_xdata()[0] == 1.0 and tops[0].get_markerfacecolor() != "none"  # destabilised: filled
    right = fig.axes[1]  # k_h (∞ somewhere) is left out of the three-case panel
    assert not any(same_color(ln.get_color(), plots.COLORS["k_h"]) for ln in right.get_lines())
    plt.close(fig)


def test_change_is_relative_to_the_original_case(data):
    w, rel = relative_change(data["original"]["rp"]["k_x"], data["slow_actuators"]["rp"]["k_x"])
    k = int(np.argmin(np.abs(np.log(w / 7.0))))
    assert rel[k] == pytest.approx(100 * (CASE_FACTOR["slow_actuators"] - 1), rel=0.05)
    assert abs(rel[0]) < 1e-6 and figures.dc_change(data["original"]["rp"]["k_x"], data["no_delay"]["rp"]["k_x"]) == 0


def test_actuator_model_bode_shows_the_delay_phase():
    nu = 10.0
    resp = figures.actuator_responses(np.array([nu]))
    for s in ("elevon", "rudder"):
        orig, nodel = resp["original"][s][0], resp["no_delay"][s][0]
        assert abs(orig) == pytest.approx(abs(nodel), rel=1e-12)  # the delay is all-pass
        lag = 2 * math.atan2(2 * 0.866 * 173.0 * nu, 173.0 ** 2 - nu ** 2)
        assert np.angle(nodel / orig) == pytest.approx(lag, rel=1e-9)
        assert np.angle(resp["slow_actuators"][s][0] / orig) < 0  # the slower actuator lags more


def test_limit_divergent():
    fig, ax = plt.subplots()
    assert not plots.limit_divergent(ax, [0.1, -0.2], [0.3, 0.1])
    assert plots.limit_divergent(ax, [0.1, -0.2], [0.3, np.inf])
    assert ax.get_ylim() == pytest.approx((-1.0, 1.0))
    assert plots.limit_divergent(ax, [0.1, -0.2], [0.3, 20.0])
    plt.close(fig)


def test_log_labels_plain_numbers():
    fig, ax = plt.subplots()
    ax.set_yscale("log")
    plots.log_labels(ax.yaxis)
    ax.set_ylim(0.25, 1.2)
    fmt = ax.yaxis.get_minor_formatter()
    assert ax.yaxis.get_major_formatter()(0.1, 0) == "0.1"
    assert fmt(0.5, 0) == "0.5" and fmt(0.3, 0) == ""
    ax.set_ylim(1e-3, 10)
    assert fmt(0.5, 0) == ""  # wide range: decades only
    plt.close(fig)


def test_overlays_and_per_case_figures(data, tmp_path, captured):
    """Every overlay and per-case figure is drawn at text width, the step and wcperf figures in the
    controllers' colours."""
    figures.plot_mu_overlay(data, "rp", tmp_path)
    figures.plot_wcperf_overlay(data, tmp_path)
    figures.plot_time_overlay(data, "k_mu", tmp_path)
    mu_analysis.plot_case("rs_real", "no_delay", data["no_delay"]["rs_real"], tmp_path / "rs_real.png")
    performance_degradation.plot_case("original", data["original"]["wcperf"], tmp_path / "wcperf.png")
    time_response.plot_controller("original", "k_x", data["original"]["step"]["k_x"], tmp_path / "t.png")
    assert len(captured) == 6
    for fig in captured:
        assert fig.get_size_inches()[0] == pytest.approx(7.5)
    def colours(fig):
        return {to_hex(ln.get_color()) for ax in fig.axes for ln in ax.get_lines()}

    assert to_hex(plots.COLORS["k_mu"]) in colours(captured[2])
    assert {to_hex(plots.COLORS[n]) for n in CONTROLLERS} <= colours(captured[4])
    assert to_hex(plots.COLORS["k_x"]) in colours(captured[5])
    assert figures.plot_time_overlay(data, "k_unknown", tmp_path) is None


def test_step_figure_nominal_solid_perturbed_dotted(data):
    fig = figures.report_figure("step", data)
    ax = fig.axes[0]  # φ, original case
    lines = [ln for ln in ax.get_lines() if same_color(ln.get_color(), plots.COLORS["k_mu"])]
    nominal = np.asarray(data["original"]["step"]["k_mu"]["nominal"]["series"]["phi"])
    perturbed = np.asarray(data["original"]["step"]["k_mu"]["perturbed"]["series"]["phi"])
    styles = {ln.get_linestyle() for ln in lines if np.array_equal(ln.get_ydata(), nominal)}
    assert styles == {"-"}
    assert {ln.get_linestyle() for ln in lines if np.array_equal(ln.get_ydata(), perturbed)} == {":"}
    plt.close(fig)


def test_change_panel_keeps_the_dc_change_in_view(data):
    ref = data["original"]["rp"]["k_x"]
    other = {**data["no_delay"]["rp"]["k_x"], "dc_upper": 0.5 * ref["dc_upper"]}  # −50 % at ω = 0
    fig, ax = plt.subplots()
    strip = ax.inset_axes([-0.1, 0, 0.05, 1], sharey=ax)
    figures.change_panel(ax, strip, [(ref, other, "k_x", "no_delay")])
    lo, hi = ax.get_ylim()
    assert lo < -50 < hi and hi > 0
    [mark] = [ln for ln in strip.get_lines() if ln.get_marker() == plots.CASE_MARKERS["no_delay"]]
    assert mark.get_ydata()[0] == pytest.approx(-50.0)
    plt.close(fig)
