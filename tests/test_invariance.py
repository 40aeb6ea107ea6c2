"""Invariances of the whole-axis certificate, branch and bound, worst-case performance and the sampled-data
certificates: what the mathematics leaves unchanged must not change the result beyond the method's stated
accuracy, and each run's lower bound must sit below the other run's upper bound (a cross-check of soundness
that needs no reference value)."""

import control
import numpy as np
import pytest

from mubounds import as_structure, mu_peak
from mubounds.bnb import mu_bnb
from mubounds.sampled import sampled_loop, sampled_stability_margin
from mubounds.wcperf import worst_case_performance

from conftest import crandn

BLK = [[-1, 0], [1, 1], [2, 2]]


def _system(seed, n=5):
    s = as_structure(BLK)
    np.random.seed(seed)  # control.rss draws from numpy's global generator
    return control.rss(n, s.p, s.m)


def _io_scaling(d):
    """Diagonal D_z, D_w commuting with BLK (one scalar per block): μ(D_z M D_w⁻¹) = μ(M)."""
    s = as_structure(BLK)
    dz = np.concatenate([np.full(s.z_slice(i).stop - s.z_slice(i).start, d[i]) for i in range(len(BLK))])
    dw = np.concatenate([np.full(s.w_slice(i).stop - s.w_slice(i).start, d[i]) for i in range(len(BLK))])
    return np.diag(dz), np.diag(1 / dw)


def _cross(a, b, rel):
    assert a.lower <= b.upper * (1 + 1e-9) and b.lower <= a.upper * (1 + 1e-9)
    assert b.upper == pytest.approx(a.upper, rel=rel)


@pytest.mark.parametrize("seed", [1, 2])
def test_whole_axis_certificate_is_invariant(seed):
    """State coordinates (A, B, C) → (TAT⁻¹, TB, CT⁻¹), gain α on C and D (μ scales by |α|), and a structured
    I/O scaling: the certified peaks agree within the carving margin (a few eps = 2e-3 of the pointwise
    peak) and every lower bound sits below every upper bound."""
    sys = _system(seed)
    base = mu_peak(sys, BLK)
    assert base.complete and base.verify()
    rng = np.random.default_rng(seed)
    T = np.eye(sys.nstates) + 0.3 * rng.standard_normal((sys.nstates, sys.nstates))
    Ti = np.linalg.inv(T)
    moved = mu_peak(control.ss(T @ sys.A @ Ti, T @ sys.B, sys.C @ Ti, sys.D), BLK)
    assert moved.verify()
    _cross(base, moved, 1e-2)
    alpha = -37.5
    scaled = mu_peak(control.ss(sys.A, sys.B, alpha * sys.C, alpha * sys.D), BLK)
    assert scaled.verify()
    assert scaled.lower <= abs(alpha) * base.upper * (1 + 1e-9) and abs(alpha) * base.lower <= scaled.upper * (1 + 1e-9)
    assert scaled.upper == pytest.approx(abs(alpha) * base.upper, rel=1e-2)
    Dz, Dwi = _io_scaling([3.0, 0.2, 5.0])
    io = mu_peak(control.ss(sys.A, sys.B @ Dwi, Dz @ sys.C, Dz @ sys.D @ Dwi), BLK)
    assert io.verify()
    _cross(base, io, 1e-2)


def test_branch_and_bound_is_invariant(rng):
    """μ(D M D⁻¹) = μ(M) and μ(αM) = |α|μ(M) for mu_bnb: brackets overlap, within their gaps."""
    blk = [[-1, 0]] * 3 + [[1, 1]]
    M = crandn(rng, 4, 4)
    base = mu_bnb(M, blk, rtol=0.01, max_nodes=400, time_limit=None)
    d = np.array([1.0, 30.0, 0.05, 4.0])
    for Mx, f in ((np.diag(d) @ M @ np.diag(1 / d), 1.0), (-250.0 * M, 250.0), (1e-5 * M, 1e-5)):
        r = mu_bnb(Mx, blk, rtol=0.01, max_nodes=400, time_limit=None)
        assert r.verify()
        assert r.lower <= f * base.upper * (1 + 1e-9) and f * base.lower <= r.upper * (1 + 1e-9)
        if r.gap <= 0.01 and base.gap <= 0.01:
            assert r.upper == pytest.approx(f * base.upper, rel=0.021)


