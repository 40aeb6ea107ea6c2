r"""Branch and bound on the real parameters of μ: :func:`mu_bnb` (one matrix) and :func:`bnb_at_peak`
(a sweep's peak). See :mod:`._search` for the algorithm, :mod:`._box` for the shifted problem of a leaf and
:mod:`._result` for the certificate."""

from ._box import Box, shifted, to_delta
from ._result import BnbCheck, BnbResult, Leaf, Status
from ._peak import PeakBnb, bnb_at_peak
from ._search import mu_bnb

__all__ = ["mu_bnb", "bnb_at_peak", "PeakBnb", "BnbResult", "BnbCheck", "Leaf", "Status", "Box", "shifted", "to_delta"]
