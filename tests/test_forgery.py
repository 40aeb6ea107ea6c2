"""Forged results are rejected: for every result type, its headline numbers edited, a foreign witness or
certificate put in, a point or cell dropped — and ``verify()`` must say no. (Whole-axis certificates:
tests/test_axis_forgery.py; sampled-data certificates: tests/test_sampled_robust.py.)"""

import dataclasses

import control
import numpy as np
import pytest

from mubounds import mu_lower, mu_sweep, mu_upper
from mubounds.bnb import mu_bnb

from conftest import crandn

MIXED = [[-1, 0], [-1, 0], [1, 1], [2, 2]]


def _matrix(rng):
    return crandn(rng, 5, 5)


def test_upper_bound_forgeries(rng):
    M, M2 = _matrix(rng), _matrix(rng)
    up = mu_upper(M, MIXED)
    assert up.verify()
    lowered = dataclasses.replace(up, value=up.value * 0.99)
    assert not lowered.verify()
    other = mu_upper(M2, MIXED)
    foreign = dataclasses.replace(up, scalings=other.scalings)   # another matrix's scalings at this value
    assert not foreign.verify() or other.value <= up.value * (1 + 1e-9)
    swapped = dataclasses.replace(up, matrix=2.0 * M)              # the certificate is of M, not 2M
    assert not swapped.verify()
    # a complex structure's certificate may not carry G (the theorem needs real blocks for it)
    cpx = mu_upper(M, [[1, 1]] * 5)
    g = np.zeros((5, 5), complex)
    g[0, 0] = 1e3
    assert not dataclasses.replace(cpx, scalings=dataclasses.replace(cpx.scalings, g=g)).verify()


def test_lower_bound_forgeries(rng):
    M, M2 = _matrix(rng), _matrix(rng)
    lo = mu_lower(M, MIXED)
    assert lo.value > 0 and lo.verify()
    assert not dataclasses.replace(lo, value=lo.value * 1.01).verify()         # lower raised
    lo2 = mu_lower(M2, MIXED)
    assert not dataclasses.replace(lo, delta=lo2.delta, value=lo2.value).verify()   # a foreign witness
    unstructured = lo.delta.copy()
    unstructured[0, 1] = 1e-3 / lo.value                                      # off the block diagonal
    assert not dataclasses.replace(lo, delta=unstructured).verify()
    # a witness scaled by 1e8 with its value divided by 1e8 (|det(I − MΔ)| far from 0): the scale-free test
    assert not dataclasses.replace(lo, delta=lo.delta * 1e-8, value=lo.value * 1e8).verify()


def test_bound_stack_forgeries(rng):
    Ms = np.stack([_matrix(rng) for _ in range(4)])
    st = mu_upper(Ms, MIXED)
    assert st.verify()
    pts = list(st.points)
    pts[2] = dataclasses.replace(pts[2], value=pts[2].value * 0.98)
    assert not dataclasses.replace(st, points=tuple(pts)).verify()


def _system(seed=3):
    np.random.seed(seed)  # control.rss draws from numpy's global generator
    return control.rss(5, 6, 6)


def test_sweep_result_forgeries():
    sys = _system()
    blk = [[-1, 0], [1, 1], [2, 2], [2, 2]]
    r = mu_sweep(sys, blk, np.logspace(-1, 1, 12), executor="serial")
    assert r.verify() and r.verify(sys)
    up = r.upper.copy()
    up[4] *= 0.9
    assert not dataclasses.replace(r, upper=up).verify()                       # a grid bound edited
    lo = r.lower.copy()
    lo[4] = lo[4] * 1.1 + 1e-3
    assert not dataclasses.replace(r, lower=lo).verify()
    assert not dataclasses.replace(r, peak=r.peak * 0.9).verify()              # the headline peak lowered
    assert not dataclasses.replace(r, peak_lower=r.peak_lower * 1.1).verify()
    assert not dataclasses.replace(r, upper_points=r.upper_points[:-1]).verify()   # a point dropped
    # certificates of another system's M: each checks on its own, but not as this system's sweep
    other = mu_sweep(_system(4), blk, np.logspace(-1, 1, 12), executor="serial")
    assert other.verify() and not other.verify(sys)
    shifted = dataclasses.replace(r, omega=r.omega * 1.5)                     # the grid relabelled
    assert shifted.verify() and not shifted.verify(sys)


