"""The whole study: every analysis for every case and controller, the cross-case comparison and the report.

::

    python -m experiments.compare --out DIR [--points 100] [--cases original,no_delay,slow_actuators]

runs nominal performance, complex and real robust stability, robust performance, wcperf and the time
responses for k_h, k_x, k_mu_complex, k_mu (designed on the original case, analysed on every case; missing
ones are skipped with a message) and k_h re-synthesised per case (``k_h_resynth``: NP, RS, RP and time
responses; ``--resynth-wcperf`` adds its wcperf), on a process pool over (analysis, case, controller) tasks,
progress as a bar on a terminal. It writes (:mod:`experiments.store`)

* ``DIR/<case>/<analysis>.json`` and figures (the per-analysis modules' outputs),
* ``DIR/summary.json`` — its shape is ``docs/summary-schema.md`` (one source:
  :data:`experiments.summary_schema.SUMMARY_SCHEMA`, checked on every write),
* ``DIR/peaks.csv``, ``changes.csv``, ``wcperf.csv``, ``steps.csv`` (:mod:`experiments.study_tables`),
  ``DIR/tables.md``, the report's figures ``DIR/fig_*.png`` and cross-case overlays ``DIR/compare_*.png``,
* ``DIR/sampled_data.json`` and ``sampled_data.md``: the 20 Hz sampled-data loops (:mod:`experiments.sampled_data`:
  α* brackets, damping, margins, implementations; ``--sampled-budget 0`` skips it),
* ``DIR/report.md``, ``DIR/report.tex`` and ``DIR/report.pdf`` when LaTeX is installed
  (:mod:`experiments.pdf`; ``--strict-latex`` fails on LaTeX errors and overfull boxes).

``--report-only`` rebuilds summary, tables, figures and report from the JSON files already in DIR.
"""

from __future__ import annotations

import argparse
import json
import platform
import time
from pathlib import Path

from shuttle.provenance import provenance

from . import figures, pdf
from .common import (MU_ANALYSES, RESYNTH, RESYNTH_ANALYSES, T0, Task, add_common_arguments, available_controllers,
                     by_case, check_arguments, log, parallel_calls, plan, report_errors, run_tasks, settings_from_args, step_followup,
                     task_executor, write_outputs)
from .store import StoreError, check_summary, controllers_in, load, read_summary, summary, write_json
from .findings import findings
from .metrics import REF, compare as compare_metrics
from .progress import TaskBar, setup_logging
from .reproducibility import controller_drift, reproducibility, rounding_sensitivity
from .study_tables import overview_markdown, write_csv

__all__ = ["ALL_ANALYSES", "run", "finish", "main"]

ALL_ANALYSES = ("np", "rs_complex", "rs_real", "rp", "wcperf", "step")


# --------------------------------------------------------------------------------------------------
# figures

from .figures import plot_mu_overlay, plot_time_overlay, plot_wcperf_overlay  # noqa: E402


# --------------------------------------------------------------------------------------------------
# running

