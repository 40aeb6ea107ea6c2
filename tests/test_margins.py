"""Stability margins at the plant input (mubounds.simulation.margins): closed forms, sampled-data loops,
the disk margin's definition, the multiloop value, and input errors."""

import math

import control
import numpy as np
import pytest

from mubounds.errors import MuInputError, MuTypeError, UnstableSystemError
from mubounds.simulation import (ChannelMargins, LoopMargins, disk_gain_phase, loop_margins,
                                 sampled_data_radius, sampled_loop_margins)

REL = 1e-4


def _static(k, dt=0):
    return control.ss(np.zeros((0, 0)), np.zeros((0, np.shape(k)[1])), np.zeros((np.shape(k)[0], 0)),
                      np.asarray(k, float), dt)


def _siso(num, den):
    return control.ss(control.tf(num, den))


THIRD = _siso([2], [1, 3, 2, 0])            # with K = −1: L = 2/(s(s+1)(s+2))
MINUS_ONE = _static([[-1.0]])


def _third_order_pm():
    """|L(jω)| = 1 ⇔ x³ + 5x² + 4x − 4 = 0 (x = ω²); PM = 90° − atan ω − atan(ω/2)."""
    x = [r.real for r in np.roots([1, 5, 4, -4]) if abs(r.imag) < 1e-12 and r.real > 0][0]
    w = math.sqrt(x)
    return w, 90.0 - math.degrees(math.atan(w) + math.atan(w / 2))


# -------------------------------------------------------------------------------------------------
# (a) continuous closed forms

def test_first_order_static_gain_infinite_gm_closed_form_pm():
    # P = 2/(s+1), u = −y: L = 2/(s+1); |L| = 1 at ω = √3, PM = 180° − atan √3 = 120°, never real negative
    r = loop_margins(_siso([2], [1, 1]), MINUS_ONE, nmeas=1, ncon=1)
    assert isinstance(r, LoopMargins) and not r.sampled and r.dt is None
    c = r.loop_at_a_time[0]
    assert isinstance(c, ChannelMargins)
    assert c.gain_margin_upper_db == math.inf and c.gain_margin_lower_db == math.inf
    assert c.phase_crossovers == ()
    assert c.phase_margin_deg == pytest.approx(120.0, rel=REL)
    assert c.phase_margin_frequency == pytest.approx(math.sqrt(3), rel=1e-10)
    # S − T = (s − 1)/(s + 3): sup |S − T| = 1 at ω = ∞ → α = 2 (disk GM ∞, disk PM 90°)
    assert c.disk_margin == pytest.approx(2.0, rel=1e-9)
    assert c.disk_gain_margin_db == math.inf and c.disk_phase_margin_deg == pytest.approx(90.0, rel=1e-9)
    assert r.closed_loop_stability == pytest.approx(-3.0)


def test_third_order_classical_margins_closed_form():
    r = loop_margins(THIRD, MINUS_ONE, nmeas=1, ncon=1)
    c = r.loop_at_a_time[0]
    assert c.gain_margin_upper_db == pytest.approx(20 * math.log10(3), rel=REL)
    assert c.gain_margin_upper_frequency == pytest.approx(math.sqrt(2), rel=1e-10)
    assert c.gain_margin_lower_db == math.inf
    wg, pm = _third_order_pm()
    assert c.phase_margin_frequency == pytest.approx(wg, rel=1e-10)
    assert c.phase_margin_deg == pytest.approx(pm, rel=REL)
    # python-control's own classical margins agree
    gm, pm_c, _, wpc, wgc, _ = control.stability_margins(control.tf([2], [1, 3, 2, 0]))
    assert 20 * math.log10(gm) == pytest.approx(c.gain_margin_upper_db, rel=1e-8)
    assert pm_c == pytest.approx(c.phase_margin_deg, rel=1e-8)


