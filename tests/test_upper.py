"""Upper bounds: closed forms, invariances, certificates, and LMI ≤ Osborne (benchmark tests)."""

import numpy as np
import pytest

from mubounds import mu_upper
from mubounds.certificate import Scalings, check_upper_certificate

from conftest import crandn

STRUCTURES = {
    "complex scalars": [[1, 1]] * 4,
    "full blocks": [[2, 1], [1, 2], [2, 2]],
    "repeated scalars": [[2, 0], [-2, 0]],
    "repeated complex + real": [[2, 0], [-1, 0], [1, 1]],
    "mixed": [[-1, 0], [-1, 0], [1, 1], [2, 1]],
    "real": [[-1, 0]] * 4,
}


def _random_cases(rng, blk, n, kinds=(0, 1, 2)):
    """Complex Gaussian (0), ill-conditioned with singular values down to 1e-6 (1), and real (2) matrices."""
    from mubounds import as_structure

    s = as_structure(blk)
    for _ in range(n):
        kind = kinds[rng.integers(len(kinds))]
        M = crandn(rng, s.p, s.m)
        if kind == 1:  # ill-conditioned
            U, _, Vh = np.linalg.svd(M, full_matrices=False)
            M = (U * np.logspace(0, -6, U.shape[1])) @ Vh
        elif kind == 2:  # real
            M = M.real.astype(complex)
        yield M


def test_one_full_block_is_sigma_max(rng):
    for p, m in [(4, 4), (5, 3), (2, 6)]:
        M = crandn(rng, p, m)
        r = mu_upper(M, [[m, p]])
        assert r.value == pytest.approx(np.linalg.norm(M, 2), rel=1e-7)
        assert r.verify()


def test_one_repeated_complex_scalar_is_spectral_radius(rng):
    for n in (2, 3, 5):
        M = crandn(rng, n, n)
        r = mu_upper(M, [[n, 0]])
        assert r.value == pytest.approx(max(abs(np.linalg.eigvals(M))), rel=1e-5)
        assert r.verify()


def test_rank_one_complex_scalars(rng):
    for n in (2, 4, 6):
        a, b = crandn(rng, n), crandn(rng, n)
        M = np.outer(a, b.conj())
        r = mu_upper(M, [[1, 1]] * n)
        assert r.value == pytest.approx(np.sum(np.abs(a * b)), rel=1e-5)


def test_one_real_scalar():
    assert mu_upper(np.array([[1 + 2j]]), [[-1, 0]]).value == pytest.approx(0.0, abs=1e-9)
    assert mu_upper(np.array([[-3.0]]), [[-1, 0]]).value == pytest.approx(3.0, rel=1e-8)
    assert mu_upper(np.array([[-3.0 + 0j]]), [[1, 0]]).value == pytest.approx(3.0, rel=1e-8)


@pytest.mark.parametrize("method", ["lmi", "osborne", "perron"])
def test_zero_matrix(method):
    r = mu_upper(np.zeros((4, 4)), [[1, 1]] * 2 + [[-2, 0]], method=method)
    assert r.value == 0.0 and r.verify()


@pytest.mark.parametrize("name", list(STRUCTURES))
def test_lmi_below_osborne_and_certified(rng, name):
    """Benchmark test against the Osborne bound: on 200 matrices per structure kind, the LMI bound is never
    above Osborne's and every certificate re-checks."""
    blk = STRUCTURES[name]
    for M in _random_cases(rng, blk, 200):
        lmi = mu_upper(M, blk)
        osb = mu_upper(M, blk, method="osborne")
        per = mu_upper(M, blk, method="perron")
        assert lmi.value <= osb.value * (1 + 1e-8)
        assert lmi.verify() and osb.verify() and per.verify()
        assert lmi.value <= np.linalg.norm(M, 2) * (1 + 1e-8)


