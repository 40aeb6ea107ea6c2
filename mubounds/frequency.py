r"""Frequency responses of python-control systems as numpy stacks, the stability check μ needs, and the
bilinear map that brings a discrete-time system onto the continuous-time machinery.

μ of a closed loop ``M(jω)`` says something about robust stability only when the nominal loop is stable:
``det(I − M(s)Δ)`` can then leave the open left half-plane only by crossing the imaginary axis, where the
μ test looks. :func:`check_stable` refuses anything else; its test (:func:`pole_verdicts`) is relative to each
pole's modulus and to the rounding of the eigenvalues, so the verdict does not depend on the time unit.

*Discrete time* (``sys.dt = T > 0``, a numeric period): the boundary is the unit circle, ``M(e^{jωT})``
for ``ω ∈ [0, π/T]`` (rad/s, physical frequency; π/T the Nyquist frequency), and stability is
``ρ(A) < 1``. The bilinear (Cayley) map ``z = (1 + s)/(1 − s)`` takes ``s = jν`` onto ``z = e^{jθ}`` with
``ν = tan(θ/2)``, ``θ = ωT`` (:func:`omega_to_nu`, :func:`nu_to_omega`; θ = π ↔ ν = ∞). With
``F = (A + I)⁻¹``,

.. math::  A_c = F(A − I), \quad B_c = \sqrt2\,F B, \quad C_c = \sqrt2\,C F, \quad D_c = D − C F B

satisfies ``M_c(jν) = M_d(e^{jθ})`` exactly: ``zI − A = ((1 + s)I − (1 − s)A)/(1 − s) =
(sI − A_c)(A + I)/(1 − s)``, so ``(zI − A)⁻¹ = (1 − s)F(sI − A_c)⁻¹`` and, with ``(1 − s)(sI − A_c)⁻¹ =
−I + (I − A_c)(sI − A_c)⁻¹`` and ``I − A_c = 2F``, ``C(zI − A)⁻¹B = −CFB + 2CF(sI − A_c)⁻¹FB``. The eigenvalues
map as ``λ_c = (λ − 1)/(λ + 1)``, so ``A`` is Schur stable iff ``A_c`` is Hurwitz, and the map commutes with
closing any static loop (the closed loop's map is the mapped system's closed loop). :func:`bilinear_data` /
:func:`bilinear_to_continuous` apply it; everything certified on ``ν ∈ [0, ∞]`` of ``M_c`` holds on
``ω ∈ [0, π/T]`` of ``M_d``.
"""

from __future__ import annotations

import numpy as np
import scipy.linalg as sla

from .errors import MuInputError, MuTypeError, UnstableSystemError
from .validation import check_frequencies

__all__ = ["system_data", "sampling_period", "state_space_data", "frequency_response", "response_of", "poles",
           "check_stable", "pole_rounding", "pole_verdicts", "boundary_poles", "bilinear_data",
           "bilinear_to_continuous", "omega_to_nu", "nu_to_omega"]

# cond(A + I) above which the bilinear map is refused: the mapped data would carry no correct digits.
BILINEAR_COND_MAX = 1e12
# Damping ratio ζ = −Re p/|p| at or below which a pole counts as on the imaginary axis (and, discrete, the distance
# 1 − |z|): near a pole of damping ζ the response carries rounding ~eps/ζ, at 1e-9 already ~2e-7, the size of
# the certificates' pointwise re-check tolerance (1e-7), so a bound there would rest on no correct digits.
STABILITY_MARGIN = 1e-9
# Backward error of the eigensolver in ulps of ‖A_bal‖₁ per state (p(n) = 10n): within it of the boundary a
# pole cannot be told from one on it.
POLE_ROUNDING = 10.0


def _as_statespace(sys):
    try:
        import control
    except ImportError as exc:  # pragma: no cover - control is a dependency
        raise MuTypeError("python-control is needed for system objects") from exc
    if isinstance(sys, control.TransferFunction):
        sys = control.ss(sys)
    if not isinstance(sys, control.StateSpace):
        raise MuTypeError(f"expected a python-control StateSpace or TransferFunction, got {type(sys).__name__}")
    return sys


