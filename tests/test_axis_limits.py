"""Whole-axis certificates (mubounds.mu_peak) at the limits: time limits, poles on the stability boundary, a
stability test that does not depend on the time unit, and gains near the ends of the floating-point range.

Every case is seeded. Each test names the defect it guards against; on the code before the fix each one
failed (a raw error, a finite certificate of an unbounded response, a refused stable system, a false bound).
"""

import time
from dataclasses import replace

import control
import numpy as np
import pytest

import mubounds.axis as axis
from mubounds import UnstableSystemError, as_structure, check_stable, mu_peak, mu_sweep

MIXED = [[-1, 0], [1, 1], [2, 2]]  # a real scalar, a complex scalar, a full 2×2 block
# Wall-clock slack past time_limit: one carving, one point LMI cut by its own limit, on a loaded 2-core machine.
SLACK = 3.0
# The covering's carving margin (mu_peak's default eps): the certified bound is within a few of it of the peak.
EPS = 2e-3


def _resonance(w0: float, zeta: float, dt: float = 0.0) -> control.StateSpace:
    """``w0²/(s² + 2ζ w0 s + w0²)`` (H∞ norm ``1/(2ζ√(1 − ζ²))`` at ``w0√(1 − 2ζ²)``) in a realisation
    whose entries all scale with w0 (python-control's tf → ss drops the dynamics of tiny coefficients)."""
    A = np.array([[0.0, w0], [-w0, -2 * zeta * w0]])
    sys = control.ss(A, [[0.0], [w0]], [[1.0, 0.0]], [[0.0]])
    return control.c2d(sys, dt, "tustin") if dt else sys


def _peak(zeta: float) -> float:
    return 1.0 / (2 * zeta * np.sqrt(1 - zeta ** 2))


def _mixed_system(seed: int) -> control.StateSpace:
    s = as_structure(MIXED)
    np.random.seed(seed)  # control.rss draws from numpy's global generator
    return control.rss(6, s.p, s.m)


def _time_scaled(sys: control.StateSpace, c: float) -> control.StateSpace:
    """``G(s/c)``: ``(cA, cB, C, D)``, every pole multiplied by c."""
    return control.ss(c * sys.A, c * sys.B, sys.C, sys.D)


# (3) time_limit ---------------------------------------------------------------------------------------------

@pytest.mark.parametrize("lower", [True, False])
@pytest.mark.parametrize("limit", [1e-3, 0.05, 0.4])
def test_any_time_limit_returns_an_honest_certificate_in_time(limit, lower):
    """Shorter than the grid phase (the old code raised ``M is empty`` with ``lower=True``): the result is an
    incomplete certificate (``upper = inf``, the time limit named) or a complete one, it verifies, and it is
    returned within ``time_limit + SLACK``."""
    sys = _mixed_system(1)
    t = time.perf_counter()
    r = mu_peak(sys, MIXED, time_limit=limit, lower=lower)
    assert time.perf_counter() - t <= limit + SLACK
    assert r.verify(), r.failure()
    if r.complete:
        assert np.isfinite(r.upper) and r.lower <= r.upper
    else:
        assert r.upper == np.inf and r.uncovered and "time limit" in r.status
        assert r.lower <= r.covered_upper or not len(r.intervals)


def test_an_incomplete_certificate_bounds_its_covered_part():
    """Cut during the covering of a ζ = 1e-4 resonance: the covered intervals' level ``covered_upper`` is a
    bound there (verified), ``upper = inf``, and the complete run bounds the exact peak."""
    sys, exact = _resonance(3.0, 1e-4), _peak(1e-4)
    full = mu_peak(sys, [[1, 1]])
    assert full.complete and exact <= full.upper <= exact * (1 + 2 * EPS)
    for limit in (0.02, 0.1):
        r = mu_peak(sys, [[1, 1]], time_limit=limit)
        assert r.verify(), r.failure()
        assert r.complete or (r.upper == np.inf and "time limit" in r.status)