@pytest.mark.parametrize("blk", [STRUCTURES["mixed"], STRUCTURES["real"], [[-2, 0], [1, 1]]])
def test_real_mu_bound_below_complex(rng, blk):
    from mubounds import as_structure

    cblk = as_structure(blk).complexified()
    for M in _random_cases(rng, blk, 200):
        # both are optima to rtol = 1e-6: allow that much slack between two numerical optima
        assert mu_upper(M, blk).value <= mu_upper(M, cblk).value * (1 + 1e-5)


# Repeated *real* blocks of size > 1 are left out here: their D,G infimum is often approached only as
# G → ∞, and the iteration then stops (certified) up to ~1e-3 above it, differently for DMD⁻¹ and M.
@pytest.mark.parametrize("name", ["complex scalars", "full blocks", "mixed", "repeated complex + real"])
def test_invariance_under_structured_scaling_and_gain(rng, name):
    from mubounds import as_structure

    blk = STRUCTURES[name]
    s = as_structure(blk)
    # Ill-conditioned matrices only for complex structures: with real blocks their D,G optimum is often not
    # attained (G → ∞), and the iteration stops at a certified point a little above the infimum.
    kinds = (0, 1, 2) if s.complex_only else (0, 2)
    for M in _random_cases(rng, blk, 40, kinds):
        base = mu_upper(M, blk).value
        # D commuting with Δ: D_z on the rows, D_w on the columns, one positive d (or a Hermitian X for
        # repeated scalars: here a random invertible matrix on both sides).
        Dz, Dw = np.zeros((s.p, s.p), complex), np.zeros((s.m, s.m), complex)
        for i, b in enumerate(s.blocks):
            if b.kind == "full":
                d = np.exp(rng.uniform(-2, 2))
                Dz[s.z_slice(i), s.z_slice(i)] = d * np.eye(b.cols)
                Dw[s.w_slice(i), s.w_slice(i)] = d * np.eye(b.rows)
            else:
                X = np.eye(b.rows) + 0.3 * crandn(rng, b.rows, b.rows)
                if b.is_real:
                    X = X.real
                Dz[s.z_slice(i), s.z_slice(i)] = X
                Dw[s.w_slice(i), s.w_slice(i)] = X
        scaled = mu_upper(Dz @ M @ np.linalg.inv(Dw), blk).value
        assert scaled == pytest.approx(base, rel=2e-5)
        alpha = complex(rng.uniform(-3, 3), rng.uniform(-3, 3)) if s.complex_only else rng.uniform(-3, 3)
        assert mu_upper(alpha * M, blk).value == pytest.approx(abs(alpha) * base, rel=2e-5)


def test_backends_agree(rng):
    blk = [[-1, 0]] * 3 + [[2, 3]]
    for _ in range(5):
        M = crandn(rng, 6, 5)
        a = mu_upper(M, blk, backend="clarabel").value
        b = mu_upper(M, blk, backend="cvxpy").value
        assert a == pytest.approx(b, rel=1e-5)


def test_stack_returns_arrays_and_points(rng):
    blk = [[1, 1]] * 3
    Ms = np.array([crandn(rng, 3, 3) for _ in range(4)])
    r = mu_upper(Ms, blk)
    assert r.value.shape == (4,)
    assert len(r) == 4 and r.verify()
    for k in range(4):
        assert r.value[k] == pytest.approx(mu_upper(Ms[k], blk).value, rel=1e-5)


def test_certificate_check_rejects_a_too_small_bound(rng):
    M = crandn(rng, 4, 4)
    r = mu_upper(M, [[1, 1]] * 4)
    assert check_upper_certificate(M, r.structure, r.scalings, r.value)
    assert not check_upper_certificate(M, r.structure, r.scalings, 0.99 * r.value)
    # unstructured "scalings" are refused even with a large β
    bad = Scalings(r.scalings.pz + 0.1 * np.ones((4, 4)), r.scalings.pw, None)
    assert not check_upper_certificate(M, r.structure, bad, 10 * r.value)
