r"""Where constant D,G scalings stop certifying a level: the frequencies at which ``Φ(jω)`` becomes singular.

For ``M(s) = C(sI − A)⁻¹B + D`` and scalings ``(P_z, P_w, G)`` at a level ``β``,

.. math::  Φ(jω) = M^H P_z M + j(M^H G − G^H M) − β^2 P_w = \begin{bmatrix} M \\ I \end{bmatrix}^H Q
           \begin{bmatrix} M \\ I \end{bmatrix}, \qquad Q = \begin{bmatrix} P_z & jG \\ −jG^H & −β^2 P_w
           \end{bmatrix},

and ``Φ(jω) ⪯ 0`` certifies ``μ(M(jω)) ≤ β`` (the pointwise certificate; the scalings need not depend on ω).
``Φ`` is continuous in ω, so it stays negative definite between consecutive real roots of ``det Φ(jω)``.
With ``x = (jωI − A)⁻¹Bu`` and ``y = (−jωI − Aᴴ)⁻¹(Π₁₁x + Su)``, ``Φ(jω)u = 0`` is the Hamiltonian eigenproblem
``jω [x; y] = H [x; y]``,

.. math::  H = \begin{bmatrix} A − BR^{-1}S^H & −BR^{-1}B^H \\ −Π_{11} + SR^{-1}S^H & −A^H + SR^{-1}B^H
           \end{bmatrix}, \quad Π_{11} = C^H Q_{11} C,\ S = C^H(Q_{11}D + Q_{12}),\ R = Φ(j∞),

(``R = [D; I]ᴴ Q [D; I]``), or, when ``R`` is singular or badly conditioned, the (2n + m) pencil
``[[A, 0, B], [−Π₁₁, −Aᴴ, −S], [Sᴴ, Bᴴ, R]] − s·diag(I, I, 0)``. Its eigenvalues on the imaginary axis are
the crossings. Everything is computed in coordinates whitened by the scalings (``P̃ = I``), where ``Q`` is
well conditioned. Eigenvalues are not a proof: the covering validates what they suggest pointwise.
"""

from __future__ import annotations

import numpy as np
import scipy.linalg as sla

from ..certificate import Scalings, _sqrt_psd

__all__ = ["whitened_q", "crossings"]

# An eigenvalue λ counts as a crossing jω when |Re λ| ≤ IMAG_TOL·|λ| + (rounding of the eigensolver):
# generous, since a missed crossing would be an unwarranted interval and a spurious one only splits one.
IMAG_TOL = 1e-7
# R's condition number above which the pencil form is used instead of the explicit Hamiltonian.
R_COND_MAX = 1e8


def whitened_q(B: np.ndarray, C: np.ndarray, D: np.ndarray, sc: Scalings, level: float):
    r"""``(B̃, C̃, D̃, Q̃)`` with ``M̃ = D_z M D_w⁻¹`` (``P = D²``, Hermitian square roots) and ``Q̃`` the ``Q`` of
    ``(I, I, G̃ = D_z⁻¹ G D_w⁻¹)``: ``Φ̃ = D_w⁻¹ Φ D_w⁻¹`` has the same inertia as ``Φ``."""
    Tz, Tw = _sqrt_psd(sc.pz), _sqrt_psd(sc.pw)
    Twi = np.linalg.inv(Tw)
    p, m = C.shape[0], B.shape[1]
    Gt = np.zeros((p, m), complex) if sc.g is None else np.linalg.solve(Tz, sc.g) @ Twi
    Q = np.block([[np.eye(p), 1j * Gt], [-1j * Gt.conj().T, -(level ** 2) * np.eye(m)]])
    return B @ Twi, Tz @ C, Tz @ D @ Twi, Q


def crossings(A: np.ndarray, B: np.ndarray, C: np.ndarray, D: np.ndarray, Q: np.ndarray) -> np.ndarray:
    """The frequencies ``ω ≥ 0`` (sorted) at which ``det Φ(jω) = 0`` for ``Φ = [M; I]ᴴ Q [M; I]``."""
    n, m, p = A.shape[0], B.shape[1], C.shape[0]
    Q11, Q12, Q22 = Q[:p, :p], Q[:p, p:], Q[p:, p:]
    Pi = C.conj().T @ Q11 @ C
    S = C.conj().T @ (Q11 @ D + Q12)
    R = D.conj().T @ Q11 @ D + D.conj().T @ Q12 + Q12.conj().T @ D + Q22
    R = 0.5 * (R + R.conj().T)
    Ah = A.conj().T
    if n == 0:
        return np.zeros(0)
    if np.linalg.cond(R) < R_COND_MAX:
        Ri = np.linalg.inv(R)
        H = np.block([[A - B @ Ri @ S.conj().T, -B @ Ri @ B.conj().T],
                      [-Pi + S @ Ri @ S.conj().T, -Ah + S @ Ri @ B.conj().T]])
        lam = np.linalg.eigvals(H)
        scale = np.linalg.norm(H, 1)
    else:
        big = np.block([[A, np.zeros((n, n)), B], [-Pi, -Ah, -S], [S.conj().T, B.conj().T, R]])
        E = np.diag(np.r_[np.ones(2 * n), np.zeros(m)]).astype(complex)
        lam = sla.eigvals(big, E)
        lam = lam[np.isfinite(lam)]
        scale = np.linalg.norm(big, 1)
    eps = np.finfo(float).eps
    on_axis = np.abs(lam.real) <= IMAG_TOL * np.abs(lam) + 1e3 * eps * scale
    w = np.abs(lam[on_axis].imag)
    return np.unique(np.round(w, 15)) if w.size else w
