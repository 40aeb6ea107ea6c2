"""Mixed μ-synthesis (mubounds.synthesis): the scaled complex form of the mixed bound, the structured shift,
the shift fit, the D,G-scaled plant and one D,G-K iteration on the small distillation problem of test_dkit
(input uncertainty taken as *real* gains)."""

from __future__ import annotations

import numpy as np
import pytest

from mubounds import mu_upper
from mubounds.synthesis.hinf import frequency_response, lower_lft
from mubounds.structure import as_structure
from mubounds.synthesis import dgk_iteration, fit_shift, mixed_scaled_plant, mixed_scalings
from mubounds.synthesis import mixed as mx

BLK = [[-1, 0], [1, 0], [-1, 0], [2, 3]]


def _stack(seed=0, nw=6):
    rng = np.random.default_rng(seed)
    s = as_structure(BLK)
    return s, rng.standard_normal((nw, s.p, s.m)) + 1j * rng.standard_normal((nw, s.p, s.m))


def test_scaled_complex_form_equals_the_lmi_bound():
    # σ̄((N + jΓ)W) = 1 at the LMI's own scalings and level: N = D_z M D_w⁻¹/β, Γ = D_z⁻¹GD_w⁻¹/β
    s, H = _stack()
    ub = mu_upper(H, BLK)
    d, gam = mixed_scalings(ub, s, ub.value)
    assert np.any(np.abs(gam) > 1e-3)                      # the real structure is used
    for k in range(H.shape[0]):
        dz = np.concatenate([[d[k, i]] * b.cols for i, b in enumerate(s.blocks)])
        dw = np.concatenate([[d[k, i]] * b.rows for i, b in enumerate(s.blocks)])
        X = dz[:, None] * H[k] / dw[None, :] / ub.value[k]
        wcol = np.ones(s.m)
        for i, b in enumerate(s.blocks):
            if b.is_real:
                X[s.z_slice(i).start, s.w_slice(i).start] += 1j * gam[k, i]
                wcol[s.w_slice(i).start] = 1 / np.sqrt(1 + gam[k, i] ** 2)
        assert np.linalg.svd(X * wcol[None, :], compute_uv=False)[0] == pytest.approx(1.0, abs=1e-6)


def _keys(seed):
    rng = np.random.default_rng(seed)
    keys = [("l", 0), ("l", 1), ("l", 2), ("r", 0), ("r", 2)]
    init = {k: rng.standard_normal(5) * 0.3 for k in keys}
    sizes = [init[k].size for k in keys]
    offs = np.concatenate([[0], np.cumsum(sizes)]).astype(int)
    gam = {0: rng.standard_normal(6), 2: 3 * rng.standard_normal(6)}
    return keys, offs, np.concatenate([init[k] for k in keys]), gam


def test_refinement_gradient_matches_finite_differences():
    s, H = _stack(1)
    keys, offs, x, gam = _keys(1)
    fun, _, _ = mx._objective(H, s, np.logspace(-1, 1, 6), 2.0, np.full(6, 0.5), keys, offs, gam)
    f, g = fun(x, 5.0)
    num = np.array([(fun(x + 1e-6 * e, 5.0)[0] - fun(x - 1e-6 * e, 5.0)[0]) / 2e-6 for e in np.eye(x.size)])
    np.testing.assert_allclose(g, num, atol=1e-7 * max(1.0, np.max(np.abs(g))))


@pytest.mark.parametrize("seed", [2, 3, 4])
def test_every_refinement_point_is_a_valid_mixed_scaling(seed):
    # whatever the parameters, σ̄(L H R + S) = ρ certifies μ ≤ ρβ: never below the LMI optimum
    s, H = _stack(seed)
    keys, offs, x, gam = _keys(seed)
    beta = 2.0
    _, build, _ = mx._objective(H, s, np.logspace(-1, 1, 6), beta, np.ones(6), keys, offs, gam)
    rho = np.linalg.svd(build(x)[2], compute_uv=False)[:, 0]
    mu = mu_upper(H, BLK).value
    assert np.all(mu <= rho * beta * (1 + 1e-6))


