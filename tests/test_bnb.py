"""Branch and bound on the real parameters (mubounds.bnb): the shifted problem, exact μ by enumeration,
the partition certificate and its re-check."""

import dataclasses
import itertools

import numpy as np
import pytest

from mubounds import MuInputError, MuTypeError, mu_lower, mu_upper
from mubounds.bnb import Box, Status, mu_bnb, shifted, to_delta
from mubounds.structure import BlockStructure

from conftest import crandn
from test_lower import exact_real_mu_2, exact_real_mu_real_matrix


def _random_delta_hat(rng, s):
    parts = []
    for b in s.blocks:
        if b.is_real:
            parts.append(rng.uniform(-1, 1))
        elif b.kind == "complex":
            parts.append(np.exp(2j * np.pi * rng.uniform()) * rng.uniform())
        else:
            D = crandn(rng, b.rows, b.cols)
            parts.append(D / np.linalg.norm(D, 2) * rng.uniform())
    return s.assemble(parts)


@pytest.mark.parametrize("blk", [[[-1, 0], [-1, 0], [-1, 0]], [[-1, 0], [1, 1], [-2, 0], [2, 3]]])
def test_shifted_problem_factorises_the_determinant(rng, blk):
    # det(I − MΔ) = det(I − M D_c)·det(I − M̂Δ̂) for Δ = D_c + SΔ̂: the identity every leaf rests on
    s = BlockStructure.from_rows(blk)
    nr = sum(b.is_real for b in s.blocks)
    for _ in range(20):
        M = crandn(rng, s.p, s.m)
        box = Box(rng.uniform(-1, 1, nr), rng.uniform(0.05, 1, nr))
        kappa = rng.uniform(0.1, 2)
        Mh, cond = shifted(M, s, box, kappa)
        assert np.isfinite(cond)
        Dh = _random_delta_hat(rng, s)
        D = to_delta(s, box, kappa, Dh)
        assert s.contains(D)
        lhs = np.linalg.det(np.eye(s.p) - M @ D)
        rhs = np.linalg.det(np.eye(s.p) - M @ to_delta(s, box, kappa, 0 * Dh)) * np.linalg.det(np.eye(s.p) - Mh @ Dh)
        assert lhs == pytest.approx(rhs, rel=1e-9, abs=1e-12)
        # the real parts of Δ lie in the box, the complex blocks within κ
        for k, i in enumerate([i for i, b in enumerate(s.blocks) if b.is_real]):
            d = D[s.w_slice(i), s.z_slice(i)][0, 0].real
            assert box.center[k] - box.radius[k] - 1e-12 <= d <= box.center[k] + box.radius[k] + 1e-12
        for i, b in enumerate(s.blocks):
            if not b.is_real:
                assert np.linalg.norm(D[s.w_slice(i), s.z_slice(i)], 2) <= kappa * (1 + 1e-12)


def _check(M, blk, exact, rtol=0.01):
    r = mu_bnb(M, blk, rtol=rtol, max_nodes=3000, time_limit=None)
    chk = r.verify()
    assert chk.ok, chk.reason
    assert r.witness.verify()
    assert r.lower <= exact * (1 + 1e-7)
    assert r.upper >= exact * (1 - 1e-7)
    assert r.upper <= r.root.value * (1 + 1e-12)
    if exact > 0:
        assert r.status in (Status.CONVERGED, Status.ROOT)
        assert r.upper <= exact * (1 + rtol) and r.lower >= exact * (1 - rtol)
        assert r.gap <= rtol
    return r


@pytest.mark.parametrize("n", [2, 3, 4])
def test_real_matrices_match_the_vertex_enumeration(n):
    # real M, real scalars: μ is the largest real eigenvalue of diag(σ)M over the 2^n vertices
    rng = np.random.default_rng(100 + n)
    for _ in range(6):
        M = rng.standard_normal((n, n))
        _check(M, [[-1, 0]] * n, exact_real_mu_real_matrix(M))


