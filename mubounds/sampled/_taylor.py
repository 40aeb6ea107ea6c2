r"""First-order Taylor models of matrix functions of real parameters over a box, with a certified remainder.

A :class:`Taylor` model ``(C, F, R̄)`` over the box ``|δ_k − c_k| ≤ h_k`` stands for every matrix

    ``X(δ) = C + Σ_k (δ_k − c_k) F_k + R(δ)``,   ``|R(δ)_ij| ≤ R̄_ij``  for every δ of the box,

the first-order part exact (the derivative at the centre) and only the remainder bounded. Sums and products
of models are models (the product's second-order terms go into ε), and so is the matrix exponential of an
affine model (:func:`expm_taylor`), which is what a zero-order hold does to a plant whose ``A`` is affine in δ.
Every R̄ is an upper bound in exact arithmetic; the floating-point error of the centre and coefficients is
orders below the margins the tests use (see ``_enclosure``).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import scipy.linalg

__all__ = ["Taylor", "constant", "affine", "expm_taylor", "block"]


@dataclass(frozen=True)
class Taylor:
    """``X(δ) ∈ {C + Σ_k (δ_k − c_k) F_k + R : |R_ij| ≤ rem_ij}`` on the box with half-widths ``h``.

    ``center`` (r, s); ``coef`` (m, r, s); ``h`` (m,); ``rem`` (r, s) ≥ 0, an entrywise bound: entrywise
    bounds pass through the Gershgorin test exactly, where one norm bound would be multiplied by the
    condition of every similarity applied after it."""

    center: np.ndarray
    coef: np.ndarray
    h: np.ndarray
    rem: np.ndarray

    @property
    def spread(self) -> np.ndarray:
        """``Σ_k h_k |F_k| ≥ |Σ_k (δ_k − c_k) F_k|`` entrywise on the box."""
        return np.einsum("k,kij->ij", self.h, np.abs(self.coef))

    def __add__(self, other: "Taylor") -> "Taylor":
        return Taylor(self.center + other.center, self.coef + other.coef, self.h, self.rem + other.rem)

    def __matmul__(self, other: "Taylor") -> "Taylor":
        """``(C₁ + L₁ + R₁)(C₂ + L₂ + R₂) = C₁C₂ + (C₁L₂ + L₁C₂) + [L₁L₂ + R₁(C₂ + L₂ + R₂) + (C₁ + L₁)R₂]``,
        the bracket bounded entrywise by ``A₁A₂ + R̄₁(|C₂| + A₂ + R̄₂) + (|C₁| + A₁)R̄₂`` (``A = Σ h_k|F_k|``)."""
        c1, c2 = self.center, other.center
        coef = np.einsum("ij,kjl->kil", c1, other.coef) + np.einsum("kij,jl->kil", self.coef, c2)
        a1, a2 = self.spread, other.spread
        rem = a1 @ a2 + self.rem @ (np.abs(c2) + a2 + other.rem) + (np.abs(c1) + a1) @ other.rem
        return Taylor(c1 @ c2, coef, self.h, rem)

    def scaled(self, left: np.ndarray | None = None, right: np.ndarray | None = None) -> "Taylor":
        """``L X(δ) R`` for constants ``L``, ``R`` (remainder ``|L| R̄ |R|``)."""
        c, f, r = self.center, self.coef, self.rem
        if left is not None:
            c, f, r = left @ c, left[None] @ f, np.abs(left) @ r
        if right is not None:
            c, f, r = c @ right, f @ right[None], r @ np.abs(right)
        return Taylor(c, f, self.h, r)


def constant(x: np.ndarray, h: np.ndarray) -> Taylor:
    """The constant ``x`` as a model on the box with half-widths ``h``."""
    x = np.asarray(x)
    return Taylor(x, np.zeros((len(h),) + x.shape), np.asarray(h, float), np.zeros(x.shape))


def affine(x0: np.ndarray, xs: np.ndarray, center: np.ndarray, h: np.ndarray) -> Taylor:
    """``X(δ) = X₀ + Σ_k δ_k X_k`` (exact) around the box centre ``center``."""
    xs = np.asarray(xs, float)
    c = np.asarray(x0, float) + np.tensordot(np.asarray(center, float), xs, axes=1)
    return Taylor(c, xs, np.asarray(h, float), np.zeros(c.shape))


def block(rows: list[list[Taylor]]) -> Taylor:
    """The block matrix of models (entrywise remainders side by side)."""
    center = np.block([[t.center for t in row] for row in rows])
    m = rows[0][0].coef.shape[0]
    coef = np.stack([np.block([[t.coef[k] for t in row] for row in rows]) for k in range(m)]) if m else \
        np.zeros((0,) + center.shape)
    rem = np.block([[t.rem for t in row] for row in rows])
    return Taylor(center, coef, rows[0][0].h, rem)


def _eigen_coordinates(x: np.ndarray) -> np.ndarray:
    """A well-conditioned similarity ``S`` making ``S⁻¹XS`` close to normal: the eigenvectors when they are
    well conditioned, else the Schur vectors (always unitary)."""
    try:
        w, v = np.linalg.eig(x)
        v = v / np.linalg.norm(v, axis=0)
        if np.linalg.cond(v) < 1e6:
            return v
    except np.linalg.LinAlgError:
        pass
    return scipy.linalg.schur(x, output="complex")[1]


def expm_taylor(z: Taylor, t: float, left: np.ndarray | None = None, right: np.ndarray | None = None) -> Taylor:
    r"""The model of ``L e^{Z(δ) t} R`` for an affine model ``Z`` (``z.eps == 0``) and constant ``L``, ``R``
    (default identities).

    Centre ``L e^{Z_c t} R``, coefficients ``L L_exp(Z_c t, Z_k t) R`` (Fréchet derivatives). With
    ``Y = Σ_k δ̃_k Z_k`` and the double Duhamel expansion

        ``e^{(X+Y)t} − e^{Xt} − ∫₀ᵗ e^{X(t−s)} Y e^{Xs} ds = ∫₀ᵗ∫₀ˢ e^{X(t−s)} Y e^{X(s−u)} Y e^{(X+Y)u} du ds``,

    in coordinates ``S`` (``X̂ = S⁻¹XS``) where ``‖e^{X̂τ}‖ ≤ e^{μτ}`` with the logarithmic norm
    ``μ = λ_max((X̂ + X̂ᴴ)/2)`` and ``η = Σ_k h_k ‖S⁻¹Z_kS‖₂ ≥ ‖Ŷ‖``:

        ``|(L R(δ) R)_ij| ≤ ‖(LS)_{i,:}‖₂ ‖(S⁻¹R)_{:,j}‖₂ e^{μt} (e^{ηt} − 1 − ηt)``.

    The log-norm in near-normal coordinates is about the largest real part of the eigenvalues, not ``‖X‖``:
    this is what keeps the bound useful for fast stable modes (a 173 rad/s delay at T = 50 ms); folding
    ``L`` and ``R`` in before taking norms keeps a badly scaled outer similarity out of it."""
    if np.any(z.rem):
        raise ValueError("expm_taylor needs an affine (exact) model")
    n = z.center.shape[0]
    left = np.eye(n) if left is None else left
    right = np.eye(n) if right is None else right
    x = z.center * t
    m = z.coef.shape[0]
    if t == 0.0:
        return constant(left @ right, z.h)
    if m == 0 or not np.any(z.h):
        out = left @ scipy.linalg.expm(x) @ right
        return Taylor(out, np.zeros((m,) + out.shape), z.h, np.zeros(out.shape))
    coef = np.empty((m, left.shape[0], right.shape[1]), dtype=np.result_type(left, right, float))
    e = None
    for k in range(m):
        e, lk = scipy.linalg.expm_frechet(x, z.coef[k] * t)
        coef[k] = left @ lk @ right
    s = _eigen_coordinates(x)
    s_inv = np.linalg.inv(s)
    xh = s_inv @ x @ s
    mu = float(np.linalg.eigvalsh((xh + xh.conj().T) / 2).max())
    eta_t = float(np.dot(z.h, np.linalg.norm(s_inv @ (z.coef * t) @ s, 2, axis=(1, 2))))
    rows = np.linalg.norm(left @ s, axis=1)
    cols = np.linalg.norm(s_inv @ right, axis=0)
    return Taylor(left @ e @ right, coef, z.h, np.outer(rows, cols) * (np.exp(mu) * _second_order(eta_t)))


def _second_order(x: float) -> float:
    """An upper bound of ``e^x − 1 − x`` (x ≥ 0) free of cancellation: ``(x²/2) e^x`` for small x
    (``x^n/n! ≤ (x²/2) x^{n−2}/(n−2)!``)."""
    return 0.5 * x * x * float(np.exp(x)) if x < 1e-2 else float(np.expm1(x) - x)
