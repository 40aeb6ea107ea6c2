"""Mutation check of the certificate code: does the suite notice when a proof step is broken?

Each mutant is one deliberate edit of the library that makes a check weaker or a bound unsound (a test
dropped, a tolerance widened, a sign flipped, a scaling left out). For each, a copy of the working tree gets
the edit and the tests that cover that code run on it; the mutant is *killed* when they fail. A mutant whose
snippet is no longer in the source is reported *stale* (the list must follow the code), and one whose
tests fail without any mutation is not run; neither is counted as killed. ``python -m benchmarks.mutations`` prints the score and every surviving mutant; ``--only ID`` runs
some; ``--full`` runs the whole suite on each survivor before calling it a survivor. Not part of CI: about
a minute per mutant on the 2-core machine.
"""

from __future__ import annotations

import argparse
import os
import shutil
import subprocess
import sys
import tempfile
import time
from dataclasses import dataclass
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent

UPPER_TESTS = ("tests/test_forgery.py", "tests/test_upper.py", "tests/test_structured.py", "tests/test_references.py",
               "tests/test_soundness.py", "tests/test_duality.py")
LOWER_TESTS = ("tests/test_forgery.py", "tests/test_lower.py", "tests/test_lower_soundness.py", "tests/test_references.py",
               "tests/test_soundness.py")
AXIS_TESTS = ("tests/test_axis.py", "tests/test_axis_forgery.py", "tests/test_axis_limits.py", "tests/test_discrete_mu.py")
BNB_TESTS = ("tests/test_bnb.py", "tests/test_bnb_soundness.py", "tests/test_references.py")
SAMPLED_TESTS = ("tests/test_sampled_data.py", "tests/test_sampled_robust.py")
CIRCLE_TESTS = ("tests/test_sampled_circle.py",)


@dataclass(frozen=True)
class Mutant:
    id: str
    path: str
    old: str
    new: str
    tests: tuple
    what: str


