"""Robust stability against complex aero uncertainty (guide figure 7-38): μ with blk [[1,1]]*9.

``python -m experiments.robust_stability_complex --out DIR --points N --cases original,no_delay,...`` writes
``DIR/<case>/rs_complex.json`` and ``DIR/<case>/rs_complex.png`` for k_h, k_x, k_mu (those stored) and k_h_resynth
(k_h re-synthesised on each case). Computation: :mod:`experiments.mu_analysis`.
"""

from __future__ import annotations

from . import mu_analysis
from .common import analysis_main

KEY = "rs_complex"


def compute(case, controller, settings):
    return mu_analysis.compute_mu(KEY, case, controller, settings)


def write_case(case, results, out, settings):
    return mu_analysis.write_case(KEY, case, results, out, settings)


if __name__ == "__main__":
    raise SystemExit(analysis_main(KEY, description=__doc__.split("\n")[0]))
