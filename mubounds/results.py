"""Result objects: frozen dataclasses that carry their certificates and can re-check them."""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Generic, Sequence, TypeVar

import numpy as np
import scipy.linalg as sla

from .balancing import block_norm_matrix, osborne_d_rebalanced
from .certificate import CertificateCheck, Scalings, check_upper_certificate
from .duality import G_RESIDUAL_MAX, dual_value
from .structure import BlockStructure

__all__ = ["GAP_ROUNDING", "certified_gap", "UpperBound", "LowerCheck", "LowerBound", "check_lower_witness",
           "check_lower_bound", "WitnessCheck", "balance", "balanced", "witness_eigen", "check_singular_witness",
           "T", "BoundStack", "stack"]

_EPS = np.finfo(float).eps


# β_dual above the bound by more than this (relative) contradicts weak duality: rounding of the eigenvalue
# test and of the dual's traces, both ~1e-15 relative in the well-scaled coordinates they are computed in.
GAP_ROUNDING = 1e-10


def certified_gap(M: np.ndarray, s: BlockStructure, W: np.ndarray | None, value: float) -> float | None:
    """``1 − β_dual(W)/value`` from M and the dual certificate W alone (not clipped: ``−1e-12`` means the
    bound and its certificate agree to rounding); ``None`` without one, when W is not G-orthogonal to
    rounding, or when ``β_dual`` exceeds the bound by more than rounding (weak duality says it cannot:
    such a W certifies nothing)."""
    if W is None or value <= 0:
        return None
    db = dual_value(M, s, W)
    if db is None or db.g_residual > G_RESIDUAL_MAX:
        return None
    gap = 1.0 - db.value / value
    return gap if gap >= -GAP_ROUNDING else None


@dataclass(frozen=True)
class UpperBound:
    r"""A certified upper bound ``μ_Δ(M) ≤ value``.

    ``scalings`` satisfy ``Mᴴ P_z M + j(Mᴴ G − Gᴴ M) − value² P_w ⪯ 0``; ``value`` was recomputed from them
    by an eigenvalue test, never copied from a solver. ``method`` names what produced the scalings
    (``"lmi"``, ``"osborne"``, ``"perron"``), ``fallback`` says why a weaker method's bound was returned
    (``None`` when the requested method succeeded), ``iterations`` counts SDP solves (or balancing sweeps).
    ``gap``, when not ``None``, is certified by ``dual`` (m×m, ``W ⪰ 0``, :mod:`mubounds.duality`):
    ``value·(1 − gap) = β_dual(W)`` is a lower bound on the best bound any D,G scalings give, so the bound is
    within ``gap`` of the LMI optimum; :meth:`check_gap` recomputes it from ``W`` and ``M``.
    """

    value: float
    scalings: Scalings
    method: str
    structure: BlockStructure
    matrix: np.ndarray = field(repr=False)
    certified: bool = True
    fallback: str | None = None
    iterations: int = 0
    solver_status: str = ""
    gap: float | None = None
    dual: np.ndarray | None = field(default=None, repr=False)
    backend: str = ""  # what solved the LMI: "structured", "clarabel", "cvxpy", … ("" for balancing bounds)

    def verify(self, tol: float = 1e-7) -> CertificateCheck:
        """Re-check the certificate from the scalings alone (structure, ``P_w ≻ 0``, LMI eigenvalue test)."""
        return check_upper_certificate(self.matrix, self.structure, self.scalings, self.value, tol)

    def check_gap(self) -> float | None:
        """The gap recomputed from the dual certificate ``dual`` and ``M`` (see :func:`certified_gap`)."""
        return certified_gap(self.matrix, self.structure, self.dual, self.value)

    @property
    def dz(self) -> np.ndarray:
        return self.scalings.dz()

    @property
    def dw(self) -> np.ndarray:
        return self.scalings.dw()


@dataclass(frozen=True)
class LowerCheck:
    """Outcome of re-checking a lower bound from its Δ."""

    ok: bool
    structured: bool
    block_norm_error: float
    singularity: float
    reason: str = ""

    def __bool__(self) -> bool:
        return self.ok


