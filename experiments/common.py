"""Shared pieces of the shuttle experiments: settings and CLI, controllers, cached closed loops, job
planning and running (serially, on one forked process pool helper or on any executor), the JSON encoding of
numbers, progress lines.

Every analysis is a *task* ``(analysis, case, controller)`` computed by a pure function
``compute(case, controller, settings, **extra) -> dict`` of its module (registered in :data:`ANALYSES`), so
the same code runs in a standalone module (``python -m experiments.robust_performance``), in the cross-case
study (``python -m experiments.compare``), serially or in forked worker processes. The study's files are
read and written by :mod:`experiments.store`.
"""

from __future__ import annotations

import argparse
import dataclasses
import functools
import importlib
import logging
import math
import multiprocessing
import os
import sys
import time
import warnings
import contextlib
from concurrent.futures import FIRST_COMPLETED, Executor, ProcessPoolExecutor, wait
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

__all__ = ["CASE_NAMES", "CASE_LABELS", "CONTROLLERS", "RESYNTH", "ALL_CONTROLLERS", "MU_ANALYSES", "ANALYSES",
           "check_arguments", "RESYNTH_ANALYSES", "BLK_RP", "BLK_RS_COMPLEX", "BLK_RS_REAL", "BAND", "DEFAULT_ALPHAS", "WCPERF_LEVELS",
           "LARGE", "T0", "log", "Settings", "parse_floats", "parse_names", "add_common_arguments",
           "settings_from_args", "controller", "closed_loop", "available_controllers", "perturbed_stable",
           "jsonable", "finite", "num", "Task", "module", "run_task", "task_executor", "forked_pool", "run_tasks",
           "parallel_calls", "write_outputs", "plan", "by_case", "controller_order", "analysis_main",
           "step_followup", "report_errors"]

# One BLAS thread per process (see the Makefile) and a headless matplotlib, before numpy/matplotlib load
# anything heavy in a fresh interpreter.
for _v in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_v, "1")
os.environ.setdefault("MPLBACKEND", "Agg")

CASE_NAMES = ("original", "no_delay", "slow_actuators")
CASE_LABELS = {"original": "the guide's model (delay, nominal actuators)",
               "no_delay": "both delays removed (assignment 3.1)",
               "slow_actuators": "ζ and ω of both actuators at 90%, delays kept (assignment 3.2)"}
CONTROLLERS = ("k_h", "k_x", "k_mu_complex", "k_mu")
RESYNTH = "k_h_resynth"
ALL_CONTROLLERS = CONTROLLERS + (RESYNTH,)
MU_ANALYSES = ("np", "rs_complex", "rs_real", "rp")

#: The one registry of the study's analyses: key → module. Each module exposes
#: ``compute(case, controller, settings, **extra) -> dict`` (one result, JSON-encodable) and
#: ``write_case(case, results, out, settings) -> list[Path]`` (``DIR/<case>/<key>.json`` through
#: :mod:`experiments.store`, and the figures) and runs alone (``python -m <module>``). The four frequency-domain
#: tests (:data:`MU_ANALYSES`) are instances of :class:`experiments.mu_analysis.FrequencyAnalysis`.
ANALYSES = {
    "np": "experiments.nominal_performance",
    "rs_complex": "experiments.robust_stability_complex",
    "rs_real": "experiments.robust_stability_real",
    "rp": "experiments.robust_performance",
    "wcperf": "experiments.performance_degradation",
    "step": "experiments.time_response",
}
#: analyses run for the per-case re-synthesised k_h by default (wcperf costs ~30 s per controller)
RESYNTH_ANALYSES = ("np", "rs_complex", "rs_real", "rp", "step")

from shuttle import BLK_RP, BLK_RS_COMPLEX, BLK_RS_REAL  # noqa: E402,F401  (the model is their one source)

BAND = (1.0, 50.0)          # rad/s: where the actuator cases differ (shared/reference, last section)
DEFAULT_ALPHAS = (0.0, 0.1, 0.2, 0.3, 0.4, 0.5, 0.75, 1.0)
WCPERF_LEVELS = (0.5, 1.0)  # α at which every wcperf result quotes its bounds (its "at" entries, keys f"{α:g}")
LARGE = 1e300               # stands in for inf where a float is required

