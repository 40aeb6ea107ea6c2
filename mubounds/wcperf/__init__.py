r"""Worst-case performance under real parametric uncertainty (μ-Tools' ``wcperf``).

For a closed loop ``M = [[M11, M12], [M21, M22]]`` whose first ``n`` channels carry the uncertainty
``Δ = diag(δ_1, …, δ_n)``, δ real, and whose remaining channels are the performance channel, we bound

.. math::

    \mathrm{wc}(\alpha) \;=\; \sup_{|\delta_i| \le \alpha}\ \|F_u(M, \Delta)\|_\infty ,
    \qquad F_u(M, \Delta) = M_{22} + M_{21}\Delta (I - M_{11}\Delta)^{-1} M_{12},

for ``α ∈ [0, α_max]``.

*Upper bound* (per frequency, the main-loop theorem with D,G scalings): with ``d_p = 1`` for the
performance block and ``t = 1/γ²``, the frequency's worst gain is at most ``γ`` when

.. math::

    \alpha^2 \sum_i d_i m_i^H m_i + t\,M_p^H M_p + j\sum_i g_i (m_i^H e_i^T - e_i m_i)
    - \mathrm{diag}(d_1..d_n, I) \preceq 0,

``m_i`` the i-th row of ``M``, ``M_p`` its performance rows. For fixed ``(d, g)`` with
``C_0 = α² Σ d_i m_iᴴ m_i + jΣ g_i(…) − diag(d, I) ≺ 0`` the best ``γ`` is exact:
``γ² = λ_max(Q, −C_0)``, ``Q = M_pᴴ M_p`` (:func:`certified_gain`). At every ``(α, ω)`` a μ upper
bound of ``diag(αI, I/γ_0)M`` (γ_0 twice the previous α's bound) supplies feasible scalings, and BFGS on
``(log d, g)`` then minimises that generalised eigenvalue (gradient ``∂γ²/∂x_k = γ² vᴴ F_k v``, ``v`` the
top eigenvector with ``vᴴ(−C_0)v = 1``). Every bound is recomputed from its scalings; it is ``inf`` where
no certificate exists (robust stability at that size not shown).

*Lower bound*: the H∞ norm (on the grid) of ``F_u`` for actual real perturbations of size ``α``,
stable ones only (checked on the state-space model): sign patterns from the μ lower-bound witness and a
coordinate search over the vertices. ``inf`` when a perturbation of size ``α`` destabilises the loop.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from .upper import mu_upper
from .errors import MuInputError
from .frequency import check_stable, frequency_response, state_space_data
from .validation import check_frequencies


@dataclass(frozen=True)
class WorstCasePerformance:
    """``upper``/``lower`` bound ``wc(α)`` at each ``alpha``; ``worst_delta`` (the real δ's, size
    ``alpha[-1]``) achieves ``lower[-1]``; ``upper_omega`` the frequency of the upper bound per α."""

    alpha: np.ndarray
    upper: np.ndarray
    lower: np.ndarray
    upper_omega: np.ndarray
    lower_omega: np.ndarray
    worst_delta: np.ndarray
    worst_delta_stable: bool
    omega: np.ndarray = field(repr=False)
    upper_grid: np.ndarray = field(repr=False)  # (n_alpha, n_omega) per-frequency upper bounds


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


def _gain_and_grad(z, Fd, Fg, Q, F0, n):
    if not np.all(np.isfinite(z)) or np.max(np.abs(z[:n])) > 60:
        return np.inf, np.zeros_like(z)
    d = np.exp(z[:n])
    C0 = np.tensordot(d, Fd, 1) + np.tensordot(z[n:], Fg, 1) + F0
    C0 = 0.5 * (C0 + C0.conj().T)
    try:
        L = np.linalg.cholesky(-C0)
    except np.linalg.LinAlgError:
        return np.inf, np.zeros_like(z)
    Li = np.linalg.inv(L)
    W = Li @ Q @ Li.conj().T
    lam, V = np.linalg.eigh(0.5 * (W + W.conj().T))
    v = Li.conj().T @ V[:, -1]  # top generalised eigenvector, vᴴ(−C0)v = 1
    lam = float(lam[-1])
    gd = lam * np.real(np.einsum("i,kij,j->k", v.conj(), Fd, v)) * d
    gg = lam * np.real(np.einsum("i,kij,j->k", v.conj(), Fg, v))
    return lam, np.concatenate([gd, gg])


def _from_mu_scalings(sc, n: int, alpha: float):
    """(d, g) of the skewed LMI from D,G scalings of ``diag(αI, I/γ)·M`` (performance block's p → 1)."""
    p = float(np.real(sc.pw[n, n]))
    d = np.maximum(np.real(np.diag(sc.pw))[:n] / p, 1e-300)
    g = alpha * np.real(np.diag(sc.g)[:n]) / p if sc.g is not None else np.zeros(n)
    return d, g


def _refine_gain(M, n, alpha, previous):
    """BFGS on (log d, g) from given scalings (no μ solve): ``(γ, (d, g))``, ``inf`` if they are infeasible."""
    from scipy.optimize import minimize

    if previous is None:
        return np.inf, None
    best = certified_gain(M, n, alpha, *previous)
    if not np.isfinite(best):
        return np.inf, previous
    Fd, Fg, Q, F0 = _skewed_terms(M, n, alpha)
    z0 = np.concatenate([np.log(previous[0]), previous[1]])
    try:
        res = minimize(_gain_and_grad, z0, args=(Fd, Fg, Q, F0, n), jac=True, method="BFGS",
                       options=dict(maxiter=60, gtol=1e-9))
    except (ValueError, np.linalg.LinAlgError, FloatingPointError):
        return best, previous
    if np.all(np.isfinite(res.x)):
        sol = (np.exp(res.x[:n]), res.x[n:])
        val = certified_gain(M, n, alpha, *sol)
        if val < best:
            return val, sol
    return best, previous


def _best_gain(M, n, alpha, gamma0, previous):
    r"""Certified γ at one (α, ω). A μ upper bound of ``diag(αI, I/γ_0)M`` (the main-loop theorem) gives
    feasible scalings whatever ``γ_0``; their exact γ is then improved by BFGS on ``(log d, g)``. Returns
    ``(γ, (d, g))``."""
    from scipy.optimize import minimize

    blk = [[-1, 0]] * n + [[M.shape[1] - n, M.shape[0] - n]]
    best, best_sol = _refine_gain(M, n, alpha, previous)
    g0 = gamma0
    for _ in range(4):  # γ0 too small leaves μ ≥ 1 and C0 indefinite: raise it
        S = np.r_[alpha * np.ones(n), np.ones(M.shape[0] - n) / g0]
        up = mu_upper(S[:, None] * M, blk, max_steps=1)
        val, sol = _refine_gain(M, n, alpha, _from_mu_scalings(up.scalings, n, alpha))
        if val < best:
            best, best_sol = val, sol
        if np.isfinite(val):
            break
        g0 *= 10.0
    if best_sol is None:
        return np.inf, previous
    return best, best_sol


def _perturbed_norm(G: np.ndarray, n: int, delta: np.ndarray) -> np.ndarray:
    """σ̄(F_u(G(jω), diag(δ))) on every grid frequency."""
    D = np.diag(delta).astype(complex)
    out = np.empty(G.shape[0])
    for k, Mk in enumerate(G):
        M11, M12, M21, M22 = Mk[:n, :n], Mk[:n, n:], Mk[n:, :n], Mk[n:, n:]
        try:
            F = M22 + M21 @ D @ np.linalg.solve(np.eye(n) - M11 @ D, M12)
            out[k] = np.linalg.norm(F, 2)
        except np.linalg.LinAlgError:
            out[k] = np.inf
    return out


def _perturbed_stable(A, B, C, D, n, delta) -> bool:
    Dl = np.diag(delta)
    loop = np.eye(n) - D[:n, :n] @ Dl
    if np.linalg.cond(loop) > 1e12:
        return False
    Acl = A + B[:, :n] @ Dl @ np.linalg.solve(loop, C[:n])
    return bool(np.max(np.linalg.eigvals(Acl).real, initial=-np.inf) < 0)


def worst_case_performance(sys, n_unc: int, omega, alphas=None, *, seed_deltas=None, prune: float = 0.5,
                           progress=None) -> WorstCasePerformance:
    r"""Bounds on ``wc(α) = sup_{|δ_i| ≤ α} ‖F_u(M, diag(δ))‖_∞`` (see the module docstring) on the
    frequency grid ``omega`` (include 0 to catch real crossings at s = 0), for ``alphas`` (default
    0, 0.1, …, 1). ``sys`` is the stable nominal closed loop (python-control), its first ``n_unc``
    inputs/outputs the real uncertainty channels. ``seed_deltas``: extra real δ vectors (e.g. μ
    lower-bound witnesses) to start the lower-bound search from."""
    check_stable(sys, "closed loop")
    w = check_frequencies(omega)
    alphas = np.linspace(0.0, 1.0, 11) if alphas is None else np.asarray(alphas, float)
    if alphas.ndim != 1 or np.any(alphas < 0) or np.any(np.diff(alphas) <= 0):
        raise MuInputError("alphas must be non-negative and strictly increasing")
    G = frequency_response(sys, w)
    n = int(n_unc)
    if not 0 < n < min(G.shape[1], G.shape[2]):
        raise MuInputError(f"n_unc = {n_unc} must leave performance channels (system is {G.shape[1:]})")
    na, nw = alphas.size, w.size
    # lower bound: stable real vertices, coordinate ascent on the achieved grid H∞ norm
    nominal = np.linalg.norm(G[:, n:, n:], 2, axis=(1, 2))
    A, B, C, D = state_space_data(sys)
    rng = np.random.default_rng(0)
    starts = [np.ones(n), -np.ones(n)] + [rng.choice([-1.0, 1.0], n) for _ in range(4)]
    for sd in seed_deltas or []:
        sd = np.real(np.asarray(sd, float).ravel()[:n])
        starts.append(np.where(sd >= 0, 1.0, -1.0))
    lower = np.zeros(na)
    low_w = np.zeros(na)
    best_vertex = starts[0]

    def achieved(v, a):
        if a == 0:
            return float(nominal.max()), True
        if not _perturbed_stable(A, B, C, D, n, a * v):
            return np.inf, False
        return float(_perturbed_norm(G, n, a * v).max()), True

    for j, a in enumerate(alphas):
        if a == 0:
            lower[j], low_w[j] = nominal.max(), w[np.argmax(nominal)]
            continue
        if j > 0 and not np.isfinite(lower[j - 1]):
            lower[j:], low_w[j:] = np.inf, np.nan  # the destabilising δ of size α_{j-1} lies inside
            break
        cands = [best_vertex] + starts
        vals = [achieved(v, a)[0] for v in cands]
        v = cands[int(np.argmax(vals))].copy()
        f = max(vals)
        improved = np.isfinite(f)
        while improved:  # flip one sign at a time while it helps
            improved = False
            for i in range(n):
                trial = v.copy()
                trial[i] = -trial[i]
                ft = achieved(trial, a)[0]
                if ft > f:
                    v, f, improved = trial, ft, np.isfinite(ft)
                    if not improved:
                        break
        best_vertex = v
        lower[j] = f
        low_w[j] = w[int(np.argmax(_perturbed_norm(G, n, a * v)))] if np.isfinite(f) else np.nan
    U = np.full((na, nw), np.inf)
    certs: list = [None] * nw
    for j, a in enumerate(alphas):
        if a == 0:
            U[j] = nominal * (1 + 1e-12)  # nominal performance: exact σ̄
            continue
        if not np.isfinite(lower[j]):
            break  # a destabilising δ of size α is known: wc = ∞ from here on, no bound to compute
        # Cheap pass: BFGS from the previous α's scalings. Then the μ-based solve only where a frequency
        # can decide the maximum over ω (within `prune` of it); the others are valid bounds already.
        for k in range(nw):
            U[j, k], certs[k] = _refine_gain(G[k], n, a, certs[k])
        done = np.zeros(nw, bool)
        while True:
            top = np.max(U[j]) if np.all(np.isfinite(U[j])) else np.inf
            todo = np.flatnonzero(~done & (U[j] >= prune * top))
            if todo.size == 0:
                break
            for k in todo:
                prev = U[j - 1, k] if j > 0 and np.isfinite(U[j - 1, k]) else nominal[k]
                U[j, k], certs[k] = _best_gain(G[k], n, a, 2.0 * max(prev, 1e-12), certs[k])
                done[k] = True
                if progress:
                    progress()
    # wc(α) is nondecreasing, so a bound at α' ≥ α is a bound at α as well
    up_grid = np.minimum.accumulate(U[::-1], axis=0)[::-1]
    upper = up_grid.max(axis=1)
    up_w = w[np.argmax(up_grid, axis=1)]

    amax = alphas[-1]
    worst = amax * best_vertex
    stable = _perturbed_stable(A, B, C, D, n, worst) if amax > 0 else True
    return WorstCasePerformance(alphas, upper, lower, up_w, low_w, worst, stable, w, up_grid)
