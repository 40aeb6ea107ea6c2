r"""Fixed-γ H∞ output-feedback synthesis (SLICOT ``SB10FD`` through slycot) and a verified γ bisection.

The generalised plant ``P`` maps ``[w; u] → [z; y]`` with the usual partition (the last ``nmeas`` outputs
are the measurements ``y``, the last ``ncon`` inputs the controls ``u``)::

        | A  | B1  B2  |
    P = | C1 | D11 D12 |        K: y → u,     F_l(P, K): w → z.
        | C2 | D21 D22 |

:func:`hinf_fixed_gamma` returns the central controller of the Glover–Doyle formulas for one γ.
:func:`hinfsyn_bisect` searches the smallest γ (to a tolerance) at which a *verified* controller exists.

Why verification: ``SB10FD`` only checks the Riccati solutions it computes, and numerically it can hand
back a controller at an infeasible γ without complaint (closed loop unstable or ‖F_l(P, K)‖∞ > γ), and
raise Riccati errors at feasible-looking γ in between. So a γ is *accepted* only if

1. ``SB10FD`` raises nothing,
2. the closed loop ``F_l(P, K)`` is stable (all poles in Re s < 0), and
3. its peak σ̄ over a dense frequency grid (plus the closed-loop pole frequencies, refined locally) is
   ≤ (1 + ``rtol``)·γ, ``rtol`` = 1e-3.

``control.hinfsyn`` (``SB10AD``, γ-iteration inside SLICOT) is deliberately not used: on badly scaled
plants it can report a γ far below the optimum with a numerically broken controller (docs/decisions/0008).

Conditioning: before calling SLICOT the plant's states are balanced by a diagonal power-of-two similarity
(Osborne iteration on ``[A B; C ·]``), and each control input / measurement is scaled so that its column of
``D12`` / row of ``D21`` has unit norm. Neither changes the H∞ problem (γ and F_l(P, K) are invariant);
the controller is mapped back to the original ``u``/``y`` units before it is returned.
This module knows nothing about any particular plant.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field

import control
import numpy as np

from ..errors import MuError, MuInputError
from ..frequency import frequency_response  # noqa: F401  (re-exported: part of this module's API)

__all__ = [
    "HinfSynthesisError", "HinfStep", "HinfResult", "hinf_fixed_gamma", "hinfsyn_bisect",
    "lower_lft", "frequency_response", "peak_gain", "default_omega",
]

#: A γ passes the norm test when the gridded peak is ≤ (1 + PEAK_RTOL)·γ.
PEAK_RTOL = 1e-3


class HinfSynthesisError(MuError, RuntimeError):
    """SB10FD failed at this γ (Riccati equation not solvable / not positive, rank conditions, ...)."""

    def __init__(self, message: str, gamma: float | None = None, info: int | None = None):
        super().__init__(message)
        self.gamma = gamma
        self.info = info


@dataclass(frozen=True)
class HinfStep:
    """One γ tested by the bisection and why it was accepted or rejected."""

    gamma: float
    accepted: bool
    reason: str
    peak: float = math.nan                 # gridded peak σ̄ of the closed loop (nan if no controller)
    max_pole_real: float = math.nan        # spectral abscissa of the closed loop
    rcond: tuple[float, ...] = ()          # SB10FD's reciprocal condition estimates (TU, TY, X-, Y-Riccati)
    seconds: float = 0.0


@dataclass(frozen=True)
class HinfResult:
    """Outcome of :func:`hinfsyn_bisect`.

    ``gamma`` is the smallest accepted γ, ``gamma_lower`` the largest rejected one (or ``gmin``): the optimum
    lies in ``(gamma_lower, gamma]`` as far as the bisection test can tell. ``peak`` is the achieved gridded
    ‖F_l(P, K)‖∞ (≤ 1.001·γ) at ``peak_frequency`` rad/s; ``poles`` are the closed-loop poles.
    """

    controller: control.StateSpace = field(repr=False)
    gamma: float
    gamma_lower: float
    peak: float
    peak_frequency: float
    poles: np.ndarray = field(repr=False)
    log: tuple[HinfStep, ...] = field(repr=False)
    tol: float = 0.1

    @property
    def order(self) -> int:
        return self.controller.nstates

    @property
    def stable(self) -> bool:
        return bool(np.all(self.poles.real < 0))


# --------------------------------------------------------------------------------------------------
# linear algebra helpers (generic: any StateSpace)

def lower_lft(P: control.StateSpace, K: control.StateSpace) -> control.StateSpace:
    """Lower LFT ``F_l(P, K)``: K reads P's last ``K.ninputs`` outputs and drives its last ``K.noutputs``
    inputs. States ``[x_P; x_K]``; the remaining channels keep P's order and labels. ``D22 ≠ 0`` and
    ``D_K ≠ 0`` are handled exactly (``u = (I − D_K D22)⁻¹ (C_K ξ + D_K C2 x + D_K D21 w)``)."""
    nmeas, ncon = K.ninputs, K.noutputs
    if nmeas >= P.noutputs or ncon >= P.ninputs:
        raise MuInputError(f"controller ({K.noutputs}×{K.ninputs}) does not fit a "
                           f"{P.noutputs}×{P.ninputs} plant with exogenous channels left over")
    nz, nw = P.noutputs - nmeas, P.ninputs - ncon
    a, b1, b2 = P.A, P.B[:, :nw], P.B[:, nw:]
    c1, c2 = P.C[:nz], P.C[nz:]
    d11, d12, d21, d22 = P.D[:nz, :nw], P.D[:nz, nw:], P.D[nz:, :nw], P.D[nz:, nw:]
    nk = K.nstates
    ak = np.asarray(K.A, float).reshape(nk, nk)
    bk = np.asarray(K.B, float).reshape(nk, nmeas)
    ck = np.asarray(K.C, float).reshape(ncon, nk)
    dk = np.asarray(K.D, float).reshape(ncon, nmeas)
    loop = np.eye(ncon) - dk @ d22
    if np.linalg.cond(loop) > 1e12:
        raise MuInputError("I − D_K·D22 is singular: the closed loop is ill-posed")
    f = np.linalg.inv(loop)
    g = np.eye(nmeas) + d22 @ f @ dk        # y = g (C2 x + D21 w) + D22 f C_K ξ
    a_cl = np.block([[a + b2 @ f @ dk @ c2, b2 @ f @ ck],
                     [bk @ g @ c2, ak + bk @ d22 @ f @ ck]])
    b_cl = np.vstack([b1 + b2 @ f @ dk @ d21, bk @ g @ d21])
    c_cl = np.hstack([c1 + d12 @ f @ dk @ c2, d12 @ f @ ck])
    d_cl = d11 + d12 @ f @ dk @ d21
    states = list(P.state_labels) + [f"K.{s}" for s in K.state_labels]
    return control.ss(a_cl, b_cl, c_cl, d_cl, states=states, inputs=list(P.input_labels[:nw]),
                      outputs=list(P.output_labels[:nz]), name=f"{P.name}*{K.name}")


def default_omega(n: int = 600) -> np.ndarray:
    """Dense log grid 1e-4 … 1e5 rad/s (wide: near-optimal controllers can have very fast modes)."""
    return np.logspace(-4, 5, n)


def peak_gain(sys: control.StateSpace, omega=None, refine: bool = True) -> tuple[float, float]:
    """``(max σ̄(G(jω)), ω at the max)`` over ``omega`` plus the frequencies of G's lightly damped poles.

    With ``refine`` the maximum is polished by a golden-section search in log ω between the neighbours of
    the best grid point (the value can only go up: it is a lower bound on ‖G‖∞ that gets closer to it).
    """
    omega = default_omega() if omega is None else np.asarray(omega, float).ravel()
    poles = np.linalg.eigvals(sys.A) if sys.nstates else np.zeros(0)
    extra = np.abs(poles.imag[(poles.imag > 0) & (np.abs(poles.real) < np.abs(poles.imag))])
    grid = np.unique(np.concatenate([omega[omega > 0], extra[extra > 0], [0.0] if np.any(omega == 0) else []]))

    def sig(w):
        return np.linalg.svd(frequency_response(sys, w), compute_uv=False)[:, 0]

    s = sig(grid)
    k = int(np.argmax(s))
    best, wbest = float(s[k]), float(grid[k])
    if refine and 0 < k < grid.size - 1 and grid[k - 1] > 0:
        lo, hi = math.log(grid[k - 1]), math.log(grid[k + 1])
        r = (math.sqrt(5) - 1) / 2
        x1, x2 = hi - r * (hi - lo), lo + r * (hi - lo)
        f1, f2 = sig(math.exp(x1))[0], sig(math.exp(x2))[0]
        for _ in range(30):
            if f1 > f2:
                hi, x2, f2 = x2, x1, f1
                x1 = hi - r * (hi - lo)
                f1 = sig(math.exp(x1))[0]
            else:
                lo, x1, f1 = x1, x2, f2
                x2 = lo + r * (hi - lo)
                f2 = sig(math.exp(x2))[0]
        for f, x in ((f1, x1), (f2, x2)):
            if f > best:
                best, wbest = float(f), math.exp(x)
    return best, wbest


# --------------------------------------------------------------------------------------------------
# conditioning

def _balance_states(a, b, c, max_sweeps: int = 100):
    """Diagonal power-of-two t so that ``T⁻¹AT, T⁻¹B, CT`` (T = diag t) have comparable row/column norms
    per state (Osborne's iteration with B's rows and C's columns included). Returns t."""
    n = a.shape[0]
    t = np.ones(n)
    abs_a, abs_b, abs_c = np.abs(a), np.abs(b), np.abs(c)
    for _ in range(max_sweeps):
        changed = False
        for i in range(n):
            # current scaled magnitudes: A_ij t_j/t_i, B_i/t_i, C_ji t_i
            row = np.sum((abs_a[i] * t / t[i]) ** 2) - abs_a[i, i] ** 2 + np.sum((abs_b[i] / t[i]) ** 2)
            col = np.sum((abs_a[:, i] * t[i] / t) ** 2) - abs_a[i, i] ** 2 + np.sum((abs_c[:, i] * t[i]) ** 2)
            if row <= 0 or col <= 0:
                continue
            f = 2.0 ** round(0.25 * math.log2(row / col))   # balances sqrt(row)/f = sqrt(col)·f
            if f != 1.0:
                t[i] *= f
                changed = True
        if not changed:
            break
    return t


def _partition(P, nmeas, ncon):
    a, b, c, d = (np.asarray(m, float) for m in (P.A, P.B, P.C, P.D))
    nz, nw = c.shape[0] - nmeas, b.shape[1] - ncon
    return a, b, c, d, nz, nw


# --------------------------------------------------------------------------------------------------
# synthesis

def hinf_fixed_gamma(P: control.StateSpace, nmeas: int, ncon: int, gamma: float, *,
                     balance: bool = True, tol: float = 0.0, return_rcond: bool = False):
    """Central H∞ controller for one γ via ``slycot.sb10fd`` (continuous time).

    Returns a ``control.StateSpace`` K with ``nmeas`` inputs (named like P's measurement outputs) and
    ``ncon`` outputs (named like P's control inputs), of the order of P; with ``return_rcond`` also SB10FD's
    reciprocal condition estimates. Raises :class:`HinfSynthesisError` if SLICOT rejects the problem at this
    γ and :class:`~mubounds.errors.MuInputError` for malformed input. The controller is *not* verified
    here: see :func:`hinfsyn_bisect` for the checks that make a γ trustworthy.
    """
    _check_problem(P, nmeas, ncon)
    if not (isinstance(gamma, (int, float, np.floating)) and math.isfinite(gamma) and gamma > 0):
        raise MuInputError(f"gamma must be a positive finite number, got {gamma!r}")
    try:
        from slycot import sb10fd
        from slycot.exceptions import SlycotError
    except ImportError as exc:  # pragma: no cover - slycot is a dependency
        raise MuError(f"slycot is required for H∞ synthesis: {exc}") from None
    a, b, c, d, nz, nw = _partition(P, nmeas, ncon)
    n = a.shape[0]
    d12, d21 = d[:nz, nw:], d[nz:, :nw]
    # Control/measurement scaling (u = su·ũ, ỹ = sy·y): leaves γ and F_l(P, K) unchanged.
    su = 1.0 / _nonzero_norms(d12, axis=0, what="D12 column (a control input with no direct effect on z)")
    sy = 1.0 / _nonzero_norms(d21, axis=1, what="D21 row (a measurement free of direct noise)")
    b = b.copy(); c = c.copy(); d = d.copy()
    b[:, nw:] *= su
    d[:, nw:] *= su
    c[nz:] *= sy[:, None]
    d[nz:] *= sy[:, None]
    t = _balance_states(a, b, c) if balance and n else np.ones(n)
    a_s, b_s, c_s = a * t[None, :] / t[:, None], b / t[:, None], c * t[None, :]
    try:
        ak, bk, ck, dk, rcond = sb10fd(n, nw + ncon, nz + nmeas, ncon, nmeas, float(gamma),
                                       a_s, b_s, c_s, d, tol=tol)
    except SlycotError as exc:
        raise HinfSynthesisError(f"SB10FD failed at gamma={gamma:.6g} (info={exc.info}): "
                                 f"{_first_line(exc)}", gamma, exc.info) from None
    except (ValueError, ArithmeticError) as exc:
        raise HinfSynthesisError(f"SB10FD failed at gamma={gamma:.6g}: {_first_line(exc)}", gamma) from None
    if not all(np.all(np.isfinite(m)) for m in (ak, bk, ck, dk)):
        raise HinfSynthesisError(f"SB10FD returned a non-finite controller at gamma={gamma:.6g}", gamma)
    # Back to the original units: u = su ũ = su K̃ ỹ = su K̃ sy y.
    bk = bk * sy[None, :]
    ck = ck * su[:, None]
    dk = su[:, None] * dk * sy[None, :]
    K = control.ss(ak, bk, ck, dk, inputs=list(P.output_labels[nz:]), outputs=list(P.input_labels[nw:]),
                   states=[f"k{i}" for i in range(ak.shape[0])], name="K")
    return (K, tuple(float(x) for x in np.ravel(rcond))) if return_rcond else K


def hinfsyn_bisect(P: control.StateSpace, nmeas: int, ncon: int, gmin: float = 0.0, gmax: float = 5.0,
                   tol: float = 0.1, omega=None, *, max_doublings: int = 10,
                   balance: bool = True) -> HinfResult:
    """Smallest verified γ in ``[gmin, gmax]`` to within ``tol`` (like the toolbox's
    ``hinfsyn(P, nmeas, ncon, gmin, gmax, tol)``) and the controller synthesised at that γ.

    ``gmax`` is tested first; if it fails it is doubled (``max_doublings`` times at most) and the failed
    value becomes the lower end. Then plain bisection on the acceptance test (module docstring) until
    ``upper − lower ≤ tol``. The returned controller is the one from the smallest accepted γ, which is at
    most ``tol`` above a rejected γ (or ``gmin``). ``omega`` is the grid of the σ̄ test (rad/s; default
    :func:`default_omega`). Raises :class:`HinfSynthesisError` (with the bisection log in the message)
    when no γ up to ``gmax·2^max_doublings`` is accepted.
    """
    _check_problem(P, nmeas, ncon)
    if not (0 <= gmin < gmax and math.isfinite(gmax)):
        raise MuInputError(f"need 0 <= gmin < gmax < inf, got gmin={gmin!r}, gmax={gmax!r}")
    if not tol > 0:
        raise MuInputError(f"tol must be positive, got {tol!r}")
    omega = default_omega() if omega is None else np.asarray(omega, float)
    log: list[HinfStep] = []
    accepted: dict[float, tuple] = {}

    def test(g):
        step, data = _assess(P, nmeas, ncon, g, omega, balance)
        log.append(step)
        if step.accepted:
            accepted[g] = data
        return step.accepted

    lo, hi = float(gmin), float(gmax)
    for _ in range(max_doublings + 1):
        if test(hi):
            break
        lo, hi = hi, 2.0 * hi
    else:
        raise HinfSynthesisError("no gamma accepted up to {:.4g}; tested: {}".format(
            lo, "; ".join(f"{s.gamma:.4g}: {s.reason}" for s in log)))
    if gmin > 0 and lo == gmin and test(gmin):
        hi = gmin
    while hi - lo > tol:
        mid = 0.5 * (lo + hi)
        if test(mid):
            hi = mid
        else:
            lo = mid
    K, cl, poles, peak, wpeak = accepted[hi]
    return HinfResult(controller=K, gamma=hi, gamma_lower=lo, peak=peak, peak_frequency=wpeak,
                      poles=poles, log=tuple(log), tol=float(tol))


def _assess(P, nmeas, ncon, gamma, omega, balance):
    """Run SB10FD at γ and apply the three acceptance checks; return (step, data-if-accepted)."""
    t0 = time.perf_counter()
    try:
        K, rcond = hinf_fixed_gamma(P, nmeas, ncon, gamma, balance=balance, return_rcond=True)
    except HinfSynthesisError as exc:
        return HinfStep(gamma, False, str(exc), seconds=time.perf_counter() - t0), None
    cl = lower_lft(P, K)
    poles = np.linalg.eigvals(cl.A) if cl.nstates else np.zeros(0, complex)
    abscissa = float(np.max(poles.real)) if poles.size else -math.inf
    if not abscissa < 0:
        return HinfStep(gamma, False, f"closed loop unstable (max Re pole {abscissa:.3g})",
                        max_pole_real=abscissa, rcond=rcond, seconds=time.perf_counter() - t0), None
    peak, wpeak = peak_gain(cl, omega)
    ok = peak <= (1 + PEAK_RTOL) * gamma
    reason = (f"accepted (peak {peak:.4g} at {wpeak:.3g} rad/s)" if ok else
              f"gridded peak {peak:.4g} at {wpeak:.3g} rad/s exceeds gamma")
    step = HinfStep(gamma, ok, reason, peak=peak, max_pole_real=abscissa, rcond=rcond,
                    seconds=time.perf_counter() - t0)
    return step, ((K, cl, poles, peak, wpeak) if ok else None)


def _check_problem(P, nmeas, ncon):
    if not isinstance(P, control.StateSpace):
        raise MuInputError(f"P must be a control.StateSpace, got {type(P).__name__}")
    if not P.isctime():
        raise MuInputError("P must be a continuous-time system (SB10FD is the continuous-time routine)")
    for name, v in (("nmeas", nmeas), ("ncon", ncon)):
        if isinstance(v, bool) or not isinstance(v, (int, np.integer)) or v < 1:
            raise MuInputError(f"{name} must be a positive integer, got {v!r}")
    nz, nw = P.noutputs - nmeas, P.ninputs - ncon
    if nz < ncon or nw < nmeas:
        raise MuInputError(f"plant {P.noutputs}×{P.ninputs} with nmeas={nmeas}, ncon={ncon}: SB10FD needs "
                           f"at least ncon errors and nmeas disturbances (have {nz} and {nw})")
    d = np.asarray(P.D, float)
    d12, d21 = d[:nz, P.ninputs - ncon:], d[nz:, :nw]
    if np.linalg.matrix_rank(d12) < ncon:
        raise MuInputError("D12 (controls → errors) must have full column rank for SB10FD (a singular "
                           "problem: add a small control penalty)")
    if np.linalg.matrix_rank(d21) < nmeas:
        raise MuInputError("D21 (disturbances → measurements) must have full row rank for SB10FD "
                           "(a singular problem: add a small measurement noise)")


def _nonzero_norms(m, axis, what):
    norms = np.linalg.norm(m, axis=axis)
    if np.any(norms == 0):
        raise MuInputError(f"zero {what}")
    return norms


def _first_line(exc) -> str:
    """slycot's messages are reST fragments spread over lines: squash them into one readable line."""
    text = " ".join(str(exc).replace("::", " ").split())
    return (text[:300] + " ...") if len(text) > 300 else (text or type(exc).__name__)
