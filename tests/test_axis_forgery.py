"""Forged whole-axis certificates (mubounds.mu_peak) fail PeakCertificate.verify().

Each forgery edits a genuine certificate of a seeded random stable system (continuous, and discrete through
the bilinear map) with ``dataclasses.replace``: the lower bound, its frequency or witness, the intervals'
levels or extent, the claimed bound. A verify that only samples the intervals accepts several of these; the
one that re-runs the covering's crossing test, checks the covering's contiguity and ties the witness to the
stored system must refuse every one, while the genuine certificate verifies.
"""

from dataclasses import replace

import control
import numpy as np
import pytest

from mubounds import as_structure, mu_peak
from mubounds.axis._cover import _sample, interval_holds, response
from mubounds.frequency import omega_to_nu

BLK = [[-1, 0], [1, 1]]  # a real and a complex scalar: the covering needs several intervals
CASES = [(1, 0.0), (2, 0.0), (1, 0.1)]  # (seed, sampling period)


def _system(seed: int, dt: float = 0.0, modes: int = 3):
    """Lightly damped modes (ω in [0.3, 20] rad/s, ζ in [0.03, 0.15]) with random B, C, D."""
    rng = np.random.default_rng(seed)
    A = np.zeros((2 * modes, 2 * modes))
    for k in range(modes):
        w, z = 10 ** rng.uniform(-0.5, 1.3), rng.uniform(0.03, 0.15)
        A[2 * k:2 * k + 2, 2 * k:2 * k + 2] = [[-z * w, w], [-w, -z * w]]
    B, C = rng.standard_normal((2 * modes, 2)), rng.standard_normal((2, 2 * modes))
    sys = control.ss(A, B, C, 0.3 * rng.standard_normal((2, 2)))
    return control.c2d(sys, dt, "tustin") if dt else sys


@pytest.fixture(scope="module", params=CASES, ids=lambda c: f"seed{c[0]}-dt{c[1]:g}")
def case(request):
    sys = _system(*request.param)
    r = mu_peak(sys, BLK)
    assert r.complete and len(r.intervals) >= 3 and 0 < r.lower <= r.upper
    return sys, r


@pytest.fixture
def cert(case):
    return case[1]


def _bare(r):
    """The certificate without its lower bound (``lower = 0`` is always true): only the upper bound's checks
    can then refuse a forgery of the intervals."""
    b = replace(r, lower=0.0, lower_point=None, delta=np.zeros_like(r.delta))
    assert b.verify(), b.failure()
    return b


def _drop(r, k, **changes):
    """``r`` without interval k (its scalings and centre with it); ``changes`` applied to the new table."""
    keep = [i for i in range(len(r.intervals)) if i != k]
    return dict(intervals=r.intervals[keep].copy(), scalings=tuple(r.scalings[i] for i in keep),
                centres=tuple(r.centres[i] for i in keep), **changes)


def test_the_genuine_certificate_verifies_with_its_system_and_structure(case):
    sys, cert = case
    assert cert.verify() and cert.failure() == ""
    assert cert.covered_upper == cert.upper == float(cert.intervals[:, 2].max())
    assert cert.verify(sys=sys, blk=BLK) and replace(cert, lower_point=None).verify()
    assert not cert.verify(blk=[[1, 1], [1, 1]])  # another structure
    assert not cert.verify(sys=_system(7, cert.dt))  # another system


def test_lower_above_upper(cert):
    assert not replace(cert, lower=1.01 * cert.upper).verify()
    assert not replace(cert, lower=1.01 * cert.upper, lower_point=None).verify()


def test_lower_raised_by_ten_percent(cert):
    forged = replace(cert, lower=1.1 * cert.lower, lower_point=None)
    assert not forged.verify()
    # even with the witness rescaled to the claimed norm, I − MΔ is not singular
    assert not replace(forged, delta=cert.delta / 1.1).verify()
    # and a witness whose norm is not 1/lower is refused even when the claim is lower
    assert not replace(cert, lower=0.95 * cert.lower, lower_point=None).verify()


def test_omega_moved(cert):
    lo, hi = cert.omega_range
    for w in (1.1 * cert.omega, 0.5 * cert.omega, min(hi, 3.0 * cert.omega)):
        assert w != cert.omega
        assert not replace(cert, omega=w).verify()
        assert not replace(cert, omega=w, lower_point=None).verify()