T0 = time.perf_counter()


_logger = logging.getLogger("experiments")


def log(msg: str) -> None:
    """A progress line (logger ``experiments``; the CLI stamps it with the elapsed time,
    :func:`experiments.progress.setup_logging`)."""
    _logger.info(msg)


# --------------------------------------------------------------------------------------------------
# settings

@dataclass(frozen=True)
class Settings:
    """Everything that changes the numbers (stored with every result)."""

    points: int = 100                  # μ / σ̄ grid: log-spaced points wmin..wmax
    wmin: float = 1e-2
    wmax: float = 1e3
    refine: bool = True                # golden-section refinement of the peak between grid points
    lower: bool = True                 # μ lower bounds
    grid_steps: int | None = 2         # mu_sweep: SDP steps per grid point (None: full accuracy); RP, RS complex
    wcperf_points: int = 24            # wcperf grid: 0 plus log-spaced points 1e-2..1e2
    alphas: tuple = DEFAULT_ALPHAS
    t_final: float = 10.0              # s, step responses
    progress: bool = True              # mu_sweep progress bars
    sweep_executor: str = "serial"     # mu_sweep's own executor inside a task ("serial" or "auto")

    def omega(self) -> np.ndarray:
        """The μ / σ̄ grid: ``points`` log-spaced frequencies ``wmin..wmax`` (rad/s)."""
        return np.logspace(math.log10(self.wmin), math.log10(self.wmax), int(self.points))

    def wcperf_omega(self) -> np.ndarray:
        """The wcperf grid: 0 plus ``wcperf_points`` log-spaced frequencies 1e-2..1e2 rad/s."""
        return np.r_[0.0, np.logspace(-2, 2, int(self.wcperf_points))]

    def as_dict(self) -> dict:
        """The settings as plain JSON values (stored with every result file and in summary.json)."""
        d = dataclasses.asdict(self)
        d["alphas"] = list(self.alphas)
        return d


def parse_floats(text: str) -> tuple:
    """argparse type: ``"0,0.5,1"`` → ``(0.0, 0.5, 1.0)`` (a clear error for anything else or an empty list)."""
    try:
        vals = tuple(float(x) for x in text.split(",") if x.strip())
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected comma-separated numbers, got {text!r}") from None
    if not vals:
        raise argparse.ArgumentTypeError("empty list")
    return vals


def _number(kind, minimum, strict: bool):
    """argparse type factory: a number of ``kind`` that is ≥ (or, ``strict``, >) ``minimum``."""
    def parse(text: str):
        try:
            v = kind(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"expected {'an integer' if kind is int else 'a number'}, "
                                             f"got {text!r}") from None
        if not (v > minimum if strict else v >= minimum) or (kind is float and not math.isfinite(v)):
            raise argparse.ArgumentTypeError(f"must be {'>' if strict else '≥'} {minimum:g}, got {text}")
        return v
    return parse


def check_arguments(p: argparse.ArgumentParser, args) -> None:
    """What the per-option types cannot see: ``--wmin`` below ``--wmax``, α ≥ 0 (``p.error`` otherwise)."""
    if args.wmin >= args.wmax:
        p.error(f"argument --wmin: must be below --wmax ({args.wmin:g} ≥ {args.wmax:g})")
    if any(a < 0 or not math.isfinite(a) for a in args.alphas):
        p.error(f"argument --alphas: sizes of the real perturbation must be finite and ≥ 0, got {args.alphas}")


def parse_names(allowed):
    """argparse type factory: a comma-separated list of names, each one of ``allowed``."""
    def parse(text: str) -> tuple:
        names = tuple(x.strip() for x in text.split(",") if x.strip())
        bad = [n for n in names if n not in allowed]
        if bad or not names:
            raise argparse.ArgumentTypeError(f"unknown name(s) {bad or text!r}; choose from {', '.join(allowed)}")
        return names
    return parse