def test_sign_convention_positive_feedback_lft():
    # u = +0.5 y with P = 1/(s+1): closed loop s + 1 − 0.5 (stable), L = −0.5/(s+1) with L(0) = −0.5:
    # doubling the gain puts the pole at s = 0 → upper GM 20 log10 2 at ω = 0
    c = loop_margins(_siso([1], [1, 1]), _static([[0.5]]), nmeas=1, ncon=1).loop_at_a_time[0]
    assert c.gain_margin_upper_db == pytest.approx(20 * math.log10(2), rel=REL)
    assert c.gain_margin_upper_frequency == 0.0
    # u = +2 y: closed loop s − 1, unstable
    with pytest.raises(MuInputError, match=r"unstable.*1"):
        loop_margins(_siso([1], [1, 1]), _static([[2.0]]), nmeas=1, ncon=1)


def test_open_loop_unstable_lower_gain_margin():
    # P = 1/(s−1), u = −2y: L = 2/(s−1), L(0) = −2 → halving the gain destabilises (lower GM 6.02 dB at 0);
    # |L| = 1 at ω = √3 with ∠L = −120° → PM = 60°
    c = loop_margins(_siso([1], [1, -1]), _static([[-2.0]]), nmeas=1, ncon=1).loop_at_a_time[0]
    assert c.gain_margin_lower_db == pytest.approx(20 * math.log10(2), rel=REL)
    assert c.gain_margin_lower_frequency == 0.0
    assert c.gain_margin_upper_db == math.inf
    assert c.phase_margin_deg == pytest.approx(60.0, rel=REL)


def test_extra_plant_channels_and_dynamic_controller():
    # plant with an exogenous input/output in front of u/y; a lead controller, checked against
    # python-control's margins of L = −K P_uy
    p_uy = control.tf([2], [1, 3, 2, 0])
    P = control.ss(control.tf([[[1], [2]], [[1], [2]]], [[[1, 1], [1, 3, 2, 0]], [[1, 1], [1, 3, 2, 0]]]))
    K = -control.tf([1, 1], [0.2, 1])
    c = loop_margins(P, control.ss(K), nmeas=1, ncon=1).loop_at_a_time[0]
    gm, pm, _, wpc, wgc, _ = control.stability_margins(-K * p_uy)
    assert c.gain_margin_upper_db == pytest.approx(20 * math.log10(gm), rel=REL)
    assert c.phase_margin_deg == pytest.approx(pm, rel=REL)
    assert c.gain_margin_upper_frequency == pytest.approx(wpc, rel=1e-6)
    assert c.phase_margin_frequency == pytest.approx(wgc, rel=1e-6)


# -------------------------------------------------------------------------------------------------
# (b) discrete: closed forms and T → 0

@pytest.mark.parametrize("k", [0.5, 2.0])
def test_zoh_first_order_static_gain_closed_form(k):
    # P_d = (1 − a)/(z − a), a = e^{−T}; u = −k y: pole a − k(1 − a), at −1 for k* = (1 + a)/(1 − a)
    T = 0.1
    a = math.exp(-T)
    r = sampled_loop_margins(_siso([1], [1, 1]), _static([[-k]], T), nmeas=1, ncon=1)
    assert r.sampled and r.dt == T and r.delay_samples == 0
    assert r.closed_loop_stability == pytest.approx(abs(a - k * (1 - a)), rel=1e-12)
    c = r.loop_at_a_time[0]
    assert c.gain_margin_upper_db == pytest.approx(20 * math.log10((1 + a) / (1 - a) / k), rel=REL)
    assert c.gain_margin_upper_frequency == pytest.approx(math.pi / T, rel=1e-12)
    if k * (1 - a) > 1 - a:  # |L| crosses 1: |e^{jθ} − a| = k(1 − a), PM = 180° − ∠(e^{jθ} − a)
        th = math.acos((1 + a * a - (k * (1 - a)) ** 2) / (2 * a))
        assert c.phase_margin_frequency == pytest.approx(th / T, rel=1e-9)
        pm = 180 - math.degrees(np.angle(np.exp(1j * th) - a))
        assert c.phase_margin_deg == pytest.approx(pm, rel=REL)
    else:
        assert c.phase_margin_deg == math.inf
    assert all(w <= math.pi / T for w in r.omega)