def test_fit_shift_recovers_a_stable_response():
    import control
    omega = np.logspace(-2, 2, 80)
    true = control.ss(control.tf([1.0, -1.0], [1.0, 3.0, 2.0]))   # (s − 1)/((s + 1)(s + 2)): stable, non-min-phase
    target = frequency_response(true, omega)[:, 0, 0]
    fit = fit_shift(omega, target, tol=0.01, poles_per_decade=4)
    assert np.all(np.linalg.eigvals(fit.system.A).real < 0)
    assert fit.max_abs_error < 0.01 and fit.order < fit.full_order
    assert np.max(np.abs(fit.response(omega) - target)) == pytest.approx(fit.max_abs_error, rel=1e-9)
    zero = fit_shift(omega, np.zeros(omega.size))
    assert zero.order == 0 and zero.max_abs_error == 0


def test_scaled_plant_realises_L_M_R_plus_S():
    import control
    np.random.seed(5)  # control.rss draws from numpy's global generator
    s = as_structure([[-1, 0], [1, 1]])
    P = control.rss(4, s.p + 1, s.m + 1)
    K = control.rss(2, 1, 1)
    left = [control.ss(control.tf([1.0, 2.0], [1.0, 5.0])), None]
    right = [control.ss(control.tf([0.5], [1.0, 1.0])), control.ss([], [], [], [[0.7]])]
    shifts = [control.ss(control.tf([0.3, 0.1], [1.0, 4.0])), None]
    Ps = mixed_scaled_plant(P, s, 1, 1, left, right, shifts)
    omega = np.logspace(-1, 1, 5)
    got = frequency_response(lower_lft(Ps, K), omega)
    want = mx._scaled_response(frequency_response(lower_lft(P, K), omega), s, omega, left, right, shifts)
    np.testing.assert_allclose(got, want, rtol=1e-9, atol=1e-12)


def test_dgk_iteration_runs_and_keeps_the_best_iterate():
    from tests.test_dkit import distillation_plant
    blk = [[-1, 0], [-1, 0], [2, 2]]
    omega = np.logspace(-3, 2, 25)
    res = dgk_iteration(distillation_plant(), blk, 2, 2, omega, iterations=1, fit_order=1,
                        hinf_omega=np.logspace(-4, 3, 120))
    assert len(res.records) == 2 and res.best_iteration in (0, 1)
    assert res.mu_peak == min(r.mu_peak for r in res.records)
    # the recorded peak is the mixed μ upper bound of the unscaled closed loop on the (extended) grid
    cl = lower_lft(distillation_plant(), res.controller)
    assert np.all(np.linalg.eigvals(cl.A).real < 0)
    mu = mu_upper(frequency_response(cl, res.omega), blk).value
    assert float(np.max(mu)) == pytest.approx(res.mu_peak, rel=1e-6)
    assert res.omega.min() < omega.min() and res.omega.max() > omega.max()


# ------------------------------------------------------------------ direct descent (mubounds.synthesis.direct)

def test_fixed_scaling_bound_is_the_lmi_bound_at_its_scalings():
    from mubounds.synthesis import direct as dr
    s, H = _stack(6)
    ub = mu_upper(H, BLK)
    beta = dr.fixed_scaling_bound(H, *dr._stack_scalings(ub, s.p, s.m))
    np.testing.assert_allclose(beta, ub.value, rtol=1e-7)
    lp, h = dr._block_scalings(ub, s)
    lam = dr._JointBound(s)(H, lp, h, 1)[0][:, -1]
    np.testing.assert_allclose(np.sqrt(lam), ub.value, rtol=1e-7)
    # any other scalings still bound μ (the surrogate is an upper bound everywhere)
    rng = np.random.default_rng(0)
    lp2, h2 = lp + rng.standard_normal(lp.shape), h + rng.standard_normal(h.shape)
    lp2[:, -1] = 0
    assert np.all(np.sqrt(dr._JointBound(s)(H, lp2, h2, 1)[0][:, -1]) >= ub.value * (1 - 1e-7))


