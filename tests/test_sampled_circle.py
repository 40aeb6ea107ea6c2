"""The whole-box μ certificate of a sampled-data loop (mubounds.sampled._circle): the LFT covers A_cl(δ) on its
box (the remainder bilinear bound holds at sampled δ), the certified box is never contradicted by dense
samples and corners, it is not vacuous, and forged or mismatched certificates are rejected."""

import dataclasses

import control
import numpy as np
import pytest

from mubounds.errors import MuInputError
from mubounds.sampled import (certify_circle, circle_model, sampled_loop, sampled_stability_margin)

from test_sampled_robust import _loop, _repeated_loop


def _inv_sqrt_factor(x):
    """x⁻¹ for the symmetric positive definite factors E, R of the model."""
    w, v = np.linalg.eigh(x)
    assert w.min() > 0
    return (v / w) @ v.T


def _residual_norm(mdl, L, delta):
    """‖E⁻¹ (A_cl(δ) − A₀ − Σ δ̃_i U_i V_i) R⁻¹‖: at most 1 when the model covers A_cl(δ)."""
    nr = mdl.n_real
    u, v = mdl.b[:, :nr], mdl.c[:nr]
    e, r = mdl.b[:, nr:], mdl.c[nr:]
    # each kept direction i belongs to one parameter: recover δ̃ per direction from the SVD order
    ks = np.concatenate([[k] * cnt for k, cnt in enumerate(_directions(mdl, L))]).astype(int)
    dt = np.asarray(delta)[ks] / mdl.bound
    res = L.matrix(delta) - mdl.a0 - (u * dt) @ v
    return float(np.linalg.norm(_inv_sqrt_factor(e) @ res @ _inv_sqrt_factor(r), 2))


def _directions(mdl, L):
    """How many kept singular directions each parameter has (the model keeps them parameter by parameter)."""
    h = np.full(L.n_params, mdl.bound)
    model = L.model(np.zeros(L.n_params), h)
    out = []
    for k in range(L.n_params):
        s = np.linalg.svd(model.coef[k] * h[k], compute_uv=False)
        out.append(int(np.sum(s > 1e-6 * s[0])) if s[0] > 0 else 0)
    assert sum(out) == mdl.n_real
    return out


@pytest.mark.parametrize("seed", [0, 1, 4])
def test_the_model_covers_the_loop_on_its_box(seed):
    P, K, L = _loop(seed)
    rng = np.random.default_rng(100 + seed)
    for bound in (0.3, 1.0):
        mdl = circle_model(L, bound)
        worst = max(_residual_norm(mdl, L, bound * rng.uniform(-1, 1, L.n_params)) for _ in range(300))
        corners = max(_residual_norm(mdl, L, bound * np.array(c)) for c in ([1, 1], [1, -1], [-1, 1], [-1, -1]))
        assert max(worst, corners) <= 1.0
        # the second-order part is really there: A_cl is not affine in δ, so the remainder is not zero
        assert worst > 1e-6


@pytest.mark.parametrize("seed", [0, 1, 4])
def test_no_dense_sample_of_the_certified_box_is_unstable(seed):
    P, K, L = _loop(seed)
    boxes = sampled_stability_margin(L, alpha_max=6.0, method="boxes")
    cert = certify_circle(L, boxes.upper)
    assert cert.verify(L) and cert.bound > 0
    # sound: 20 000 points and the corners of the certified box
    rng = np.random.default_rng(seed)
    pts = np.vstack([cert.bound * rng.uniform(-1, 1, (20000, 2)),
                     cert.bound * np.array([[1, 1], [1, -1], [-1, 1], [-1, -1]])])
    lam = np.linalg.eigvals(np.stack([L.matrix(d) for d in pts]))
    assert np.abs(lam).max() < 1.0
    # and not vacuous: within a factor 1.5 of the destabilising δ on these loops (1.13–1.43 measured)
    assert cert.bound >= boxes.upper / 1.5
    assert cert.bound <= boxes.upper


