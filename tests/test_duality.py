"""Dual certificates of the LMI optimum (weak duality, gaps) from every solver."""

import numpy as np
import pytest

from mubounds import as_structure, mu_upper
from mubounds.duality import dual_value, supports

from conftest import crandn, independent_gap


def _random_psd(rng, m, rank):
    X = crandn(rng, m, rank)
    return X @ X.conj().T


def test_any_psd_matrix_bounds_the_complex_optimum_from_below(rng):
    """Weak duality: for complex blocks every W ⪰ 0 gives β_dual(W) ≤ inf_D σ̄(DMD⁻¹)."""
    for blk in ([[1, 1]] * 5, [[2, 1], [1, 2], [1, 1]]):
        s = as_structure(blk)
        M = crandn(rng, s.p, s.m)
        ref = mu_upper(M, blk, backend="clarabel", rtol=1e-9).value
        for rank in (1, 2, s.m):
            for _ in range(10):
                db = dual_value(M, s, _random_psd(rng, s.m, rank))
                assert db.g_residual == 0.0
                assert db.value <= ref * (1 + 1e-9)


@pytest.mark.parametrize("backend", ["structured", "clarabel", "cvxpy"])
def test_every_backend_reports_a_certified_gap_for_complex_scalars(rng, backend):
    blk = [[1, 1]] * 9
    for _ in range(4):
        M = crandn(rng, 9, 9)
        fast = mu_upper(M, blk, backend=backend)
        ref = mu_upper(M, blk, backend="clarabel", rtol=1e-9)
        assert fast.verify()
        assert fast.gap is not None and -1e-10 <= fast.gap <= 1e-6
        assert independent_gap(fast.matrix, blk, fast.dual, fast.value) == pytest.approx(fast.gap, abs=1e-9)  # weak duality, recomputed here
        # the dual value lies below the reference optimum, the bound above it
        assert fast.value * (1 - fast.gap) <= ref.value * (1 + 1e-9)
        assert fast.value <= ref.value * (1 + 1e-6)


def test_mixed_gap_is_below_every_bound(rng):
    blk = [[-1, 0], [-1, 0], [1, 1], [2, 1]]
    s = as_structure(blk)
    seen = 0
    for _ in range(8):
        M = crandn(rng, s.p, s.m)
        r = mu_upper(M, blk)
        if r.gap is None:
            continue
        seen += 1
        assert independent_gap(r.matrix, blk, r.dual, r.value) == pytest.approx(r.gap, abs=1e-9)
        ref = mu_upper(M, blk, backend="clarabel", rtol=1e-9).value
        assert r.value * (1 - r.gap) <= ref * (1 + 1e-7)
        assert r.value <= ref * (1 + 1e-6) or r.gap > 1e-6
    assert seen > 0


def test_gap_certificate_scales_with_m(rng):
    """W certifies the gap for αM as well (β_dual is homogeneous of degree one in M)."""
    M = crandn(rng, 6, 6)
    r = mu_upper(M, [[1, 1]] * 6)
    r3 = mu_upper(3.0 * M, [[1, 1]] * 6)
    assert r.gap is not None and r3.gap is not None
    assert dual_value(3.0 * M, r.structure, r.dual).value == pytest.approx(
        3.0 * dual_value(M, r.structure, r.dual).value, rel=1e-12)


def test_g_orthogonality_residual_is_measured(rng):
    s = as_structure([[-1, 0], [1, 1]])
    M = crandn(rng, 2, 2)
    db = dual_value(M, s, _random_psd(rng, 2, 2))
    assert 0.0 < db.g_residual <= 1.0 + 1e-12  # Cauchy–Schwarz bound
    # W with Im((MW)_{z,w}) = 0 for the real block is G-orthogonal: W = e₂e₂ᴴ has (MW)_{0,0} = 0
    W = np.diag([0.0, 1.0]).astype(complex)
    assert dual_value(M, s, W).g_residual == pytest.approx(0.0, abs=1e-15)


def test_repeated_scalars_are_not_supported_by_the_dual():
    assert not supports(as_structure([[2, 0], [1, 1]]))
    assert supports(as_structure([[-1, 0], [1, 1], [2, 3]]))


def test_batched_osborne_balances_every_matrix(rng):
    from mubounds.balancing import _regularised, block_norm_matrix, osborne_d

    s = as_structure([[1, 1]] * 3 + [[2, 2]])
    Ms = np.array([crandn(rng, s.p, s.m) for _ in range(5)])
    N = block_norm_matrix(Ms, s)
    assert np.allclose(N[2], block_norm_matrix(Ms[2], s))
    d, _ = osborne_d(N)
    for Nk, dk in zip(N, d):
        B = (dk[:, None] * _regularised(Nk) / dk[None, :]) ** 2
        np.fill_diagonal(B, 0.0)
        assert np.allclose(B.sum(axis=0), B.sum(axis=1), rtol=1e-4)  # balanced: rows = columns