MUTANTS = (
    # --- upper-bound certificates (certificate.py) ---
    Mutant("cert-g-hermitian", "mubounds/certificate.py",
           "if np.max(np.abs(Gi - Gi.conj().T)) > tol * max(1.0, float(np.max(np.abs(Gi)))):", "if False:",
           UPPER_TESTS, "a non-Hermitian G accepted"),
    Mutant("cert-positive-definite", "mubounds/certificate.py",
           "if np.linalg.eigvalsh(_herm(sc.pw))[0] <= 0 or np.linalg.eigvalsh(_herm(sc.pz))[0] <= 0:", "if False:",
           UPPER_TESTS, "indefinite P_z, P_w accepted"),
    Mutant("cert-full-block-scalar", "mubounds/certificate.py",
           "if (np.max(np.abs(Pz - d * np.eye(b.cols))) > tol * scale", "if (False",
           UPPER_TESTS, "a full block's scaling need not be d·I"),
    Mutant("cert-same-sides", "mubounds/certificate.py",
           "if np.max(np.abs(Pz - Pw)) > tol * scale:", "if False:",
           UPPER_TESTS, "a repeated scalar's scalings may differ on the two sides"),
    Mutant("cert-block-diagonal", "mubounds/certificate.py",
           'if np.max(np.abs(sc.pz[~mask_z]), initial=0.0) > tol * scale:', "if False:",
           UPPER_TESTS, "P_z need not be block diagonal"),
    Mutant("cert-g-outside-real", "mubounds/certificate.py",
           "if sc.g is not None and np.max(np.abs(sc.g[~mask_g]), initial=0.0)", "if False and np.max(np.abs(sc.g[~mask_g]), initial=0.0)",
           UPPER_TESTS, "G allowed on complex blocks"),
    Mutant("cert-residual-tolerance", "mubounds/certificate.py",
           "ok = bool(ev <= (tol if beta > 0 else 0.0) + slack)", "ok = bool(ev <= 1e-2 + slack)",
           UPPER_TESTS, "an LMI residual of 1% of β² accepted"),
    Mutant("cert-bound-rounded-down", "mubounds/certificate.py",
           "return f * float(np.sqrt(max(lam + eig_slack(C), 0.0))) * (1.0 + ROUND_UP)",
           "return f * float(np.sqrt(max(lam, 0.0))) * 0.999",
           UPPER_TESTS, "the bound from the scalings rounded 0.1% down"),
    Mutant("cert-g-sign", "mubounds/certificate.py",
           "A = A + 1j * (X - X.conj().T)", "A = A + 1j * (X.conj().T - X)",
           UPPER_TESTS, "the G term of the pencil with the wrong sign"),
    Mutant("cert-no-rescaling", "mubounds/certificate.py",
           "f = power_of_two_near(float(np.max(np.abs(M), initial=0.0)))", "f = 1.0",
           UPPER_TESTS, "no rescaling before the eigenvalue test (under/overflow)"),
    # --- the LMI's G scalings (the mutation the issue names) ---
    Mutant("lmi-no-g-repeated-real", "mubounds/upper/_lmi_model.py",
           "                if b.is_real:\n                    for E in hermitian_basis(b.rows):",
           "                if b.is_real and b.rows == 1:\n                    for E in hermitian_basis(b.rows):",
           UPPER_TESTS, "no G scalings for repeated real blocks"),
    # --- dual certificate (duality.py) ---
    Mutant("dual-g-residual", "mubounds/duality.py",
           "G_RESIDUAL_MAX = 1e-12", "G_RESIDUAL_MAX = 1e-1",
           UPPER_TESTS, "a W far from G-orthogonal accepted as dual certificate"),
    # --- lower-bound witnesses (results.py) ---
    Mutant("lower-no-singularity", "mubounds/results.py",
           "ok = structured and err <= tol and sing <= tol * scale", "ok = structured and err <= tol",
           LOWER_TESTS, "a witness with I − ΔM nonsingular accepted"),
    Mutant("lower-block-norm", "mubounds/results.py",
           "ok = structured and err <= tol and sing <= tol * scale", "ok = structured and err <= 1.0 and sing <= tol * scale",
           LOWER_TESTS, "a witness with block norms up to 2/value accepted"),
    Mutant("lower-no-eigen-test", "mubounds/results.py",
           "    sing = _eigen_singular(M, s, delta, tol, scale)     # structure and norms are checked above, once\n    if sing:",
           "    sing = _eigen_singular(M, s, delta, tol, scale)     # structure and norms are checked above, once\n    if True:",
           LOWER_TESTS, "the scale-free eigenvalue test of the witness skipped"),
    Mutant("lower-unstructured", "mubounds/results.py",
           "structured = bool(np.all(np.isfinite(delta))) and s.contains(delta, tol=1e-8)", "structured = True",
           LOWER_TESTS, "an unstructured Δ accepted as witness"),
    # --- whole-axis certificates (PeakCertificate.verify) ---
    Mutant("axis-coverage-gap", "mubounds/axis/__init__.py",
           "                if a > reach:\n                    return f\"a gap", "                if False:\n                    return f\"a gap",
           AXIS_TESTS, "verify() no longer checks the covering for gaps (the issue's mutation)"),
    Mutant("axis-coverage-reach", "mubounds/axis/__init__.py",
           "            if reach != w_hi:", "            if False:",
           AXIS_TESTS, "verify() no longer checks that the intervals reach ω_hi"),
    Mutant("axis-crossing", "mubounds/axis/__init__.py",
           "            if np.any(inside):\n                return f\"det Φ crosses zero inside",
           "            if False:\n                return f\"det Φ crosses zero inside",
           AXIS_TESTS, "verify() ignores a crossing of det Φ inside an interval (samples only)"),
    Mutant("axis-centre-strict", "mubounds/axis/__init__.py",
           "        if not ev + slack < 0:\n            return f\"Φ is not negative definite at the centre",
           "        if False:\n            return f\"Φ is not negative definite at the centre",
           AXIS_TESTS, "verify() does not require Φ ≺ 0 at an interval's centre"),
    Mutant("axis-upper-largest-level", "mubounds/axis/__init__.py",
           "            if not len(iv) or not self.upper == covered:", "            if not len(iv):",
           AXIS_TESTS, "upper need not be the largest certified level"),
    Mutant("axis-witness-singular", "mubounds/axis/__init__.py",
           "        if not lam.size or float(np.min(np.abs(lam - 1.0))) > WITNESS_TOL:", "        if not lam.size:",
           AXIS_TESTS, "the lower bound's witness need not make I − MΔ singular"),
    Mutant("axis-boundary-pole", "mubounds/axis/__init__.py",
           "        if bad.size:\n            return False, 0,", "        if False:\n            return False, 0,",
           AXIS_TESTS, "verify_rigorous() walks across a pole on the imaginary axis"),
    Mutant("axis-stability-margin", "mubounds/frequency.py",
           "STABILITY_MARGIN = 1e-9", "STABILITY_MARGIN = -1e-3",
           AXIS_TESTS + ("tests/test_sweep.py",), "slightly unstable systems accepted as stable"),
    # --- lower bounds (mubounds/lower) ---
    Mutant("lower-zero-for-repeated-real", "mubounds/lower/__init__.py",
           "    zero = np.zeros((s.m, s.p), complex)\n    value, delta = float(pt.value) * nrm, np.asarray(pt.delta, complex) / nrm\n",
           "    zero = np.zeros((s.m, s.p), complex)\n    value, delta = float(pt.value) * nrm, np.asarray(pt.delta, complex) / nrm\n"
           "    if any(b.is_real and b.rows > 1 for b in s.blocks):\n        value = 0.0\n",
           LOWER_TESTS, "mu_lower returns 0 for every structure with a repeated real block (the issue's mutation)"),
    Mutant("lower-own-check-skipped", "mubounds/lower/__init__.py",
           "        chk = check_lower_bound(M, s, delta, value)\n        if not chk:",
           "        chk = check_lower_bound(M, s, delta, value)\n        if False:",
           LOWER_TESTS, "mu_lower returns a candidate its own witness check rejects"),
    Mutant("witness-eigen-tolerance", "mubounds/results.py",
           "    ok = dist <= tol and e <= tol", "    ok = dist <= 1e-2",
           LOWER_TESTS + ("tests/test_bnb_soundness.py",), "the scale-free eigenvalue test of a witness made loose"),
    # --- branch and bound (mubounds/bnb) ---
    Mutant("bnb-tiling", "mubounds/bnb/_result.py",
           "        if not _tiles(root, [lf.path for lf in self.leaves]):\n            return BnbCheck(False, \"the leaves do not tile the root cube\")",
           "        if False:\n            return BnbCheck(False, \"the leaves do not tile the root cube\")",
           BNB_TESTS + ("tests/test_forgery.py",), "BnbResult.verify() accepts leaves that do not tile the cube"),
    Mutant("bnb-leaf-margin", "mubounds/bnb/_result.py",
           "            if m is None or m < lf.margin * (1 - 1e-12):", "            if m is None:",
           BNB_TESTS + ("tests/test_forgery.py",), "a leaf's claimed margin not compared with the recomputed one"),
    Mutant("bnb-upper-from-margins", "mubounds/bnb/_result.py",
           "        ok = self.upper * margin >= 1 - 1e-12", "        ok = True",
           BNB_TESTS + ("tests/test_forgery.py",), "upper not required to follow from the leaves"),
    Mutant("peak-bnb-headline", "mubounds/bnb/_peak.py",
           "            if self.upper < r.upper * (1 - _SOLVER_TIE):", "            if False:",
           ("tests/test_forgery.py", "tests/test_bnb.py"), "PeakBnb.upper may be below a tightened point"),
    # --- worst-case performance ---
    Mutant("wcperf-headline-upper", "mubounds/wcperf/__init__.py",
           "            if up[j] < float(np.max(env[j])) * (1 - 1e-9):", "            if False:",
           ("tests/test_wcperf.py", "tests/test_wcperf_soundness.py", "tests/test_forgery.py"), "wc(α) upper bound not tied to its certificates"),
    Mutant("wcperf-rs-margin", "mubounds/wcperf/__init__.py",
           "            bad = [float(a) for a in al[finite] if not self.stability.certifies(a)]", "            bad = []",
           ("tests/test_wcperf.py", "tests/test_wcperf_soundness.py", "tests/test_forgery.py"), "finite wc(α) beyond the certified robust-stability margin accepted"),
    Mutant("wcperf-gain-leaf", "mubounds/wcperf/_bnb.py",
           "if Mh is None or not certified_gain(Mh, n, 1.0, lf.d, lf.g) <= lf.bound * (1 + 1e-12):",
           "if Mh is None:", ("tests/test_wcperf.py", "tests/test_wcperf_soundness.py", "tests/test_forgery.py"), "a wcperf leaf's bound not re-certified from its scalings"),
    # --- sweeps ---
    Mutant("sweep-headline-upper", "mubounds/sweep.py",
           "        if np.any(np.asarray(self.upper, float) < np.array([p.value for p in ups]) * (1 - _TIE)):",
           "        if False:", ("tests/test_sweep.py", "tests/test_forgery.py"), "a grid upper bound below its certificate"),
    Mutant("sweep-system-tie", "mubounds/sweep.py",
           "    return bool(np.allclose(a, b, rtol=1e-9, atol=1e-12 * max(1.0, float(np.abs(a).max()))))",
           "    return True", ("tests/test_sweep.py", "tests/test_forgery.py"),
           "SweepResult.verify(sys) accepts another system's certificates"),
    # --- sampled-data box certificates ---
    Mutant("sampled-volume", "mubounds/sampled/__init__.py",
           "if not inside or abs(volume - 1.0) > 1e-9 or np.any(h <= 0):", "if not inside or np.any(h <= 0):",
           SAMPLED_TESTS, "leaves need not fill the box"),
    Mutant("sampled-disjoint", "mubounds/sampled/__init__.py",
           "        if overlap.any():\n            return False", "        if False:\n            return False",
           SAMPLED_TESTS, "overlapping leaves accepted"),
    Mutant("sampled-leaf-reproved", "mubounds/sampled/__init__.py",
           "return all(ok(_box_value(loop, ci, hi, cert.kind, cert.omega_min, cert.target)) for ci, hi in zip(c, h))",
           "return True", SAMPLED_TESTS, "verify() does not re-prove the leaves"),
    Mutant("sampled-enclosure-halved", "mubounds/sampled/_enclosure.py",
           "out.append(Enclosure(lam, gen, (coupling @ d) / d))", "out.append(Enclosure(lam, gen, 0.5 * (coupling @ d) / d))",
           SAMPLED_TESTS, "Gershgorin radii halved (unsound enclosure)"),
    Mutant("sampled-remainder-dropped", "mubounds/sampled/_enclosure.py",
           "couplings = [a_off + model.remainder + slack]", "couplings = [a_off + slack]",
           SAMPLED_TESTS, "the Taylor remainder left out of the discs"),
    Mutant("circle-remainder-dropped", "mubounds/sampled/_circle.py",
           "gram = 2.0 * kappa ** 2 * (1 + mp) * (", "gram = 0.0 * kappa ** 2 * (1 + mp) * (",
           CIRCLE_TESTS, "the exponential's second-order remainder left out of the circle model"),
    Mutant("circle-product-dropped", "mubounds/sampled/_circle.py",
           "gram = gram + 2.0 * mp * sum(", "gram = gram + 0.0 * mp * sum(",
           CIRCLE_TESTS, "the product of the first-order terms left out of the circle model"),
    Mutant("circle-peak-unchecked", "mubounds/sampled/_circle.py",
           "why = self.peak.failure(sys=mdl.system, blk=[list(b) for b in mdl.blk])", 'why = ""',
           CIRCLE_TESTS, "verify() does not re-check the whole-circle certificate against the rebuilt model"),
    Mutant("circle-bound-unchecked", "mubounds/sampled/_circle.py",
           "if self.bound > allowed * (1 + 1e-15):", "if False:",
           CIRCLE_TESTS, "a certified box larger than reference/μ̄ accepted"),
    Mutant("circle-no-max-one", "mubounds/sampled/_circle.py",
           "bound = float(reference) / (max(1.0, peak.upper) * (1 + CERTIFY_ROOM))",
           "bound = float(reference) / (peak.upper * (1 + CERTIFY_ROOM))",
           CIRCLE_TESTS, "μ̄ < 1 extrapolated beyond the model's box (the remainder grows faster than α)"),
    Mutant("sampled-destabilising-check", "mubounds/sampled/__init__.py",
           'if not (_point_value(loop, self.delta, "stability", 0.0) >= 1.0',
           'if not (_point_value(loop, self.delta, "stability", 0.0) >= 0.0',
           SAMPLED_TESTS, "a destabilising δ need not destabilise"),
)


