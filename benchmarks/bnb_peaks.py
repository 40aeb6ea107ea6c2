"""Shuttle peaks before/after branch and bound (issue 17): ``python -m benchmarks.bnb_peaks``.

For k_x and k_mu on the original case, the RS-real and RP sweeps of the study (:mod:`experiments.mu_analysis`),
then :func:`mubounds.bnb.mu_bnb` at the sweep's peak frequency (goal: the sweep's best lower bound + 1%) and
:func:`mubounds.bnb.bnb_at_peak` over every grid point that could still be the peak (a per-point budget).
"""

from __future__ import annotations

import argparse
import logging
import time

import numpy as np

from experiments.common import BLK_RP, BLK_RS_REAL, Settings, closed_loop
from experiments.mu_analysis import analysed_system
from mubounds import frequency_response, mu_sweep
from mubounds.bnb import bnb_at_peak, mu_bnb

log = logging.getLogger("bnb_peaks")


def run(controllers=("k_x", "k_mu"), case="original", rtol=0.01, max_nodes=400, max_points=30,
        kinds=("rs_real", "rp")) -> list[dict]:
    rows = []
    for name in controllers:
        cl = closed_loop(case, name)
        for kind, blk, steps in (("rs_real", BLK_RS_REAL, None), ("rp", BLK_RP, 2)):
            if kind not in kinds:
                continue
            sys = analysed_system(kind, cl)
            sw = mu_sweep(sys, blk, Settings().omega(), grid_steps=steps)
            t = time.perf_counter()
            at = mu_bnb(frequency_response(sys, [sw.peak_omega])[0], blk, rtol=rtol, max_nodes=max_nodes,
                        goal=sw.peak_lower * (1 + 0.95 * rtol))
            t_at = time.perf_counter() - t
            pk = bnb_at_peak(sys, blk, sw, rtol=rtol, max_points=max_points, max_nodes=max_nodes)
            row = dict(controller=name, analysis=kind, omega=sw.peak_omega, before_lower=sw.peak_lower,
                       before_upper=sw.peak, before_gap=sw.peak / sw.peak_lower - 1,
                       at_peak_upper=at.upper, at_peak_lower=at.lower, at_peak_status=at.status.name,
                       at_peak_nodes=at.nodes, at_peak_seconds=t_at, at_peak_verified=bool(at.verify()),
                       after_lower=pk.lower, after_upper=pk.upper, after_gap=pk.gap, after_omega=pk.upper_omega,
                       points=len(pk.points), nodes=sum(r.nodes for r in pk.points.values()),
                       seconds=pk.elapsed, verified=bool(pk.verify()))
            rows.append(row)
            print(f"{name:5s} {kind:7s} ω*={sw.peak_omega:.4g}: before {sw.peak_lower:.4f}–{sw.peak:.4f} "
                  f"({100 * row['before_gap']:.1f}%) | at ω*: μ ≤ {at.upper:.4f} ({at.status.name}, {at.nodes} "
                  f"nodes, {t_at:.1f} s) | peak after: {pk.lower:.4f}–{pk.upper:.4f} ({100 * pk.gap:.1f}%, "
                  f"{len(pk.points)} points, {row['nodes']} nodes, {pk.elapsed:.1f} s, verified {row['verified']})",
                  flush=True)
    return rows


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--rtol", type=float, default=0.01)
    ap.add_argument("--max-nodes", type=int, default=400)
    ap.add_argument("--max-points", type=int, default=30, help="grid points branched on per peak (0: all)")
    ap.add_argument("--kinds", default="rs_real,rp")
    a = ap.parse_args(argv)
    logging.basicConfig(level=logging.WARNING)
    run(rtol=a.rtol, max_nodes=a.max_nodes, max_points=a.max_points or None, kinds=tuple(a.kinds.split(",")))


if __name__ == "__main__":
    main()
