"""D-K iteration (mubounds.synthesis.dk) on a small textbook problem, the D-scaling fits, and the stored k_mu / k_x.

The μ-synthesis problem is Skogestad & Postlethwaite's distillation column (LV configuration, "Multivariable
Feedback Control", §8.12): the ill-conditioned plant ``G = 1/(75 s + 1) [[87.8, -86.4], [108.2, -109.6]]``
with two independent complex input-uncertainty scalars weighted by ``w_I = (s + 0.2)/(0.5 s + 1)`` and the
performance weight ``w_P = (s/2 + 0.05)/(s + 0.001)`` on the sensitivity (the book's integrator moved to
-1e-3 for the Riccati solver). The H∞ design on the unscaled interconnection (D = I) has robust-performance
μ ≈ 1.18; D-K with low-order D fits brings it to ≈ 1.04 within two iterations.
"""

from __future__ import annotations

import control
import numpy as np
import pytest

from mubounds.synthesis import (DKResult, balanced_truncation, block_scalings, dk_iteration, fit_magnitude,
                                scaled_plant)
from mubounds.errors import MuInputError
from mubounds.synthesis.hinf import frequency_response, lower_lft

DIST_BLK = [[1, 1], [1, 1], [2, 2]]


def distillation_plant() -> control.StateSpace:
    """Generalised plant, inputs ``[w1, w2, r1, r2, u1, u2]``, outputs ``[z1, z2, e1, e2, y1, y2]``:
    ``z = w_I u`` (to the input-uncertainty scalars, ``u_actual = u + w``), ``e = w_P (G u_actual − r)``,
    ``y = r − G u_actual`` (the controller sees the tracking error)."""
    g = np.array([[87.8, -86.4], [108.2, -109.6]])
    tau = 75.0
    a = np.zeros((6, 6)); b = np.zeros((6, 6)); c = np.zeros((6, 6)); d = np.zeros((6, 6))
    i2 = np.eye(2)
    # plant states x_g (v = x_g):  x_g' = −x_g/τ + G (u + w)/τ
    a[0:2, 0:2] = -i2 / tau
    b[0:2, 0:2] = g / tau
    b[0:2, 4:6] = g / tau
    # w_I = 2 − 1.8/(0.5 s + 1) = 2 − 3.6/(s + 2):  ξ' = −2 ξ + u,  z = 2 u − 3.6 ξ
    a[2:4, 2:4] = -2 * i2
    b[2:4, 4:6] = i2
    c[0:2, 2:4] = -3.6 * i2
    d[0:2, 4:6] = 2 * i2
    # w_P = 0.5 + 0.0495/(s + 0.001):  ζ' = −0.001 ζ + (v − r),  e = 0.5 (v − r) + 0.0495 ζ
    a[4:6, 4:6] = -1e-3 * i2
    a[4:6, 0:2] = i2
    b[4:6, 2:4] = -i2
    c[2:4, 0:2] = 0.5 * i2
    c[2:4, 4:6] = 0.0495 * i2
    d[2:4, 2:4] = -0.5 * i2
    # y = r − v
    c[4:6, 0:2] = -i2
    d[4:6, 2:4] = i2
    return control.ss(a, b, c, d)


# ------------------------------------------------------------------ magnitude fits

def _known(s):
    return 3.0 * (s + 0.1) * (s + 20.0) / ((s + 1.0) * (s + 300.0))


def test_fit_magnitude_reproduces_a_known_minimum_phase_tf():
    omega = np.logspace(-3, 4, 80)
    mag = np.abs(_known(1j * omega))
    fit = fit_magnitude(omega, mag, 2)
    assert fit.order == 2
    # stated tolerance: 0.1 % relative magnitude error over the data (exact order: essentially exact)
    assert fit.max_rel_error < 1e-3
    np.testing.assert_allclose(np.sort(fit.zeros), [0.1, 20.0], rtol=1e-2)
    np.testing.assert_allclose(np.sort(fit.poles), [1.0, 300.0], rtol=1e-2)
    # stable and minimum phase by construction: d and 1/d have all poles in Re s < 0
    sys, inv = fit.system(), fit.inverse()
    assert np.all(np.linalg.eigvals(sys.A).real < 0)
    assert np.all(np.linalg.eigvals(inv.A).real < 0)
    tf = fit.transfer_function()
    assert np.all(np.real(tf.zeros()) < 0) and np.all(np.real(tf.poles()) < 0)
    # the state-space realisation is the fitted d(s); its inverse is 1/d(s)
    h = frequency_response(sys, omega)[:, 0, 0]
    hi = frequency_response(inv, omega)[:, 0, 0]
    np.testing.assert_allclose(np.abs(h), mag, rtol=2e-3)
    np.testing.assert_allclose(h * hi, 1.0, rtol=1e-9)
    np.testing.assert_allclose(h, fit.response(omega), rtol=1e-9)


