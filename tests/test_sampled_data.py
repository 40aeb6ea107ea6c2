"""Sampled-data simulation (mubounds.simulation) and the shuttle's bank-angle step responses."""

from __future__ import annotations

import dataclasses
import math

import control
import numpy as np
import pytest

import shuttle
from mubounds.errors import MuInputError
from mubounds.synthesis.hinf import frequency_response
from mubounds.simulation import (SimulationResult, discretize_zoh, simulate_continuous,
                                 simulate_sampled_data, upper_lft_constant)
from shuttle.simulation import BADPERTZ, BADPERTZMU, step_metrics, step_response


def static_gain(k, nin=1, nout=1):
    return control.ss(np.zeros((0, 0)), np.zeros((0, nin)), np.zeros((nout, 0)),
                      np.full((nout, nin), float(k)))


def tracking_plant():
    """1/(s+1) with inputs [r, u], outputs [y, e = r − y] (e fed back)."""
    return control.ss([[-1.0]], [[0.0, 1.0]], [[1.0], [-1.0]], [[0.0, 0.0], [1.0, 0.0]])


# ------------------------------------------------------------------ generic simulator

def test_slow_loop_sampled_matches_continuous():
    P = tracking_plant()
    K = control.ss(control.tf([0.5, 0.25], [1.0, 0.0]))  # PI, closed-loop bandwidth ≪ 20 Hz
    s = simulate_sampled_data(P, K, 20.0, 1.0, nmeas=1, ncon=1)
    c = simulate_continuous(P, K, 20.0, 1.0, nmeas=1, ncon=1)
    assert isinstance(s, SimulationResult) and s.sampled and not c.sampled
    assert s.t.shape == (4001,) and s.t_samples.shape == (401,)
    assert np.allclose(np.diff(s.t), 1 / 200) and np.allclose(np.diff(s.t_samples), 1 / 20)
    peak = np.abs(c.y).max()
    assert np.abs(s.y - c.y).max() < 0.02 * peak
    assert abs(s.y[0, -1] - 1.0) < 0.02 and abs(c.y[0, -1] - 1.0) < 0.02
    # command held between controller samples: piecewise constant over each block of 10 plant samples
    u = s.u[0, :4000].reshape(400, 10)
    assert np.all(u == u[:, :1])
    assert np.allclose(s.u_samples[0], s.u[0, ::10])
    with pytest.raises(dataclasses.FrozenInstanceError):
        s.t = None
    assert not s.y.flags.writeable


def test_plant_zoh_exact_for_constant_input():
    # y = x, x' = −x + w + u; the static controller u = 0.5·w reads the measurement w (D21 = 1), so the
    # plant sees the constant input 1.5 w: y(t) = 1.5 w (1 − e^{−t}) exactly, at any rate.
    P = control.ss([[-1.0]], [[1.0, 1.0]], [[1.0], [0.0]], [[0.0, 0.0], [1.0, 0.0]])
    r = simulate_sampled_data(P, static_gain(0.5), 3.0, 2.0, nmeas=1, ncon=1, plant_rate=10.0,
                              controller_rate=2.0)
    assert np.allclose(r.y[0], 3.0 * (1 - np.exp(-r.t)), rtol=0, atol=1e-13)
    # oscillatory 2-state plant, constant input, nonzero x0: x(t) = e^{At} x0 + A⁻¹(e^{At} − I) B w
    a = np.array([[0.0, 1.0], [-4.0, -0.4]])
    b = np.array([[0.0, 0.0], [1.0, 0.0]])
    P2 = control.ss(a, b, [[1.0, 0.0], [0.0, 0.0]], [[0.0, 0.0], [0.0, 0.0]])
    x0 = np.array([0.3, -0.1])
    r2 = simulate_sampled_data(P2, static_gain(0.0), 5.0, 1.0, nmeas=1, ncon=1, x0=x0)
    import scipy.linalg
    exact = [(scipy.linalg.expm(a * t) @ x0
              + np.linalg.solve(a, (scipy.linalg.expm(a * t) - np.eye(2)) @ b[:, 0]))[0] for t in r2.t]
    assert np.allclose(r2.y[0], exact, rtol=0, atol=1e-12)
    ad, bd = discretize_zoh(a, b, 0.1)
    assert np.allclose(ad, scipy.linalg.expm(a * 0.1))


