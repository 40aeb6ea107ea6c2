"""Bad input, solver faults and numerical edge cases: a clear error or a result whose certificate verifies."""

import warnings

import control
import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

import mubounds.upper._dinkelbach as lmi_mod
from mubounds import (MuInputError, MuSolverWarning, MuTypeError, UnstableSystemError, mu_lower, mu_sweep,
                      mu_upper)
from mubounds.upper._sdp import SdpFailure

from conftest import crandn


# -- bad input ---------------------------------------------------------------------------------------
@pytest.mark.parametrize("M, blk, err, words", [
    (np.zeros((2, 2, 2, 2)), [[1, 1]] * 2, MuInputError, "p×m matrix"),
    (np.array([[np.nan, 0], [0, 1]]), [[1, 1]] * 2, MuInputError, "NaN or Inf"),
    (np.array([[np.inf, 0], [0, 1]]), [[1, 1]] * 2, MuInputError, "NaN or Inf"),
    (np.eye(3), [[1, 1]] * 2, MuInputError, "needs a 2x2 matrix"),
    (np.eye(2), [[0, 0], [2, 0]], MuInputError, "size 0"),
    (np.eye(2), [[-2, 2]], MuInputError, "real full blocks"),
    (np.eye(2), [], MuInputError, "empty"),
    ("abc", [[1, 1]], MuTypeError, "numeric"),
    (np.zeros((0, 0)), [[1, 1]], MuInputError, "empty"),
])
def test_bad_input_names_the_problem(M, blk, err, words):
    for f in (mu_upper, mu_lower):
        with pytest.raises(err, match=words):
            f(M, blk)


def test_bad_options():
    with pytest.raises(MuInputError, match="method"):
        mu_upper(np.eye(2), [[1, 1]] * 2, method="magic")
    with pytest.raises(MuInputError, match="rtol"):
        mu_upper(np.eye(2), [[1, 1]] * 2, rtol=-1)
    with pytest.raises(MuInputError, match="restarts"):
        mu_lower(np.eye(2), [[1, 1]] * 2, restarts=0)


def test_bad_frequencies_and_unstable_loops():
    G = control.ss([[-1.0]], [[1.0]], [[1.0]], [[0.0]])
    for w, words in [([1.0, np.nan], "NaN"), ([-1.0, 1.0], "negative"), ([2.0, 1.0], "increasing")]:
        with pytest.raises(MuInputError, match=words):
            mu_sweep(G, [[1, 1]], w, executor="serial")
    with pytest.raises(UnstableSystemError, match="unstable"):
        mu_sweep(control.ss([[1.0]], [[1.0]], [[1.0]], [[0.0]]), [[1, 1]], [1.0], executor="serial")
    with pytest.raises(UnstableSystemError, match="imaginary axis"):
        mu_sweep(control.ss([[0.0]], [[1.0]], [[1.0]], [[0.0]]), [[1, 1]], [1.0], executor="serial")


# -- solver faults -----------------------------------------------------------------------------------
class FakePanic(BaseException):
    """Stands in for pyo3_runtime.PanicException (a BaseException, not an Exception)."""


def test_solver_panic_falls_back_to_a_certified_bound(monkeypatch, rng):
    import clarabel
    import cvxpy

    class PanickingSolver:
        def __init__(self, *a, **k):
            pass

        def solve(self):
            raise FakePanic("rust panic")

    def boom(*a, **k):
        raise FakePanic("rust panic")

    monkeypatch.setattr(clarabel, "DefaultSolver", PanickingSolver)  # our direct calls and cvxpy's
    monkeypatch.setattr(cvxpy.Problem, "solve", boom)                # every cvxpy backend
    M = crandn(rng, 5, 5)
    with pytest.warns(MuSolverWarning, match="LMI solver failed"):
        r = mu_upper(M, [[1, 1]] * 5, backend="clarabel")
    assert r.fallback and "FakePanic" in r.fallback
    assert r.verify()
    assert r.value <= mu_upper(M, [[1, 1]] * 5, method="osborne").value * (1 + 1e-9)


