"""Soundness of worst-case performance (mubounds.wcperf): a finite wc(α) upper bound only with robust stability
certified over the whole α-box and the whole frequency axis, checked against seeded random families with
destabilising δ's inside the box (brute force on a δ grid, numpy only); every candidate δ checked for
stability; the stored certificate re-checked by verify(); input errors."""

import dataclasses
import itertools

import control
import numpy as np
import pytest

from mubounds import MuInputError, frequency_response
from mubounds.errors import MuTypeError
from mubounds.wcperf import perturbed_gains, worst_case_performance
from mubounds.wcperf._perturbed import StateSpace, best_stable

W = np.r_[0.0, np.logspace(-2, 2, 12)]      # coarse on purpose: resonances fall between its points
ALPHAS = [0.0, 0.25, 0.5]


def lightly_damped_family(seed, n=1, modes=2):
    """A random stable loop: ``modes`` lightly damped pairs (ω_k ∈ [0.1, 10], ζ_k ∈ [0.003, 0.1]), ``n`` real
    parameters and a 1×1 performance channel, random input/output maps."""
    rng = np.random.default_rng(seed)
    A = np.zeros((2 * modes, 2 * modes))
    for i in range(modes):
        w, z = 10 ** rng.uniform(-1, 1), 10 ** rng.uniform(-2.5, -1)
        A[2 * i:2 * i + 2, 2 * i:2 * i + 2] = [[-z * w, w], [-w, -z * w]]
    B = 0.3 * rng.standard_normal((2 * modes, n + 1))
    C = 0.3 * rng.standard_normal((n + 1, 2 * modes))
    return control.ss(A, B, C, np.zeros((n + 1, n + 1)))


def delta_grid(n, alpha, points):
    g = np.linspace(-alpha, alpha, points)
    return np.array(list(itertools.product(g, repeat=n)))


def unstable_deltas(sys, n, deltas):
    """Which δ's (B, n) leave ``A + B_1 Δ C_1`` (D = 0) with an eigenvalue in Re ≥ 0 (numpy only)."""
    A, B, C = (np.asarray(x, float) for x in (sys.A, sys.B, sys.C))
    Acl = A[None] + (B[None, :, :n] * deltas[:, None, :]) @ C[:n]
    return np.max(np.linalg.eigvals(Acl).real, axis=1) >= 0


def destabilised_families(count, n, alpha=0.5, points=301):
    """The seeded generator: the first ``count`` seeds whose family has a destabilising δ in ``[−α, α]^n``
    (found on a δ grid), with that δ."""
    out = []
    for seed in itertools.count():
        sys = lightly_damped_family(seed, n)
        bad = unstable_deltas(sys, n, delta_grid(n, alpha, points))
        if bad.any():
            out.append((seed, sys))
            if len(out) == count:
                return out


@pytest.mark.parametrize("n", [1, 2])
def test_no_finite_upper_bound_where_a_delta_in_the_box_destabilises(n):
    # before the fix 2 of these 3 families had finite grid bounds at an α whose box holds an unstable member
    points = 801 if n == 1 else 41
    for seed, sys in destabilised_families(3, n):
        wc = worst_case_performance(sys, n, W, ALPHAS)
        G = frequency_response(sys, W)
        for j, a in enumerate(ALPHAS):
            deltas = delta_grid(n, a, points)
            unstable = unstable_deltas(sys, n, deltas)
            if unstable.any():          # an unstable member: wc(α) = ∞, no finite bound may be claimed
                assert np.isinf(wc.upper[j]) and wc.upper_status[j], (seed, a)
            if np.isfinite(wc.upper[j]):
                assert a == 0 or a * wc.stability.certificate.upper < 1
                brute = perturbed_gains(G, n, deltas[~unstable]).max()
                assert brute <= wc.upper[j] * (1 + 1e-9)
            else:
                assert wc.upper_status[j]
            assert wc.lower[j] <= wc.upper[j] * (1 + 1e-12)
        # where a δ of the box destabilises, the lower bound finds one too (the certificate's singular δ)
        assert np.isinf(wc.lower[-1]) and not wc.worst_delta_stable
        assert not StateSpace(*(np.asarray(x, float) for x in (sys.A, sys.B, sys.C, sys.D)), n).stable(wc.worst_delta)
        assert np.max(np.abs(wc.worst_delta)) <= ALPHAS[-1] * (1 + 1e-12)
        assert wc.verify()