def test_zoh_first_order_one_sample_delay_closed_form():
    # L = k(1 − a)/(z(z − a)): z² − a z + k(1 − a) has roots on |z| = 1 for k* = 1/(1 − a), at
    # cos θ = a/2
    T, k = 0.1, 2.0
    a = math.exp(-T)
    r = sampled_loop_margins(_siso([1], [1, 1]), _static([[-k]], T), nmeas=1, ncon=1, delay_samples=1)
    c = r.loop_at_a_time[0]
    assert c.gain_margin_upper_db == pytest.approx(20 * math.log10(1 / (1 - a) / k), rel=REL)
    assert c.gain_margin_upper_frequency == pytest.approx(math.acos(a / 2) / T, rel=1e-9)
    assert r.delay_samples == 1


def test_sampled_radius_matches_the_simulation_module():
    T = 0.05
    Kd = control.c2d(control.ss(-control.tf([1, 1], [0.2, 1])), T, "tustin")
    r = sampled_loop_margins(THIRD, Kd, nmeas=1, ncon=1)
    assert r.closed_loop_stability == pytest.approx(sampled_data_radius(THIRD, Kd, 1 / T), rel=1e-10)


def test_sampled_margins_approach_continuous_as_T_shrinks():
    cont = loop_margins(THIRD, MINUS_ONE, nmeas=1, ncon=1).loop_at_a_time[0]
    errs = []
    for T in (0.02, 0.002):
        c = sampled_loop_margins(THIRD, _static([[-1.0]], T), nmeas=1, ncon=1).loop_at_a_time[0]
        errs.append((abs(c.gain_margin_upper_db - cont.gain_margin_upper_db),
                     abs(c.phase_margin_deg - cont.phase_margin_deg),
                     abs(c.disk_margin - cont.disk_margin)))
        # the hold acts like a T/2 delay: PM deficit ≈ ω_gc T/2
        assert c.phase_margin_deg < cont.phase_margin_deg
        assert cont.phase_margin_deg - c.phase_margin_deg == pytest.approx(
            math.degrees(cont.phase_margin_frequency * T / 2), rel=0.05)
    for big, small in zip(*errs):
        assert small < big / 5
    assert errs[1][0] < 0.05 and errs[1][1] < 0.05 and errs[1][2] < 1e-3


# -------------------------------------------------------------------------------------------------
# (c) disk margins: python-control's definition α = 1/max|S − 1/2| = 2/‖S − T‖∞

def test_disk_margin_is_two_over_the_peak_of_S_minus_T():
    r = loop_margins(THIRD, MINUS_ONE, nmeas=1, ncon=1)
    c = r.loop_at_a_time[0]
    L = control.tf([2], [1, 3, 2, 0])
    w = np.logspace(-3, 3, 200001)
    Lw = L(1j * w)
    S = 1 / (1 + Lw)
    peak = np.max(np.abs(S - Lw * S))
    assert c.disk_margin == pytest.approx(2 / peak, rel=1e-6)
    assert c.disk_margin_frequency == pytest.approx(w[np.argmax(np.abs(S - Lw * S))], rel=1e-3)
    # python-control on the same grid: its minimum is a grid point, ours refined between grid points
    dm_grid = control.disk_margins(L, r.omega)[0]
    assert c.disk_margin <= dm_grid and c.disk_margin == pytest.approx(dm_grid, rel=1e-4)
    dgm, dpm = disk_gain_phase(c.disk_margin)
    assert (c.disk_gain_margin_db, c.disk_phase_margin_deg) == pytest.approx((dgm, dpm), rel=1e-9)
    # the disk is inside the classical margins
    assert c.disk_gain_margin_db < c.gain_margin_upper_db and c.disk_phase_margin_deg < c.phase_margin_deg
    assert r.multiloop_disk_margin == c.disk_margin == r.multiloop_disk_margin_upper


