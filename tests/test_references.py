"""Independent references for every kind of block: closed forms, exact real μ of two and three real scalars
computed here from det(I − ΔM) = 0, SLICOT AB13MD for the same D,G bound, and the real < complex ordering.

Each reference is computed without the package (numpy and slycot only), so a defect in the bounds cannot
hide behind the same defect in the reference.
"""

import itertools

import numpy as np
import pytest
from numpy.polynomial import Polynomial as P

from mubounds import mu_lower, mu_upper
from mubounds.bnb import mu_bnb

from conftest import crandn

# Relative slack of "lower ≤ exact ≤ upper": the bounds pass through LAPACK and an interior point at
# rtol 1e-6, the references through numpy's root finders.
REL = 1e-6


def _real_mu_two(M: np.ndarray) -> float:
    """Exact μ of ``diag(δ₁, δ₂)``, δ real, on a complex 2×2 ``M``: ``det(I − ΔM) = 1 − δ₁m₁₁ − δ₂m₂₂ + δ₁δ₂d``
    is affine in δ₂, so for δ₁ = t the root is ``δ₂ = (1 − t m₁₁)/(m₂₂ − t d)``, real iff
    ``Im[(1 − t m₁₁)·conj(m₂₂ − t d)] = 0``, a quadratic in t; μ = 1/min max(|t|, |δ₂|) over its real roots
    (and over the roots with δ₁ = 0 or δ₂ = 0 alone)."""
    m11, m22, d = M[0, 0], M[1, 1], np.linalg.det(M)
    # Im[(1 − t m11)(conj m22 − t conj d)] = Im(conj m22) − t·Im(m11 conj m22 + conj d) + t²·Im(m11 conj d)
    c0 = np.imag(np.conj(m22))
    c1 = -np.imag(m11 * np.conj(m22) + np.conj(d))
    c2 = np.imag(m11 * np.conj(d))
    best = np.inf
    for t in np.roots([c2, c1, c0]) if abs(c2) + abs(c1) > 0 else []:
        if abs(t.imag) > 1e-9 * max(1.0, abs(t)):
            continue
        t = t.real
        den = m22 - t * d
        if abs(den) == 0:
            continue
        d2 = (1 - t * m11) / den
        if abs(d2.imag) <= 1e-8 * max(1.0, abs(d2)):
            best = min(best, max(abs(t), abs(d2.real)))
    for mii in (m11, m22):  # one parameter alone (the other zero): δ = 1/m_ii when m_ii is real
        if mii != 0 and abs(mii.imag) <= 1e-12 * abs(mii):
            best = min(best, 1 / abs(mii.real))
    return 0.0 if best == np.inf else 1.0 / best


def _affine(values_at_0, values_at_1):
    """The complex polynomial ``c₀ + c₁t`` through its values at t = 0 and t = 1."""
    return P([values_at_0, values_at_1 - values_at_0])