def test_branch_and_bound_forgeries(rng):
    M = crandn(rng, 4, 4)
    blk = [[-1, 0]] * 3 + [[1, 1]]
    r = mu_bnb(M, blk, rtol=0.02, max_nodes=300)
    assert r.verify()
    assert not dataclasses.replace(r, lower=r.lower * 1.05).verify()           # lower raised
    assert not dataclasses.replace(r, upper=r.upper * 0.95).verify()           # upper lowered
    if len(r.leaves) > 1:
        assert not dataclasses.replace(r, leaves=r.leaves[1:]).verify()        # a cell dropped
    other = mu_bnb(crandn(rng, 4, 4), blk, rtol=0.02, max_nodes=300)
    assert not dataclasses.replace(r, witness=other.witness, lower=other.witness.value).verify()


def test_peak_branch_and_bound_forgeries():
    from mubounds.bnb import bnb_at_peak

    np.random.seed(7)  # control.rss draws from numpy's global generator
    sys = control.rss(5, 4, 4)
    blk = [[-1, 0]] * 4          # real scalars: the sweep's bounds leave a gap for branch and bound to close
    sw = mu_sweep(sys, blk, np.logspace(-1, 1, 10), executor="serial")
    pk = bnb_at_peak(sys, blk, sw, rtol=0.01, max_nodes=200, max_points=2)
    assert pk.points and pk.verify() and pk.verify(sw)
    assert not dataclasses.replace(pk, upper=pk.upper * 0.9).verify(sw)          # below a grid bound
    assert not dataclasses.replace(pk, lower=pk.upper * 1.01).verify()           # lower above upper
    assert not dataclasses.replace(pk, lower=pk.lower * 1.05, gap=pk.upper / (pk.lower * 1.05) - 1).verify(sw)
    assert not dataclasses.replace(pk, gap=pk.gap / 2).verify()
    w0, r0 = next(iter(pk.points.items()))
    forged = dataclasses.replace(r0, lower=r0.lower * 1.05)
    assert not dataclasses.replace(pk, points={**pk.points, w0: forged}).verify()


def test_worst_case_performance_forgeries():
    from mubounds.wcperf import worst_case_performance

    np.random.seed(11)
    sys = control.rss(4, 3, 3)
    sys = control.ss(sys.A, sys.B, 0.3 * sys.C, 0.3 * sys.D)
    wc = worst_case_performance(sys, 2, np.r_[0.0, np.logspace(-1, 1, 12)], [0.0, 0.2, 0.4], tighten=[0.4])
    assert np.all(np.isfinite(wc.upper)) and wc.verify()
    up = wc.upper.copy()
    up[1] *= 0.9
    assert not dataclasses.replace(wc, upper=up).verify()                       # a headline upper lowered
    up = wc.upper.copy()
    up[2] *= 0.9
    assert not dataclasses.replace(wc, upper=up).verify()                       # the branched α's too
    lo = wc.lower.copy()
    lo[1] *= 1.1
    assert not dataclasses.replace(wc, lower=lo).verify()                       # a lower raised
    d = wc.deltas.copy()
    d[1] *= 3.0                                                                 # δ outside its box
    assert not dataclasses.replace(wc, deltas=d).verify()
    assert not dataclasses.replace(wc, grid_certificates={}).verify()           # certificates dropped


def test_a_non_hermitian_g_cannot_certify_a_bound_below_mu():
    """For a real δ the G term vanishes only when G is Hermitian: with M = [[2]] (μ = 2 for one real scalar)
    G = 10j would make Mᴴ P M + j(Mᴴ G − Gᴴ M) = 4 − 40 < 0, "certifying" a bound near 0. The checker refuses."""
    from mubounds.certificate import Scalings, check_upper_certificate
    from mubounds import as_structure

    M = np.array([[2.0 + 0j]])
    s = as_structure([[-1, 0]])
    forged = Scalings(np.eye(1, dtype=complex), np.eye(1, dtype=complex), np.array([[10j]]))
    assert not check_upper_certificate(M, s, forged, 1e-3)
    assert mu_lower(M, [[-1, 0]]).value == pytest.approx(2.0)
    honest = mu_upper(M, [[-1, 0]])
    assert not dataclasses.replace(honest, scalings=forged, value=1e-3).verify()


