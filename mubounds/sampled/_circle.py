r"""One μ test on the unit circle for the whole box: the sampled loop as an LFT with a certified remainder.

Over the box ``|δ_k| ≤ h`` (``δ̃ = δ/h``) the one-period matrix of a loop without computation delay is covered by

    ``A_cl(δ) ∈ {A₀ + Σ_k δ̃_k U_k V_k + E Θ R : δ̃_k ∈ [−1, 1], Θ ∈ C^{N×N}, ‖Θ‖ ≤ 1}``,

``A₀ = A_cl(0)``, ``U_k V_k`` the first-order term ``h_k ∂A_cl/∂δ_k`` of :meth:`SampledLoop.model` (exact) cut
at the relative rank ``rank_tol`` (each singular direction one real scalar), and ``E Θ R`` everything else:
the cut tail, and the second-order part of ``A_cl``'s top rows ``E_T(δ) s(δ)`` (``E_T`` the first ``n`` rows of
``e^{Z(δ)T}``, ``s(δ) = S₀ + Σ δ̃_k S_k`` the held command's map, affine through ``C₂(δ)``).

**The remainder on the parameter channel.** With ``X = Z(0)``, ``Y = U_h Δ̃ W`` (``Z(δ) = X + Y``, ``U_h`` the
channel's inputs scaled by ``h``, ``W`` its outputs), ``Λ(s) = [I 0] e^{X(T−s)} U_h``, ``G(σ) = W e^{Xσ} U_h``:

* the exponential's second-order remainder is ``∫₀ᵀ Λ(s) Δ̃ ψ(s) ds``, ``ψ(s) = ∫₀ˢ G(s−u) Δ̃ W e^{(X+Y)u} du``;
  so ``|aᵀ R_E y| ≤ ‖P^{1/2}a‖ · κ · ‖O y‖`` with ``P = ∫₀ᵀ Λ Λᵀ``, ``κ = γ e^{γT} T^{3/2}/√3``,
  ``γ ≥ sup_σ ‖G(σ)‖`` (``‖WU_h‖ + √T λ_max(U_hᵀ Q U_h)^{1/2}``) and ``‖O y‖² = 2 yᵀ(WᵀW + T Q) y ≥
  sup_u ‖W e^{Xu}y‖²``, ``Q = ∫₀ᵀ e^{Xᵀv} XᵀWᵀWX e^{Xv} dv`` (Gronwall on ``q(u) = W e^{(X+Y)u} y``:
  ``‖q(u)‖ ≤ e^{γu} sup ‖W e^{Xu} y‖``);
* the product of the first-order terms, ``E₁(δ) Σ δ̃_k S_k`` with ``|aᵀ E₁(δ) y| ≤ ‖P^{1/2}a‖ ‖Q_w^{1/2}y‖``,
  ``Q_w = ∫₀ᵀ e^{Xᵀs} WᵀW e^{Xs} ds``;
* Cauchy–Schwarz over the terms gives ``|aᵀ N(δ) x| ≤ ‖P^{1/2}a‖ ‖R_N x‖`` with ``R_NᵀR_N = 2 m Σ_k S_kᵀ Q_w S_k
  + 2κ²(1 + m)(S₀ᵀ Oᵀ O S₀ + Σ_k S_kᵀ Oᵀ O S_k)``, and with the tail's ``ε = Σ_k σ_{r_k+1}(h_k ∂A_cl/∂δ_k)``:
  ``E = (P ⊕ 0 + εI)^{1/2}``, ``R = (R_NᵀR_N + εI)^{1/2}`` (a bilinear form bounded by ``‖Eᵀa‖ ‖Rx‖`` is
  ``E Θ R`` with ``‖Θ‖ ≤ 1``).

Every Gramian is a Van Loan exponential, exact up to rounding (about 1e-15 relative), which the relative
inflation ``FP_INFLATION`` covers. ``P`` sees only the parameter channel's input directions and ``O`` only what
that channel sees, so the slow modes near z = 1 that the parameters do not move do not amplify the remainder
(a state-space full block of the same size gives μ ≈ 20: docs/decisions/0018, addendum).

**The test.** ``M(z) = [V; R] (zI − A₀)⁻¹ [U, E]`` with independent real scalars and one full complex block:
:func:`mubounds.axis.mu_peak` on the unit circle. ``A₀`` Schur and ``μ̄ = m`` on the whole circle mean that
every δ with ``|δ_k| ≤ h/m`` (``m ≥ 1``) gives ``det(zI − A_cl(δ)) ≠ 0`` on ``|z| = 1``; the eigenvalues start
inside at δ = 0 and move continuously, so they stay inside. For ``h/m`` the remainder shrinks at least as
``1/m`` (it is ``O(h²)``, the tail ``O(h)``): the same Θ-bound holds with ``‖Θ‖ ≤ 1/m``.
"""