def test_every_phase_gets_only_the_time_left(monkeypatch):
    """The point LMIs (grid, refinement, covering) and the lower-bound search are handed at most the time
    left before the deadline (the old code passed no limit, so a 30 s run took up to 38.6 s)."""
    limit = 20.0
    seen = {"upper": [], "lower": []}
    real_upper, real_lower = axis.mu_upper, axis.mu_lower
    import mubounds.axis._cover as cover_mod

    def upper(*a, **k):
        seen["upper"].append(k.get("time_limit"))
        return real_upper(*a, **k)

    def lower(*a, **k):
        seen["lower"].append((k.get("time_limit"), len(a[0])))
        return real_lower(*a, **k)

    monkeypatch.setattr(axis, "mu_upper", upper)
    monkeypatch.setattr(cover_mod, "mu_upper", upper)
    monkeypatch.setattr(axis, "mu_lower", lower)
    r = mu_peak(_mixed_system(2), MIXED, time_limit=limit)
    assert r.complete and r.verify()
    assert seen["upper"] and all(tl is not None and 0 < tl <= limit for tl in seen["upper"])
    assert len(seen["lower"]) == 1
    tl, n = seen["lower"][0]
    assert tl is not None and 0 < tl * n <= limit


# (4) poles on the imaginary axis / the unit circle ------------------------------------------------------------

AXIS_POLES = {
    "at ±j": control.ss([[0.0, 1.0], [-1.0, 0.0]], [[0.0], [1.0]], [[1.0, 0.0]], [[0.0]]),
    "integrator": control.ss([[0.0]], [[1.0]], [[1.0]], [[0.0]]),
    "zeta 2.5e-14 at 2": control.ss(control.tf([1.0, 2.0], [1.0, 1e-13, 4.0]) * control.tf([1.0], [1.0, 1.0])),
    "unit circle": control.ss(np.array([[np.cos(0.3), -np.sin(0.3)], [np.sin(0.3), np.cos(0.3)]]),
                              [[1.0], [0.0]], [[0.0, 1.0]], [[0.0]], 0.1),
}


@pytest.mark.parametrize("check", [True, False])
@pytest.mark.parametrize("name", list(AXIS_POLES))
def test_a_pole_on_the_boundary_never_gets_a_finite_certificate(name, check):
    """|M(jω)| → ∞ at the pole: refused with the package's error naming the pole, checked or not (the old code
    certified ζ = 2.5e-14 at 1.2e11, ``complete`` and verified)."""
    with pytest.raises(UnstableSystemError, match="pole"):
        mu_peak(AXIS_POLES[name], [[1, 1]], check_stability=check)


def test_a_boundary_pole_through_the_sweep_is_refused():
    """``mu_sweep(certify=True)`` calls mu_peak unchecked: the near-axis pole (between the grid points) is
    refused there too."""
    with pytest.raises(UnstableSystemError, match="pole"):
        mu_sweep(AXIS_POLES["zeta 2.5e-14 at 2"], [[1, 1]], np.logspace(-1, 1, 20), certify=True,
                 check_stability=False, executor="serial")


def test_a_boundary_pole_outside_the_range_is_not_in_the_way():
    """``1/(s² + 100)`` on [0, 5]: M is continuous there, its peak ``1/75`` at ω = 5."""
    sys = control.ss([[0.0, 10.0], [-10.0, 0.0]], [[0.0], [1.0]], [[0.1, 0.0]], [[0.0]])
    r = mu_peak(sys, [[1, 1]], omega_range=(0.0, 5.0), check_stability=False)
    assert r.complete and r.verify(), r.failure()
    assert 1 / 75 * (1 - 1e-9) <= r.upper <= 1 / 75 * (1 + 2 * EPS)
    with pytest.raises(UnstableSystemError, match="pole"):
        mu_peak(sys, [[1, 1]], omega_range=(0.0, 20.0), check_stability=False)