def test_descent_gradients_match_finite_differences():
    import control
    import math
    from mubounds.synthesis import direct as dr
    s = as_structure([[-1, 0], [1, 1], [2, 2]])
    rng = np.random.default_rng(3)
    np.random.seed(3)  # control.rss draws from numpy's global generator
    P = control.rss(4, s.p + 2, s.m + 1)
    ak, bk = -np.diag([1.0, 3.0]) + 0.3 * rng.standard_normal((2, 2)), rng.standard_normal((2, 2))
    ck, dk = rng.standard_normal((1, 2)), rng.standard_normal((1, 2))
    om = np.logspace(-1, 1, 5)
    loop = dr._Loop(P, 2, 1, om)
    jb = dr._JointBound(s)
    M = loop.response(ak, bk, ck, dk)
    lp, h = dr._block_scalings(mu_upper(M, s), s)
    lp, h = lp + 0.2 * rng.standard_normal(lp.shape), h + 0.2 * rng.standard_normal(h.shape)
    lp[:, -1] = 0
    q = 20.0

    def f(mats, lp, h, grad=False):
        M, L, R, PB = loop.response(*mats, parts=True)
        lam, x, v, Mv, pb = jb(M, lp, h, 3)
        lb = 0.5 * np.log(np.maximum(lam, 1e-300))
        e = np.exp(q * (lb - lb.max()))
        val = lb.max() + math.log(e.sum()) / q
        if not grad:
            return val
        c = (e / e.sum()) / lam
        X = (x * c[:, None, :]) @ v.conj().transpose(0, 2, 1)
        return loop.gradient(X, L, R, PB, mats[0], mats[1], mats[2], np.ones(om.size)), \
            jb.scaling_gradient(c, lam, v, Mv, pb, h)

    mats = [ak, bk, ck, dk]
    gk, (gs, gh) = f(mats, lp, h, grad=True)
    eps = 1e-6
    for i in range(4):
        for idx in np.ndindex(mats[i].shape):
            mp = [m.copy() for m in mats]
            mm = [m.copy() for m in mats]
            mp[i][idx] += eps
            mm[i][idx] -= eps
            assert gk[i][idx] == pytest.approx((f(mp, lp, h) - f(mm, lp, h)) / (2 * eps), rel=1e-4, abs=1e-7)
    for arr, g in ((lp, gs), (h, gh)):
        for idx in [(0, 0), (2, 1), (4, 0)]:
            a2, a3 = arr.copy(), arr.copy()
            a2[idx] += eps
            a3[idx] -= eps
            args = (lambda a: (a, h)) if arr is lp else (lambda a: (lp, a))
            num = (f(mats, *args(a2)) - f(mats, *args(a3))) / (2 * eps)
            assert g[idx] == pytest.approx(num, rel=1e-4, abs=1e-7)


@pytest.mark.parametrize("joint", [False, True])
def test_mixed_mu_descent_lowers_the_grid_peak(joint):
    from mubounds.synthesis.hinf import hinfsyn_bisect
    from mubounds.synthesis import mixed_mu_descent
    from tests.test_dkit import distillation_plant
    blk = [[-1, 0], [-1, 0], [2, 2]]
    P = distillation_plant()
    K0 = hinfsyn_bisect(P, 2, 2, gmin=0, gmax=50, tol=0.5).controller
    omega = np.r_[0.0, np.logspace(-3, 2, 30)]
    res = mixed_mu_descent(P, blk, 2, 2, K0, omega, iterations=3, inner_iterations=15, joint=joint)
    assert res.peak < res.initial_peak and any(r.accepted for r in res.records)
    cl = lower_lft(P, res.controller)
    assert np.all(np.linalg.eigvals(cl.A).real < 0)
    mu = mu_upper(frequency_response(cl, omega), blk).value
    assert float(np.max(mu)) == pytest.approx(res.peak, rel=1e-6)
    assert res.controller.nstates == K0.nstates


# ------------------------------------------------------------------ trust-region minimax (mubounds.synthesis.minimax)

