r"""The loop that flies: the stored controllers' 20 Hz sampled-data loops over the aero box, every case.

For each (case, controller): the robust-stability margin bracket ``lower ≤ α* ≤ upper`` (``upper`` with its
destabilising δ, checked; ``lower`` certified for every δ of its box: the unit-circle μ test of
:func:`mubounds.sampled.certify_circle`, or the branch and bound where that is tighter), the least damping of the modes above
1 rad/s over the box (found, with its δ; certified lower bound: the eigenvalues kept in a union of disks,
:func:`mubounds.sampled.certify_damping_region`, or the boxes where that proves more), for the default discretisation (Tustin) and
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

from mubounds.sampled import sampled_damping, sampled_stability_margin, worst_damping, worst_radius
from mubounds.simulation import loop_margins, sampled_loop_margins, upper_lft_constant
from shuttle.actuators import CASES
from shuttle.controllers import load_controller
from shuttle.implementation import (DEFAULT_DISCRETISATION, DISCRETISATIONS, READINGS, discretise,
                                   implemented_loop, implemented_plant)
from shuttle.interconnection import NCON, NMEAS
from shuttle.simulation import step_metrics, step_response

from .progress import setup_logging

__all__ = ["CONTROLLERS", "OMEGA_MIN", "STUDY_IMPLEMENTATIONS", "STUDY_IMPLEMENTATION_CASES", "ALL_IMPLEMENTATIONS", "analyse_pair", "falsify",
           "margins", "study", "main"]

log = logging.getLogger(__name__)

CONTROLLERS = ("k_h", "k_x", "k_mu_complex", "k_mu")
OMEGA_MIN = 1.0          # rad/s: modes below are the slow, uncontrollable ones of the weights/reference
NODE_BUDGET = 300        # boxes per certificate (≈ 10 s on the 2-core machine)


def _num(x: float):
    return None if x is None or not math.isfinite(x) else float(x)


def margins(controller: str, case: str, delta) -> dict:
    """Loop-at-a-time classical and disk margins at each actuator input and the multiloop disk margin, of the
    20 Hz loop (default discretisation) and of the continuous loop, at the aero perturbation ``delta``."""
    K = load_controller(controller)
    P = upper_lft_constant(implemented_plant(case), np.diag(np.asarray(delta, float)))
    out = {}
    for name, res in (("20Hz", sampled_loop_margins(P, discretise(K), nmeas=NMEAS, ncon=NCON)),
                      ("continuous", loop_margins(P, K, nmeas=NMEAS, ncon=NCON))):
        out[name] = {"multiloop_disk_gm_db": _num(res.multiloop_disk_gain_margin_db),
                     "multiloop_disk_pm_deg": _num(res.multiloop_disk_phase_margin_deg)}
        for c in res.loop_at_a_time:
            out[name][c.label] = {"gm_db": _num(c.gain_margin_db), "pm_deg": _num(c.phase_margin_deg),
                                  "disk_gm_db": _num(c.disk_gain_margin_db),
                                  "disk_pm_deg": _num(c.disk_phase_margin_deg)}
    return out


def analyse_pair(controller: str, case: str, *, node_budget: int = NODE_BUDGET) -> dict:
    """Bracket on α*, the damping bounds, the margins (nominal and at the least-damped δ) and the bank-angle
    step at the least-damped δ of one (controller, case), default implementation."""
    loop = implemented_loop(load_controller(controller), case)
    t0 = time.perf_counter()
    margin = sampled_stability_margin(loop, max_nodes=node_budget, target=1.0)   # 1: the whole aero box
    t1 = time.perf_counter()
    damp = sampled_damping(loop, 1.0, omega_min=OMEGA_MIN, max_nodes=node_budget)
    t2 = time.perf_counter()
    assert margin.verify(loop) and damp.verify(loop)
    step = step_metrics(step_response(controller, case, damp.delta))
    marg = {"nominal": margins(controller, case, np.zeros(9)), "least_damped": margins(controller, case, damp.delta)}
    return {"margins": marg, "step_least_damped": {"overshoot_pct": _num(step.overshoot_pct),
                                                    "settling_time": _num(step.settling_time),
                                                    "peak_ny": _num(step.peak_ny),
                                                    "peak_ele_rate": _num(step.peak_ele_rate)},
            "controller": controller, "case": case, "discretisation": DEFAULT_DISCRETISATION,
            "reading": "guide",
            "alpha_lower": margin.lower, "alpha_upper": _num(margin.upper), "alpha_status": margin.status,
            "alpha_method": margin.method,
            "alpha_mu_bar": None if margin.circle is None else _num(margin.circle.peak.upper),
            "destabilising_delta": None if margin.delta is None else margin.delta.tolist(),
            "destabilising_radius": _num(margin.radius),
            "zeta_certified": _num(damp.certified), "zeta_found": damp.found, "zeta_delta": damp.delta.tolist(),
            "zeta_status": damp.status, "zeta_method": damp.method, "seconds_margin": t1 - t0, "seconds_damping": t2 - t1}


def falsify(controller: str, case: str, discretisation: str, reading: str) -> dict:
    """Worst radius and worst damping found on the unit box (corners, then ascent): checked points only."""
    loop = implemented_loop(load_controller(controller), case, reading=reading, discretisation=discretisation)
    nominal = loop.radius(np.zeros(9))
    _, rho = worst_radius(loop, 1.0)
    d, zeta = worst_damping(loop, 1.0, OMEGA_MIN)
    return {"controller": controller, "case": case, "discretisation": discretisation, "reading": reading,
            "radius_nominal": nominal, "radius_worst_found": rho, "zeta_worst_found": zeta,
            "zeta_delta": d.tolist()}


def _fmt(x, digits: int = 3) -> str:
    return "∞" if x is None else f"{x:.{digits}g}"


def _gp(p: dict, where: str) -> str:
    e = p["margins"][where]["20Hz"]["u_ele"]
    return f"{_fmt(e['gm_db'])} dB / {_fmt(e['pm_deg'])}°"


def _markdown(pairs: list[dict], table: list[dict]) -> str:
    out = ["# The 20 Hz loop (Tustin controller, olsim with its all-pass, plus the hold)", "",
           "| case | controller | α* bracket | status | by | ζ certified | ζ found | status | elevon GM / PM, nominal |"
           " elevon GM / PM at least-damped δ | multiloop disk GM | s (α*) | s (ζ) |",
           "|---|---|---|---|---|---|---|---|---|---|---|---|---|"]
    for p in pairs:
        up = "∞" if p["alpha_upper"] is None else f"{p['alpha_upper']:.4g}"
        zc = "—" if p["zeta_certified"] is None else f"{p['zeta_certified']:.4g}"
        out.append(f"| {p['case']} | {p['controller']} | [{p['alpha_lower']:.4g}, {up}] | {p['alpha_status']} | "
                   f"{p.get('alpha_method', 'boxes')} | {zc} | {p['zeta_found']:.4g} | {p['zeta_status']} | "
                   f"{_gp(p, 'nominal')} | {_gp(p, 'least_damped')} | "
                   f"{_fmt(p['margins']['nominal']['20Hz']['multiloop_disk_gm_db'])} dB | "
                   f"{p['seconds_margin']:.1f} | {p['seconds_damping']:.1f} |")
    out += ["", "# Found worst cases for every discretisation and reading (checked points, not certificates)", "",
            "| case | controller | discretisation | reading | ρ nominal | ρ worst | ζ worst |", "|---|---|---|---|---|---|---|"]
    for r in table:
        out.append(f"| {r['case']} | {r['controller']} | {r['discretisation']} | {r['reading']} | "
                   f"{r['radius_nominal']:.6f} | {r['radius_worst_found']:.6f} | {r['zeta_worst_found']:.4f} |")
    return "\n".join(out) + "\n"


def _pair_job(job):
    k, case, budget, implementations = job
    pair = analyse_pair(k, case, node_budget=budget)
    return pair, [falsify(k, case, m, r) for m, r in implementations]


#: the cases whose implementation table the study computes (the report shows the original case's)
STUDY_IMPLEMENTATION_CASES = ("original",)


#: the implementation table of the study: every discretisation on the guide's reading, Tustin hold-only
STUDY_IMPLEMENTATIONS = tuple((m, "guide") for m in DISCRETISATIONS) + ((DEFAULT_DISCRETISATION, "hold_only"),)
ALL_IMPLEMENTATIONS = tuple((m, r) for m in DISCRETISATIONS for r in READINGS)


def study(out: Path, cases=tuple(CASES), controllers=CONTROLLERS, *, node_budget: int = NODE_BUDGET,
          implementations=STUDY_IMPLEMENTATIONS, implementation_cases=None, workers: int = 1) -> dict:
    """Every (case, controller): :func:`analyse_pair`, and :func:`falsify` for ``implementations`` on the
    ``implementation_cases`` (default all), on ``workers`` processes; writes ``out/sampled_data.json`` and
    ``out/sampled_data.md`` and returns the JSON."""
    from concurrent.futures import ProcessPoolExecutor, as_completed

    jobs = [(k, c, node_budget, tuple(implementations) if implementation_cases is None or c in implementation_cases
             else ()) for c in cases for k in controllers]
    t0 = time.perf_counter()
    results = [None] * len(jobs)

    def done(i, r):
        results[i] = r
        p = r[0]
        log.info("[%d/%d] sampled-data %s/%s: %.3g ≤ α* ≤ %s, ζ found %.4f (certified %s)  (%.0f s)",
                 sum(x is not None for x in results), len(jobs), p["case"], p["controller"], p["alpha_lower"],
                 _fmt(p["alpha_upper"], 4), p["zeta_found"],
                 "none" if p["zeta_certified"] is None else f"{p['zeta_certified']:.3g}",
                 time.perf_counter() - t0)

    if workers > 1:
        with ProcessPoolExecutor(max_workers=workers) as ex:
            futures = {ex.submit(_pair_job, j): i for i, j in enumerate(jobs)}
            for f in as_completed(futures):
                done(futures[f], f.result())
    else:
        for i, j in enumerate(jobs):
            done(i, _pair_job(j))
    pairs = [r[0] for r in results]
    table = [row for r in results for row in r[1]]
    data = {"pairs": pairs, "implementations": table, "node_budget": node_budget, "omega_min": OMEGA_MIN,
            "seconds": time.perf_counter() - t0}
    out.mkdir(parents=True, exist_ok=True)
    (out / "sampled_data.json").write_text(json.dumps(data, indent=1))
    (out / "sampled_data.md").write_text(_markdown(pairs, table))
    log.info("wrote %s and %s (%.0f s)", out / "sampled_data.json", out / "sampled_data.md", data["seconds"])
    return data


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(prog="python -m experiments.sampled_data", description=__doc__.split("\n")[0])
    ap.add_argument("--out", default="results", help="output directory")
    ap.add_argument("--node-budget", type=int, default=NODE_BUDGET, help="boxes per certificate (≥ 1)")
    ap.add_argument("--controllers", nargs="+", default=list(CONTROLLERS), choices=CONTROLLERS)
    ap.add_argument("--workers", type=int, default=2, help="processes (≥ 1)")
    args = ap.parse_args(argv)
    if args.node_budget < 1:
        ap.error("--node-budget must be ≥ 1")
    if args.workers < 1:
        ap.error("--workers must be ≥ 1")
    setup_logging()
    study(Path(args.out), controllers=tuple(args.controllers), node_budget=args.node_budget,
          implementations=ALL_IMPLEMENTATIONS, workers=args.workers)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
