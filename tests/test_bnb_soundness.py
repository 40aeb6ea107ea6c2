"""Soundness of mu_bnb's lower bounds: scale-free witness checks, μ = 0 exactly, lower ≤ upper always, verify()
rejecting forged results, and input errors (mubounds.bnb)."""

import dataclasses

import numpy as np
import pytest

from mubounds import MuInputError, mu_upper
from mubounds.bnb import Status, mu_bnb
from mubounds.bnb._witness import balance, balanced, block_nilpotent, check_singular_witness
from mubounds.errors import MuSolverWarning
from mubounds.results import LowerBound, check_lower_witness
from mubounds.structure import as_structure

from conftest import crandn
from test_lower import exact_real_mu_real_matrix


def _structures(n):
    return [[[-1, 0]] * n, [[-1, 0]] * (n - 1) + [[1, 1]]]


def _eig_distance_to_one(M, delta):
    """Independent check: |λ − 1| for the eigenvalue λ of MΔ nearest 1 (numpy, no package code)."""
    w = np.linalg.eigvals(np.asarray(M) @ np.asarray(delta))
    return float(np.min(np.abs(w - 1.0)))


@pytest.mark.parametrize("n", [2, 3, 4, 5])
def test_nilpotent_matrices_have_mu_zero(n):
    rng = np.random.default_rng(500 + n)
    for blk in _structures(n):
        for trial in range(3):
            M = np.triu(rng.standard_normal((n, n)) + 1j * trial * rng.standard_normal((n, n)), 1)
            perm = rng.permutation(n)          # a block permutation keeps the pattern acyclic
            M = M[np.ix_(perm, perm)] if blk == [[-1, 0]] * n else M
            r = mu_bnb(M, blk, max_nodes=200)
            assert r.lower == 0.0 and r.upper == 0.0 and r.gap == 0.0
            assert r.status is Status.ZERO
            assert r.lower <= r.upper
            assert r.verify().ok
    # a matrix with a cycle in its block pattern is not claimed zero
    assert not block_nilpotent(np.array([[0, 1.0], [1e-300, 0]]), as_structure([[-1, 0]] * 2))


@pytest.mark.parametrize("n", [2, 3, 4, 5])
def test_nearly_nilpotent_matrices_keep_lower_below_upper(n):
    # the zero certificate does not apply (tiny entries below the diagonal): the branch and bound runs, and
    # every witness must be a true one — before the fix huge leaf-centre Δ with det(I − MΔ) ≈ 1 were accepted
    rng = np.random.default_rng(600 + n)
    for blk in _structures(n):
        M = np.triu(rng.standard_normal((n, n)), 1) + 1e-30 * np.tril(rng.standard_normal((n, n)))
        r = mu_bnb(M, blk, max_nodes=200)
        assert r.verify().ok
        assert 0 <= r.lower <= r.upper
        # μ ≤ ‖|M|‖ ... here the upper bound itself is tiny: the true μ is ~(1e-30)^(1/n)
        assert r.upper <= 1e-4
        if r.lower > 0:
            assert _eig_distance_to_one(M, r.witness.delta) <= 1e-6
            assert r.lower * np.max(as_structure(blk).block_norms(r.witness.delta)) <= 1 + 1e-6


def test_the_old_leaf_centre_witness_is_rejected():
    # the witness the old test accepted: a huge real Δ at a leaf centre, MΔ strictly upper triangular, so
    # det(I − MΔ) = 1 exactly; the residual test σ_min(I − ΔM) ≤ 1e-6(1 + ‖M‖‖Δ‖) let it through
    rng = np.random.default_rng(7)
    s = as_structure([[-1, 0]] * 3)
    M = np.triu(rng.standard_normal((3, 3)), 1)
    delta = np.diag([3e40, -2e40, 1e40]).astype(complex)
    value = 1.0 / 3e40
    assert abs(np.linalg.det(np.eye(3) - M @ delta)) == pytest.approx(1.0)
    assert check_lower_witness(M, s, delta, value)          # the non-scale-invariant test: fooled
    chk = check_singular_witness(M, s, delta, value)
    assert not chk and "no eigenvalue at 1" in chk.reason
    # and a result carrying it does not verify
    r = mu_bnb(M + 1e-30 * np.tril(np.ones((3, 3))), s, max_nodes=50)
    forged = LowerBound(value, delta, "bnb-centre", s, r.matrix)
    assert not dataclasses.replace(r, lower=value, witness=forged).verify()


