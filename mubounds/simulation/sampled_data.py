r"""Sampled-data time simulation: a continuous LTI plant under a digital (zero-order-hold) controller.

This module knows nothing about any particular plant. The plant ``P`` is partitioned as usual::

        | A  | B1  B2  |          inputs  [w; u]: w exogenous (first m − ncon), u controls (last ncon)
    P = | C1 | D11 D12 |          outputs [z; y]: z exogenous (first p − nmeas), y measured (last nmeas)
        | C2 | D21 D22 |

and the controller ``K`` maps ``y → u``.

**Sampled-data loop** (:func:`simulate_sampled_data`). Two rates, ``plant_rate = 1/h`` and
``controller_rate = 1/T`` with ``T = N h`` for an integer ``N ≥ 1``:

* The continuous controller ``(A_K, B_K, C_K, D_K)`` is discretised with a zero-order hold at ``T``
  (``A_d = e^{A_K T}``, ``B_d = ∫₀ᵀ e^{A_K s} ds B_K``, ``C_d = C_K``, ``D_d = D_K``, i.e. ``'zoh'`` of
  :func:`scipy.signal.cont2discrete`) and updated at ``t_j = j T``::

      y_j = C2 x(t_j) + D21 w(t_j) + D22 u_j
      u_j = C_d ξ_j + D_d y_j          (solved jointly: u_j = (I − D_d D22)⁻¹ (C_d ξ_j + D_d (C2 x + D21 w)))
      ξ_{j+1} = A_d ξ_j + B_d y_j

  ``u_j`` is held (zero-order hold) on ``[t_j, t_{j+1})``.
* The exogenous input ``w`` is evaluated at the plant sample times ``t_i = i h`` and held on
  ``[t_i, t_{i+1})``. With both ``w`` and ``u`` piecewise constant on every plant interval, the plant is
  integrated *exactly* by its ZOH discretisation at ``h``::

      x_{i+1} = e^{A h} x_i + ∫₀ʰ e^{A s} ds [B1 B2] [w_i; u(t_i)]

  (computed from ``expm([[A, B], [0, 0]] h)``), so the only approximation is the one that defines the
  sampled-data loop itself: the controller sees the measurement only at its sample instants.
* Outputs are reported at every plant sample: ``z_i = C1 x_i + D11 w_i + D12 u(t_i)`` (and ``y_i`` likewise),
  with ``u(t_i)`` the command currently held.

**Continuous loop** (:func:`simulate_continuous`): the same plant and controller, both continuous, closed
as the lower LFT ``F_l(P, K)`` (extended to also return ``y`` and ``u``) and simulated with
:func:`control.forced_response` at the plant sample times, for comparison.

**Constant real perturbation** (:func:`upper_lft_constant`): the first ``k_z`` outputs ``z_Δ`` are fed back
to the first ``k_w`` inputs ``w_Δ`` through a constant matrix, ``w_Δ = Δ z_Δ`` (upper LFT ``F_u(P, Δ)``);
both simulators accept ``delta=`` to apply it first, or an already perturbed plant.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass

import control
import numpy as np
import scipy.linalg
import scipy.signal

from ..errors import MuInputError, MuTypeError
from ..sampled import sampled_loop

__all__ = ["SimulationResult", "simulate_sampled_data", "simulate_continuous", "upper_lft_constant",
           "discretize_zoh", "sampled_data_radius", "sampled_data_eigen_gradients"]

#: Relative tolerance on ``plant_rate / controller_rate`` being an integer, and on a discrete
#: controller's ``dt`` matching ``1 / controller_rate``.
RATE_RTOL = 1e-9


# --------------------------------------------------------------------------------------------------
# result

@dataclass(frozen=True)
class SimulationResult:
    """One closed-loop simulation. Signal arrays are ``(n_signals, n_times)`` (python-control convention),
    read-only.

    ``t``: plant sample times ``0, h, …`` (s). ``y``: the plant's non-fed-back outputs ``z``. ``y_meas``:
    the fed-back outputs (what the controller reads, at plant rate). ``u``: the control commands as applied
    to the plant (held between controller samples). ``w``: the exogenous inputs as applied (held). ``x``:
    plant states. ``t_samples`` / ``u_samples``: controller update times and the command computed at each
    (for a continuous simulation, the plant sample times and ``u``). Rates in Hz; ``controller_rate`` is
    ``None`` for a continuous simulation.
    """

    t: np.ndarray
    y: np.ndarray
    y_meas: np.ndarray
    u: np.ndarray
    w: np.ndarray
    x: np.ndarray
    t_samples: np.ndarray
    u_samples: np.ndarray
    output_labels: tuple[str, ...]
    measurement_labels: tuple[str, ...]
    control_labels: tuple[str, ...]
    input_labels: tuple[str, ...]
    plant_rate: float
    controller_rate: float | None
    sampled: bool

    @property
    def outputs_all(self) -> np.ndarray:
        """All plant outputs ``[z; y]`` in the plant's order."""
        return np.vstack([self.y, self.y_meas])

    def output(self, label: str) -> np.ndarray:
        """One output (exogenous or measured) by label."""
        labels = self.output_labels + self.measurement_labels
        if label not in labels:
            raise MuInputError(f"no output named {label!r}; outputs are {list(labels)}")
        return self.outputs_all[labels.index(label)]

    @property
    def finite(self) -> bool:
        """True when every simulated signal is finite (no overflow of a diverging loop)."""
        return bool(np.all(np.isfinite(self.y)) and np.all(np.isfinite(self.u))
                    and np.all(np.isfinite(self.x)))


