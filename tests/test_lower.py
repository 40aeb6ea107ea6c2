"""Lower bounds (mubounds.lower): closed forms, witness validity, bounds from above, real-μ positivity."""

import dataclasses
import itertools
import time

import numpy as np
import pytest

from mubounds.lower import LowerPoint, lower_bound_point
from mubounds.results import check_lower_witness
from mubounds.structure import BlockStructure

from conftest import crandn

WITNESS_TOL = 1e-9


def _lb(M, blk, seed=0, **kw):
    s = BlockStructure.from_rows(blk)
    M = np.asarray(M, dtype=complex)
    return lower_bound_point(M, s, rng=np.random.default_rng(seed), **kw), s, M


def _assert_witness(M, s, r: LowerPoint):
    assert isinstance(r, LowerPoint)
    assert r.delta.shape == (s.m, s.p)
    assert np.isfinite(r.value) and r.value >= 0
    chk = check_lower_witness(M, s, r.delta, r.value, WITNESS_TOL)
    assert chk.ok, chk.reason
    if r.value == 0:
        assert not np.any(r.delta)
    else:
        assert s.contains(r.delta, tol=1e-12)
        assert np.max(s.block_norms(r.delta)) * r.value <= 1 + 1e-12
        sing = np.linalg.svd(np.eye(s.m) - r.delta @ M, compute_uv=False)[-1]
        assert sing <= 1e-10 * (1 + np.linalg.norm(M, 2) / r.value)


def _d_scaled_upper(M, iters=30):
    """min(σ̄(M), σ̄(D M D⁻¹)) with D from Osborne balancing of |M|: an upper bound on μ for any structure
    made only of 1×1 scalar blocks (real or complex), since such a D commutes with every Δ."""
    A = np.abs(M) + 1e-300
    d = np.ones(A.shape[0])
    for _ in range(iters):
        B = d[:, None] * A / d[None, :]
        r = np.linalg.norm(B, axis=1)
        c = np.linalg.norm(B, axis=0)
        d = d * np.sqrt(np.maximum(c, 1e-300) / np.maximum(r, 1e-300))
        d /= np.exp(np.mean(np.log(d)))
    return min(np.linalg.norm(M, 2), np.linalg.norm(d[:, None] * M / d[None, :], 2))


# ---------------------------------------------------------------------------------------------------------
# closed forms
# ---------------------------------------------------------------------------------------------------------
@pytest.mark.parametrize("blk", [[[4, 4]], [[3, 5]], [[5, 2]], [[1, 6]]])
def test_one_full_block_is_sigma_max(rng, blk):
    s = BlockStructure.from_rows(blk)
    for _ in range(5):
        M = crandn(rng, s.p, s.m)
        r, s, M = _lb(M, blk)
        _assert_witness(M, s, r)
        assert r.value == pytest.approx(np.linalg.norm(M, 2), rel=1e-9)


@pytest.mark.parametrize("n", [1, 2, 5])
def test_one_repeated_complex_scalar_is_spectral_radius(rng, n):
    for _ in range(5):
        M = crandn(rng, n, n)
        r, s, M = _lb(M, [[n, 0]])
        _assert_witness(M, s, r)
        assert r.value == pytest.approx(np.max(np.abs(np.linalg.eigvals(M))), rel=1e-9)


def test_rank_one_complex_scalars_is_exact(rng):
    for n in (2, 4, 7):
        for _ in range(10):
            a, b = crandn(rng, n), crandn(rng, n)
            M = np.outer(a, b.conj())
            r, s, M = _lb(M, [[1, 1]] * n)
            _assert_witness(M, s, r)
            assert r.value == pytest.approx(np.sum(np.abs(a * b)), rel=1e-8)


def test_rank_one_mixed_complex_blocks_is_exact(rng):
    # μ(a bᴴ) = Σ_full ‖a_i‖‖b_i‖ + Σ_repeated-scalar |b_iᴴ a_i| (a_i on the z side, b_i on the w side)
    blk = [[2, 3], [1, 1], [3, 0], [1, 2]]
    s = BlockStructure.from_rows(blk)
    for _ in range(10):
        a, b = crandn(rng, s.p), crandn(rng, s.m)
        M = np.outer(a, b.conj())
        expected = 0.0
        for i, blo in enumerate(s.blocks):
            ai, bi = a[s.z_slice(i)], b[s.w_slice(i)]
            expected += abs(np.vdot(bi, ai)) if blo.is_scalar else np.linalg.norm(ai) * np.linalg.norm(bi)
        r, s, M = _lb(M, blk)
        _assert_witness(M, s, r)
        assert r.value == pytest.approx(expected, rel=1e-8)