def test_inputs_as_function_array_and_none():
    P = tracking_plant()
    K = control.ss(control.tf([0.5, 0.25], [1.0, 0.0]))
    t = np.arange(201) / 200
    a = simulate_sampled_data(P, K, 1.0, lambda tt: 1.0 if tt >= 0.25 else 0.0, nmeas=1, ncon=1)
    b = simulate_sampled_data(P, K, 1.0, (t >= 0.25).astype(float).reshape(1, -1), nmeas=1, ncon=1)
    assert np.array_equal(a.y, b.y) and a.y[0, -1] > 0.1
    z = simulate_sampled_data(P, K, 1.0, None, nmeas=1, ncon=1)
    assert np.all(z.y == 0)


def test_rate_and_dimension_validation():
    P = tracking_plant()
    K = static_gain(1.0)
    with pytest.raises(MuInputError, match="integer multiple"):
        simulate_sampled_data(P, K, 1.0, 1.0, nmeas=1, ncon=1, plant_rate=200.0, controller_rate=30.0)
    with pytest.raises(MuInputError, match="integer multiple"):
        simulate_sampled_data(P, K, 1.0, 1.0, nmeas=1, ncon=1, plant_rate=20.0, controller_rate=200.0)
    with pytest.raises(MuInputError, match="controller_rate"):
        simulate_sampled_data(P, K, 1.0, 1.0, nmeas=1, ncon=1, controller_rate=-20.0)
    with pytest.raises(MuInputError, match="t_final"):
        simulate_sampled_data(P, K, 0.0, 1.0, nmeas=1, ncon=1)
    with pytest.raises(MuInputError, match="nmeas = 2"):
        simulate_sampled_data(P, static_gain(1.0, nin=1), 1.0, 1.0, nmeas=2, ncon=1)
    with pytest.raises(MuInputError, match="ncon"):
        simulate_sampled_data(P, K, 1.0, 1.0, nmeas=1, ncon=3)
    with pytest.raises(MuInputError, match="shape"):
        simulate_sampled_data(P, K, 1.0, np.ones((2, 7)), nmeas=1, ncon=1)
    with pytest.raises(MuInputError, match="x0"):
        simulate_sampled_data(P, K, 1.0, 1.0, nmeas=1, ncon=1, x0=[0.0, 1.0])
    with pytest.raises(MuInputError, match="dt"):
        simulate_sampled_data(P, control.ss([[0.5]], [[1.0]], [[1.0]], [[0.0]], dt=0.1), 1.0, 1.0,
                              nmeas=1, ncon=1)


def test_upper_lft_constant(rng):
    n, p, m = 4, 5, 4
    a = rng.standard_normal((n, n)) - 3 * np.eye(n)
    P = control.ss(a, rng.standard_normal((n, m)), rng.standard_normal((p, n)),
                   0.3 * rng.standard_normal((p, m)))
    delta = np.array([0.7, -0.4])
    F = upper_lft_constant(P, delta)
    assert (F.ninputs, F.noutputs, F.nstates) == (2, 3, 4)
    w = 0.9
    G = frequency_response(P, [w])[0]
    D = np.diag(delta)
    expect = G[2:, 2:] + G[2:, :2] @ D @ np.linalg.solve(np.eye(2) - G[:2, :2] @ D, G[:2, 2:])
    assert np.allclose(frequency_response(F, [w])[0], expect, atol=1e-12)
    # ill-posed: D11 = 1, Δ = 1  ⇒  I − D11 Δ = 0
    P1 = control.ss([[-1.0]], [[1.0, 1.0]], [[1.0], [1.0]], [[1.0, 0.0], [0.0, 0.0]])
    with pytest.raises(MuInputError, match="singular"):
        upper_lft_constant(P1, [[1.0]])
    with pytest.raises(MuInputError, match="real"):
        upper_lft_constant(P1, [[1j]])