@dataclass(frozen=True)
class LowerBound:
    r"""A lower bound ``μ_Δ(M) ≥ value`` with its witness: a structured ``delta`` (m×p), every block of
    ``σ̄(Δ_i) ≤ 1/value`` (= for the blocks that matter), and ``I − M Δ`` singular.

    ``value == 0`` means no destabilising Δ was found (``delta`` is then zero). ``singularity`` is
    ``σ_min(I − MΔ)`` as checked when the result was made. :meth:`verify` re-runs both tests of
    :func:`check_lower_bound`.
    """

    value: float
    delta: np.ndarray
    method: str
    structure: BlockStructure
    matrix: np.ndarray = field(repr=False)
    iterations: int = 0
    singularity: float = 0.0
    note: str = ""

    def verify(self, tol: float = 1e-6) -> LowerCheck:
        """Re-check (:func:`check_lower_bound`): Δ structured, ``max_i σ̄(Δ_i) ≤ 1/value``, ``σ_min(I − MΔ) ≤
        tol`` (relative) and ``MΔ`` has a well-conditioned eigenvalue 1 on the balanced problem."""
        return check_lower_bound(self.matrix, self.structure, self.delta, self.value, tol)


def check_lower_bound(M: np.ndarray, s: BlockStructure, delta: np.ndarray, value: float,
                      tol: float = 1e-6, scale=None) -> LowerCheck:
    r"""The check every lower bound of the package passes: the residual test of :func:`check_lower_witness`
    (``σ_min(I − ΔM) ≤ tol·(1 + ‖M‖‖Δ‖)``, scale-free under ``M → cM, Δ → Δ/c``) *and* the eigenvalue test of
    :func:`check_singular_witness` (``MΔ`` has an eigenvalue within ``tol`` of 1 whose rounding error bound is
    below ``tol``, on ``M`` balanced by the structure's own D-scalings). The first alone is vacuous once
    ``‖M‖‖Δ‖ ≳ 1/tol`` (a tiny ``value`` with a huge Δ: any ``σ_min ≲ 1`` passes); the second catches that."""
    chk = check_lower_witness(M, s, delta, value, tol)
    if not chk or value == 0.0:
        return chk
    sing = _eigen_singular(M, s, delta, tol, scale)     # structure and norms are checked above, once
    if sing:
        return chk
    return LowerCheck(False, chk.structured, chk.block_norm_error, chk.singularity, sing.reason)


def _structure_and_norm(s: BlockStructure, delta: np.ndarray, value: float) -> tuple[bool, float]:
    """``(structured, err)``: Δ has the block structure (and finite entries), ``err = max_i σ̄(Δ_i)·value − 1``."""
    delta = np.asarray(delta)
    structured = bool(np.all(np.isfinite(delta))) and s.contains(delta, tol=1e-8)
    return structured, float(np.max(s.block_norms(delta)) * value - 1.0)


def check_lower_witness(M: np.ndarray, s: BlockStructure, delta: np.ndarray, value: float,
                        tol: float = 1e-6) -> LowerCheck:
    """``value`` is a valid μ lower bound when Δ is structured, ``max_i σ̄(Δ_i) ≤ 1/value`` and I − MΔ is
    singular; tolerances are relative to the size of the terms."""
    if value == 0.0:
        return LowerCheck(True, True, 0.0, float("nan"), "")
    if not np.isfinite(value) or value < 0:
        return LowerCheck(False, False, float("nan"), float("nan"), f"invalid value {value!r}")
    structured, err = _structure_and_norm(s, delta, value)
    norms = s.block_norms(delta)
    sing = float(np.linalg.svd(np.eye(s.m) - delta @ M, compute_uv=False)[-1])
    scale = 1.0 + float(np.linalg.norm(M, 2) * np.max(norms))
    ok = structured and err <= tol and sing <= tol * scale
    reason = "" if ok else (
        "Δ does not have the block structure" if not structured
        else f"max block norm·value − 1 = {err:.3g}" if err > tol
        else f"σ_min(I − MΔ) = {sing:.3g} is not zero")
    return LowerCheck(ok, structured, err, sing, reason)


@dataclass(frozen=True)
class WitnessCheck:
    ok: bool
    distance: float = np.nan      # |λ − 1| for the eigenvalue λ of MΔ nearest 1
    error: float = np.nan         # its first-order rounding error bound
    reason: str = ""

    def __bool__(self) -> bool:
        return self.ok


def balance(M: np.ndarray, s: BlockStructure) -> tuple[np.ndarray, np.ndarray]:
    """``(d_z, d_w)``: the diagonals of ``D_z`` (p,) and ``D_w`` (m,) balancing ``M`` (one ``d_i`` per block,
    which commutes with every structured Δ)."""
    N = block_norm_matrix(np.asarray(M), s)
    with np.errstate(all="ignore"):
        d, _ = osborne_d_rebalanced(N)
    d = np.asarray(d, float)
    if not np.all(np.isfinite(d)) or np.any(d <= 0):
        d = np.ones(len(s))
    return d[s.z_block], d[s.w_block]