def _loop_point(seed=3):
    from mubounds.synthesis.direct import _Loop
    from mubounds.synthesis.hinf import hinfsyn_bisect
    from tests.test_dkit import distillation_plant
    P = distillation_plant()
    K = hinfsyn_bisect(P, 2, 2, gmin=0, gmax=50, tol=0.5).controller
    om = np.array([0.0, 0.05, 0.7])
    return P, K, _Loop(P, 2, 2, om), om


def test_cluster_model_is_the_first_order_change_of_the_top_eigenvalues():
    """λ_max(Λ + H(dΘ, ds, dh)) of the full cluster equals the perturbed top eigenvalue of the D,G pencil to
    second order in the step (controller entries and scalings, checked separately)."""
    from mubounds.synthesis.direct import _block_scalings, _JointBound
    from mubounds.synthesis.minimax import cluster_model
    blk = [[-1, 0], [-1, 0], [2, 2]]
    s = as_structure(blk)
    P, K, loop, om = _loop_point()
    n = K.nstates
    A, B, C, D = (np.array(X, float) for X in (K.A, K.B, K.C, K.D))
    M, L, R, PhiB = loop.response(A, B, C, D, parts=True)
    CPhi = np.linalg.solve((loop.jw[:, None, None] * np.eye(n) - A[None]).transpose(0, 2, 1),
                           np.broadcast_to(C.T, (om.size, n, 2)).astype(complex)).transpose(0, 2, 1)
    lp, h = _block_scalings(mu_upper(M, s), s)
    rng = np.random.default_rng(0)
    # away from the LMI optimum (where the top eigenvalue is stationary in the scalings)
    lp, h = lp + 0.2 * rng.standard_normal(lp.shape), h + 0.2 * rng.standard_normal(h.shape)
    lp[:, -1] = 0.0
    jb = _JointBound(s)
    Th = np.block([[A, B], [C, D]])
    real = [i for i, b in enumerate(s.blocks) if b.is_real]
    for k in range(om.size):
        lam, HK, HS = cluster_model(s, M[k], L[k], R[k], PhiB[k], CPhi[k], lp[k], h[k], s.m)
        top = jb(M[k:k + 1], lp[k:k + 1], h[k:k + 1], 1)[0][0, -1]
        assert lam[0] == pytest.approx(top, rel=1e-12)
        dT = rng.standard_normal(Th.shape) * (np.abs(Th) + 1e-3)
        ds = rng.standard_normal(HS.shape[-1])
        errs = {"K": [], "S": []}
        for eps in (1e-4, 1e-5):
            T2 = Th + eps * dT
            M2 = loop.response(T2[:n, :n], T2[:n, n:], T2[n:, :n], T2[n:, n:])
            exact = jb(M2[k:k + 1], lp[k:k + 1], h[k:k + 1], 1)[0][0, -1] - top
            model = np.linalg.eigvalsh(np.diag(lam) + eps * np.einsum("pqab,ab->pq", HK, dT))[-1] - top
            errs["K"].append((abs(model - exact), abs(exact)))
            lp2, h2 = lp[k].copy(), h[k].copy()
            lp2[:len(s) - 1] += eps * ds[:len(s) - 1]
            h2[real] += eps * ds[len(s) - 1:]
            exact = jb(M[k:k + 1], lp2[None], h2[None], 1)[0][0, -1] - top
            model = np.linalg.eigvalsh(np.diag(lam) + eps * (HS @ ds))[-1] - top
            errs["S"].append((abs(model - exact), abs(exact)))
        for (e1, x1), (e2, x2) in errs.values():
            # first order: the model's error falls like eps² (here ×100 per decade), the change like eps
            assert e2 <= 1e-2 * x2 + 1e-12 and (e2 <= 0.05 * e1 or e2 <= 1e-12)