def add_common_arguments(p: argparse.ArgumentParser, *, points_default: int = 100) -> None:
    """The options every analysis module and the study share (output directory, grids, cases, controllers,
    parallelism) on the parser ``p``."""
    p.add_argument("--out", default="results", type=Path, help="output directory (default: results)")
    p.add_argument("--points", type=_number(int, 2, False), default=points_default,
                   help=f"frequency points, log-spaced 1e-2..1e3 rad/s (default {points_default})")
    p.add_argument("--wmin", type=_number(float, 0, True), default=1e-2, help="lowest grid frequency, rad/s")
    p.add_argument("--wmax", type=_number(float, 0, True), default=1e3, help="highest grid frequency, rad/s")
    p.add_argument("--cases", type=parse_names(CASE_NAMES), default=CASE_NAMES,
                   help="comma-separated actuator cases (default: all three)")
    p.add_argument("--controllers", type=parse_names(CONTROLLERS), default=CONTROLLERS,
                   help="comma-separated stored controllers (default: k_h,k_x,k_mu_complex,k_mu; missing ones are skipped)")
    p.add_argument("--no-resynth", action="store_true", help="do not re-synthesise k_h per case (k_h_resynth)")
    p.add_argument("--no-refine", action="store_true", help="no peak refinement between grid points")
    p.add_argument("--no-lower", action="store_true", help="skip the μ lower bounds")
    p.add_argument("--grid-steps", type=_number(int, 0, False), default=2,
                   help="Dinkelbach steps per grid point for RP and complex RS when mu_sweep runs on the Clarabel "
                        "or cvxpy backend (0: full accuracy; default 2; each step's bound is certified). The default "
                        "structured solver, and real RS always, solve every point to full accuracy")
    p.add_argument("--wcperf-points", type=_number(int, 1, False), default=24,
                   help="wcperf grid: 0 plus N log-spaced points 1e-2..1e2 rad/s (default 24)")
    p.add_argument("--alphas", type=parse_floats, default=DEFAULT_ALPHAS,
                   help="wcperf uncertainty levels, comma-separated (default 0,.1,.2,.3,.4,.5,.75,1)")
    p.add_argument("--t-final", type=_number(float, 0, True), default=10.0, help="step-response length, s (default 10)")
    p.add_argument("--parallel", choices=("jobs", "sweep", "serial"), default="jobs",
                   help="jobs: a 2-process pool over (analysis, case, controller) tasks, serial mu_sweep inside "
                        "(default); sweep: tasks one after another, each mu_sweep on its own process pool; "
                        "serial: one process")
    p.add_argument("--workers", type=_number(int, 1, False), default=2, help="processes for --parallel jobs (default 2)")
    p.add_argument("--dask", metavar="ADDRESS", default=None,
                   help="run the tasks on a Dask distributed cluster instead: a scheduler address "
                        "(tcp://host:8786) or 'local' (a LocalCluster of --workers processes here); "
                        "needs the dask extra (pip install -e '.[dask]')")
    p.add_argument("--bars", action="store_true",
                   help="mu_sweep progress bars also inside pool workers (they interleave)")
    p.add_argument("--quiet", action="store_true", help="no mu_sweep progress bars")


def settings_from_args(args) -> Settings:
    """:class:`Settings` from the parsed common options (α = 0 always included, sorted)."""
    alphas = tuple(sorted(set(float(a) for a in args.alphas)))
    if alphas[0] != 0.0:
        alphas = (0.0,) + alphas
    bars = not args.quiet and (args.parallel != "jobs" or args.bars)
    return Settings(points=args.points, wmin=args.wmin, wmax=args.wmax, refine=not args.no_refine,
                    lower=not args.no_lower, grid_steps=None if args.grid_steps <= 0 else args.grid_steps,
                    wcperf_points=args.wcperf_points, alphas=alphas, t_final=args.t_final, progress=bars,
                    sweep_executor="auto" if args.parallel == "sweep" else "serial")