def test_robustly_stable_alphas_keep_their_certified_bounds():
    # x' = (−p + δ)x + d: stable for every |δ| ≤ α < p; the whole-axis μ of M11 = 1/(s + p) is 1/p at ω = 0
    p = 2.0
    sys = control.ss([[-p]], [[1.0, 1.0]], [[1.0], [1.0]], np.zeros((2, 2)))
    wc = worst_case_performance(sys, 1, W, [0.0, 0.5, 1.5, 2.5], tighten=[0.5, 1.5])
    cert = wc.stability.certificate
    assert cert.complete and cert.upper == pytest.approx(1 / p, rel=0.02) and cert.upper >= 1 / p * (1 - 1e-9)
    assert wc.stability.margin == pytest.approx(1 / cert.upper)
    exact = [1 / p, 1 / (p - 0.5), 1 / (p - 1.5)]
    assert np.all(np.isfinite(wc.upper[:3])) and np.all(wc.lower[:3] <= np.array(exact) * (1 + 1e-9))
    assert np.all(np.array(exact) <= wc.upper[:3] * (1 + 1e-9))
    assert np.isinf(wc.upper[3]) and np.isinf(wc.lower[3]) and "destabilises" in wc.upper_status[3]
    assert wc.upper_status[:3] == ("", "", "") and wc.verify()


def test_verify_rejects_a_bound_beyond_the_certified_margin_or_a_foreign_certificate():
    sys = control.ss([[-2.0]], [[1.0, 1.0]], [[1.0], [1.0]], np.zeros((2, 2)))
    wc = worst_case_performance(sys, 1, W, [0.0, 1.0, 2.5])
    assert wc.verify() and np.isinf(wc.upper[2])
    raised = dataclasses.replace(wc, upper=np.r_[wc.upper[:2], 10.0])        # a finite bound at α = 2.5
    assert not raised.verify() and "margin" in raised.failure()
    other = worst_case_performance(control.ss([[-3.0]], [[1.0, 1.0]], [[1.0], [1.0]], np.zeros((2, 2))), 1, W,
                                   [0.0, 1.0])
    foreign = dataclasses.replace(wc, stability=other.stability)
    assert not foreign.verify() and "M11" in foreign.failure()
    assert not dataclasses.replace(wc, stability=None).verify()


def test_every_candidate_is_checked_for_stability():
    # the candidate of largest grid gain is stable; a smaller-gain one is not: the family's wc is ∞
    sys = control.ss([[-1.0]], [[1.0, 1.0]], [[1.0], [1.0]], np.zeros((2, 2)))
    G = frequency_response(sys, W)
    ss = StateSpace(*(np.asarray(x, float) for x in (sys.A, sys.B, sys.C, sys.D)), 1)
    best = best_stable(G, W, ss, np.array([[0.5], [3.0]]))     # gains 2 (stable) and 0.5 (pole at +2)
    assert not best.stable and best.delta[0] == 3.0 and np.isinf(best.value)
    assert list(ss.stable_many(np.array([[0.5], [0.999], [1.001], [3.0]]))) == [True, True, False, False]


@pytest.mark.parametrize("n_unc", [1.5, "1", True, 0, -1, 2, 3, None])
def test_n_unc_is_validated(n_unc):
    sys = control.ss([[-2.0]], [[1.0, 1.0]], [[1.0], [1.0]], np.zeros((2, 2)))
    with pytest.raises((MuInputError, MuTypeError), match="n_unc"):
        worst_case_performance(sys, n_unc, W, [0.0, 0.5])


@pytest.mark.parametrize("alphas", [[0.0, np.nan], [0.0, np.inf], [np.nan], [], [[0.0, 0.5]], [0.5, 0.2], [-0.1, 0.5]])
def test_alphas_are_validated(alphas):
    sys = control.ss([[-2.0]], [[1.0, 1.0]], [[1.0], [1.0]], np.zeros((2, 2)))
    with pytest.raises(MuInputError, match="alphas"):
        worst_case_performance(sys, 1, W, alphas)


@pytest.mark.parametrize("kw, word", [({"rtol": np.nan}, "rtol"), ({"max_nodes": 1.5}, "max_nodes"),
                                      ({"time_limit": -1.0}, "time_limit"),
                                      ({"seed_deltas": [[np.nan]]}, "seed_deltas")])
def test_options_are_validated(kw, word):
    sys = control.ss([[-2.0]], [[1.0, 1.0]], [[1.0], [1.0]], np.zeros((2, 2)))
    with pytest.raises(MuInputError, match=word):
        worst_case_performance(sys, 1, W, [0.0, 0.5], **kw)