def test_a_foreign_witness(cert):
    s = as_structure(BLK)
    rng = np.random.default_rng(0)
    d = np.diag([rng.standard_normal(), rng.standard_normal() + 1j * rng.standard_normal()])
    d = d / (np.max(s.block_norms(d)) * cert.lower)  # structured, the claimed norm 1/lower
    assert s.contains(d)
    assert not replace(cert, delta=d).verify()
    assert not replace(cert, delta=d, lower_point=None).verify()
    # an unstructured Δ of the right norm that does make I − MΔ singular at ω
    M = response(*cert._system, np.array([float(omega_to_nu(cert.omega, cert.dt)) if cert.dt else cert.omega]))[0]
    u, sv, vh = np.linalg.svd(M)
    full = vh[0].conj()[:, None] @ u[:, 0].conj()[None] / sv[0]
    assert not replace(cert, delta=full, lower=sv[0], lower_point=None).verify()


def _dense_false(r, lo, hi, sc, level, k=400) -> bool:
    """A dense pointwise check (k points of [lo, hi] and its ends) finds ``sc`` failing to certify ``level``:
    the claim of such an interval is false."""
    pts = _sample(*(float(x) for x in (omega_to_nu([lo, hi], r.dt) if r.dt else (lo, hi))), k, offset=0.123)
    return not interval_holds(*r._system, sc, level, pts).all()


def _peak_row(r) -> int:
    """The interval holding the lower bound's frequency (there μ ≥ lower is proven by the witness)."""
    return int(np.flatnonzero((r.intervals[:, 0] <= r.omega) & (r.omega <= r.intervals[:, 1]))[0])


def test_the_peak_interval_removed_and_its_neighbour_widened(cert):
    k = _peak_row(cert)
    tried = 0
    for j in (k - 1, k + 1):
        if not 0 <= j < len(cert.intervals):
            continue
        lo, hi = (cert.intervals[j, 0], cert.intervals[k, 1]) if j < k else (cert.intervals[k, 0], cert.intervals[j, 1])
        if not _dense_false(cert, lo, hi, cert.scalings[j], cert.intervals[j, 2]):
            continue  # the neighbour's scalings happen to hold there too: the widened table would be true
        tried += 1
        for base in (cert, _bare(cert)):
            kw = _drop(base, k)
            kw["intervals"][j if j < k else j - 1, :2] = lo, hi
            top = float(kw["intervals"][:, 2].max())
            assert not replace(base, upper=top, covered_upper=top, **kw).verify()
            # and with the claim lowered below μ at the removed peak
            kw["intervals"][:, 2] = np.minimum(kw["intervals"][:, 2], 0.99 * cert.lower)
            assert not replace(base, upper=0.99 * cert.lower, covered_upper=0.99 * cert.lower, **kw).verify()
    assert tried >= 1


def test_a_level_lowered_by_ten_percent(cert):
    k0 = _peak_row(cert)
    false_rows = [k for k, (lo, hi, lev) in enumerate(cert.intervals)
                  if _dense_false(cert, lo, hi, cert.scalings[k], 0.9 * lev)]
    assert k0 in false_rows  # below μ at the witness's frequency
    for k in false_rows:
        for base in (cert, _bare(cert)):
            iv = base.intervals.copy()
            iv[k, 2] *= 0.9
            top = float(iv[:, 2].max())
            assert not replace(base, intervals=iv).verify()
            assert not replace(base, intervals=iv, upper=top, covered_upper=top).verify()
    # every level lowered: the claimed bound itself is then false
    iv = cert.intervals.copy()
    iv[:, 2] *= 0.9
    u = float(iv[:, 2].max())
    assert u < cert.lower
    assert not replace(_bare(cert), intervals=iv, upper=u, covered_upper=u).verify()


@pytest.mark.parametrize("where", ["first", "middle", "last"])
def test_an_interval_removed(cert, where):
    k = {"first": 0, "middle": len(cert.intervals) // 2, "last": len(cert.intervals) - 1}[where]
    for base in (cert, _bare(cert)):
        kw = _drop(base, k)
        top = float(kw["intervals"][:, 2].max())
        assert not replace(base, **kw).verify()
        assert not replace(base, upper=top, covered_upper=top, **kw).verify()


def test_upper_lowered(cert):
    for base in (cert, _bare(cert)):
        for f in (0.9, 1 - 1e-9):
            u = f * base.upper
            assert not replace(base, upper=u).verify()
            assert not replace(base, upper=u, covered_upper=u).verify()


def test_an_incomplete_certificate_claims_no_bound():
    """The interval cap: ``upper`` is inf (no bound on the range), ``covered_upper`` the covered intervals'
    level; it verifies as what it is, and a claim of completeness or of a finite upper fails."""
    r = mu_peak(_system(1), BLK, max_intervals=1)
    assert not r.complete and r.uncovered and r.upper == np.inf and np.isfinite(r.covered_upper)
    assert r.verify(), r.failure()
    assert not replace(r, complete=True).verify()
    assert not replace(r, complete=True, uncovered=(), upper=r.covered_upper).verify()
    assert not replace(r, upper=r.covered_upper).verify()