def run(args) -> dict:
    settings = settings_from_args(args)
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    controllers = available_controllers(args.controllers)
    log(f"study: cases {', '.join(args.cases)}; controllers {', '.join(controllers) or 'none'}"
        f"{'' if args.no_resynth else ' + ' + RESYNTH}; {settings.points} points "
        f"{settings.wmin:g}..{settings.wmax:g} rad/s, refine={settings.refine}, lower={settings.lower}; "
        f"wcperf {settings.wcperf_points + 1} points, alphas {list(settings.alphas)}; parallel={args.parallel}")
    ra = RESYNTH_ANALYSES + (("wcperf",) if args.resynth_wcperf else ())
    tasks = plan(ALL_ANALYSES, args.cases, controllers, resynth=not args.no_resynth, resynth_analyses=ra)
    if not args.no_resynth and not args.resynth_wcperf:
        tasks += [Task("step", c, RESYNTH) for c in args.cases]
    t = time.perf_counter()
    bar = TaskBar()
    with task_executor(args.dask, args.workers) as ex:
        try:
            results = run_tasks(tasks, settings, parallel=args.parallel, workers=args.workers,
                                followup=step_followup, executor=ex, progress=bar)
        finally:
            bar.close()
    compute_seconds = time.perf_counter() - t
    errors = report_errors(results)
    calls = [(write_outputs, (a, case, by_case(results, a)[case], out, settings))
             for case in args.cases for a in ALL_ANALYSES if by_case(results, a).get(case)]
    parallel_calls(calls, parallel=args.parallel, workers=args.workers)
    log(f"per-case JSON and figures written under {out}/<case>/")
    if args.sampled_budget > 0:
        from .sampled_data import CONTROLLERS as SAMPLED, STUDY_IMPLEMENTATION_CASES, study as sampled_study
        log("20 Hz sampled-data loops: α* brackets, damping, margins, implementations (experiments.sampled_data)")
        sampled_study(out, tuple(args.cases), tuple(n for n in controllers if n in SAMPLED),
                      node_budget=args.sampled_budget, implementation_cases=STUDY_IMPLEMENTATION_CASES,
                      workers=args.workers)
    cpu = sum(r.get("elapsed", 0.0) for r in results.values())
    regen = rounding = None
    if REF in args.cases and "k_h" in controllers:
        if not args.no_resynth:
            regen = controller_drift()
        peaks = {a: results.get((a, REF, "k_h"), {}).get("omega") for a in MU_ANALYSES}
        if all(w is not None for w in peaks.values()):
            rounding = rounding_sensitivity(peaks)
    return {"provenance": provenance(), "regeneration": regen, "rounding": rounding,
            "compute_seconds": compute_seconds, "task_seconds_total": cpu, "tasks": len(results),
            "errors": errors, "parallel": f"dask {args.dask}" if args.dask else args.parallel, "workers": args.workers,
            "controllers_missing": [n for n in args.controllers if n not in controllers],
            "settings": settings.as_dict()}


def finish(out: Path, cases, run_info: dict, *, parallel: str = "jobs", workers: int = 2) -> dict:
    """summary.json, tables, overlays and the report from the JSON files in ``out``."""
    from . import report

    data = load(out, cases)
    names = controllers_in(data)
    cmp = compare_metrics(data, names)
    calls = ([(plot_mu_overlay, (data, a, out)) for a in MU_ANALYSES] + [(plot_wcperf_overlay, (data, out))]
             + [(plot_time_overlay, (data, n, out)) for n in names])
    keys = list(MU_ANALYSES) + ["wcperf"] + [f"time_{n}" for n in names]
    overlays = {k: p.name for k, p in zip(keys, parallel_calls(calls, parallel=parallel, workers=workers)) if p}
    log(f"cross-case figures: {', '.join(overlays.values())}")
    figs = figures.report_figures(data, out)
    F = findings(data, cmp, names)
    settings = run_info.get("settings") or {}
    run_info = dict(run_info)
    run_info.setdefault("python", platform.python_version())
    # the provenance of the run that computed the numbers (a --report-only rebuild keeps it)
    prov = run_info.pop("provenance", None) or provenance()
    drift = reproducibility(data, run_info.pop("regeneration", None), run_info.pop("rounding", None))
    s = summary(data, settings, run_info)
    s["comparison"] = cmp
    s["provenance"], s["reproducibility"] = prov, drift
    bad = check_summary(s)
    if bad:
        log("summary.json shape problems: " + "; ".join(bad))
    sampled_file = out / "sampled_data.json"
    sampled = json.loads(sampled_file.read_text()) if sampled_file.is_file() else None
    doc, tables_md = report.build(data, cmp, figs, run_info, out, F=F, provenance=prov, reproducibility=drift,
                                  sampled=sampled)
    (out / "tables.md").write_text(tables_md)
    csvs = write_csv(F, out)
    log(f"wrote {', '.join(p.name for p in csvs)}")
    md = doc.markdown()
    (out / "report.md").write_text(md)
    (out / "report.tex").write_text(doc.latex())
    run_info["report_seconds" if run_info.get("report_only") else "wall_seconds"] = time.perf_counter() - T0
    s["run"] = run_info
    write_json(out / "summary.json", s)
    log(f"wrote {out / 'summary.json'}, {out / 'tables.md'}, {out / 'report.md'}, {out / 'report.tex'}")
    # the PDF and the report's size (limits: experiments.pdf); the outcome is stored in summary.json's run.pdf
    words = pdf.body_words(md)
    log(f"report body: {words} words (limit {pdf.MAX_BODY_WORDS})")
    build = pdf.build_pdf(out / "report.tex")
    run_info["pdf"] = {**build.summary(), "body_words": words}
    write_json(out / "summary.json", s)
    if build.built:
        log(f"wrote {out / 'report.pdf'} ({build.pages} pages, body "
            f"{build.body_pages if build.body_pages is not None else '?'} pages; limit {pdf.MAX_BODY_PAGES})")
    elif build.status == pdf.STATUS_NO_TEX:
        log("report.pdf not built: no pdflatex or latexmk on PATH (Debian/Ubuntu: sudo apt-get install "
            + " ".join(pdf.DEBIAN_PACKAGES) + ")")
    else:
        log(f"report.pdf NOT built, LaTeX failed: {build.message}")
    for e in build.errors:
        log(f"  LaTeX error: {e}")
    for o in build.overfull:
        log(f"  {o}")
    print("\n" + overview_markdown(F), flush=True)
    return s


