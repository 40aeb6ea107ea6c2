"""Soundness of the real and mixed lower bounds (mubounds.lower): the exact μ of one real block (single or
repeated) against its closed form, point and stack, at magnitudes built by scaling; the mixed search with
other blocks against a block-diagonal closed form; the scale-free witness check of mu_lower; and the small
input/status defects of the upper-bound dispatcher and mu_bnb at μ = 0."""

import dataclasses

import control
import numpy as np
import pytest
import scipy.linalg as sla

from mubounds import MuInputError, mu_lower, mu_peak, mu_upper
from mubounds.bnb import Status, mu_bnb
from mubounds.results import LowerBound, check_lower_bound, check_lower_witness, check_singular_witness
from mubounds.structure import as_structure

MAGNITUDES = (2.27, 6024.0, 77045.0)
EXACT_RTOL = 1e-9     # the closed form is one eigenvalue: rounding ~κ·eps, κ ≲ 1e3 for these matrices


def with_real_eigenvalue(rng, k, lam=-1.0, spread=(1.5, 3.0)):
    """A complex k×k matrix ``S diag(λ, c_2..c_k) S⁻¹`` with one real eigenvalue ``λ`` and complex ones of
    larger modulus (``spread``·|λ|, phases away from 0 and π): for a repeated real scalar δI_k, ``μ = |λ|``
    exactly."""
    S = rng.standard_normal((k, k)) + 1j * rng.standard_normal((k, k))
    others = rng.uniform(*spread, k - 1) * np.exp(1j * rng.uniform(0.3, 2.8, k - 1)) * abs(lam)
    return S @ np.diag(np.r_[lam, others]) @ np.linalg.inv(S)


def closed_form_real(M):
    """``max |λ|`` over the real eigenvalues of ``M`` (independent: numpy only, real to 1e-9 relative)."""
    lam = np.linalg.eigvals(M)
    real = lam[np.abs(lam.imag) <= 1e-9 * np.abs(lam)]
    return float(np.max(np.abs(real.real), initial=0.0))


def _independent_singularity(M, delta):
    """|λ − 1| for the eigenvalue of MΔ nearest 1 (numpy only)."""
    return float(np.min(np.abs(np.linalg.eigvals(M @ delta) - 1.0)))


# --- one real block: exact ------------------------------------------------------------------------------------

@pytest.mark.parametrize("target", MAGNITUDES)
def test_repeated_real_block_stack_is_the_largest_real_eigenvalue(target):
    # the stack path used to miss the phase crossover (returned 0) at some points of such stacks
    for k, spread in ((2, (1.5, 3.0)), (3, (10.0, 30.0)), (4, (1.5, 3.0)), (4, (10.0, 30.0))):
        rng = np.random.default_rng(40 + k)
        Ms = np.array([target * with_real_eigenvalue(rng, k, spread=spread) for _ in range(6)])
        blk = [[-k, 0]]
        res = mu_lower(Ms, blk)
        for M, r in zip(Ms, res):
            assert closed_form_real(M) == pytest.approx(target, rel=1e-9)
            assert r.value == pytest.approx(target, rel=EXACT_RTOL), r.note
            assert r.verify() and _independent_singularity(M, r.delta) <= 1e-9
            assert np.allclose(r.delta, np.eye(k) * r.delta[0, 0]) and r.delta[0, 0].imag == 0   # δI, δ real
        assert res[0].value <= mu_upper(Ms[0], blk).value * (1 + 1e-9)
        # one matrix: the same exact value
        assert mu_lower(Ms[-1], blk).value == pytest.approx(target, rel=EXACT_RTOL)


