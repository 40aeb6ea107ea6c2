r"""Robust stability over the whole α-box and the whole frequency axis: what makes a finite wc(α) bound honest.

A bound on the gain at grid frequencies says nothing about a member of the family that is unstable: then
``‖F_u‖_∞ = ∞``. With the nominal loop stable and ``Δ = diag(δ)``, ``|δ_i| ≤ α``, the perturbed loop

.. math:: A_\Delta = A + B_1\Delta(I - D_{11}\Delta)^{-1}C_1, \qquad
          \det(sI - A_\Delta) = \det(sI - A)\,\frac{\det(I - M_{11}(s)\Delta)}{\det(I - D_{11}\Delta)},

is stable for every such δ iff (continuity in ``tΔ``, ``t ∈ [0, 1]``: no pole crosses the imaginary axis,
none comes from infinity) ``det(I − M_{11}(jω)Δ) ≠ 0`` for all ω ∈ [0, ∞], i.e.

.. math:: \alpha\,\sup_{\omega \in [0, \infty]} \mu_\Delta(M_{11}(j\omega)) < 1

with the real structure ``n × [-1, 0]``. :func:`robust_stability` certifies ``μ̄ ≥ sup_ω μ`` on the whole
axis (ω = 0 and ω = ∞ included; the unit circle in discrete time) by :func:`mubounds.axis.mu_peak` on the
subsystem ``M_{11}`` (same ``A``: its poles are the loop's). Every ``α < 1/μ̄`` is then robustly stable
(:meth:`RobustStability.certifies`); above it nothing is claimed. The certificate's lower bound comes with
a real Δ making ``I − M_{11}(jω)Δ`` singular: a pole of the loop closed by it sits on the axis, so it (and
slightly larger multiples) are the first candidates for a destabilising δ (:meth:`RobustStability.seeds`).
"""

from __future__ import annotations

import logging
from dataclasses import dataclass, field

import control
import numpy as np

from ..axis import PeakCertificate, mu_peak
from ..frequency import response_of, system_data

__all__ = ["RobustStability", "robust_stability"]

log = logging.getLogger(__name__)

# multiples t·δ_w of the certificate's singular δ tried as destabilising candidates (t = 1 puts a pole on
# the axis; which side a larger δ moves it to depends on the crossing direction)
_SEED_FACTORS = (1.0, 1.0 + 1e-9, 1.0 + 1e-6, 1.0 + 1e-3, 1.01, 1.05)
_RESPONSE_RTOL = 1e-9      # verify(): the stored M11 system reproduces the stored response to this


@dataclass(frozen=True)
class RobustStability:
    r"""``certificate``: the whole-axis bound ``μ̄ = certificate.upper ≥ μ_Δ(M_{11}(jω))`` for every ω (real
    structure of ``n`` scalars), proving robust stability for every ``α < margin = 1/μ̄`` (``margin = 0``
    when the covering is incomplete: nothing is proved). ``system``: the ``M_{11}`` subsystem it was built
    on (python-control), so that :meth:`verify` can re-check it."""

    certificate: PeakCertificate = field(repr=False)
    system: object = field(repr=False)
    n: int
    margin: float

    @property
    def structure(self) -> list:
        return [[-1, 0]] * self.n

    def certifies(self, alpha: float) -> bool:
        """Is every loop with ``|δ_i| ≤ alpha`` proved stable (``alpha·μ̄ < 1``)?"""
        return bool(alpha == 0 or alpha * self.certificate.upper < 1.0)

    def reason(self, alpha: float) -> str:
        """Why ``alpha`` is not certified (``""`` when it is)."""
        if self.certifies(alpha):
            return ""
        cert = self.certificate
        if not cert.complete:
            return f"robust stability not certified: the whole-axis μ covering of M11 is incomplete ({cert.status})"
        return (f"robust stability not certified: α·μ̄ = {alpha * cert.upper:.6g} ≥ 1 (whole-axis bound "
                f"μ̄ = {cert.upper:.6g} of M11, certified margin α < {self.margin:.6g})")

    def seeds(self, alpha: float) -> list[np.ndarray]:
        """Real δ's in ``[−α, α]^n`` next to the certificate's singular one (``I − M_{11}(jω)Δ`` singular):
        the multiples ``t·δ_w``, ``t ≥ 1``, that fit in the box."""
        cert = self.certificate
        if not cert.lower > 0:
            return []
        dw = np.real(np.diag(np.asarray(cert.delta)))[: self.n]
        size = float(np.max(np.abs(dw)))
        return [t * dw for t in _SEED_FACTORS if t * size <= alpha]

    def failure(self, response: np.ndarray, omega: np.ndarray, dt: float) -> str:
        """Why the certificate does not prove what it claims for the loop whose response is ``response``
        (``""`` when it does): it re-verifies (:meth:`PeakCertificate.verify` against the stored ``M_{11}``
        system and the real structure), that system reproduces ``response[:, :n, :n]`` on ``omega``, and
        ``margin`` is ``1/μ̄`` (0 for an incomplete covering)."""
        cert, n = self.certificate, self.n
        if not cert.verify(sys=self.system, blk=self.structure):
            return f"the whole-axis certificate does not verify: {cert.failure(sys=self.system, blk=self.structure)}"
        A, B, C, D, T = system_data(self.system)
        if T != dt:
            return "the certificate's system has another sampling period"
        fin = np.isfinite(omega)
        R = response_of(A, B, C, D, np.asarray(omega, float)[fin], T)
        ref = np.asarray(response)[fin, :n, :n]
        if R.shape != ref.shape or not np.all(
                np.abs(R - ref) <= _RESPONSE_RTOL * np.maximum(np.abs(ref).max(axis=(1, 2), keepdims=True), 1e-300)):
            return "the certificate's system is not the M11 of this loop"
        want = 1.0 / cert.upper if cert.complete and cert.upper > 0 else (np.inf if cert.complete else 0.0)
        if not self.margin <= want:
            return f"margin {self.margin!r} is not 1/μ̄ = {want!r}"
        return ""


def robust_stability(sys, n: int) -> RobustStability:
    """The whole-axis certificate of the ``M_{11}`` subsystem (first ``n`` inputs and outputs) of the stable
    loop ``sys`` (module docstring); the caller has checked the loop's nominal stability."""
    A, B, C, D, T = system_data(sys)
    m11 = control.ss(A, B[:, :n], C[:n], D[:n, :n], T) if T else control.ss(A, B[:, :n], C[:n], D[:n, :n])
    cert = mu_peak(m11, [[-1, 0]] * n, check_stability=False)
    margin = (1.0 / cert.upper if cert.upper > 0 else np.inf) if cert.complete else 0.0
    log.info("wcperf: robust stability certified for α < %.6g (whole-axis μ̄ = %.6g of M11, %d intervals)",
             margin, cert.upper, len(cert.intervals))
    return RobustStability(cert, m11, int(n), float(margin))
