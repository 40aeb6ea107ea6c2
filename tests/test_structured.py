"""The structured interior-point solver (mubounds.upper), the default LMI path of mu_upper.

Cross-checked against the general path (Clarabel, tight tolerance) on seeded random problems of every
structure kind it handles; every result is re-checked from its scalings and, where it claims a gap, from its
dual certificate.
"""

from __future__ import annotations

import warnings

import numpy as np
import pytest

import mubounds.upper._structured as structured
from mubounds import MuSolverWarning, as_structure, mu_upper

from conftest import independent_gap

KINDS = {
    "complex scalars": [[1, 1]] * 4,
    "real scalars": [[-1, 0]] * 3,
    "mixed": [[-1, 0], [-1, 0], [1, 1], [2, 1]],
    "full non-square": [[2, 3], [1, 2], [1, 1]],
}


def _random_stack(rng, blk, n):
    s = as_structure(blk)
    return rng.standard_normal((n, s.p, s.m)) + 1j * rng.standard_normal((n, s.p, s.m))


@pytest.mark.slow
@pytest.mark.parametrize("kind", list(KINDS))
def test_agrees_with_clarabel_on_200_seeded_cases(kind):
    """The LMI optimum two ways: structured (default) and Clarabel's Dinkelbach at rtol 1e-9, ≤ 1e-6 apart.

    The structured bound carries a dual certificate within rtol = 1e-6 of the optimum, so it can exceed the
    tight reference by at most that; Clarabel's iteration stops on progress, not on a certificate, so where
    it stops early the structured bound is the lower one (a lower upper bound is always fine: it is
    re-checked from its scalings)."""
    blk = KINDS[kind]
    rng = np.random.default_rng(sum(map(ord, kind)))
    Ms = _random_stack(rng, blk, 200)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", MuSolverWarning)
        fast = mu_upper(Ms, blk)
        ref = mu_upper(Ms, blk, backend="clarabel", rtol=1e-9)
    certified = np.array([p.value == 0 or (p.gap is not None and p.gap <= 1e-6) for p in fast])
    # within rtol of the reference where certified; elsewhere (an optimum approached only as some d_i → 0,
    # G → ∞) within the gap the result proves
    slack = np.array([1e-6 if c else max(p.gap if p.gap is not None else 1e-3, 1e-6) for c, p in zip(certified, fast)])
    assert np.all(fast.value <= ref.value * (1 + slack) + 1e-12), kind
    # Pure real structures often have their optimum only as some d_i → 0, G → ∞ (no scalings attain it):
    # there a bound within rtol needs ill-conditioned scalings, and the result stops with its gap instead.
    assert certified.mean() >= (0.7 if kind == "real scalars" else 0.95), (kind, certified.mean())
    assert fast.verify()


@pytest.mark.parametrize("kind", list(KINDS))
def test_results_carry_their_certificates(kind, rng):
    blk = KINDS[kind]
    Ms = _random_stack(rng, blk, 12)
    res = mu_upper(Ms, blk)
    for p in res:
        assert p.backend in ("structured", "clarabel") and p.verify()
        assert p.solver_status.startswith("structured: ")
        if p.gap is not None:
            assert independent_gap(p.matrix, blk, p.dual, p.value) == pytest.approx(p.gap, abs=1e-9)  # weak duality, recomputed here
            # within rtol, or the status says why not (a stall: an optimum approached only as G → ∞)
            assert p.gap <= 1e-6 or "general path" in p.solver_status or "no certificate" in p.solver_status
        assert p.value <= mu_upper(p.matrix, blk, method="osborne").value * (1 + 1e-9)


def test_stack_equals_one_point_at_a_time(rng):
    """Batching is only a way of computing: each point of a stack gets the bound it gets alone, up to the
    solver's tolerance (a batched product rounds differently with the batch size, which can move a stopping
    decision: both are within rtol = 1e-6 of the same optimum, so within 2e-6 of each other)."""
    blk = KINDS["mixed"]
    Ms = _random_stack(rng, blk, 8)
    stacked = mu_upper(Ms, blk).value
    alone = np.array([mu_upper(M, blk).value for M in Ms])
    np.testing.assert_allclose(stacked, alone, rtol=2e-6)


