"""Whole-axis certificates (mubounds.mu_peak): the bound holds between grid points, at ω = 0 and ω = ∞."""

import control
import numpy as np
import pytest

from mubounds import MuInputError, UnstableSystemError, as_structure, mu_lower, mu_peak, mu_sweep, mu_upper
from mubounds.axis._cover import response

KINDS = {"complex": [[1, 1]] * 3, "mixed": [[-1, 0], [1, 1], [2, 2]], "real": [[-1, 0]] * 3,
         "full": [[3, 3]]}


def _system(kind, seed):
    s = as_structure(KINDS[kind])
    np.random.seed(seed)  # control.rss draws from numpy's global generator
    return control.rss(8, s.p, s.m, strictly_proper=seed % 2 == 0)


@pytest.mark.parametrize("zeta", [1e-2, 1e-4, 1e-6])
def test_a_lightly_damped_resonance_is_never_missed(zeta):
    """σ̄ of ω₀²/(s² + 2ζω₀s + ω₀²) peaks at 1/(2ζ√(1−ζ²)), in a band of relative width ~ζ that any grid
    misses: the certified bound is above the exact peak, and within a few ε of it."""
    w0 = 3.0
    r = mu_peak(control.tf([w0 ** 2], [1, 2 * zeta * w0, w0 ** 2]), [[1, 1]])
    exact = 1.0 / (2.0 * zeta * np.sqrt(1.0 - zeta ** 2))
    assert r.complete and r.verify()
    assert exact <= r.upper <= exact * (1 + 4e-3)
    assert r.lower >= 0.98 * r.upper
    assert abs(r.peak_omega - w0) <= 2 * zeta * w0 + 1e-2 * w0  # the level is set at the resonance


@pytest.mark.parametrize("kind", list(KINDS))
@pytest.mark.parametrize("seed", [1, 2])
def test_no_grid_point_exceeds_the_certified_bound(kind, seed):
    """A dense grid (800 log points over nine decades, ω = 0 and ω = ∞; 20 000 in benchmarks/axis_certificates.py):
    every pointwise LMI bound and
    every lower bound stays below ``upper``; the intervals cover [0, ∞]."""
    sys, blk = _system(kind, seed), KINDS[kind]
    r = mu_peak(sys, blk)
    assert r.complete and r.verify()
    assert r.intervals[0, 0] == 0.0 and r.intervals[:, 1].max() == np.inf
    A, B, C, D = r._system
    w = np.r_[0.0, np.logspace(-4, 5, 800), np.inf]
    ups = mu_upper(response(A, B, C, D, w), blk)
    assert np.all(ups.value <= r.upper * (1 + 1e-9))
    assert r.lower <= r.upper
    # the certified bound is within a few ε of the pointwise peak
    assert r.upper <= float(np.max(ups.value)) * 1.01
    if kind in ("complex", "full"):
        assert r.lower >= 0.98 * r.upper


def test_a_real_mu_peak_exactly_at_zero_frequency_is_inside_the_covering():
    """Real μ of k/(s/a + 1)·[[1, 1], [1, 1]]-like loops is |M(0)| at ω = 0 and falls away from the real axis:
    the covering starts at ω = 0 itself, so the bound is at least μ(M(0))."""
    a = 0.5
    sys = control.ss([[-a, 0.0], [0.0, -2 * a]], [[1.0, 0.3], [0.2, 1.0]], [[a, 0.0], [0.1, 2 * a]], np.zeros((2, 2)))
    blk = [[-1, 0], [-1, 0]]
    r = mu_peak(sys, blk)
    m0 = mu_lower(response(*r._system, np.array([0.0]))[0], blk).value
    assert r.complete and r.verify() and r.upper >= m0 > 0


def test_a_sub_range_and_the_interval_cap():
    sys, blk = _system("mixed", 3), KINDS["mixed"]
    r = mu_peak(sys, blk, omega_range=(0.5, 20.0))
    assert r.complete and r.verify()
    assert r.intervals[:, 0].min() == 0.5 and r.intervals[:, 1].max() == 20.0
    capped = mu_peak(control.tf([9.0], [1, 6e-6, 9.0]), [[1, 1]], max_intervals=1)
    # one interval cannot cover a resonance of ζ = 1e-6: the cap must stop the covering, and say so
    assert capped.verify() and not capped.complete and len(capped.intervals) <= 1
    assert capped.upper == np.inf and capped.uncovered and "interval cap" in capped.status


def test_a_tampered_certificate_fails_verification():
    from dataclasses import replace

    r = mu_peak(_system("complex", 4), KINDS["complex"])
    iv = r.intervals.copy()
    k = int(np.argmax(iv[:, 2]))
    iv[k, 2] *= 0.9  # claim a lower level than the scalings certify there
    assert r.verify() and not replace(r, intervals=iv).verify()


def test_bad_input_gets_the_package_errors():
    sys = _system("complex", 5)
    with pytest.raises(MuInputError, match="omega_range"):
        mu_peak(sys, KINDS["complex"], omega_range=(2.0, 1.0))
    with pytest.raises(MuInputError, match="structure needs"):
        mu_peak(sys, [[1, 1]] * 2)
    with pytest.raises(UnstableSystemError):
        mu_peak(control.tf([1.0], [1.0, -1.0]), [[1, 1]])


def test_a_sweep_can_carry_its_whole_axis_certificate():
    sys, blk = _system("mixed", 6), KINDS["mixed"]
    sw = mu_sweep(sys, blk, np.logspace(-2, 2, 12), certify=True, executor="serial")
    assert sw.certificate is not None and sw.certificate.complete and sw.verify()
    assert sw.certificate.upper >= sw.peak * (1 - 1e-9)
    with pytest.raises(MuInputError, match="certify"):
        mu_sweep(np.ones((3, 4, 4)), blk, [1.0, 2.0, 3.0], certify=True)


def test_the_covering_is_proven_without_the_pencil_on_a_small_system():
    """Lipschitz steps (resolvent bound on ‖M′‖) re-prove μ ≤ upper on all of [0, ∞] from the certificate's
    scalings alone; a level below the peak is refuted (no scalings have a margin at the peak)."""
    from dataclasses import replace

    r = mu_peak(_system("complex", 11), KINDS["complex"])
    ok, steps, _ = r.verify_rigorous(max_steps=20000)
    assert ok is True and steps > 1
    low = replace(r, upper=0.99 * float(np.max(r.intervals[:, 2])) / 1.002)
    assert low.verify_rigorous(max_steps=20000)[0] is False


def test_a_peak_at_high_frequency_is_covered():
    """A resonance at 2e4 rad/s (beyond where a study's grid usually stops) beside a slow pole, two complex
    scalars: the certified bound is at least the pointwise bound at the resonance (≈ 1/(2ζ))."""
    w0, zeta = 2e4, 1e-3
    res = control.tf([w0 ** 2], [1, 2 * zeta * w0, w0 ** 2])
    G = control.append(res, control.tf([0.5], [1, 1]))
    r = mu_peak(G, [[1, 1], [1, 1]])
    at = mu_upper(response(*r._system, np.array([w0]))[0], [[1, 1], [1, 1]]).value
    assert r.complete and r.verify() and r.upper >= at * (1 - 1e-9) and r.upper >= 0.99 / (2 * zeta)