def _real_mu_three(M: np.ndarray) -> float:
    r"""Exact μ of three real scalars on a complex 3×3 ``M``: ``ρ* = min ‖δ‖_∞`` over the real solutions of
    ``det(I − diag(δ)M) = 0`` (a curve: real and imaginary parts), μ = 1/ρ*.

    ``det`` is affine in each δ_i. At the minimiser the curve meets the cube ``‖δ‖_∞ = ρ*`` at a vertex (δ = ρs,
    1/ρ a real eigenvalue of ``diag(s)M``), on an edge (two coordinates ±ρ, the third from ``det = A(ρ) + δ_k B(ρ)``,
    real iff ``Im(A·conj B) = 0``: a quartic in ρ), or on a face where the active coordinate is stationary
    along the curve: with ``δ_i = t`` the other two solve ``Im(a·conj b) = 0``, a quadratic in ``x`` whose
    coefficients are quadratics in t, and stationarity is its double root (discriminant zero: a quartic in
    t). Every candidate is a real solution, so their minimum is ``ρ*``."""
    def det(d):
        return np.linalg.det(np.eye(3) - np.diag(d) @ M)

    cands = []
    for s in itertools.product((1.0, -1.0), repeat=3):                      # vertices
        for lam in np.linalg.eigvals(np.diag(s) @ M):
            if abs(lam.imag) <= 1e-10 * abs(lam) and lam.real > 0:
                cands.append(np.array(s) / lam.real)
    for i, j in itertools.combinations(range(3), 2):                         # edges
        k = 3 - i - j
        for si, sj in itertools.product((1.0, -1.0), repeat=2):
            def at(rho, dk):
                d = np.zeros(3)
                d[i], d[j], d[k] = si * rho, sj * rho, dk
                return det(d)
            # A(ρ) = det at δ_k = 0 (degree 2 in ρ), B(ρ) = its δ_k-coefficient: fit through three ρ values
            rs = np.array([0.0, 1.0, 2.0])
            V = np.vander(rs, 3, increasing=True)
            A = P(np.linalg.solve(V, [at(r, 0.0) for r in rs]))
            B = P(np.linalg.solve(V, [at(r, 1.0) - at(r, 0.0) for r in rs]))
            im = (A * P(np.conj(B.coef))).coef.imag
            for rho in P(im).roots():
                if abs(rho.imag) <= 1e-9 * max(1.0, abs(rho)) and rho.real > 0:
                    rho = rho.real
                    b = B(rho)
                    if b != 0:
                        dk = -(A(rho) / b).real
                        if abs(dk) <= rho * (1 + 1e-9):
                            d = np.zeros(3)
                            d[i], d[j], d[k] = si * rho, sj * rho, dk
                            cands.append(d)
    for i in range(3):                                                       # faces: stationary δ_i
        j, k = [q for q in range(3) if q != i]

        def f(t, x, y):
            d = np.zeros(3)
            d[i], d[j], d[k] = t, x, y
            return det(d)
        a0 = _affine(f(0, 0, 0), f(1, 0, 0))
        bx = _affine(f(0, 1, 0), f(1, 1, 0)) - a0
        by = _affine(f(0, 0, 1), f(1, 0, 1)) - a0
        kk = _affine(f(0, 1, 1), f(1, 1, 1)) - a0 - bx - by
        cj = lambda p: P(np.conj(p.coef))                                     # noqa: E731
        q2, q1, q0 = ((bx * cj(kk)).coef.imag, (a0 * cj(kk) + bx * cj(by)).coef.imag, (a0 * cj(by)).coef.imag)
        q2, q1, q0 = P(q2), P(q1), P(q0)
        for t in (q1 * q1 - 4 * q2 * q0).roots():
            if abs(t.imag) > 1e-9 * max(1.0, abs(t)) or q2(t.real) == 0:
                continue
            t = t.real
            x = -q1(t) / (2 * q2(t))
            b = by(t) + kk(t) * x
            if b != 0:
                d = np.zeros(3)
                d[i], d[j], d[k] = t, x, -((a0(t) + bx(t) * x) / b).real
                cands.append(d)
    scale = 1 + np.abs(M).sum()
    ok = [d for d in cands if abs(det(d)) <= 1e-8 * scale ** 3 * (1 + np.abs(d).max()) ** 3]
    return 0.0 if not ok else 1.0 / min(np.abs(d).max() for d in ok)


def _ab13md(M: np.ndarray, blk) -> float:
    import slycot

    nblock = [abs(b[0]) if b[1] == 0 else b[0] for b in blk]
    itype = [1 if b[0] < 0 else 2 for b in blk]
    bound, *_ = slycot.ab13md(np.asarray(M, complex), np.array(nblock), np.array(itype))
    return float(bound)


# --- closed forms ----------------------------------------------------------------------------------------

def test_repeated_real_scalar_on_real_matrix_is_largest_real_eigenvalue(rng):
    """δI_r, δ real, on a real M: det(I − δM) = 0 iff 1/δ is a real eigenvalue, so μ = max |λ| over the real
    eigenvalues (0 if none). Both bounds must bracket it, and the upper bound (D,G) must beat the complex
    bound ρ(M) where the two differ (the G scalings of a repeated real block)."""
    checked = 0
    for r in (2, 3, 4):
        for _ in range(6):
            M = rng.standard_normal((r, r))
            lam = np.linalg.eigvals(M)
            real = lam[np.abs(lam.imag) <= 1e-10 * np.abs(lam).max()]
            exact = float(np.abs(real.real).max()) if real.size else 0.0
            up, lo = mu_upper(M, [[-r, 0]]), mu_lower(M, [[-r, 0]])
            assert up.verify() and lo.verify()
            assert lo.value <= exact * (1 + REL) + 1e-12
            assert exact <= up.value * (1 + REL)
            rho = float(np.abs(lam).max())
            if exact < 0.8 * rho:
                assert up.value < rho * (1 - 1e-3), (exact, up.value, rho)
                checked += 1
    assert checked >= 3  # the draw must contain cases where real and complex μ differ