def main(argv=None) -> int:
    p = argparse.ArgumentParser(prog="python -m experiments.compare", description=__doc__.split("\n")[0])
    add_common_arguments(p)
    p.add_argument("--resynth-wcperf", action="store_true", help="also run wcperf for k_h_resynth (~30 s per case)")
    p.add_argument("--sampled-budget", type=int, default=50,
                   help="boxes per certificate of the 20 Hz sampled-data analysis (experiments.sampled_data; "
                        "0 skips it)")
    p.add_argument("--report-only", action="store_true",
                   help="do not compute: rebuild summary, tables, figures and report from DIR/<case>/*.json")
    p.add_argument("--strict-latex", action="store_true",
                   help="exit non-zero unless report.pdf builds without LaTeX errors and overfull boxes (CI)")
    args = p.parse_args(argv)
    check_arguments(p, args)
    if args.sampled_budget < 0:
        p.error(f"--sampled-budget must be ≥ 0 (0 skips the 20 Hz analysis), got {args.sampled_budget}")
    setup_logging()
    out = Path(args.out)
    try:
        return _main(args, out)
    except StoreError as exc:  # a missing or malformed study directory: say which, no traceback
        log(f"error: {exc}")
        return 2


def _main(args, out: Path) -> int:
    if args.report_only:
        old = read_summary(out) if (out / "summary.json").is_file() else {}
        run_info = old.get("run", {})
        run_info["report_only"] = True
        if "provenance" in old:
            run_info["provenance"] = old["provenance"]
        old_drift = old.get("reproducibility") or {}
        run_info["regeneration"] = (old_drift.get("regenerated") or {}).get("controller")
        run_info["rounding"] = old_drift.get("rounding")
    else:
        run_info = run(args)
    s = finish(out, args.cases, run_info, parallel=args.parallel, workers=args.workers)
    log(f"study finished in {time.perf_counter() - T0:.1f}s wall")
    built = s["run"].get("pdf") or {}
    if built.get("status") == pdf.STATUS_NO_TEX:
        log(pdf.INSTALL_HINT)
    strict = pdf.strict_problems(built) if args.strict_latex else []
    for problem in strict:
        log(f"--strict-latex: {problem}")
    return 1 if run_info.get("errors") or strict else 0


if __name__ == "__main__":
    raise SystemExit(main())