@pytest.mark.parametrize("m", [2 + 1j, 1e-3j, -0.5 - 4j])
def test_one_real_scalar_complex_entry_is_zero(m):
    r, s, M = _lb([[m]], [[-1, 0]])
    _assert_witness(M, s, r)
    assert r.value == 0.0


@pytest.mark.parametrize("m", [3.0, -2.5, 1e-4])
def test_one_real_scalar_real_entry_is_abs(m):
    r, s, M = _lb([[m]], [[-1, 0]])
    _assert_witness(M, s, r)
    assert r.value == pytest.approx(abs(m), rel=1e-12)
    assert np.isrealobj(r.delta) or not np.any(r.delta.imag)


def test_one_complex_scalar_entry_is_abs():
    r, s, M = _lb([[2 + 1j]], [[1, 1]])
    _assert_witness(M, s, r)
    assert r.value == pytest.approx(abs(2 + 1j), rel=1e-12)


@pytest.mark.parametrize("blk", [[[1, 1]] * 3, [[2, 3]], [[2, 0], [-2, 0], [1, 1]], [[-1, 0]] * 4,
                                 [[-1, 0]] * 2 + [[2, 3]]])
def test_zero_matrix_is_zero(blk):
    s = BlockStructure.from_rows(blk)
    r, s, M = _lb(np.zeros((s.p, s.m)), blk)
    assert r.value == 0.0
    assert r.delta.shape == (s.m, s.p) and not np.any(r.delta)


def test_real_diagonal_real_scalars_is_max_abs_entry():
    # M = diag(m_i) with real scalar δ_i: the loop is singular at δ_i = 1/m_i, so μ = max|m_i|
    m = np.array([0.3, -2.0, 1.2])
    r, s, M = _lb(np.diag(m), [[-1, 0]] * 3)
    _assert_witness(M, s, r)
    assert r.value == pytest.approx(2.0, rel=1e-12)


def test_result_is_frozen():
    r, _, _ = _lb(np.eye(2), [[1, 1]] * 2)
    with pytest.raises(dataclasses.FrozenInstanceError):
        r.value = 3.0


# ---------------------------------------------------------------------------------------------------------
# properties on seeded random matrices
# ---------------------------------------------------------------------------------------------------------
# structure kind -> (blk, number of seeded cases)
KINDS = {
    "complex scalars": ([[1, 1]] * 4, 200),
    "full blocks": ([[2, 1], [1, 2], [2, 2]], 200),
    "mixed": ([[-1, 0], [-1, 0], [1, 1], [2, 1]], 200),
    "real": ([[-1, 0]] * 4, 200),
    "repeated complex / full": ([[2, 0], [2, 1], [1, 2]], 50),
    "mixed repeated": ([[-2, 0], [1, 1], [-1, 0], [2, 3]], 50),
    "real repeated": ([[-2, 0], [-1, 0], [-1, 0]], 50),
}
N_CASES = 200


def _random_matrix(rng, s, k):
    M = crandn(rng, s.p, s.m)
    kind = k % 4
    if kind == 1:  # ill-conditioned
        U, _, Vh = np.linalg.svd(M, full_matrices=False)
        M = (U * np.logspace(0, -6, U.shape[1])) @ Vh
    elif kind == 2:  # real
        M = M.real.astype(complex)
    elif kind == 3:  # badly scaled rows/columns
        M = (np.logspace(-2, 2, s.p)[:, None] * M) / np.logspace(1, -1, s.m)[None, :]
    return M


@pytest.mark.parametrize("name", list(KINDS))
def test_random_witnesses_valid_and_below_upper(name):
    blk, n_cases = KINDS[name]
    s = BlockStructure.from_rows(blk)
    rng = np.random.default_rng(1000 + list(KINDS).index(name))
    scalar_1x1 = all(b.is_scalar and b.rows == 1 for b in s.blocks)
    ratios = []
    for k in range(n_cases):
        M = _random_matrix(rng, s, k)
        r = lower_bound_point(M, s, rng=np.random.default_rng(k), restarts=1, max_iter=100)
        _assert_witness(M, s, r)
        ub = _d_scaled_upper(M) if scalar_1x1 else np.linalg.norm(M, 2)
        assert r.value <= ub * (1 + 1e-9)
        ratios.append(r.value / ub)
    ratios = np.array(ratios)
    if s.complex_only:
        # a complex structure always has a destabilising Δ unless M = 0 (μ ≥ ρ(M) > 0 generically)
        assert np.all(ratios > 0)
        assert np.mean(ratios) > 0.8


