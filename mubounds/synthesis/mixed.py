r"""Mixed real/complex μ-synthesis by D,G-K iteration (Young's scaled complex form of the mixed bound).

The generalised plant ``P`` maps ``[w; u] → [z; y]`` (last ``nmeas`` outputs measured, last ``ncon`` inputs
controls); ``w``/``z`` carry the channels of ``blk`` (μ-Tools rows: real scalars ``[-1, 0]``, complex scalars
``[1, 0]``, full blocks ``[r, c]``; the last block is the reference, ``d ≡ 1``).

**The bound as a scaled complex norm.** For ``M`` p×m the Fan–Tits–Doyle bound holds at level β with
``P = D²`` and ``G`` (real ``g_i`` at the ``(z_i, w_i)`` place of each real scalar) when
``Mᴴ P_z M + j(Mᴴ G − Gᴴ M) − β² P_w ⪯ 0``. Congruence with ``D_w⁻¹`` and division by β² give, with
``N = D_z M D_w⁻¹/β`` and ``Γ = D_z⁻¹ G D_w⁻¹/β`` (entries ``γ_i = g_i/(d_i² β)``),

.. math::  N^H N + j(N^H Γ − Γ^H N) \preceq I \iff (N + jΓ)^H (N + jΓ) \preceq I + Γ^H Γ
           \iff \bar\sigma\big((N + jΓ)\,W\big) \le 1,\quad W = (I + Γ^H Γ)^{-1/2}

(the one-sided form of Young's ``σ̄((I+G²)^{-1/4}(DMD⁻¹/β − jG)(I+G²)^{-1/4}) ≤ 1``). Conversely
``σ̄((N + jΓ)W) ≤ ρ ≤ 1`` gives ``Nᴴ N + j(…) ⪯ ρ² I − (1 − ρ²)Γᴴ Γ ⪯ ρ² I``, i.e. ``μ(M) ≤ ρ β``.

**K-step.** Stable minimum-phase fits ``l_i(s)`` with ``|l_i(jω)| ≈ d_i(ω)`` (z side), ``r_i(s)`` with
``|r_i(jω)| ≈ w_i(ω)/(β d_i(ω))`` (w side) and, for each real channel, a stable shift ``S_i(s)`` on its
``(z_i, w_i)`` entry with ``S_i(jω) ≈ jγ_i(ω) w_i(ω) · ph l_i(jω) · ph r_i(jω)`` (``ph x = x/|x|``). Then
``L M R + S = U_L (N + jΓ) W U_R`` with diagonal unitary ``U_L, U_R``, so σ̄ is unchanged and the K-step is
the H∞ problem ``min_K ‖F_l(P_s, K)‖∞`` on ``P_s = diag(L, I_y) P diag(R, I_u) + [[S, 0], [0, 0]]``
(:mod:`.dk` ``_k_step``: every γ verified, synthesised 1 % above the optimum). A K-step γ < 1
certifies ``μ ≤ γ β`` up to the fit errors. β is the peak mixed μ of the current iterate.

**D,G-step.** :func:`mubounds.upper.mu_upper` with the *mixed* structure on the closed loop gives per
frequency ``P_z, P_w, G``; :func:`mixed_scalings` turns them into ``d_i(ω)`` and ``γ_i(ω)``. The magnitudes
are fitted by :func:`~.dscale_fit.fit_magnitude` (weighted towards frequencies where μ is near its peak),
the shifts by :func:`fit_shift`. A stable real-rational ``S_i`` cannot be purely imaginary along the whole
axis, so ``S_i`` is only approximately right; fit errors cost optimality, never soundness: every iterate is
judged by the mixed μ upper bound of the *unscaled* closed loop, and the best one is returned.

Repeated scalar blocks (``r > 1``) would need matrix-valued scalings and are not supported. Nothing here
knows about any particular plant.

Status: every piece is checked (tests/test_mixed_synthesis.py), but the iteration does *not yet improve* on
complex D-K: the pointwise ``γ_i(ω)`` are non-smooth, so the rational fits cannot reproduce the pointwise
value. The best iterate is returned, so the result is never worse than iterate 0. The route that did
improve on complex D-K needs no G fits: :mod:`mubounds.synthesis.direct` (docs/decisions/0010).
"""

from __future__ import annotations

import logging
import math
import time
from dataclasses import dataclass, field

import control
import numpy as np

from ..errors import MuInputError
from ..structure import BlockStructure, as_structure
from .dk import _k_step, check_synthesis_inputs
from .dscale_fit import MagnitudeFit, _cascade, fit_magnitude
from .dscalings import _diag_system
from .hinf import frequency_response
from .reduction import _evaluate

