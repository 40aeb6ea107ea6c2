"""The shuttle model, its three actuator cases, the interconnections and the stored k_h controller.

Reference numbers: shared/reference/shuttle-model-data.md. Every transfer function below is written out
by hand and evaluated at s = jω in numpy, independently of the package's realisations.
"""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

import shuttle
from mubounds.synthesis.hinf import frequency_response, peak_gain
from shuttle import (CASES, ActuatorCase, acnom, closed_loop, get_case, load_controller, olic, olsim,
                     select)
from shuttle import weights as wts
from shuttle.actuators import delay_model, surface_model
from shuttle.controllers import (ControllerNotFoundError, controller_metadata, design_k_h,
                                 save_controller)

OMEGA = np.array([1e-3, 0.03, 0.5, 2.0, 14.0, 80.0, 173.0, 1e3])
CASE_NAMES = ("original", "no_delay", "slow_actuators")


def resp(sys, w):
    return frequency_response(sys, w)


# ------------------------------------------------------------------ aircraft

def test_acnom_dimensions_names_and_poles():
    ac = acnom()
    assert (ac.nstates, ac.ninputs, ac.noutputs) == (4, 6, 7)
    assert ac.input_labels == ["pert1i", "pert2i", "pert3i", "theta_ele", "theta_rud", "gust"]
    assert ac.output_labels == ["pert1o", "pert2o", "pert3o", "p", "r", "ny", "phi"]
    poles = np.linalg.eigvals(ac.A)
    # reference: -0.0944 ± 0.942j, -0.393, -0.0218: equal to the printed digits (half a unit in the last
    # printed place); LAPACK's eigenvalues of this well-conditioned 4×4 are exact far below that
    dutch = poles[np.argmax(poles.imag)]
    assert dutch.real == pytest.approx(-0.0944, abs=5e-5) and dutch.imag == pytest.approx(0.942, abs=5e-4)
    real = np.sort(poles[np.abs(poles.imag) < 1e-9].real)
    assert real[0] == pytest.approx(-0.393, abs=5e-4) and real[1] == pytest.approx(-0.0218, abs=5e-5)


def test_aero_uncertainty_factors():
    assert shuttle.W_L.shape == (3, 9) and shuttle.W_R.shape == (9, 3)
    r = np.array([[2.194, -1.327, -0.3656], [-1.517, 1.347, 0.8667], [-0.718, 0.5185, 0.2347]])
    delta = np.linspace(-1, 1, 9)
    # δ_k, k = 3j + i (0-based), multiplies coefficient (i: force/moment, j: β/θ_ele/θ_rud)
    expected = r * delta.reshape(3, 3).T
    np.testing.assert_allclose(shuttle.W_L @ np.diag(delta) @ shuttle.W_R, expected, rtol=1e-15)


# ------------------------------------------------------------------ weights

def _first_order(k, a, b):
    """k (a s + 1)/(b s + 1)."""
    return lambda s: k * (a * s + 1) / (b * s + 1)


HAND_WRITTEN = {
    "w_gust": _first_order(30, 0.5, 1.0),
    "w_noise_p": _first_order(0.0003, 100, 2),
    "w_noise_r": _first_order(0.0003, 100, 2),
    "w_noise_ny": _first_order(0.25, 20, 0.1),
    "w_noise_phi": _first_order(0.0007, 100, 0.5),
    "w_phi_cmd": _first_order(0.5, 0.5, 2),
    "ideal_model": lambda s: 1.44 / (s ** 2 + 1.68 * s + 1.44),
    "w_perf_ny": _first_order(0.8, 1, 10),
    "w_perf_turn": _first_order(500, 1, 100),
    "w_perf_bank": _first_order(250, 1, 100),
}


@pytest.mark.parametrize("name", sorted(HAND_WRITTEN))
def test_weight_frequency_response(name):
    sys = getattr(wts, name)()
    assert sys.ninputs == sys.noutputs == 1
    got = resp(sys, OMEGA)[:, 0, 0]
    np.testing.assert_allclose(got, HAND_WRITTEN[name](1j * OMEGA), rtol=1e-10)