def _period(dt) -> float:
    """The sampling period of a python-control ``dt``: 0.0 for continuous time (0 or None), else T > 0."""
    if dt is None or (not isinstance(dt, (bool, np.bool_)) and dt == 0):
        return 0.0
    if isinstance(dt, (bool, np.bool_)):
        raise MuInputError("a discrete-time system with dt=True (unspecified period) is not supported: μ over "
                           "frequency needs a numeric sampling period (give dt = T in seconds)")
    T = float(dt)
    if not np.isfinite(T) or T <= 0:
        raise MuInputError(f"the system's sampling period dt must be a positive finite number, got {dt!r}")
    return T


def sampling_period(sys) -> float:
    """The sampling period ``T`` (s) of a discrete-time python-control system (StateSpace, TransferFunction,
    FRD), ``0.0`` for continuous time; refuses ``dt=True`` (no numeric period)."""
    if not hasattr(sys, "dt"):
        raise MuTypeError(f"expected a python-control system, got {type(sys).__name__}")
    return _period(sys.dt)


def system_data(sys) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, float]:
    """``(A, B, C, D, T)`` of a python-control StateSpace or TransferFunction, ``T = 0.0`` in continuous time
    (:func:`sampling_period`)."""
    sys = _as_statespace(sys)
    T = _period(sys.dt)
    A, B, C, D = (np.asarray(x, dtype=float) for x in (sys.A, sys.B, sys.C, sys.D))
    for name, X in zip("ABCD", (A, B, C, D)):
        if not np.all(np.isfinite(X)):
            raise MuInputError(f"the system's {name} matrix has NaN or Inf entries")
    return A, B, C, D, T


def state_space_data(sys) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """``(A, B, C, D)`` of a continuous-time python-control StateSpace or TransferFunction (a discrete system
    is refused: map it with :func:`bilinear_to_continuous`, or use :func:`system_data`)."""
    A, B, C, D, T = system_data(sys)
    if T:
        raise MuInputError(f"only continuous-time systems are supported here (dt = {T}); a discrete-time system "
                           f"goes through bilinear_to_continuous")
    return A, B, C, D


def omega_to_nu(omega, dt: float) -> np.ndarray:
    r"""``ν = tan(ωT/2)``: the frequency of the bilinear-mapped continuous system matching physical ω (rad/s)
    of the discrete system of period ``dt``; ``ω = π/T`` (to rounding) gives ``ν = ∞``."""
    th = 0.5 * np.asarray(omega, float) * float(dt)
    with np.errstate(over="ignore"):
        # tan(π/2) in floating point is 1.6e16, not ∞: the Nyquist point (to a few ulps) is ν = ∞ itself
        return np.where(th >= 0.5 * np.pi * (1 - 8 * np.finfo(float).eps), np.inf, np.tan(th))


def nu_to_omega(nu, dt: float) -> np.ndarray:
    r"""``ω = 2·arctan(ν)/T`` (rad/s): the inverse of :func:`omega_to_nu` (``ν = ∞`` gives ``π/T`` exactly)."""
    return 2.0 * np.arctan(np.asarray(nu, float)) / float(dt)


def bilinear_data(A: np.ndarray, B: np.ndarray, C: np.ndarray, D: np.ndarray):
    r"""``(A_c, B_c, C_c, D_c)`` of the bilinear map (module docstring) of discrete-time arrays: ``M_c(jν) =
    M_d(e^{jθ})``, ``ν = tan(θ/2)``. Refuses ``A`` with an eigenvalue at (or, ``cond(A + I) > 10¹²``, too
    near) −1, where the map has no correct digits."""
    n = A.shape[0]
    if n == 0:
        return A, B, C, D
    Ap = A + np.eye(n)
    cond = np.linalg.cond(Ap)
    if not np.isfinite(cond) or cond > BILINEAR_COND_MAX:
        raise MuInputError(f"the discrete system has an eigenvalue at or too near z = −1 (cond(A + I) = "
                           f"{cond:.3g} > {BILINEAR_COND_MAX:.0e}): it is not stable, or the bilinear map "
                           f"would return a wrong bound")
    FB, FAm = np.linalg.solve(Ap, B), np.linalg.solve(Ap, A - np.eye(n))
    CF = np.linalg.solve(Ap.T, C.T).T
    r2 = np.sqrt(2.0)
    return FAm, r2 * FB, r2 * CF, D - C @ FB