__all__ = ["ShiftFit", "fit_shift", "mixed_structure", "mixed_scalings", "mixed_scaled_plant", "DGKRecord", "DGKResult",
           "dgk_iteration"]

log = logging.getLogger(__name__)

#: d-ratio clip (keeps log d finite when a block's scaling goes to zero) and |γ| clip (G → ∞ at the optimum).
_D_CLIP = 1e8
_G_CLIP = 1e3


def mixed_structure(blk) -> BlockStructure:
    """``blk`` as a structure D,G-K can scale: scalar blocks unrepeated, at least two blocks."""
    s = as_structure(blk)
    if any(b.is_scalar and b.rows > 1 for b in s.blocks):
        raise MuInputError("dgk_iteration: repeated scalar blocks need matrix scalings and are not supported")
    if len(s) < 2:
        raise MuInputError("dgk_iteration needs at least two blocks (nothing to scale with one)")
    return s


# ==================================================================================================
# scalings from the mixed bound

def mixed_scalings(bounds, blk, beta) -> tuple[np.ndarray, np.ndarray]:
    r"""``(d, γ)``, each nω × nblocks, from a mixed :func:`mu_upper` stack at level ``beta`` (scalar or per
    point): ``d_i = (P_i / P_last)^{1/2}`` (clipped to ``[1e-8, 1e8]``) and, for real scalars,
    ``γ_i = g_i / (P_i β)`` (``Γ = D_z⁻¹ G D_w⁻¹/β``, clipped to ±1e3); ``γ_i = 0`` for complex blocks."""
    s = as_structure(blk)
    beta = np.broadcast_to(np.asarray(beta, float), (len(bounds),))
    d = np.empty((len(bounds), len(s)))
    gam = np.zeros((len(bounds), len(s)))
    for k, pt in enumerate(bounds):
        sc = pt.scalings
        pw = np.real(np.diag(sc.pw))
        p = np.array([max(float(np.mean(pw[s.w_slice(i)])), 0.0) for i in range(len(s))])
        ref = p[-1] if p[-1] > 0 else max(float(np.max(p)), 1e-300) / _D_CLIP ** 2
        d[k] = np.clip(np.sqrt(p / ref), 1.0 / _D_CLIP, _D_CLIP)
        if sc.g is None:
            continue
        for i, b in enumerate(s.blocks):
            if b.is_real and p[i] > 0:
                g = float(np.real(sc.g[s.z_slice(i), s.w_slice(i)][0, 0]))
                gam[k, i] = np.clip(g / (p[i] * beta[k]), -_G_CLIP, _G_CLIP)
    return d, gam


# ==================================================================================================
# the shift fit

@dataclass(frozen=True)
class ShiftFit:
    """A stable SISO ``S(s)`` fitted to complex data: ``max_error`` is ``max_ω weight·|S(jω) − target|``
    (weight normalised to max 1), ``max_abs_error`` the unweighted maximum, ``order`` its states."""

    system: control.StateSpace = field(repr=False)
    order: int
    max_error: float
    max_abs_error: float
    full_order: int

    def response(self, omega) -> np.ndarray:
        return frequency_response(self.system, omega)[:, 0, 0]


def _zero_system() -> control.StateSpace:
    return control.ss(np.zeros((0, 0)), np.zeros((0, 1)), np.zeros((1, 0)), [[0.0]])


