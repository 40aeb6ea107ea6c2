"""Discrete-time systems (dt = T > 0): μ of M(e^{jωT}) for ω ∈ [0, π/T], through the bilinear map.

Everything here is checked against an independent evaluation: numpy's C(zI − A)⁻¹B + D at z = e^{jωT}, and
continuous systems turned discrete by the inverse bilinear map written below (not the package's)."""

from __future__ import annotations

import dataclasses

import control
import numpy as np
import pytest

from mubounds import MuInputError, UnstableSystemError, check_stable, frequency_response, mu_lower, mu_peak, \
    mu_sweep, mu_upper
from mubounds.frequency import bilinear_to_continuous, nu_to_omega, omega_to_nu
from mubounds.wcperf import worst_case_performance
from mubounds.wcperf._perturbed import StateSpace

T = 0.1
NYQ = np.pi / T
MIXED = [[-1, 0], [1, 1], [2, 2]]          # a real scalar, a complex scalar, a 2×2 full block: 4×4


def direct(A, B, C, D, omega, dt):
    """``C (zI − A)⁻¹ B + D`` at ``z = e^{jωT}``, one point at a time (no shared code with the package)."""
    out = []
    for w in np.atleast_1d(omega):
        z = np.exp(1j * w * dt)
        out.append(C @ np.linalg.solve(z * np.eye(A.shape[0]) - A, B) + D)
    return np.array(out)


def direct_of(sys, omega):
    return direct(*(np.asarray(x, float) for x in (sys.A, sys.B, sys.C, sys.D)), omega, float(sys.dt))


def to_discrete(Ac, Bc, Cc, Dc, dt):
    r"""The inverse bilinear map ``s = (z − 1)/(z + 1)``: with ``G = (I − A_c)⁻¹``, ``A = G(I + A_c)``,
    ``B = √2 G B_c``, ``C = √2 C_c G``, ``D = D_c + C_c G B_c`` (so ``M_d(e^{jθ}) = M_c(j tan(θ/2))``)."""
    n = Ac.shape[0]
    G = np.linalg.inv(np.eye(n) - Ac)
    return control.ss(G @ (np.eye(n) + Ac), np.sqrt(2) * G @ Bc, np.sqrt(2) * Cc @ G, Dc + Cc @ G @ Bc, dt)


def random_continuous(seed, n=5, p=4, m=4, decay=0.3):
    """A random stable continuous system (numpy Generator, seeded), slowest pole at Re = −decay."""
    rng = np.random.default_rng(seed)
    A = rng.standard_normal((n, n))
    A -= (np.max(np.linalg.eigvals(A).real) + decay) * np.eye(n)
    return A, rng.standard_normal((n, m)), rng.standard_normal((p, n)), 0.3 * rng.standard_normal((p, m))


def random_discrete(seed, n=5, p=4, m=4, radius=0.95, dt=T):
    """A random Schur-stable discrete system with spectral radius ``radius``."""
    rng = np.random.default_rng(seed)
    A = rng.standard_normal((n, n))
    A *= radius / np.max(np.abs(np.linalg.eigvals(A)))
    return control.ss(A, rng.standard_normal((n, m)), rng.standard_normal((p, n)),
                      0.3 * rng.standard_normal((p, m)), dt)


# (0) the map itself ------------------------------------------------------------------------------------------