# ------------------------------------------------------------------ shuttle

@pytest.fixture(scope="module")
def k_h():
    return shuttle.load_controller("k_h")


@pytest.fixture(scope="module")
def nominal(k_h):
    return step_response(k_h, "original")


def test_shuttle_nominal_step_k_h(nominal):
    r = nominal
    assert r.sampled and r.t.shape == (2001,) and r.t_samples.shape == (201,)
    m = step_metrics(r)
    assert m.finite
    # measured: φ(10 s) ≈ 0.4947, overshoot ≈ 3.3 %, settles (2 %) at ≈ 4.7 s
    assert abs(m.phi_final - 0.5) < 0.01
    assert m.peak_phi < 0.55 and 0 < m.overshoot_pct < 10
    assert 2.0 < m.settling_time < 7.0
    # φ − φ_ideal is φ minus a stable 2nd-order model of the command: small throughout
    assert np.abs(r.bank_err).max() < 0.1
    # bounded surface motion; the commands are held between 20 Hz samples
    assert m.peak_ele_rate < 1.0 and m.peak_rud_rate < 1.0
    assert np.all(r.u_ele[:2000].reshape(200, 10) == r.u_ele[:2000:10, None])


def test_shuttle_sampled_close_to_continuous(k_h, nominal):
    c = step_response(k_h, "original", sampled=False)
    assert not c.sampled
    assert np.abs(nominal.phi - c.phi).max() < 0.02  # measured ≈ 0.011 rad (0.5 rad step)


def test_shuttle_perturbed_badpertzmu_differs(k_h, nominal):
    p = step_response(k_h, "original", BADPERTZMU)
    m = step_metrics(p)
    assert m.finite
    assert np.array_equal(p.delta, BADPERTZMU)
    # the worst-case aero perturbation degrades k_h badly (seed: "degrades significantly"):
    # measured φ(10 s) ≈ 0.115 rad against ≈ 0.495 nominal, never within the 2 % band
    assert np.abs(p.phi - nominal.phi).max() > 0.2
    assert m.phi_final < 0.3 and math.isnan(m.settling_time)
    # a 9×9 diagonal matrix is accepted as well, and gives the same response
    q = step_response(k_h, "original", np.diag(BADPERTZMU), t_final=2.0)
    assert np.allclose(q.phi, p.phi[:q.t.size])
    assert BADPERTZ.shape == (9,)
    with pytest.raises(MuInputError, match="length-9"):
        step_response(k_h, "original", np.ones(8))


def test_step_metrics_nan_safe(nominal):
    bad = nominal.phi.copy()
    bad[500:] = np.nan
    m = step_metrics(dataclasses.replace(nominal, phi=bad))
    assert not m.finite and math.isnan(m.overshoot_pct) and math.isnan(m.settling_time)
    assert math.isnan(m.phi_final) and math.isnan(m.peak_phi)
    assert math.isfinite(m.peak_ny)
    z = step_metrics(dataclasses.replace(nominal, amplitude=0.0))
    assert math.isnan(z.overshoot_pct) and math.isnan(z.settling_time)


# ------------------------------------------------------------------ sampled-data loop stability