@pytest.mark.parametrize("n", [2, 3, 4])
def test_diagonal_similarity_over_eight_decades_leaves_the_bounds_unchanged(n):
    rng = np.random.default_rng(700 + n)
    rtol = 0.01
    for blk in _structures(n):
        for _ in range(3):
            M0 = crandn(rng, n, n)
            d = np.logspace(-4, 4, n)[rng.permutation(n)]
            M = d[:, None] * M0 / d[None, :]                    # D M0 D⁻¹: μ and det(I − MΔ) unchanged
            r0 = mu_bnb(M0, blk, rtol=rtol, max_nodes=400, time_limit=None)
            r = mu_bnb(M, blk, rtol=rtol, max_nodes=400, time_limit=None)
            for res in (r0, r):
                assert res.verify().ok
                assert 0 <= res.lower <= res.upper
                if res.upper == 0:      # real μ of a complex matrix may be 0 (an LMI certificate proves it)
                    assert res.gap == 0.0 and res.lower == 0.0
                    continue
                # the witness makes I − MΔ singular: independently on M0 (Δ is diagonal, commutes with D)
                assert res.lower > 0 and _eig_distance_to_one(M0, res.witness.delta) <= 1e-6
            # the same problem: the brackets overlap and both are tight
            assert r.lower <= r0.upper * (1 + 1e-6) and r0.lower <= r.upper * (1 + 1e-6)
            if r.status in (Status.CONVERGED, Status.ROOT) and r0.status in (Status.CONVERGED, Status.ROOT):
                assert r.lower == pytest.approx(r0.lower, rel=2 * rtol)
                assert r.upper == pytest.approx(r0.upper, rel=2 * rtol)


def test_real_matrix_scaled_matches_the_vertex_enumeration():
    rng = np.random.default_rng(808)
    for n in (3, 4):
        for _ in range(3):
            M0 = rng.standard_normal((n, n))
            exact = exact_real_mu_real_matrix(M0)
            d = np.logspace(-4, 4, n)
            M = d[:, None] * M0 / d[None, :]
            r = mu_bnb(M, [[-1, 0]] * n, rtol=0.01, max_nodes=400, time_limit=None)
            assert r.verify().ok
            assert r.lower <= exact * (1 + 1e-7) and r.upper >= exact * (1 - 1e-7)
            assert r.lower >= exact * (1 - 0.01) and r.lower <= r.upper


def test_balanced_witness_check_is_scale_invariant():
    rng = np.random.default_rng(11)
    s = as_structure([[-1, 0], [-1, 0], [1, 1]])
    M0 = crandn(rng, 3, 3)
    r0 = mu_bnb(M0, s, rtol=0.01, max_nodes=300)
    delta = r0.witness.delta
    for decades in (0, 4, 8, 12):
        d = np.logspace(-decades / 2, decades / 2, 3)
        M = d[:, None] * M0 / d[None, :]
        assert check_singular_witness(M, s, delta, r0.lower)
        assert not check_singular_witness(M, s, 0.5 * delta, 2 * r0.lower)  # Δ/2: not singular
        Mb = balanced(M, balance(M, s))
        assert np.linalg.norm(Mb, 2) <= 10 * np.linalg.norm(balanced(M0, balance(M0, s)), 2)


def test_verify_rejects_raised_lower_and_foreign_witness():
    rng = np.random.default_rng(21)
    blk = [[-1, 0]] * 3
    M1, M2 = crandn(rng, 3, 3), crandn(rng, 3, 3)
    r1 = mu_bnb(M1, blk, rtol=0.01, max_nodes=300)
    r2 = mu_bnb(M2, blk, rtol=0.01, max_nodes=300)
    assert r1.verify().ok and r2.verify().ok and r1.lower > 0 and r2.lower > 0
    raised = 1.5 * r1.upper
    assert not dataclasses.replace(r1, lower=raised).verify()
    assert not dataclasses.replace(r1, lower=raised, witness=dataclasses.replace(r1.witness, value=raised)).verify()
    assert not dataclasses.replace(r1, lower=r2.lower, witness=r2.witness).verify()          # another M's
    relabelled = dataclasses.replace(r2.witness, matrix=r1.matrix)                            # claimed for M1
    chk = dataclasses.replace(r1, lower=r2.lower, witness=relabelled).verify()
    assert not chk and "witness" in chk.reason
    # a μ = 0 claim is checked too
    assert not dataclasses.replace(r1, lower=0.0, upper=0.0, gap=0.0, status=Status.ZERO,
                                   witness=dataclasses.replace(r1.witness, value=0.0)).verify()


