r"""One Dinkelbach step of the D,G bound as a small SDP, and the two ways we solve it.

In coordinates scaled by the current scalings (so the current point is ``P̃ = I``) and normalised by the
current bound ``β_k`` (so the current generalised eigenvalue is 1), the step is

.. math::

    \min_{x,\lambda}\ \lambda \quad\text{s.t.}\quad \sum_k x_k \hat F_k \preceq \lambda I,\qquad
    \langle Z, \tilde P_w\rangle = \operatorname{tr} Z,\qquad c^{-1} I \preceq \tilde P \preceq c I,\qquad
    |\hat g| \le g_{\max},

with ``Σ x_k F̂_k = M̂ᴴ P̃_z M̂ + j(M̂ᴴ Ĝ − Ĝᴴ M̂) − P̃_w`` (see :mod:`._lmi_model`). ``λ* < 0`` means the
new scalings certify a bound below ``β_k``. The box ``c`` keeps each step well conditioned
(docs/decisions/0003) and, since ``P̃ ⪯ c I``, guarantees the new bound ``β² ≤ β_k²(1 + λ*/c)``. The
equality fixes the scale of the homogeneous scalings: with ``Z`` the previous step's multiplier (``Z = I``
at the first step, i.e. ``tr P̃_w = m``) it is the pencil problem's own optimality condition, so the step
does not spend its box on a common factor.

Backends: ``"clarabel"`` assembles Clarabel's conic form directly (fastest); ``"cvxpy"`` is the same problem
modelled once in cvxpy with Parameters (compiled once per structure, re-solved with new data), the
reference implementation. Any failure, including Clarabel's Rust panic (``pyo3_runtime.PanicException``,
a ``BaseException``), is turned into :class:`SdpFailure`.
"""

from __future__ import annotations

import warnings
from dataclasses import dataclass
from functools import lru_cache

import numpy as np
import scipy.sparse as sp

from ._lmi_model import LmiModel, real_symmetric_stack, svec

__all__ = ["SdpFailure", "StepResult", "solve_step_clarabel", "solve_step"]



class SdpFailure(RuntimeError):
    """The step SDP could not be solved (exception, panic or a status without a usable point)."""


@dataclass(frozen=True)
class StepResult:
    x: np.ndarray
    lam: float
    status: str
    dual: np.ndarray | None = None  # the LMI's multiplier (m×m Hermitian, step coordinates), when known


def _hermitian_from_svec(z: np.ndarray, m2: int) -> np.ndarray:
    """The complex m×m Hermitian matrix behind a real 2m×2m symmetric one given by its svec."""
    from ._lmi_model import svec_indices

    i, j, w = svec_indices(m2)
    R = np.zeros((m2, m2))
    R[i, j] = z / w
    R[j, i] = z / w
    m = m2 // 2
    return 0.5 * (R[:m, :m] + R[m:, m:]) + 0.5j * (R[m:, :m] - R[:m, m:])


def _reraise_control_flow(exc: BaseException) -> None:
    if isinstance(exc, (KeyboardInterrupt, SystemExit, GeneratorExit)):
        raise exc


def _assemble_clarabel(model: LmiModel, Fsym: np.ndarray, gmax: float, box: float, norm):
    """Clarabel data ``(P, q, A, b, cones)`` of the step SDP; variables ``[x (n), λ]``."""
    import clarabel

    P_LO, P_HI = 1.0 / box, box
    n, m2 = model.n, Fsym.shape[-1]
    nv = n + 1
    rows_A, rows_b, cones = [], [], []
    # normalisation a·x = c (zero cone)
    a = np.zeros(nv)
    a[:n] = norm[0]
    rows_A.append(a[None])
    rows_b.append([float(norm[1])])
    cones.append(clarabel.ZeroConeT(1))
    # boxes (nonnegative cone)
    lin = []
    for k in model.box_index:
        e = np.zeros(nv)
        e[k] = -1.0
        lin.append((e, -P_LO))
        lin.append((-e, P_HI))
    for k in model.g_index:
        e = np.zeros(nv)
        e[k] = 1.0
        lin.append((e, gmax))
        lin.append((-e, gmax))
    if lin:
        rows_A.append(np.array([e for e, _ in lin]))
        rows_b.append([v for _, v in lin])
        cones.append(clarabel.NonnegativeConeT(len(lin)))
    # positivity boxes of repeated-scalar blocks (small PSD cones)
    for i in model.herm_blocks:
        idx, basis = model.herm_block_basis(i)
        r2 = basis[0].shape[0]
        S = svec(np.array(basis))  # (len(idx), svec)
        eye = svec(np.eye(r2))
        lo = np.zeros((S.shape[1], nv))
        lo[:, idx] = -S.T
        rows_A.append(lo)
        rows_b.append(-P_LO * eye)
        cones.append(clarabel.PSDTriangleConeT(r2))
        hi = np.zeros((S.shape[1], nv))
        hi[:, idx] = S.T
        rows_A.append(hi)
        rows_b.append(P_HI * eye)
        cones.append(clarabel.PSDTriangleConeT(r2))
    # the LMI:  λ I − Σ x_k F_k ⪰ 0
    SF = svec(Fsym)  # (n, t)
    main = np.zeros((SF.shape[1], nv))
    main[:, :n] = SF.T
    main[:, n] = -svec(np.eye(m2))
    rows_A.append(main)
    rows_b.append(np.zeros(SF.shape[1]))
    cones.append(clarabel.PSDTriangleConeT(m2))
    A = sp.csc_matrix(np.vstack(rows_A))
    b = np.concatenate([np.asarray(r, float).ravel() for r in rows_b])
    q = np.zeros(nv)
    q[n] = 1.0
    P = sp.csc_matrix((nv, nv))
    return P, q, A, b, cones