def test_homogeneous_and_invariant(rng):
    """μ(αM) = |α|μ(M) (α real with real blocks: a complex α rotates M against the real δ's) and
    μ(DMD⁻¹) = μ(M) for structure-commuting D, through the structured path."""
    blk = KINDS["mixed"]
    s = as_structure(blk)
    M = _random_stack(rng, blk, 1)[0]
    base = mu_upper(M, blk).value
    assert mu_upper(-3 * M, blk).value == pytest.approx(3 * base, rel=2e-6)
    cplx = KINDS["full non-square"]
    Mc = _random_stack(rng, cplx, 1)[0]
    assert mu_upper((-3 + 4j) * Mc, cplx).value == pytest.approx(5 * mu_upper(Mc, cplx).value, rel=2e-6)
    d = np.array([10.0, 0.1, 3.0, 0.5])
    Dz, Dw = np.diag(d[s.z_block]), np.diag(d[s.w_block])
    assert mu_upper(Dz @ M @ np.linalg.inv(Dw), blk).value == pytest.approx(base, rel=2e-6)


def test_interior_point_trouble_falls_back_to_the_general_path(monkeypatch, rng):
    """A failing structured solve still returns a certified bound: the general path runs and says so."""
    def broken(pen, A, h, y0, tol, deadline):
        K = len(y0)
        m = pen.lay.m
        return y0, np.broadcast_to(np.eye(m) / m, (K, m, m)).astype(complex), np.zeros(K, int), np.zeros(K, bool)

    monkeypatch.setattr(structured, "_ipm", broken)
    blk = KINDS["mixed"]
    M = _random_stack(rng, blk, 1)[0]
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", MuSolverWarning)
        r = mu_upper(M, blk)
    assert "interior-point failure" in r.solver_status and "general path (clarabel)" in r.solver_status
    assert r.verify()
    ref = mu_upper(M, blk, backend="clarabel")
    assert r.value == pytest.approx(ref.value, rel=1e-9)


def test_repeated_scalars_use_the_general_path(rng):
    blk = [[-2, 0], [2, 0], [1, 1]]
    M = _random_stack(rng, blk, 1)[0]
    r = mu_upper(M, blk)
    assert r.backend == "clarabel" and r.verify()


@pytest.mark.parametrize("kind", list(KINDS))
def test_homogeneous_from_1e_minus_300_to_1e300(kind):
    """μ(αM) = αμ(M) for α from 1e-300 to 1e300, and each bound verifies: the bound and its re-check are
    computed on data divided by a power of two (exact), so Mᴴ P M can neither underflow to a bound 0 that
    verifies nor overflow to inf (seeded random matrices of every structure kind)."""
    blk = KINDS[kind]
    rng = np.random.default_rng(300 + len(kind))
    for M in _random_stack(rng, blk, 3):
        base = mu_upper(M, blk)
        assert base.value > 0
        for alpha in (1e-300, 1e-200, 1e-100, 1e100, 1e200, 1e300):
            r = mu_upper(alpha * M, blk)
            assert r.verify() and r.fallback is None, (kind, alpha)
            # αM/‖αM‖ and M/‖M‖ differ by rounding, which can move a stopping decision: both bounds are
            # within their certified gaps (≤ rtol = 1e-6 where certified) of the same optimum
            tol = 2e-6 + sum(g if g is not None and g > 1e-6 else 0.0 for g in (base.gap, r.gap))
            assert r.value == pytest.approx(alpha * base.value, rel=tol), (kind, alpha)
    tiny = mu_upper(np.array([[1e-200]]), [[1, 0]])
    assert tiny.value == pytest.approx(1e-200, rel=1e-8) and tiny.verify()


@pytest.mark.parametrize("kind", list(KINDS))
def test_invariant_under_scalings_spanning_16_decades(kind):
    """μ(D M D⁻¹) = μ(M) for structure-commuting D with entries spread over 4 to 16 decades: to 1e-6 where
    both are certified within rtol, otherwise within the gap the results prove (an optimum only approached
    as G → ∞, pure real structures)."""
    blk = KINDS[kind]
    s = as_structure(blk)
    rng = np.random.default_rng(1600 + len(kind))
    for M in _random_stack(rng, blk, 4):
        base = mu_upper(M, blk)
        for decades in (4, 8, 12, 16):
            d = 10.0 ** rng.uniform(-decades / 2, decades / 2, len(s))
            with warnings.catch_warnings():
                warnings.simplefilter("ignore", MuSolverWarning)
                r = mu_upper(d[s.z_block][:, None] * M / d[s.w_block][None, :], blk)
            tol = 1e-6 + max(base.gap if base.gap is not None else 1.0, r.gap if r.gap is not None else 1.0,
                             0.0) * (base.gap is None or r.gap is None or base.gap > 1e-6 or r.gap > 1e-6)
            assert r.verify() and r.value == pytest.approx(base.value, rel=tol), (kind, decades)