def _frozen(a) -> np.ndarray:
    a = np.array(a, dtype=float)
    a.setflags(write=False)
    return a


# --------------------------------------------------------------------------------------------------
# validation helpers

def _as_ss(sys, name: str) -> control.StateSpace:
    if isinstance(sys, control.StateSpace):
        return sys
    if isinstance(sys, control.TransferFunction):
        return control.ss(sys)
    raise MuTypeError(f"{name} must be a control.StateSpace (or TransferFunction), got {type(sys).__name__}")


def _is_discrete(sys) -> bool:
    return sys.dt not in (None, 0) and sys.dt is not False


def _matrices(sys):
    n, m, p = sys.nstates, sys.ninputs, sys.noutputs
    return (np.asarray(sys.A, float).reshape(n, n), np.asarray(sys.B, float).reshape(n, m),
            np.asarray(sys.C, float).reshape(p, n), np.asarray(sys.D, float).reshape(p, m))


def _rate(value, name: str) -> float:
    try:
        v = float(value)
    except (TypeError, ValueError):
        raise MuInputError(f"{name} must be a positive number (Hz), got {value!r}") from None
    if not math.isfinite(v) or v <= 0:
        raise MuInputError(f"{name} must be a positive finite number (Hz), got {value!r}")
    return v


def _rate_ratio(plant_rate: float, controller_rate: float) -> int:
    ratio = plant_rate / controller_rate
    n = round(ratio)
    if n < 1 or abs(ratio - n) > RATE_RTOL * max(1.0, ratio):
        raise MuInputError(f"plant_rate must be an integer multiple of controller_rate: "
                           f"{plant_rate:g} Hz / {controller_rate:g} Hz = {ratio:.6g}")
    return int(n)


def _count(value, name: str, upper: int, what: str) -> int:
    if isinstance(value, bool) or not isinstance(value, (int, np.integer)):
        raise MuInputError(f"{name} must be an integer, got {value!r}")
    v = int(value)
    if not 1 <= v <= upper:
        raise MuInputError(f"{name} = {v} must be between 1 and the plant's number of {what} ({upper})")
    return v


def _n_steps(t_final, plant_rate: float) -> int:
    try:
        tf = float(t_final)
    except (TypeError, ValueError):
        raise MuInputError(f"t_final must be a positive number (s), got {t_final!r}") from None
    if not math.isfinite(tf) or tf <= 0:
        raise MuInputError(f"t_final must be a positive finite number (s), got {t_final!r}")
    return int(math.floor(tf * plant_rate + 1e-9))


def _check_controller(K, nmeas: int, ncon: int) -> None:
    if K.ninputs != nmeas or K.noutputs != ncon:
        raise MuInputError(f"controller has {K.ninputs} inputs and {K.noutputs} outputs, but nmeas = {nmeas} "
                           f"and ncon = {ncon}: it must read the {nmeas} measurements and drive the "
                           f"{ncon} controls")