def test_disk_margin_discrete_against_direct_evaluation():
    T = 0.1
    r = sampled_loop_margins(THIRD, _static([[-1.0]], T), nmeas=1, ncon=1, delay_samples=1)
    c = r.loop_at_a_time[0]
    a, b = discretize(THIRD, T)
    w = np.linspace(1e-4, math.pi / T, 200001)
    z = np.exp(1j * w * T)
    # L(z) = z⁻¹ C (zI − Φ)⁻¹ Γ (u = −y, one sample of delay), through Φ's eigenvectors
    lam, V = np.linalg.eig(a)
    cv, vb = THIRD.C.ravel() @ V, np.linalg.solve(V, b).ravel()
    Lw = ((cv * vb)[None, :] / (z[:, None] - lam[None, :])).sum(axis=1) / z
    S = 1 / (1 + Lw)
    assert c.disk_margin == pytest.approx(2 / np.max(np.abs(2 * S - 1)), rel=1e-6)


def discretize(P, T):
    from mubounds.simulation import discretize_zoh
    phi, gam = discretize_zoh(P.A, P.B, T)
    return phi, gam


def test_disk_gain_phase_matches_python_control():
    for alpha in (0.1, 0.7, 1.5, 1.99, 3.0):
        L = _static([[1.0 / alpha - 0.5]])  # static loop: S − 1/2 = 1/(1 + L) − 1/2
        dm, dgm, dpm = control.disk_margins(L, np.array([1.0]))
        assert (dgm, dpm) == pytest.approx(disk_gain_phase(dm), rel=1e-12)
    assert disk_gain_phase(2.0)[0] == math.inf and disk_gain_phase(2.0)[1] == pytest.approx(90.0)


# -------------------------------------------------------------------------------------------------
# MIMO: loop-at-a-time by definition, multiloop ≤ loop-at-a-time, the μ fallback

SAT = control.ss([[0, 10], [-10, 0]], np.eye(2), [[1, 10], [-10, 1]], np.zeros((2, 2)))   # Doyle's satellite
W_MIMO = np.logspace(-2, 3, 800)


def test_satellite_loop_at_a_time_good_multiloop_poor():
    r = loop_margins(SAT, _static(-np.eye(2)), nmeas=2, ncon=2, omega=W_MIMO)
    for c in r.loop_at_a_time:       # each broken loop with the other closed is 1/s
        assert c.gain_margin_upper_db == math.inf and c.gain_margin_lower_db == math.inf
        assert c.phase_margin_deg == pytest.approx(90.0, rel=REL)
        assert c.disk_margin == pytest.approx(2.0, rel=1e-9)
    assert r.multiloop_disk_margin < 0.11
    assert r.multiloop_disk_margin <= r.multiloop_disk_margin_upper <= r.multiloop_disk_margin * (1 + 1e-3)
    assert r.loop_at_a_time[1].label == "u[1]"


def _stable_with_input_gain(P, K, i, k):
    G = np.eye(P.ninputs)
    G[i, i] = k
    Pk = control.ss(P.A, P.B @ G, P.C, P.D @ G)
    cl = control.feedback(Pk, K, sign=+1)  # u = K y
    return np.max(np.linalg.eigvals(cl.A).real) < 0


