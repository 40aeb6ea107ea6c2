"""Sampled-data robust stability and damping over a real parameter box (mubounds.sampled): the model's
remainder holds, the enclosures hold, certificates are never contradicted by dense samples, destabilising δ
really destabilise, and forged results are rejected."""

import dataclasses
import math

import control
import numpy as np
import pytest
import scipy.linalg

from mubounds.errors import MuInputError
from mubounds.sampled import (certify_box, mode_damping, sampled_damping, sampled_loop,
                              sampled_stability_margin)
from mubounds.sampled._enclosure import eigen_model, enclose
from mubounds.simulation import upper_lft_constant


def _loop(seed: int, n: int = 3, m: int = 2, dt: float = 0.1, delay: float = 0.0, d21: float = 0.3,
          dk: float = -0.2):
    """A random plant with m real parameters (rank-one each) and a first-order discrete controller, nominally
    stable at dt; ``d21`` the size of the measurement's dependence on δ, ``dk`` the controller's feedthrough."""
    rng = np.random.default_rng(seed)
    while True:
        A = rng.standard_normal((n, n))
        A -= (np.linalg.eigvals(A).real.max() + 0.5) * np.eye(n)
        B = np.hstack([0.5 * rng.standard_normal((n, m)), rng.standard_normal((n, 1))])
        C = np.vstack([0.5 * rng.standard_normal((m, n)), rng.standard_normal((1, n))])
        D = np.zeros((m + 1, m + 1))
        D[m, :m] = d21 * rng.standard_normal(m)          # D21 ≠ 0: C2 depends on δ too
        P = control.ss(A, B, C, D)
        K = control.ss([[0.5]], [[1.0]], [[-0.3]], [[dk]], dt=dt)
        L = sampled_loop(P, K, m, computation_delay=delay)
        if L.radius(np.zeros(m)) < 0.98:
            return P, K, L


def _repeated_loop(rng, *, d21: float = 0.0, delay: float = 0.0):
    """A random plant with a repeated real block δ₁I₂ and a scalar δ₂ (three parameter channels), ``d21``
    the size of the measurement's dependence on them, and a first-order controller at 0.1 s; nominally stable."""
    n = 3
    while True:
        A = rng.standard_normal((n, n))
        A -= (np.linalg.eigvals(A).real.max() + 0.7) * np.eye(n)
        B = np.hstack([0.4 * rng.standard_normal((n, 3)), rng.standard_normal((n, 1))])
        C = np.vstack([0.4 * rng.standard_normal((3, n)), rng.standard_normal((1, n))])
        D = np.zeros((4, 4))
        D[3, :3] = d21 * rng.standard_normal(3)
        P = control.ss(A, B, C, D)
        K = control.ss([[0.4]], [[1.0]], [[-0.2]], [[-0.3]], dt=0.1)
        L = sampled_loop(P, K, [2, 1], computation_delay=delay)
        if L.radius(np.zeros(2)) < 0.97:
            return P, K, L


def _radius_reference(P, K, delta, m):
    """Independent reference: close δ with upper_lft_constant, discretise the u → y plant with
    python-control's ZOH, close the discrete loop u = K y by control.feedback (positive feedback)."""
    Pd = upper_lft_constant(P, np.diag(delta))
    G = control.c2d(control.ss(Pd.A, Pd.B[:, -1:], Pd.C[-1:], Pd.D[-1:, -1:]), K.dt, method="zoh")
    cl = control.feedback(G, K, sign=+1)
    return float(np.max(np.abs(control.poles(cl))))


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_loop_matrix_matches_the_simulation_loop(seed):
    P, K, L = _loop(seed)
    rng = np.random.default_rng(seed)
    for _ in range(5):
        d = rng.uniform(-1, 1, 2)
        assert L.radius(d) == pytest.approx(_radius_reference(P, K, d, 2), rel=1e-10, abs=1e-12)