def _inputs(inputs, t: np.ndarray, nw: int) -> np.ndarray:
    """Exogenous input as an (nw, nt) array at the plant sample times (see simulate_sampled_data)."""
    nt = t.size
    if inputs is None:
        return np.zeros((nw, nt))
    if callable(inputs):
        rows = []
        for ti in t:
            v = np.atleast_1d(np.asarray(inputs(float(ti)), dtype=float)).ravel()
            if v.size != nw:
                raise MuInputError(f"inputs(t) must return {nw} values (one per exogenous input), "
                                   f"got {v.size} at t = {ti:g}")
            rows.append(v)
        arr = np.array(rows).T.reshape(nw, nt)
    else:
        arr = np.asarray(inputs, dtype=float)
        if arr.ndim == 0:
            arr = np.full((nw, nt), float(arr))
        elif arr.ndim == 1 and nw == 1 and arr.size == nt:
            arr = arr.reshape(1, nt)
        elif arr.ndim == 1 and arr.size == nw:  # constant vector
            arr = np.repeat(arr.reshape(nw, 1), nt, axis=1)
        elif arr.shape != (nw, nt):
            raise MuInputError(f"inputs array must have shape (n_exogenous, n_times) = ({nw}, {nt}) "
                               f"(one column per plant sample time), a constant vector of length {nw}, "
                               f"or a scalar; got shape {arr.shape}")
    if not np.all(np.isfinite(arr)):
        raise MuInputError("inputs contain NaN or Inf")
    return arr


def _x0(x0, n: int, name: str = "x0") -> np.ndarray:
    if x0 is None:
        return np.zeros(n)
    v = np.asarray(x0, dtype=float).ravel()
    if v.size != n:
        raise MuInputError(f"{name} must have {n} entries (one per state), got {v.size}")
    if not np.all(np.isfinite(v)):
        raise MuInputError(f"{name} contains NaN or Inf")
    return v


# --------------------------------------------------------------------------------------------------
# building blocks

def discretize_zoh(a, b, h: float) -> tuple[np.ndarray, np.ndarray]:
    """Exact zero-order-hold discretisation: ``(e^{A h}, ∫₀ʰ e^{A s} ds B)`` from one matrix exponential
    ``expm([[A, B], [0, 0]] h)``."""
    a = np.asarray(a, float)
    b = np.asarray(b, float)
    n, m = b.shape
    big = np.zeros((n + m, n + m))
    big[:n, :n], big[:n, n:] = a, b
    e = scipy.linalg.expm(big * h)
    return e[:n, :n], e[:n, n:]


def _discrete_controller(K, T: float, controller_rate: float, d22: np.ndarray):
    """``(A_d, B_d, C_K, D_K, (I − D_K D22)⁻¹)`` of the controller as the sampled loop runs it: a continuous
    one ZOH-discretised at ``T``, a discrete one as given (its ``dt`` must be ``T``)."""
    ak, bk, ck, dk = _matrices(K)
    if _is_discrete(K):
        if K.dt is True or not math.isclose(float(K.dt), T, rel_tol=RATE_RTOL):
            raise MuInputError(f"discrete controller has dt = {K.dt}, but controller_rate = "
                               f"{controller_rate:g} Hz needs dt = {T:g} s")
        akd, bkd = ak, bk
    elif K.nstates:
        akd, bkd, _, _, _ = scipy.signal.cont2discrete((ak, bk, ck, dk), T, method="zoh")
    else:
        akd, bkd = ak, bk
    loop = np.eye(dk.shape[0]) - dk @ d22
    if np.linalg.cond(loop) > 1e12:
        raise MuInputError("I − D_K·D22 is singular: the sampled loop is ill-posed")
    return akd, bkd, ck, dk, np.linalg.inv(loop)


