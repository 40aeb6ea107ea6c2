"""The Space Shuttle robustness study (issue 5): one runnable module per analysis and the cross-case study.

``python -m experiments.<module> --out DIR --points N --cases ...``:

* ``nominal_performance`` (guide fig. 7-36), ``robust_stability_complex`` (7-38), ``robust_stability_real``
  (7-39, plus ω = 0), ``robust_performance`` (7-40), ``performance_degradation`` (wcperf, 7-41),
  ``time_response`` (7-45/46) — each writes ``DIR/<case>/<analysis>.json`` and its figure(s);
* ``compare`` — everything for all cases, ``DIR/summary.json``, tables, overlays, ``report.md``/``report.tex``.

Shared code: :mod:`.common` (settings/CLI, controllers, cached closed loops, tasks and the process pool, the
JSON encoding of numbers and the registry of analyses), :mod:`.mu_analysis` (the four frequency-domain tests,
one :class:`~.mu_analysis.FrequencyAnalysis` each), :mod:`.store` (every file the study reads and writes:
per-case results, summary.json), :mod:`.records` (typed results with JSON round-trips),
:mod:`.summary_schema` (the shape of summary.json, ``docs/summary-schema.md``), :mod:`.metrics` (cross-case
comparisons), :mod:`.findings` (the comparisons the report states), :mod:`.report` and :mod:`.document` (the
report), :mod:`.plots`.
"""