def test_minimax_synthesis_beats_complex_dk_against_real_gain_uncertainty():
    """Distillation column with its input gains taken as *real*: the complex D-K controller's mixed μ is
    ≥ its certified lower bound (≈ 1.042); the minimax synthesis from it has a whole-axis certified upper
    bound below that (≈ 0.98): a proven gain of the real structure in the synthesis, not a bound artefact."""
    from mubounds import mu_peak
    from mubounds.synthesis import dk_iteration
    from mubounds.synthesis.minimax import mixed_mu_minimax
    from tests.test_dkit import DIST_BLK, distillation_plant
    blk = [[-1, 0], [-1, 0], [2, 2]]
    P = distillation_plant()
    K0 = dk_iteration(P, DIST_BLK, 2, 2, np.logspace(-4, 2, 30), iterations=2, fit_orders=(0, 1, 2, 3),
                      verbose=False).controller
    before = mu_peak(lower_lft(P, K0), blk)
    om = np.r_[0.0, np.logspace(-4, 2, 40)]
    res = mixed_mu_minimax(P, blk, 2, 2, K0, om, iterations=8)
    assert res.controller.nstates == K0.nstates
    assert np.all(np.linalg.eigvals(lower_lft(P, res.controller).A).real < 0)
    assert [r.peak for r in res.records if r.accepted] == sorted(
        [r.peak for r in res.records if r.accepted], reverse=True)
    grid = mu_upper(frequency_response(lower_lft(P, res.controller), om), blk).value
    assert float(np.max(grid)) == pytest.approx(res.peak, rel=1e-6)
    after = mu_peak(lower_lft(P, res.controller), blk)
    assert before.complete and after.complete
    assert after.upper < before.lower - 0.03
    assert after.lower <= after.upper


def test_minimax_input_checks():
    from mubounds.errors import MuInputError
    from mubounds.synthesis.minimax import mixed_mu_minimax
    from tests.test_dkit import distillation_plant
    P = distillation_plant()
    K0 = control_static_gain()
    om = np.logspace(-2, 1, 5)
    with pytest.raises(MuInputError, match="blk"):
        mixed_mu_minimax(P, [[-1, 0], [2, 2]], 2, 2, K0, om)
    with pytest.raises(MuInputError, match="iterations"):
        mixed_mu_minimax(P, [[-1, 0], [-1, 0], [2, 2]], 2, 2, K0, om, iterations=0)
    with pytest.raises(MuInputError, match="omega"):
        mixed_mu_minimax(P, [[-1, 0], [-1, 0], [2, 2]], 2, 2, K0, [-1.0])
    with pytest.raises(MuInputError, match="stabilise"):
        mixed_mu_minimax(P, [[-1, 0], [-1, 0], [2, 2]], 2, 2, K0, om)


def control_static_gain():
    import control
    return control.ss([], [], [], -np.eye(2))    # positive feedback of the error: unstable loop


def test_minimax_keeps_constraints():
    """A constraint given both as a test and linearised (here: the feedthrough entry D_K[0, 0] may not rise)
    holds for the returned controller, and the candidates were tested against it."""
    from mubounds.synthesis.hinf import hinfsyn_bisect
    from mubounds.synthesis.minimax import mixed_mu_minimax
    from tests.test_dkit import distillation_plant
    blk = [[-1, 0], [-1, 0], [2, 2]]
    P = distillation_plant()
    K0 = hinfsyn_bisect(P, 2, 2, gmin=0, gmax=50, tol=0.5).controller
    n = K0.nstates
    limit = float(np.asarray(K0.D)[0, 0])

    def lin(K):
        G = np.zeros((1, n + 2, n + 2))
        G[0, n, n] = 1.0
        return np.array([float(np.asarray(K.D)[0, 0]) - limit]), G

    seen = []

    def ok(K):
        seen.append(float(np.asarray(K.D)[0, 0]))
        return seen[-1] <= limit + 1e-9

    om = np.r_[0.0, np.logspace(-3, 2, 25)]
    res = mixed_mu_minimax(P, blk, 2, 2, K0, om, iterations=4, constraint=ok, linear_constraints=lin)
    assert res.peak < res.initial_peak
    assert float(np.asarray(res.controller.D)[0, 0]) <= limit + 1e-9 and len(seen) >= 2
