"""Certified claims stay true at any scale and for nearly real data; limits and bad input are honoured.

Each test is a class of inputs (seeded) behind a defect once found: a wrong bound that verified at 1e-200,
gaps of 0 claimed 5× above the optimum with badly scaled blocks, a certificate accepted for M = 1 + 1e-9j
with a real block (optimum 0), Osborne/Perron not scale invariant, a time limit that was per stage, raw
exceptions for FRD objects, seeds, option dicts and start scalings."""

import time
import warnings

import control
import numpy as np
import pytest

from mubounds import (MuInputError, MuSolverWarning, MuTypeError, Scalings, as_structure, mu_lower, mu_sweep,
                      mu_upper)
from mubounds.results import UpperBound

from conftest import crandn

BACKENDS = ("structured", "clarabel")


@pytest.mark.parametrize("alpha", [1e-300, 1e-200, 1e-162, 1e154, 1e200, 1e300])
def test_a_bound_too_small_never_verifies_at_any_scale(alpha, rng):
    """verify() recomputes from the scalings in well-scaled coordinates: shaving 1e-6 off a true bound
    fails at every magnitude (once, Mᴴ P M underflowed and a bound 0 verified at 1e-200)."""
    for blk in ([[1, 0]], [[1, 1]] * 3, [[-1, 0], [1, 1], [2, 2]]):
        s = as_structure(blk)
        M = alpha * crandn(rng, s.p, s.m)
        r = mu_upper(M, blk)
        assert r.verify() and 0 < r.value < np.inf
        fake = UpperBound(r.value * (1 - 1e-6), r.scalings, r.method, s, M, True)
        assert not fake.verify()
        lo = mu_lower(M, blk)
        assert lo.value <= r.value * (1 + 1e-9)


@pytest.mark.parametrize("backend", BACKENDS)
@pytest.mark.parametrize("eps", [1e-6, 1e-9, 1e-11])
def test_nearly_real_scalars_claim_no_false_optimality(backend, eps, rng):
    """diag(r_i + jε x_i) with real scalar blocks: the LMI optimum is 0 (each g_i → ∞ drives its block's
    bound to 0), so no certificate of a bound > 0 exists; a reported gap would be a false claim."""
    for n in (1, 3):
        M = np.diag(rng.uniform(0.5, 2.0, n) + 1j * eps * rng.uniform(0.5, 1.0, n))
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", MuSolverWarning)
            r = mu_upper(M, [[-1, 0]] * n, backend=backend)
        assert r.verify()
        assert r.gap is None or r.value * (1 - r.gap) <= 1e-9 * np.max(np.abs(M)), (n, eps, r.value, r.gap)


@pytest.mark.parametrize("decades", [10, 13, 16])
def test_badly_scaled_blocks_keep_sound_gaps(decades, rng):
    """Complex scalars with D spanning ≥ 10 decades: the value is the unscaled one to 1e-6 and any gap is
    sound against the unscaled optimum (gaps of 0 were once claimed 5× above it)."""
    blk = [[1, 1]] * 4
    for _ in range(6):
        M = crandn(rng, 4, 4)
        ref = mu_upper(M, blk, backend="clarabel", rtol=1e-9).value
        d = 10.0 ** np.linspace(-decades / 2, decades / 2, 4)[rng.permutation(4)]
        r = mu_upper(d[:, None] * M / d[None, :], blk)
        assert r.verify() and r.value == pytest.approx(ref, rel=2e-6)
        assert r.gap is not None and r.value * (1 - r.gap) <= ref * (1 + 1e-9)


@pytest.mark.parametrize("method", ["osborne", "perron"])
def test_balancing_bounds_are_invariant_over_16_decades(method, rng):
    for blk in ([[1, 1]] * 5, [[-1, 0], [1, 1], [2, 2], [1, 3]]):
        s = as_structure(blk)
        for _ in range(4):
            M = crandn(rng, s.p, s.m)
            base = mu_upper(M, blk, method=method).value
            for decades in (4, 8, 12, 16):
                d = 10.0 ** rng.uniform(-decades / 2, decades / 2, len(s))
                r = mu_upper(d[s.z_block][:, None] * M / d[s.w_block][None, :], blk, method=method)
                assert r.verify() and r.value == pytest.approx(base, rel=1e-4), (method, decades)


