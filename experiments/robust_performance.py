"""Robust performance (guide figure 7-40): mixed μ with blk [[-1,0]]*9 + [[6,9]] on the 18×15 closed loop.

``python -m experiments.robust_performance --out DIR --points N --cases original,no_delay,...`` writes
``DIR/<case>/rp.json`` and ``DIR/<case>/rp.png`` for k_h, k_x, k_mu (those stored) and k_h_resynth
(k_h re-synthesised on each case). Computation: :mod:`experiments.mu_analysis`; this module is one
:class:`experiments.mu_analysis.FrequencyAnalysis`.
"""

from __future__ import annotations

from .mu_analysis import FrequencyAnalysis

__all__ = ["ANALYSIS", "KEY", "compute", "write_case"]

KEY = "rp"
ANALYSIS = FrequencyAnalysis.of(KEY, __doc__.split("\n")[0])
compute, write_case = ANALYSIS.compute, ANALYSIS.write_case

if __name__ == "__main__":
    raise SystemExit(ANALYSIS.main())