def test_sweep_survives_a_bad_point(monkeypatch):
    calls = {"n": 0}
    real = lmi_mod.solve_step

    def flaky(*a, **k):
        calls["n"] += 1
        if calls["n"] <= 3:  # the first point's every backend fails
            raise SdpFailure("injected failure")
        return real(*a, **k)

    monkeypatch.setattr(lmi_mod, "solve_step", flaky)
    G = control.ss(np.diag([-1.0, -2.0]), np.eye(2), [[1.0, 0.5], [0.2, 1.0]], np.zeros((2, 2)))
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", MuSolverWarning)
        # a mixed structure: complex ones are usually certified by the dual without any full SDP
        res = mu_sweep(G, [[-1, 0], [1, 1]], np.logspace(-1, 1, 5), executor="serial", refine=False, polish=0,
                       upper_options={"backend": "clarabel"})
    assert 0 in res.fallback_points and res.verify()


def test_nonoptimal_status_is_not_trusted_blindly(monkeypatch, rng):
    """A step whose status is not 'Solved' is still only used through its recomputed bound."""
    import mubounds.upper._sdp as sdp

    real = sdp.solve_step_clarabel

    def garbage(model, F, gmax, box, norm, tol=1e-7, time_limit=np.inf):
        r = real(model, F, gmax, box, norm, tol, time_limit)
        return sdp.StepResult(r.x * 0 + 1e-3, -1.0, "InsufficientProgress")

    monkeypatch.setattr(sdp, "solve_step_clarabel", garbage)
    M = crandn(rng, 4, 4)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", MuSolverWarning)
        r = mu_upper(M, [[1, 1]] * 4, backend="clarabel")
    assert r.verify()


# -- numerical edge cases ----------------------------------------------------------------------------
def test_edge_cases(rng):
    assert mu_upper(np.zeros((3, 3)), [[-1, 0], [2, 0]]).value == 0.0
    assert mu_lower(np.zeros((3, 3)), [[-1, 0], [2, 0]]).value == 0.0
    assert mu_upper([[2 + 1j]], [[-1, 0]]).value == pytest.approx(0.0, abs=1e-8)
    assert mu_upper([[-2.5]], [[-1, 0]]).value == pytest.approx(2.5, rel=1e-8)
    assert mu_lower([[-2.5]], [[-1, 0]]).value == pytest.approx(2.5, rel=1e-8)
    # reducible block-norm matrix (triangular): μ of a triangular M with scalar blocks is max |m_ii|
    T = np.triu(crandn(rng, 4, 4))
    up = mu_upper(T, [[1, 1]] * 4)
    assert up.verify() and up.value == pytest.approx(np.max(np.abs(np.diag(T))), rel=1e-4)
    assert mu_upper(T, [[1, 1]] * 4, method="osborne").verify()


def test_wide_dynamic_range(rng):
    """Entries spanning 1e-8..1e8: μ(DMD⁻¹) = μ(M) to 1e-6."""
    M = crandn(rng, 4, 4)
    D = np.diag([1e-4, 1.0, 1e4, 1e2])
    base = mu_upper(M, [[1, 1]] * 4).value
    scaled = mu_upper(D @ M @ np.linalg.inv(D), [[1, 1]] * 4)
    assert scaled.verify() and scaled.value == pytest.approx(base, rel=1e-6)
    assert mu_upper(1e8 * M, [[1, 1]] * 4).value == pytest.approx(1e8 * base, rel=1e-6)
    assert mu_upper(1e-8 * M, [[1, 1]] * 4).value == pytest.approx(1e-8 * base, rel=1e-6)


def test_nearly_singular_loop_and_size_one_blocks(rng):
    blk = [[1, 1], [-1, 0], [1, 2], [2, 1], [-1, 0]]
    M = crandn(rng, 1 + 1 + 2 + 1 + 1, 1 + 1 + 1 + 2 + 1)
    lo, up = mu_lower(M, blk), mu_upper(M, blk)
    assert lo.verify() and up.verify() and lo.value <= up.value * (1 + 1e-9)
    # M scaled so that μ = 1 exactly (at the lower bound's Δ): I − MΔ singular at unit size
    if lo.value > 0:
        lo1 = mu_lower(M / lo.value, blk)
        assert lo1.verify()


