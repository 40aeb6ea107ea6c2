"""The shuttle's 20 Hz implementation model (shuttle.implementation): one loop for analysis and simulation."""

import control
import numpy as np
import pytest

from mubounds.errors import MuInputError
from mubounds.sampled._search import worst_damping
from mubounds.simulation import sampled_data_radius
from shuttle.controllers import load_controller
from shuttle.implementation import (ALLPASS_DELAY, HOLD_DELAY, PERIOD, discretise, implemented_loop,
                                    implemented_plant)
from shuttle.interconnection import olsim


@pytest.fixture(scope="module")
def k_mu():
    return load_controller("k_mu")


def test_zoh_loop_is_the_simulated_loop(k_mu):
    """The analysis loop with the ZOH equivalent against an independent build: olsim's u → y part and the
    controller ZOH-discretised by python-control, closed by control.feedback; sampled_data_radius (what
    the synthesis constraint uses) is the same loop."""
    loop = implemented_loop(k_mu, "original", discretisation="zoh")
    P = olsim("original")
    G = control.c2d(control.ss(P.A, P.B[:, -2:], P.C[-5:], P.D[-5:, -2:]), PERIOD, method="zoh")
    ref = np.max(np.abs(control.poles(control.feedback(G, control.c2d(k_mu, PERIOD, method="zoh"), sign=+1))))
    assert loop.radius(np.zeros(9)) == pytest.approx(ref, rel=1e-9)
    assert loop.radius(np.zeros(9)) == pytest.approx(sampled_data_radius(P, k_mu, 20.0), rel=1e-12)


def test_zoh_equivalent_k_mu_has_a_nearly_undamped_corner(k_mu):
    """The finding that decides the default discretisation (decision 0017): ζ ≈ 0.0004 with the ZOH
    equivalent at an aero corner, ≈ 0.13 with Tustin."""
    _, z_zoh = worst_damping(implemented_loop(k_mu, "original", discretisation="zoh"), 1.0, 1.0)
    _, z_tus = worst_damping(implemented_loop(k_mu, "original"), 1.0, 1.0)
    assert 0 < z_zoh < 0.002 and 0.1 < z_tus < 0.2


def test_hold_only_removes_the_allpass_states():
    assert implemented_plant("original", "hold_only").nstates == olsim("original").nstates - 4
    assert ALLPASS_DELAY == pytest.approx(0.020, abs=1e-4) and HOLD_DELAY == 0.025


def test_bad_choices_are_refused(k_mu):
    with pytest.raises(MuInputError, match="method"):
        discretise(k_mu, "euler")
    with pytest.raises(MuInputError, match="reading"):
        implemented_plant("original", "lifted")
    kd = discretise(k_mu, "tustin")
    assert discretise(kd) is kd and kd.dt == PERIOD