def bilinear_to_continuous(sys):
    r"""The continuous-time python-control system ``M_c`` with ``M_c(jν) = M_d(e^{jωT})``, ``ν = tan(ωT/2)``
    (:func:`omega_to_nu`), of the discrete-time system ``sys`` (``dt = T > 0``); see :func:`bilinear_data`."""
    import control

    A, B, C, D, T = system_data(sys)
    if not T:
        raise MuInputError("bilinear_to_continuous needs a discrete-time system (dt = T > 0)")
    return control.ss(*bilinear_data(A, B, C, D))


def frequency_response(sys, omega) -> np.ndarray:
    r"""``G(jω) = C (jωI − A)^{-1} B + D`` at every ω of ``omega`` (rad/s) for the python-control system
    ``sys``: an (nw, p, m) complex array; for a discrete system of period T, ``G(e^{jωT})`` with
    ``0 ≤ ω ≤ π/T`` (larger ω refused).

    Solved directly on the given realisation (batched over ω): an orthogonal reduction first would mix
    the sparse, badly scaled state-space data of an interconnection and lose the small entries.
    """
    A, B, C, D, T = system_data(sys)
    return response_of(A, B, C, D, check_frequencies(omega, dt=T), T)


def response_of(A: np.ndarray, B: np.ndarray, C: np.ndarray, D: np.ndarray, w: np.ndarray,
                dt: float = 0.0) -> np.ndarray:
    """``C (λI − A)⁻¹ B + D`` (nw, p, m) from state-space arrays at frequencies ``w``: ``λ = jω`` (ω = inf:
    ``D``), or ``λ = e^{jωT}`` for a sampling period ``dt = T > 0``."""
    w = np.asarray(w, float)
    out = np.empty((w.size, C.shape[0], B.shape[1]), complex)
    fin = np.isfinite(w)
    out[~fin] = D
    n = A.shape[0]
    if n == 0 or not np.any(fin):
        out[fin] = D
        return out
    lam = np.exp(1j * w[fin] * dt) if dt else 1j * w[fin]
    lhs = lam[:, None, None] * np.eye(n)[None] - A[None]
    try:
        X = np.linalg.solve(lhs, np.broadcast_to(B.astype(complex), (int(fin.sum()), n, B.shape[1])))
    except np.linalg.LinAlgError:
        where = "unit circle" if dt else "imaginary axis"
        raise MuInputError(f"the system has a pole on the {where} at one of the frequencies") from None
    out[fin] = C[None] @ X + D[None]
    return out


def poles(sys) -> np.ndarray:
    A = system_data(sys)[0]
    return np.linalg.eigvals(A) if A.size else np.zeros(0, complex)


def pole_rounding(A: np.ndarray) -> float:
    r"""``POLE_ROUNDING · n · eps · ‖A_bal‖₁``: the eigensolver's absolute error on a well-conditioned pole
    (``A_bal`` the balanced ``A`` that LAPACK's ``geev`` works on). Like the poles it scales with ``A``, so a
    test built from it is unchanged by a time scaling ``s → s/c`` (``A → cA``)."""
    n = A.shape[0]
    if not n:
        return 0.0
    bal = sla.matrix_balance(A, permute=False, separate=False)[0]
    return POLE_ROUNDING * n * np.finfo(float).eps * float(np.linalg.norm(bal, 1))