def test_a_repeated_block_is_covered_soundly():
    rng = np.random.default_rng(7)
    P, K, L = _repeated_loop(rng, d21=0.2)
    res = sampled_stability_margin(L, alpha_max=8.0, method="circle")
    assert res.method == "circle" and res.verify(L) and res.lower > 0
    pts = res.lower * rng.uniform(-1, 1, (20000, 2))
    lam = np.linalg.eigvals(np.stack([L.matrix(d) for d in pts]))
    assert np.abs(lam).max() < 1.0


def test_forged_or_mismatched_certificates_are_rejected():
    P, K, L = _loop(0)
    res = sampled_stability_margin(L, alpha_max=6.0, method="circle")
    cert = res.circle
    assert res.method == "circle" and res.verify(L)
    assert not dataclasses.replace(res, lower=res.lower * 1.05).verify(L)          # beyond what μ̄ allows
    assert not dataclasses.replace(cert, bound=cert.bound * 1.01).verify(L)
    # the same peak certificate claimed for a smaller reference box: its model is not the stored system
    assert not dataclasses.replace(cert, reference=cert.reference * 0.9, bound=cert.bound * 0.9).verify(L)
    # a lower μ̄ than the covering proves
    iv = cert.peak.intervals.copy()
    iv[:, 2] *= 0.8
    forged = dataclasses.replace(cert.peak, intervals=iv, upper=cert.peak.upper * 0.8)
    assert not dataclasses.replace(cert, peak=forged, bound=cert.reference / max(1, forged.upper) / 1.01).verify(L)
    # another loop (the controller's gain changed) does not inherit the certificate
    K2 = control.ss(K.A, K.B, K.C, 1.3 * K.D, dt=K.dt)
    L2 = sampled_loop(P, K2, 2)
    assert not cert.verify(L2)


def test_bad_input_is_refused():
    P, K, L = _loop(0)
    with pytest.raises(MuInputError, match="bound"):
        circle_model(L, 0.0)
    with pytest.raises(MuInputError, match="loop"):
        circle_model("not a loop", 1.0)
    Ld = sampled_loop(P, K, 2, computation_delay=0.03)
    with pytest.raises(MuInputError, match="delay"):
        circle_model(Ld, 1.0)
    with pytest.raises(MuInputError, match="method"):
        sampled_stability_margin(L, method="gershgorin")
    with pytest.raises(MuInputError, match="delay"):
        sampled_stability_margin(Ld, method="circle")


def test_a_box_inside_the_margin_is_certified_as_itself_and_no_further():
    """μ̄ < 1 on a small box proves that box, not more: the remainder grows faster than the box."""
    P, K, L = _loop(0)
    cert = certify_circle(L, 0.2)
    assert cert.peak.upper < 1.0 and cert.verify(L)
    assert cert.bound == pytest.approx(0.2 / (1 + 1e-6), rel=1e-12)
    assert not dataclasses.replace(cert, bound=0.2 / cert.peak.upper).verify(L)


def test_a_target_inside_the_bracket_gets_the_finer_covering_and_stays_sound():
    P, K, L = _loop(4)
    plain = sampled_stability_margin(L, alpha_max=6.0, method="circle")
    target = 0.5 * (plain.lower + plain.upper)
    res = sampled_stability_margin(L, alpha_max=6.0, method="circle", target=target)
    assert res.verify(L) and res.lower >= plain.lower and res.upper == plain.upper
    rng = np.random.default_rng(3)
    lam = np.linalg.eigvals(np.stack([L.matrix(d) for d in res.lower * rng.uniform(-1, 1, (20000, 2))]))
    assert np.abs(lam).max() < 1.0
    with pytest.raises(MuInputError, match="target"):
        sampled_stability_margin(L, target=-1.0)


# --- robust damping: the eigenvalues kept in a union of disks (mubounds.sampled._region) ---

@pytest.mark.parametrize("seed", [0, 2, 3])          # seed 1: the forgery test below
def test_no_dense_sample_of_the_damping_box_is_below_the_certified_damping(seed):
    from mubounds.sampled import certify_damping_region, mode_damping, worst_damping

    P, K, L = _loop(seed)
    cert = certify_damping_region(L, 1.0, 0.5)
    assert cert.verify(L) and cert.bound > 0 and cert.zeta > 0
    rng = np.random.default_rng(50 + seed)
    pts = np.vstack([cert.bound * rng.uniform(-1, 1, (20000, 2)),
                     cert.bound * np.array([[1, 1], [1, -1], [-1, 1], [-1, -1]])])
    lam = np.linalg.eigvals(np.stack([L.matrix(d) for d in pts]))
    assert mode_damping(lam.ravel(), L.period, 0.5).min() >= cert.zeta
    # and every eigenvalue stayed in the region, as the argument says
    assert cert.region.contains(lam.ravel())
    _, found = worst_damping(L, cert.bound, 0.5)
    assert cert.zeta <= found


