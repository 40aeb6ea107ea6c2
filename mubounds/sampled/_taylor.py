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

__all__ = ["Sandwich", "Taylor", "constant", "affine", "expm_taylor", "block"]


@dataclass(frozen=True)
class Sandwich:
    """A remainder ``P R̂ Q`` with ``‖R̂‖₂ ≤ r``: kept factored so constants multiplied on either side keep
    their cancellations (``|(P R̂ Q)_ij| ≤ ‖P_{i,:}‖₂ r ‖Q_{:,j}‖₂``)."""

    p: np.ndarray
    q: np.ndarray
    r: float
    rows: np.ndarray | None = None   # a second valid row factor: |(P R̂ Q)_ij| ≤ rows_i ‖Q_{:,j}‖ too

    def row_bound(self) -> np.ndarray:
        """``b_i`` with ``|(P R̂ Q)_ij| ≤ b_i ‖Q_{:,j}‖₂``; kept under right multiplication of Q only."""
        b = np.linalg.norm(self.p, axis=1) * self.r
        return b if self.rows is None else np.minimum(b, self.rows)

    def right(self, c: np.ndarray) -> "Sandwich":
        return Sandwich(self.p, self.q @ c, self.r, self.rows)

    def left(self, c: np.ndarray) -> "Sandwich":
        return Sandwich(c @ self.p, self.q, self.r)

    def bound(self) -> np.ndarray:
        return np.outer(self.row_bound(), np.linalg.norm(self.q, axis=0))