def test_noise_block_and_actuator_weight():
    got = resp(wts.w_noise(), OMEGA)
    for i, k in enumerate(("p", "r", "ny", "phi")):
        np.testing.assert_allclose(got[:, i, i], HAND_WRITTEN[f"w_noise_{k}"](1j * OMEGA), rtol=1e-10)
    assert np.count_nonzero(got[0] - np.diag(np.diag(got[0]))) == 0
    np.testing.assert_array_equal(wts.W_ACT, np.diag([4, 1, 0.005, 2, 0.2, 0.009]))
    assert wts.TURN_COORDINATION == 0.037


# ------------------------------------------------------------------ actuators

def _delay_tf(s, w=173.0, z=0.866):
    return (s ** 2 - 2 * z * w * s + w ** 2) / (s ** 2 + 2 * z * w * s + w ** 2)


def _surface_tf(s, w, z):
    return w ** 2 / (s ** 2 + 2 * z * w * s + w ** 2)


def test_delay_is_all_pass_and_surface_has_unit_dc_gain():
    d = resp(delay_model(), OMEGA)[:, 0, 0]
    np.testing.assert_allclose(np.abs(d), 1.0, rtol=1e-12)
    np.testing.assert_allclose(d, _delay_tf(1j * OMEGA), rtol=1e-10)
    for w, z in ((14.0, 0.72), (21.0, 0.75)):
        dc = resp(surface_model(w, z), [0.0])[0, :, 0]
        np.testing.assert_allclose(dc, [1.0, 0.0, 0.0], atol=1e-12)


@pytest.mark.parametrize("name", CASE_NAMES)
def test_actuator_models_against_formulas(name):
    case = get_case(name)
    for act in (case.elevon, case.rudder):
        m = act.model()
        assert (m.ninputs, m.noutputs, m.nstates) == (1, 3, 4 if act.delay else 2)
        s = 1j * OMEGA
        theta = _surface_tf(s, act.omega, act.zeta) * (_delay_tf(s) if act.delay else 1.0)
        got = resp(m, OMEGA)[:, :, 0]
        # θ̈ = ω²(v − θ) − 2ζωθ̇ cancels to 1e-6 at 1e-3 rad/s: absolute tolerance on the ω² scale
        tol = dict(rtol=1e-9, atol=1e-14 * act.omega ** 2)
        np.testing.assert_allclose(got[:, 0], theta, **tol)
        np.testing.assert_allclose(got[:, 1], s * theta, **tol)
        np.testing.assert_allclose(got[:, 2], s ** 2 * theta, **tol)


def test_case_definitions():
    assert list(CASES) == list(CASE_NAMES)
    o, nd, slow = (CASES[n] for n in CASE_NAMES)
    assert (o.elevon.omega, o.elevon.zeta, o.rudder.omega, o.rudder.zeta) == (14, 0.72, 21, 0.75)
    assert o.elevon.delay and o.rudder.delay and not nd.elevon.delay and not nd.rudder.delay
    assert (nd.elevon.omega, nd.rudder.zeta) == (14, 0.75)
    assert slow.elevon.delay and slow.rudder.delay
    assert slow.elevon.omega == pytest.approx(12.6) and slow.elevon.zeta == pytest.approx(0.648)
    assert slow.rudder.omega == pytest.approx(18.9) and slow.rudder.zeta == pytest.approx(0.675)
    # one-liners for other cases
    assert ActuatorCase.scaled(0.8).rudder.omega == pytest.approx(16.8)
    one = ActuatorCase.original().with_delay(rudder=False)
    assert one.elevon.delay and not one.rudder.delay and olic(one).nstates == 21
    custom = dataclasses.replace(o, elevon=dataclasses.replace(o.elevon, omega=15.0))
    assert olic(custom).nstates == 23
    assert get_case("No-Delay") is nd and get_case(slow) is slow
    with pytest.raises(ValueError, match="unknown actuator case 'fast'.*original, no_delay, slow_actuators"):
        get_case("fast")
    with pytest.raises(ValueError, match="omega"):
        shuttle.Actuator(-1.0, 0.7)