def _copy_tree(dst: Path) -> None:
    common = shutil.ignore_patterns(".git", ".venv", "__pycache__", "*.pyc", ".pytest_cache", ".hypothesis",
                                    "build", "*.egg-info")

    def ignore(where, names):
        # the study's output folders at the top only: mubounds/results.py is code and must be copied
        top = shutil.ignore_patterns("results*")(where, names) if Path(where) == ROOT else set()
        return set(common(where, names)) | set(top)

    shutil.copytree(ROOT, dst, ignore=ignore, dirs_exist_ok=True)


def _pytest(tree: Path, tests, timeout: float) -> tuple[int, float]:
    env = dict(os.environ, PYTHONPATH=str(tree), OPENBLAS_NUM_THREADS="1", OMP_NUM_THREADS="1",
               MKL_NUM_THREADS="1", MPLBACKEND="Agg")
    t0 = time.perf_counter()
    try:
        rc = subprocess.run([sys.executable, "-m", "pytest", "-x", "-q", "-p", "no:cacheprovider", *tests],
                            cwd=tree, env=env, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL,
                            timeout=timeout).returncode
    except subprocess.TimeoutExpired:
        rc = -1
    return rc, time.perf_counter() - t0


def _imports_copy(tree: Path) -> bool:
    """Every source file is in the copy, and the copy's modules are the ones imported (an editable install's
    finder would otherwise serve a file missing from the copy from the working tree)."""
    for pkg in ("mubounds", "shuttle", "experiments", "tests", "benchmarks"):
        missing = [p for p in (ROOT / pkg).rglob("*.py") if not (tree / p.relative_to(ROOT)).is_file()]
        if missing:
            print(f"not copied: {[str(p.relative_to(ROOT)) for p in missing]}", flush=True)
            return False
    env = dict(os.environ, PYTHONPATH=str(tree))
    code = "import mubounds, mubounds.results as r; print(mubounds.__file__); print(r.__file__)"
    out = subprocess.run([sys.executable, "-c", code], cwd=tree, env=env, capture_output=True, text=True).stdout
    lines = out.split()
    return len(lines) == 2 and all(x.startswith(str(tree)) for x in lines)


