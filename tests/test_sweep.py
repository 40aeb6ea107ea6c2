"""Frequency sweeps: known μ curves, peak refinement, executors (process pool, Dask)."""

import warnings

import control
import numpy as np
import pytest

from mubounds import frequency_response, mu_sweep


def _lightly_damped(zeta=0.01, wn=3.0):
    # 2×2 system with a resonance: one full block → μ = σ̄(G(jω)), sharp peak near wn
    A = np.array([[0.0, 1.0], [-wn**2, -2 * zeta * wn]])
    B = np.array([[0.0, 0.0], [1.0, 0.3]])
    C = np.array([[1.0, 0.0], [0.2, 1.0]])
    return control.ss(A, B, C, np.zeros((2, 2)))


def test_frequency_response_matches_python_control():
    G = _lightly_damped()
    w = np.logspace(-1, 1, 7)
    ours = frequency_response(G, w)
    ref = np.array([G(1j * wk) for wk in w])
    np.testing.assert_allclose(ours, ref, rtol=1e-10, atol=1e-12)


def test_one_full_block_sweep_is_sigma_max_and_refined_peak():
    G = _lightly_damped()
    w = np.logspace(-1, 1, 15)  # coarse: the resonance at 3 rad/s falls between grid points
    res = mu_sweep(G, [[2, 2]], w, executor="serial")
    sig = np.linalg.norm(frequency_response(G, w), 2, axis=(1, 2))
    np.testing.assert_allclose(res.upper, sig, rtol=1e-7)
    dense = np.logspace(np.log10(2.9), np.log10(3.1), 4001)
    true_peak = np.linalg.norm(frequency_response(G, dense), 2, axis=(1, 2)).max()
    assert res.refined and res.peak == pytest.approx(true_peak, rel=1e-3)
    assert res.peak > 1.5 * sig.max()  # the grid alone misses it badly
    assert res.peak_lower == pytest.approx(res.peak, rel=1e-3) and res.verify()


def test_first_order_loop_with_one_real_parameter():
    """M(s) = k/(s + a) with one real δ: the loop s + a − kδ is stable for all |δ| < a/k, so real μ peaks at
    ω = 0 with μ = k/a and is zero at every ω > 0 (M(jω) not real)."""
    a, k = 2.0, 3.0
    G = control.ss([[-a]], [[1.0]], [[k]], [[0.0]])
    w = np.r_[0.0, np.logspace(-2, 2, 9)]
    res = mu_sweep(G, [[-1, 0]], w, executor="serial", refine=False)
    assert res.upper[0] == pytest.approx(k / a, rel=1e-8)
    assert np.all(res.upper[1:] < 1e-6)
    assert res.peak_lower == pytest.approx(k / a, rel=1e-8) and res.peak_omega == 0.0
    # complex μ is |M(jω)| everywhere
    resc = mu_sweep(G, [[1, 1]], w[1:], executor="serial", refine=False)
    np.testing.assert_allclose(resc.upper, k / np.abs(1j * w[1:] + a), rtol=1e-7)


def test_process_pool_and_dask_agree_with_serial():
    G = _lightly_damped()
    G = control.append(G, control.ss([[-1.0]], [[1.0]], [[0.5]], [[0.0]]))
    w = np.logspace(-1, 1, 16)
    blk = [[1, 1], [1, 1], [-1, 0]]
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        serial = mu_sweep(G, blk, w, executor="serial", refine=False)
        pooled = mu_sweep(G, blk, w, executor="auto", refine=False)
    # Other processes get other chunks of the stack, and the structured solver's batched products round
    # differently with the batch size, which can move a stopping decision: every bound is within rtol = 1e-6
    # of the same LMI optimum, so the upper bounds agree to 2e-6. The lower bounds are computed per point.
    np.testing.assert_allclose(serial.upper, pooled.upper, rtol=2e-6)
    np.testing.assert_array_equal(serial.lower, pooled.lower)
    distributed = pytest.importorskip("distributed")
    with distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True,
                                  dashboard_address=None) as cluster, distributed.Client(cluster) as client:
        dsk = mu_sweep(G, blk, w, executor=client.get_executor(), refine=False)
    np.testing.assert_allclose(serial.upper, dsk.upper, rtol=2e-6)
    np.testing.assert_array_equal(serial.lower, dsk.lower)


def test_peak_at_the_grid_edge_is_flagged_and_data_input_checked():
    G = control.ss([[-1e-3]], [[1.0]], [[1.0]], [[0.0]])  # |G| largest as ω → 0
    res = mu_sweep(G, [[1, 1]], np.logspace(-1, 1, 9), executor="serial")
    assert res.peak_at_edge and res.peak_omega == pytest.approx(0.1) and not res.refined
    from mubounds import MuInputError

    with pytest.raises(MuInputError, match="nw = len"):
        mu_sweep(np.zeros((3, 1, 1)), [[1, 1]], [1.0, 2.0], executor="serial")
    with pytest.raises(MuInputError, match="omega is required"):
        mu_sweep(np.zeros((3, 1, 1)), [[1, 1]], None, executor="serial")


def test_progress_is_a_callback_or_log_lines_never_terminal_output(capsys, caplog):
    import logging

    import control

    np.random.seed(2)  # control.rss draws from numpy's global generator
    sys = control.rss(3, 2, 2)
    seen = []
    mu_sweep(sys, [[1, 1]] * 2, np.logspace(-1, 1, 10), executor="serial", lower=False,
             progress=lambda label, done, total: seen.append((label, done, total)))
    assert seen and seen[-1][1] == seen[-1][2] and all(b[1] >= a[1] for a, b in zip(seen, seen[1:]))
    with caplog.at_level(logging.INFO, logger="mubounds.sweep"):
        mu_sweep(sys, [[1, 1]] * 2, np.logspace(-1, 1, 10), executor="serial", lower=False, progress=True)
    out = capsys.readouterr()
    msgs = [r.getMessage() for r in caplog.records]
    assert any("mu sweep" in m for m in msgs)
    # whatever reaches the terminal came through logging handlers (another test may have installed one)
    for line in (out.out + out.err).splitlines():
        assert any(m in line for m in msgs), line