def fit_shift(omega, target, weight=None, *, poles_per_decade: float = 2.0, tol: float = 0.02,
              ridge: float = 1e-9) -> ShiftFit:
    r"""Stable real-rational ``S(s) ≈ target(jω)`` (complex data on ``omega > 0``).

    Linear least squares for real ``c`` in ``S(s) = c_0 + Σ_k c_k p_k/(s + p_k)`` on fixed stable poles
    ``p_k`` log-spaced half a decade beyond the data (``poles_per_decade``), weighted by ``weight``, with
    a small ridge ``ridge·‖A‖²`` for the nearly collinear basis; then balanced truncation to the smallest
    order whose weighted error stays ≤ ``max(tol, 1.1 × the full fit's)``. Stable by construction.
    """
    omega = np.asarray(omega, float).ravel()
    t = np.asarray(target, complex).ravel()
    if omega.shape != t.shape or omega.size == 0 or np.any(omega <= 0):
        raise MuInputError("fit_shift: omega (positive) and target must be non-empty, of the same length")
    w = np.ones_like(omega) if weight is None else np.asarray(weight, float).ravel()
    w = w / np.max(w)
    if np.max(np.abs(t)) <= tol / 10:   # nothing worth states
        err = float(np.max(w * np.abs(t)))
        return ShiftFit(_zero_system(), 0, err, float(np.max(np.abs(t))), 0)
    lo, hi = math.log10(omega.min()) - 0.5, math.log10(omega.max()) + 0.5
    p = np.logspace(lo, hi, max(2, int(math.ceil(poles_per_decade * (hi - lo))) + 1))
    phi = np.hstack([np.ones((omega.size, 1)), p[None, :] / (1j * omega[:, None] + p[None, :])])
    sw = np.sqrt(w)[:, None]
    A = np.vstack([(sw * phi).real, (sw * phi).imag])
    b = np.concatenate([(sw[:, 0] * t).real, (sw[:, 0] * t).imag])
    lam = ridge * np.linalg.norm(A, 2) ** 2
    c = np.linalg.solve(A.T @ A + lam * np.eye(A.shape[1]), A.T @ b)
    cb = np.sqrt(np.maximum(np.abs(c[1:] * p), 1e-300))
    full = control.ss(-np.diag(p), cb[:, None], (c[1:] * p / cb)[None, :], [[c[0]]])

    def errors(sys):
        e = np.abs(frequency_response(sys, omega)[:, 0, 0] - t)
        return float(np.max(w * e)), float(np.max(e))

    e_full = errors(full)
    limit = max(tol, 1.1 * e_full[0])
    best = (full, *e_full)
    for r in range(1, p.size):
        try:
            red = control.balred(full, r, method="truncate")
        except Exception:  # noqa: BLE001 - SLICOT refuses (e.g. numerically minimal already): keep looking
            continue
        if red.nstates and not np.all(np.linalg.eigvals(red.A).real < 0):
            continue
        e = errors(red)
        if e[0] <= limit:
            best = (red, *e)
            break
    sys, e_w, e_abs = best
    return ShiftFit(control.ss(sys.A, sys.B, sys.C, sys.D), int(sys.nstates), e_w, e_abs, int(p.size))


# ==================================================================================================
# scaled plant

def _siso_response(sys, omega) -> np.ndarray:
    return frequency_response(sys, omega)[:, 0, 0]


def _const(k: float) -> control.StateSpace:
    return control.ss(np.zeros((0, 0)), np.zeros((0, 1)), np.zeros((1, 0)), [[float(k)]])


def mixed_scaled_plant(plant: control.StateSpace, blk, nmeas: int, ncon: int, left, right, shifts
                       ) -> control.StateSpace:
    r"""``P_s = diag(L, I_y) P diag(R, I_u) + [[S, 0], [0, 0]]`` (module docstring).

    ``left[i]`` / ``right[i]`` are SISO systems (``None``: unit gain) applied to every z / w channel of block
    i; ``shifts[i]`` a SISO system (or ``None``) on the ``(z_i, w_i)`` entry of scalar block i.
    """
    s = as_structure(blk)
    if not (len(left) == len(right) == len(shifts) == len(s)):
        raise MuInputError(f"need one left, right and shift entry per block ({len(s)})")
    lt, rt = [], []
    for i, b in enumerate(s.blocks):
        lt += [left[i]] * b.cols
        rt += [right[i]] * b.rows
    Ps = _diag_system(lt + [None] * nmeas) * plant * _diag_system(rt + [None] * ncon)
    used = [i for i, sh in enumerate(shifts) if sh is not None and (sh.nstates or np.any(sh.D))]
    if used:
        if any(not s.blocks[i].is_scalar for i in used):
            raise MuInputError("shifts only apply to scalar blocks")
        Sd = _diag_system([shifts[i] for i in used])
        ein = np.zeros((len(used), plant.ninputs))
        eout = np.zeros((plant.noutputs, len(used)))
        for k, i in enumerate(used):
            ein[k, s.w_slice(i).start] = 1.0
            eout[s.z_slice(i).start, k] = 1.0
        Sfull = control.ss(Sd.A, Sd.B @ ein, eout @ Sd.C, eout @ Sd.D @ ein)
        Ps = control.parallel(Ps, Sfull)
    return control.ss(Ps.A, Ps.B, Ps.C, Ps.D, inputs=list(plant.input_labels),
                      outputs=list(plant.output_labels), name=f"{plant.name}_dg_scaled")