def test_bilinear_map_and_frequency_response_agree_with_direct_evaluation():
    Ac, Bc, Cc, Dc = random_continuous(0)
    sd = to_discrete(Ac, Bc, Cc, Dc, T)
    w = np.r_[0.0, np.linspace(0.3, 0.99 * NYQ, 9), NYQ]
    Md = direct_of(sd, w)
    # the package evaluates the discrete system at z = e^{jωT} directly
    np.testing.assert_allclose(frequency_response(sd, w), Md, rtol=1e-10, atol=1e-12)
    # the forward map is the inverse of the test's inverse map, and M_c(jν) = M_d(e^{jωT}) with ν = tan(ωT/2)
    sc = bilinear_to_continuous(sd)
    assert sc.dt == 0
    np.testing.assert_allclose(sc.A, Ac, atol=1e-10)
    np.testing.assert_allclose(sc.D, Dc, atol=1e-10)
    nu = omega_to_nu(w, T)
    assert nu[0] == 0.0 and nu[-1] == np.inf and np.all(np.diff(nu) > 0)
    np.testing.assert_allclose(nu[1:-1], np.tan(w[1:-1] * T / 2), rtol=1e-14)
    np.testing.assert_allclose(nu_to_omega(nu, T), w, rtol=1e-14)
    assert nu_to_omega(np.inf, T) == NYQ
    np.testing.assert_allclose(frequency_response(sc, nu[:-1]), Md[:-1], rtol=1e-10, atol=1e-12)
    np.testing.assert_allclose(sc.D, Md[-1], rtol=1e-10, atol=1e-12)     # ν = ∞ is z = −1


# (1) closed form: one full complex block is σ̄ -------------------------------------------------------------

@pytest.mark.parametrize("shape", [(1, 1), (3, 2)])
def test_one_full_block_is_the_largest_singular_value(shape):
    p, m = shape
    sd = random_discrete(3, n=4, p=p, m=m, radius=0.9)
    w = np.r_[0.0, np.geomspace(0.05, 0.999 * NYQ, 14), NYQ]
    sig = np.linalg.svd(direct_of(sd, w), compute_uv=False)[:, 0]
    sw = mu_sweep(sd, [[m, p]], w, executor="serial", refine=False)
    np.testing.assert_allclose(sw.upper, sig, rtol=1e-6)
    np.testing.assert_allclose(sw.lower, sig, rtol=1e-6)
    assert sw.dt == T and sw.verify()


# (2) bilinear agreement with the continuous system --------------------------------------------------------

@pytest.mark.parametrize("seed", [1, 2])
def test_mu_peak_of_the_discrete_system_is_that_of_its_continuous_counterpart(seed):
    Ac, Bc, Cc, Dc = random_continuous(seed)
    sc, sd = control.ss(Ac, Bc, Cc, Dc), to_discrete(Ac, Bc, Cc, Dc, T)
    rc, rd = mu_peak(sc, MIXED), mu_peak(sd, MIXED)
    assert rc.complete and rd.complete and rd.verify()
    assert rd.omega_range == (0.0, NYQ) and rd.dt == T and rc.dt == 0.0
    np.testing.assert_allclose(rd.upper, rc.upper, rtol=1e-3)
    np.testing.assert_allclose(rd.lower, rc.lower, rtol=1e-3)
    # the peaks sit at corresponding frequencies, ν = tan(ωT/2)
    for wd, wc in ((rd.peak_omega, rc.peak_omega), (rd.omega, rc.omega)):
        assert 0.0 <= wd <= NYQ
        np.testing.assert_allclose(omega_to_nu(wd, T), wc, rtol=1e-3, atol=1e-9)
    # and the discrete lower bound is μ of the discrete response at its own frequency (direct evaluation)
    Mw = direct_of(sd, [rd.omega])[0]
    assert mu_upper(Mw, MIXED).value >= rd.lower * (1 - 1e-6)


# (3) the sweep ----------------------------------------------------------------------------------------------