def sampled_data_radius(plant, controller, controller_rate: float) -> float:
    r"""Spectral radius of the sampled-data loop of :func:`simulate_sampled_data` at ``T = 1/controller_rate``.

    The plant (continuous; only its last ``K.ninputs`` outputs and ``K.noutputs`` inputs are used) is
    discretised exactly for a control held over ``T`` (``Φ = e^{AT}``, ``Γ = ∫₀ᵀ e^{As} ds B₂``), the
    controller as in the simulation (ZOH of its own dynamics, ``u_j = C_d ξ_j + D_d y_j``,
    ``y_j = C₂ x_j + D₂₂ u_j``), giving ``[x; ξ]_{j+1} = A_cl [x; ξ]_j`` (:func:`mubounds.sampled.sampled_loop`
    with no parameters). With the held input the state between samples is a fixed linear map of the
    sample's, so the loop is stable iff ``ρ(A_cl) < 1``."""
    P = _as_ss(plant, "plant")
    K = _as_ss(controller, "controller")
    if _is_discrete(P):
        raise MuInputError("sampled_data_radius: the plant must be continuous")
    T = 1.0 / _rate(controller_rate, "controller_rate")
    nmeas, ncon = K.ninputs, K.noutputs
    if nmeas > P.noutputs or ncon > P.ninputs:
        raise MuInputError(f"controller ({ncon}×{nmeas}) does not fit a {P.noutputs}×{P.ninputs} plant")
    d22 = _matrices(P)[3][-nmeas:, -ncon:]
    akd, bkd, ck, dk, _ = _discrete_controller(K, T, controller_rate, d22)
    loop = sampled_loop(P, control.ss(akd, bkd, ck, dk, dt=T), 0)     # the one assembly of A_cl
    return loop.radius(np.zeros(0)) if loop.order else 0.0


def sampled_data_eigen_gradients(plant, controller, controller_rate: float, threshold: float):
    r"""The sampled-data loop's eigenvalues of modulus ≥ ``threshold`` (:func:`sampled_data_radius`) and the
    gradients of their moduli with respect to the continuous controller's ``Θ = [[A_K, B_K], [C_K, D_K]]``.

    With ``A_cl v = λ v``, ``wᴴ A_cl = λ wᴴ``: ``dλ = wᴴ dA_cl v / wᴴ v`` and ``d|λ| = Re(λ̄ dλ)/|λ|``. ``D_K`` and
    ``C_K`` enter through ``Γ dD_K C₂`` and ``Γ dC_K``; ``A_K`` and ``B_K`` through ``(A_d, B_d)``, blocks of
    ``Y = e^{ZT}``, ``Z = [[A_K, B_K], [0, 0]]``, whose derivative is the Fréchet derivative ``L(ZT, dZ T)``;
    its adjoint ``L(ZᵀT, ·)`` gives all entries at once. Needs ``D₂₂ = 0`` and a continuous controller.
    Returns ``(moduli (k,), gradients (k, n+ncon, n+nmeas))``."""
    P = _as_ss(plant, "plant")
    K = _as_ss(controller, "controller")
    if _is_discrete(P) or _is_discrete(K):
        raise MuInputError("sampled_data_eigen_gradients: plant and controller must be continuous")
    T = 1.0 / _rate(controller_rate, "controller_rate")
    nmeas, ncon = K.ninputs, K.noutputs
    a, b, c, d = _matrices(P)
    b2, c2, d22 = b[:, -ncon:], c[-nmeas:], d[-nmeas:, -ncon:]
    if np.any(d22 != 0):
        raise MuInputError("sampled_data_eigen_gradients needs D22 = 0 (no feedthrough from u to y)")
    phi, gam = discretize_zoh(a, b2, T)
    ak, bk, ck, dk = _matrices(K)
    n = ak.shape[0]
    Z = np.zeros((n + nmeas, n + nmeas))
    Z[:n, :n], Z[:n, n:] = ak, bk
    Y = scipy.linalg.expm(Z * T)
    akd, bkd = Y[:n, :n], Y[:n, n:]
    acl = np.block([[phi + gam @ dk @ c2, gam @ ck], [bkd @ c2, akd]])
    lam, W, V = scipy.linalg.eig(acl, left=True, right=True)
    keep = np.flatnonzero(np.abs(lam) >= threshold)
    nx = phi.shape[0]
    mods, grads = [], []
    for i in keep:
        v, w, li = V[:, i], W[:, i], lam[i]
        vx, vxi, wx, wxi = v[:nx], v[nx:], w[:nx], w[nx:]
        gx, yx = gam.T @ wx, c2 @ vx                     # Γᴴ w_x (Γ real), C₂ v_x
        Gm = np.zeros((n + nmeas, n + nmeas), complex)
        Gm[:n, :n] = np.outer(wxi, vxi.conj())
        Gm[:n, n:] = np.outer(wxi, yx.conj())
        H = (scipy.linalg.expm_frechet(Z.T * T, Gm.real, compute_expm=False)
             + 1j * scipy.linalg.expm_frechet(Z.T * T, Gm.imag, compute_expm=False))
        G = np.zeros((n + ncon, n + nmeas), complex)
        G[:n, :n], G[:n, n:] = np.conj(H[:n, :n]) * T, np.conj(H[:n, n:]) * T
        G[n:, :n] = np.outer(gx.conj(), vxi)
        G[n:, n:] = np.outer(gx.conj(), yx)
        dlam = G / (w.conj() @ v)
        mods.append(abs(li))
        grads.append(np.real(np.conj(li) * dlam) / abs(li))
    return np.array(mods), (np.array(grads) if grads else np.zeros((0, n + ncon, n + nmeas)))


