r"""The lower bound of worst-case performance: actual real perturbations, their gain and a search for the worst.

For a real ``δ`` (``|δ_i| ≤ α``) whose perturbed loop is stable (checked on the state-space model),
``g(δ) = max_k σ̄(F_u(M(jω_k), diag δ))`` over the grid is the grid H∞ norm of an actual member of the
family, so ``wc(α) ≥ g(δ)``. A δ that destabilises the loop gives ``wc(α) = ∞``.

With ``Δ = diag δ``, ``F_u = M_{22} + M_{21}(I − ΔM_{11})^{-1}ΔM_{12}`` and

.. math:: \frac{\partial F_u}{\partial \delta_i} = a_i b_i^T, \qquad
          a_i = M_{21}(I - \Delta M_{11})^{-1} e_i, \quad b_i^T = e_i^T (I - M_{11}\Delta)^{-1} M_{12},

so ``∂σ̄/∂δ_i = Re(uᴴ a_i b_iᵀ v)`` with ``(u, v)`` the top singular pair (:func:`gain_gradient`). The search
(:func:`worst_delta`): every vertex of the box (all ``2^n`` up to ``n = 10``, else a fixed sample and
single sign flips), the seeds given, then projected gradient ascent on the worst frequency from the best few.
"""

from __future__ import annotations

import itertools
import logging
from dataclasses import dataclass

import numpy as np

__all__ = ["StateSpace", "Achieved", "perturbed_gains", "gain_gradient", "vertices", "best_stable", "ascend",
           "worst_delta"]

log = logging.getLogger(__name__)

_ALL_VERTICES = 10     # enumerate all 2^n vertices up to this many parameters
_SAMPLE = 1024         # else this many distinct random vertices (fixed seed) plus sign flips
_ASCENT_STARTS = 4     # best distinct candidates the gradient ascent starts from


@dataclass(frozen=True)
class StateSpace:
    """``(A, B, C, D)`` of the nominal closed loop, its first ``n`` channels the real uncertainty (a
    discrete-time loop's bilinear map: its closed loops are Hurwitz iff the discrete ones are Schur stable)."""

    A: np.ndarray
    B: np.ndarray
    C: np.ndarray
    D: np.ndarray
    n: int

    def stable(self, delta) -> bool:
        """Is the loop closed by ``diag(delta)`` (well posed and) stable?"""
        return bool(self.stable_many(np.atleast_2d(np.asarray(delta, float)))[0])

    def stable_many(self, deltas: np.ndarray) -> np.ndarray:
        """:meth:`stable` for a batch of δ (B, n), in one stacked eigenvalue call: ``A_Δ = A + B_1Δ(I −
        D_{11}Δ)^{-1}C_1`` Hurwitz, ``I − D_{11}Δ`` not numerically singular (``cond ≤ 10¹²``)."""
        n = self.n
        d = np.atleast_2d(np.asarray(deltas, float))
        loop = np.eye(n)[None] - self.D[None, :n, :n] * d[:, None, :]
        with np.errstate(all="ignore"):
            posed = np.linalg.cond(loop) <= 1e12
        out = np.zeros(d.shape[0], dtype=bool)
        if not np.any(posed):
            return out
        X = np.linalg.solve(loop[posed], np.broadcast_to(self.C[:n], (int(posed.sum()),) + self.C[:n].shape))
        Acl = self.A[None] + (self.B[None, :, :n] * d[posed][:, None, :]) @ X
        out[posed] = np.max(np.linalg.eigvals(Acl).real, axis=1, initial=-np.inf) < 0
        return out


@dataclass(frozen=True)
class Achieved:
    """A real ``delta`` and its grid H∞ norm ``value`` (at ``omega``); ``stable`` says whether it is a valid
    lower bound (``value`` finite) or a destabilising δ (``value = inf``)."""

    delta: np.ndarray
    value: float
    omega: float
    stable: bool


def perturbed_gains(G: np.ndarray, n: int, deltas: np.ndarray) -> np.ndarray:
    """``σ̄(F_u(G_k, diag δ_b))`` for a batch of δ (B, n) on every frequency (nw): shape (B, nw); ``inf``
    where ``I − M_{11}Δ`` is singular."""
    deltas = np.atleast_2d(np.asarray(deltas, float))
    M11, M12, M21, M22 = G[:, :n, :n], G[:, :n, n:], G[:, n:, :n], G[:, n:, n:]
    out = np.empty((deltas.shape[0], G.shape[0]))
    eye = np.eye(n)
    for b, d in enumerate(deltas):
        try:
            X = np.linalg.solve(eye - M11 * d[None, None, :], M12)   # (I − M11Δ)^{-1} M12
        except np.linalg.LinAlgError:
            out[b] = np.inf
            continue
        F = M22 + (M21 * d[None, None, :]) @ X
        out[b] = np.linalg.norm(F, 2, axis=(1, 2))
    return out