def _clarabel_settings(tol: float, time_limit: float = np.inf):
    import clarabel

    st = clarabel.DefaultSettings()
    st.verbose = False
    st.tol_gap_abs = tol
    st.tol_gap_rel = tol
    st.tol_feas = tol
    st.presolve_enable = False
    st.chordal_decomposition_enable = False
    # the step is already scaled by the current D: Clarabel's equilibration only hurts (docs/decisions/0004)
    st.equilibrate_enable = False
    st.max_iter = 200
    if np.isfinite(time_limit):
        st.time_limit = max(float(time_limit), 1e-3)  # the caller's deadline: a large SDP step can take seconds
    # the PSD cone's dense KKT block suits faer's supernodal LDL (docs/decisions/0004)
    if hasattr(st, "direct_solve_method"):
        st.direct_solve_method = "faer"
    if hasattr(st, "max_threads"):
        st.max_threads = 1  # parallelism comes from processes over frequency points (docs/decisions/0002)
    return st


def solve_step_clarabel(model: LmiModel, Fsym: np.ndarray, gmax: float, box: float, norm,
                        tol: float = 1e-7, time_limit: float = np.inf) -> StepResult:
    try:
        import clarabel

        P, q, A, b, cones = _assemble_clarabel(model, Fsym, gmax, box, norm)
        sol = clarabel.DefaultSolver(P, q, A, b, cones, _clarabel_settings(tol, time_limit)).solve()
    except BaseException as exc:  # noqa: BLE001 - Clarabel's Rust panic is a BaseException
        _reraise_control_flow(exc)
        raise SdpFailure(f"Clarabel raised {type(exc).__name__}: {exc}") from None
    status = str(sol.status).split(".")[-1]
    x = np.asarray(sol.x, float)
    if x.size != model.n + 1 or not np.all(np.isfinite(x)):
        raise SdpFailure(f"Clarabel returned no usable point (status {status})")
    m2 = Fsym.shape[-1]
    zl = np.asarray(sol.z, float)[-(m2 * (m2 + 1) // 2):]  # the LMI cone is the last one
    dual = _hermitian_from_svec(zl, m2) if np.all(np.isfinite(zl)) else None
    return StepResult(x[:-1], float(x[-1]), status, dual)


class _CvxpyStep:
    """The step SDP modelled once in cvxpy; re-solved with new Parameter values (DPP: no recompilation)."""

    def __init__(self, model: LmiModel):
        import cvxpy as cp

        n, m2 = model.n, 2 * model.s.m
        self.x = cp.Variable(n)
        self.lam = cp.Variable()
        # One parameter matrix (vec of every F_k as a column): parameter × variable stays DPP, and cvxpy's
        # parameter-to-data map is one sparse product instead of n full-matrix parameters (much faster).
        self.F = cp.Parameter((m2 * m2, n))
        self.gmax = cp.Parameter(nonneg=True)
        self.lo = cp.Parameter(nonneg=True)
        self.hi = cp.Parameter(nonneg=True)
        self.a = cp.Parameter(n)
        self.c = cp.Parameter()
        lmi = self.lam * np.eye(m2) - cp.reshape(self.F @ self.x, (m2, m2), order="F")
        cons = [0.5 * (lmi + lmi.T) >> 0, self.a @ self.x == self.c]
        if model.box_index.size:
            cons += [self.x[model.box_index] >= self.lo, self.x[model.box_index] <= self.hi]
        if model.g_index.size:
            cons += [cp.abs(self.x[model.g_index]) <= self.gmax]
        for i in model.herm_blocks:
            idx, basis = model.herm_block_basis(i)
            Xi = sum(self.x[k] * B for k, B in zip(idx, basis))
            Xi = 0.5 * (Xi + Xi.T)
            r2 = basis[0].shape[0]
            cons += [Xi - self.lo * np.eye(r2) >> 0, self.hi * np.eye(r2) - Xi >> 0]
        self.problem = cp.Problem(cp.Minimize(self.lam), cons)

    def solve(self, Fsym: np.ndarray, gmax: float, box: float, norm, solver: str, tol: float,
              time_limit: float = np.inf) -> StepResult:
        import cvxpy as cp

        Fs = 0.5 * (Fsym + np.swapaxes(Fsym, 1, 2))
        self.F.value = Fs.reshape(Fs.shape[0], -1).T  # F_k symmetric: row- and column-major vec agree
        self.gmax.value = gmax
        self.lo.value, self.hi.value = 1.0 / box, box
        self.a.value, self.c.value = np.asarray(norm[0], float), float(norm[1])
        kwargs = {}
        if solver == "CLARABEL":
            kwargs = dict(tol_gap_abs=tol, tol_gap_rel=tol, tol_feas=tol, presolve_enable=False,
                          chordal_decomposition_enable=False, max_threads=1)
            if np.isfinite(time_limit):
                kwargs["time_limit"] = max(float(time_limit), 1e-3)
        elif solver == "SCS":
            kwargs = dict(eps_abs=tol * 10, eps_rel=tol * 10, max_iters=20000)
            if np.isfinite(time_limit):
                kwargs["time_limit_secs"] = max(float(time_limit), 1e-3)
        try:
            with warnings.catch_warnings():
                # "Solution may be inaccurate": harmless here, the bound is recomputed from the point.
                warnings.simplefilter("ignore", UserWarning)
                self.problem.solve(solver=getattr(cp, solver), **kwargs)
        except BaseException as exc:  # noqa: BLE001 - includes PanicException
            _reraise_control_flow(exc)
            raise SdpFailure(f"cvxpy/{solver} raised {type(exc).__name__}: {exc}") from None
        if self.x.value is None or self.lam.value is None:
            raise SdpFailure(f"cvxpy/{solver} returned no point (status {self.problem.status})")
        R = self.problem.constraints[0].dual_value
        dual = None
        if R is not None and np.all(np.isfinite(R)):
            m = R.shape[0] // 2
            dual = 0.5 * (R[:m, :m] + R[m:, m:]) + 0.5j * (R[m:, :m] - R[:m, m:])
        return StepResult(np.asarray(self.x.value, float), float(self.lam.value), str(self.problem.status), dual)


@lru_cache(maxsize=32)
def _cvxpy_step(model: LmiModel) -> _CvxpyStep:
    return _CvxpyStep(model)


def solve_step(model: LmiModel, Fherm: np.ndarray, gmax: float, backend: str, box: float = 100.0,
               norm=None, tol: float = 1e-7, time_limit: float = np.inf) -> StepResult:
    """Solve one step SDP from Hermitian coefficients ``F_k`` (n, m, m) with the named backend
    (``"clarabel"``, ``"cvxpy"`` = cvxpy + Clarabel, ``"cvxpy-scs"`` = cvxpy + SCS); ``norm = (a, c)`` is the
    normalisation ``a·x = c`` (default ``tr P̃_w = m``); ``time_limit`` seconds for the solve."""
    Fsym = real_symmetric_stack(Fherm)
    norm = (model.a_trace, float(model.s.m)) if norm is None else norm
    if backend == "clarabel":
        return solve_step_clarabel(model, Fsym, gmax, box, norm, tol, time_limit)
    if backend in ("cvxpy", "cvxpy-clarabel"):
        return _cvxpy_step(model).solve(Fsym, gmax, box, norm, "CLARABEL", tol, time_limit)
    if backend == "cvxpy-scs":
        return _cvxpy_step(model).solve(Fsym, gmax, box, norm, "SCS", tol, time_limit)
    raise ValueError(f"unknown SDP backend {backend!r}")