def test_slow_actuator_poles():
    def has_roots(eigs, w, z, count):
        roots = np.roots([1, 2 * z * w, w * w])
        for r in roots:
            assert np.sum(np.abs(eigs - r) < 1e-8 * abs(r)) == count, (r, eigs)

    slow = np.linalg.eigvals(olic("slow_actuators").A)
    orig = np.linalg.eigvals(olic("original").A)
    has_roots(slow, 0.9 * 14, 0.9 * 0.72, 1)
    has_roots(slow, 0.9 * 21, 0.9 * 0.75, 1)
    has_roots(slow, 173.0, 0.866, 2)           # both delays, unchanged
    has_roots(orig, 14, 0.72, 1)
    has_roots(orig, 173.0, 0.866, 2)
    has_roots(slow, 14, 0.72, 0)


# ------------------------------------------------------------------ interconnections

@pytest.mark.parametrize("name", CASE_NAMES)
def test_interconnection_dimensions_and_names(name):
    P, S = olic(name), olsim(name)
    delay = name != "no_delay"
    assert (P.nstates, P.ninputs, P.noutputs) == (23 if delay else 19, 17, 23)
    assert (S.nstates, S.ninputs, S.noutputs) == (14 if delay else 10, 13, 24)
    assert P.input_labels == [f"pert_in{k}" for k in range(1, 10)] + [
        "eta_p", "eta_r", "eta_ny", "eta_phi", "eta_gust", "eta_phi_cmd", "u_ele", "u_rud"]
    assert P.output_labels == [f"pert_out{k}" for k in range(1, 10)] + [
        "e_ny", "e_turn", "e_bank", "e_ele", "e_ele_dot", "e_ele_ddot", "e_rud", "e_rud_dot",
        "e_rud_ddot", "phi_cmd", "p_meas", "r_meas", "ny_meas", "phi_meas"]
    assert S.input_labels == [f"pert_in{k}" for k in range(1, 10)] + ["gust", "phi_cmd_in", "u_ele", "u_rud"]
    assert S.output_labels == [f"pert_out{k}" for k in range(1, 10)] + [
        "phi", "ny", "turn_err", "bank_err", "theta_ele", "theta_ele_dot", "theta_ele_ddot",
        "theta_rud", "theta_rud_dot", "theta_rud_ddot", "phi_cmd", "p_meas", "r_meas", "ny_meas",
        "phi_meas"]


def test_olic_entries_by_hand():
    """A few channels of olic written out from the block diagram, at several frequencies."""
    P = olic("original")
    s = 1j * OMEGA
    G = resp(P, OMEGA)
    ac = resp(acnom(), OMEGA)            # rows: pert1o..3o p r ny phi; cols: pert1i..3i θe θr gust
    ele = _surface_tf(s, 14, 0.72) * _delay_tf(s)
    rud = _surface_tf(s, 21, 0.75) * _delay_tf(s)
    wg = HAND_WRITTEN["w_gust"](s)
    # measured p (output 20) from the rudder command (input 17): AC(p, θ_rud)·rudder actuator
    np.testing.assert_allclose(G[:, 19, 16], ac[:, 3, 4] * rud, rtol=1e-8)
    # turn-coordination error (11) from the gust (14)
    turn = HAND_WRITTEN["w_perf_turn"](s) * (ac[:, 4, 5] - 0.037 * ac[:, 6, 5]) * wg
    np.testing.assert_allclose(G[:, 10, 13], turn, rtol=1e-8)
    # bank tracking error (12) from the bank-angle command (15): −W_bank·ideal·W_cmd (open loop)
    bank = -HAND_WRITTEN["w_perf_bank"](s) * HAND_WRITTEN["ideal_model"](s) * HAND_WRITTEN["w_phi_cmd"](s)
    np.testing.assert_allclose(G[:, 11, 14], bank, rtol=1e-8)
    # measured n_y (22) from its noise (12), and elevon acceleration error (15) from the elevon command (16)
    np.testing.assert_allclose(G[:, 21, 11], HAND_WRITTEN["w_noise_ny"](s), rtol=1e-8)
    np.testing.assert_allclose(G[:, 14, 15], 0.005 * s ** 2 * ele, rtol=1e-8, atol=1e-14)
    # perturbation channels: outputs 4–6 see θ_ele, the aircraft's pert inputs are W_L · inputs 1–9
    np.testing.assert_allclose(G[:, 3:6, 15], np.repeat(ele[:, None], 3, axis=1), rtol=1e-8)
    np.testing.assert_allclose(G[:, 19, :9], ac[:, 3, :3] @ shuttle.W_L, rtol=1e-8, atol=1e-14)
    # phi_cmd measurement (19) is the weighted command, nothing else
    np.testing.assert_allclose(G[:, 18, 14], HAND_WRITTEN["w_phi_cmd"](s), rtol=1e-10)
    assert np.all(G[:, 18, :14] == 0) and np.all(G[:, 18, 15:] == 0)