def test_verify_rejects_a_certificate_across_a_boundary_pole(monkeypatch):
    """A certificate made without the pole check (what the old code returned) fails verify() and the
    Lipschitz proof: both look at the stored system's poles."""
    with monkeypatch.context() as m:
        m.setattr(axis, "_boundary_pole_failure", lambda *a: "")
        forged = mu_peak(AXIS_POLES["zeta 2.5e-14 at 2"], [[1, 1]], check_stability=False, lower=False)
    assert forged.complete and np.isfinite(forged.upper)
    assert not forged.verify() and "pole" in forged.failure()
    assert forged.verify_rigorous(max_steps=50)[0] is False


# (5) a stability test without a time unit ---------------------------------------------------------------------

def _with_mode(seed: int, zeta: float, w: float) -> control.StateSpace:
    """A random stable 4-state system plus a mode of damping ζ at w rad/s."""
    np.random.seed(seed)
    base = control.rss(4, 1, 1)
    mode = _resonance(w, zeta) if zeta > 0 else control.ss(
        [[-zeta * w, w], [-w, -zeta * w]], [[0.0], [w]], [[1.0, 0.0]], [[0.0]])
    return control.parallel(base, mode)


@pytest.mark.parametrize("seed", range(6))
def test_the_stability_verdict_does_not_depend_on_the_time_unit(seed):
    """A slow, light mode (ζ = 1e-6 at 1e-4 rad/s) is stable in every time unit (the old absolute margin
    refused it, and accepted the same system in a unit 1e4 times shorter); a slightly unstable one and a pole
    at s = 0 are refused in every unit, each message naming the pole."""
    stable, unstable = _with_mode(seed, 1e-6, 1e-4), _with_mode(seed, -1e-6, 1e-4)
    at_zero = control.parallel(stable, control.ss([[0.0]], [[1.0]], [[1.0]], [[0.0]]))
    for c in (1.0, 1e4, 1e-4):
        check_stable(_time_scaled(stable, c))
        with pytest.raises(UnstableSystemError, match="unstable .pole at"):
            check_stable(_time_scaled(unstable, c))
        with pytest.raises(UnstableSystemError, match="imaginary axis .pole at"):
            check_stable(_time_scaled(at_zero, c))


def test_verdicts_are_relative_to_each_pole():
    """ζ = 2e-9 is stable and ζ = 1e-10 on the axis at any modulus (1e-6 … 1e6, the pole alone in A); the
    discrete test does not depend on the period."""
    from mubounds.frequency import pole_verdicts

    for w in (1e-6, 1.0, 1e6):
        for zeta, verdict in ((2e-9, -1), (1e-10, 0), (-1e-6, 1)):
            A = np.array([[-zeta * w, w], [-w, -zeta * w]])
            assert set(pole_verdicts(A)[1]) == {verdict}
    A = np.diag([1 - 1e-12, 0.5])
    for T in (1e-4, 1.0, 1e4):
        sys = control.ss(A, [[1.0], [1.0]], [[1.0, 1.0]], [[0.0]], T)
        with pytest.raises(UnstableSystemError, match="unit circle"):
            check_stable(sys)
        check_stable(control.ss(np.diag([0.9999, -0.9999]), [[1.0], [1.0]], [[1.0, 1.0]], [[0.0]], T))


@pytest.mark.parametrize("c", [1.0, 1e4])
def test_a_slow_light_resonance_is_certified_in_any_time_unit(c):
    """ζ = 1e-6 at 1e-4·c rad/s: certified at the closed-form peak whatever c (refused at c = 1 before)."""
    r = mu_peak(_time_scaled(_resonance(1e-4, 1e-6), c), [[1, 1]])
    assert r.complete and r.verify(), r.failure()
    assert _peak(1e-6) <= r.upper <= _peak(1e-6) * (1 + 2 * EPS)
    assert r.lower <= r.upper


# (6) gains near the ends of the floating-point range -------------------------------------------------------------

MAGNITUDES = [1e-300, 1e-170, 1e-160, 1e155, 1e300]


