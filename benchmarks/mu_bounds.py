"""Time per frequency point and tightness of every upper-bound method, side by side in one run.

Methods: Osborne, Perron, SLICOT AB13MD (slycot: the compiled D,G peer), our plain LMI (cvxpy + Clarabel
Dinkelbach from Osborne, the reference), the Clarabel path (BFGS warm start + Clarabel Dinkelbach polish) and
the default structured interior-point solver (the whole stack batched, and one point per call). Problems: 30 random 9×9 complex matrices with 9 complex scalar blocks; the shuttle's 18×15
robust-performance closed loop with k_h on a 40-point sweep (9 real scalars + a 6×9 full block; AB13MD on
the matrix padded to 18×18); and scaling with the number of complex scalar blocks (9, 18, 36).
Each timing is the best of ``--repeats`` interleaved repetitions; the bound ratio is to the best bound
found by any method at that point. Run with one BLAS thread (the Makefile sets it).
"""

from __future__ import annotations

import argparse
import os
import time

for _v in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_v, "1")

import numpy as np  # noqa: E402

from mubounds import as_structure, mu_lower, mu_sweep, mu_upper  # noqa: E402


def _ab13md(M: np.ndarray, blk) -> float:
    import slycot

    s = as_structure(blk)
    p, m = M.shape
    n = max(p, m)
    Z = np.zeros((n, n), complex)
    Z[:p, :m] = M
    nblock, itype = [], []
    for b in s.blocks:
        if b.kind == "full":
            nblock.append(max(b.rows, b.cols))
            itype.append(2)
        elif b.is_real:
            nblock += [1] * b.rows if b.rows == 1 else [b.rows]
            itype += [1]
        else:
            nblock.append(b.rows)
            itype.append(2)
    bound, *_ = slycot.ab13md(Z, np.array(nblock), np.array(itype))
    return float(bound)


METHODS = {
    "osborne": lambda Ms, blk: mu_upper(Ms, blk, method="osborne").value,
    "perron": lambda Ms, blk: mu_upper(Ms, blk, method="perron").value,
    "ab13md": lambda Ms, blk: np.array([_ab13md(M, blk) for M in Ms]),
    "lmi (cvxpy)": lambda Ms, blk: mu_upper(Ms, blk, backend="cvxpy").value,
    "lmi (clarabel path)": lambda Ms, blk: mu_upper(Ms, blk, backend="clarabel").value,
    "lmi (structured)": lambda Ms, blk: mu_upper(Ms, blk).value,
    "lmi (structured, 1/call)": lambda Ms, blk: np.array([mu_upper(M, blk).value for M in Ms]),
}
DEFAULT = "lmi (structured)"


def _run(Ms, blk, repeats, methods=METHODS):
    times = {k: np.inf for k in methods}
    vals = {}
    for _ in range(repeats):  # interleaved: every method once per repetition
        for name, f in methods.items():
            t = time.perf_counter()
            vals[name] = np.asarray(f(Ms, blk), float)
            times[name] = min(times[name], (time.perf_counter() - t) / len(Ms))
    best = np.min(np.array(list(vals.values())), axis=0)
    return times, {k: v / best for k, v in vals.items()}, vals


def _goal(label: str, measured: float, goal: float, unit: str = "× AB13MD") -> None:
    print(f"  goal {label}: {measured:.3g} {unit} (goal ≤ {goal:g}): {'met' if measured <= goal else 'NOT met'}")


def _table(title, times, ratios, ref="ab13md"):
    print(f"\n{title}")
    print(f"  {'method':<22} {'ms/point':>9} {'× ' + ref:>9} {'bound/best median':>18} {'worst':>9}")
    for k in times:
        print(f"  {k:<22} {1e3 * times[k]:9.2f} {times[k] / times[ref]:9.3f} "
              f"{np.median(ratios[k]):18.6f} {np.max(ratios[k]):9.6f}")


def shuttle_stack(n=40):
    import shuttle
    from mubounds import frequency_response

    H = shuttle.closed_loop(shuttle.olic("original"), shuttle.load_controller("k_h"))
    return H, frequency_response(H, np.logspace(-2, 2, n))


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--quick", action="store_true", help="fewer points (a smoke run)")
    args = ap.parse_args(argv)
    rng = np.random.default_rng(2026)
    n_rand = 8 if args.quick else 30
    Ms = rng.standard_normal((n_rand, 9, 9)) + 1j * rng.standard_normal((n_rand, 9, 9))
    t, r, _ = _run(Ms, [[1, 1]] * 9, args.repeats)
    _table(f"{n_rand} random 9×9 complex matrices, 9 complex scalar blocks", t, r)
    _goal("9 complex scalars, stack", t[DEFAULT] / t["ab13md"], 0.1)
    _goal("9 complex scalars, one per call", t["lmi (structured, 1/call)"] / t["ab13md"], 0.25)

    H, G = shuttle_stack(10 if args.quick else 40)
    blk = [[-1, 0]] * 9 + [[6, 9]]
    t, r, v = _run(G, blk, args.repeats)
    _table(f"shuttle 18×15 robust performance (k_h), {len(G)}-point stack, 9 real + 6×9 full", t, r)
    _goal("shuttle RP stack", t[DEFAULT] / t["ab13md"], 0.05)
    _goal("shuttle RP, one point per call", t["lmi (structured, 1/call)"] / t["ab13md"], 0.15)
    res = mu_upper(G, blk)
    excess = res.value / v["ab13md"] - 1.0
    gaps = np.array([np.inf if p.gap is None else p.gap for p in res])
    print(f"  structured bound ≤ AB13MD·(1 + 1e-7) at {int(np.sum(excess <= 1e-7))}/{len(G)} points (largest excess "
          f"{float(excess.max()):.1e}); certified gap ≤ 1e-6 at {int(np.sum(gaps <= 1e-6))}/{len(G)} (largest "
          f"{float(gaps.max()):.1e}); {np.mean([p.iterations for p in res]):.1f} interior-point iterations per point; "
          f"statuses: {sorted(set(p.solver_status for p in res))}")

    print("\nscaling with the number of complex scalar blocks (5 matrices, one repetition each: noisy)")
    for n in (9, 18, 36):
        Ms = rng.standard_normal((5, n, n)) + 1j * rng.standard_normal((5, n, n))
        t, r, _ = _run(Ms, [[1, 1]] * n, 1, {k: METHODS[k] for k in ("osborne", "ab13md", DEFAULT)})
        print(f"  n = {n:2d}: " + ", ".join(f"{k} {1e3 * v:.1f} ms" for k, v in t.items())
              + f"; {DEFAULT} {t[DEFAULT] / t['ab13md']:.3f} × AB13MD")
    _goal("36 complex scalars", t[DEFAULT] / t["ab13md"], 0.05)

    w = np.logspace(-2, 3, 200)
    t0 = time.perf_counter()
    res = mu_sweep(H, blk, w, lower=True, refine=True)
    el = time.perf_counter() - t0
    print(f"\n200-point shuttle RP sweep with peak refinement and lower bounds: {el:.2f} s "
          f"(peak {res.peak:.6f} at {res.peak_omega:.3g} rad/s, lower {res.peak_lower:.6f})")
    _goal("200-point sweep", el, 2.0, "s")
    t0 = time.perf_counter()
    mu_lower(G, blk)
    print(f"lower bounds alone: {1e3 * (time.perf_counter() - t0) / len(G):.1f} ms/point")
    return 0
