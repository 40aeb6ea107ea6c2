"""The study's 20 Hz section: experiments.sampled_data on one pair, and the report's verdict from it."""

import json

import numpy as np
import pytest

from experiments.document import Doc
from experiments.report import _flies
from experiments.sampled_data import study
from mubounds.sampled import mode_damping
from shuttle.controllers import load_controller
from shuttle.implementation import implemented_loop


@pytest.fixture(scope="module")
def sd(tmp_path_factory):
    out = tmp_path_factory.mktemp("sampled")
    study(out, ("original",), ("k_h",), node_budget=4, implementations=(("tustin", "guide"), ("zoh", "guide")))
    return json.loads((out / "sampled_data.json").read_text()), out


def test_pair_numbers_are_recomputed_from_their_witnesses(sd):
    data, out = sd
    (q,) = data["pairs"]
    loop = implemented_loop(load_controller("k_h"), "original")
    assert 0 <= q["alpha_lower"] <= q["alpha_upper"]
    d = np.array(q["destabilising_delta"])
    assert np.max(np.abs(d)) == pytest.approx(q["alpha_upper"], rel=1e-12) and loop.radius(d) >= 1.0
    lam = np.linalg.eigvals(loop.matrix(np.array(q["zeta_delta"])))
    assert mode_damping(lam, loop.period, 1.0).min() == pytest.approx(q["zeta_found"], abs=1e-9)
    assert (out / "sampled_data.md").read_text().count("| original | k_h |") == 1 + 2   # the pair, 2 implementations


def test_report_section_says_plainly_what_fails(sd):
    data, _ = sd
    doc = Doc("t")
    _flies(doc, data)
    md = doc.markdown()
    (q,) = data["pairs"]
    # k_h's 20 Hz loop is destabilised inside the box (α* < 1): the report names it and the α
    assert q["alpha_upper"] < 1
    assert "Destabilised inside the box" in md and f"{q['alpha_upper']:.4g}" in md
    assert "No stored controller's 20 Hz loop is certified" in md
    if q["zeta_certified"] is None:    # no damping certificate: a dash, never a number
        assert f"| {q['zeta_found']:.3f} | – |" in md