def _scaled_response(H, s: BlockStructure, omega, left, right, shifts) -> np.ndarray:
    """``L(jω) H R(jω) + S(jω)`` on the grid (the K-step's view of the current closed loop)."""
    one = np.ones(omega.size, complex)
    lz = np.concatenate([np.repeat((one if left[i] is None else _siso_response(left[i], omega))[:, None],
                                   b.cols, axis=1) for i, b in enumerate(s.blocks)], axis=1)
    rw = np.concatenate([np.repeat((one if right[i] is None else _siso_response(right[i], omega))[:, None],
                                   b.rows, axis=1) for i, b in enumerate(s.blocks)], axis=1)
    out = lz[:, :, None] * H * rw[:, None, :]
    for i, sh in enumerate(shifts):
        if sh is not None:
            out[:, s.z_slice(i).start, s.w_slice(i).start] += _siso_response(sh, omega)
    return out


@dataclass(frozen=True)
class _Scaling:
    left: list
    right: list
    shifts: list
    d_orders: tuple
    r_orders: tuple
    s_orders: tuple
    fit_peak: float
    max_shift_error: float
    beta: float


def _mag_factor(th, omega):
    """``l(jω)`` and ``∂ ln l/∂θ`` (nω × len θ) for ``θ = (ln k, ln z, ln p)``, l = k∏(s+z)/∏(s+p)."""
    n = (th.size - 1) // 2
    z, p = np.exp(th[1:n + 1]), np.exp(th[n + 1:])
    jw = 1j * omega[:, None]
    val = np.exp(th[0]) * np.prod((jw + z) / (jw + p), axis=1) if n else np.full(omega.size, np.exp(th[0]),
                                                                               complex)
    dlog = np.hstack([np.ones((omega.size, 1)), z / (jw + z), -p / (jw + p)])
    return val, dlog