def run(mutants, *, full: bool = False, timeout: float = 900.0) -> dict:
    results = {}
    with tempfile.TemporaryDirectory(prefix="mutants-") as tmp:
        tree = Path(tmp) / "tree"
        _copy_tree(tree)
        if not _imports_copy(tree):
            raise SystemExit("the copy's mubounds is not the one imported: check PYTHONPATH precedence")
        baseline = {}
        for tests in dict.fromkeys(m.tests for m in mutants):
            rc, dt = _pytest(tree, tests, timeout)
            baseline[tests] = rc == 0
            print(f"baseline {' '.join(Path(t).stem for t in tests)}: {'passes' if rc == 0 else 'FAILS'} ({dt:.0f} s)",
                  flush=True)
        for m in mutants:
            if not baseline[m.tests]:
                results[m.id] = ("no baseline", 0.0)
                print(f"{m.id:32s} NOT RUN (its tests fail without the mutation)", flush=True)
                continue
            src = tree / m.path
            text = src.read_text()
            if text.count(m.old) != 1:
                results[m.id] = ("stale", 0.0)
                print(f"{m.id:32s} STALE (snippet found {text.count(m.old)} times in {m.path})", flush=True)
                continue
            src.write_text(text.replace(m.old, m.new))
            try:
                rc, dt = _pytest(tree, m.tests, timeout)
                if rc == 0 and full:
                    rc, dt2 = _pytest(tree, ("tests",), 4 * timeout)
                    dt += dt2
            finally:
                src.write_text(text)
            verdict = "killed" if rc != 0 else "survived"
            results[m.id] = (verdict, dt)
            print(f"{m.id:32s} {verdict:9s} {dt:6.1f} s  ({m.what})", flush=True)
    return results


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--only", nargs="*", help="mutant ids to run (default: all)")
    ap.add_argument("--full", action="store_true", help="run the whole suite on a mutant its own tests miss")
    ap.add_argument("--list", action="store_true", help="list the mutants and exit")
    args = ap.parse_args(argv)
    chosen = [m for m in MUTANTS if not args.only or m.id in args.only]
    if args.list:
        for m in chosen:
            print(f"{m.id:32s} {m.path:34s} {m.what}")
        return 0
    res = run(chosen, full=args.full)
    counted = {k: v for k, v in res.items() if v[0] in ("killed", "survived")}
    killed = sum(v[0] == "killed" for v in counted.values())
    print(f"\nmutation score: {killed}/{len(counted)} killed"
          + (f" ({100 * killed / len(counted):.0f}%)" if counted else "")
          + f"; {len(res) - len(counted)} stale or without a passing baseline")
    for k, v in res.items():
        if v[0] != "killed":
            print(f"  {v[0]}: {k}")
    return 0 if killed == len(counted) and len(counted) == len(res) else 1


if __name__ == "__main__":
    raise SystemExit(main())