def _similarity_scalings(M):
    """``P = TᴴT`` with ``T = V⁻¹`` (eigenvectors): ``σ̄(T M T⁻¹) = ρ(M)``, the bound of an unstructured
    similarity, below μ whenever the structure does not allow it."""
    _, V = np.linalg.eig(M)
    T = np.linalg.inv(V)
    return T.conj().T @ T


@pytest.mark.parametrize("blk, what", [([[3, 3]], "a full block's scaling that is not d·I"),
                                       ([[1, 1]] * 3, "a P that is not block diagonal")])
def test_scalings_that_do_not_commute_with_delta_are_refused(rng, blk, what):
    """An unstructured similarity gets σ̄ down to ρ(M) < μ: the structure checks must refuse it."""
    from mubounds.certificate import Scalings, check_upper_certificate
    from mubounds import as_structure

    M = crandn(rng, 3, 3)
    lo = mu_lower(M, blk)
    rho = float(np.abs(np.linalg.eigvals(M)).max())
    assert lo.verify() and rho < 0.95 * lo.value, what      # the forged value is provably below μ
    P = _similarity_scalings(M)
    forged = Scalings(P, P, None)
    assert not check_upper_certificate(M, as_structure(blk), forged, rho * 1.001), what


def test_a_repeated_scalar_needs_the_same_scaling_on_both_sides():
    """δI₂ (complex) on M = 2I has μ = 2; P_z = I, P_w = 4I would certify 1."""
    from mubounds.certificate import Scalings, check_upper_certificate
    from mubounds import as_structure

    M = 2.0 * np.eye(2, dtype=complex)
    forged = Scalings(np.eye(2, dtype=complex), 4.0 * np.eye(2, dtype=complex), None)
    assert not check_upper_certificate(M, as_structure([[2, 0]]), forged, 1.0001)
    assert mu_lower(M, [[2, 0]]).value == pytest.approx(2.0)


def test_a_full_block_needs_d_times_identity_on_each_side(rng):
    """One full block: μ = σ̄(M). P_z = diag(0.01, 1, 1) with P_w = I (no common d·I) would certify σ̄(D_z M) <
    σ̄(M); and P_w non-scalar with P_z = I likewise: both refused."""
    from mubounds.certificate import Scalings, check_upper_certificate
    from mubounds import as_structure

    M = crandn(rng, 3, 3)
    s = as_structure([[3, 3]])
    mu = float(np.linalg.norm(M, 2))
    Dz = np.diag([0.1, 1.0, 1.0]).astype(complex)
    low = float(np.linalg.norm(Dz @ M, 2))
    assert low < 0.99 * mu
    assert not check_upper_certificate(M, s, Scalings(Dz @ Dz, np.eye(3, dtype=complex), None), low * 1.001)
    # P_z's (0, 0) entry equal to P_w = I's d: only the check of P_z itself can refuse it
    Dz1 = np.diag([1.0, 0.1, 0.1]).astype(complex)
    low1 = float(np.linalg.norm(Dz1 @ M, 2))
    assert low1 < 0.99 * mu
    assert not check_upper_certificate(M, s, Scalings(Dz1 @ Dz1, np.eye(3, dtype=complex), None), low1 * 1.001)
    Dw = np.diag([10.0, 1.0, 1.0]).astype(complex)
    low2 = float(np.linalg.norm(M @ np.linalg.inv(Dw), 2))
    assert low2 < 0.99 * mu
    assert not check_upper_certificate(M, s, Scalings(np.eye(3, dtype=complex), Dw @ Dw, None), low2 * 1.001)


