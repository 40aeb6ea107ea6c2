"""Certified mixed robust performance of the stored shuttle controllers (issue 18's table, RP column).

    OPENBLAS_NUM_THREADS=1 python -m benchmarks.synthesis_table [--cases original,no_delay,slow_actuators]

For each stored controller and case: the whole-axis certified RP upper bound of the unscaled closed loop
(:func:`mubounds.mu_peak`, ``[[-1, 0]] * 9 + [[6, 9]]``), its checked lower bound and where, the order and
the seconds the certificate took (typical times: docs/decisions/0013).
"""

from __future__ import annotations

import argparse
import os
import time

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")


def main(argv=None) -> int:
    import shuttle
    from mubounds import mu_peak
    from shuttle.controllers import available_controllers
    from shuttle.designs import RP_BLK

    p = argparse.ArgumentParser(prog="python -m benchmarks.synthesis_table", description=__doc__.split("\n")[0])
    p.add_argument("--cases", default="original")
    p.add_argument("--controllers", default=",".join(available_controllers()))
    a = p.parse_args(argv)
    print(f"{'controller':14s} {'case':15s} {'order':>5s} {'RP upper':>9s} {'RP lower':>9s} {'at w':>8s} {'s':>5s}")
    for case in a.cases.split(","):
        P = shuttle.olic(case)
        for name in a.controllers.split(","):
            K = shuttle.load_controller(name)
            t = time.perf_counter()
            c = mu_peak(shuttle.closed_loop(P, K), RP_BLK)
            print(f"{name:14s} {case:15s} {K.nstates:>5d} {c.upper:>9.4f} {c.lower:>9.4f} {c.omega:>8.3g} "
                  f"{time.perf_counter() - t:>5.1f}" + ("" if c.complete else "  (incomplete)"), flush=True)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