def test_a_lower_bound_above_the_upper_bound_is_never_returned():
    # a (wrong) upper bound given by the caller below the true μ: the witness would exceed it
    M = np.random.default_rng(31).standard_normal((3, 3))
    blk = [[-1, 0]] * 3
    exact = exact_real_mu_real_matrix(M)
    up = mu_upper(M, blk)
    fake = dataclasses.replace(up, value=0.5 * exact)
    with pytest.warns(MuSolverWarning, match="above the certified upper bound"):
        r = mu_bnb(M, blk, upper=fake, max_nodes=50)
    assert r.lower <= r.upper


@pytest.mark.parametrize("kw, words", [
    ({"upper_options": {"foo": 1}}, "upper_options"),
    ({"lower_options": {"bar": 2}}, "lower_options"),
    ({"max_nodes": 1.5}, "max_nodes"), ({"max_nodes": "1"}, "max_nodes"),
    ({"batch": 1.5}, "batch"), ({"seed": 1.5}, "seed"), ({"seed": "1"}, "seed"),
    ({"rtol": np.nan}, "rtol"), ({"goal": np.nan}, "goal"), ({"time_limit": np.nan}, "time_limit"),
])
def test_input_errors_are_mu_input_errors(kw, words):
    with pytest.raises(MuInputError, match=words):
        mu_bnb(np.array([[1.0, 2.0], [3.0, 4.0]]), [[-1, 0]] * 2, **kw)


def test_nan_inputs_are_refused():
    with pytest.raises(MuInputError, match="NaN"):
        mu_bnb(np.array([[np.nan, 1.0], [0.0, 1.0]]), [[-1, 0]] * 2)
    M = np.array([[1.0, 2.0], [3.0, 4.0]])
    up = mu_upper(M, [[-1, 0]] * 2)
    with pytest.raises(MuInputError, match="upper"):
        mu_bnb(M, [[-1, 0]] * 2, upper=dataclasses.replace(up, value=np.nan))


def test_bnb_at_peak_refuses_unknown_options_and_nan():
    import control
    from mubounds import mu_sweep
    from mubounds.bnb import bnb_at_peak
    G = control.ss([[-1.0, 2.0], [-2.0, -1.0]], np.eye(2), np.eye(2), 0.1 * np.eye(2))
    blk = [[-1, 0]] * 2
    sw = mu_sweep(G, blk, np.logspace(-1, 1, 8), executor="serial")
    with pytest.raises(MuInputError, match="options"):
        bnb_at_peak(G, blk, sw, max_nodz=3)
    with pytest.raises(MuInputError, match="max_points"):
        bnb_at_peak(G, blk, sw, max_points=1.5)
    with pytest.raises(MuInputError, match="known_lower"):
        bnb_at_peak(G, blk, sw, known_lower=(np.nan, 0.0))
    with pytest.raises(MuInputError, match="extra"):
        bnb_at_peak(G, blk, sw, extra={0.0: np.nan})


@pytest.mark.parametrize("n", [2, 3, 4, 5])
def test_dense_nilpotent_matrices_get_no_positive_lower_bound(n):
    # M = T U T⁻¹ with U strictly upper triangular and T commuting with every structured Δ (a repeated real
    # block δI_k, T dense on it): MΔ is nilpotent, μ = 0, yet M is dense (no zero pattern to read it from).
    # Before the fix mu_bnb returned lower bounds up to 5e-3, some above its own upper bound.
    rng = np.random.default_rng(900 + n)
    for k, blk in ((n, [[-n, 0]]), (n - 1, [[-(n - 1), 0], [1, 1]])):
        U = np.triu(rng.standard_normal((n, n)), 1)
        T = np.eye(n)
        T[:k, :k] = rng.standard_normal((k, k))
        M = T @ U @ np.linalg.inv(T)
        r = mu_bnb(M, blk, max_nodes=40, time_limit=None)
        assert r.verify().ok
        assert r.lower <= r.upper
        assert r.lower <= 1e-12          # μ = 0: no witness can exist
        assert r.gap == 0.0 if r.upper == 0 else r.gap == np.inf