def test_fit_magnitude_lower_order_and_weights():
    omega = np.logspace(-3, 4, 60)
    mag = np.abs(_known(1j * omega))
    errs = [fit_magnitude(omega, mag, n).weighted_rms for n in (0, 1, 2)]
    assert errs[0] > errs[1] > errs[2]          # a higher order never fits worse
    # a weight concentrated on ω < 3 rad/s: order 1 fits that region far better than it fits everything
    w = (omega < 3).astype(float) + 1e-6
    local = fit_magnitude(omega, mag, 1, weight=w)
    sel = omega < 3
    err_local = np.max(np.abs(np.log(local.magnitude(omega[sel]) / mag[sel])))
    assert err_local < 0.05
    assert np.all(local.zeros > 0) and np.all(local.poles > 0)
    const = fit_magnitude(omega, np.full(omega.size, 2.5), 0)
    assert const.order == 0 and abs(const.gain - 2.5) < 1e-12 and const.system().nstates == 0


def test_fit_magnitude_rejects_bad_data():
    om = np.logspace(-1, 1, 5)
    with pytest.raises(MuInputError):
        fit_magnitude(om, -np.ones(5), 1)
    with pytest.raises(MuInputError):
        fit_magnitude(om, np.ones(4), 1)
    with pytest.raises(MuInputError):
        fit_magnitude(om, np.ones(5), -1)


def test_scaled_plant_is_dl_p_drinv():
    P = distillation_plant()
    omega = np.logspace(-2, 2, 7)
    f1 = fit_magnitude(omega, np.abs(_known(1j * omega)), 2)
    f2 = fit_magnitude(omega, np.full(omega.size, 0.3), 0)
    Ps = scaled_plant(P, DIST_BLK, 2, 2, [f1, f2])
    H, Hs = frequency_response(P, omega), frequency_response(Ps, omega)
    d1, d2 = f1.response(omega), f2.response(omega)
    dl = np.stack([d1, d2, np.ones_like(d1), np.ones_like(d1), np.ones_like(d1), np.ones_like(d1)], axis=1)
    expect = dl[:, :, None] * H / dl[:, None, :]
    np.testing.assert_allclose(Hs, expect, rtol=1e-9, atol=1e-12)


# ------------------------------------------------------------------ D-K

@pytest.fixture(scope="module")
def dk_result() -> DKResult:
    return dk_iteration(distillation_plant(), DIST_BLK, 2, 2, np.logspace(-4, 2, 30), iterations=2,
                        fit_orders=(0, 1, 2, 3), verbose=False)


def test_dk_beats_hinf_on_the_distillation_column(dk_result):
    r = dk_result
    assert len(r.records) == 3 and len(r.controllers) == 3
    hinf = r.records[0]                     # D = I: the H∞ design on the whole interconnection
    assert hinf.fit_orders == () and 1.15 < hinf.mu_peak < 1.22
    assert r.best_iteration > 0
    assert r.mu_peak < 0.92 * hinf.mu_peak  # μ-synthesis clearly better (≈ 1.04 vs ≈ 1.18)
    assert r.mu_peak == min(rec.mu_peak for rec in r.records)
    assert r.controller is r.controllers[r.best_iteration]
    # the γ of each scaled problem bounds the complex μ of its controller (up to the 1 % margin)
    for rec in r.records:
        assert rec.mu_peak <= rec.gamma * 1.001
        assert rec.gamma <= rec.gamma_opt * 1.011
    # the controller stabilises the plant; order = plant + 2·Σ fit orders
    cl = lower_lft(distillation_plant(), r.controller)
    assert np.all(np.linalg.eigvals(cl.A).real < 0)
    best = r.records[r.best_iteration]
    assert best.order == 6 + 2 * sum(best.fit_orders)
    assert "mu_peak" in r.table().splitlines()[0]