def pole_verdicts(A: np.ndarray, dt: float = 0.0, margin: float = STABILITY_MARGIN):
    r"""``(p, verdict, tol)`` for the eigenvalues ``p`` of ``A``: ``verdict`` −1 stable, 0 on the stability
    boundary to within ``tol``, +1 unstable, with ``r`` = :func:`pole_rounding` (``A``):

    * continuous time, ``tol = margin·|p| + r``: stable iff ``Re p < −tol`` — a damping ratio
      ``ζ = −Re p/|p| > margin`` (scale-free: relative to the pole's own modulus) beyond the pole's rounding
      ``r`` (a pole within ``r`` of the axis, ``p ≈ 0`` in particular, cannot be told from one on it); both
      terms scale with ``A``, so ``s → s/c`` leaves every verdict unchanged;
    * discrete time, ``tol = margin + r``: stable iff ``|p| < 1 − tol``. ``z`` is dimensionless and the
      boundary ``|z| = 1`` has unit scale, so the test does not depend on the period ``T`` (a time scaling of a
      discrete system only changes T) nor on where on the circle the pole sits.
    """
    p = np.linalg.eigvals(A) if A.size else np.zeros(0, complex)
    r = pole_rounding(A) if A.size else 0.0
    if dt:
        tol = np.full(p.shape, margin + r)
        dist = 1.0 - np.abs(p)  # > 0 inside the unit circle
    else:
        tol = margin * np.abs(p) + r
        dist = -p.real  # > 0 in the open left half-plane
    verdict = np.where(dist > tol, -1, np.where(dist < -tol, 1, 0))
    return p, verdict, tol


def boundary_poles(A: np.ndarray, dt: float, omega_range, margin: float = STABILITY_MARGIN) -> np.ndarray:
    r"""The poles of ``A`` on the stability boundary (:func:`pole_verdicts`, verdict 0) at a frequency of
    ``omega_range`` to within their tolerance ``tol``: ``dist(p, j[ω_lo, ω_hi]) ≤ tol`` in continuous time,
    ``|ω_p − [ω_lo, ω_hi]| ≤ tol/T`` with ``ω_p = |arg p|/T`` in discrete time. ``M(jω)`` (``M(e^{jωT})``)
    is unbounded at such a pole, so no finite bound holds on the range."""
    p, verdict, tol = pole_verdicts(A, dt, margin)
    lo, hi = (float(x) for x in omega_range)
    w = np.abs(np.angle(p)) / dt if dt else np.abs(p.imag)
    gap = np.maximum(0.0, np.maximum(lo - w, w - hi))  # distance of the pole's frequency from the range
    hit = (verdict == 0) & (gap <= (tol / dt if dt else tol))
    return p[hit]


def check_stable(sys, name: str = "system", margin: float = STABILITY_MARGIN) -> np.ndarray:
    """Raise :class:`UnstableSystemError` unless every pole of ``sys`` is stable by :func:`pole_verdicts`
    (continuous time: ``Re p < −(margin·|p| + r)``, a damping ratio above ``margin`` beyond the rounding
    ``r`` of the poles, unchanged by time scaling; discrete time: ``|p| < 1 − margin − r``); ``name`` names the
    system in the message, which names the worst pole; return the poles."""
    A, _, _, _, T = system_data(sys)
    p, verdict, _ = pole_verdicts(A, T, margin)
    bad = verdict >= 0
    if not np.any(bad):
        return p
    if T:
        k = np.flatnonzero(bad)[np.argmax(np.abs(p[bad]))]
        where = "on the unit circle" if verdict[k] == 0 else "outside the unit circle"
        raise UnstableSystemError(
            f"the nominal discrete-time {name} is not stable (pole {p[k]:.4g} {where}, |p| = "
            f"{abs(p[k]):.10g}); μ is meaningless for robust stability unless the nominal loop is stable")
    zeta = 0.0 - p.real / np.maximum(np.abs(p), np.finfo(float).tiny)  # p = 0 gets ζ = 0 (not −0)
    k = np.flatnonzero(bad)[np.argmin(zeta[bad])]
    where = "on the imaginary axis" if verdict[k] == 0 else "unstable"
    raise UnstableSystemError(
        f"the nominal {name} is {where} (pole at {p[k]:.4g}, damping ratio {zeta[k]:.3g}); μ is meaningless for "
        f"robust stability unless the nominal loop is stable")