def test_computation_delay_of_a_full_sample_is_one_step():
    """τ = T: the command of sample j acts over the next period: the loop's spectrum is that of the
    controller followed by a unit delay (built independently here)."""
    P, K, L = _loop(4, delay=0.1)
    Pd = control.c2d(control.ss(P.A, P.B[:, -1:], P.C[-1:], P.D[-1:, -1:]), 0.1, method="zoh")
    Kd = control.ss(K.A, K.B, K.C, K.D, dt=0.1) * control.ss([], [], [], [[1.0]], dt=0.1)
    z1 = control.tf([1], [1, 0], dt=0.1)
    cl = control.feedback(Pd * z1, Kd, sign=+1)
    ref = np.max(np.abs(control.poles(cl)))
    assert L.radius(np.zeros(2)) == pytest.approx(ref, rel=1e-8)


def _assert_remainder_holds(L, c, h, rng, samples):
    """At random δ of the box, |A_cl(δ) − centre − first-order part| stays within the model's remainder."""
    model = L.model(c, h)
    for _ in range(samples):
        d = c + h * rng.uniform(-1, 1, c.size)
        err = np.abs(L.matrix(d) - model.center - np.tensordot(d - c, model.coef, axes=1))
        assert np.all(err <= model.remainder + 1e-12)


@pytest.mark.parametrize("seed,delay", [(0, 0.0), (1, 0.0), (2, 0.04), (3, 0.1)])
def test_taylor_remainder_bounds_hold_entrywise(seed, delay):
    P, K, L = _loop(seed, delay=delay)
    rng = np.random.default_rng(10 + seed)
    _assert_remainder_holds(L, np.array([0.2, -0.1]), np.array([0.4, 0.3]), rng, 500)


def test_eigenvalues_stay_in_their_enclosure():
    P, K, L = _loop(5)
    rng = np.random.default_rng(5)
    c, h = np.zeros(2), np.array([0.2, 0.2])
    for e in enclose(eigen_model(L, c, h)):
        bound = e.max_modulus()
        zmin = e.min_damping(L.period)
        for _ in range(300):
            lam = np.linalg.eigvals(L.matrix(c + h * rng.uniform(-1, 1, 2)))
            assert np.abs(lam).max() <= bound
            assert mode_damping(lam, L.period).min() >= zmin - 1e-12


def _in_union(z, e) -> bool:
    """``z`` lies in ``∪_i (Z_i ⊕ disc(ρ_i))``: a zonotope of one generator is a segment, so the distance is a
    projection (the families below have one parameter or none)."""
    g = e.gen[0] if e.gen.shape[0] else np.zeros_like(e.lam)
    t = np.clip(np.real((z - e.lam) * np.conj(g)) / np.maximum(np.abs(g) ** 2, 1e-300), -1.0, 1.0)
    return bool(np.any(np.abs(z - e.lam - t * g) <= e.rho * (1 + 1e-9)))


def test_gershgorin_enclosures_of_a_tight_family_hold_its_eigenvalues():
    """``diag(0.3, −0.3) + δ·h[[0, 1], [1, 0]]``, ``|δ| ≤ 1``: eigenvalues ``±√(0.09 + δ²h²)``, which reach the
    discs' edge (radius h about ±0.3 with D = I; ``ρ₁ρ₂ = h²`` with any diagonal D). Every enclosure returned
    must hold them: a disc of half the radius misses ``0.3 + 0.25`` by 0.03."""
    from mubounds.sampled._taylor import Taylor

    h = 0.5
    mdl = Taylor(np.diag([0.3, -0.3]).astype(complex), np.array([[[0, 1], [1, 0]]], complex), np.array([h]),
                 np.zeros((2, 2)))
    encs = enclose(mdl, room=np.array([0.2, 0.2]))
    assert len(encs) >= 2
    for d in np.linspace(-1, 1, 41):
        lam = np.linalg.eigvals(np.diag([0.3, -0.3]) + d * h * np.array([[0, 1], [1, 0]]))
        for e in encs:
            assert all(_in_union(z, e) for z in lam), (d, e.rho)