def test_real_mu_of_real_matrices_is_positive_and_tight():
    s = BlockStructure.from_rows([[-1, 0]] * 5)
    rng = np.random.default_rng(7)
    pos, ratios = 0, []
    for k in range(N_CASES):
        M = rng.standard_normal((5, 5)).astype(complex)
        r = lower_bound_point(M, s, rng=np.random.default_rng(k), restarts=1, max_iter=100)
        _assert_witness(M, s, r)
        ub = _d_scaled_upper(M)
        assert r.value <= ub * (1 + 1e-9)
        pos += r.value > 0
        ratios.append(r.value / ub)
    assert pos >= 0.9 * N_CASES
    assert np.median(ratios) > 0.8


def test_real_mu_of_complex_matrices_witnesses(rng):
    # complex M with real blocks: the witness needs Im λ = 0 exactly (Newton on the real parameters)
    s = BlockStructure.from_rows([[-1, 0]] * 6)
    pos = 0
    for k in range(40):
        M = crandn(rng, 6, 6)
        r = lower_bound_point(M, s, rng=np.random.default_rng(k), restarts=2)
        _assert_witness(M, s, r)
        assert np.all(np.abs(np.diag(r.delta).imag) == 0)
        pos += r.value > 0
    assert pos >= 36


def test_warm_start_from_own_witness_never_loses(rng):
    for blk in ([[1, 1]] * 4, [[2, 1], [1, 2]], [[-1, 0], [-1, 0], [1, 1], [2, 1]], [[-1, 0]] * 4):
        s = BlockStructure.from_rows(blk)
        for k in range(10):
            M = crandn(rng, s.p, s.m)
            r0 = lower_bound_point(M, s, rng=np.random.default_rng(k), restarts=2)
            r1 = lower_bound_point(M, s, rng=np.random.default_rng(k + 99), restarts=1, warm_delta=r0.delta)
            _assert_witness(M, s, r1)
            assert r1.value >= r0.value * (1 - 1e-9)


def test_warm_start_from_neighbour_is_valid(rng):
    s = BlockStructure.from_rows([[-1, 0]] * 3 + [[2, 3]])
    M = crandn(rng, s.p, s.m)
    r0 = lower_bound_point(M, s, rng=np.random.default_rng(0))
    for eps in (1e-3, 1e-1):
        M2 = M + eps * crandn(rng, s.p, s.m)
        r1 = lower_bound_point(M2, s, rng=np.random.default_rng(1), warm_delta=r0.delta)
        _assert_witness(M2, s, r1)
    # a warm Δ of the wrong shape or with NaNs is ignored
    r2 = lower_bound_point(M, s, rng=np.random.default_rng(1), warm_delta=np.full((2, 2), np.nan))
    _assert_witness(M, s, r2)


def test_deterministic_for_a_seed(rng):
    for blk in ([[1, 1]] * 4, [[-1, 0], [-1, 0], [1, 1], [2, 1]], [[-1, 0]] * 4):
        s = BlockStructure.from_rows(blk)
        M = crandn(rng, s.p, s.m)
        a = lower_bound_point(M, s, rng=np.random.default_rng(5))
        b = lower_bound_point(M, s, rng=np.random.default_rng(5))
        assert a.value == b.value  # exact on purpose: the same computation twice in one process
        np.testing.assert_array_equal(a.delta, b.delta)


@pytest.mark.parametrize("blk", [[[1, 1]] * 9, [[-1, 0]] * 9 + [[6, 9]], [[-1, 0]] * 9])
def test_time_limit_and_max_iter_are_respected(rng, blk):
    s = BlockStructure.from_rows(blk)
    M = crandn(rng, s.p, s.m)
    t0 = time.perf_counter()
    r = lower_bound_point(M, s, rng=np.random.default_rng(0), restarts=10**6, max_iter=10**9,
                          time_limit=0.05)
    assert time.perf_counter() - t0 < 1.0
    _assert_witness(M, s, r)
    r = lower_bound_point(M, s, rng=np.random.default_rng(0), restarts=1, max_iter=1)
    _assert_witness(M, s, r)


def test_extreme_scaling_keeps_witnesses_valid(rng):
    for blk in ([[1, 1]] * 3, [[-1, 0], [1, 1], [2, 1]], [[-1, 0]] * 3):
        s = BlockStructure.from_rows(blk)
        M = crandn(rng, s.p, s.m)
        for scale in (1e-150, 1e150):
            r = lower_bound_point(M * scale, s, rng=np.random.default_rng(0), restarts=2)
            _assert_witness(M * scale, s, r)


