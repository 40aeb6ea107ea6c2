"""``python -m shuttle``: one-screen summary of the three actuator cases.

Per case: sizes of ``olic`` and ``olsim``; ``k_h`` re-synthesised on that case (γ, order, achieved peak);
closed-loop stability and nominal-performance peak σ̄ (closed-loop outputs 10–18 × inputs 10–15) with the
stored ``k_h`` (designed on the original case) and with the per-case one; and how much the case changes
``olic`` itself at 14 rad/s (peaks alone hide the effect of the actuators, see the reference notes); and
the provenance of these numbers (Python, BLAS and package versions, git revision, controller file hashes).
"""

from __future__ import annotations

import time

import numpy as np

from mubounds.synthesis.hinf import frequency_response, peak_gain

from . import CASES, CL_PERF_IN, CL_PERF_OUT, closed_loop, olic, olsim, select
from .controllers import ControllerNotFoundError, controller_metadata, design_k_h, load_controller
from .provenance import describe, provenance


def _loop_summary(P, K):
    cl = closed_loop(P, K)
    abscissa = float(np.max(np.linalg.eigvals(cl.A).real))
    peak, w = peak_gain(select(cl, CL_PERF_OUT, CL_PERF_IN))
    return abscissa, peak, w


def _olic_change(P, P0, w=14.0):
    """max |olic_case(jw) − olic_original(jw)| / max |olic_original(jw)| (how much the case matters)."""
    g, g0 = frequency_response(P, w)[0], frequency_response(P0, w)[0]
    return float(np.max(np.abs(g - g0)) / np.max(np.abs(g0)))


def main() -> int:
    t0 = time.perf_counter()
    print("provenance:")
    for line in describe(provenance()):
        print("  " + line)
    print()
    try:
        stored = load_controller("k_h")
        meta = controller_metadata("k_h")
        print(f"stored k_h: order {stored.nstates}, gamma {meta['gamma']:.4g} "
              f"(designed on case '{meta['case']['name']}', saved {meta['saved']})")
    except ControllerNotFoundError as exc:
        stored = None
        print(f"stored k_h: {exc}")
    print()
    head = (f"{'case':<16}{'olic s/i/o':>12}{'olsim s/i/o':>13}{'gamma':>8}{'order':>6}"
            f"{'NP own':>9}{'stable':>7}{'NP stored':>10}{'stable':>7}{'dolic@14':>10}")
    print(head)
    print("-" * len(head))
    P0 = olic("original")
    for name, case in CASES.items():
        P, S = olic(case), olsim(case)
        res = design_k_h(case)
        own_abs, own_peak, _ = _loop_summary(P, res.controller)
        if stored is not None:
            st_abs, st_peak, _ = _loop_summary(P, stored)
            st = f"{st_peak:>10.4f}{'yes' if st_abs < 0 else 'NO':>7}"
        else:
            st = f"{'-':>10}{'-':>7}"
        print(f"{name:<16}{f'{P.nstates}/{P.ninputs}/{P.noutputs}':>12}"
              f"{f'{S.nstates}/{S.ninputs}/{S.noutputs}':>13}{res.gamma:>8.4f}{res.order:>6}"
              f"{own_peak:>9.4f}{'yes' if own_abs < 0 else 'NO':>7}{st}{_olic_change(P, P0):>10.3f}")
    print()
    print("gamma: smallest verified gamma of the bisection on [0, 5], tol 0.1 (next lower tested gamma failed);")
    print("NP: peak max singular value of closed-loop outputs 10-18 x inputs 10-15 (1e-4..1e5 rad/s, refined);")
    print("  'own' = k_h re-synthesised on the case, 'stored' = shuttle/data/k_h.npz (original case).")
    print("dolic@14: largest entry change of olic(jw) vs the original case at 14 rad/s, relative to its largest")
    print("  entry: the cases differ between ~1 and 50 rad/s, while the NP peaks (near 0.09 rad/s) barely move.")
    print(f"({time.perf_counter() - t0:.1f} s)")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