# --------------------------------------------------------------------------------------------------
# controllers and closed loops (cached per process)

@functools.lru_cache(maxsize=None)
def _resynth(case: str):
    """k_h re-synthesised on ``case`` and its info (γ, its lower bracket, order, source); cached."""
    import shuttle
    res = shuttle.design_k_h(case)
    return res.controller, {"gamma": float(res.gamma), "gamma_lower": float(res.gamma_lower),
                            "order": int(res.controller.nstates), "source": f"shuttle.design_k_h({case!r})"}


@functools.lru_cache(maxsize=None)
def _stored(name: str):
    """A stored controller ``shuttle/data/<name>.npz`` and its info (order, source, provenance); cached."""
    import shuttle
    K = shuttle.load_controller(name)
    try:
        meta = shuttle.controller_metadata(name)
    except Exception:  # noqa: BLE001 - provenance only
        meta = {}
    info = {"order": int(K.nstates), "source": f"shuttle/data/{name}.npz",
            "designed_on": (meta.get("case") or {}).get("name", "original")}
    if meta.get("saved"):
        info["saved"] = str(meta["saved"])
    if isinstance(meta.get("gamma"), (int, float)):
        info["gamma"] = float(meta["gamma"])
    return K, info


def controller(name: str, case: str):
    """``(K, info)`` for a stored controller (designed on the original case) or ``k_h_resynth`` (designed on
    ``case``). Raises ``shuttle.ControllerNotFoundError`` for a stored controller that does not exist yet."""
    if name == RESYNTH:
        return _resynth(case)
    return _stored(name)


@functools.lru_cache(maxsize=None)
def closed_loop(case: str, name: str):
    """The 18×15 closed loop ``closed_loop(olic(case), K)`` (cached)."""
    import shuttle
    K, _ = controller(name, case)
    return shuttle.closed_loop(shuttle.olic(case), K)


def available_controllers(names) -> list[str]:
    """The stored controllers among ``names`` that can be loaded; prints a clear line for the others."""
    import shuttle
    have = []
    for n in names:
        try:
            _stored(n)
            have.append(n)
        except shuttle.ControllerNotFoundError as exc:
            log(f"SKIP controller {n}: {exc}")
    return have


def perturbed_stable(sys, delta) -> tuple[bool, float]:
    """Is the closed loop stable with its first 9 channels closed by the real ``diag(delta)``? Returns
    ``(stable, max real part of the poles)``."""
    from mubounds.frequency import state_space_data
    A, B, C, D = state_space_data(sys)
    n = len(delta)
    Dl = np.diag(np.asarray(delta, float))
    loop = np.eye(n) - D[:n, :n] @ Dl
    if np.linalg.cond(loop) > 1e12:
        return False, math.inf
    Acl = A + B[:, :n] @ Dl @ np.linalg.solve(loop, C[:n])
    m = float(np.max(np.linalg.eigvals(Acl).real))
    return m < 0, m


# --------------------------------------------------------------------------------------------------
# JSON encoding of numbers (the files themselves: experiments.store)