from __future__ import annotations

import logging
import time
from dataclasses import dataclass, field

import control
import numpy as np
import scipy.linalg

from ..axis import mu_peak
from ..errors import MuInputError, UnstableSystemError
from ..frequency import pole_verdicts
from ._loop import SampledLoop

__all__ = ["CircleModel", "CircleCertificate", "circle_model", "certify_circle", "RANK_TOL", "FP_INFLATION",
           "CERTIFY_ROOM"]

log = logging.getLogger(__name__)

#: singular values of ``h_k ∂A_cl/∂δ_k`` below this fraction of the largest go to the remainder block
RANK_TOL = 1e-6
#: relative inflation of every Gramian and of the tail, for the rounding of their exponentials
FP_INFLATION = 1e-8
#: the certified box is ``h / (m·(1 + CERTIFY_ROOM))``: room for the rounding of ``A₀`` and of the covering
CERTIFY_ROOM = 1e-6


def _van_loan(a: np.ndarray, q: np.ndarray, t: float) -> np.ndarray:
    """``∫₀ᵗ e^{aᵀs} q e^{as} ds`` (Van Loan 1978: one exponential of a block-triangular matrix)."""
    n = a.shape[0]
    c = np.zeros((2 * n, 2 * n))
    c[:n, :n], c[:n, n:], c[n:, n:] = -a.T, q, a
    e = scipy.linalg.expm(c * t)
    out = e[n:, n:].T @ e[:n, n:]
    return (out + out.T) / 2


def _sqrt_psd(g: np.ndarray) -> np.ndarray:
    w, v = np.linalg.eigh((g + g.T) / 2)
    return (v * np.sqrt(np.clip(w, 0.0, None))) @ v.T


@dataclass(frozen=True)
class CircleModel:
    """The LFT of the module docstring on ``|δ_k| ≤ bound``: ``a0`` (N×N), ``b = [U, E]``, ``c = [V; R]``,
    ``blk`` (``[-1, 0]`` per kept singular direction, then ``[N, N]``), ``period`` T; ``gamma``, ``kappa`` and
    ``tail`` (ε) the constants of the remainder."""

    bound: float
    a0: np.ndarray = field(repr=False)
    b: np.ndarray = field(repr=False)
    c: np.ndarray = field(repr=False)
    blk: tuple
    period: float
    gamma: float
    kappa: float
    tail: float

    @property
    def system(self) -> control.StateSpace:
        """``M(z) = c (zI − a0)⁻¹ b``, discrete at the period."""
        return control.ss(self.a0, self.b, self.c, np.zeros((self.c.shape[0], self.b.shape[1])), self.period)

    @property
    def n_real(self) -> int:
        return len(self.blk) - 1