def test_enclosures_hold_the_remainder():
    """No parameter, only a remainder ``|R_ij| ≤ 0.4`` off the diagonal: the family holds
    ``diag(0.3, −0.3) + 0.4[[0, 1], [1, 0]]`` with eigenvalues ±0.5, which only the remainder's discs reach."""
    from mubounds.sampled._taylor import Taylor

    rem = 0.4 * np.array([[0.0, 1.0], [1.0, 0.0]])
    mdl = Taylor(np.diag([0.3, -0.3]).astype(complex), np.zeros((0, 2, 2), complex), np.zeros(0), rem)
    rng = np.random.default_rng(0)
    for _ in range(50):
        R = rem * rng.choice([-1.0, 1.0], (2, 2)) * rng.uniform(0.5, 1.0, (2, 2))
        lam = np.linalg.eigvals(np.diag([0.3, -0.3]) + R)
        for e in enclose(mdl, room=np.array([0.2, 0.2])):
            assert all(_in_union(z, e) for z in lam), (R, e.rho)


@pytest.mark.parametrize("seed", [0, 3])
def test_stability_bracket_is_sound_and_tight(seed):
    P, K, L = _loop(seed)
    res = sampled_stability_margin(L, alpha_max=6.0)
    assert res.status == "bracketed" and res.upper <= 1.01 * res.lower * (1 + 1e-12)
    assert res.verify(L)
    # the destabilising δ, rechecked by the independent reference
    assert _radius_reference(P, K, res.delta, 2) >= 1.0 - 1e-12
    # no dense sample of the certified box (corners included) is unstable
    rng = np.random.default_rng(seed)
    pts = np.vstack([res.lower * rng.uniform(-1, 1, (20000, 2)), res.lower * np.array([[1, 1], [1, -1], [-1, 1],
                                                                                        [-1, -1]])])
    A = np.stack([L.matrix(d) for d in pts[::20]] + [L.matrix(d) for d in pts[-4:]])
    assert np.abs(np.linalg.eigvals(A)).max() < 1.0


def test_damping_bound_is_sound_and_within_tolerance():
    P, K, L = _loop(1)
    res = sampled_damping(L, 1.0, omega_min=0.5, method="boxes")
    assert res.status == "tight" and res.verify(L)
    assert res.found - res.certified <= max(0.1 * abs(res.found), 0.005) * (1 + 1e-9)
    rng = np.random.default_rng(2)
    pts = rng.uniform(-1, 1, (20000, 2))
    lam = np.linalg.eigvals(np.stack([L.matrix(d) for d in pts[::10]]))
    assert mode_damping(lam.ravel(), L.period, 0.5).min() >= res.certified


def test_forged_results_are_rejected():
    P, K, L = _loop(0)
    res = sampled_stability_margin(L, alpha_max=6.0, method="boxes")
    assert res.verify(L)
    assert not dataclasses.replace(res, lower=res.upper * 1.2).verify(L)               # claims beyond its boxes
    assert not dataclasses.replace(res, delta=res.delta * 0.5).verify(L)               # a stable "witness"
    # a stable δ of the same size: only the check that it destabilises can refuse it
    corners = res.upper * np.array([[1, 1], [1, -1], [-1, 1], [-1, -1]], float)
    stable = [c for c in corners if L.radius(c) < 1.0]
    assert stable
    assert not dataclasses.replace(res, delta=stable[0]).verify(L)
    cert = res.certificate
    assert not dataclasses.replace(res, certificate=dataclasses.replace(cert, leaves=cert.leaves[1:])).verify(L)
    # a gap hidden by an overlap: one leaf replaced by a copy of another (same total volume if equal sizes)
    same = [i for i in range(1, len(cert.leaves)) if np.allclose(cert.leaves[i, 2:], cert.leaves[0, 2:])]
    assert same
    forged = cert.leaves.copy()
    forged[same[0]] = forged[0]
    assert not dataclasses.replace(res, certificate=dataclasses.replace(cert, leaves=forged)).verify(L)
    damp = sampled_damping(L, 1.0, omega_min=0.5, method="boxes")
    assert not dataclasses.replace(damp, certified=damp.found + 0.01).verify(L)
    assert not dataclasses.replace(damp, found=damp.found + 0.01).verify(L)