def test_sampled_damping_by_region_verifies_and_forgeries_are_rejected():
    from mubounds.sampled import DampingRegion, sampled_damping

    P, K, L = _loop(1)
    res = sampled_damping(L, 1.0, omega_min=0.5, method="region")
    assert res.method == "region" and res.verify(L) and res.certified == res.region.zeta
    cert = res.region
    assert not dataclasses.replace(res, certified=res.certified + 0.01).verify(L)
    assert not cert.__class__.verify(dataclasses.replace(cert, zeta=cert.zeta * 1.05), L)
    assert not dataclasses.replace(cert, bound=cert.bound * 1.5).verify(L)
    (c0, r0), rest = cert.region.disks[0], cert.region.disks[1:]
    moved = DampingRegion(((c0, r0 * 1.01),) + rest)                 # another region, the same arc certificates
    assert not dataclasses.replace(cert, region=moved).verify(L)
    assert not dataclasses.replace(cert, peaks=cert.peaks[::-1]).verify(L)
    K2 = control.ss(K.A, K.B, K.C, 1.3 * K.D, dt=K.dt)
    assert not cert.verify(sampled_loop(P, K2, 2))
    with pytest.raises(MuInputError, match="method"):
        sampled_damping(L, 1.0, method="disks")


def test_the_arcs_of_a_union_of_disks_are_its_boundary():
    """Every point of each arc lies on no other open disk, and dense points of ∂U (points of the circles outside
    the other disks, found by sampling) lie on an arc; two disks cross where the closed form says."""
    from mubounds.sampled import DampingRegion

    reg = DampingRegion(((0.1, 0.8), (0.7, 0.3), (0.95, 0.1), (1.0, 0.05)))
    arcs = reg.arcs()
    c, r = np.array(reg.disks).T
    for ci, ri, a, b in arcs:
        z = ci + ri * np.exp(1j * np.linspace(a, b, 500))
        inside = np.abs(z[:, None] - c[None, :]) < r[None, :] - 1e-6       # the ends are widened by 1e-7 rad
        assert not inside.any()
    for i, (ci, ri) in enumerate(reg.disks):
        phi = np.linspace(0, np.pi, 3001)
        z = ci + ri * np.exp(1j * phi)
        others = [j for j in range(len(c)) if j != i]
        free = ~(np.abs(z[:, None] - c[others][None, :]) < r[others][None, :]).any(axis=1)
        mine = [(a, b) for cj, rj, a, b in arcs if (cj, rj) == (ci, ri)]
        for ph in phi[free]:
            assert mine and mine[0][0] <= ph <= mine[0][1]
    # two disks: the crossing point x = (ρ₀² − ρ₁² − c₀² + c₁²) / (2(c₁ − c₀))
    two = DampingRegion(((0.0, 0.8), (0.9, 0.2)))
    (c0, r0, a0, b0), (c1, r1, a1, b1) = two.arcs()
    x = (0.8 ** 2 - 0.2 ** 2 + 0.9 ** 2) / (2 * 0.9)
    assert (c0 + r0 * np.exp(1j * a0)).real == pytest.approx(x, abs=1e-6) and b0 == pytest.approx(np.pi)
    assert (c1 + r1 * np.exp(1j * b1)).real == pytest.approx(x, abs=1e-6) and a1 == 0.0