def gain_gradient(M: np.ndarray, n: int, delta: np.ndarray) -> tuple[float, np.ndarray]:
    """``σ̄(F_u(M, diag δ))`` at one frequency and its gradient in δ (module docstring)."""
    M11, M12, M21, M22 = M[:n, :n], M[:n, n:], M[n:, :n], M[n:, n:]
    d = np.asarray(delta, float)
    X = np.linalg.solve(np.eye(n) - M11 * d[None, :], M12)
    Y = np.linalg.solve((np.eye(n) - d[:, None] * M11).T, M21.T).T   # M21 (I − ΔM11)^{-1}
    U, s, Vh = np.linalg.svd(M22 + (M21 * d[None, :]) @ X)
    u, v = U[:, 0], Vh[0].conj()
    return float(s[0]), np.real((u.conj() @ Y) * (X @ v))


def vertices(n: int) -> np.ndarray:
    """Sign patterns tried: all ``2^n`` up to ``n = 10``, else a fixed sample (independent of any caller)."""
    if n <= _ALL_VERTICES:
        return np.array(list(itertools.product([-1.0, 1.0], repeat=n)))
    rng = np.random.default_rng(0)
    return np.unique(rng.choice([-1.0, 1.0], size=(_SAMPLE, n)), axis=0)


def best_stable(G, w, ss: StateSpace, deltas: np.ndarray, values: np.ndarray | None = None) -> Achieved | None:
    """The candidate of largest grid gain, every candidate checked for stability first: a destabilising one
    is returned instead (``wc = ∞``; the one of largest gain among them). None when no candidate has a
    finite gain."""
    deltas = np.atleast_2d(deltas)
    vals = perturbed_gains(G, ss.n, deltas) if values is None else values
    peak = vals.max(axis=1)
    order = np.argsort(-peak, kind="stable")
    stable = ss.stable_many(deltas)
    for b in order:     # a lower-gain candidate may still be the unstable one: all of them are checked
        if not stable[b]:
            return Achieved(deltas[b].copy(), np.inf, np.nan, False)
    for b in order:
        if np.isfinite(peak[b]):
            return Achieved(deltas[b].copy(), float(peak[b]), float(w[int(np.argmax(vals[b]))]), True)
    return None


def ascend(G, w, ss: StateSpace, alpha: float, start: np.ndarray, max_iter: int = 60) -> Achieved | None:
    """Projected gradient ascent of the grid gain from ``start`` in ``[−α, α]^n`` (steps on the current worst
    frequency, accepted when the grid gain rises; the end point is checked for stability)."""
    n = ss.n
    d = np.clip(np.asarray(start, float), -alpha, alpha)
    vals = perturbed_gains(G, n, d)[0]
    f = float(vals.max())
    if not np.isfinite(f):
        return None
    step = 0.25 * alpha
    for _ in range(max_iter):
        k = int(np.argmax(vals))
        _, grad = gain_gradient(G[k], n, d)
        norm = float(np.linalg.norm(grad))
        if norm == 0:
            break
        trial = np.clip(d + step * grad / norm, -alpha, alpha)
        tv = perturbed_gains(G, n, trial)[0]
        if tv.max() > f:
            d, vals, f = trial, tv, float(tv.max())
            step *= 1.5
        else:
            step *= 0.5
            if step < 1e-6 * alpha:
                break
    return best_stable(G, w, ss, d[None, :], vals[None, :])


def worst_delta(G, w, ss: StateSpace, alpha: float, seeds=()) -> Achieved:
    r"""The worst stable real δ found in ``[−α, α]^n`` (or a destabilising one): vertices, ``seeds`` (real
    δ's or sign patterns, clipped to the box), single sign flips of the best vertex, then gradient ascent
    from the best few candidates. Deterministic."""
    n = ss.n
    V = alpha * vertices(n)
    extra = [np.clip(np.real(np.asarray(sd, float)).ravel()[:n], -alpha, alpha) for sd in seeds]
    cands = np.vstack([V] + [e[None, :] for e in extra if e.size == n])
    vals = perturbed_gains(G, n, cands)
    best = best_stable(G, w, ss, cands, vals)
    if best is None or not best.stable:
        return best if best is not None else Achieved(np.zeros(n), np.inf, np.nan, False)
    if n > _ALL_VERTICES:   # sampled vertices: improve by single sign flips
        improved = True
        while improved:
            flips = best.delta[None, :] * np.where(np.eye(n, dtype=bool), -1.0, 1.0)
            cand = best_stable(G, w, ss, flips)
            improved = cand is not None and (not cand.stable or cand.value > best.value)
            if improved:
                best = cand
                if not best.stable:
                    return best
    order = np.argsort(-vals.max(axis=1), kind="stable")[:_ASCENT_STARTS]
    for b in order:
        a = ascend(G, w, ss, alpha, cands[b])
        if a is not None and (not a.stable or a.value > best.value):
            best = a
            if not best.stable:
                break
    log.debug("worst_delta: α = %g: %.6g at ω = %.4g", alpha, best.value, best.omega)
    return best