def test_sampled_data_radius_closed_form_and_simulation():
    """x' = a x + u, y = x, u = −k y held over T: x_{j+1} = (e^{aT} − k (e^{aT} − 1)/a) x_j. The radius is that
    factor, and the simulated loop grows exactly when it exceeds 1 (a gain stable in continuous time, k > a,
    is unstable sampled once k (e^{aT} − 1)/a > 1 + e^{aT})."""
    from mubounds.simulation import sampled_data_radius
    a, T = 0.5, 0.1
    P = control.ss([[a]], [[1.0, 1.0]], [[1.0], [1.0]], [[0.0, 0.0], [0.0, 0.0]])   # w, u → z, y
    e = math.exp(a * T)
    for k in (1.0, 5.0, 25.0):
        K = control.ss([], [], [], [[-k]])
        expect = abs(e - k * (e - 1) / a)
        assert sampled_data_radius(P, K, 1 / T) == pytest.approx(expect, rel=1e-12)
        sim = simulate_sampled_data(P, K, 4.0, lambda t: np.array([1.0 if t < T else 0.0]),
                                    nmeas=1, ncon=1, plant_rate=100.0, controller_rate=1 / T)
        z = np.abs(np.asarray(sim.y)[0])
        assert (z[-1] > z[len(z) // 2] * 10) == (expect > 1.0)
    # a dynamic controller: its ZOH discretisation enters as in the simulation
    K = control.ss([[-3.0]], [[1.0]], [[-4.0]], [[-2.0]])
    rho = sampled_data_radius(P, K, 1 / T)
    assert 0.0 < rho < 1.0
    with pytest.raises(MuInputError):
        sampled_data_radius(P, K, -1.0)
    with pytest.raises(MuInputError, match="dt"):                  # a discrete controller at another rate
        sampled_data_radius(P, control.ss([[0.5]], [[1.0]], [[-4.0]], [[-2.0]], 0.2), 1 / T)


def test_shuttle_sampled_loop_radius():
    """k_mu_complex's 20 Hz loop is stable nominal and at the 2⁹ aero corners; k_h's is not at every corner
    (it is not robustly stable against real aero perturbations even in continuous time: RS real μ 1.26)."""
    from shuttle.simulation import sampled_loop_radius
    assert sampled_loop_radius("k_mu_complex") < 1.0
    assert sampled_loop_radius("k_h", vertices=False) < 1.0 < sampled_loop_radius("k_h")


def test_sampled_data_eigen_gradients_match_finite_differences():
    """∂|λ|/∂Θ of the sampled loop's eigenvalues (Fréchet derivative of the controller's ZOH exponential for
    A_K, B_K; closed forms for C_K, D_K) against central differences along a random direction."""
    from mubounds.simulation import sampled_data_eigen_gradients, sampled_data_radius
    P = control.ss([[0.5, 1.0], [0.0, -2.0]], [[1.0, 0.0], [0.0, 1.0]], [[1.0, 0.0], [1.0, 0.3]],
                   [[0.0, 0.0], [0.0, 0.0]])
    A, B, C, D = np.array([[-3.0, 1.0], [-2.0, -1.0]]), np.array([[1.0], [0.5]]), np.array([[-4.0, 1.0]]), \
        np.array([[-2.0]])
    rate = 8.0
    mods, grads = sampled_data_eigen_gradients(P, control.ss(A, B, C, D), rate, 0.0)
    assert np.max(mods) == pytest.approx(sampled_data_radius(P, control.ss(A, B, C, D), rate), rel=1e-12)
    Th = np.block([[A, B], [C, D]])
    dT = np.random.default_rng(2).standard_normal(Th.shape)
    eps = 1e-6
    k = int(np.argmax(mods))

    def top(T2):
        return sampled_data_radius(P, control.ss(T2[:2, :2], T2[:2, 2:], T2[2:, :2], T2[2:, 2:]), rate)

    num = (top(Th + eps * dT) - top(Th - eps * dT)) / (2 * eps)
    assert np.sum(grads[k] * dT) == pytest.approx(num, rel=1e-5, abs=1e-9)
    with pytest.raises(MuInputError, match="D22"):
        sampled_data_eigen_gradients(control.ss([[-1.0]], [[1.0]], [[1.0]], [[1.0]]), control.ss(A, B, C, D),
                                     rate, 0.5)