def upper_lft_constant(plant, delta) -> control.StateSpace:
    r"""Close a constant real perturbation around the plant's first channels: ``F_u(P, Δ)``.

    ``delta`` is a real ``k_w × k_z`` matrix, or a vector (taken as ``diag(delta)``, ``k_w = k_z``). The
    first ``k_z`` outputs ``z_Δ`` are fed back to the first ``k_w`` inputs as ``w_Δ = Δ z_Δ``. With
    ``P = [[A, B1, B2], [C1, D11, D12], [C2, D21, D22]]`` partitioned at (k_z outputs, k_w inputs) and
    ``M = (I − Δ D11)⁻¹ Δ``::

        A' = A + B1 M C1,   B' = B2 + B1 M D12,   C' = C2 + D21 M C1,   D' = D22 + D21 M D12.

    The result has the remaining inputs/outputs (labels kept) and the same states. Raises
    :class:`MuInputError` if ``I − D11 Δ`` is singular (the perturbed loop is ill-posed).
    """
    P = _as_ss(plant, "plant")
    if _is_discrete(P):
        raise MuInputError("upper_lft_constant expects a continuous-time plant")
    d = np.asarray(delta)
    if np.iscomplexobj(d):
        if np.any(np.imag(d) != 0):
            raise MuInputError("delta must be real (a constant real perturbation)")
        d = d.real
    try:
        d = np.asarray(d, dtype=float)
    except (TypeError, ValueError):
        raise MuInputError(f"delta must be a real vector or matrix, got {delta!r}") from None
    if d.ndim == 1:
        d = np.diag(d)
    if d.ndim != 2 or d.size == 0:
        raise MuInputError(f"delta must be a non-empty vector or 2-D matrix, got shape {np.shape(delta)}")
    if not np.all(np.isfinite(d)):
        raise MuInputError("delta contains NaN or Inf")
    kw, kz = d.shape
    if kz > P.noutputs or kw > P.ninputs:
        raise MuInputError(f"delta is {kw}×{kz} (inputs × outputs fed back) but the plant has only "
                           f"{P.noutputs} outputs and {P.ninputs} inputs")
    a, b, c, dd = _matrices(P)
    b1, b2 = b[:, :kw], b[:, kw:]
    c1, c2 = c[:kz], c[kz:]
    d11, d12, d21, d22 = dd[:kz, :kw], dd[:kz, kw:], dd[kz:, :kw], dd[kz:, kw:]
    loop = np.eye(kz) - d11 @ d
    if np.linalg.cond(loop) > 1e12:
        raise MuInputError("I − D11·Δ is singular: the perturbed loop w = Δ z is ill-posed")
    # (I − Δ D11)⁻¹ Δ = Δ (I − D11 Δ)⁻¹
    m = d @ np.linalg.inv(loop)
    return control.ss(a + b1 @ m @ c1, b2 + b1 @ m @ d12, c2 + d21 @ m @ c1, d22 + d21 @ m @ d12,
                      states=list(P.state_labels), inputs=list(P.input_labels[kw:]),
                      outputs=list(P.output_labels[kz:]), name=f"Fu({P.name})")


def _prepare(plant, controller, nmeas, ncon, delta):
    P = _as_ss(plant, "plant")
    K = _as_ss(controller, "controller")
    if _is_discrete(P):
        raise MuInputError(f"plant must be continuous-time (dt = 0), got dt = {P.dt}")
    if delta is not None:
        P = upper_lft_constant(P, delta)
    nmeas = _count(nmeas, "nmeas", P.noutputs, "outputs")
    ncon = _count(ncon, "ncon", P.ninputs, "inputs")
    _check_controller(K, nmeas, ncon)
    return P, K, nmeas, ncon


def _labels(P, nmeas, ncon, K):
    nz, nw = P.noutputs - nmeas, P.ninputs - ncon
    return (tuple(P.output_labels[:nz]), tuple(P.output_labels[nz:]), tuple(P.input_labels[nw:]),
            tuple(P.input_labels[:nw]))


