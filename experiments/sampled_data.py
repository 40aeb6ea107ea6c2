r"""The loop that flies: the stored controllers' 20 Hz sampled-data loops over the aero box, every case.

For each (case, controller): the robust-stability margin bracket ``lower ≤ α* ≤ upper`` (``upper`` with its
destabilising δ, checked; ``lower`` certified for every δ of its box), the least damping of the modes above
1 rad/s over the box (found, with its δ; certified lower bound), for the default discretisation (Tustin) and
the guide's reading (olsim with its all-pass, plus the hold); then, in one table, the found worst damping and
radius for every discretisation and both readings. ``python -m experiments.sampled_data --out results``
writes ``sampled_data.json`` and ``sampled_data.md``.
"""

from __future__ import annotations

import argparse
import json
import logging
import math
import time
from pathlib import Path

import numpy as np

from mubounds.sampled import sampled_damping, sampled_stability_margin
from mubounds.sampled._search import worst_damping, worst_radius
from shuttle.actuators import CASES
from shuttle.controllers import load_controller
from shuttle.implementation import DEFAULT_DISCRETISATION, DISCRETISATIONS, READINGS, implemented_loop

from .progress import setup_logging

__all__ = ["CONTROLLERS", "OMEGA_MIN", "analyse_pair", "falsify", "main"]

log = logging.getLogger(__name__)

CONTROLLERS = ("k_h", "k_x", "k_mu_complex", "k_mu")
OMEGA_MIN = 1.0          # rad/s: modes below are the slow, uncontrollable ones of the weights/reference
NODE_BUDGET = 300        # boxes per certificate (≈ 10 s on the 2-core machine)


def _num(x: float):
    return None if x is None or not math.isfinite(x) else float(x)


def analyse_pair(controller: str, case: str, *, node_budget: int = NODE_BUDGET) -> dict:
    """Bracket on α* and the damping bounds of one (controller, case), default implementation."""
    loop = implemented_loop(load_controller(controller), case)
    t0 = time.perf_counter()
    margin = sampled_stability_margin(loop, max_nodes=node_budget)
    t1 = time.perf_counter()
    damp = sampled_damping(loop, 1.0, omega_min=OMEGA_MIN, max_nodes=node_budget)
    t2 = time.perf_counter()
    assert margin.verify(loop) and damp.verify(loop)
    return {"controller": controller, "case": case, "discretisation": DEFAULT_DISCRETISATION,
            "reading": "guide",
            "alpha_lower": margin.lower, "alpha_upper": _num(margin.upper), "alpha_status": margin.status,
            "destabilising_delta": None if margin.delta is None else margin.delta.tolist(),
            "destabilising_radius": _num(margin.radius),
            "zeta_certified": _num(damp.certified), "zeta_found": damp.found, "zeta_delta": damp.delta.tolist(),
            "zeta_status": damp.status, "seconds_margin": t1 - t0, "seconds_damping": t2 - t1}


def falsify(controller: str, case: str, discretisation: str, reading: str) -> dict:
    """Worst radius and worst damping found on the unit box (corners, then ascent): checked points only."""
    loop = implemented_loop(load_controller(controller), case, reading=reading, discretisation=discretisation)
    nominal = loop.radius(np.zeros(9))
    _, rho = worst_radius(loop, 1.0)
    d, zeta = worst_damping(loop, 1.0, OMEGA_MIN)
    return {"controller": controller, "case": case, "discretisation": discretisation, "reading": reading,
            "radius_nominal": nominal, "radius_worst_found": rho, "zeta_worst_found": zeta,
            "zeta_delta": d.tolist()}


def _markdown(pairs: list[dict], table: list[dict]) -> str:
    out = ["# The 20 Hz loop (Tustin controller, olsim with its all-pass, plus the hold)", "",
           "| case | controller | α* bracket | status | ζ certified | ζ found | status | s |",
           "|---|---|---|---|---|---|---|---|"]
    for p in pairs:
        up = "∞" if p["alpha_upper"] is None else f"{p['alpha_upper']:.4g}"
        zc = "—" if p["zeta_certified"] is None else f"{p['zeta_certified']:.4g}"
        out.append(f"| {p['case']} | {p['controller']} | [{p['alpha_lower']:.3g}, {up}] | {p['alpha_status']} | "
                   f"{zc} | {p['zeta_found']:.4g} | {p['zeta_status']} | "
                   f"{p['seconds_margin'] + p['seconds_damping']:.1f} |")
    out += ["", "# Found worst cases for every discretisation and reading (checked points, not certificates)", "",
            "| case | controller | discretisation | reading | ρ nominal | ρ worst | ζ worst |", "|---|---|---|---|---|---|---|"]
    for r in table:
        out.append(f"| {r['case']} | {r['controller']} | {r['discretisation']} | {r['reading']} | "
                   f"{r['radius_nominal']:.6f} | {r['radius_worst_found']:.6f} | {r['zeta_worst_found']:.4f} |")
    return "\n".join(out) + "\n"


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(prog="python -m experiments.sampled_data", description=__doc__.split("\n")[0])
    ap.add_argument("--out", default="results", help="output directory")
    ap.add_argument("--node-budget", type=int, default=NODE_BUDGET, help="boxes per certificate (≥ 1)")
    ap.add_argument("--controllers", nargs="+", default=list(CONTROLLERS), choices=CONTROLLERS)
    args = ap.parse_args(argv)
    if args.node_budget < 1:
        ap.error("--node-budget must be ≥ 1")
    setup_logging()
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    pairs, table = [], []
    for case in CASES:
        for k in args.controllers:
            log.info("sampled-data: %s on %s", k, case)
            pairs.append(analyse_pair(k, case, node_budget=args.node_budget))
            for method in DISCRETISATIONS:
                for reading in READINGS:
                    table.append(falsify(k, case, method, reading))
    (out / "sampled_data.json").write_text(json.dumps({"pairs": pairs, "implementations": table}, indent=1))
    (out / "sampled_data.md").write_text(_markdown(pairs, table))
    log.info("wrote %s and %s", out / "sampled_data.json", out / "sampled_data.md")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
