r"""The worst δ of a box, found: corners, then projected ascent on the eigenvalue moduli (or descent on the
damping) with exact eigenvalue derivatives ``dλ = wᴴ (∂A_cl/∂δ_k) v / wᴴ v`` (the first-order coefficients of
the loop's model at the point). A found δ is a falsifier only: it is checked exactly, it proves nothing
between points."""

from __future__ import annotations

import itertools

import numpy as np
import scipy.linalg

__all__ = ["mode_damping", "worst_radius", "worst_damping"]


def mode_damping(lam: np.ndarray, period: float, omega_min: float = 0.0) -> np.ndarray:
    """Damping ``ζ = −Re s/|s|`` of ``s = ln z / T`` (principal branch) per eigenvalue; modes with
    natural frequency ``|s| < omega_min`` get 1 (excluded)."""
    s = np.log(np.asarray(lam, complex)) / period
    a = np.abs(s)
    with np.errstate(invalid="ignore", divide="ignore"):
        z = np.where(a > 0, -s.real / np.where(a > 0, a, 1.0), 1.0)
    return np.where(a < omega_min, 1.0, z)


def _corners(m: int, limit: int = 4096, rng=None) -> np.ndarray:
    if 2 ** m <= limit:
        return np.array(list(itertools.product((-1.0, 1.0), repeat=m)))
    rng = np.random.default_rng(0) if rng is None else rng
    return rng.choice((-1.0, 1.0), size=(limit, m))


def _objective(loop, delta, kind: str, omega_min: float):
    """Value (to maximise: ρ, or −ζ_min) and its gradient in δ at one point."""
    model = loop.model(delta, np.zeros_like(delta))
    lam, W, V = scipy.linalg.eig(model.center, left=True, right=True)
    if kind == "radius":
        vals = np.abs(lam)
    else:
        vals = -mode_damping(lam, loop.period, omega_min)
    i = int(np.argmax(vals))
    w, v = W[:, i], V[:, i]
    dlam = np.einsum("i,kij,j->k", w.conj(), model.coef, v) / (w.conj() @ v)
    li = lam[i]
    if kind == "radius":
        grad = np.real(np.conj(li) * dlam) / max(abs(li), 1e-300)
    else:  # −ζ(s), s = ln λ / T: dζ/ds from ζ = −Re s/|s|
        s = np.log(li) / loop.period
        ds = dlam / (li * loop.period)
        a = abs(s)
        dzeta = -(ds.real * a - s.real * np.real(np.conj(s) * ds) / a) / a ** 2
        grad = -dzeta
    return float(vals[i]), grad


def _ascend(loop, delta, bound, kind, omega_min, steps=40):
    val, g = _objective(loop, delta, kind, omega_min)
    step = 0.25 * bound
    for _ in range(steps):
        trial = np.clip(delta + step * np.sign(g) * (np.abs(g) > 0), -bound, bound)
        tv, tg = _objective(loop, trial, kind, omega_min)
        if tv > val:
            delta, val, g = trial, tv, tg
        else:
            step *= 0.5
            if step < 1e-6 * bound:
                break
    return delta, val


def _search(loop, bound: float, kind: str, omega_min: float, starts: int):
    m = loop.n_params
    cand = bound * _corners(m)
    vals = np.array([_objective(loop, d, kind, omega_min)[0] for d in cand])
    best_d, best_v = np.zeros(m), _objective(loop, np.zeros(m), kind, omega_min)[0]
    for i in np.argsort(-vals)[:starts]:
        d, v = _ascend(loop, cand[i].copy(), bound, kind, omega_min)
        if v > best_v:
            best_d, best_v = d, v
    return best_d, best_v


def worst_radius(loop, bound: float, starts: int = 4) -> tuple[np.ndarray, float]:
    """A δ of ``|δ_k| ≤ bound`` with the largest spectral radius found, and that radius."""
    return _search(loop, bound, "radius", 0.0, starts)


def worst_damping(loop, bound: float, omega_min: float = 0.0, starts: int = 4) -> tuple[np.ndarray, float]:
    """A δ of ``|δ_k| ≤ bound`` with the least damping found (modes with ``|s| ≥ omega_min``), and it."""
    d, v = _search(loop, bound, "damping", omega_min, starts)
    return d, -v