# --------------------------------------------------------------------------------------------------
# simulators

def simulate_sampled_data(plant, controller, t_final: float,
                          inputs: "Callable[[float], np.ndarray] | np.ndarray | float | None" = None, *,
                          plant_rate: float = 200.0, controller_rate: float = 20.0, nmeas: int,
                          ncon: int, x0=None, xk0=None, delta=None) -> SimulationResult:
    r"""Sampled-data simulation of a continuous plant under a ZOH-discretised controller.

    The plant's last ``nmeas`` outputs are sampled every ``T = 1/controller_rate`` s by the controller
    (continuous, discretised here with a zero-order hold at ``T``; or already discrete with
    ``dt = T``), whose ``ncon`` commands are held for ``T`` and drive the plant's last ``ncon`` inputs.
    The plant is integrated exactly (ZOH discretisation at ``h = 1/plant_rate``) between plant samples;
    ``plant_rate`` must be an integer multiple of ``controller_rate``. See the module docstring for the
    equations.

    Parameters
    ----------
    plant : continuous ``control.StateSpace`` (or TransferFunction), inputs ``[w; u]``, outputs ``[z; y]``.
    controller : ``y → u``; continuous, or discrete with ``dt = 1/controller_rate``.
    t_final : simulated span (s); samples at ``t_i = i h`` for ``i = 0 … ⌊t_final·plant_rate⌋``.
    inputs : exogenous ``w`` held between plant samples: a function ``w(t)`` (returning one value per
        exogenous input), an ``(n_w, n_t)`` array at the plant sample times, a constant vector or scalar,
        or ``None`` (zero).
    nmeas, ncon : number of measured outputs / control inputs (the last ones of the plant).
    x0, xk0 : initial plant / controller state (default zero).
    delta : optional constant real perturbation closed first, see :func:`upper_lft_constant`.

    Raises :class:`MuInputError` for bad rates, dimensions or values.
    """
    P, K, nmeas, ncon = _prepare(plant, controller, nmeas, ncon, delta)
    plant_rate = _rate(plant_rate, "plant_rate")
    controller_rate = _rate(controller_rate, "controller_rate")
    ratio = _rate_ratio(plant_rate, controller_rate)
    h, T = 1.0 / plant_rate, 1.0 / controller_rate
    nsteps = _n_steps(t_final, plant_rate)
    t = np.arange(nsteps + 1) * h

    n, nk = P.nstates, K.nstates
    nz, nw = P.noutputs - nmeas, P.ninputs - ncon
    a, b, c, d = _matrices(P)
    ad, bd = discretize_zoh(a, b, h)
    c1, c2 = c[:nz], c[nz:]
    d1, d2 = d[:nz], d[nz:]
    d21, d22 = d2[:, :nw], d2[:, nw:]

    akd, bkd, ck, dk, f = _discrete_controller(K, T, controller_rate, d22)

    w = _inputs(inputs, t, nw)
    x = _x0(x0, n, "x0")
    xk = _x0(xk0, nk, "xk0")

    X = np.empty((n, t.size))
    U = np.empty((ncon, t.size))
    Y = np.empty((P.noutputs, t.size))
    ts, us = [], []
    u = np.zeros(ncon)
    with np.errstate(over="ignore", invalid="ignore"):
        for i in range(t.size):
            wi = w[:, i]
            if i % ratio == 0:  # controller sample: measure, compute, update, hold
                v = c2 @ x + d21 @ wi
                u = f @ (ck @ xk + dk @ v)
                ymeas = v + d22 @ u
                xk = akd @ xk + bkd @ ymeas
                ts.append(t[i])
                us.append(u)
            X[:, i] = x
            U[:, i] = u
            wu = np.concatenate([wi, u])
            Y[:nz, i] = c1 @ x + d1 @ wu
            Y[nz:, i] = c2 @ x + d2 @ wu
            if i < nsteps:
                x = ad @ x + bd @ wu

    zl, yl, ul, wl = _labels(P, nmeas, ncon, K)
    return SimulationResult(
        t=_frozen(t), y=_frozen(Y[:nz]), y_meas=_frozen(Y[nz:]), u=_frozen(U), w=_frozen(w), x=_frozen(X),
        t_samples=_frozen(ts), u_samples=_frozen(np.array(us).T.reshape(ncon, len(us))),
        output_labels=zl, measurement_labels=yl, control_labels=ul, input_labels=wl,
        plant_rate=plant_rate, controller_rate=controller_rate, sampled=True)


