r"""Frequency responses of python-control systems as numpy stacks, and the stability check μ needs.

μ of a closed loop ``M(jω)`` says something about robust stability only when the nominal loop is stable:
``det(I − M(s)Δ)`` can then leave the open left half-plane only by crossing the imaginary axis, where the
μ test looks. :func:`check_stable` refuses anything else.
"""

from __future__ import annotations

import numpy as np

from .errors import MuInputError, MuTypeError, UnstableSystemError
from .validation import check_frequencies

__all__ = ["state_space_data", "frequency_response", "response_of", "poles", "check_stable"]


def state_space_data(sys) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """``(A, B, C, D)`` of a python-control StateSpace or TransferFunction (continuous time)."""
    try:
        import control
    except ImportError as exc:  # pragma: no cover - control is a dependency
        raise MuTypeError("python-control is needed for system objects") from exc
    if isinstance(sys, control.TransferFunction):
        sys = control.ss(sys)
    if not isinstance(sys, control.StateSpace):
        raise MuTypeError(f"expected a python-control StateSpace or TransferFunction, got {type(sys).__name__}")
    if sys.dt not in (0, None):
        raise MuInputError(f"only continuous-time systems are supported here (dt = {sys.dt})")
    A, B, C, D = (np.asarray(x, dtype=float) for x in (sys.A, sys.B, sys.C, sys.D))
    for name, X in zip("ABCD", (A, B, C, D)):
        if not np.all(np.isfinite(X)):
            raise MuInputError(f"the system's {name} matrix has NaN or Inf entries")
    return A, B, C, D


def frequency_response(sys, omega) -> np.ndarray:
    r"""``G(jω) = C (jωI − A)^{-1} B + D`` at every ω of ``omega`` (rad/s) for the python-control system
    ``sys``: an (nw, p, m) complex array.

    Solved directly on the given realisation (batched over ω): an orthogonal reduction first would mix
    the sparse, badly scaled state-space data of an interconnection and lose the small entries.
    """
    return response_of(*state_space_data(sys), check_frequencies(omega))


def response_of(A: np.ndarray, B: np.ndarray, C: np.ndarray, D: np.ndarray, w: np.ndarray) -> np.ndarray:
    """``C (jωI − A)⁻¹ B + D`` (nw, p, m) from state-space arrays at finite frequencies ``w`` (ω = inf: ``D``)."""
    w = np.asarray(w, float)
    out = np.empty((w.size, C.shape[0], B.shape[1]), complex)
    fin = np.isfinite(w)
    out[~fin] = D
    n = A.shape[0]
    if n == 0 or not np.any(fin):
        out[fin] = D
        return out
    lhs = 1j * w[fin][:, None, None] * np.eye(n)[None] - A[None]
    try:
        X = np.linalg.solve(lhs, np.broadcast_to(B.astype(complex), (int(fin.sum()), n, B.shape[1])))
    except np.linalg.LinAlgError:
        raise MuInputError("the system has a pole on the imaginary axis at one of the frequencies") from None
    out[fin] = C[None] @ X + D[None]
    return out


def poles(sys) -> np.ndarray:
    A, *_ = state_space_data(sys)
    return np.linalg.eigvals(A) if A.size else np.zeros(0, complex)


def check_stable(sys, name: str = "system", margin: float = 1e-9) -> np.ndarray:
    """Raise :class:`UnstableSystemError` unless every pole of ``sys`` has ``Re p < −margin·max(1, |p|)``
    (``name`` names the system in the message); return the poles."""
    p = poles(sys)
    if p.size:
        bad = p.real >= -margin * np.maximum(1.0, np.abs(p))
        if np.any(bad):
            worst = p[bad][np.argmax(p[bad].real)]
            where = "on the imaginary axis" if abs(worst.real) <= margin * max(1.0, abs(worst)) else "unstable"
            raise UnstableSystemError(
                f"the nominal {name} is {where} (pole at {worst:.4g}); μ is meaningless for robust stability "
                f"unless the nominal loop is stable")
    return p