def balanced(M: np.ndarray, scale) -> np.ndarray:
    """``D_z M D_w^{-1}``."""
    dz, dw = scale
    return dz[:, None] * np.asarray(M) / dw[None, :]


def witness_eigen(A: np.ndarray):
    """Eigenvalues of ``A`` with their first-order rounding error bounds ``p·ε·‖A‖_F·κ(λ)``."""
    try:
        w, vl, vr = sla.eig(A, left=True, right=True)
    except (np.linalg.LinAlgError, ValueError):
        return None
    if not np.all(np.isfinite(w)):
        return None
    nrm = float(np.linalg.norm(A))
    with np.errstate(all="ignore"):
        yx = np.abs(np.sum(vl.conj() * vr, axis=0))
        kappa = np.linalg.norm(vl, axis=0) * np.linalg.norm(vr, axis=0) / yx
    kappa = np.where(np.isfinite(kappa), kappa, np.inf)
    return w, A.shape[0] * _EPS * nrm * kappa


def check_singular_witness(M: np.ndarray, s: BlockStructure, delta: np.ndarray, value: float,
                           tol: float = 1e-6, scale=None) -> WitnessCheck:
    """``value`` is a valid lower bound of ``μ_Δ(M)`` from ``delta``: structured, ``max_i σ̄(Δ_i)·value ≤ 1 + tol``
    and ``I − MΔ`` singular in the scale-free sense of the module docstring. ``value = 0`` always checks."""
    if value == 0.0:
        return WitnessCheck(True, reason="")
    if not np.isfinite(value) or value < 0:
        return WitnessCheck(False, reason=f"invalid value {value!r}")
    structured, err = _structure_and_norm(s, delta, value)
    if not structured:
        return WitnessCheck(False, reason="Δ does not have the block structure")
    if err > tol:
        return WitnessCheck(False, reason=f"max block norm·value − 1 = {err:.3g}")
    return _eigen_singular(M, s, delta, tol, scale)


def _eigen_singular(M: np.ndarray, s: BlockStructure, delta: np.ndarray, tol: float, scale=None) -> WitnessCheck:
    """The scale-free singularity test: ``MΔ``, on ``M`` balanced by the structure's D-scalings, has an
    eigenvalue within ``tol`` of 1 whose first-order rounding error bound is below ``tol``."""
    delta = np.asarray(delta)
    scale = balance(M, s) if scale is None else scale
    eig = witness_eigen(balanced(M, scale) @ delta)
    if eig is None:
        return WitnessCheck(False, reason="the eigenvalues of MΔ could not be computed")
    w, bound = eig
    j = int(np.argmin(np.abs(w - 1.0)))
    dist, e = float(abs(w[j] - 1.0)), float(bound[j])
    ok = dist <= tol and e <= tol
    reason = "" if ok else (f"MΔ has no eigenvalue at 1 (nearest {complex(w[j]):.6g}): I − MΔ is not singular"
                            if dist > tol else f"the eigenvalue 1 of MΔ is ill-conditioned (error bound {e:.3g})")
    return WitnessCheck(ok, dist, e, reason)


T = TypeVar("T", UpperBound, LowerBound)


@dataclass(frozen=True)
class BoundStack(Generic[T]):
    """Per-frequency-point results of a stack (nw, p, m): ``value`` is the array of bounds, ``points`` the
    individual results (each with its own certificate)."""

    points: tuple

    @property
    def value(self) -> np.ndarray:
        return np.array([pt.value for pt in self.points], dtype=float)

    @property
    def fallback(self) -> list:
        """Per point: ``None`` or the reason a fallback bound was returned (upper bounds only)."""
        return [getattr(pt, "fallback", None) for pt in self.points]

    @property
    def fallback_points(self) -> np.ndarray:
        return np.array([i for i, f in enumerate(self.fallback) if f], dtype=int)

    @property
    def delta(self) -> np.ndarray:
        """(nw, m, p) worst-case perturbations (lower bounds only)."""
        return np.array([pt.delta for pt in self.points])

    def verify(self, tol: float | None = None) -> bool:
        return all(bool(pt.verify() if tol is None else pt.verify(tol)) for pt in self.points)

    def __len__(self) -> int:
        return len(self.points)

    def __getitem__(self, i) -> T:
        return self.points[i]

    def __iter__(self):
        return iter(self.points)


def stack(points: Sequence[T]) -> BoundStack[T]:
    return BoundStack(tuple(points))