# ---------------------------------------------------------------------------------------------------------
# stacks: batched search (mubounds.lower._stack) against the per-matrix search
# ---------------------------------------------------------------------------------------------------------
STACK_KINDS = {
    "complex scalars": [[1, 1]] * 4,
    "full blocks": [[2, 1], [1, 2], [2, 2]],
    "mixed": [[-1, 0], [-1, 0], [1, 1], [2, 1]],
}


def _smooth_stack(rng, s, n=24):
    """A frequency-response-like stack: M(t) = A + t B + t² C on a grid, so neighbours are close."""
    A, B, C = (crandn(rng, s.p, s.m) for _ in range(3))
    t = np.linspace(0.0, 1.0, n)
    return A[None] + t[:, None, None] * B[None] + (t ** 2)[:, None, None] * C[None]


@pytest.mark.parametrize("name", list(STACK_KINDS))
def test_stack_matches_per_point_search(name):
    from mubounds import mu_lower, mu_upper

    blk = STACK_KINDS[name]
    s = BlockStructure.from_rows(blk)
    rng = np.random.default_rng(2000 + list(STACK_KINDS).index(name))
    Ms = np.concatenate([_smooth_stack(rng, s), np.stack([crandn(rng, s.p, s.m) for _ in range(8)])])
    batched = mu_lower(Ms, blk)
    single = np.array([mu_lower(M, blk).value for M in Ms])
    osb = mu_upper(Ms, blk, method="osborne").value
    assert batched.verify()
    for M, r in zip(Ms, batched):
        assert check_lower_witness(M, s, r.delta, r.value, 1e-6).ok
    assert np.all(batched.value <= osb * (1 + 1e-9))
    ratio = batched.value / single
    assert np.median(ratio) >= 1 - 1e-6
    assert np.mean(ratio >= 1 - 1e-3) >= 0.9


@pytest.mark.parametrize("name, floor", [("complex scalars", 0.999), ("full blocks", 0.999), ("mixed", 0.97)])
def test_stack_quality_against_upper(name, floor):
    from mubounds import mu_lower, mu_upper

    blk = STACK_KINDS[name]
    s = BlockStructure.from_rows(blk)
    Ms = _smooth_stack(np.random.default_rng(3000 + list(STACK_KINDS).index(name)), s, n=30)
    up = mu_upper(Ms, blk)
    for target in (None, up.value):
        lo = mu_lower(Ms, blk, target=target)
        assert lo.verify()
        assert np.all(lo.value <= up.value * (1 + 1e-7))
        assert np.median(lo.value / up.value) >= floor


def test_target_stops_early_and_stays_honest(rng):
    from mubounds import mu_lower

    for blk in STACK_KINDS.values():
        s = BlockStructure.from_rows(blk)
        Ms = _smooth_stack(rng, s, n=10)
        full = mu_lower(Ms, blk)
        # a target at the bound already found: every point reaches it and its witness still re-checks
        reached = mu_lower(Ms, blk, target=full.value, rtol=1e-3)
        assert reached.verify()
        assert np.all(reached.value >= full.value * (1 - 1e-3) - 1e-300)
        one = mu_lower(Ms[0], blk, target=full.value[0])
        assert one.verify() and one.value >= full.value[0] * (1 - 1e-6)


def test_stack_with_zero_matrices_and_single_blocks(rng):
    from mubounds import mu_lower

    Ms = np.stack([crandn(rng, 3, 3), np.zeros((3, 3)), crandn(rng, 3, 3)])
    for blk in ([[3, 3]], [[3, 0]], [[1, 1]] * 3, [[-1, 0]] * 3):
        lo = mu_lower(Ms, blk)
        assert lo.verify() and lo.value[1] == 0.0 and not np.any(lo.points[1].delta)
    lo = mu_lower(Ms, [[3, 3]])
    np.testing.assert_allclose(lo.value[[0, 2]], np.linalg.norm(Ms[[0, 2]], 2, axis=(1, 2)), rtol=1e-9)


@pytest.mark.parametrize("kw, words", [(dict(seed=-1), "seed"), (dict(seed=1.5), "seed"),
                                       (dict(target=[1.0, 2.0]), "target"), (dict(target=-1.0), "target"),
                                       (dict(rtol=0.0), "rtol"), (dict(rtol=2.0), "rtol")])
def test_bad_options_name_the_argument(kw, words):
    from mubounds import mu_lower
    from mubounds.errors import MuError

    with pytest.raises(MuError, match=words):
        mu_lower(np.stack([np.eye(2)] * 3), [[1, 1]] * 2, **kw)