def test_time_budget_is_respected(rng):
    import time

    M = crandn(rng, 12, 12)
    t = time.perf_counter()
    mu_lower(M, [[1, 1]] * 12, restarts=10**6, max_iter=10**9, time_limit=0.2)
    assert time.perf_counter() - t < 5.0


# -- fuzz --------------------------------------------------------------------------------------------
block_rows = st.lists(st.one_of(
    st.tuples(st.integers(-2, -1), st.just(0)),
    st.tuples(st.integers(1, 2), st.just(0)),
    st.tuples(st.integers(1, 2), st.integers(1, 2)),
), min_size=1, max_size=4)


def ref_bound(M, s):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", MuSolverWarning)
        return mu_upper(M, s, backend="clarabel", time_limit=5.0).value


@settings(max_examples=60, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(rows=block_rows, seed=st.integers(0, 2**31 - 1), kind=st.sampled_from(["gauss", "lowrank", "illcond",
                                                                             "real", "huge", "tiny", "badscale",
                                                                             "nearreal"]),
       decades=st.floats(4.0, 16.0), eps_exp=st.floats(-14.0, -6.0))
def test_fuzz_certificates_hold(rows, seed, kind, decades, eps_exp):
    """Every bound verifies, lower ≤ LMI ≤ Osborne, and a reported gap is never below what another solver
    reaches: also for blocks scaled over up to 16 decades (``badscale``) and matrices real up to an
    imaginary part of 1e-14..1e-6 (``nearreal``, where real blocks' optima can sit at G → ∞)."""
    from mubounds import as_structure

    s = as_structure([list(r) for r in rows])
    rng = np.random.default_rng(seed)
    M = crandn(rng, s.p, s.m)
    if kind == "lowrank":
        M = np.outer(crandn(rng, s.p), crandn(rng, s.m))
    elif kind == "illcond":
        U, _, Vh = np.linalg.svd(M, full_matrices=False)
        M = (U * np.logspace(0, -8, U.shape[1])) @ Vh
    elif kind == "real":
        M = M.real
    elif kind == "huge":
        M = 1e6 * M
    elif kind == "tiny":
        M = 1e-6 * M
    elif kind == "badscale":
        d = 10.0 ** rng.uniform(-decades / 2, decades / 2, len(s))
        M = d[s.z_block][:, None] * M / d[s.w_block][None, :]
    elif kind == "nearreal":
        M = M.real + 1j * 10.0 ** eps_exp * M.imag
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", MuSolverWarning)
        up = mu_upper(M, s, time_limit=5.0)
        osb = mu_upper(M, s, method="osborne")
        lo = mu_lower(M, s, restarts=1, max_iter=50, time_limit=0.5)
    assert up.verify() and osb.verify() and lo.verify()
    assert lo.value <= up.value * (1 + 1e-7) + 1e-300
    assert up.value <= osb.value * (1 + 1e-7)
    if up.gap is not None:  # weak duality against the other solver's certified bound
        assert up.value * (1 - up.gap) <= ref_bound(M, s) * (1 + 1e-9)


# --- the generators that found the second round's defects (issue "No false certificate, second round") ------

@settings(max_examples=20, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(n=st.integers(2, 4), seed=st.integers(0, 2**31 - 1), decades=st.floats(0.0, 8.0),
       nilpotent=st.booleans())
def test_fuzz_branch_and_bound_on_nilpotent_and_badly_scaled_matrices(n, seed, decades, nilpotent):
    """Strictly upper-triangular M (μ = 0 exactly for real scalars: every MΔ is nilpotent) gets lower = 0;
    D M D⁻¹ over up to 8 decades keeps the bracket of M (μ is invariant): each lower below the other's upper."""
    from mubounds.bnb import mu_bnb

    rng = np.random.default_rng(seed)
    blk = [[-1, 0]] * n
    M = crandn(rng, n, n)
    if nilpotent:
        M = np.triu(M, 1)
    d = 10.0 ** rng.uniform(-decades / 2, decades / 2, n)
    r0 = mu_bnb(M, blk, rtol=0.05, max_nodes=60, time_limit=None)
    r = mu_bnb(d[:, None] * M / d[None, :], blk, rtol=0.05, max_nodes=60, time_limit=None)
    assert r0.verify() and r.verify()
    if nilpotent:
        assert r0.lower == 0.0 and r.lower == 0.0
    assert r.lower <= r0.upper * (1 + 1e-9) and r0.lower <= r.upper * (1 + 1e-9)


@settings(max_examples=12, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(seed=st.integers(0, 2**31 - 1), exponent=st.integers(-300, 300), tamper=st.sampled_from(
    ["level", "drop", "lower"]))
def test_fuzz_whole_axis_certificates_at_extreme_magnitudes_and_tampered(seed, exponent, tamper):
    """mu_peak of α·M is |α| times that of M for α = 10^±300 (both certificates verify, each lower bound below
    the other's upper), and a tampered certificate (the level at the lower bound's frequency put below the
    lower bound, an interval removed, the lower bound raised 10 %) is rejected."""
    import dataclasses

    from mubounds import mu_peak

    rng = np.random.default_rng(seed)
    n = 3
    A = rng.standard_normal((n, n))
    A -= (np.linalg.eigvals(A).real.max() + 0.3) * np.eye(n)
    sys = control.ss(A, rng.standard_normal((n, 2)), rng.standard_normal((2, n)), np.zeros((2, 2)))
    blk = [[-1, 0], [1, 1]]
    base = mu_peak(sys, blk)
    a = 10.0 ** exponent
    big = mu_peak(control.ss(sys.A, sys.B, a * sys.C, a * sys.D), blk)
    assert base.verify() and big.verify() and base.complete and big.complete
    assert big.lower <= a * base.upper * (1 + 1e-9) and a * base.lower <= big.upper * (1 + 1e-9)
    iv = base.intervals.copy()
    if tamper == "level":
        # the interval holding the lower bound's frequency claims less than the verified lower bound there:
        # false for sure (lowering some other interval may still be true where μ is below its level)
        k = int(np.flatnonzero((iv[:, 0] <= base.omega) & (base.omega <= iv[:, 1]))[0])
        iv[k, 2] = 0.9 * base.lower
        forged = dataclasses.replace(base, intervals=iv)
    elif tamper == "drop" and len(iv) > 1:
        forged = dataclasses.replace(base, intervals=np.delete(iv, len(iv) // 2, axis=0))
    else:
        forged = dataclasses.replace(base, lower=base.lower * 1.1 + 1e-12)
    assert not forged.verify()


@settings(max_examples=30, deadline=None)
@given(seed=st.integers(0, 2**31 - 1), zeta_exp=st.floats(-8.0, -1.0), w_exp=st.floats(-5.0, 5.0),
       c_exp=st.floats(-4.0, 4.0))
def test_fuzz_stability_verdict_of_slow_light_modes_is_scale_free(seed, zeta_exp, w_exp, c_exp):
    """A stable system with a light mode (ζ = 1e-8…0.1 at 1e-5…1e5 rad/s) is accepted, and so is its copy
    in another time unit (s → s/c): the verdict may not depend on the unit."""
    from mubounds.frequency import check_stable

    rng = np.random.default_rng(seed)
    z, w = 10.0 ** zeta_exp, 10.0 ** w_exp
    A = np.zeros((4, 4))
    A[:2, :2] = [[-z * w, w * np.sqrt(1 - z * z)], [-w * np.sqrt(1 - z * z), -z * w]]
    A[2:, 2:] = -np.diag(rng.uniform(0.5, 2.0, 2))
    T = np.eye(4) + 0.2 * rng.standard_normal((4, 4))
    A = T @ A @ np.linalg.inv(T)
    B, C = rng.standard_normal((4, 1)), rng.standard_normal((1, 4))
    c = 10.0 ** c_exp
    for Ax in (A, A / c):
        check_stable(control.ss(Ax, B, C, 0.0))