def test_p_z_coupling_blocks_is_refused_even_with_a_block_diagonal_p_w():
    """Two complex scalars on M = [[1, 0], [−1, 0]]: μ = 1 (δ₁ = 1). P_z = [[1, .99], [.99, 1]], P_w = I gives
    Mᴴ P_z M = 0.02 at (1,1), a "bound" of 0.14: refused (P_z must be block diagonal)."""
    from mubounds.certificate import Scalings, check_upper_certificate
    from mubounds import as_structure

    M = np.array([[1.0, 0.0], [-1.0, 0.0]], complex)
    Pz = np.array([[1.0, 0.99], [0.99, 1.0]], complex)
    assert mu_lower(M, [[1, 1]] * 2).value == pytest.approx(1.0)
    assert not check_upper_certificate(M, as_structure([[1, 1]] * 2), Scalings(Pz, np.eye(2, dtype=complex), None), 0.15)


def test_g_on_a_complex_block_cannot_lower_the_bound():
    """A complex scalar on M = [[2j]] has μ = 2; G = −0.99 there would give Mᴴ M + j(MᴴG − GᴴM) = 4 − 3.96, a
    "bound" of 0.2: G belongs to real blocks only."""
    from mubounds.certificate import Scalings, check_upper_certificate, bound_from_scalings
    from mubounds import as_structure

    M = np.array([[2j]])
    forged = Scalings(np.eye(1, dtype=complex), np.eye(1, dtype=complex), np.array([[-0.99 + 0j]]))
    assert bound_from_scalings(M, forged) < 0.25
    assert not check_upper_certificate(M, as_structure([[1, 1]]), forged, 0.25)


def test_a_leaf_relabelled_far_is_refused_by_its_recomputed_margin():
    """A ``"far"`` leaf needs no solve: its margin is its box's distance to the origin. A safe leaf that touches
    the origin relabelled far, its claimed margin kept: every other claim is unchanged, and only comparing the
    claimed margin with the recomputed distance (0) can refuse it."""
    M = crandn(np.random.default_rng(3), 4, 4)
    blk = [[-1, 0]] * 3 + [[1, 1]]
    r = mu_bnb(M, blk, rtol=1e-3, max_nodes=30)
    assert r.verify() and r.leaves
    near = [i for i, lf in enumerate(r.leaves) if lf.box.distance == 0.0]
    assert near
    leaves = list(r.leaves)
    leaves[near[0]] = dataclasses.replace(leaves[near[0]], kind="far", bound=None)
    chk = dataclasses.replace(r, leaves=tuple(leaves)).verify()
    assert not chk and "margin not certified" in chk.reason


def test_forgeries_only_the_finer_checks_refuse():
    """Each forgery keeps every other claim consistent, so that one check alone can refuse it: a branch and bound
    whose leaves claim more margin than their certificates (and upper as much lower); a peak branch and bound
    whose headline is below a tightened point's bound but still above its lower bound; a sweep without lower
    bounds checked against another system (only the upper points' matrices can tell)."""
    from mubounds.bnb import bnb_at_peak

    M = crandn(np.random.default_rng(3), 4, 4)
    blk = [[-1, 0]] * 3 + [[1, 1]]
    r = mu_bnb(M, blk, rtol=1e-3, max_nodes=30)
    assert r.verify() and r.leaves and r.upper > r.lower
    f = 1 + 0.5 * (r.upper / r.lower - 1)          # upper/f stays above lower: only the margins can tell
    leaves = [dataclasses.replace(lf, margin=lf.margin * f) for lf in r.leaves]
    forged = dataclasses.replace(r, leaves=leaves, upper=r.upper / f, gap=(r.upper / f) / r.lower - 1)
    assert not forged.verify()

    np.random.seed(7)
    sys = control.rss(5, 4, 4)
    sw = mu_sweep(sys, [[-1, 0]] * 4, np.logspace(-1, 1, 10), executor="serial")
    pk = bnb_at_peak(sys, [[-1, 0]] * 4, sw, rtol=0.01, max_nodes=200, max_points=2)
    top = max(p.upper for p in pk.points.values())
    if top > pk.lower * 1.002:
        mid = 0.5 * (top + pk.lower)
        assert not dataclasses.replace(pk, upper=mid, gap=mid / pk.lower - 1).verify()

    a = mu_sweep(_system(), [[-1, 0], [1, 1], [2, 2], [2, 2]], np.logspace(-1, 1, 8), lower=False, executor="serial")
    assert a.verify(_system()) and not a.verify(_system(4))