@pytest.mark.parametrize("zt", [0.05, 0.12, 0.3])
def test_the_region_for_a_target_lies_in_the_target_damping_and_zeta_bounds_every_point(zt):
    """``region_for(ζ_t)`` builds disks inside ``S(ζ_t) ∪ E``: its ζ_U is ζ_t up to the disks' margin, and no
    point of U outside E (dense samples) has a damping below ζ_U."""
    from mubounds.sampled._region import region_for
    from mubounds.sampled import mode_damping

    T, wmin = 0.05, 1.0
    lam = np.array([0.5, 0.9 + 0.05j, 0.9 - 0.05j, -0.3])
    reg = region_for(zt, T, wmin, lam)
    assert reg is not None and reg.contains(lam)
    zu = reg.zeta(T, wmin)
    assert zt * (1 - 2e-2) <= zu <= zt * (1 + 5e-2)
    rng = np.random.default_rng(int(zt * 100))
    z = rng.uniform(-1.1, 1.1, 200000) + 1j * rng.uniform(0, 1.1, 200000)
    z = z[np.array([reg.contains(np.array([w])) for w in z[:20000]] + [False] * (z.size - 20000))]
    z = z[np.abs(np.log(z)) >= wmin * T]
    assert z.size > 1000 and mode_damping(z, T).min() >= zu - 1e-12


def test_a_region_refuses_malformed_disks():
    from mubounds.sampled import DampingRegion

    assert DampingRegion(((0.0, -1.0),)).failure(0.05, 1.0)
    assert DampingRegion(()).failure(0.05, 1.0)
    assert DampingRegion(((0.0, np.inf),)).failure(0.05, 1.0)
    assert not DampingRegion(((0.0, 0.5), (0.9, 0.2))).failure(0.05, 1.0)


def test_the_model_covers_a_loop_whose_measurement_depends_strongly_on_delta():
    """D₂₁ large: C₂(δ) moves with δ, so the product of the hold's first-order term with the measurement's
    (E₁(δ)·S₁(δ)) is the largest part of the remainder; the model must still cover A_cl(δ)."""
    P, K, L = _loop(21, d21=4.0, dk=-0.6)
    m, rng = L.n_params, np.random.default_rng(121)
    mdl = circle_model(L, 0.5)
    worst = max(_residual_norm(mdl, L, 0.5 * rng.uniform(-1, 1, m)) for _ in range(300))
    corners = max(_residual_norm(mdl, L, 0.5 * np.array(c)) for c in ([1, 1], [1, -1], [-1, 1], [-1, -1]))
    assert max(worst, corners) <= 1.0


def test_a_damping_bound_names_what_proved_it():
    from mubounds.sampled import sampled_damping

    P, K, L = _loop(1)
    assert sampled_damping(L, 1.0, omega_min=0.5, method="boxes", max_nodes=1).method == "none"
    assert sampled_damping(L, 1.0, omega_min=0.5, method="region").method == "region"


@pytest.mark.slow
def test_no_dense_sample_of_the_shuttle_box_is_unstable_or_below_the_certified_damping():
    """The issue's check on the shuttle (k_x, original case, Tustin at 20 Hz, olsim with its all-pass plus the
    hold): the unit aero box certified stable (circle) and damped (region); 20 000 random δ and the 512 corners
    are all Schur stable with every mode above 1 rad/s at ζ ≥ ζ_cert, inside the region."""
    import itertools

    from mubounds.sampled import certify_circle, certify_damping_region, mode_damping, worst_damping
    from shuttle.controllers import load_controller
    from shuttle.implementation import implemented_loop

    L = implemented_loop(load_controller("k_x"), "original")
    circ = certify_circle(L, 1.0)
    assert circ.verify(L) and circ.bound >= 1.0 / (1 + 1e-5)
    _, found = worst_damping(L, 1.0, 1.0)
    reg = certify_damping_region(L, 1.0, 1.0, zeta_max=found)
    assert reg.verify(L) and reg.bound >= 1.0 / (1 + 1e-5) and 0 < reg.zeta <= found
    rng = np.random.default_rng(2026)
    pts = np.vstack([rng.uniform(-1, 1, (20000, 9)), np.array(list(itertools.product((-1.0, 1.0), repeat=9)))])
    pts *= min(circ.bound, reg.bound)
    for chunk in np.array_split(pts, 40):
        lam = np.linalg.eigvals(np.stack([L.matrix(d) for d in chunk]))
        assert np.abs(lam).max() < 1.0
        assert mode_damping(lam.ravel(), L.period, 1.0).min() >= reg.zeta
        assert reg.region.contains(lam.ravel())
