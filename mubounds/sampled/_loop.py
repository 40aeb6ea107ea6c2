r"""The sampled-data loop of a continuous plant with real parameters, as a function of the parameters.

Plant ``P`` (continuous), inputs ``[w_δ; w; u]``, outputs ``[z_δ; z; y]``: the first channels are the real
parameters pulled out as an LFT, ``w_δ = Δ z_δ`` with ``Δ = diag(δ_1 I_{r_1}, …, δ_m I_{r_m})``; the last
``ncon`` inputs are the controls, the last ``nmeas`` outputs the measurements; the exogenous channels ``w, z``
play no part in stability. With no feedthrough ``z_δ → w_δ`` (``D₁₁ = 0``) and ``D₂₁ Δ D₁₂ = 0``, the plant is
affine in δ:

    ``A(δ) = A + B₁ΔC₁,   B₂(δ) = B₂ + B₁ΔD₁₂,   C₂(δ) = C₂ + D₂₁ΔC₁,   D₂₂``.

The controller ``(A_K, B_K, C_K, D_K)`` is discrete at the period ``T`` (ideal sampler ``y_j = y(jT)``, command
held), ``u = K y``, the command applied ``τ ∈ [0, T]`` after the sample (computation delay). With the
held command ``Z(δ) = [[A(δ), B₂(δ)], [0, 0]]`` and ``E_t(δ)`` the first ``n`` rows of ``e^{Z(δ)t}``:

* ``τ = 0``, state ``[x; ξ]``: ``u = F(C_K ξ + D_K C₂ x)``, ``F = (I − D_K D₂₂)⁻¹``; ``x⁺ = E_T [x; u]``;
  ``ξ⁺ = A_K ξ + B_K y``, ``y = C₂x + D₂₂u``.
* ``τ > 0``, state ``[x; ξ; v]`` with ``v`` the command still applied: ``y = C₂x + D₂₂v``,
  ``u = C_K ξ + D_K y``; ``x⁺ = E_{T−τ}[E_τ[x; v]; u]``, ``ξ⁺ = A_K ξ + B_K y``, ``v⁺ = u``.

Between samples the state is a fixed linear map of the sample's, so the sampled-data loop is stable iff the
one-period matrix ``A_cl(δ)`` is Schur (Chen & Francis 1995, ch. 3–4, non-pathological sampling). The same
assembly gives ``A_cl`` at a point and its first-order :class:`~._taylor.Taylor` model over a box.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ..errors import MuInputError
from ..frequency import system_data
from ._taylor import Taylor, affine, block, constant, expm_taylor

__all__ = ["SampledLoop", "sampled_loop"]


@dataclass(frozen=True)
class SampledLoop:
    """The data of the loop (see the module docstring); build it with :func:`sampled_loop`.

    ``z0``/``zk``: ``Z(0)`` and ``∂Z/∂δ_k`` (``(m, n + ncon, n + ncon)``); ``c20``/``c2k`` likewise for ``C₂``;
    ``zu``/``zw``: the factors ``[B₁; 0]`` and ``[C₁, D₁₂]`` (``∂Z/∂δ_k = zu_k zw_k``, ``reps`` columns each);
    ``controller``: ``(A_K, B_K, C_K, D_K)`` discrete at ``period``; ``delay`` = τ (s)."""

    n: int
    z0: np.ndarray
    zk: np.ndarray
    zu: np.ndarray
    zw: np.ndarray
    reps: tuple
    c20: np.ndarray
    c2k: np.ndarray
    d22: np.ndarray
    controller: tuple
    period: float
    delay: float

    @property
    def _factors(self) -> tuple:
        return (self.zu, self.zw, self.reps)

    @property
    def n_params(self) -> int:
        return self.zk.shape[0]

    @property
    def order(self) -> int:
        """Dimension of ``A_cl``."""
        ncon = self.d22.shape[1]
        return self.n + self.controller[0].shape[0] + (ncon if self.delay > 0 else 0)

    def model(self, center, h, left: np.ndarray | None = None, right: np.ndarray | None = None) -> Taylor:
        """First-order model of ``L A_cl(δ) R`` on the box ``|δ − center| ≤ h`` (``L``, ``R`` constant, default
        identities: pass ``V⁻¹`` and ``V`` to get the model in the eigenvector coordinates of the centre,
        with the similarity folded in before any norm is taken)."""
        center = np.asarray(center, float)
        h = np.asarray(h, float)
        n, ncon = self.n, self.d22.shape[1]
        ak, bk, ck, dk = self.controller
        nk = ak.shape[0]
        N = self.order
        left = np.eye(N) if left is None else left
        right = np.eye(N) if right is None else right
        cst = lambda x: constant(x, h)                                   # noqa: E731
        c2 = affine(self.c20, self.c2k, center, h)
        z = affine(self.z0, self.zk, center, h)
        top_rows = np.zeros((n, n + ncon))
        top_rows[:, :n] = np.eye(n)
        lx = left[:, :n] @ top_rows                                      # L's x columns, on [x; u]
        if self.delay == 0.0:
            f = np.linalg.inv(np.eye(ncon) - dk @ self.d22)
            s_in = block([[cst(np.eye(n)), cst(np.zeros((n, nk)))], [cst(f @ dk) @ c2, cst(f @ ck)]])
            top = expm_taylor(z, self.period, left=lx, factors=self._factors) @ s_in.scaled(right=right)
            g = np.eye(self.d22.shape[0]) + self.d22 @ f @ dk
            bottom = block([[cst(bk @ g) @ c2, cst(ak + bk @ self.d22 @ f @ ck)]])
            return top + bottom.scaled(left[:, n:], right)
        u_map = block([[cst(dk) @ c2, cst(ck), cst(dk @ self.d22)]])
        pick = np.zeros((n + ncon, N))
        pick[:n, :n], pick[n:, n + nk:] = np.eye(n), np.eye(ncon)
        x_tau = expm_taylor(z, self.delay, left=top_rows, right=pick @ right, factors=self._factors)
        x_next = expm_taylor(z, self.period - self.delay, left=lx, factors=self._factors) @ block([[x_tau], [u_map.scaled(right=right)]])
        xi_next = block([[cst(bk) @ c2, cst(ak), cst(bk @ self.d22)]])
        rest = block([[xi_next], [u_map]]).scaled(left[:, n:], right)
        return x_next + rest

    def matrix(self, delta) -> np.ndarray:
        """``A_cl(δ)`` at one point."""
        d = np.asarray(delta, float)
        return self.model(d, np.zeros_like(d)).center

    def radius(self, delta) -> float:
        """Spectral radius of ``A_cl(δ)``."""
        return float(np.max(np.abs(np.linalg.eigvals(self.matrix(delta)))))


def _modal(a: np.ndarray) -> np.ndarray:
    """A real ``S`` with ``S⁻¹AS`` block diagonal (real 2×2 blocks for complex pairs), columns of unit norm;
    the identity when the eigenvectors are ill-conditioned. Coordinates only: ``A_cl``'s eigenvalues do not
    depend on them, the norm bounds of the remainders do (by orders of magnitude on badly scaled plants)."""
    n = a.shape[0]
    if n == 0:
        return np.eye(0)
    w, v = np.linalg.eig(a)
    cols, done = [], np.zeros(n, bool)
    for i in np.argsort(-w.imag):
        if done[i]:
            continue
        done[i] = True
        if w[i].imag > 0:
            j = int(np.argmin(np.where(done, np.inf, np.abs(w - w[i].conj()))))
            done[j] = True
            cols += [v[:, i].real, v[:, i].imag]
        else:
            cols.append(v[:, i].real)
    s = np.array(cols).T
    s = s / np.linalg.norm(s, axis=0)
    if s.shape != (n, n) or not np.all(np.isfinite(s)) or np.linalg.cond(s) > 1e8:
        return np.eye(n)
    return s


def _balance(into: np.ndarray, out: np.ndarray, axis: int) -> np.ndarray:
    """Scales ``σ`` of a channel that enters through the columns of ``into`` (× σ) and leaves through the rows
    of ``out`` (÷ σ), equalising both norms: ``σ = (‖out_i‖/‖into_i‖)^{1/2}`` (1 where either is zero)."""
    a = np.linalg.norm(into, axis=axis)
    b = np.linalg.norm(out, axis=1 - axis)
    ok = (a > 0) & (b > 0)
    return np.where(ok, np.sqrt(np.where(ok, b, 1.0) / np.where(ok, a, 1.0)), 1.0)


def sampled_loop(plant, controller, blocks, *, computation_delay: float = 0.0) -> SampledLoop:
    r"""The sampled-data loop of ``plant`` (continuous, parameters on its first channels) and ``controller``
    (discrete, ``dt = T``, ``y → u`` on the plant's last outputs/inputs), see the module docstring.

    ``blocks``: the repetitions ``r_k`` of the real parameters (``[1] * 9`` for nine scalars), or their number
    as an int (0: the loop without parameters). ``computation_delay``: τ ∈ [0, T] seconds between a sample and its command."""
    a, b, c, d, tp = system_data(plant)
    ak, bk, ck, dk, T = system_data(controller)
    if tp:
        raise MuInputError(f"plant must be continuous-time (dt = 0), got dt = {tp}")
    if not T:
        raise MuInputError("controller must be discrete-time with a numeric period dt = T (discretise it first)")
    if isinstance(blocks, (int, np.integer)) and not isinstance(blocks, bool):
        blocks = [1] * int(blocks)
    try:
        reps = [int(r) for r in blocks]
    except (TypeError, ValueError):
        raise MuInputError(f"blocks must be a list of positive repetitions or a count, got {blocks!r}") from None
    if any(r < 1 for r in reps) or any(r != x for r, x in zip(reps, blocks)):
        raise MuInputError(f"blocks must be positive integers, got {blocks!r}")
    nd = sum(reps)
    nmeas, ncon = dk.shape[1], dk.shape[0]
    if nd + nmeas > d.shape[0] or nd + ncon > d.shape[1]:
        raise MuInputError(f"plant ({d.shape[0]}×{d.shape[1]}) has too few channels for {nd} parameter channels "
                           f"and a {ncon}×{nmeas} controller")
    try:
        tau = float(computation_delay)
    except (TypeError, ValueError):
        raise MuInputError(f"computation_delay must be a number of seconds, got {computation_delay!r}") from None
    if not (math.isfinite(tau) and 0.0 <= tau <= T * (1 + 1e-12)):
        raise MuInputError(f"computation_delay must be in [0, T] = [0, {T:g}] s, got {computation_delay!r}")
    tau = min(tau, T)
    n = a.shape[0]
    b1, b2 = b[:, :nd], b[:, -ncon:]
    c1, c2 = c[:nd], c[-nmeas:]
    d11, d12, d21, d22 = d[:nd, :nd], d[:nd, -ncon:], d[-nmeas:, :nd], d[-nmeas:, -ncon:]
    # modal plant and controller coordinates, commands and measurements of unit size: similarity and
    # channel scalings leave A_cl's spectrum as it is
    sp, sk = _modal(a), _modal(ak)
    spi, ski = np.linalg.inv(sp), np.linalg.inv(sk)
    a, b1, b2, c1, c2 = spi @ a @ sp, spi @ b1, spi @ b2, c1 @ sp, c2 @ sp
    ck, bk = ck @ sk, ski @ bk
    su = _balance(b2, np.hstack([ck, dk]), axis=0)
    b2, d12, d22 = b2 * su, d12 * su, d22 * su
    sy = _balance(np.hstack([c2, d21]).T, np.vstack([bk, dk]).T, axis=0)
    c2, d21, d22 = c2 * sy[:, None], d21 * sy[:, None], d22 * sy[:, None]
    ak, bk, ck, dk = ski @ ak @ sk, bk / sy, ck / su[:, None], dk / su[:, None] / sy[None, :]
    if np.any(d11 != 0):
        raise MuInputError("the parameter channels have feedthrough (D11 ≠ 0): the plant is not affine in δ")
    starts = np.cumsum([0] + reps)
    zk = np.zeros((len(reps), n + ncon, n + ncon))
    c2k = np.zeros((len(reps), nmeas, n))
    for k, (s0, s1) in enumerate(zip(starts[:-1], starts[1:])):
        if np.any(d21[:, s0:s1] @ d12[s0:s1] != 0):
            raise MuInputError(f"parameter {k} reaches u → y directly (D21·Δ·D12 ≠ 0): D22 would depend on δ")
        zk[k, :n, :n] = b1[:, s0:s1] @ c1[s0:s1]
        zk[k, :n, n:] = b1[:, s0:s1] @ d12[s0:s1]
        c2k[k] = d21[:, s0:s1] @ c1[s0:s1]
    z0 = np.zeros((n + ncon, n + ncon))
    z0[:n, :n], z0[:n, n:] = a, b2
    if np.linalg.cond(np.eye(ncon) - dk @ d22) > 1e12:
        raise MuInputError("I − D_K·D22 is singular: the sampled loop is ill-posed")
    zu = np.vstack([b1, np.zeros((ncon, nd))])
    zw = np.hstack([c1, d12])
    return SampledLoop(n=n, z0=z0, zk=zk, zu=zu, zw=zw, reps=tuple(reps), c20=c2, c2k=c2k, d22=d22,
                       controller=(ak, bk, ck, dk), period=T, delay=tau)