@pytest.mark.parametrize("target", MAGNITUDES)
def test_siso_real_scalar_at_a_phase_crossover(target):
    # M11(jω) of a SISO loop at its phase crossover: real up to rounding of the frequency response; μ = |M|.
    # Off the crossover (a complex M) no real δ makes 1 − δM zero: μ = 0.
    phases = np.array([np.pi * (1 - 1e-14), np.pi, 1e-15, 0.3, 2.0])
    Ms = (target * np.exp(1j * phases))[:, None, None]
    res = mu_lower(Ms, [[-1, 0]])
    np.testing.assert_allclose(res.value[:3], target, rtol=EXACT_RTOL)
    assert np.all(res.value[3:] == 0.0)
    for M, r in zip(Ms, res):
        assert r.verify()
        if r.value:
            assert abs(1 - M[0, 0] * r.delta[0, 0]) <= 1e-9 and r.delta[0, 0].imag == 0


def test_real_block_invariances_and_real_below_complex():
    rng = np.random.default_rng(7)
    k = 3
    M = with_real_eigenvalue(rng, k, lam=0.8)
    blk = [[-k, 0]]
    base = mu_lower(M, blk).value
    assert base == pytest.approx(0.8, rel=EXACT_RTOL)
    for alpha in (-3.0, 1e-3, 250.0, 1j):          # μ(αM) = |α|μ(M) for real α; jM has no real eigenvalue
        v = mu_lower(alpha * M, blk).value
        assert v == (0.0 if alpha == 1j else pytest.approx(abs(alpha) * base, rel=EXACT_RTOL))
    T = rng.standard_normal((k, k)) + 1j * rng.standard_normal((k, k))   # δI commutes with any T
    assert mu_lower(T @ M @ np.linalg.inv(T), blk).value == pytest.approx(base, rel=1e-8)
    # real μ ≤ complex μ = ρ(M)
    assert base <= mu_lower(M, [[k, 0]]).value * (1 + 1e-12)


def test_no_real_eigenvalue_gives_zero_with_its_reason():
    rng = np.random.default_rng(3)
    S = rng.standard_normal((3, 3)) + 1j * rng.standard_normal((3, 3))
    M = S @ np.diag([1 + 1j, -2 + 0.5j, 0.3j]) @ np.linalg.inv(S)
    r = mu_lower(M, [[-3, 0]])
    assert r.value == 0.0 and not np.any(r.delta) and "no real eigenvalue" in r.note


# --- mixed structures: the other blocks still work -----------------------------------------------------------

@pytest.mark.parametrize("c", [0.5, 3.0])
def test_mixed_block_diagonal_closed_form_point_and_stack(c):
    # M = blockdiag(A, c) with blk [[-3, 0], [1, 1]]: μ = max(real μ of A, |c|). The stack search used to
    # return 0 here (its screening spent the restorations on complex eigenvalues that cannot become real).
    blk = [[-3, 0], [1, 1]]
    rng = np.random.default_rng(3)
    Ms = []
    for _ in range(3):
        A = 2.27 * with_real_eigenvalue(rng, 3)
        Ms.append(sla.block_diag(A, np.array([[c * np.exp(1j * rng.uniform(0, 2 * np.pi))]])))
    Ms = np.array(Ms)
    exact = max(2.27, c)
    stack = mu_lower(Ms, blk)
    for M, r in zip(Ms, stack):
        assert r.value == pytest.approx(exact, rel=1e-7), r.note
        assert r.verify() and _independent_singularity(M, r.delta) <= 1e-6
        assert r.value <= mu_upper(M, blk).value * (1 + 1e-9)
    assert mu_lower(Ms[0], blk).value == pytest.approx(exact, rel=1e-7)


# --- the witness check of mu_lower ---------------------------------------------------------------------------

