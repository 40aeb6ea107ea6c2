"""Robust stability against real aero uncertainty (guide figure 7-39): μ with blk [[-1,0]]*9, plus ω = 0.

``python -m experiments.robust_stability_real --out DIR --points N --cases original,no_delay,...`` writes
``DIR/<case>/rs_real.json`` and ``DIR/<case>/rs_real.png`` for k_h, k_x, k_mu (those stored) and k_h_resynth
(k_h re-synthesised on each case). Computation: :mod:`experiments.mu_analysis`; this module is one
:class:`experiments.mu_analysis.FrequencyAnalysis`.
"""

from __future__ import annotations

from .mu_analysis import FrequencyAnalysis

__all__ = ["ANALYSIS", "KEY", "compute", "write_case"]

KEY = "rs_real"
ANALYSIS = FrequencyAnalysis.of(KEY, __doc__.split("\n")[0])
compute, write_case = ANALYSIS.compute, ANALYSIS.write_case

if __name__ == "__main__":
    raise SystemExit(ANALYSIS.main())