def test_sweep_bounds_match_the_directly_evaluated_response():
    sd = random_discrete(4)
    w = np.r_[0.0, np.geomspace(0.1, NYQ, 24)]
    assert w[-1] == NYQ
    sw = mu_sweep(sd, MIXED, w, executor="serial", certify=True)
    assert np.all(sw.lower <= sw.upper * (1 + 1e-9))
    ref = mu_upper(direct_of(sd, w), MIXED).value
    np.testing.assert_allclose(sw.upper, ref, rtol=1e-4)
    assert np.all(sw.peak_omega <= NYQ) and sw.peak >= sw.upper.max() and sw.verify()
    # the refined peak's bound is μ of the response there
    np.testing.assert_allclose(mu_upper(direct_of(sd, [sw.peak_omega])[0], MIXED).value, sw.peak, rtol=1e-4)
    # the whole-circle certificate dominates every grid point and the refined peak (here the grid misses the
    # true peak near ω = 28.8, just below π/T, which the certificate finds)
    cert = sw.certificate
    assert cert.complete and cert.dt == T and cert.omega_range == (0.0, NYQ)
    assert cert.upper >= sw.peak * (1 - 1e-6)
    assert cert.upper <= mu_upper(direct_of(sd, cert.centres), MIXED).value.max() * 1.01
    # the default grid ends at the Nyquist frequency
    assert mu_sweep(sd, MIXED, lower=False, refine=False, executor="serial").omega[-1] == NYQ


# (4) refusals -----------------------------------------------------------------------------------------------

def test_unstable_and_ill_posed_discrete_systems_are_refused():
    B, C, D = np.array([[1.0], [0.5]]), np.array([[1.0, -1.0]]), np.zeros((1, 1))
    unstable = control.ss(np.diag([1.01, 0.5]), B, C, D, T)
    for call in (lambda: mu_sweep(unstable, [[1, 1]], [0.0, 1.0]), lambda: mu_peak(unstable, [[1, 1]]),
                 lambda: check_stable(unstable)):
        with pytest.raises(UnstableSystemError, match="not stable"):
            call()
    with pytest.raises(MuInputError, match="not stable"):
        worst_case_performance(control.ss(np.diag([1.01, 0.5]), np.ones((2, 2)), np.ones((2, 2)),
                                          np.zeros((2, 2)), T), 1, [0.0, 1.0])
    at_minus_one = control.ss(np.diag([-1.0, 0.5]), B, C, D, T)
    with pytest.raises(MuInputError, match="not stable"):
        mu_peak(at_minus_one, [[1, 1]])
    # the margin is a small dimensionless number on |z|
    with pytest.raises(MuInputError, match="not stable"):
        check_stable(control.ss(np.diag([1 - 1e-12, 0.5]), B, C, D, T))
    check_stable(control.ss(np.diag([0.9999, -0.9999]), B, C, D, T))
    # unchecked, an eigenvalue next to −1 makes the bilinear map meaningless: refused, not a wrong bound
    with pytest.raises(MuInputError, match="z = −1"):
        mu_peak(control.ss(np.diag([-1 + 1e-14, 0.5]), B, C, D, T), [[1, 1]], check_stability=False)


def test_frequencies_above_nyquist_and_unspecified_periods_are_refused():
    sd = random_discrete(5, n=3, p=2, m=2)
    with pytest.raises(MuInputError, match="omega"):
        mu_sweep(sd, [[2, 2]], [0.0, 1.01 * NYQ])
    with pytest.raises(MuInputError, match="omega"):
        frequency_response(sd, [1.5 * NYQ])
    with pytest.raises(MuInputError, match="omega_range"):
        mu_peak(sd, [[2, 2]], omega_range=(0.0, 1.01 * NYQ))
    with pytest.raises(MuInputError, match="omega_range"):
        mu_peak(sd, [[2, 2]], omega_range=(0.0, np.inf))
    with pytest.raises(MuInputError, match="omega"):
        worst_case_performance(sd, 1, [0.0, 2 * NYQ])
    no_period = control.ss(sd.A, sd.B, sd.C, sd.D, True)
    for call in (lambda: mu_sweep(no_period, [[2, 2]], [0.1]), lambda: mu_peak(no_period, [[2, 2]]),
                 lambda: frequency_response(no_period, [0.1]), lambda: worst_case_performance(no_period, 1, [0.1])):
        with pytest.raises(MuInputError, match="needs a numeric sampling period"):
            call()


# (5) the whole-circle certificate ---------------------------------------------------------------------------