def test_no_delay_equals_original_with_delay_replaced_by_one():
    # the delay sits at the actuator inputs, which only the commands (inputs 16, 17) drive: so
    # olic_original = olic_no_delay with its two command columns multiplied by W_delay(jω)
    d = _delay_tf(1j * OMEGA)
    Go, Gn = resp(olic("original"), OMEGA), resp(olic("no_delay"), OMEGA)
    np.testing.assert_allclose(Go[:, :, :15], Gn[:, :, :15], rtol=1e-9, atol=1e-12)
    np.testing.assert_allclose(Go[:, :, 15:], Gn[:, :, 15:] * d[:, None, None], rtol=1e-8, atol=1e-12)
    So, Sn = resp(olsim("original"), OMEGA), resp(olsim("no_delay"), OMEGA)
    np.testing.assert_allclose(So[:, :, 11:], Sn[:, :, 11:] * d[:, None, None], rtol=1e-8, atol=1e-12)
    assert np.max(np.abs(Go - Gn)) > 0.01     # and the delay does change the interconnection


def test_olsim_entries_by_hand():
    S = resp(olsim("original"), OMEGA)
    s = 1j * OMEGA
    ac = resp(acnom(), OMEGA)
    # φ − φ_ideal from the φ command (open loop: only −ideal), r − 0.037φ from the gust
    np.testing.assert_allclose(S[:, 12, 10], -HAND_WRITTEN["ideal_model"](s), rtol=1e-10)
    np.testing.assert_allclose(S[:, 11, 9], ac[:, 4, 5] - 0.037 * ac[:, 6, 5], rtol=1e-8)
    np.testing.assert_allclose(S[:, 19, 10], 1.0)
    np.testing.assert_allclose(S[:, 16, 12], _surface_tf(s, 21, 0.75) * _delay_tf(s), rtol=1e-8)


# ------------------------------------------------------------------ controllers and closed loops

@pytest.fixture(scope="module")
def k_h():
    return load_controller("k_h")


def test_stored_k_h(k_h):
    meta = controller_metadata("k_h")
    assert (k_h.ninputs, k_h.noutputs, k_h.nstates) == (5, 2, 23)
    assert k_h.input_labels == ["phi_cmd", "p_meas", "r_meas", "ny_meas", "phi_meas"]
    assert k_h.output_labels == ["u_ele", "u_rud"]
    assert meta["case"]["name"] == "original"
    assert {"numpy", "scipy", "control", "slycot"} <= set(meta["versions"])
    assert meta["gamma"] - meta["gamma_lower"] <= 0.1 + 1e-12
    gamma = meta["gamma"]
    assert 0 < gamma <= 5
    cl = closed_loop(olic("original"), k_h)
    assert (cl.noutputs, cl.ninputs, cl.nstates) == (18, 15, 46)
    assert np.all(np.linalg.eigvals(cl.A).real < 0)
    peak, _ = peak_gain(select(cl, shuttle.CL_PERF_OUT, shuttle.CL_PERF_IN))
    assert peak <= 1.001 * gamma and peak < 1.0      # nominal performance met (seed: k_h best, < 1)