def test_mimo_gain_margins_by_definition():
    K = _static(-np.array([[1.0, -2.0], [0.0, 1.0]]))
    P = SAT * control.ss(control.append(control.tf([5], [1, 5]), control.tf([5], [1, 5])))  # + actuators
    r = loop_margins(P, K, nmeas=2, ncon=2, omega=W_MIMO)
    found = 0
    for c in r.loop_at_a_time:
        for db, sgn in ((c.gain_margin_upper_db, 1), (c.gain_margin_lower_db, -1)):
            if math.isinf(db):   # no destabilising gain in that direction
                assert _stable_with_input_gain(P, K, c.channel, 100.0 ** sgn)
                continue
            found += 1
            k = 10 ** (sgn * db / 20)
            assert _stable_with_input_gain(P, K, c.channel, k * (1 - sgn * 1e-6))
            assert not _stable_with_input_gain(P, K, c.channel, k * (1 + sgn * 1e-6))
        assert r.multiloop_disk_margin <= c.disk_margin * (1 + 1e-9)
    assert found >= 1


def test_multiloop_fallback_to_mubounds_mu_upper(monkeypatch):
    K = _static(-np.eye(2))
    w = np.logspace(-2, 2, 120)
    ref = loop_margins(SAT, K, nmeas=2, ncon=2, omega=w)
    import control.margins
    monkeypatch.setattr(control.margins, "ab13md", None)
    alt = loop_margins(SAT, K, nmeas=2, ncon=2, omega=w)
    assert alt.multiloop_method.startswith("mubounds.mu_upper")
    assert alt.multiloop_disk_margin == pytest.approx(ref.multiloop_disk_margin, rel=1e-5)
    assert alt.multiloop_disk_gain_margin_db == pytest.approx(ref.multiloop_disk_gain_margin_db, rel=1e-5)
    assert alt.multiloop_disk_phase_margin_deg == pytest.approx(ref.multiloop_disk_phase_margin_deg, rel=1e-5)


# -------------------------------------------------------------------------------------------------
# (d) bad input

def test_bad_input_raises_named_errors():
    P = _siso([1], [1, 1])
    Kd = _static([[-1.0]], 0.1)
    with pytest.raises(MuTypeError, match="plant"):
        loop_margins("P", MINUS_ONE, nmeas=1, ncon=1)
    with pytest.raises(MuInputError, match="nmeas"):
        loop_margins(P, MINUS_ONE, nmeas=2, ncon=1)
    with pytest.raises(MuInputError, match="controller"):
        loop_margins(P, _static(-np.eye(2)), nmeas=1, ncon=1)
    with pytest.raises(MuInputError, match="controller"):
        loop_margins(P, Kd, nmeas=1, ncon=1)
    with pytest.raises(MuInputError, match="omega"):
        loop_margins(P, MINUS_ONE, nmeas=1, ncon=1, omega=[-1.0, 1.0])
    with pytest.raises(MuInputError, match="controller_d"):
        sampled_loop_margins(P, MINUS_ONE, nmeas=1, ncon=1)
    with pytest.raises(MuInputError, match="dt"):
        sampled_loop_margins(P, Kd, nmeas=1, ncon=1, dt=0.05)
    for bad in (1.5, -1, True, "1"):
        with pytest.raises(MuInputError, match="delay_samples"):
            sampled_loop_margins(P, Kd, nmeas=1, ncon=1, delay_samples=bad)
    with pytest.raises(MuInputError, match="Nyquist"):
        sampled_loop_margins(P, Kd, nmeas=1, ncon=1, omega=np.linspace(0.1, 40, 10))
    with pytest.raises(MuInputError, match="plant"):
        sampled_loop_margins(control.c2d(P, 0.1), Kd, nmeas=1, ncon=1)
    # unstable nominal loops: margins undefined (spectral radius / largest real part in the message)
    with pytest.raises(UnstableSystemError, match="unstable.*spectral radius"):
        sampled_loop_margins(P, _static([[-30.0]], 0.1), nmeas=1, ncon=1)
    with pytest.raises(MuInputError, match="unstable.*real part"):
        loop_margins(THIRD, _static([[-4.0]]), nmeas=1, ncon=1)