def resonance_near_nyquist():
    """Lightly damped poles at 0.995·e^{±j·3.0} (T = 1: ω = 3.0 just below π/T), plus a slow real mode:
    its peak sits high in ν = tan(ω/2) ≈ 14, where the bilinear map stretches the circle most."""
    r, th = 0.995, 3.0
    A = np.array([[2 * r * np.cos(th), -r * r, 0.0], [1.0, 0.0, 0.0], [0.0, 0.0, 0.9]])
    B = np.array([[1.0, 0.0], [0.0, 0.3], [0.5, 1.0]])
    C = np.array([[0.1, 0.2, 0.0], [0.0, 0.05, 0.1]])
    return control.ss(A, B, C, 0.1 * np.eye(2), 1.0)


def whole_circle_checks(r, nyq):
    assert r.complete and r.verify()
    assert r.omega_range == (0.0, nyq) and r.dt == 2 * np.pi / (2 * nyq)
    assert r.intervals[0, 0] == 0.0 and r.intervals[:, 1].max() == nyq
    assert np.all(r.intervals[:, :2] <= nyq) and np.all(np.diff(r.intervals[:, 0]) >= 0)
    assert r.lower <= r.upper and 0.0 <= r.omega <= nyq and 0.0 <= r.peak_omega <= nyq


def test_the_whole_circle_h_infinity_certificate_bounds_a_dense_direct_grid():
    """One full complex block: μ = σ̄, so the certificate bounds the discrete H∞ norm; 2000 points of
    σ̄(M(e^{jωT})) by numpy never exceed it, and it is within a few ε of their peak."""
    sd = random_discrete(6, n=6, p=3, m=2, radius=0.97)
    r = mu_peak(sd, [[2, 3]])
    whole_circle_checks(r, NYQ)
    w = np.linspace(0.0, NYQ, 2000)
    sig = np.linalg.svd(direct_of(sd, np.r_[w, r.omega]), compute_uv=False)[:, 0]
    assert np.all(sig <= r.upper * (1 + 1e-6) + 1e-9)
    assert r.upper <= sig.max() * 1.01 and r.lower >= 0.99 * r.upper


def test_the_whole_circle_mixed_certificate_bounds_a_dense_direct_grid():
    """A real and a complex scalar on a lightly damped resonance just below the Nyquist frequency: the
    pointwise LMI bound of M(e^{jωT}) (evaluated directly, 120 points over the circle and 120 across the
    resonance, half-width ~ 1 − 0.995) never exceeds the certified bound, which is within a few ε of it."""
    sd, blk = resonance_near_nyquist(), [[-1, 0], [1, 1]]
    nyq = np.pi / sd.dt
    r = mu_peak(sd, blk)
    whole_circle_checks(r, nyq)
    assert len(r.intervals) > 1
    w = np.unique(np.r_[np.linspace(0.0, nyq, 120), np.linspace(2.95, 3.05, 120), r.omega])
    ups = mu_upper(direct_of(sd, w), blk).value
    assert np.all(ups <= r.upper * (1 + 1e-6) + 1e-9)
    assert r.upper <= ups.max() * 1.01 and r.lower >= 0.99 * r.upper
    assert abs(r.omega - 3.0) < 0.02                       # the worst Δ is at the resonance


def test_a_tampered_discrete_certificate_fails_verification():
    sd = random_discrete(7, n=4, p=2, m=2)
    blk = [[1, 1], [1, 1]]
    r = mu_peak(sd, blk, lower=False)
    assert r.verify()
    # claiming less than μ at z = 1 (an interval end, always re-checked): no scalings can certify it
    rho = np.max(np.abs(np.linalg.eigvals(direct_of(sd, [0.0])[0])))
    iv = r.intervals.copy()
    iv[:, 2] = np.minimum(iv[:, 2], 0.9 * rho)
    assert not dataclasses.replace(r, intervals=iv, upper=float(iv[:, 2].max())).verify()
    # a certificate whose discrete system is not the one certified (only the direct check can see it)
    Ad, Bd, Cd, Dd = r._discrete
    assert not dataclasses.replace(r, _discrete=(Ad, Bd, 3.0 * Cd, Dd)).verify()
    # intervals that stop short of the Nyquist frequency
    iv = r.intervals.copy()
    iv[-1, 1] = 0.99 * NYQ
    assert not dataclasses.replace(r, intervals=iv).verify()