def _dg_step(H, s: BlockStructure, omega, ub, mu, beta, *, fit_order, shift_tol, weight_power,
             weight_floor, fit_starts, seed, poles_per_decade, target_floor: float = 0.3,
             q_schedule=(20.0, 80.0, 300.0), refine_iter: int = 200, root_range: float = 1.0) -> _Scaling:
    r"""Fit the D,G scalings of the stack ``ub`` at level β.

    1. Start: log least-squares fits (:func:`~mubounds.synthesis.dscale_fit.fit_magnitude`, order ``fit_order``) of
       ``d_i`` (z side) and, for real channels, ``w_i/(β d_i)`` (w side; ``1/(β l_i)`` exactly for complex
       ones), and linear least squares for the shifts ``S_i = c_0 + Σ c_k p_k/(s + p_k)`` on fixed poles.
    2. Joint refinement of all parameters (L-BFGS-B, analytic gradient) of the smooth maximum
       ``(1/q) ln Σ_{ω,k} (σ_k(L H R + S)/t)^q`` over every singular value at every point, ``t(ω)`` the
       exact scaled value ``σ̄((N + jΓ)W)`` (floored at ``target_floor``): the fits only have to keep the
       K-step's view of the current loop at or below what the pointwise scalings give, wherever it matters.
    3. Each shift is reduced by balanced truncation (:func:`fit_shift`'s rule, on the refined response).
    """
    d, gam = mixed_scalings(ub, s, beta)
    nb = len(s)
    weight = (mu / np.max(mu)) ** weight_power + weight_floor
    weight = weight / np.max(weight)
    order = int(fit_order)
    real = [i for i, b in enumerate(s.blocks) if b.is_real]
    wmag = 1.0 / np.sqrt(1.0 + gam ** 2)
    # exact pointwise scaled value (what the fits should reproduce)
    dz = np.concatenate([np.repeat(d[:, [i]], b.cols, axis=1) for i, b in enumerate(s.blocks)], axis=1)
    dw = np.concatenate([np.repeat(d[:, [i]], b.rows, axis=1) for i, b in enumerate(s.blocks)], axis=1)
    ww = np.concatenate([np.repeat(wmag[:, [i]], b.rows, axis=1) for i, b in enumerate(s.blocks)], axis=1)
    exact = dz[:, :, None] * H / (beta * dw[:, None, :])
    for i in real:
        exact[:, s.z_slice(i).start, s.w_slice(i).start] += 1j * gam[:, i]
    exact = exact * ww[:, None, :]
    target = np.maximum(np.linalg.svd(exact, compute_uv=False)[:, 0], target_floor)
    # 1. starting fits
    th_l = {i: _theta(fit_magnitude(omega, d[:, i], order, weight, starts=fit_starts, seed=seed + 97 * i,
                                    root_range=root_range)) for i in range(nb - 1)}
    th_r = {i: _theta(fit_magnitude(omega, wmag[:, i] / (beta * d[:, i]), order, weight, starts=fit_starts,
                                    seed=seed + 97 * i + 31, root_range=root_range)) for i in real}
    # 2. joint refinement of the magnitudes (the shifts follow from them, see _objective)
    keys = [("l", i) for i in th_l] + [("r", i) for i in th_r]
    init = {**{("l", i): v for i, v in th_l.items()}, **{("r", i): v for i, v in th_r.items()}}
    sizes = [init[k].size for k in keys]
    offs = np.concatenate([[0], np.cumsum(sizes)]).astype(int)
    rlo, rhi = math.log(omega.min() / root_range), math.log(omega.max() * root_range)
    bnds = []
    for n in sizes:
        bnds += [(None, None)] + [(rlo, rhi)] * (n - 1)
    fun, build, peak_ratio = _objective(H, s, omega, beta, target, keys, offs,
                                        {i: gam[:, i] for i in real})

    from scipy.optimize import minimize
    x = np.concatenate([init[k] for k in keys])
    best_x, best_r = x.copy(), peak_ratio(x)
    for q in q_schedule:
        sol = minimize(fun, x, args=(q,), jac=True, method="L-BFGS-B", bounds=bnds,
                       options={"maxiter": refine_iter, "ftol": 1e-12, "gtol": 1e-9})
        x = sol.x
        r = peak_ratio(x)
        if r < best_r:
            best_x, best_r = x.copy(), r
    log.debug("    joint refinement: peak ratio to the pointwise scaled value %.4f", best_r)
    prm = _unpack(best_x, keys, offs)
    # 3. systems
    left, right, shifts = [None] * nb, [None] * nb, [None] * nb
    s_orders, s_err = [], 0.0
    for i in range(nb):
        if ("l", i) in prm:
            left[i] = _cascade_of(prm[("l", i)])
        if ("r", i) in prm:
            right[i] = _cascade_of(prm[("r", i)])
        elif left[i] is not None:
            right[i] = _const(1.0 / beta) * _cascade_of(prm[("l", i)], inverse=True)
        else:
            right[i] = _const(1.0 / beta)
    exact_shift = build(best_x)[4]
    for i in real:
        sf = fit_shift(omega, exact_shift[i], weight, tol=shift_tol, poles_per_decade=poles_per_decade)
        shifts[i] = sf.system
        s_orders.append(sf.order)
        s_err = max(s_err, sf.max_error)
    Hs = _scaled_response(H, s, omega, left, right, shifts)
    fit_peak = float(np.max(np.linalg.svd(Hs, compute_uv=False)[:, 0]))
    orders = tuple((len(prm[("l", i)]) - 1) // 2 for i in range(nb - 1))
    r_orders = tuple((len(prm[("r", i)]) - 1) // 2 if ("r", i) in prm else (orders[i] if i < nb - 1 else 0)
                     for i in range(nb))
    return _Scaling(left, right, shifts, orders, r_orders, tuple(s_orders), fit_peak, s_err, float(beta))


def _objective(H, s: BlockStructure, omega, beta, target, keys, offs, gam):
    r"""``(fun, build, peak_ratio)`` of the joint D,G-fit refinement (see :func:`_dg_step`).

    ``x`` holds the log-parameters of ``l_i`` and (real channels) ``r_i``; complex channels have
    ``r_i = 1/(β l_i)``. Each real channel's shift follows from them and the pointwise ``γ_i`` (``gam[i]``):
    with the column scale ``w = β|l_i r_i|``, ``S_i = j·sign γ_i·max(|γ_i| w, (1 − w²)^{1/2}_+)·ph l_i·ph r_i``:
    the shift ``jγ'w`` with ``|γ'| w ≥ (1 − w²)^{1/2}`` has ``w ≥ (1 + γ'²)^{-1/2}``, a column scale at least
    the one the bound needs (only more conservative: ``σ̄(X W E) ≤ σ̄(X W)`` for diagonal ``0 ⪯ E ⪯ I``), so
    every ``x`` is a valid mixed-μ scaling at the grid points. ``fun(x, q)``: smooth maximum and its analytic gradient;
    ``build(x)`` → ``(prm, X, Hs, (ld, rd), S)``; ``peak_ratio(x)`` the exact ``max σ̄(Hs)/target``.
    """
    nb = len(s)
    zi = {i: s.z_slice(i) for i in range(nb)}
    wi = {i: s.w_slice(i) for i in range(nb)}
    lt = np.log(target)[:, None]
    real = sorted(gam)

    def build(x):
        prm = _unpack(x, keys, offs)
        lv, ld, rv, rd = {}, {}, {}, {}
        for i in range(nb):
            if ("l", i) in prm:
                lv[i], ld[i] = _mag_factor(prm[("l", i)], omega)
            else:
                lv[i], ld[i] = np.ones(omega.size, complex), None
            if ("r", i) in prm:
                rv[i], rd[i] = _mag_factor(prm[("r", i)], omega)
            else:   # complex channel: r = 1/(β l), tied to l
                rv[i], rd[i] = 1.0 / (beta * lv[i]), None
        lz = np.concatenate([np.repeat(lv[i][:, None], b.cols, axis=1) for i, b in enumerate(s.blocks)], axis=1)
        rw = np.concatenate([np.repeat(rv[i][:, None], b.rows, axis=1) for i, b in enumerate(s.blocks)], axis=1)
        X = lz[:, :, None] * H * rw[:, None, :]
        Hs = X.copy()
        S, dS = {}, {}
        for i in real:
            w = beta * np.abs(lv[i] * rv[i])
            cap = np.sqrt(np.clip(1.0 - w ** 2, 0.0, None))          # smallest |γ| w valid with column scale w
            free = np.abs(gam[i]) * w > cap
            S[i] = 1j * np.sign(gam[i]) * np.where(free, np.abs(gam[i]) * w, cap) * _phase(lv[i]) * _phase(rv[i])
            dS[i] = np.where(free, 1.0, np.where(w < 1.0, -w ** 2 / np.maximum(1.0 - w ** 2, 1e-6), 0.0))
            Hs[:, zi[i].start, wi[i].start] += S[i]
        return prm, X, Hs, (ld, rd, dS), S

    def fun(x, q):
        prm, X, Hs, (ld, rd, dS), S = build(x)
        u, sv, vh = np.linalg.svd(Hs, full_matrices=False)
        ls = np.log(np.maximum(sv, 1e-300)) - lt
        top = float(np.max(ls))
        e = np.exp(q * (ls - top))
        tot = float(np.sum(e))
        f = top + math.log(tot) / q
        wgt = (e / tot) / np.maximum(sv, 1e-300)               # ∂f/∂σ_k per point
        v = vh.conj().transpose(0, 2, 1)                        # (nω, m, k)
        Xv = X @ v                                              # (nω, p, k)
        uX = u.conj().transpose(0, 2, 1) @ X                    # (nω, k, m)
        sa = {i: np.sum(wgt * u[:, zi[i].start, :].conj() * v[:, wi[i].start, :], axis=1) * S[i]
              for i in real}                                    # Σ_k ∂f/∂σ_k ū_z v_w S_i
        g = np.zeros_like(x)
        for j, (kind, i) in enumerate(keys):
            if kind == "l":
                A = np.sum(u[:, zi[i], :].conj() * Xv[:, zi[i], :], axis=1)   # (nω, k)
                if ("r", i) not in prm:   # tied complex channel: r = 1/(β l)
                    A = A - np.sum(uX[:, :, wi[i]] * v[:, wi[i], :].transpose(0, 2, 1), axis=2)
                dl = ld[i]
            else:
                A = np.sum(uX[:, :, wi[i]] * v[:, wi[i], :].transpose(0, 2, 1), axis=2)
                dl = rd[i]
            gj = np.real(np.sum(wgt * A, axis=1)[None, :] @ dl)[0]
            if i in S:   # the shift moves with l_i and r_i: ∂ln S = ∂ln|S|/∂ln w·Re ∂ln l + j Im ∂ln l
                gj = gj + np.real(sa[i] @ (dS[i][:, None] * dl.real + 1j * dl.imag))
            g[offs[j]:offs[j + 1]] = gj
        return f, g

    def peak_ratio(x):
        return float(np.max(np.linalg.svd(build(x)[2], compute_uv=False)[:, 0] / target))

    return fun, build, peak_ratio


def _unpack(x, keys, offs):
    return {k: x[offs[j]:offs[j + 1]] for j, k in enumerate(keys)}


def _theta(f: MagnitudeFit) -> np.ndarray:
    return np.concatenate([[math.log(f.gain)], np.log(f.zeros), np.log(f.poles)])


def _cascade_of(th, inverse: bool = False) -> control.StateSpace:
    n = (th.size - 1) // 2
    k, z, p = math.exp(th[0]), np.exp(th[1:n + 1]), np.exp(th[n + 1:])
    return _cascade(1.0 / k, p, z) if inverse else _cascade(k, z, p)


def _phase(x):
    a = np.abs(x)
    return np.where(a > 0, x / np.where(a > 0, a, 1.0), 1.0)


# ==================================================================================================
# the iteration

@dataclass(frozen=True)
class DGKRecord:
    r"""One D,G-K iterate. ``mu_peak`` is the peak *mixed* μ upper bound of the unscaled closed loop on the
    grid (at ``mu_peak_frequency``); ``beta`` the level of the scalings that built this iterate's plant,
    ``fit_peak`` ``max_ω σ̄(L H R + S)`` of those fits on the previous closed loop (≈ 1 for exact fits),
    ``gamma`` / ``gamma_opt`` the synthesised / smallest verified γ of the K-step (nan for a given
    controller), ``d_orders``/``r_orders``/``shift_orders`` the fit orders (empty for iterate 0)."""

    iteration: int
    mu_peak: float
    mu_peak_frequency: float
    order: int
    beta: float
    fit_peak: float
    gamma: float
    gamma_opt: float
    d_orders: tuple[int, ...]
    r_orders: tuple[int, ...]
    shift_orders: tuple[int, ...]
    max_shift_error: float
    seconds: float
    mu_warnings: int = 0

    def as_dict(self) -> dict:
        return {k: (list(v) if isinstance(v, tuple) else v) for k, v in self.__dict__.items()}


@dataclass(frozen=True)
class DGKResult:
    """Outcome of :func:`dgk_iteration`: ``controller`` the iterate with the smallest evaluated peak mixed μ
    (``best_iteration``), ``mu`` its bound on ``omega``; all iterates in ``controllers`` / ``records``."""

    controller: control.StateSpace = field(repr=False)
    best_iteration: int
    records: tuple[DGKRecord, ...]
    omega: np.ndarray = field(repr=False)
    mu: np.ndarray = field(repr=False)
    controllers: tuple = field(repr=False)
    seconds: float = 0.0
    status: str = "ok"

    @property
    def mu_peak(self) -> float:
        return self.records[self.best_iteration].mu_peak

    def table(self) -> str:
        head = (f"{'it':>3} {'mu_peak':>8} {'at w':>8} {'beta':>7} {'fit_pk':>7} {'gamma':>7} {'order':>5} "
                f"{'time':>6}  d / r / shift orders")
        rows = [f"{r.iteration:>3} {r.mu_peak:>8.4f} {r.mu_peak_frequency:>8.3g} {r.beta:>7.4f} "
                f"{r.fit_peak:>7.4f} {r.gamma:>7.4f} {r.order:>5} {r.seconds:>5.0f}s  "
                f"{' '.join(map(str, r.d_orders)) or '-'} / {' '.join(map(str, r.r_orders)) or '-'} / "
                f"{' '.join(map(str, r.shift_orders)) or '-'}" for r in self.records]
        return "\n".join([head] + rows)


def _extended_grid(omega, hinf_omega, per_decade: float = 3.0) -> np.ndarray:
    """``omega`` plus log-spaced points out to a decade beyond the K-step's γ-test grid: fits extrapolated
    beyond their data blow the scaled plant up there (docs/decisions/0010), and sb10fd's γ is the norm over
    all frequencies."""
    lo, hi = float(np.min(hinf_omega[hinf_omega > 0])) / 10, float(np.max(hinf_omega)) * 10
    extra = []
    if lo < omega.min() / 1.5:
        n = max(1, int(math.ceil(per_decade * math.log10(omega.min() / lo))))
        extra.append(np.logspace(math.log10(lo), math.log10(omega.min()), n + 1)[:-1])
    if hi > omega.max() * 1.5:
        n = max(1, int(math.ceil(per_decade * math.log10(hi / omega.max()))))
        extra.append(np.logspace(math.log10(omega.max()), math.log10(hi), n + 1)[1:])
    return np.unique(np.concatenate([omega, *extra]))


def dgk_iteration(plant: control.StateSpace, blk, nmeas: int, ncon: int, omega, *, iterations: int = 4,
                  initial_controller: control.StateSpace | None = None, fit_order: int = 3,
                  shift_tol: float = 0.03, poles_per_decade: float = 2.0,
                  weight_power: float = 2.0, weight_floor: float = 0.02, fit_starts: int = 2,
                  gamma_tol: float = 0.004, gamma_margin: float = 0.01, hinf_omega=None,
                  mu_options: dict | None = None, stop_tol: float | None = None) -> DGKResult:
    r"""Mixed μ-synthesis by D,G-K iteration (module docstring).

    plant : generalised plant ``[w; u] → [z; y]``, ``w``/``z`` the channels of ``blk`` in order.
    blk : μ-Tools rows with real scalars ``[-1, 0]`` kept real; the last block is the reference (d ≡ 1).
    omega : D,G-step grid (rad/s, positive), extended by a few points per decade out to the range of
        ``hinf_omega``; the mixed μ that picks the best iterate is evaluated on the extended grid.
    iterations : D,G-K steps after iterate 0 (``initial_controller``, or the H∞ design on the unscaled
        plant when it is None).
    fit_order : order of every magnitude fit (d_i and the real channels' w_i/(β d_i)).
    shift_tol, poles_per_decade : :func:`fit_shift` settings. weight_power/_floor: fit weights
        ``(μ/max μ)^power + floor``.
    gamma_tol, gamma_margin, hinf_omega : the verified K-step (:mod:`mubounds.synthesis.dk`).
    stop_tol : stop when an iterate improves the best peak by less than this (relative).
    """
    t_start = time.perf_counter()
    if not isinstance(plant, control.StateSpace):
        raise MuInputError(f"plant must be a control.StateSpace, got {type(plant).__name__}")
    s = mixed_structure(blk)
    omega, hinf_omega = check_synthesis_inputs(plant, s, nmeas, ncon, omega, iterations, hinf_omega)
    nz, nw = plant.noutputs - nmeas, plant.ninputs - ncon
    omega = _extended_grid(omega, hinf_omega)
    mu_options = dict(mu_options or {})
    records, controllers = [], []
    best, mu_best, status = None, None, "ok"
    scal, k_info = None, (math.nan, math.nan)
    log.info("D,G-K: plant %dx%d (%d states), blk %s, %d points", plant.noutputs, plant.ninputs,
             plant.nstates, s.as_rows().tolist(), omega.size)
    for it in range(iterations + 1):
        t0 = time.perf_counter()
        if it == 0 and initial_controller is not None:
            K = initial_controller
        else:
            Ps = plant if scal is None else mixed_scaled_plant(plant, s, nmeas, ncon, scal.left, scal.right,
                                                               scal.shifts)
            log.info("  iteration %d: K-step on a %d-state plant", it, Ps.nstates)
            K, g_syn, g_opt, _ = _k_step(Ps, nmeas, ncon, None if scal is None else scal.fit_peak,
                                         gamma_tol=gamma_tol, gamma_margin=gamma_margin,
                                         hinf_omega=hinf_omega, log=log.info)
            k_info = (float(g_syn), float(g_opt))
        K = control.ss(K.A, K.B, K.C, K.D, inputs=list(plant.output_labels[nz:]),
                       outputs=list(plant.input_labels[nw:]), name=f"K_dgk{it}")
        mu, data, wpk, stable = _evaluate(plant, K, s, omega, "lmi", mu_options)
        peak = float(np.max(mu))
        prev_best = math.inf if best is None else records[best].mu_peak
        if stable and peak < prev_best:
            best, mu_best = it, mu
        controllers.append(K)
        records.append(DGKRecord(
            it, peak, wpk, int(K.nstates), math.nan if scal is None else scal.beta,
            math.nan if scal is None else scal.fit_peak, *(k_info if it or initial_controller is None
                                                            else (math.nan, math.nan)),
            () if scal is None else scal.d_orders, () if scal is None else scal.r_orders,
            () if scal is None else scal.s_orders, math.nan if scal is None else scal.max_shift_error,
            time.perf_counter() - t0, data[2] if data else 0))
        log.info("  iteration %d: peak mixed mu %.4f at %.3g rad/s, order %d", it, peak, wpk, K.nstates)
        if not stable:
            status = f"iteration {it}: closed loop unstable"
            break
        if stop_tol is not None and it > 0 and peak > prev_best * (1 - stop_tol):
            status = f"stopped at iteration {it}: improvement below {stop_tol:g}"
            break
        if it < iterations:
            H, ub, _ = data
            beta = peak
            t1 = time.perf_counter()
            sc = _dg_step(H, s, omega, ub, mu, beta, fit_order=fit_order,
                          shift_tol=shift_tol, weight_power=weight_power, weight_floor=weight_floor,
                          fit_starts=fit_starts, seed=it, poles_per_decade=poles_per_decade)
            scal = sc
            log.info("    D,G fits (%.1f s): d %s, r %s, shift %s; fitted scaled peak %.4f (shift error %.3g)",
                     time.perf_counter() - t1, sc.d_orders, sc.r_orders, sc.s_orders, sc.fit_peak,
                     sc.max_shift_error)
    if best is None:
        raise MuInputError(f"D,G-K: no stabilising iterate ({status})")
    return DGKResult(controller=controllers[best], best_iteration=best, records=tuple(records), omega=omega,
                     mu=np.asarray(mu_best), controllers=tuple(controllers),
                     seconds=time.perf_counter() - t_start, status=status)