def test_the_residual_test_alone_is_vacuous_and_check_lower_bound_is_not():
    # a huge Δ with MΔ strictly upper triangular: det(I − MΔ) = 1, yet σ_min(I − ΔM) ≤ tol(1 + ‖M‖‖Δ‖)
    rng = np.random.default_rng(5)
    s = as_structure([[-1, 0]] * 3)
    M = np.triu(rng.standard_normal((3, 3)), 1).astype(complex)
    delta = np.diag([3e40, -2e40, 1e40]).astype(complex)
    assert check_lower_witness(M, s, delta, 1 / 3e40)
    assert not check_lower_bound(M, s, delta, 1 / 3e40)
    forged = LowerBound(1 / 3e40, delta, "forged", s, M)
    assert not forged.verify()


def test_an_off_diagonal_delta_on_a_balanced_matrix_is_refused_by_the_structure_check_alone():
    """``M = [[0, 1], [1, 0]]`` with two complex scalars is balanced (D = I) and has ``μ = 1``; the unstructured
    ``Δ = [[0, 1], [0, 0]]`` makes ``I − MΔ`` singular with zero diagonal blocks, so only the structure check can
    refuse the claim ``μ ≥ 100``."""
    s = as_structure([[1, 1], [1, 1]])
    M = np.array([[0, 1], [1, 0]], complex)
    delta = np.array([[0, 1], [0, 0]], complex)
    assert _independent_singularity(M, delta) < 1e-12
    chk = check_lower_bound(M, s, delta, 100.0)
    assert not chk and not chk.structured
    assert not LowerBound(100.0, delta, "forged", s, M).verify()


def test_a_near_witness_on_an_unbalanced_matrix_is_refused_by_the_eigenvalue_test():
    """``M = [[0, 1e4], [1e-4·1, 0]]`` with two complex scalars: ``μ = 1``. ``Δ = 0.999·I`` leaves ``MΔ`` an
    eigenvalue 0.999 (``I − MΔ`` not singular), but ``σ_min(I − ΔM) ≈ 2e-7`` passes the residual test at the
    scale ``1 + ‖M‖‖Δ‖ ≈ 1e4``: the eigenvalue test at its own tolerance must refuse the claim ``μ ≥ 1/0.999``."""
    s = as_structure([[1, 1], [1, 1]])
    M = np.array([[0, 1e4], [1e-4, 0]], complex)
    delta = 0.999 * np.eye(2, dtype=complex)
    assert check_lower_witness(M, s, delta, 1 / 0.999)
    assert abs(_independent_singularity(M, delta) - 1e-3) < 1e-9
    assert not check_lower_bound(M, s, delta, 1 / 0.999)
    assert not LowerBound(1 / 0.999, delta, "forged", s, M).verify()


def test_every_mu_lower_result_passes_the_scale_free_check():
    # before the fix the mixed stack returned 2.5e-16 "bounds" whose Δ ~ 4e15 passed only the residual test
    blk = [[-3, 0], [1, 1]]
    s = as_structure(blk)
    rng = np.random.default_rng(15)
    A = 2.27 * with_real_eigenvalue(rng, 3)
    M = sla.block_diag(A, np.array([[3.0 * np.exp(1j * rng.uniform(0, 6))]]))
    for r in mu_lower(np.array([M, 1.0001 * M]), blk):
        assert check_singular_witness(r.matrix, s, r.delta, r.value)
        assert r.value == 0 or r.value >= 1.0


def test_diagonal_similarity_leaves_the_mixed_lower_bound_a_valid_one():
    blk = [[-1, 0], [-1, 0], [1, 1]]
    s = as_structure(blk)
    rng = np.random.default_rng(9)
    M0 = rng.standard_normal((3, 3)) + 1j * rng.standard_normal((3, 3))
    d = np.array([1e-4, 1.0, 1e4])
    M = d[:, None] * M0 / d[None, :]        # D M D⁻¹: μ unchanged
    r0, r = mu_lower(M0, blk), mu_lower(M, blk)
    up = mu_upper(M0, blk).value
    for res in (r0, r):
        assert res.verify() and 0 < res.value <= up * (1 + 1e-7)
        assert check_singular_witness(res.matrix, s, res.delta, res.value)
    assert r.value == pytest.approx(r0.value, rel=0.02)