def simulate_continuous(plant, controller, t_final: float,
                        inputs: "Callable[[float], np.ndarray] | np.ndarray | float | None" = None, *,
                        plant_rate: float = 200.0, nmeas: int, ncon: int, x0=None, xk0=None,
                        delta=None) -> SimulationResult:
    r"""Continuous-time reference: plant and continuous controller closed as ``F_l(P, K)``.

    The closed loop (states ``[x; ξ]``, outputs ``[z; y; u]``, algebraic loop through ``D_K D22`` solved
    exactly) is simulated by :func:`control.forced_response` at the plant sample times
    ``t_i = i/plant_rate`` — python-control interpolates the input linearly between those times, so for a
    step (constant) input the result is exact. Arguments as :func:`simulate_sampled_data`; the controller
    must be continuous-time.
    """
    P, K, nmeas, ncon = _prepare(plant, controller, nmeas, ncon, delta)
    if _is_discrete(K):
        raise MuInputError("simulate_continuous needs a continuous-time controller")
    plant_rate = _rate(plant_rate, "plant_rate")
    nsteps = _n_steps(t_final, plant_rate)
    t = np.arange(nsteps + 1) / plant_rate
    n, nk = P.nstates, K.nstates
    nz, nw = P.noutputs - nmeas, P.ninputs - ncon
    a, b, c, d = _matrices(P)
    b1, b2 = b[:, :nw], b[:, nw:]
    c2 = c[nz:]
    d21, d22 = d[nz:, :nw], d[nz:, nw:]
    ak, bk, ck, dk = _matrices(K)
    loop = np.eye(ncon) - dk @ d22
    if np.linalg.cond(loop) > 1e12:
        raise MuInputError("I − D_K·D22 is singular: the closed loop is ill-posed")
    f = np.linalg.inv(loop)
    # u = Fu_x x + Fu_k ξ + Fu_w w,   y = C2 x + D21 w + D22 u
    fu_x, fu_k, fu_w = f @ dk @ c2, f @ ck, f @ dk @ d21
    gy_x, gy_k, gy_w = c2 + d22 @ fu_x, d22 @ fu_k, d21 + d22 @ fu_w
    a_cl = np.block([[a + b2 @ fu_x, b2 @ fu_k], [bk @ gy_x, ak + bk @ gy_k]])
    b_cl = np.vstack([b1 + b2 @ fu_w, bk @ gy_w])
    # outputs: all plant outputs [z; y] then u
    cu = np.hstack([fu_x, fu_k])
    cx = np.hstack([c, np.zeros((P.noutputs, nk))])
    c_all = cx + d[:, nw:] @ cu
    d_all = d[:, :nw] + d[:, nw:] @ fu_w
    c_cl = np.vstack([c_all, cu])
    d_cl = np.vstack([d_all, fu_w])
    cl = control.ss(a_cl, b_cl, c_cl, d_cl)

    w = _inputs(inputs, t, nw)
    xcl0 = np.concatenate([_x0(x0, n, "x0"), _x0(xk0, nk, "xk0")])
    if nw == 0:  # forced_response needs an input; add a dummy zero one
        cl = control.ss(a_cl, np.zeros((n + nk, 1)), c_cl, np.zeros((c_cl.shape[0], 1)))
        u_in = np.zeros((1, t.size))
    else:
        u_in = w
    resp = control.forced_response(cl, T=t, U=u_in, X0=xcl0, return_x=True)
    yout = np.asarray(resp.outputs).reshape(c_cl.shape[0], t.size)
    xout = np.asarray(resp.states).reshape(n + nk, t.size)
    U = yout[P.noutputs:]
    zl, yl, ul, wl = _labels(P, nmeas, ncon, K)
    return SimulationResult(
        t=_frozen(t), y=_frozen(yout[:nz]), y_meas=_frozen(yout[nz:P.noutputs]), u=_frozen(U), w=_frozen(w),
        x=_frozen(xout[:n]), t_samples=_frozen(t), u_samples=_frozen(U),
        output_labels=zl, measurement_labels=yl, control_labels=ul, input_labels=wl,
        plant_rate=plant_rate, controller_rate=None, sampled=False)