def test_balanced_truncation_keeps_channel_names(dk_result):
    K = dk_result.controller
    Kr = balanced_truncation(K, 4)
    assert Kr.nstates <= K.nstates and Kr.ninputs == 2 and Kr.noutputs == 2
    assert list(Kr.input_labels) == list(K.input_labels)


def test_dk_iteration_input_checks():
    P = distillation_plant()
    om = np.logspace(-2, 2, 10)
    with pytest.raises(MuInputError):
        dk_iteration(P, [[1, 1], [2, 2]], 2, 2, om, verbose=False)          # wrong size
    with pytest.raises(MuInputError):
        dk_iteration(P, [[2, 0], [2, 2]], 2, 2, om, verbose=False)          # repeated scalar
    with pytest.raises(MuInputError):
        dk_iteration(P, DIST_BLK, 2, 2, om, iterations=-1, verbose=False)


def test_block_scalings_normalised_by_last_block(dk_result):
    from mubounds import mu_upper
    cl = lower_lft(distillation_plant(), dk_result.controllers[0])
    om = np.logspace(-1, 1, 3)
    ub = mu_upper(frequency_response(cl, om), DIST_BLK)
    d = block_scalings(ub, DIST_BLK)
    assert d.shape == (3, 3)
    np.testing.assert_allclose(d[:, -1], 1.0)
    assert np.all(d > 0)


# ------------------------------------------------------------------ stored shuttle controllers

@pytest.mark.parametrize("name", ["k_mu", "k_mu_complex", "k_x"])
def test_stored_mu_controllers_stabilise_the_shuttle(name):
    from shuttle import closed_loop, load_controller, olic
    from shuttle.controllers import controller_metadata

    K = load_controller(name)
    assert (K.ninputs, K.noutputs) == (5, 2)
    assert list(K.input_labels) == ["phi_cmd", "p_meas", "r_meas", "ny_meas", "phi_meas"]
    cl = closed_loop(olic("original"), K)
    assert (cl.noutputs, cl.ninputs) == (18, 15)
    assert np.max(np.linalg.eigvals(cl.A).real) < 0
    meta = controller_metadata(name)
    assert meta["order"] == K.nstates == meta["reduced_order"]
    assert meta["iterations"] and "gamma" in meta and "versions" in meta


@pytest.mark.slow
def test_stored_k_mu_is_the_mixed_design_and_beats_k_mu_complex():
    """k_mu (mixed μ-synthesis from k_mu_complex) records a complete whole-axis certified RP below 1, where
    k_mu_complex's lower bound is above 1 (1.0183 at 0.0455 rad/s); spot-check the pointwise mixed bound
    against the certificate."""
    from mubounds import mu_upper
    from shuttle import closed_loop, load_controller, olic
    from shuttle.controllers import controller_metadata
    from shuttle.designs import RP_BLK

    meta = controller_metadata("k_mu")
    assert "mixed_mu_minimax" in meta["method"] and meta["start"] == "k_mu_complex"
    assert meta["certified_complete"] and meta["certified_RP_upper"] < 1.0
    assert meta["certified_RP_lower"] <= meta["certified_RP_upper"]
    assert meta["order"] <= 30 and meta["command"].startswith("python -m shuttle.controllers --regenerate k_mu")
    cl = closed_loop(olic("original"), load_controller("k_mu"))
    # the stored claim recomputed: the whole-axis certificate of the stored controller's RP, proved again here
    from mubounds import mu_peak
    cert = mu_peak(cl, RP_BLK, lower=False)
    assert cert.complete and cert.verify() and cert.upper < 1.0
    assert cert.upper == pytest.approx(meta["certified_RP_upper"], rel=0.01)
    om = np.sort(np.r_[1e-6, np.logspace(-4, 3, 15), meta["certified_RP_omega"]])
    mu = mu_upper(frequency_response(cl, om), RP_BLK).value
    assert np.max(mu) <= meta["certified_RP_upper"] * (1 + 1e-9)
    # the gain over complex D-K is proven: k_mu_complex has a perturbation (checked Δ) beyond k_mu's bound
    from mubounds import mu_lower
    lb = mu_lower(frequency_response(closed_loop(olic("original"), load_controller("k_mu_complex")),
                                     np.array([0.0455]))[0], RP_BLK)
    assert lb.verify() and lb.value > 1.0 > meta["certified_RP_upper"]
