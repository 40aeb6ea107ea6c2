"""Generic fixed-γ H∞ synthesis and the verified γ bisection (mubounds.synthesis.hinf), on small textbook plants."""

from __future__ import annotations

import control
import numpy as np
import pytest

from mubounds.errors import MuInputError
from mubounds.synthesis.hinf import (HinfSynthesisError, frequency_response, hinf_fixed_gamma, hinfsyn_bisect,
                           lower_lft, peak_gain)

EPS = 0.01


def stabilisation_plant(pole: float = 1.0, eps: float = EPS) -> control.StateSpace:
    """G = 1/(s − pole), y = G u + w, z = [u; eps·y]: ‖z/w‖ = ‖[KS; eps·S]‖∞.

    Textbook result (Glover; robust stabilisation against additive uncertainty): the smallest ‖KS‖∞ over
    stabilising K is 2·pole (K = −2·pole gives |KS(jω)| = 2·pole at every ω), so for small eps the
    optimal γ is 2·pole (+ O(eps²)).
    """
    a = np.array([[pole]])
    b = np.array([[0.0, 1.0]])                      # [w, u]
    c = np.array([[0.0], [eps], [1.0]])             # [z1 = u, z2 = eps y, y]
    d = np.array([[0.0, 1.0], [eps, 0.0], [1.0, 0.0]])
    return control.ss(a, b, c, d, inputs=["w", "u"], outputs=["z_u", "z_y", "y"])


def test_bisection_finds_textbook_optimum():
    P = stabilisation_plant()
    res = hinfsyn_bisect(P, 1, 1, 0, 5, 0.01)
    assert 2.0 <= res.gamma <= 2.0 + 0.01 + 1e-9
    assert res.gamma_lower < 2.0 <= res.gamma and res.gamma - res.gamma_lower <= 0.01
    assert res.stable and np.all(np.linalg.eigvals(lower_lft(P, res.controller).A).real < 0)
    # achieved peak: ≤ γ, and consistent with SLICOT's own L∞ norm (AB13DD) of the closed loop
    exact, _ = control.linfnorm(lower_lft(P, res.controller))
    assert res.peak <= 1.001 * res.gamma
    assert exact == pytest.approx(res.peak, rel=1e-6)
    assert res.controller.ninputs == 1 and res.controller.noutputs == 1
    assert res.controller.input_labels == ["y"] and res.controller.output_labels == ["u"]


def test_infeasible_gamma_controllers_are_rejected():
    """SB10FD happily returns a controller below the optimum (trap 1): the bisection must reject it."""
    P = stabilisation_plant()
    K = hinf_fixed_gamma(P, 1, 1, 1.0)              # γ = 1 < 2 = optimum, SB10FD does not complain ...
    poles = np.linalg.eigvals(lower_lft(P, K).A)
    assert np.max(poles.real) > 0                   # ... but the closed loop is unstable
    res = hinfsyn_bisect(P, 1, 1, 0, 5, 0.1)
    rejected = [s for s in res.log if not s.accepted]
    assert rejected and all(s.gamma < 2.0 for s in rejected)
    assert any("unstable" in s.reason for s in rejected)
    for s in res.log:
        if s.accepted:
            assert s.max_pole_real < 0 and s.peak <= 1.001 * s.gamma


def test_doubling_when_gmax_fails():
    P = stabilisation_plant(pole=3.0)               # optimum 6 > gmax = 5
    res = hinfsyn_bisect(P, 1, 1, 0, 5, 0.1)
    assert 6.0 <= res.gamma <= 6.1 + 1e-9
    assert res.log[0].gamma == 5 and not res.log[0].accepted and res.log[1].gamma == 10


def test_slycot_failure_gives_clear_error():
    # unstable mode seen by the measurement through B1 only: SB10FD's rank test (A4) fails at every γ
    a = np.diag([1.0, -1.0])
    b = np.array([[1.0, 0.0], [0.0, 1.0]])
    c = np.array([[1.0, 0.0], [0.0, 0.0], [1.0, 1.0]])
    d = np.array([[0.0, 0.0], [0.0, 1.0], [1.0, 0.0]])
    P = control.ss(a, b, c, d)
    with pytest.raises(HinfSynthesisError, match=r"SB10FD failed at gamma=1 \(info=\d+\)") as err:
        hinf_fixed_gamma(P, 1, 1, 1.0)
    assert err.value.gamma == 1.0 and err.value.info is not None
    with pytest.raises(HinfSynthesisError, match="no gamma accepted"):
        hinfsyn_bisect(P, 1, 1, 0, 5, 0.1, max_doublings=1)


def test_input_checks():
    P = stabilisation_plant()
    with pytest.raises(MuInputError, match="gamma"):
        hinf_fixed_gamma(P, 1, 1, -1.0)
    with pytest.raises(MuInputError, match="nmeas"):
        hinf_fixed_gamma(P, 0, 1, 3.0)
    singular = control.ss(P.A, P.B, P.C, np.array([[0.0, 0.0], [EPS, 0.0], [1.0, 0.0]]))
    with pytest.raises(MuInputError, match="D12"):
        hinf_fixed_gamma(singular, 1, 1, 3.0)
    with pytest.raises(MuInputError, match="gmin"):
        hinfsyn_bisect(P, 1, 1, 5, 1)


def test_lower_lft_matches_frequency_domain_formula():
    """F_l(P, K) = P11 + P12 K (I − P22 K)⁻¹ P21, with D22 ≠ 0 and D_K ≠ 0."""
    rng = np.random.default_rng(1)
    P = control.ss(-np.eye(4) + 0.5 * rng.standard_normal((4, 4)), rng.standard_normal((4, 4)),
                   rng.standard_normal((5, 4)), 0.3 * rng.standard_normal((5, 4)))   # 2 meas, 2 controls
    K = control.ss(-2 * np.eye(3) + 0.5 * rng.standard_normal((3, 3)), rng.standard_normal((3, 2)),
                   rng.standard_normal((2, 3)), 0.2 * rng.standard_normal((2, 2)))
    cl = lower_lft(P, K)
    assert (cl.noutputs, cl.ninputs, cl.nstates) == (3, 2, 7)
    for w in (0.1, 1.0, 7.0):
        p = frequency_response(P, w)[0]
        k = frequency_response(K, w)[0]
        p11, p12, p21, p22 = p[:3, :2], p[:3, 2:], p[3:, :2], p[3:, 2:]
        expected = p11 + p12 @ k @ np.linalg.solve(np.eye(2) - p22 @ k, p21)
        np.testing.assert_allclose(frequency_response(cl, w)[0], expected, rtol=1e-9, atol=1e-9)


def test_peak_gain_finds_resonance_between_grid_points():
    wn, zeta = 3.7, 0.002                        # |G| peak ≈ 1/(2ζ) = 250 at ω ≈ wn, very narrow
    G = control.ss(control.tf([wn ** 2], [1, 2 * zeta * wn, wn ** 2]))
    peak, w = peak_gain(G, np.logspace(-1, 1, 7))
    assert peak == pytest.approx(1 / (2 * zeta * np.sqrt(1 - zeta ** 2)), rel=1e-5)
    assert w == pytest.approx(wn * np.sqrt(1 - 2 * zeta ** 2), rel=1e-4)