@pytest.mark.parametrize("backend", BACKENDS)
def test_time_limit_bounds_the_whole_call(backend, rng):
    """A stack of 45×45 mixed problems that needs seconds: time_limit stops the whole call (the re-checks
    included) close to the limit, with certified bounds. Allowance: 10% plus one solver iteration."""
    # the general path at a size where one Clarabel step takes ~0.1 s (at 45 scalars one takes ~3 s, and a
    # step is the granularity of its limit), six points sharing one budget
    n, K = (45, 12) if backend == "structured" else (20, 6)
    Ms = rng.standard_normal((K, n, n)) + 1j * rng.standard_normal((K, n, n))
    blk = [[-1, 0]] * (n // 2) + [[1, 1]] * (n - n // 2)
    limit = 0.4
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", MuSolverWarning)
        t = time.perf_counter()
        mu_upper(Ms, blk, backend=backend)
        unlimited = time.perf_counter() - t
        t = time.perf_counter()
        r = mu_upper(Ms, blk, backend=backend, time_limit=limit)
        elapsed = time.perf_counter() - t
    assert r.verify()
    # one iteration's time scales with the machine's load: measured against the same call without a limit
    # (2.6 s on an idle core here, ~25 iterations), never below 0.3 s
    one_iteration = max(0.3, unlimited / 8)
    assert unlimited > 1.1 * limit + one_iteration, "the problem must need longer than the limit"
    assert elapsed <= 1.1 * limit + one_iteration, (elapsed, unlimited)


def test_frd_objects_are_frequency_responses():
    G = control.ss(np.diag([-1.0, -2.0]), np.eye(2), [[1.0, 0.5], [0.2, 1.0]], np.zeros((2, 2)))
    w = np.logspace(-1, 1, 6)
    a = mu_sweep(control.frd(G, w), [[1, 1]] * 2, executor="serial")
    b = mu_sweep(G, [[1, 1]] * 2, w, refine=False, executor="serial")
    assert a.verify() and np.allclose(a.upper, b.upper, rtol=1e-9) and np.array_equal(a.omega, w)
    with pytest.raises(MuInputError, match="FRD"):
        mu_sweep(control.frd(G, w), [[1, 1]] * 2, w[:3])


@pytest.mark.parametrize("call, err, words", [
    (lambda: mu_upper(np.ones((3, 2, 2)), [[1, 1]] * 2, lower=[1.0, 2.0]), MuInputError, "lower"),
    (lambda: mu_upper(np.ones((2, 2)), [[1, 1]] * 2, lower=-1.0), MuInputError, "lower"),
    (lambda: mu_upper(np.eye(2), [[1, 1]] * 2, start={}), MuTypeError, "start"),
    (lambda: mu_upper(np.eye(2), [[1, 1]] * 2, start=Scalings(np.eye(3), np.eye(3), None)), MuInputError,
     "start.pz"),
    (lambda: mu_lower(np.eye(2), [[1, 1]] * 2, seed=-1), MuInputError, "seed"),
    (lambda: mu_sweep(np.ones((3, 2, 2)), [[1, 1]] * 2, [1.0, 2.0, 3.0], executor="threads"), MuInputError,
     "executor"),
    (lambda: mu_sweep(np.ones((3, 2, 2)), [[1, 1]] * 2, [1.0, 2.0, 3.0], upper_options={"foo": 1}),
     MuInputError, "upper_options"),
    (lambda: mu_sweep(np.ones((3, 2, 2)), [[1, 1]] * 2, [1.0, 2.0, 3.0], lower_options={"tol": 1}),
     MuInputError, "lower_options"),
    (lambda: mu_sweep(np.ones((3, 2, 2)), [[1, 1]] * 2, [1.0, 2.0, 3.0], upper_options=[1]), MuTypeError,
     "upper_options"),
])
def test_bad_arguments_get_the_package_error_naming_them(call, err, words):
    with pytest.raises(err, match=words):
        call()