# --- small input / status defects ----------------------------------------------------------------------------

def test_unknown_upper_options_name_the_key_and_the_valid_ones():
    with pytest.raises(MuInputError, match=r"\['rtl'\].*max_steps"):
        mu_upper(np.eye(2), [[1, 1]] * 2, rtl=1e-3)
    sys = control.ss([[-1.0]], [[1.0]], [[1.0]], [[0.0]])
    with pytest.raises(MuInputError, match="maxsteps"):
        mu_peak(sys, [[1, 1]], upper_options={"maxsteps": 3})
    with pytest.raises(MuInputError, match="upper_options"):
        mu_bnb(np.eye(2), [[-1, 0]] * 2, upper_options={"maxsteps": 3})


@pytest.mark.parametrize("M, blk", [
    (1j * np.eye(2), [[-2, 0]]),                                  # no real eigenvalue: real μ = 0
    (np.array([[1j, 0.5], [0.0, -2j]]), [[-1, 0], [-1, 0]]),      # triangular, imaginary diagonal
])
def test_mu_bnb_reports_zero_with_no_gap_when_mu_is_zero(M, blk):
    for goal in (None, 1.0):
        r = mu_bnb(M, blk, max_nodes=50, goal=goal)
        assert r.upper == 0.0 and r.lower == 0.0
        assert r.status is Status.ZERO and r.gap == 0.0
        assert r.verify().ok
        # a ZERO claim still needs its certificate: with the root bound raised it no longer verifies
        raised = dataclasses.replace(r, root=dataclasses.replace(r.root, value=1.0))
        assert not raised.verify().ok


def test_an_unstructured_singular_witness_is_refused_whatever_its_norms():
    """Δ = v₁u₁ᴴ/σ₁ (M = UΣVᴴ) makes I − ΔM singular with σ̄(Δ) = 1/σ̄(M) and its diagonal blocks of norm
    ≤ 1/σ̄(M): every test but the structure's passes, and value = σ̄(M) would be above μ. Refused."""
    rng = np.random.default_rng(11)
    M = rng.standard_normal((4, 4)) + 1j * rng.standard_normal((4, 4))
    s = as_structure([[1, 1], [1, 1], [2, 2]])
    u, sv, vh = np.linalg.svd(M)
    delta = np.outer(vh[0].conj(), u[:, 0].conj()) / sv[0]
    assert np.linalg.svd(np.eye(4) - delta @ M, compute_uv=False)[-1] < 1e-12    # singular: the forgery is good
    assert sv[0] > mu_upper(M, s).value * 1.01                                      # and its value is above μ
    assert not check_lower_bound(M, s, delta, float(sv[0])).ok
    good = mu_lower(M, s)
    assert good.verify()
    assert not dataclasses.replace(good, delta=delta, value=float(sv[0])).verify()


def test_mu_lower_returns_zero_when_its_search_hands_back_a_false_witness(monkeypatch):
    """The search inside mu_lower is not trusted: a candidate whose value was inflated ×3 (its Δ then has
    block norms 1/(3μ) and I − ΔM is not singular) fails the re-check, and mu_lower falls back to 0."""
    import mubounds.lower as low

    rng = np.random.default_rng(12)
    M = rng.standard_normal((4, 4)) + 1j * rng.standard_normal((4, 4))
    blk = [[1, 1], [-1, 0], [2, 2]]
    honest = mu_lower(M, blk)
    assert honest.value > 0 and honest.verify()
    real = low.lower_bound_point

    def inflated(*args, **kw):
        pt = real(*args, **kw)
        return dataclasses.replace(pt, value=pt.value * 3.0)

    monkeypatch.setattr(low, "lower_bound_point", inflated)
    res = mu_lower(M, blk)
    assert res.value == 0.0 and "rejected" in res.note and res.verify()