def test_complex_two_parameter_problems_match_the_closed_form():
    rng = np.random.default_rng(7)
    for _ in range(10):
        M = crandn(rng, 2, 2)
        _check(M, [[-1, 0]] * 2, exact_real_mu_2(M))


def test_mixed_bounds_are_ordered_and_certified(rng):
    blk = [[-1, 0], [-1, 0], [1, 1]]
    for _ in range(4):
        M = crandn(rng, 3, 3)
        r = mu_bnb(M, blk, rtol=0.02, max_nodes=300)
        assert r.verify().ok
        assert r.lower <= r.upper <= r.root.value * (1 + 1e-12)
        assert r.lower >= mu_lower(M, blk).value * (1 - 1e-12)


def test_node_limit_returns_valid_bounds(rng):
    M = crandn(rng, 4, 4)
    r = mu_bnb(M, [[-1, 0]] * 4, rtol=1e-6, max_nodes=3)
    # the root's gap is far above 1e-6 (this draw: ~97 %), so the cap is what stops the search
    assert r.status is Status.NODE_LIMIT and r.nodes <= 3 and r.gap > 1e-6
    assert r.verify().ok
    assert r.lower <= r.upper


def test_verify_rejects_a_broken_partition():
    rng = np.random.default_rng(3)
    for _ in range(20):   # the first complex 2-parameter problem whose LMI bound is conservative
        M = crandn(rng, 2, 2)
        r = mu_bnb(M, [[-1, 0]] * 2, rtol=1e-3, max_nodes=500)
        if r.leaves:
            break
    assert r.leaves and r.verify().ok
    assert not dataclasses.replace(r, leaves=r.leaves[1:]).verify()          # a hole in the cover
    assert not dataclasses.replace(r, upper=r.upper * 0.9).verify()           # a claim below the leaves
    safe = [j for j, lf in enumerate(r.leaves) if lf.kind == "safe"]
    lf = r.leaves[safe[0]]
    moved = dataclasses.replace(lf, kappa=lf.kappa, box=Box(lf.box.center + 0.1, lf.box.radius))
    assert not dataclasses.replace(r, leaves=r.leaves[:safe[0]] + (moved,) + r.leaves[safe[0] + 1:]).verify()


def test_complex_structures_return_the_root_bound(rng):
    M = crandn(rng, 3, 3)
    r = mu_bnb(M, [[1, 1]] * 3)
    assert r.status is Status.NO_REAL
    assert r.upper == mu_upper(M, [[1, 1]] * 3).value and r.verify()


def test_goal_is_enough(rng):
    M = np.random.default_rng(11).standard_normal((4, 4))
    exact = exact_real_mu_real_matrix(M)
    r = mu_bnb(M, [[-1, 0]] * 4, rtol=1e-4, goal=exact * 1.05)
    assert r.verify() and r.upper <= max(exact * 1.05, r.lower * (1 + 1e-4)) * (1 + 1e-9)


@pytest.mark.parametrize("kw, words", [({"rtol": 0}, "rtol"), ({"max_nodes": 0}, "max_nodes"),
                                       ({"goal": -1.0}, "goal"), ({"time_limit": -1}, "time_limit")])
def test_bad_options_name_the_argument(kw, words):
    with pytest.raises(MuInputError, match=words):
        mu_bnb(np.eye(2), [[-1, 0]] * 2, **kw)


def test_bad_types_name_the_argument():
    with pytest.raises(MuTypeError, match="lower"):
        mu_bnb(np.eye(2), [[-1, 0]] * 2, lower=0.5)
    with pytest.raises(MuInputError, match="one p×m matrix"):
        mu_bnb(np.stack([np.eye(2)] * 2), [[-1, 0]] * 2)