def jsonable(obj):
    """Plain JSON types: numpy → python; inf → "inf"/"-inf"; NaN → None (strict JSON, no NaN literals)."""
    if isinstance(obj, dict):
        return {str(k): jsonable(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [jsonable(v) for v in obj]
    if isinstance(obj, np.ndarray):
        return jsonable(obj.tolist())
    if isinstance(obj, (np.bool_, bool)):
        return bool(obj)
    if isinstance(obj, (np.integer, int)):
        return int(obj)
    if isinstance(obj, (np.floating, float)):
        x = float(obj)
        if math.isnan(x):
            return None
        if math.isinf(x):
            return "inf" if x > 0 else "-inf"
        return x
    if isinstance(obj, complex):
        return [jsonable(obj.real), jsonable(obj.imag)]
    if obj is None or isinstance(obj, str):
        return obj
    if isinstance(obj, Path):
        return str(obj)
    return str(obj)


def finite(x, default: float = LARGE) -> float:
    """A finite float for fields that must be one (inf → ``LARGE``, NaN → ``default``)."""
    try:
        x = float(x)
    except (TypeError, ValueError):
        return float(default)
    if math.isnan(x):
        return float(default)
    if math.isinf(x):
        return LARGE if x > 0 else -LARGE
    return x


def num(x) -> float:
    """Inverse of :func:`jsonable` for one number: "inf" → inf, None → NaN."""
    if x is None:
        return math.nan
    if isinstance(x, str):
        return float(x)
    return float(x)


# --------------------------------------------------------------------------------------------------
# tasks

@dataclass(frozen=True)
class Task:
    """One unit of work: ``analysis`` of ``controller`` on ``case``; ``extra`` keyword arguments for its
    ``compute`` (the time responses get their wcperf task's worst-case δ)."""

    analysis: str
    case: str
    controller: str
    extra: dict = field(default_factory=dict, hash=False, compare=False)

    @property
    def label(self) -> str:
        """``"<analysis> <case>/<controller>"`` for progress lines."""
        return f"{self.analysis:<10} {self.case}/{self.controller}"


def module(analysis: str):
    """The module registered for ``analysis`` in :data:`ANALYSES` (imported on first use)."""
    return importlib.import_module(ANALYSES[analysis])


def run_task(task: Task, settings: Settings) -> dict:
    """Compute one task (in this process): the analysis module's ``compute``, timed; errors are caught and
    returned as ``{"error": ...}`` so one failure does not stop the study."""
    t = time.perf_counter()
    log(f"start {task.label} (pid {os.getpid()})")
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")  # MuSolverWarning per fallback point: counted in the results
            res = module(task.analysis).compute(task.case, task.controller, settings, **task.extra)
    except Exception as exc:  # noqa: BLE001 - reported, the study goes on
        import traceback
        res = {"error": f"{type(exc).__name__}: {exc}", "traceback": traceback.format_exc()}
    res.update(analysis=task.analysis, case=task.case, controller=task.controller,
               elapsed=time.perf_counter() - t, pid=os.getpid())
    return res


def _summary_line(res: dict) -> str:
    """One result in a few words for the progress log (the error, the peak, or the module's ``line``)."""
    if "error" in res:
        return f"ERROR {res['error']}"
    if "upper" in res and isinstance(res.get("upper"), (int, float)):
        return f"peak {res['upper']:.4g} (lower {res.get('lower', float('nan')):.4g}) at {res['omega']:.3g} rad/s"
    return res.get("line", "done")


@contextlib.contextmanager
def task_executor(address: str | None, workers: int = 2):
    """The executor ``--dask`` asks for: ``None`` without it; else a ``dask.distributed`` client's
    ``get_executor()`` on the scheduler at ``address``, or on a LocalCluster of ``workers`` single-threaded
    processes for ``"local"`` (closed on exit). Any ``concurrent.futures.Executor`` works the same way."""
    if not address:
        yield None
        return
    try:
        import distributed
    except ImportError:
        raise SystemExit("--dask needs dask.distributed: pip install -e '.[dask]'") from None
    with contextlib.ExitStack() as stack:
        if address == "local":
            target = stack.enter_context(distributed.LocalCluster(
                n_workers=max(1, workers), threads_per_worker=1, processes=True, dashboard_address=None))
        else:
            target = address
        try:
            client = stack.enter_context(distributed.Client(target, timeout=20))
        except (OSError, TimeoutError, ValueError) as exc:
            raise SystemExit(f"--dask {address}: cannot reach a Dask scheduler there ({exc})") from None
        log(f"dask: {client}")
        yield client.get_executor()


def forked_pool(workers: int) -> ProcessPoolExecutor:
    """The study's process pool: ``workers`` forked processes (they start at once with everything this
    process imported, one BLAS thread each as set at import). Use as ``with forked_pool(n) as pool:``; it
    waits for its work and shuts down on exit. (:func:`mubounds.parallel.default_executor` is a different
    thing: one long-lived pool on every core for mu_sweep's frequency chunks.)"""
    return ProcessPoolExecutor(max_workers=workers, mp_context=multiprocessing.get_context("fork"))


def _pooled(parallel: str, workers: int, n: int) -> bool:
    """Whether ``n`` jobs go to :func:`forked_pool`: ``parallel="jobs"``, more than one worker and more than
    one job."""
    return parallel == "jobs" and workers > 1 and n > 1


def run_tasks(tasks: list[Task], settings: Settings, *, parallel: str = "jobs", workers: int = 2,
              followup=None, executor: Executor | None = None, progress=None) -> dict:
    """Run ``tasks``; returns ``{(analysis, case, controller): result}``.

    ``executor``: any ``concurrent.futures.Executor`` (e.g. a Dask cluster's, :func:`task_executor`) runs
    the tasks, biggest first; otherwise ``parallel="jobs"``: :func:`forked_pool` of ``workers``;
    ``"sweep"``/``"serial"``: one after another in this process (``settings.sweep_executor`` says whether
    each mu_sweep uses its own pool). ``followup(task, result) -> list[Task]`` may add tasks when one
    finishes (the time responses wait for the worst-case perturbation of their wcperf task).
    ``progress(done, total, label)`` is called after each task (the CLI's bar, :class:`experiments.progress.TaskBar`).
    Results do not depend on where the tasks run.
    """
    results: dict = {}
    order = {"rp": 0, "wcperf": 1, "rs_real": 2, "rs_complex": 3, "np": 4, "step": 5}
    pending = sorted(tasks, key=lambda t: order.get(t.analysis, 9))
    total = [len(pending)]
    t0 = time.perf_counter()

    def finished(task, res):
        results[(task.analysis, task.case, task.controller)] = res
        log(f"done  {task.label:<34} {_summary_line(res)}  ({res['elapsed']:.1f}s) "
            f"[{len(results)}/{total[0]}]")
        new = list(followup(task, res)) if followup else []
        total[0] += len(new)
        if progress is not None:
            progress(len(results), total[0], task.label)
        return new

    def on_pool(pool, where):
        futs = {pool.submit(run_task, task, settings): task for task in pending}
        log(f"queued {len(pending)} tasks on {where} (more follow as wcperf tasks finish)")
        while futs:
            done, _ = wait(list(futs), return_when=FIRST_COMPLETED)
            for f in done:
                task = futs.pop(f)
                for nt in finished(task, f.result()):
                    futs[pool.submit(run_task, nt, settings)] = nt

    if executor is not None:
        on_pool(executor, type(executor).__name__)
        parallel = type(executor).__name__
    elif _pooled(parallel, workers, len(pending)):
        with forked_pool(workers) as pool:
            on_pool(pool, f"{workers} worker processes")
    else:
        queue = list(pending)
        while queue:
            task = queue.pop(0)
            queue.extend(finished(task, run_task(task, settings)))
    log(f"{len(results)} tasks in {time.perf_counter() - t0:.1f}s ({parallel}"
        f"{f', {workers} workers' if parallel == 'jobs' else ''})")
    return results


def parallel_calls(calls, *, parallel: str = "jobs", workers: int = 2) -> list:
    """Run ``[(fn, args), ...]`` (top-level functions) on :func:`forked_pool` for ``parallel="jobs"``, else in
    order; returns their results in order (used for the figures, which take ~1 s each)."""
    if _pooled(parallel, workers, len(calls)):
        importlib.import_module("matplotlib.pyplot")  # imported once, before the fork
        with forked_pool(workers) as pool:
            futs = [pool.submit(fn, *args) for fn, args in calls]
            return [f.result() for f in futs]
    return [fn(*args) for fn, args in calls]


def write_outputs(analysis: str, case: str, results: dict, out: Path, settings: Settings) -> list:
    """``module(analysis).write_case`` (a top-level function for :func:`parallel_calls`)."""
    return module(analysis).write_case(case, results, Path(out), settings)


def plan(analyses, cases, controllers, *, resynth: bool = True, resynth_analyses=RESYNTH_ANALYSES) -> list:
    """Tasks for every (analysis, case, controller) plus ``k_h_resynth`` per case for ``resynth_analyses``.

    The re-synthesis is analysed on the original case too: compared with the stored k_h it measures how much
    the study's numbers move when k_h is regenerated in another environment (LAPACK, BLAS, CPU kernels)."""
    tasks = []
    for case in cases:
        names = list(controllers) + ([RESYNTH] if resynth else [])
        for a in analyses:
            if a == "step":
                continue  # added by the caller (they depend on wcperf)
            for n in names:
                if n == RESYNTH and a not in resynth_analyses:
                    continue
                tasks.append(Task(a, case, n))
    return tasks


def by_case(results: dict, analysis: str) -> dict:
    """``{case: {controller: result}}`` for one analysis (errors dropped)."""
    out: dict = {}
    for (a, c, n), r in results.items():
        if a == analysis and "error" not in r:
            out.setdefault(c, {})[n] = r
    return out


def controller_order(names) -> list[str]:
    """``names`` in the study's controller order (:data:`ALL_CONTROLLERS`, unknown names last)."""
    return sorted(names, key=lambda n: ALL_CONTROLLERS.index(n) if n in ALL_CONTROLLERS else 99)


# --------------------------------------------------------------------------------------------------
# standalone analysis modules

def analysis_main(analysis: str, argv=None, *, description: str = "") -> int:
    """``python -m experiments.<module> --out DIR --points N --cases ...`` for one analysis: compute it for
    every case and controller and write ``DIR/<case>/<analysis>.json`` and its figure(s)."""
    p = argparse.ArgumentParser(prog=f"python -m {ANALYSES[analysis]}", description=description)
    add_common_arguments(p)
    args = p.parse_args(argv)
    check_arguments(p, args)
    from .progress import TaskBar, setup_logging
    setup_logging()
    settings = settings_from_args(args)
    controllers = available_controllers(args.controllers)
    log(f"{analysis}: cases {', '.join(args.cases)}; controllers {', '.join(controllers) or 'none'}"
        f"{'' if args.no_resynth else ' + ' + RESYNTH}; {settings.points} points")
    want = ("wcperf", "step") if analysis == "step" else (analysis,)
    tasks = plan(want, args.cases, controllers, resynth=not args.no_resynth)
    followup = None
    if analysis == "step":
        followup = step_followup
        if not args.no_resynth:
            tasks += [Task("step", case, RESYNTH) for case in args.cases]
    bar = TaskBar()
    with task_executor(args.dask, args.workers) as ex:
        try:
            results = run_tasks(tasks, settings, parallel=args.parallel, workers=args.workers, followup=followup,
                                executor=ex, progress=bar)
        finally:
            bar.close()
    report_errors(results)
    calls = [(write_outputs, (a, case, by_case(results, a)[case], Path(args.out), settings))
             for case in args.cases for a in want if by_case(results, a).get(case)]
    for paths in parallel_calls(calls, parallel=args.parallel, workers=args.workers):
        for path in paths:
            log(f"wrote {path}")
    return 0


def step_followup(task, res) -> list:
    """Follow-up rule: when a wcperf task finishes, run the step responses with its worst-case δ."""
    if task.analysis != "wcperf":
        return []
    wd = None if "error" in res else {"worst_delta": res.get("worst_delta"),
                                      "alpha_max": res.get("alpha", [1.0])[-1]}
    return [Task("step", task.case, task.controller, extra={"wcperf": wd})]


def report_errors(results: dict) -> list[str]:
    """Log every failed task of ``results`` (its traceback too with ``EXPERIMENTS_DEBUG`` set); returns the
    ``"<analysis>/<case>/<controller>: <error>"`` lines."""
    errs = []
    for key, r in results.items():
        if "error" in r:
            errs.append(f"{'/'.join(key)}: {r['error']}")
            log(f"ERROR in {'/'.join(key)}: {r['error']}")
            if os.environ.get("EXPERIMENTS_DEBUG"):
                print(r.get("traceback", ""), file=sys.stderr)
    return errs