def test_negative_seed_is_an_input_error():
    from mubounds import mu_lower
    from mubounds.errors import MuInputError

    with pytest.raises(MuInputError, match="seed"):
        mu_lower(np.eye(2), [[1, 1]] * 2, seed=-1)


# ---------------------------------------------------------------------------------------------------------
# real parameters: exact μ by enumeration, the regression cases, more effort never worse
# ---------------------------------------------------------------------------------------------------------
def exact_real_mu_real_matrix(M):
    """Real M, non-repeated real scalars: det(I − tΔM) is multi-affine in δ, so on a box its extremes are
    at vertices and μ = max over the 2^n vertices of the largest real eigenvalue of diag(σ)M."""
    M = np.real(np.asarray(M))
    best = 0.0
    for q in itertools.product([-1.0, 1.0], repeat=M.shape[0]):
        lam = np.linalg.eigvals(np.array(q)[:, None] * M)
        re = lam[np.abs(lam.imag) <= 1e-12 * np.maximum(np.abs(lam), 1e-300)].real
        best = max([best] + list(re))
    return best


def exact_real_mu_2(M):
    """Complex 2×2 M, two real scalars: one parameter is at ±‖δ‖∞, and on each edge
    det(I − M diag(x, y)) = 1 − m11 x − m22 y + det(M) x y = 0 has x real exactly where a quadratic in y
    vanishes; μ = 1/min ‖δ‖∞ over those points (0 if there are none)."""
    m11, m22, d = M[0, 0], M[1, 1], np.linalg.det(M)
    cands = []
    for a, b in ((m11, m22), (m22, m11)):
        # free y (x = (1 − b y)/(a − d y)): Im((1 − b y) conj(a − d y)) = 0
        c2, c1, c0 = np.imag(b * np.conj(d)), -np.imag(np.conj(d) + b * np.conj(a)), -np.imag(a)
        for y in np.roots([c2, c1, c0]):
            if abs(y.imag) <= 1e-9 * max(1, abs(y)) and abs(a - d * y.real) > 1e-300:
                y = y.real
                x = ((1 - b * y) / (a - d * y)).real
                cands.append((x, y) if a is m11 else (y, x))
    best = 0.0
    for x, y in cands:
        if abs(np.linalg.det(np.eye(2) - M @ np.diag([x, y]))) < 1e-8 and max(abs(x), abs(y)) > 0:
            best = max(best, 1 / max(abs(x), abs(y)))
    return best


REGRESSION_2X2 = [  # seed-0 cases where more restarts gave 0 before the edge search and per-start streams
    (np.array([[1.80163487 - 0.00445413j, 1.31510376 + 0.65647494j],
               [0.35738041 - 1.28836146j, -1.20831863 + 0.39512206j]])),
    (np.array([[0.32896963 + 0.63335262j, -0.25857255 - 2.20350988j],
               [1.58347288 + 0.05202897j, 1.32036099 + 0.68368619j]])),
]


def test_real_zero_coordinate_case():
    # μ = 0.5 with Δ = diag(0, 2): the first parameter must sit at 0, inside the box
    from mubounds import mu_lower
    M = np.diag([2 + 1j, 0.5])
    for r in (1, 2, 4, 8):
        lo = mu_lower(M, [[-1, 0]] * 2, restarts=r)
        assert lo.verify() and lo.value == pytest.approx(0.5, rel=1e-9)


@pytest.mark.parametrize("M", REGRESSION_2X2)
def test_more_restarts_never_give_less(M):
    from mubounds import mu_lower
    exact = exact_real_mu_2(M)
    vals = [mu_lower(M, [[-1, 0]] * 2, restarts=r).value for r in (1, 2, 4, 6, 8)]
    assert np.all(np.diff(vals) >= -1e-12 * exact)
    assert vals[0] == pytest.approx(exact, rel=1e-7)


def test_two_parameter_complex_problems_are_exact():
    from mubounds import mu_lower
    rng = np.random.default_rng(5)
    for _ in range(40):
        M = crandn(rng, 2, 2)
        lo = mu_lower(M, [[-1, 0]] * 2, restarts=1)
        assert lo.verify()
        assert lo.value == pytest.approx(exact_real_mu_2(M), rel=1e-7, abs=1e-12)


@pytest.mark.parametrize("n", [2, 3, 4])
def test_real_matrices_are_exact(n):
    from mubounds import mu_lower
    rng = np.random.default_rng(50 + n)
    for _ in range(20):
        M = rng.standard_normal((n, n))
        lo = mu_lower(M, [[-1, 0]] * n, restarts=1)
        assert lo.verify() and lo.value == pytest.approx(exact_real_mu_real_matrix(M), rel=1e-9)
