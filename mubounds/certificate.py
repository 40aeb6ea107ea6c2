r"""Upper-bound certificates: D,G scalings and the eigenvalue test that turns them into a bound.

For ``M`` p×m and a structure with real scalar blocks, Fan, Tits and Doyle (1991) show

.. math::

    \mu_\Delta(M) \le \beta \quad\text{if}\quad
    M^H P_z M + j\,(M^H G - G^H M) - \beta^2 P_w \preceq 0

for some Hermitian ``P_z`` (p×p) and ``P_w`` (m×m), positive definite, block diagonal and commuting with Δ
(``P = D²``; a full block gets ``d_i I`` on both sides, a repeated scalar a full Hermitian ``X_i`` on both
sides), and ``G`` (p×m) zero except for a Hermitian ``G_i`` at the ``(z_i, w_i)`` place of each real scalar
block. With ``G = 0`` this is the classical D-scaling bound ``σ̄(D_z M D_w⁻¹) ≤ β``.

Proof of the inequality (why ``verify`` is enough): if ``(I − MΔ)`` is singular, some ``w ≠ 0`` has
``w = Δ z``, ``z = M w``. For each block ``w_iᴴ P_i w_i ≤ σ̄(Δ_i)² z_iᴴ P_i z_i`` and, for a real ``δ_i``,
``z_iᴴ G_i w_i = δ_i z_iᴴ G_i z_i`` is real so the ``G`` term vanishes; so ``σ̄(Δ) < 1/β`` would give
``wᴴ(LMI)w > 0``. The smallest certified ``β`` for given scalings is therefore the square root of the largest
generalised eigenvalue of the pencil ``(M^H P_z M + j(M^H G − G^H M), P_w)`` — computed here in numpy, never
taken from a solver.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
import scipy.linalg as sla

from .structure import BlockStructure

__all__ = ["ROUND_UP", "Scalings", "identity_scalings", "scalings_from_blocks", "lmi_pencil", "eig_slack",
           "power_of_two_near", "well_scaled", "bound_from_scalings", "lmi_max_eig", "scalings_commute",
           "CertificateCheck", "check_upper_certificate"]

# Relative amount by which a bound from the eigenvalue test is rounded up, to absorb the eigensolver's
# backward error (≈ m·eps·cond); it makes every returned bound pass its own re-check.
ROUND_UP = 1e-9


def _herm(a: np.ndarray) -> np.ndarray:
    return 0.5 * (a + a.conj().T)


@dataclass(frozen=True)
class Scalings:
    r"""D,G scalings of a structure: certificate of ``Mᴴ P_z M + j(Mᴴ G − Gᴴ M) − β² P_w ⪯ 0``.

    ``pz`` (p×p) and ``pw`` (m×m) are ``D_z²`` and ``D_w²``; ``g`` (p×m) is ``None`` for pure D-scaling.
    """

    pz: np.ndarray
    pw: np.ndarray
    g: np.ndarray | None = None

    def dz(self) -> np.ndarray:
        """``D_z = P_z^{1/2}`` (row scaling of M)."""
        return _sqrt_psd(self.pz)

    def dw(self) -> np.ndarray:
        """``D_w = P_w^{1/2}`` (column scaling of M)."""
        return _sqrt_psd(self.pw)

    def normalized(self) -> "Scalings":
        """The same certificate divided by ``λ_max(P_w)`` (the bound is invariant under a positive factor)."""
        s = float(np.max(np.abs(np.diag(self.pw)).real))
        if not np.isfinite(s) or s <= 0:
            return self
        return Scalings(self.pz / s, self.pw / s, None if self.g is None else self.g / s)


def _sqrt_psd(p: np.ndarray) -> np.ndarray:
    w, v = np.linalg.eigh(_herm(p))
    return (v * np.sqrt(np.clip(w, 0.0, None))) @ v.conj().T


def identity_scalings(s: BlockStructure, real_g: bool = False) -> Scalings:
    return Scalings(np.eye(s.p, dtype=complex), np.eye(s.m, dtype=complex),
                    np.zeros((s.p, s.m), dtype=complex) if real_g else None)


def scalings_from_blocks(s: BlockStructure, p_blocks, g_blocks=None) -> Scalings:
    """Assemble ``Scalings`` from per-block parts.

    ``p_blocks[i]`` is a positive scalar ``d_i`` for a full block or an r_i×r_i Hermitian positive definite
    matrix for a repeated scalar; ``g_blocks[i]`` (real blocks only, else ignored) an r_i×r_i Hermitian matrix.
    """
    pz = np.zeros((s.p, s.p), dtype=complex)
    pw = np.zeros((s.m, s.m), dtype=complex)
    g = np.zeros((s.p, s.m), dtype=complex) if g_blocks is not None else None
    for i, b in enumerate(s.blocks):
        zs, ws = s.z_slice(i), s.w_slice(i)
        pb = np.asarray(p_blocks[i], dtype=complex)
        if b.kind == "full":
            d = complex(pb.ravel()[0])
            pz[zs, zs] = d * np.eye(b.cols)
            pw[ws, ws] = d * np.eye(b.rows)
        else:
            pb = pb * np.eye(b.rows) if pb.size == 1 else pb
            pz[zs, zs] = pb
            pw[ws, ws] = pb
            if g is not None and b.is_real and g_blocks[i] is not None:
                gb = np.asarray(g_blocks[i], dtype=complex)
                g[zs, ws] = gb * np.eye(b.rows) if gb.size == 1 else gb
    return Scalings(pz, pw, g)


def lmi_pencil(M: np.ndarray, sc: Scalings) -> tuple[np.ndarray, np.ndarray]:
    r"""The Hermitian pencil ``(A, B) = (Mᴴ P_z M + j(Mᴴ G − Gᴴ M), P_w)`` of the D,G bound."""
    A = M.conj().T @ sc.pz @ M
    if sc.g is not None:
        X = M.conj().T @ sc.g
        A = A + 1j * (X - X.conj().T)
    return _herm(A), _herm(sc.pw)


def _whitened(M: np.ndarray, sc: Scalings) -> np.ndarray:
    """``C = L⁻¹ A L⁻ᴴ`` with ``B = P_w = L Lᴴ``: the bound is ``λ_max(C)^{1/2}``; raises LinAlgError if
    ``P_w`` is not positive definite."""
    A, B = lmi_pencil(M, sc)
    L = np.linalg.cholesky(B)
    Li = sla.solve_triangular(L, np.eye(B.shape[0]), lower=True)
    return _herm(Li @ A @ Li.conj().T)


def eig_slack(C: np.ndarray):
    """Backward-error allowance of the eigenvalue test: a few ulps of ‖C‖ per dimension (a float for one
    m×m matrix, an array for a stack)."""
    m = C.shape[-1]
    out = 64.0 * m * m * np.finfo(float).eps * np.max(np.abs(C), axis=(-2, -1), initial=0.0)
    return float(out) if C.ndim == 2 else out



def power_of_two_near(x: float) -> float:
    """A power of two of the order of ``x > 0`` (1 for 0 or non-finite): dividing by it is exact."""
    if not np.isfinite(x) or x <= 0:
        return 1.0
    return float(np.ldexp(1.0, int(np.frexp(x)[1])))


def well_scaled(M: np.ndarray, sc: Scalings) -> tuple[np.ndarray, Scalings, float]:
    r"""``(M̂, ŝ, f)`` with ``M = f M̂`` and ``(P_z, P_w, G) = q (P̂_z, P̂_w, f Ĝ)``, ``f`` and ``q`` powers of two
    bringing the largest entries of M and P near one. The LMI is homogeneous (``β(M; P, G) = f β(M̂; P̂, Ĝ)``)
    and the divisions are exact, so a test on ``(M̂, ŝ)`` is the test on ``(M, sc)`` without the under- or
    overflow that ``Mᴴ P M`` meets for entries far from one (docs/decisions/0007)."""
    f = power_of_two_near(float(np.max(np.abs(M), initial=0.0)))
    q = power_of_two_near(max(float(np.max(np.abs(sc.pz), initial=0.0)), float(np.max(np.abs(sc.pw), initial=0.0))))
    return M / f, Scalings(sc.pz / q, sc.pw / q, None if sc.g is None else sc.g / (q * f)), f


def bound_from_scalings(M: np.ndarray, sc: Scalings) -> float:
    r"""The smallest ``β`` certified by the scalings: ``β² = λ_max(P_w^{-1/2} A P_w^{-1/2})`` with ``A`` from
    :func:`lmi_pencil`, plus the eigensolver's backward-error allowance, so the bound passes its own
    re-check; computed on :func:`well_scaled` data and rescaled exactly. Returns ``inf`` if ``P_w`` is not
    positive definite (no certificate).
    """
    M, sc, f = well_scaled(M, sc)
    try:
        C = _whitened(M, sc)
        lam = float(np.linalg.eigvalsh(C)[-1])
    except (np.linalg.LinAlgError, ValueError):
        return float("inf")
    if not np.isfinite(lam):
        return float("inf")
    return f * float(np.sqrt(max(lam + eig_slack(C), 0.0))) * (1.0 + ROUND_UP)


def lmi_max_eig(M: np.ndarray, sc: Scalings, beta: float) -> tuple[float, float]:
    """``(λ_max(P_w^{-1/2}(A − β² P_w)P_w^{-1/2}) / β², allowance / β²)`` on :func:`well_scaled` data: the LMI
    residual relative to β² (≤ 0 when β is certified) and the rounding allowance of that eigenvalue
    computation, both scale-free."""
    M, sc, f = well_scaled(M, sc)
    b2 = (beta / f) ** 2
    C = _whitened(M, sc)
    if not b2 > 0:
        return float(np.linalg.eigvalsh(C)[-1]) - b2, eig_slack(C)
    return (float(np.linalg.eigvalsh(C)[-1]) - b2) / b2, eig_slack(C) / b2


def scalings_commute(s: BlockStructure, sc: Scalings, tol: float = 1e-8) -> tuple[bool, str]:
    """Check that the scalings have the structure the theorem needs; return ``(ok, reason)``."""
    p, m = s.p, s.m
    if sc.pz.shape != (p, p) or sc.pw.shape != (m, m):
        return False, f"scalings have shapes {sc.pz.shape}, {sc.pw.shape}; need {(p, p)}, {(m, m)}"
    scale = max(float(np.max(np.abs(sc.pz))), float(np.max(np.abs(sc.pw))), 1e-300)
    for name, P in (("P_z", sc.pz), ("P_w", sc.pw)):
        if np.max(np.abs(P - P.conj().T)) > tol * scale:
            return False, f"{name} is not Hermitian"
    mask_z = np.zeros((p, p), bool)
    mask_w = np.zeros((m, m), bool)
    mask_g = np.zeros((p, m), bool)
    for i, b in enumerate(s.blocks):
        zs, ws = s.z_slice(i), s.w_slice(i)
        mask_z[zs, zs] = True
        mask_w[ws, ws] = True
        Pz, Pw = sc.pz[zs, zs], sc.pw[ws, ws]
        if b.kind == "full":
            d = Pz[0, 0].real
            if (np.max(np.abs(Pz - d * np.eye(b.cols))) > tol * scale
                    or np.max(np.abs(Pw - d * np.eye(b.rows))) > tol * scale):
                return False, f"block {i} (full) needs d·I with the same d on both sides"
        else:
            if np.max(np.abs(Pz - Pw)) > tol * scale:
                return False, f"block {i} (repeated scalar) needs the same scaling on both sides"
            if b.is_real and sc.g is not None:
                mask_g[zs, ws] = True
                Gi = sc.g[zs, ws]
                if np.max(np.abs(Gi - Gi.conj().T)) > tol * max(1.0, float(np.max(np.abs(Gi)))):
                    return False, f"block {i}: G must be Hermitian"
    if np.max(np.abs(sc.pz[~mask_z]), initial=0.0) > tol * scale:
        return False, "P_z is not block diagonal"
    if np.max(np.abs(sc.pw[~mask_w]), initial=0.0) > tol * scale:
        return False, "P_w is not block diagonal"
    if sc.g is not None and np.max(np.abs(sc.g[~mask_g]), initial=0.0) > tol * max(1.0, float(np.max(np.abs(sc.g)))):
        return False, "G is nonzero outside the real scalar blocks"
    if np.linalg.eigvalsh(_herm(sc.pw))[0] <= 0 or np.linalg.eigvalsh(_herm(sc.pz))[0] <= 0:
        return False, "P_z and P_w must be positive definite"
    return True, ""


@dataclass(frozen=True)
class CertificateCheck:
    """Outcome of re-checking an upper bound from its scalings."""

    ok: bool
    structure_ok: bool
    max_eig: float
    recomputed: float
    reason: str = field(default="")

    def __bool__(self) -> bool:
        return self.ok


def check_upper_certificate(M: np.ndarray, s: BlockStructure, sc: Scalings, beta: float,
                            tol: float = 1e-7) -> CertificateCheck:
    r"""Independent re-check: scalings structured, ``P_w ≻ 0`` and
    ``λ_max(P_w^{-1/2}(Mᴴ P_z M + j(Mᴴ G − Gᴴ M) − β² P_w)P_w^{-1/2}) ≤ tol·β² + ε``, ε the rounding
    allowance of the eigenvalue computation (a few ulps of the whitened matrix's norm), evaluated on
    :func:`well_scaled` data (``max_eig`` is the residual relative to β²)."""
    ok_s, why = scalings_commute(s, sc)
    if not ok_s:
        return CertificateCheck(False, False, float("nan"), float("nan"), why)
    try:
        ev, slack = lmi_max_eig(M, sc, beta)
    except np.linalg.LinAlgError:
        return CertificateCheck(False, True, float("nan"), float("nan"), "P_w is not positive definite")
    rec = bound_from_scalings(M, sc)
    # The residual is relative to β² (P_w-normalised, scale-free); allow the eigensolver's rounding.
    ok = bool(ev <= (tol if beta > 0 else 0.0) + slack)
    return CertificateCheck(ok, True, ev, rec, "" if ok else f"LMI residual {ev:.3g} > 0 at β = {beta:.6g}")
