"""Nominal performance (guide figure 7-36): peak σ̄ of the 9×6 performance channel per controller and case.

``python -m experiments.nominal_performance --out DIR --points N --cases original,no_delay,...`` writes
``DIR/<case>/np.json`` and ``DIR/<case>/np.png`` for k_h, k_x, k_mu (those stored) and k_h_resynth
(k_h re-synthesised on each case). Computation: :mod:`experiments.mu_analysis`.
"""

from __future__ import annotations

from . import mu_analysis
from .common import analysis_main

KEY = "np"


def compute(case, controller, settings):
    return mu_analysis.compute_np(case, controller, settings)


def write_case(case, results, out, settings):
    return mu_analysis.write_case(KEY, case, results, out, settings)


if __name__ == "__main__":
    raise SystemExit(analysis_main(KEY, description=__doc__.split("\n")[0]))