# (6) worst-case performance ---------------------------------------------------------------------------------

def discrete_family(seed, n=2, states=3, dt=0.2):
    """A random stable continuous loop with ``n`` real parameters (1×1 performance), made discrete by the
    test's inverse bilinear map."""
    rng = np.random.default_rng(seed)
    A = rng.standard_normal((states, states))
    A -= (np.max(np.linalg.eigvals(A).real) + 1.0) * np.eye(states)
    B, C = 0.4 * rng.standard_normal((states, n + 1)), 0.4 * rng.standard_normal((n + 1, states))
    return control.ss(A, B, C, np.zeros((n + 1, n + 1))), to_discrete(A, B, C, np.zeros((n + 1, n + 1)), dt)


def test_worst_case_performance_of_the_discrete_family_is_that_of_its_continuous_counterpart():
    dt = 0.2
    sc, sd = discrete_family(0, dt=dt)
    wd = np.r_[0.0, np.geomspace(0.05, 0.95 * np.pi / dt, 12)]
    nu = np.tan(wd * dt / 2)
    alphas = [0.0, 0.5, 1.0]
    kw = dict(tighten=[1.0], rtol=0.05, max_nodes=60)
    d = worst_case_performance(sd, 2, wd, alphas, **kw)
    c = worst_case_performance(sc, 2, nu, alphas, **kw)
    assert d.dt == dt and c.dt == 0.0
    np.testing.assert_allclose(d.upper, c.upper, rtol=1e-5)
    np.testing.assert_allclose(d.lower, c.lower, rtol=1e-5)
    np.testing.assert_allclose(np.tan(d.lower_omega * dt / 2), c.lower_omega, rtol=1e-9)
    np.testing.assert_allclose(d.response, direct_of(sd, wd), rtol=1e-10, atol=1e-12)
    assert np.all(d.lower <= d.upper * (1 + 1e-12)) and d.verify()
    # ... including the Nyquist point itself on the discrete side
    full = worst_case_performance(sd, 2, np.r_[wd, np.pi / dt], alphas)
    assert np.all(full.upper >= d.upper * (1 - 1e-9)) and np.all(full.lower >= d.lower * (1 - 1e-9))


def test_perturbed_loop_stability_through_the_map_is_discrete_stability():
    """Closing diag(δ) commutes with the bilinear map: the mapped loop is Hurwitz iff the discrete loop is
    Schur stable (checked on δ's on both sides of the boundary)."""
    _, sd = discrete_family(3, n=3, dt=0.5)
    A, B, C, D = (np.asarray(x, float) for x in (sd.A, sd.B, sd.C, sd.D))
    ss = StateSpace(*(np.asarray(x, float) for x in (lambda s: (s.A, s.B, s.C, s.D))(bilinear_to_continuous(sd))), 3)
    rng = np.random.default_rng(0)
    seen = set()
    for scale in (0.5, 2.0, 5.0, 10.0):
        for delta in scale * rng.uniform(-1, 1, (20, 3)):
            Dl = np.diag(delta)
            Acl = A + B[:, :3] @ Dl @ np.linalg.solve(np.eye(3) - D[:3, :3] @ Dl, C[:3])
            rho = np.max(np.abs(np.linalg.eigvals(Acl)))
            if abs(rho - 1) < 1e-6:
                continue
            assert ss.stable(delta) == (rho < 1)
            seen.add(bool(rho < 1))
    assert seen == {True, False}