def test_bnb_at_a_sweeps_peak_tightens_it():
    import control
    from mubounds import mu_sweep
    from mubounds.bnb import bnb_at_peak
    rng = np.random.default_rng(4)
    A = np.array([[-0.3, 2.0, 0.0], [-2.0, -0.3, 0.5], [0.0, -0.5, -1.0]])
    G = control.ss(A, rng.standard_normal((3, 2)), rng.standard_normal((2, 3)), 0.2 * rng.standard_normal((2, 2)))
    blk = [[-1, 0]] * 2
    sw = mu_sweep(G, blk, np.logspace(-1, 1, 30), executor="serial")
    pk = bnb_at_peak(G, blk, sw, rtol=0.01, max_nodes=300)
    assert pk.verify()
    assert sw.peak_lower <= pk.lower <= pk.upper <= sw.peak * (1 + 1e-12)
    assert pk.gap <= sw.peak / sw.peak_lower - 1 + 1e-12
    assert pk.gap <= 0.01 < sw.peak / sw.peak_lower - 1     # 16.7% before


def test_bnb_at_peak_takes_extra_points_known_lower_bounds_and_a_budget():
    import control
    from mubounds import frequency_response, mu_sweep
    from mubounds.bnb import bnb_at_peak
    rng = np.random.default_rng(4)
    A = np.array([[-0.3, 2.0, 0.0], [-2.0, -0.3, 0.5], [0.0, -0.5, -1.0]])
    G = control.ss(A, rng.standard_normal((3, 2)), rng.standard_normal((2, 3)), 0.2 * rng.standard_normal((2, 2)))
    blk = [[-1, 0]] * 2
    sw = mu_sweep(G, blk, np.logspace(-1, 1, 30), executor="serial")
    H0 = frequency_response(G, [0.0])[0]
    dc_up, dc_lo = mu_upper(H0, blk).value, mu_lower(H0, blk).value
    pk = bnb_at_peak(G, blk, sw, rtol=0.01, max_nodes=300, extra={0.0: dc_up}, known_lower=(dc_lo, 0.0))
    assert pk.verify() and pk.lower >= max(dc_lo, sw.peak_lower)
    assert pk.upper >= min(dc_up, pk.points[0.0].upper if 0.0 in pk.points else dc_up) * (1 - 1e-12)
    # no time: nothing branched, the sweep's (and the extra point's) bounds come back unchanged
    none = bnb_at_peak(G, blk, sw, rtol=0.01, time_budget=0.0, extra={0.0: dc_up})
    assert not none.points and none.upper == max(sw.peak, dc_up, float(np.max(sw.upper)))


def test_bnb_at_peak_node_budget_is_shared_and_deterministic():
    """A node budget caps the leaf problems of the whole call, and the result repeats exactly (a time budget
    would depend on the machine's load)."""
    import control
    from mubounds import mu_sweep
    from mubounds.bnb import bnb_at_peak
    rng = np.random.default_rng(4)
    A = np.array([[-0.3, 2.0, 0.0], [-2.0, -0.3, 0.5], [0.0, -0.5, -1.0]])
    G = control.ss(A, rng.standard_normal((3, 2)), rng.standard_normal((2, 3)), 0.2 * rng.standard_normal((2, 2)))
    blk = [[-1, 0]] * 2
    sw = mu_sweep(G, blk, np.logspace(-1, 1, 30), executor="serial")
    full = bnb_at_peak(G, blk, sw, rtol=1e-4, max_nodes=200, time_limit=None)
    used = sum(r.nodes for r in full.points.values())
    budget = max(1, used // 3)
    a = bnb_at_peak(G, blk, sw, rtol=1e-4, max_nodes=200, time_limit=None, node_budget=budget)
    b = bnb_at_peak(G, blk, sw, rtol=1e-4, max_nodes=200, time_limit=None, node_budget=budget)
    assert sum(r.nodes for r in a.points.values()) <= budget < used
    assert (a.upper, a.lower, sorted(a.points)) == (b.upper, b.lower, sorted(b.points))
    assert a.verify() and full.upper <= a.upper * (1 + 1e-12) and a.lower <= full.upper * (1 + 1e-12)
    with pytest.raises(Exception, match="node_budget"):
        bnb_at_peak(G, blk, sw, node_budget=0)