def test_worst_case_performance_scales_with_the_performance_channel():
    """Scaling the performance outputs by c scales F_u, hence wc(α), by c; the uncertainty channels' I/O
    scaling (δ_i commute with scalars) leaves it unchanged."""
    np.random.seed(11)
    n_unc = 2
    sys = control.rss(4, n_unc + 1, n_unc + 1)
    sys = control.ss(sys.A, sys.B, 0.3 * sys.C, 0.3 * sys.D)      # a small loop gain: a finite wc on the box
    omega = np.r_[0.0, np.logspace(-1, 1, 15)]
    alphas = [0.0, 0.2, 0.4]
    base = worst_case_performance(sys, n_unc, omega, alphas)
    c = 7.0
    out = np.diag([1.0] * n_unc + [c])
    scaled = worst_case_performance(control.ss(sys.A, sys.B, out @ sys.C, out @ sys.D), n_unc, omega, alphas)
    d = np.diag([4.0, 0.1, 1.0])
    ioscaled = worst_case_performance(control.ss(sys.A, sys.B @ np.linalg.inv(d), d @ sys.C, d @ sys.D @ np.linalg.inv(d)),
                                      n_unc, omega, alphas)
    assert np.all(np.isfinite(base.upper)), base.upper   # the cross-checks below are not vacuous
    for k in range(len(alphas)):
        for r, f in ((scaled, c), (ioscaled, 1.0)):
            if np.isfinite(base.upper[k]) and np.isfinite(r.upper[k]):
                assert r.lower[k] <= f * base.upper[k] * (1 + 1e-6) and f * base.lower[k] <= r.upper[k] * (1 + 1e-6)
    assert base.lower[0] == pytest.approx(base.upper[0], rel=1e-6)   # α = 0: the nominal gain, exact
    assert scaled.upper[0] == pytest.approx(c * base.upper[0], rel=1e-6)


def test_sampled_data_margin_does_not_depend_on_plant_coordinates():
    """The sampled-data loop in other plant coordinates (and with the parameter channels scaled) has the same
    A_cl(δ) up to similarity, so the same α*: each bracket's lower end is below the other's upper end."""
    rng = np.random.default_rng(3)
    n, m = 3, 2
    A = rng.standard_normal((n, n))
    A -= (np.linalg.eigvals(A).real.max() + 0.5) * np.eye(n)
    B = np.hstack([0.5 * rng.standard_normal((n, m)), rng.standard_normal((n, 1))])
    C = np.vstack([0.5 * rng.standard_normal((m, n)), rng.standard_normal((1, n))])
    P = control.ss(A, B, C, np.zeros((m + 1, m + 1)))
    K = control.ss([[0.5]], [[1.0]], [[-0.3]], [[-0.2]], dt=0.1)
    base = sampled_stability_margin(sampled_loop(P, K, m), max_nodes=800)
    T = np.eye(n) + 0.4 * rng.standard_normal((n, n))
    Ti = np.linalg.inv(T)
    s = np.diag([2.0, 0.25, 1.0])          # w_δ → s w_δ, z_δ → s⁻¹ z_δ: δ untouched
    P2 = control.ss(T @ A @ Ti, T @ B @ s, np.linalg.inv(s) @ C @ Ti, np.zeros((m + 1, m + 1)))
    moved = sampled_stability_margin(sampled_loop(P2, K, m), max_nodes=800)
    L1, L2 = sampled_loop(P, K, m), sampled_loop(P2, K, m)
    assert base.verify(L1) and moved.verify(L2)
    assert base.lower <= moved.upper * (1 + 1e-9) and moved.lower <= base.upper * (1 + 1e-9)
    assert np.isfinite(base.upper) and base.lower > 0
    assert moved.upper == pytest.approx(base.upper, rel=1e-6)