@pytest.mark.parametrize("side", ["input", "output"])
@pytest.mark.parametrize("alpha", MAGNITUDES)
def test_the_h_infinity_certificate_is_homogeneous(alpha, side):
    """``μ(αM) = |α|μ(M)`` for one full block (σ̄, the closed-form peak of a ζ = 1e-4 resonance): the old code
    certified 4.5 % below the peak at 1e-170 (verified), raised LinAlgError at 1e-160 and OverflowError at
    1e155."""
    g, exact = _resonance(3.0, 1e-4), _peak(1e-4)
    sys = (control.ss(g.A, alpha * g.B, g.C, alpha * g.D) if side == "input"
           else control.ss(g.A, g.B, alpha * g.C, alpha * g.D))
    r = mu_peak(sys, [[1, 1]])
    assert r.complete and r.verify(), r.failure()
    assert exact * (1 - 1e-9) <= r.upper / alpha <= exact * (1 + 2 * EPS)
    assert 0.98 * exact <= r.lower / alpha and r.lower <= r.upper


@pytest.fixture(scope="module")
def mixed_reference():
    sys = _mixed_system(3)
    r = mu_peak(sys, MIXED)
    assert r.complete and r.verify() and 0 < r.lower <= r.upper
    return sys, r


@pytest.mark.parametrize("alpha", [-1e-300, 1e-170, 1e-160, 1e155, -1e300])
def test_the_mixed_certificate_is_homogeneous(alpha, mixed_reference):
    """Mixed real/complex μ of ``α·sys`` against ``|α|`` times that of ``sys``: the two certificates agree to the
    carving margin, each upper bound is above the other's lower bound (scaled), both verify; a level
    lowered by 10 % and a witness off by 10 % are refused at that magnitude."""
    sys, ref = mixed_reference
    r = mu_peak(alpha * sys, MIXED)
    a = abs(alpha)
    assert r.complete and r.verify(), r.failure()
    assert ref.upper / (1 + EPS) <= r.upper / a <= ref.upper * (1 + EPS)
    assert r.upper / a >= ref.lower * (1 - 1e-9) and ref.upper >= r.lower / a * (1 - 1e-9)
    iv = r.intervals.copy()
    k = int(np.argmax(iv[:, 2]))
    iv[k, 2] *= 0.9
    assert not replace(r, intervals=iv, upper=float(iv[:, 2].max()), covered_upper=float(iv[:, 2].max())).verify()
    assert not replace(r, delta=1.1 * r.delta, lower_point=None).verify()


def test_a_discrete_certificate_is_homogeneous():
    """The same through the bilinear map: ``α·sys`` of a discrete resonance at 1e-170 and 1e155."""
    g, T = _resonance(3.0, 1e-3), 0.05
    gd = control.c2d(g, T, "tustin")
    ref = mu_peak(gd, [[1, 1]])
    for alpha in (1e-170, 1e155):
        r = mu_peak(control.ss(gd.A, alpha * gd.B, gd.C, alpha * gd.D, T), [[1, 1]])
        assert r.complete and r.verify(), r.failure()
        assert ref.upper / (1 + EPS) <= r.upper / alpha <= ref.upper * (1 + EPS)
        assert r.upper / alpha >= ref.lower * (1 - 1e-9)


def test_the_zero_system_is_certified_zero_and_a_level_zero_forgery_is_not():
    """M ≡ 0 (B = 0): μ = 0 everywhere, a complete certificate at level 0 that verifies; the same level-0
    certificate moved onto a nonzero system is rejected."""
    import dataclasses

    zero = control.ss(np.array([[-1.0]]), np.zeros((1, 2)), np.zeros((2, 1)), np.zeros((2, 2)))
    c = mu_peak(zero, [[1, 1], [1, 1]])
    assert c.complete and c.upper == 0.0 and c.verify()
    other = mu_peak(control.ss(np.array([[-1.0]]), np.ones((1, 2)), np.ones((2, 1)), np.zeros((2, 2))),
                    [[1, 1], [1, 1]])
    forged = dataclasses.replace(other, intervals=c.intervals, scalings=c.scalings, centres=c.centres,
                                 upper=0.0, covered_upper=0.0, lower=0.0)
    assert not forged.verify()
