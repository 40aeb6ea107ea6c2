"""Whole-axis certificates (mubounds.mu_peak) against dense grids: ``python -m benchmarks.axis_certificates``.

Checks the targets of the whole-axis issue: no point of a dense log grid (and ω = 0, ω = ∞) exceeds the
certified bound, for every structure kind on seeded random systems and on the shuttle; the shuttle's k_mu RP
certificate time and its ratio to the dense-grid peak; k_h's real RS (peak at ω = 0); a ζ = 1e-6 resonance.
Prints measurements; takes a few minutes (the dense grids are the cost).
"""

from __future__ import annotations

import os

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

import argparse  # noqa: E402
import time  # noqa: E402

import control  # noqa: E402
import numpy as np  # noqa: E402

from mubounds import as_structure, mu_peak, mu_upper  # noqa: E402
from mubounds.axis._cover import response  # noqa: E402


def dense_check(sys, blk, points: int, label: str) -> None:
    t = time.perf_counter()
    cert = mu_peak(sys, blk)
    el = time.perf_counter() - t
    A, B, C, D = cert._system
    w = np.r_[0.0, np.logspace(-4, 5, points), np.inf]
    v = mu_upper(response(A, B, C, D, w), blk).value
    print(f"  {label:<28} certified {cert.upper:.6g} in {el:.2f} s ({len(cert.intervals)} intervals); dense grid "
          f"({points} pts) max {v.max():.6g} at {w[int(np.argmax(v))]:.3g}: ratio {cert.upper / v.max():.5f}, "
          f"exceeded: {bool(np.any(v > cert.upper * (1 + 1e-9)))}; verify {cert.verify()}")


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--points", type=int, default=20000, help="dense grid size for the random systems")
    ap.add_argument("--shuttle-points", type=int, default=4000, help="dense grid size for the shuttle (RP: 11 ms/pt)")
    args = ap.parse_args(argv)
    print("random systems (8 states), every structure kind")
    kinds = {"complex": [[1, 1]] * 3, "mixed": [[-1, 0], [1, 1], [2, 2]], "real": [[-1, 0]] * 3, "full": [[3, 3]]}
    for kind, blk in kinds.items():
        s = as_structure(blk)
        for seed in (11, 12):
            np.random.seed(seed)
            dense_check(control.rss(8, s.p, s.m, strictly_proper=seed % 2 == 0), blk, args.points, f"{kind}, seed {seed}")
    print("resonances (single full block: the H∞ norm)")
    for zeta in (1e-4, 1e-6):
        cert = mu_peak(control.tf([9.0], [1.0, 6.0 * zeta, 9.0]), [[1, 1]])
        exact = 1.0 / (2.0 * zeta * np.sqrt(1.0 - zeta ** 2))
        print(f"  ζ = {zeta:g}: certified {cert.upper:.6g} ≥ exact {exact:.6g}: {cert.upper >= exact}; "
              f"lower/upper {cert.lower / cert.upper:.4f}; {len(cert.intervals)} intervals")
    print("shuttle (original case)")
    from experiments.common import BLK_RP, BLK_RS_REAL, closed_loop
    from experiments.mu_analysis import analysed_system

    dense_check(closed_loop("original", "k_mu"), BLK_RP, args.shuttle_points, "k_mu RP")
    dense_check(analysed_system("rs_real", closed_loop("original", "k_h")), BLK_RS_REAL, args.shuttle_points,
                "k_h RS real (peak at ω = 0)")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
