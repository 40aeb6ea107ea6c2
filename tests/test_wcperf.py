"""Worst-case performance (mubounds.wcperf): bounds against closed forms and a brute-force δ grid, the
branch-and-bound certificates, destabilisation, monotonicity in α."""

from __future__ import annotations

import dataclasses
import itertools

import control
import numpy as np
import pytest

from mubounds import MuInputError, frequency_response
from mubounds.wcperf import GainLeaf, perturbed_gains, worst_case_performance

W = np.r_[0.0, np.logspace(-2, 2, 12)]


def lowpass_family(poles):
    r"""``e/d = Σ_i 1/(s + p_i − δ_i)``: states ``x_i' = (−p_i + δ_i)x_i + d``, ``z_i = x_i``, ``e = Σ x_i``.
    Every term is a positive low-pass, so ``wc(α) = Σ_i 1/(p_i − α)`` (at ω = 0, all δ_i = α)."""
    n = len(poles)
    A = -np.diag(poles).astype(float)
    B = np.hstack([np.eye(n), np.ones((n, 1))])          # inputs: w_1..w_n (δ channels), d
    C = np.vstack([np.eye(n), np.ones((1, n))])          # outputs: z_1..z_n, e
    return control.ss(A, B, C, np.zeros((n + 1, n + 1)))


def random_family(seed, n=2, states=3):
    """A random stable loop with ``n`` real parameters and a 1×1 performance channel."""
    rng = np.random.default_rng(seed)
    A = rng.standard_normal((states, states))
    A -= (np.max(np.linalg.eigvals(A).real) + 1.0) * np.eye(states)
    B = 0.4 * rng.standard_normal((states, n + 1))
    C = 0.4 * rng.standard_normal((n + 1, states))
    return control.ss(A, B, C, np.zeros((n + 1, n + 1)))


@pytest.mark.parametrize("poles", [[2.0], [2.0, 4.0]])
def test_closed_form_is_bracketed_and_reached(poles):
    alphas = [0.0, 0.5, 1.0]
    wc = worst_case_performance(lowpass_family(poles), len(poles), W, alphas, tighten=[0.5, 1.0], rtol=0.01)
    exact = np.array([sum(1.0 / (p - a) for p in poles) for a in alphas])
    assert np.all(wc.lower <= exact * (1 + 1e-9)) and np.all(exact <= wc.upper * (1 + 1e-9))
    assert np.all(wc.gap <= 0.01)
    np.testing.assert_allclose(wc.lower, exact, rtol=1e-9)   # the vertex δ = α·1 is found
    assert wc.verify()


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_random_two_parameter_loops_against_a_delta_grid(seed):
    sys = random_family(seed)
    wc = worst_case_performance(sys, 2, W, [0.0, 1.0], tighten=[1.0], rtol=0.01, max_nodes=300)
    G = frequency_response(sys, W)
    grid = np.linspace(-1.0, 1.0, 41)
    deltas = np.array(list(itertools.product(grid, grid)))
    brute = float(perturbed_gains(G, 2, deltas).max())   # every grid δ is stable here: ‖δ‖·‖M11‖ small
    assert brute <= wc.upper[-1] * (1 + 1e-9)
    assert wc.lower[-1] <= wc.upper[-1]
    assert wc.lower[-1] >= brute * (1 - 1e-3)            # the search finds the grid's best (or better)
    assert wc.gap[-1] <= 0.01 and wc.verify()


def test_bounds_are_nondecreasing_in_alpha_and_tightened_near_instability():
    # three parameters; a δ of size 1 destabilises the loop, and at α = 0.75 the root LMI bound is 65% high
    wc = worst_case_performance(random_family(3, n=3), 3, W, [0.0, 0.25, 0.5, 0.75, 1.0],
                                tighten=[0.25, 0.5, 0.75, 1.0])
    assert np.all(np.diff(wc.upper) >= -1e-12) and np.all(np.diff(wc.lower) >= -1e-12)
    assert np.all(wc.lower <= wc.upper * (1 + 1e-12))
    assert np.isinf(wc.lower[-1]) and 1.0 not in wc.tightened      # wc(1) = ∞: nothing to tighten
    assert wc.tightened[0.75].nodes > 0 and wc.gap[3] <= 0.02 and wc.verify()


def test_a_destabilising_delta_gives_infinity():
    # x' = (−1 + δ)x + d: δ = 1.5 puts the pole at +0.5
    wc = worst_case_performance(lowpass_family([1.0]), 1, W, [0.0, 0.5, 1.5], tighten=[0.5, 1.5])
    assert np.isfinite(wc.lower[1]) and np.isinf(wc.lower[2]) and np.isinf(wc.upper[2])
    assert not wc.worst_delta_stable and abs(wc.worst_delta[0]) <= 1.5
    assert wc.upper[1] <= 2.0 * (1 + 0.02)  # 1/(1 − 0.5)


def test_verify_rejects_a_tampered_certificate():
    wc = worst_case_performance(lowpass_family([2.0, 4.0]), 2, W, [0.0, 1.0], tighten=[1.0], rtol=0.001)
    res = wc.tightened[1.0]
    assert res.partitions and wc.verify()
    k, leaves = next(iter(res.partitions.items()))
    bad = (dataclasses.replace(leaves[0], bound=0.5 * leaves[0].bound),) + leaves[1:]
    assert not dataclasses.replace(res, partitions={**res.partitions, k: bad}).verify(wc.response, 2)
    assert not dataclasses.replace(res, partitions={**res.partitions, k: leaves[1:]}).verify(wc.response, 2)
    assert isinstance(leaves[0], GainLeaf)


def test_tighten_must_name_a_listed_alpha():
    with pytest.raises(MuInputError, match="tighten"):
        worst_case_performance(lowpass_family([2.0]), 1, W, [0.0, 1.0], tighten=[0.7])
