r"""Where the eigenvalues of a matrix model can be, for every δ of its box: a certified enclosure.

For a matrix ``X(δ)`` with ``X(c) = VΛV⁻¹``, the model (:mod:`._taylor`) of
``B(δ) = V⁻¹X(δ)V = Λ + Σ_k δ̃_k F̃_k + Ê`` (``|Ê_ij| ≤ R̄_ij``, the similarity folded in before any bound is
taken) has the eigenvalues of ``X(δ)``. Gershgorin's theorem on ``D⁻¹B(δ)D`` (any positive diagonal ``D``) puts each of them in one of

    ``Z_i ⊕ disc(ρ_i)``,  ``Z_i = {λ_i + Σ_k δ̃_k (F̃_k)_ii : |δ̃_k| ≤ h_k}``  (a zonotope: exact to first order),
    ``ρ_i = Σ_j (a_ij + R̄_ij + s) d_j / d_i`` (``s`` a floating-point slack),  ``a_ij = Σ_k h_k |(F̃_k)_ij|`` (i ≠ j, 0 on the diagonal),

The off-diagonal part is first order in h; the Perron vector of ``diag(1/m_i) [a_ij]`` (``m_i`` each
eigenvalue's room) makes the radius of a critical eigenvalue second order, so small boxes certify sharply.
Two scalings are tried (``D = I`` and the Perron one); every eigenvalue lies in the union for each.

Regions: Schur stability (``max |z| < 1`` over the enclosure: the vertices of ``Z_i`` plus ``ρ_i``), and
damping: ``s = ln(z)/T`` maps ``z₀(1 + w)`` to ``ln z₀ + w + r``, ``|r| ≤ |w|²/(2(1 − |w|))``, so each
enclosure becomes a zonotope plus a disc in the s-plane, whose least damping ``ζ = −cos(arg s)`` is attained
at the extreme rays through its vertex discs.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ._taylor import Taylor

__all__ = ["Enclosure", "eigen_model", "enclose", "damping_room", "zonotope_vertices"]


@dataclass(frozen=True)
class Enclosure:
    """Per eigenvalue ``i`` of the centre: ``lam[i]``, zonotope generators ``gen[:, i]`` (already × h), and
    disc radius ``rho[i]``: the eigenvalues of every ``X(δ)`` lie in ``∪_i (Z_i ⊕ disc(ρ_i))``."""

    lam: np.ndarray
    gen: np.ndarray
    rho: np.ndarray

    def max_modulus(self) -> float:
        """``max |z|`` over the enclosure (≥ the spectral radius of every X(δ) of the box)."""
        v = zonotope_vertices(self.lam, self.gen)
        return float(np.max(np.abs(v).max(axis=1) + self.rho))

    def min_damping(self, period: float, omega_min: float = 0.0) -> float:
        """A lower bound on the damping ``ζ = −Re s/|s|`` (``s = ln z / T``) of every eigenvalue of every
        ``X(δ)`` whose mode can have natural frequency ``|s| ≥ omega_min``; 1 when there is none."""
        return float(np.min(self.damping_per_eigenvalue(period, omega_min), initial=1.0))

    def damping_per_eigenvalue(self, period: float, omega_min: float = 0.0) -> np.ndarray:
        lam, gen, rho = self.lam, self.gen, self.rho
        out = np.ones(lam.size)
        absl = np.abs(lam)
        verts = zonotope_vertices(lam, gen)                       # (N, 2m) z-plane
        zmax = np.abs(verts).max(axis=1) + rho
        # crude, valid for any set: |arg z| ≤ π, ζ = a/√(a² + b²) increases with a = −ln|z|, decreases with |b|
        a = -np.log(np.maximum(zmax, 1e-300))
        crude = np.where(zmax < 1, a / np.sqrt(a * a + np.pi ** 2), -1.0)
        with np.errstate(divide="ignore", invalid="ignore"):
            W = (np.abs(gen).sum(axis=0) + rho) / absl
            ok = np.isfinite(W) & (W < 0.5)
            q = W * W / (2 * (1 - W))
            s0 = np.log(lam.astype(complex)) / period
            sgen = gen / (lam[None, :] * period)
            srho = (rho / absl + q) / period
            sv = zonotope_vertices(s0, sgen)                     # (N, 2m) s-plane
            smax = np.abs(sv).max(axis=1) + srho
            rel = np.angle(sv / s0[:, None])
            half = np.arcsin(np.minimum(1.0, srho[:, None] / np.abs(sv)))
            lo = (rel - half).min(axis=1)
            hi = (rel + half).max(axis=1)
            contains0 = (hi - lo >= np.pi) | (srho[:, None] >= np.abs(sv)).any(axis=1)
            phi_lo, phi_hi = np.angle(s0) + lo, np.angle(s0) + hi
            # ζ = −cos φ; max cos over the arc is 1 if it contains 0 (mod 2π), else at an end
            k = np.ceil(phi_lo / (2 * np.pi))
            has0 = 2 * np.pi * k <= phi_hi
            fine = np.where(has0 | contains0, -1.0, -np.maximum(np.cos(phi_lo), np.cos(phi_hi)))
        fine = np.where(ok, fine, -1.0)
        best = np.maximum(crude, fine)
        # a mode whose whole enclosure lies below omega_min (principal branch: the least |s| of the aliases)
        below = ok & (smax < omega_min)
        out = np.where(below, 1.0, best)
        return out


def zonotope_vertices(center: np.ndarray, gen: np.ndarray) -> np.ndarray:
    """Boundary vertices ``(N, 2m)`` of the planar zonotopes ``{c_i + Σ_k t_k g_ki : |t_k| ≤ 1}`` (complex):
    generators turned into the upper half-plane, sorted by angle, walked out and back."""
    center = np.asarray(center, complex)
    g = np.asarray(gen, complex)
    if g.shape[0] == 0:
        return center[:, None]
    flip = (g.imag < 0) | ((g.imag == 0) & (g.real < 0))
    g = np.where(flip, -g, g)
    order = np.argsort(np.angle(g), axis=0)
    gs = np.take_along_axis(g, order, axis=0)                     # (m, N)
    start = center - g.sum(axis=0)
    out = start[None, :] + 2 * np.cumsum(gs, axis=0)              # after each generator, sorted
    back = out[-1][None, :] - 2 * np.cumsum(gs, axis=0)
    return np.concatenate([start[None, :], out, back[:-1]], axis=0).T


def _perron(a_off: np.ndarray, room: np.ndarray) -> np.ndarray:
    """Perron vector of ``diag(1/room) a_off`` (regularised so it is positive): with the whole coupling in
    ``a_off`` it makes every radius ``λ_P·room_i``, the most any diagonal scaling can do for them together."""
    n = a_off.shape[0]
    p = a_off / room[:, None]
    p = p + 1e-12 * max(float(p.max()), 1e-300) * np.ones((n, n))
    w, v = np.linalg.eig(p)
    d = np.abs(v[:, int(np.argmax(w.real))])
    return d / d.max()


def eigen_model(loop, center, h) -> Taylor:
    """The model of ``B(δ) = V⁻¹ A_cl(δ) V`` on the box, ``V`` the unit eigenvectors of ``A_cl(center)``
    (``loop``: a :class:`~._loop.SampledLoop`)."""
    lam, V = np.linalg.eig(loop.matrix(center))
    V = V / np.linalg.norm(V, axis=0)
    return loop.model(center, h, left=np.linalg.inv(V), right=V)


def damping_room(lam: np.ndarray, period: float, target: float, omega_min: float) -> np.ndarray:
    """How far (in z) each eigenvalue may move before its mode's damping drops to ``target``: the distance of
    ``s = ln z / T`` to the ray of damping ``target``, times ``|dz/ds| = T|z|`` (for the Perron scaling only:
    any positive room gives a valid enclosure)."""
    s = np.log(np.asarray(lam, complex)) / period
    theta = np.pi - np.abs(np.angle(s))                      # angle from the negative real axis
    theta_t = np.arccos(np.clip(target, -1.0, 1.0))
    room = period * np.abs(lam) * np.abs(s) * np.sin(np.clip(theta_t - theta, 1e-9, np.pi / 2))
    below = period * np.abs(lam) * (omega_min - np.abs(s))     # a mode below omega_min may move until it is not
    return np.maximum(np.where(np.abs(s) < omega_min, below, room), 1e-12)


def _decoupled(model: Taylor, slack: float):
    r"""Entrywise coupling after the δ-dependent similarity ``T(δ) = I + X(δ)`` that removes the first-order
    off-diagonal terms between well-separated eigenvalues: ``X_ij = F_ij / (λ_j − λ_i)`` where
    ``Σ_k h_k |F_k,ij| ≤ x_max |λ_j − λ_i|``, so ``DX − XD = −F_elim``. With ``B = D + F + N + E`` (``D`` the
    diagonal, ``N`` the centre's off-diagonal rounding, ``E`` the remainder), ``K = diag(F) + F_close`` and
    ``W = BT − TD = K + N + E + (F + N + E)X``, ``T⁻¹ = I − X + X²T⁻¹``:

        ``T⁻¹BT = D + W − XW + X²T⁻¹W = D + K + (FX − XK) + [N, E and third-order terms]``,

    the second-order bracket bounded pair by pair, the rest entrywise with ``|T⁻¹| ≤ (I − |X|)⁻¹`` — no
    ``|D|`` appears, only first-order quantities. The
    eigenvalues are those of ``B(δ)`` for each δ, so Gershgorin on this matrix is as valid; its
    off-diagonal part is now second order wherever the eigenvalues are apart. ``x_max`` is lowered from 1/4
    until ``ρ(|X|) < 1/2``; None when even 1/256 does not get there."""
    c = model.center
    lam = np.diag(c)
    f, h = model.coef, model.h
    n = lam.size
    gap = lam[None, :] - lam[:, None]                            # λ_j − λ_i
    fa = np.einsum("k,kij->ij", h, np.abs(f))
    if n == 0:
        return None
    for x_max in 0.25 / 2.0 ** np.arange(7):
        with np.errstate(divide="ignore", invalid="ignore"):
            elig = (np.abs(gap) > 0) & (fa <= x_max * np.abs(gap))
            x = np.where(elig[None], f / np.where(elig, gap, 1.0)[None], 0.0)
        np.fill_diagonal(elig, False)
        xa = np.einsum("k,kij->ij", h, np.abs(x))
        if np.max(np.abs(np.linalg.eigvals(xa))) < 0.5:
            break
    else:
        return None
    keep = np.where(elig[None], 0.0, f)                          # diag(F) + F_close, per parameter
    keep_a = np.einsum("k,kij->ij", h, np.abs(keep))
    close = keep_a.copy()
    np.fill_diagonal(close, 0.0)
    second = np.abs(np.einsum("kij,ljm->klim", f, x) - np.einsum("kij,ljm->klim", x, keep))
    second = np.einsum("k,l,klim->im", h, h, second)
    eye = np.eye(n)
    na = np.abs(c - np.diag(lam))
    ea = model.remainder + slack
    small = na + ea
    wa = keep_a + small + (fa + small) @ xa
    rest = small @ (eye + xa) + xa @ small @ (eye + xa) + xa @ fa @ xa \
        + xa @ xa @ np.linalg.inv(eye - xa) @ wa
    return close + second + rest


def enclose(model: Taylor, room=None) -> list[Enclosure]:
    """Enclosures of the eigenvalues of every matrix of ``model`` — a model in (near) eigenvector
    coordinates, :func:`eigen_model` — one per diagonal scaling tried (see the module docstring), on the
    model itself and after the first-order decoupling :func:`_decoupled`; ``room[i]``: how far eigenvalue i
    may move (for the Perron scaling; default: distance to the unit circle)."""
    c = model.center
    lam = np.diag(c).copy()
    gen = np.einsum("kii->ki", model.coef) * model.h[:, None]
    a_off = np.einsum("k,kij->ij", model.h, np.abs(model.coef)) + np.abs(c)
    np.fill_diagonal(a_off, 0.0)
    if room is None:
        room = 1.0 - np.abs(zonotope_vertices(lam, gen)).max(axis=1)
    room = np.maximum(np.asarray(room, float), 1e-12)
    # floating point: the model and the similarity are computed, not exact; a slack far above their
    # rounding (N·u·‖B‖ with u = 1.1e-16) and far below any margin the tests use
    slack = 1e-13 * lam.size * max(1.0, float(np.abs(c).max()))
    couplings = [a_off + model.remainder + slack]
    dec = _decoupled(model, slack)
    if dec is not None:
        couplings.append(dec)
    out = []
    for coupling in couplings:
        for d in (np.ones(lam.size), _perron(coupling, room)):
            out.append(Enclosure(lam, gen, (coupling @ d) / d))
    return out