@pytest.mark.parametrize("name", CASE_NAMES)
def test_stored_k_h_on_every_case(k_h, name):
    for P, shape in ((olic(name), (18, 15)), (olsim(name), (19, 11))):
        cl = closed_loop(P, k_h)
        assert (cl.noutputs, cl.ninputs) == shape
        assert cl.output_labels == P.output_labels[:shape[0]]
        assert np.all(np.linalg.eigvals(cl.A).real < 0)


@pytest.mark.parametrize("name", CASE_NAMES)
def test_design_k_h_per_case(name):
    res = design_k_h(name)
    P = olic(name)
    assert res.controller.nstates == P.nstates
    assert 0 < res.gamma <= 5 and res.gamma - res.gamma_lower <= 0.1 + 1e-12
    cl = closed_loop(P, res.controller)
    assert np.all(np.linalg.eigvals(cl.A).real < 0)
    peak, _ = peak_gain(select(cl, shuttle.CL_PERF_OUT, shuttle.CL_PERF_IN))
    assert peak == pytest.approx(res.peak, rel=1e-9) and peak <= 1.001 * res.gamma


def test_save_load_roundtrip_and_missing_controller(tmp_path, k_h):
    path = save_controller("k_test", k_h, {"gamma": 0.5, "note": "roundtrip"}, directory=tmp_path)
    assert path.name == "k_test.npz"
    back = load_controller("k_test", directory=tmp_path)
    for m in "ABCD":
        np.testing.assert_array_equal(getattr(back, m), getattr(k_h, m))
    assert back.input_labels == k_h.input_labels
    meta = controller_metadata("k_test", directory=tmp_path)
    assert meta["note"] == "roundtrip" and meta["order"] == 23 and "saved" in meta
    # a missing file names the controller and how to make it
    with pytest.raises(ControllerNotFoundError, match="'k_mu' not found.*(regenerate k_mu|D-K)"):
        load_controller("k_mu", directory=tmp_path)
    with pytest.raises(FileNotFoundError):        # also an ordinary FileNotFoundError
        load_controller("k_x", directory=tmp_path)
    with pytest.raises(ValueError, match="identifier"):
        load_controller("../etc/passwd")


def test_python_m_shuttle_prints_the_provenance(capsys):
    """`python -m shuttle` states the versions, the git revision and the controller file hashes."""
    import hashlib
    import importlib.metadata

    from shuttle.__main__ import main
    from shuttle.controllers import DATA_DIR

    assert main() == 0
    text = capsys.readouterr().out
    for pkg in ("numpy", "scipy", "slycot", "control", "clarabel", "cvxpy", "matplotlib"):
        assert f"{pkg} {importlib.metadata.version(pkg)}" in text, pkg
    for path in DATA_DIR.glob("*.npz"):
        assert hashlib.sha256(path.read_bytes()).hexdigest() in text, path.name
    assert "git revision" in text


#: SHA-256 of shuttle/data/k_mu_complex.npz: byte for byte the complex D-K controller stored as k_mu until the
#: mixed design replaced it (certified RP 1.0569 / lower 1.0183 on the original case).
K_MU_COMPLEX_SHA256 = "c237fe06e8683578790422a2c54efdf922d5b8abbc40a6cf198405caaedb296b"


def test_k_mu_complex_is_the_previous_k_mu():
    import hashlib

    from shuttle.controllers import DATA_DIR
    assert hashlib.sha256((DATA_DIR / "k_mu_complex.npz").read_bytes()).hexdigest() == K_MU_COMPLEX_SHA256
    assert load_controller("k_mu_complex").nstates == 22