def test_an_unstable_nominal_loop_has_margin_zero():
    P, K, L = _loop(0)
    Kbad = control.ss(K.A, K.B, K.C, 50 * K.D, dt=K.dt)
    Lb = sampled_loop(P, Kbad, 2)
    if Lb.radius(np.zeros(2)) >= 1:
        res = sampled_stability_margin(Lb)
        assert res.status == "unstable" and res.lower == res.upper == 0.0


def test_counterexample_is_reported_when_the_box_is_unstable():
    P, K, L = _loop(0)
    res = sampled_stability_margin(L, alpha_max=6.0, method="boxes")
    cert = certify_box(L, 1.5 * res.upper, max_nodes=2000)
    assert not cert.proved
    if cert.counterexample is not None:
        assert L.radius(cert.counterexample) >= 1.0


def test_mode_damping_closed_form():
    T = 0.05
    s = np.array([-0.3 + 4j, -2.0 + 1j, -0.01 + 0j])
    z = np.exp(s * T)
    zeta = mode_damping(z, T, omega_min=1.0)
    assert zeta[0] == pytest.approx(0.3 / abs(s[0]), rel=1e-12)
    assert zeta[1] == pytest.approx(2.0 / abs(s[1]), rel=1e-12)
    assert zeta[2] == 1.0                      # below omega_min: excluded


def test_bad_input_is_refused():
    P, K, L = _loop(0)
    with pytest.raises(MuInputError, match="discrete"):
        sampled_loop(P, control.ss([[0.5]], [[1.0]], [[-0.3]], [[-0.2]]), 2)
    with pytest.raises(MuInputError, match="computation_delay"):
        sampled_loop(P, K, 2, computation_delay=0.2)
    with pytest.raises(MuInputError, match="blocks"):
        sampled_loop(P, K, [1, 0])
    D = np.array(P.D)
    D[0, 0] = 1.0
    with pytest.raises(MuInputError, match="D11"):
        sampled_loop(control.ss(P.A, P.B, P.C, D), K, 2)
    with pytest.raises(MuInputError, match="kind"):
        certify_box(L, 1.0, kind="nope")
    with pytest.raises(MuInputError, match="bound"):
        sampled_damping(L, math.nan)


def test_repeated_parameter_block_and_delay_are_certified_soundly():
    """A repeated real block (δ₁ I₂) and a computation delay: the model's remainder holds, the bracket is
    tight and no dense sample of the certified box is unstable."""
    rng = np.random.default_rng(7)
    P, K, L = _repeated_loop(rng, delay=0.03)
    _assert_remainder_holds(L, np.array([0.1, -0.2]), np.array([0.3, 0.2]), rng, 300)
    res = sampled_stability_margin(L, alpha_max=8.0)
    assert res.verify(L)
    pts = res.lower * rng.uniform(-1, 1, (20000, 2))
    lam = np.linalg.eigvals(np.stack([L.matrix(d) for d in pts[::20]]))
    assert np.abs(lam).max() < 1.0
    assert res.status == "bracketed"
    # the repeated block enters both of its channels: the same loop built with three scalars δ₁, δ₁, δ₂
    L3 = sampled_loop(P, K, 3, computation_delay=0.03)
    d3 = np.array([res.delta[0], res.delta[0], res.delta[1]])
    assert L3.radius(d3) == pytest.approx(L.radius(res.delta), rel=1e-12) and L.radius(res.delta) >= 1.0


@pytest.mark.parametrize("seed", [0])
def test_a_box_just_beyond_the_margin_is_never_proved(seed):
    """The box of 1.001·α_up holds the checked destabilising δ: no enclosure may prove it. Halved Gershgorin
    radii or a dropped remainder would, near the boundary (the leaves there are small)."""
    P, K, L = _loop(seed)
    res = sampled_stability_margin(L, alpha_max=6.0, method="boxes")
    assert L.radius(res.delta) >= 1.0
    for f in (1.001, 1.01):
        cert = certify_box(L, f * res.upper, max_nodes=600)
        assert not cert.proved
    # and the certified lower end is proved again with a forged, stricter target refused: only re-proving the
    # leaves can tell (their tiling and the bound are untouched)
    cert = res.certificate
    assert res.verify(L)
    assert not dataclasses.replace(res, certificate=dataclasses.replace(cert, target=0.5 * cert.value)).verify(L)
