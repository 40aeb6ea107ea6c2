r"""The skewed-μ LMI of worst-case performance at one frequency: the exact gain certified by scalings ``(d, g)``.

With ``d_p = 1`` for the performance block and ``t = 1/γ²``, the frequency's worst gain over
``|δ_i| ≤ α`` is at most ``γ`` when (main-loop theorem with D,G scalings)

.. math::

    \alpha^2 \sum_i d_i m_i^H m_i + t\,M_p^H M_p + j\sum_i g_i (m_i^H e_i^T - e_i m_i)
    - \mathrm{diag}(d_1..d_n, I) \preceq 0,

``m_i`` the i-th row of ``M``, ``M_p`` its performance rows. For fixed ``(d, g)`` with
``C_0 = α² Σ d_i m_iᴴ m_i + jΣ g_i(…) − diag(d, I) ≺ 0`` the best ``γ`` is exact:
``γ² = λ_max(Q, −C_0)``, ``Q = M_pᴴ M_p`` (:func:`certified_gain`). A μ upper bound of ``diag(αI, I/γ_0)M``
supplies feasible scalings whatever ``γ_0`` (:func:`scalings_from_mu`; a μ bound ``u ≤ 1`` with real-block
scalings ``d_i`` and performance-block ``p`` gives ``(d/p, α g/p)`` feasible at ``t = 1/γ_0²``), and their
exact gain is the bound (:func:`stacked_gains`, every frequency in one stacked solve). Note
``certified_gain(M, n, α, d, g) = certified_gain(diag(αI, I)M, n, 1, d, g/α)``.
"""

from __future__ import annotations

import numpy as np

from ..upper import mu_upper

__all__ = ["perf_structure", "certified_gain", "scalings_from_mu", "stacked_gains", "nominal_gains", "scale_rows"]


def nominal_gains(G: np.ndarray, n: int) -> np.ndarray:
    """``σ̄(G_k[n:, n:])`` per frequency: the performance channel with every δ = 0 (exact, no scaling)."""
    return np.linalg.norm(G[:, n:, n:], 2, axis=(1, 2))


def scale_rows(M: np.ndarray, n: int, alpha) -> np.ndarray:
    """``diag(αI_n, I) M`` for one matrix or a stack (rows of the uncertainty channel times α): the leaf form
    in which a box of radius α becomes the unit box."""
    rows = np.ones(M.shape[-2])
    rows[:n] = alpha
    return rows[:, None] * M


def perf_structure(M: np.ndarray, n: int) -> list:
    """μ-Tools rows of the skewed problem: ``n`` real scalars and the full performance block."""
    return [[-1, 0]] * n + [[M.shape[1] - n, M.shape[0] - n]]


def _skewed_terms(M: np.ndarray, n: int, alpha: float):
    """Hermitian pieces of the LMI: per-d_i and per-g_i coefficients, Q = M_pᴴ M_p, and the constant."""
    m = M.shape[1]
    rows = M[:n]
    Fd = np.empty((n, m, m), complex)
    Fg = np.empty((n, m, m), complex)
    for i in range(n):
        mi = rows[i][None, :]
        Fd[i] = alpha**2 * (mi.conj().T @ mi)
        Fd[i, i, i] -= 1.0
        X = np.zeros((m, m), complex)
        X[:, i] = mi.conj().ravel()
        Fg[i] = 1j * (X - X.conj().T)
    Mp = M[n:]
    Q = Mp.conj().T @ Mp
    F0 = np.zeros((m, m), complex)
    F0[n:, n:] = -np.eye(m - n)
    return Fd, Fg, Q, F0


def certified_gain(M: np.ndarray, n: int, alpha: float, d: np.ndarray, g: np.ndarray) -> float:
    r"""Exact γ certified at one frequency by scalings ``(d, g)``: ``inf`` if ``C_0 = Σ d F_d + Σ g F_g + F_0``
    is not negative definite, else ``γ² = λ_max(Q, −C_0)`` (rounded up)."""
    if np.any(d <= 0):
        return float("inf")
    Fd, Fg, Q, F0 = _skewed_terms(M, n, alpha)
    C0 = np.tensordot(d, Fd, 1) + np.tensordot(g, Fg, 1) + F0
    C0 = 0.5 * (C0 + C0.conj().T)
    try:
        L = np.linalg.cholesky(-C0)
    except np.linalg.LinAlgError:
        return float("inf")
    Li = np.linalg.inv(L)
    W = Li @ Q @ Li.conj().T
    lam = float(np.linalg.eigvalsh(0.5 * (W + W.conj().T))[-1])
    slack = 64 * W.shape[0] ** 2 * np.finfo(float).eps * max(abs(lam), 1.0)
    return float(np.sqrt(max(lam + slack, 0.0))) * (1 + 1e-9)


def scalings_from_mu(sc, n: int, alpha: float):
    """(d, g) of the skewed LMI from D,G scalings of ``diag(αI, I/γ)·M`` (performance block's p → 1)."""
    p = float(np.real(sc.pw[n, n]))
    d = np.maximum(np.real(np.diag(sc.pw))[:n] / p, 1e-300)
    g = alpha * np.real(np.diag(sc.g)[:n]) / p if sc.g is not None else np.zeros(n)
    return d, g


def stacked_gains(G: np.ndarray, n: int, alpha: float, gamma0: np.ndarray, tries: int = 4):
    r"""Certified γ at every frequency of ``G`` (nw, p, m) for ``|δ_i| ≤ α``: one stacked μ upper bound of
    ``diag(αI, I/γ_0)M_k`` supplies scalings, whose exact gain is taken; where they certify nothing
    (``γ_0`` too small, μ ≥ 1), ``γ_0`` is raised tenfold and the solve repeated. Returns ``(γ, certs)``,
    ``certs[k] = (d, g)`` (None where nothing was certified, ``γ = inf``)."""
    nw = G.shape[0]
    blk = perf_structure(G[0], n)
    gam = np.full(nw, np.inf)
    certs: list = [None] * nw
    g0 = np.array(gamma0, float)
    todo = np.arange(nw)
    for _ in range(tries):
        if todo.size == 0:
            break
        S = np.ones((todo.size, G.shape[1]))
        S[:, :n] = alpha
        S[:, n:] = 1.0 / g0[todo, None]
        ups = mu_upper(S[:, :, None] * G[todo], blk, max_steps=1)
        for k, up in zip(todo, ups):
            sol = scalings_from_mu(up.scalings, n, alpha)
            val = certified_gain(G[k], n, alpha, *sol)
            if val < gam[k]:
                gam[k], certs[k] = val, sol
        todo = todo[~np.isfinite(gam[todo])]
        g0[todo] *= 10.0
    return gam, certs
