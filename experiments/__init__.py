"""The Space Shuttle robustness study (issue 5): one runnable module per analysis and the cross-case study.

``python -m experiments.<module> --out DIR --points N --cases ...``:

* ``nominal_performance`` (guide fig. 7-36), ``robust_stability_complex`` (7-38), ``robust_stability_real``
  (7-39, plus ω = 0), ``robust_performance`` (7-40), ``performance_degradation`` (wcperf, 7-41),
  ``time_response`` (7-45/46) — each writes ``DIR/<case>/<analysis>.json`` and its figure(s);
* ``compare`` — everything for all cases, ``DIR/summary.json``, tables, overlays, ``report.md``/``report.tex``.

Shared code: :mod:`.common` (settings/CLI, controllers, cached closed loops, tasks and the process pool, JSON),
:mod:`.mu_analysis`, :mod:`.metrics` (cross-case comparisons), :mod:`.report` and :mod:`.document` (the
report), :mod:`.plots`.
"""