@dataclass(frozen=True)
class Taylor:
    """``X(δ) ∈ {C + Σ_k (δ_k − c_k) F_k + R + Σ_s P_s R̂_s Q_s : |R_ij| ≤ rem_ij, ‖R̂_s‖ ≤ r_s}`` on the box
    with half-widths ``h``.

    ``center`` (r, s); ``coef`` (m, r, s); ``h`` (m,); ``rem`` (r, s) ≥ 0, an entrywise bound; ``sandwiches``:
    factored remainders (:class:`Sandwich`). Entrywise bounds pass through the Gershgorin test exactly, where one
    norm bound would be multiplied by the condition of every similarity applied after it."""

    center: np.ndarray
    coef: np.ndarray
    h: np.ndarray
    rem: np.ndarray
    sandwiches: tuple = ()

    @property
    def spread(self) -> np.ndarray:
        """``Σ_k h_k |F_k| ≥ |Σ_k (δ_k − c_k) F_k|`` entrywise on the box."""
        return np.einsum("k,kij->ij", self.h, np.abs(self.coef))

    @property
    def remainder(self) -> np.ndarray:
        """Entrywise bound of the whole remainder."""
        out = self.rem
        for sw in self.sandwiches:
            out = out + sw.bound()
        return out

    def __add__(self, other: "Taylor") -> "Taylor":
        return Taylor(self.center + other.center, self.coef + other.coef, self.h, self.rem + other.rem,
                      self.sandwiches + other.sandwiches)

    def __matmul__(self, other: "Taylor") -> "Taylor":
        r"""``(C₁ + L₁ + R₁)(C₂ + L₂ + R₂) = C₁C₂ + (C₁L₂ + L₁C₂) + [L₁L₂ + R₁(C₂ + L₂ + R₂) + (C₁ + L₁)R₂]``.

        In the bracket ``L₁L₂ = Σ_{kl} δ̃_kδ̃_l F₁ₖF₂ₗ`` is bounded pair by pair (``Σ h_k h_l |F₁ₖF₂ₗ|``), a
        sandwich ``P R̂ Q`` of ``R₁`` becomes ``P R̂ (QC₂)`` and one of ``R₂`` becomes ``(C₁P) R̂ Q`` (exact), and
        the rest is bounded entrywise (``A = Σ h_k|F_k|``, ``R̄`` the entrywise remainders)."""
        c1, c2 = self.center, other.center
        f1, f2 = self.coef, other.coef
        coef = np.einsum("ij,kjl->kil", c1, f2) + np.einsum("kij,jl->kil", f1, c2)
        h = self.h
        a1, a2 = self.spread, other.spread
        if f1.shape[0]:
            pairs = np.abs(np.einsum("kij,ljm->klim", f1, f2))
            rem = np.einsum("k,l,klim->im", h, h, pairs)
        else:
            rem = np.zeros((c1.shape[0], c2.shape[1]))
        r2 = other.remainder
        rem = rem + self.rem @ (np.abs(c2) + a2 + r2) + (np.abs(c1) + a1) @ other.rem
        sws = []
        for sw in self.sandwiches:                                  # P R̂ Q (C₂ + L₂ + R₂)
            sws.append(sw.right(c2))
            pn = sw.row_bound()
            lin = np.einsum("k,kj->j", h, np.linalg.norm(sw.q[None] @ f2, axis=1)) if f2.shape[0] else 0.0
            rem = rem + np.outer(pn, lin + np.linalg.norm(np.abs(sw.q) @ r2, axis=0))
        for sw in other.sandwiches:                                 # (C₁ + L₁ + R₁) P R̂ Q
            sws.append(sw.left(c1))
            qn = np.linalg.norm(sw.q, axis=0) * sw.r
            lin = np.einsum("k,ki->i", h, np.linalg.norm(f1 @ sw.p[None], axis=2)) if f1.shape[0] else 0.0
            rem = rem + np.outer(lin, qn)                          # R₁·P R̂ Q is in self.rem @ r2 above
        return Taylor(c1 @ c2, coef, h, rem, tuple(sws))

    def scaled(self, left: np.ndarray | None = None, right: np.ndarray | None = None) -> "Taylor":
        """``L X(δ) R`` for constants ``L``, ``R`` (remainder ``|L| R̄ |R|``, sandwiches ``(LP) R̂ (QR)``)."""
        c, f, r, sws = self.center, self.coef, self.rem, self.sandwiches
        if left is not None:
            c, f, r = left @ c, left[None] @ f, np.abs(left) @ r
            sws = tuple(s.left(left) for s in sws)
        if right is not None:
            c, f, r = c @ right, f @ right[None], r @ np.abs(right)
            sws = tuple(s.right(right) for s in sws)
        return Taylor(c, f, self.h, r, sws)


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
    """The block matrix of models (entrywise remainders side by side; a block's sandwich padded with zero
    rows and columns)."""
    center = np.block([[t.center for t in row] for row in rows])
    m = rows[0][0].coef.shape[0]
    coef = np.stack([np.block([[t.coef[k] for t in row] for row in rows]) for k in range(m)]) if m else \
        np.zeros((0,) + center.shape)
    rem = np.block([[t.rem for t in row] for row in rows])
    sws, r0 = [], 0
    for row in rows:
        c0 = 0
        nr = row[0].center.shape[0]
        for t in row:
            nc = t.center.shape[1]
            for sw in t.sandwiches:
                p = np.zeros((center.shape[0], sw.p.shape[1]), dtype=sw.p.dtype)
                q = np.zeros((sw.q.shape[0], center.shape[1]), dtype=sw.q.dtype)
                p[r0:r0 + nr], q[:, c0:c0 + nc] = sw.p, sw.q
                pad = None if sw.rows is None else np.concatenate(
                    [np.zeros(r0), sw.rows, np.zeros(center.shape[0] - r0 - nr)])
                sws.append(Sandwich(p, q, sw.r, pad))
            c0 += nc
        r0 += nr
    return Taylor(center, coef, rows[0][0].h, rem, tuple(sws))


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