def circle_model(loop: SampledLoop, bound: float, *, rank_tol: float = RANK_TOL) -> CircleModel:
    r"""The LFT covering ``A_cl(δ)`` on ``|δ_k| ≤ bound`` (module docstring); loops with no computation delay."""
    if not isinstance(loop, SampledLoop):
        raise MuInputError(f"loop must be a SampledLoop (sampled_loop(...)), got {type(loop).__name__}")
    if loop.delay != 0.0:
        raise MuInputError("circle_model covers loops without computation delay (delay = 0); "
                           f"this loop has {loop.delay:g} s: use the box certificate")
    if not (np.isfinite(bound) and bound > 0):
        raise MuInputError(f"bound must be a finite number > 0, got {bound!r}")
    m, n, T, N = loop.n_params, loop.n, loop.period, loop.order
    h = np.full(m, float(bound))
    ak, bk, ck, dk = loop.controller
    nk, ncon = ak.shape[0], loop.d22.shape[1]
    x, w = loop.z0, loop.zw
    u = loop.zu * np.repeat(h, loop.reps)
    nz = x.shape[0]
    model = loop.model(np.zeros(m), h)
    us, vs, tail = [], [], 0.0
    for k in range(m):
        uk, sk, vk = np.linalg.svd(model.coef[k] * h[k])
        if sk[0] == 0.0:
            continue
        r = int(np.sum(sk > rank_tol * sk[0]))
        tail += float(sk[r]) if r < len(sk) else 0.0
        tail += 1e-13 * float(sk[0])           # the coefficient's own rounding (Fréchet derivative)
        us.append(uk[:, :r] * np.sqrt(sk[:r]))
        vs.append(np.sqrt(sk[:r])[:, None] * vk[:r])
    p = _van_loan(x.T, u @ u.T, T)[:n, :n]                       # ∫ Λ Λᵀ (the x rows of A_cl)
    q = _van_loan(x, x.T @ w.T @ w @ x, T)
    qw = _van_loan(x, w.T @ w, T)
    gamma = float(np.linalg.norm(w @ u, 2) + np.sqrt(T * max(np.linalg.eigvalsh(u.T @ q @ u).max(), 0.0)))
    gamma *= 1 + FP_INFLATION
    kappa = gamma * np.exp(gamma * T) * T ** 1.5 / np.sqrt(3.0)
    go = 2.0 * (w.T @ w + T * q)
    f = np.linalg.inv(np.eye(ncon) - dk @ loop.d22)
    s0 = np.zeros((nz, N))
    s0[:n, :n] = np.eye(n)
    s0[n:, :n], s0[n:, n:n + nk] = f @ dk @ loop.c20, f @ ck
    sk_ = []
    for k in range(m):
        s1 = np.zeros((nz, N))
        s1[n:, :n] = f @ dk @ loop.c2k[k] * h[k]
        if np.any(s1):
            sk_.append(s1)
    mp = len(sk_)
    gram = 2.0 * kappa ** 2 * (1 + mp) * (s0.T @ go @ s0 + sum((s.T @ go @ s for s in sk_), np.zeros((N, N))))
    gram = gram + 2.0 * mp * sum((s.T @ qw @ s for s in sk_), np.zeros((N, N)))
    left = np.zeros((N, N))
    left[:n, :n] = p
    tail *= 1 + FP_INFLATION
    e = _sqrt_psd(left * (1 + FP_INFLATION) + tail * np.eye(N))
    r = _sqrt_psd(gram * (1 + FP_INFLATION) + tail * np.eye(N))
    a0 = loop.matrix(np.zeros(m))
    b = np.hstack(us + [e])
    c = np.vstack(vs + [r])
    blk = tuple([(-1, 0)] * sum(v.shape[0] for v in vs) + [(N, N)])
    return CircleModel(float(bound), a0, b, c, blk, T, gamma, float(kappa), tail)