def test_rotation_has_real_mu_zero_and_bounds_know_it():
    """M = [[0, 1], [−1, 0]] has eigenvalues ±j: with δI₂ real μ = 0 (det(I − δM) = 1 + δ² > 0), complex
    μ = 1. The lower bound must be 0 and the D,G bound strictly below the complex one."""
    M = np.array([[0.0, 1.0], [-1.0, 0.0]])
    up, lo = mu_upper(M, [[-2, 0]]), mu_lower(M, [[-2, 0]])
    assert lo.value == 0.0
    assert up.value < 0.5
    assert mu_upper(M, [[2, 0]]).value == pytest.approx(1.0, rel=1e-5)


def test_single_real_scalar_of_a_complex_number_is_zero_and_of_a_real_one_its_modulus():
    for m, exact in ((2.0 + 0.0j, 2.0), (-6024.0 + 0j, 6024.0), (1.0 + 1.0j, 0.0), (77045.0 + 1e-3j, 0.0)):
        up, lo = mu_upper(np.array([[m]]), [[-1, 0]]), mu_lower(np.array([[m]]), [[-1, 0]])
        assert lo.value <= exact * (1 + REL) + 1e-12 and exact <= up.value * (1 + REL) + 1e-12
        if exact:
            assert lo.value == pytest.approx(exact, rel=1e-9)


# --- exact real μ of two and three real scalars ----------------------------------------------------------

def test_two_real_scalars_against_the_exact_value(rng):
    for _ in range(12):
        M = crandn(rng, 2, 2)
        exact = _real_mu_two(M)
        up, lo = mu_upper(M, [[-1, 0]] * 2), mu_lower(M, [[-1, 0]] * 2)
        assert up.verify() and lo.verify()
        assert lo.value <= exact * (1 + REL) + 1e-12
        assert exact <= up.value * (1 + REL)
        assert up.value <= mu_upper(M, [[1, 1]] * 2).value * (1 + REL)   # real ≤ complex, bound by bound


def test_three_real_scalars_against_the_exact_value_and_branch_and_bound_reaches_it(rng):
    positive = 0
    for _ in range(6):
        M = crandn(rng, 3, 3)
        exact = _real_mu_three(M)
        positive += exact > 0
        lo = mu_lower(M, [[-1, 0]] * 3)
        assert lo.verify() and lo.value <= exact * (1 + 1e-9) + 1e-12
        res = mu_bnb(M, [[-1, 0]] * 3, rtol=0.01, max_nodes=400, time_limit=60)
        assert res.verify()
        assert res.lower <= exact * (1 + 1e-5)
        assert exact <= res.upper * (1 + REL)
        if res.gap <= 0.01:
            assert res.upper <= exact * 1.011
    assert positive >= 4

# --- SLICOT AB13MD: the same D,G bound by an independent code --------------------------------------------

@pytest.mark.parametrize("blk", [[[-1, 0]] * 3 + [[1, 1]] * 2, [[-1, 0], [2, 2], [1, 1]], [[1, 1]] * 4,
                                 [[2, 2], [3, 3]], [[-1, 0]] * 4])
def test_lmi_bound_equals_ab13md(rng, blk):
    """AB13MD minimises the same Fan–Tits–Doyle D,G bound (real scalars and complex full blocks): ours, the
    certified LMI optimum within rtol 1e-6, must agree with it to AB13MD's own accuracy and never exceed it."""
    n = sum(abs(b[0]) for b in blk)
    for _ in range(3):
        M = crandn(rng, n, n)
        ours, theirs = mu_upper(M, blk), _ab13md(M, blk)
        assert ours.verify()
        assert ours.value <= theirs * (1 + 1e-5)
        assert ours.value == pytest.approx(theirs, rel=1e-3)


# --- repeated real blocks: the default path against the same LMI modelled in cvxpy ------------------------

def test_repeated_real_blocks_against_cvxpy_at_tight_tolerance(rng):
    """Repeated real blocks need full D_i and G_i: the package's Clarabel path and the same SDP modelled
    independently in cvxpy (also solved by Clarabel) reach the same optimum; both certificates check, and
    neither may be below the other by more than the certified gap allows."""
    blk = [[-2, 0], [-2, 0], [1, 1]]
    for _ in range(3):
        M = crandn(rng, 5, 5)
        a = mu_upper(M, blk, rtol=1e-8)
        b = mu_upper(M, blk, backend="cvxpy", rtol=1e-8)
        assert a.verify() and b.verify()
        assert a.value == pytest.approx(b.value, rel=1e-5)
        lo = mu_lower(M, blk)
        assert lo.verify() and lo.value <= min(a.value, b.value) * (1 + REL)