def expm_taylor(z: Taylor, t: float, left: np.ndarray | None = None, right: np.ndarray | None = None,
                factors: tuple | None = None) -> Taylor:
    r"""The model of ``L e^{Z(δ) t} R`` for an affine model ``Z`` (no remainder) and constant ``L``, ``R``
    (default identities).

    Centre ``L e^{Z_c t} R``, coefficients ``L L_exp(Z_c t, Z_k t) R`` (Fréchet derivatives). With
    ``Y = Σ_k δ̃_k Z_k`` and the double Duhamel expansion

        ``e^{(X+Y)t} − e^{Xt} − ∫₀ᵗ e^{X(t−s)} Y e^{Xs} ds = ∫₀ᵗ∫₀ˢ e^{X(t−s)} Y e^{X(s−u)} Y e^{(X+Y)u} du ds``,

    in coordinates ``S`` (``X̂ = S⁻¹XS``) where ``‖e^{X̂τ}‖ ≤ e^{μτ}`` with the logarithmic norm
    ``μ = λ_max((X̂ + X̂ᴴ)/2)`` and ``η = Σ_k h_k ‖S⁻¹Z_kS‖₂ ≥ ‖Ŷ‖``:

        ``|(L R(δ) R)_ij| ≤ ‖(LS)_{i,:}‖₂ ‖(S⁻¹R)_{:,j}‖₂ e^{μt} (e^{ηt} − 1 − ηt)``.

    The log-norm in near-normal coordinates is about the largest real part of the eigenvalues, not ``‖X‖``:
    this is what keeps the bound useful for fast stable modes (a 173 rad/s delay at T = 50 ms); folding
    ``L`` and ``R`` in before taking norms keeps a badly scaled outer similarity out of it.

    With ``factors = (U, W, reps)``, ``Z_k = U_k W_k`` (the columns/rows of parameter k, repeated ``reps[k]``
    times), ``Y t = U Δ̃ W t`` and the middle of the double integral is ``U Δ̃ G(σ) Δ̃ W`` with
    ``G(σ) = W e^{Xσ t} U`` the parameter channel's own response; :func:`_structured_rows` bounds each row
    of ``L R`` through ``L e^{Xσ} U`` — the rows a Gershgorin disc reads — instead of ``‖(LS)_i‖ ‖S⁻¹UH‖``:
    far smaller for a mode the parameters hardly move."""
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
    r = float(np.exp(mu) * _second_order(eta_t))
    rows = None if factors is None else _structured_rows(x, t, left, s, s_inv, mu, eta_t, z.h, *factors)
    out = left @ e @ right
    return Taylor(out, coef, z.h, np.zeros(out.shape), (Sandwich(left @ s, s_inv @ right, r, rows),))


def _structured_rows(x, t, left, s, s_inv, mu, eta_t, h, u, w, reps) -> np.ndarray:
    r"""Row factors of the remainder from the parameter channel's structure (see :func:`expm_taylor`):
    ``|(L R Rr)_ij| ≤ b_i ‖(S⁻¹Rr)_{:,j}‖`` with ``b_i = t² a_i γ ‖HWS‖ e^{max(μ+η, 0)}/2``,
    ``a_i ≥ sup_σ ‖(L e^{Xσ} U H)_{i,:}‖`` and ``γ ≥ sup_σ ‖W e^{Xσ} U‖`` (64 samples of σ ∈ [0, 1] plus
    their Lipschitz constants, ``‖e^{Xσ}‖ ≤ ‖S‖‖S⁻¹‖e^{max(μ,0)}`` in the original coordinates avoided by
    working through S)."""
    hh = np.repeat(np.asarray(h, float), reps)
    uh = u * hh[None, :]
    n_samples = 64
    sig = (np.arange(n_samples) + 0.5) / n_samples
    grow = float(np.exp(max(mu, 0.0)))
    a = np.zeros(left.shape[0])
    g = 0.0
    for si in sig:
        e = scipy.linalg.expm(x * si)
        a = np.maximum(a, np.linalg.norm(left @ e @ uh, axis=1))
        g = max(g, float(np.linalg.norm(w @ e @ u, 2)))
    siu, siuh = s_inv @ u, s_inv @ uh
    a = a + np.linalg.norm(left @ x @ s, axis=1) * grow * float(np.linalg.norm(siuh, 2)) / (2 * n_samples)
    gamma = g + float(np.linalg.norm(w @ x @ s, 2) * np.linalg.norm(siu, 2)) * grow / (2 * n_samples)
    hws = float(np.linalg.norm(hh[:, None] * w @ s, 2))
    return a * (t * t * gamma * hws * float(np.exp(max(mu + eta_t, 0.0))) / 2)


def _second_order(x: float) -> float:
    """An upper bound of ``e^x − 1 − x`` (x ≥ 0) free of cancellation: ``(x²/2) e^x`` for small x
    (``x^n/n! ≤ (x²/2) x^{n−2}/(n−2)!``)."""
    return 0.5 * x * x * float(np.exp(x)) if x < 1e-2 else float(np.expm1(x) - x)