@dataclass(frozen=True)
class CircleCertificate:
    """Every ``|δ_k| ≤ bound`` gives a Schur-stable loop: ``peak`` is the whole-circle certificate
    ``μ̄ ≤ peak.upper`` of the :class:`CircleModel` built on ``|δ_k| ≤ reference`` (with ``rank_tol``), and
    ``bound = reference / (max(1, peak.upper)·(1 + CERTIFY_ROOM))``; ``bound = 0`` when the covering did not
    complete. ``status`` says which."""

    reference: float
    bound: float
    peak: object = field(repr=False)
    rank_tol: float
    status: str
    elapsed: float = 0.0

    def failure(self, loop: SampledLoop) -> str:
        """Why the certificate is false (``""`` when it verifies): the model rebuilt from ``loop``, the
        peak certificate re-checked against it (its intervals, crossings, coverage), ``A₀`` Schur, and the
        bound derived from the peak as above."""
        if self.bound == 0.0:
            return ""
        if not (self.reference > 0 and self.bound > 0):
            return f"reference {self.reference!r} and bound {self.bound!r} must be positive"
        mdl = circle_model(loop, self.reference, rank_tol=self.rank_tol)
        p, verdict, _ = pole_verdicts(mdl.a0, mdl.period)
        if np.any(verdict >= 0):
            return f"nominal loop: A_cl(0) has an eigenvalue of modulus {np.abs(p).max():.10g} (not Schur)"
        why = self.peak.failure(sys=mdl.system, blk=[list(b) for b in mdl.blk])
        if why:
            return f"peak certificate: {why}"
        if not np.isfinite(self.peak.upper):
            return "the peak certificate is incomplete (upper = inf) but a bound is claimed"
        allowed = self.reference / (max(1.0, self.peak.upper) * (1 + CERTIFY_ROOM))
        if self.bound > allowed * (1 + 1e-15):
            return f"bound {self.bound!r} exceeds reference/max(1, μ̄) = {allowed!r}"
        return ""

    def verify(self, loop: SampledLoop) -> bool:
        return not self.failure(loop)


def certify_circle(loop: SampledLoop, reference: float, *, rank_tol: float = RANK_TOL, eps: float = 0.05,
                   time_limit: float | None = None, upper_options: dict | None = None) -> CircleCertificate:
    r"""Certify ``ρ(A_cl(δ)) < 1`` for every ``|δ_k| ≤ reference / max(1, μ̄)`` by one whole-circle μ bound of
    the :class:`CircleModel` on ``|δ_k| ≤ reference`` (module docstring). ``eps``: mu_peak's carving margin
    (the bound is within a few eps of the pointwise peak; coarser is faster); ``upper_options``: for the point
    LMIs (default ``rtol = 1e-2``); ``time_limit``: seconds for the covering (an incomplete covering certifies
    nothing: ``bound = 0``)."""
    t0 = time.perf_counter()
    mdl = circle_model(loop, reference, rank_tol=rank_tol)
    opts = {"rtol": 1e-2, **(upper_options or {})}
    try:
        peak = mu_peak(mdl.system, [list(b) for b in mdl.blk], eps=eps, lower=False, time_limit=time_limit,
                       upper_options=opts)
    except UnstableSystemError as exc:              # A_cl(0) within the stability margin of the circle
        log.info("circle certificate: %s", exc)
        return CircleCertificate(float(reference), 0.0, None, float(rank_tol), f"not certified: {exc}",
                                 time.perf_counter() - t0)
    if peak.complete and np.isfinite(peak.upper):
        bound = float(reference) / (max(1.0, peak.upper) * (1 + CERTIFY_ROOM))
        status = f"μ̄ = {peak.upper:.4g} on the whole circle ({len(peak.intervals)} intervals)"
    else:
        bound, status = 0.0, f"not certified: {peak.status}"
    log.info("circle certificate on |δ| ≤ %.4g: %s → every |δ| ≤ %.4g stable (%.1f s)", reference, status, bound,
             time.perf_counter() - t0)
    return CircleCertificate(float(reference), bound, peak, float(rank_tol), status, time.perf_counter() - t0)
