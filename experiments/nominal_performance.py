"""Nominal performance (guide figure 7-36): peak σ̄ of the 9×6 performance channel per controller and case.

``python -m experiments.nominal_performance --out DIR --points N --cases original,no_delay,...`` writes
``DIR/<case>/np.json`` and ``DIR/<case>/np.png`` for k_h, k_x, k_mu (those stored) and k_h_resynth
(k_h re-synthesised on each case). Computation: :mod:`experiments.mu_analysis`; this module is one
:class:`experiments.mu_analysis.FrequencyAnalysis`.
"""

from __future__ import annotations

from .mu_analysis import FrequencyAnalysis

__all__ = ["ANALYSIS", "KEY", "compute", "write_case"]

KEY = "np"
ANALYSIS = FrequencyAnalysis.of(KEY, __doc__.split("\n")[0])
compute, write_case = ANALYSIS.compute, ANALYSIS.write_case

if __name__ == "__main__":
    raise SystemExit(ANALYSIS.main())
