r"""Mixed μ-synthesis by direct descent on the controller (no G fitting).

The mixed upper bound of the closed loop ``M(jω) = F_l(P(jω), K(jω))`` at one frequency is
``β(M) = min_{P_z, P_w, G} β`` subject to ``Mᴴ P_z M + j(Mᴴ G − Gᴴ M) − β² P_w ⪯ 0``. For *fixed* scalings
``(P_z, P_w, G)`` the smallest certified level is ``β(M; P, G) = λ_max(P_w^{-1/2} A(M) P_w^{-1/2})^{1/2}``,
``A(M) = Mᴴ P_z M + j(Mᴴ G − Gᴴ M)`` — a valid upper bound of μ for *any* ``M`` (the eigenvalue test of
:mod:`mubounds.certificate`), equal to the LMI optimum at the ``M`` the scalings were computed for, with the
same gradient there where the top eigenvalue is simple (Danskin). With ``v`` the top generalised
eigenvector (``vᴴ P_w v = 1``) and ``x = P_z M v + jG v``, ``dβ² = 2 Re xᴴ dM v``.

With ``dM = L dK R`` (``L = P_12 (I − K P_22)^{-1}``, ``R = (I − P_22 K)^{-1} P_21``) and
``K(jω) = C_K (jωI − A_K)^{-1} B_K + D_K`` this gives the gradient of ``β`` with respect to every entry of
the controller's state-space matrices, at every grid frequency, in closed form.

**Iteration** (:func:`mixed_mu_descent`). From a stabilising controller ``K_0`` (e.g. complex D-K's):

1. D,G-step: :func:`mubounds.upper.mu_upper` with the *mixed* structure on the grid gives the scalings
   ``(P_z, P_w, G)(ω_k)`` at every point (nothing fitted: they are used pointwise).
2. K-step: minimise the smooth maximum ``(1/q) ln Σ_k exp(q ln β(M_k(θ); P_k, G_k))`` of the fixed-scaling
   bounds over the controller parameters ``θ = (A_K, B_K, C_K, D_K)`` (L-BFGS-B, analytic gradient) inside a
   box trust region around the current ``θ`` (scaled per matrix). Since every fixed-scaling value bounds μ
   at its point, the surrogate's maximum bounds the new closed loop's grid peak.
3. Accept the step if the closed loop is stable and the grid peak of the freshly computed mixed bound
   dropped; otherwise shrink the trust region. Repeat.

The grid certifies nothing between its points: every result must be judged by the whole-axis certificate
:func:`mubounds.mu_peak` of the unscaled closed loop (``certify=True`` does that for the returned
controller). The controller order stays the order of ``K_0``. Nothing here knows about any particular plant.
"""

from __future__ import annotations

import logging
import math
import time
from dataclasses import dataclass, field

import control
import numpy as np
import scipy.linalg as sla
import scipy.optimize as sopt

from ..errors import MuInputError
from ..structure import as_structure
from ..upper import mu_upper
from .hinf import frequency_response, lower_lft

__all__ = ["DescentRecord", "DescentResult", "mixed_mu_descent", "fixed_scaling_bound"]

log = logging.getLogger(__name__)


def _stack_scalings(ub, p: int, m: int):
    """``(P_z, W, G)`` stacks: ``W = L⁻¹`` with ``P_w = L Lᴴ`` (Cholesky), G zero where absent."""
    n = len(ub)
    pz = np.empty((n, p, p), complex)
    wi = np.empty((n, m, m), complex)
    g = np.zeros((n, p, m), complex)
    for k, pt in enumerate(ub):
        sc = pt.scalings
        s = float(np.max(np.abs(np.diag(sc.pw))))   # the bound is invariant under a positive factor
        pz[k] = sc.pz / s
        L = np.linalg.cholesky(0.5 * (sc.pw + sc.pw.conj().T) / s)
        wi[k] = sla.solve_triangular(L, np.eye(m), lower=True)
        if sc.g is not None:
            g[k] = sc.g / s
    return pz, wi, g


def fixed_scaling_bound(M, pz, wi, g, *, top: int = 0):
    r"""``β_k = λ_max(W_k A_k W_kᴴ)^{1/2}`` for the stacks ``M`` (n×p×m), ``P_z``, ``W = L⁻¹`` and ``G``
    (see :func:`_stack_scalings`). With ``top = r > 0`` returns ``(λ, x, v)`` instead: the ``r`` largest
    generalised eigenvalues (n×r, ascending), ``x_i = P_z M v_i + jG v_i`` (n×p×r) and ``v_i`` (n×m×r,
    ``v_iᴴ P_w v_i = 1``), so that ``dλ_i = 2 Re x_iᴴ dM v_i`` where ``λ_i`` is simple.

    At the LMI optimum the top eigenvalue is usually *multiple* (the optimal scalings balance several), so
    ``β`` is not differentiable there; :func:`mixed_mu_descent` therefore smooths over the top eigenvalues."""
    MhG = M.conj().transpose(0, 2, 1) @ g
    A = M.conj().transpose(0, 2, 1) @ pz @ M + 1j * (MhG - MhG.conj().transpose(0, 2, 1))
    C = wi @ A @ wi.conj().transpose(0, 2, 1)
    C = 0.5 * (C + C.conj().transpose(0, 2, 1))
    lam, U = np.linalg.eigh(C)
    if not top:
        return np.sqrt(np.maximum(lam[:, -1], 0.0))
    v = wi.conj().transpose(0, 2, 1) @ U[:, :, -top:]
    x = pz @ M @ v + 1j * (g @ v)
    return lam[:, -top:], x, v


def _block_scalings(ub, s):
    """Per point and block ``(ln p_i, h_i)`` from a mixed :func:`mu_upper` stack, normalised so that the last
    block has ``p = 1``: ``P = diag(p_i I)`` on both sides, ``G_i = p_i h_i`` for real scalars (h = 0 else).
    Needs scalar-multiple-of-identity scalings (unrepeated scalars and full blocks)."""
    nb = len(s)
    lp = np.zeros((len(ub), nb))
    h = np.zeros((len(ub), nb))
    for k, pt in enumerate(ub):
        sc = pt.scalings
        pw = np.real(np.diag(sc.pw))
        p = np.array([max(float(np.mean(pw[s.w_slice(i)])), 1e-300) for i in range(nb)])
        lp[k] = np.log(p / p[-1])
        if sc.g is not None:
            for i, b in enumerate(s.blocks):
                if b.is_real:
                    h[k, i] = float(np.real(sc.g[s.z_slice(i), s.w_slice(i)][0, 0])) / p[i]
    return lp, h


class _JointBound:
    r"""Top eigenvalues of the D,G pencil with *variable* diagonal scalings ``p_i = e^{s_i}`` and
    ``G_i = p_i h_i`` (real blocks), and the gradients of ``Σ c λ`` w.r.t. ``M``, ``s`` and ``h``.

    ``λ`` generalised eigenvalue of ``(A, P_w)``, ``vᴴ P_w v = 1``: ``dλ = vᴴ(dA − λ dP_w)v`` with
    ``∂/∂p_i: Σ_{z_i} |(Mv)_r|² − λ Σ_{w_i} |v_r|²`` and ``∂/∂g_i = −2 Im(conj((Mv)_{z_i}) v_{w_i})``."""

    def __init__(self, s):
        self.s = s
        nb = len(s)
        self.Ez = np.zeros((s.p, nb))
        self.Ew = np.zeros((s.m, nb))
        for i in range(nb):
            self.Ez[s.z_slice(i), i] = 1.0
            self.Ew[s.w_slice(i), i] = 1.0
        self.real = np.array([i for i, b in enumerate(s.blocks) if b.is_real], int)
        self.zr = np.array([s.z_slice(i).start for i in self.real], int)
        self.wr = np.array([s.w_slice(i).start for i in self.real], int)

    def __call__(self, M, lp, h, top):
        pb = np.exp(lp)                                   # n×nb
        pz = pb @ self.Ez.T                               # n×p
        pw = pb @ self.Ew.T                               # n×m
        gval = pb[:, self.real] * h[:, self.real]         # n×nr
        A = M.conj().transpose(0, 2, 1) @ (pz[:, :, None] * M)
        if self.real.size:
            Mz = M[:, self.zr, :]                         # n×nr×m rows of M at the real z places
            X = np.zeros(A.shape, complex)
            X[:, :, self.wr] = Mz.conj().transpose(0, 2, 1) * gval[:, None, :]   # Mᴴ G
            A = A + 1j * (X - X.conj().transpose(0, 2, 1))
        wsq = 1.0 / np.sqrt(pw)
        C = wsq[:, :, None] * A * wsq[:, None, :]
        C = 0.5 * (C + C.conj().transpose(0, 2, 1))
        lam, U = np.linalg.eigh(C)
        lam, U = lam[:, -top:], U[:, :, -top:]
        v = wsq[:, :, None] * U                           # n×m×r
        Mv = M @ v                                        # n×p×r
        x = pz[:, :, None] * Mv
        if self.real.size:
            x[:, self.zr, :] += 1j * gval[:, :, None] * v[:, self.wr, :]
        return lam, x, v, Mv, pb

    def scaling_gradient(self, c, lam, v, Mv, pb, h):
        """``∂(Σ c λ/2)/∂s`` and ``/∂h`` (n×nb each) for weights ``c`` (n×r; ``c = 2 ∂f/∂λ`` as in
        :func:`mixed_mu_descent`, whose M-gradient is ``Σ c Re xᴴ dM v``)."""
        c = 0.5 * c
        az = np.abs(Mv) ** 2                              # n×p×r
        aw = np.abs(v) ** 2                               # n×m×r
        dp = np.einsum("kpr,pb,kr->kb", az, self.Ez, c) - np.einsum("kmr,mb,kr->kb", aw, self.Ew, c * lam)
        gs = dp * pb
        gh = np.zeros_like(pb)
        if self.real.size:
            dg = np.sum(-2.0 * np.imag(Mv[:, self.zr, :].conj() * v[:, self.wr, :]) * c[:, None, :], axis=2)
            gh[:, self.real] = dg * pb[:, self.real]
            gs[:, self.real] += dg * pb[:, self.real] * h[:, self.real]
        gs[:, -1] = 0.0                                   # the reference block stays at p = 1
        return gs, gh


class _Loop:
    """Closed-loop frequency responses and gradients for a fixed plant grid and a variable controller."""

    def __init__(self, plant: control.StateSpace, nmeas: int, ncon: int, omega):
        self.plant, self.nmeas, self.ncon = plant, nmeas, ncon
        self.omega = np.asarray(omega, float)
        Pj = frequency_response(plant, self.omega)
        nz, nw = plant.noutputs - nmeas, plant.ninputs - ncon
        self.nz, self.nw = nz, nw
        self.P11, self.P12 = Pj[:, :nz, :nw], Pj[:, :nz, nw:]
        self.P21, self.P22 = Pj[:, nz:, :nw], Pj[:, nz:, nw:]
        self.jw = 1j * self.omega

    def response(self, ak, bk, ck, dk, *, parts: bool = False):
        n = ak.shape[0]
        if n:
            Phi_B = np.linalg.solve(self.jw[:, None, None] * np.eye(n) - ak[None], np.broadcast_to(
                bk, (self.omega.size, *bk.shape)).astype(complex))   # (jωI − A)^{-1} B
            Kj = ck[None] @ Phi_B + dk[None]
        else:
            Phi_B, Kj = None, np.broadcast_to(dk.astype(complex), (self.omega.size, *dk.shape))
        I_y = np.eye(self.nmeas)
        R = np.linalg.solve(I_y[None] - self.P22 @ Kj, self.P21)              # (I − P22 K)^{-1} P21
        M = self.P11 + self.P12 @ Kj @ R
        if not parts:
            return M
        I_u = np.eye(self.ncon)
        L = np.linalg.solve((I_u[None] - Kj @ self.P22).transpose(0, 2, 1),
                            self.P12.transpose(0, 2, 1)).transpose(0, 2, 1)   # P12 (I − K P22)^{-1}
        return M, L, R, Phi_B

    def gradient(self, X, L, R, Phi_B, ak, bk, ck, wts):
        r"""Gradients of ``Σ_k wts_k β_k`` w.r.t. (A_K, B_K, C_K, D_K) from ``dβ_k = Re⟨X_k, dM_k⟩``."""
        GK = (L.conj().transpose(0, 2, 1) @ X @ R.conj().transpose(0, 2, 1)) * wts[:, None, None]  # n×2×5
        gD = np.real(GK.sum(0))
        n = ak.shape[0]
        if not n:
            return np.zeros((0, 0)), np.zeros((0, self.nmeas)), np.zeros((self.ncon, 0)), gD
        # C Φ: solve (jωI − A)ᵀ Yᵀ = Cᵀ
        CPhi = np.linalg.solve((self.jw[:, None, None] * np.eye(n) - ak[None]).transpose(0, 2, 1),
                               np.broadcast_to(ck.T, (self.omega.size, *ck.T.shape)).astype(complex)
                               ).transpose(0, 2, 1)                                        # n_ω×2×n
        gC = np.real((GK @ Phi_B.conj().transpose(0, 2, 1)).sum(0))
        gB = np.real((CPhi.conj().transpose(0, 2, 1) @ GK).sum(0))
        gA = np.real((CPhi.conj().transpose(0, 2, 1) @ GK @ Phi_B.conj().transpose(0, 2, 1)).sum(0))
        return gA, gB, gC, gD


def _closed_loop_abscissa(plant, ak, bk, ck, dk, nmeas, ncon) -> float:
    K = control.ss(ak, bk, ck, dk) if ak.size else control.ss([], [], [], dk)
    try:
        cl = lower_lft(plant, K)
    except MuInputError:
        return math.inf
    return float(np.max(np.linalg.eigvals(cl.A).real)) if cl.nstates else -math.inf


def _checked_structure(plant, blk, nmeas: int, ncon: int):
    """The block structure of ``blk``, checked against the plant's exogenous channels."""
    s = as_structure(blk)
    nz, nw = plant.noutputs - nmeas, plant.ninputs - ncon
    if (nz, nw) != (s.p, s.m):
        raise MuInputError(f"plant has {nz} errors × {nw} disturbances but blk needs {s.p} × {s.m}")
    return s


def _matrix_scales(mats) -> list[float]:
    """Parameter scale of each controller matrix: its RMS entry (a zero matrix, e.g. D, takes 0.1 × the
    others' largest)."""
    rms = [float(np.sqrt(np.mean(m ** 2))) if m.size else 0.0 for m in mats]
    typical = max(rms) if max(rms) > 0 else 1.0
    return [r if r > 0 else 0.1 * typical for r in rms]


@dataclass(frozen=True)
class DescentRecord:
    """One outer iteration: the grid peak of the mixed bound before/after, the trust radius, accepted?"""

    iteration: int
    peak: float
    peak_omega: float
    surrogate: float
    new_peak: float
    radius: float
    accepted: bool
    seconds: float

    def as_dict(self) -> dict:
        return dict(self.__dict__)


@dataclass(frozen=True)
class DescentResult:
    """:func:`mixed_mu_descent` outcome: ``controller`` (best grid peak ``peak``), the records, and — with
    ``certify`` — the whole-axis certificate of the best controller's closed loop."""

    controller: control.StateSpace = field(repr=False)
    peak: float
    initial_peak: float
    records: tuple[DescentRecord, ...]
    omega: np.ndarray = field(repr=False)
    seconds: float
    certificate: object = field(default=None, repr=False)

    def table(self) -> str:
        head = f"{'it':>3} {'peak':>8} {'at w':>9} {'surr':>8} {'new':>8} {'radius':>7} acc {'time':>6}"
        rows = [f"{r.iteration:>3} {r.peak:>8.5f} {r.peak_omega:>9.3g} {r.surrogate:>8.5f} {r.new_peak:>8.5f} "
                f"{r.radius:>7.3g} {'yes' if r.accepted else 'no ':>3} {r.seconds:>5.1f}s" for r in self.records]
        return "\n".join([head] + rows)


def mixed_mu_descent(plant: control.StateSpace, blk, nmeas: int, ncon: int, K0: control.StateSpace, omega, *,
                     iterations: int = 30, inner_iterations: int = 25, radius: float = 0.05,
                     min_radius: float = 1e-4, q: float = 200.0, top: int = 4, stability_margin: float = 1e-6,
                     joint: bool = True, scaling_box: float = 3.0,
                     mu_options: dict | None = None, certify: bool = False, callback=None
                     ) -> DescentResult:
    r"""Minimise the peak mixed μ upper bound of ``F_l(plant, K)`` over the state-space entries of ``K``
    (module docstring), starting from the stabilising ``K0``; keeps K0's order.

    omega : grid (rad/s, ≥ 0) of the D,G-step and of the surrogate; include the low frequencies where real
        parameters matter (a real-μ peak can sit at ω → 0).
    radius : initial trust-region half-width, relative to each matrix's RMS entry (plus the entry itself);
        doubled after an accepted step that did what the surrogate predicted, halved after a rejected one.
    q, top : sharpness of the smooth maximum over the ``top`` largest eigenvalues of every point's pencil,
        taken on ``ln β`` (q = 200: within ln(points·top)/200 of the max).
    joint : optimise the per-point scalings (``ln p_i`` within ``±scaling_box`` of the LMI's, and
        ``h_i = g_i/p_i``) together with K in the K-step (one smooth problem instead of alternating D,G and K
        steps: the alternation zigzags); otherwise they stay fixed at the LMI's within a K-step.
    callback : called as ``callback(iteration, K, peak)`` after every accepted step.
    """
    t_start = time.perf_counter()
    s = _checked_structure(plant, blk, nmeas, ncon)
    omega = np.asarray(omega, float).ravel()
    mu_options = dict(mu_options or {})
    loop = _Loop(plant, nmeas, ncon, omega)
    n = K0.nstates
    mats = [np.array(K0.A, float).reshape(n, n), np.array(K0.B, float).reshape(n, nmeas),
            np.array(K0.C, float).reshape(ncon, n), np.array(K0.D, float).reshape(ncon, nmeas)]
    shapes = [m.shape for m in mats]
    sizes = [m.size for m in mats]
    offs = np.concatenate([[0], np.cumsum(sizes)]).astype(int)
    scale = np.concatenate([np.full(m.size, r) for m, r in zip(mats, _matrix_scales(mats))])

    def unpack(th):
        return [th[offs[i]:offs[i + 1]].reshape(shapes[i]) for i in range(4)]

    theta = np.concatenate([m.ravel() for m in mats])
    if _closed_loop_abscissa(plant, *unpack(theta), nmeas, ncon) >= -stability_margin:
        raise MuInputError("mixed_mu_descent: K0 does not stabilise the plant")

    def dg_step(th):
        M = loop.response(*unpack(th))
        ub = mu_upper(M, s, **mu_options)
        if joint:
            return np.asarray(ub.value, float), _block_scalings(ub, s)
        return np.asarray(ub.value, float), _stack_scalings(ub, s.p, s.m)

    jb = _JointBound(s) if joint else None
    nK, nb, nwp = int(sum(sizes)), len(s), omega.size

    def smooth_max(lam):
        lb = 0.5 * np.log(np.maximum(lam, 1e-300))     # ln of the level each eigenvalue certifies
        mx = float(np.max(lb))
        e = np.exp(q * (lb - mx))
        tot = float(e.sum())
        # ∂f/∂λ_i = (e_i/tot)/(2 λ_i); dλ_i = 2 Re x_iᴴ dM v_i  →  X_k = Σ_i (e_i/tot)/λ_i x_i v_iᴴ
        return mx + math.log(tot) / q, (e / tot) / np.maximum(lam, 1e-300)

    mu, scal = dg_step(theta)
    initial_peak = peak = float(np.max(mu))
    best_theta = theta.copy()
    records = []
    r = radius
    log.info("direct descent: %d states, %d parameters, %d points, initial grid peak %.5f", n, theta.size,
             omega.size, peak)
    for it in range(iterations):
        t0 = time.perf_counter()

        def fun(y):
            th = theta + y[:nK] * scale
            ak, bk, ck, dk = unpack(th)
            M, L, R, PhiB = loop.response(ak, bk, ck, dk, parts=True)
            if joint:
                lp0, h0 = scal
                lp = lp0 + y[nK:nK + nwp * nb].reshape(nwp, nb)
                h = h0 + y[nK + nwp * nb:].reshape(nwp, nb)
                lam, x, v, Mv, pb = jb(M, lp, h, top)
            else:
                lam, x, v = fixed_scaling_bound(M, *scal, top=top)
            f, c = smooth_max(lam)
            X = (x * c[:, None, :]) @ v.conj().transpose(0, 2, 1)
            grads = loop.gradient(X, L, R, PhiB, ak, bk, ck, np.ones(nwp))
            gth = np.concatenate([gm.ravel() for gm in grads]) * scale
            if joint:
                gs, gh = jb.scaling_gradient(c, lam, v, Mv, pb, h)
                gth = np.concatenate([gth, gs.ravel(), gh.ravel()])
            return f, gth

        ny = nK + (2 * nwp * nb if joint else 0)
        f0 = fun(np.zeros(ny))[0]
        bounds = [(-r * (1 + abs(t) / sc), r * (1 + abs(t) / sc)) for t, sc in zip(theta, scale)]
        if joint:
            bounds += [(-scaling_box, scaling_box)] * (nwp * nb) + [(None, None)] * (nwp * nb)
        res = sopt.minimize(fun, np.zeros(ny), jac=True, method="L-BFGS-B", bounds=bounds,
                            options={"maxiter": inner_iterations, "maxcor": 20})
        cand = theta + res.x[:nK] * scale
        surrogate = math.exp(res.fun)
        stable = _closed_loop_abscissa(plant, *unpack(cand), nmeas, ncon) < -stability_margin
        new_peak, accepted = math.inf, False
        if stable:
            mu_c, scal_c = dg_step(cand)
            new_peak = float(np.max(mu_c))
            accepted = new_peak < peak * (1 - 1e-7)
        records.append(DescentRecord(it, peak, float(omega[int(np.argmax(mu))]), surrogate, new_peak, r,
                                     accepted, time.perf_counter() - t0))
        log.info("  it %d: peak %.5f, surrogate %.5f (start %.5f), new %.5f, radius %.3g, %s", it, peak,
                 surrogate, math.exp(f0), new_peak, r, "accepted" if accepted else "rejected")
        if accepted:
            predicted = math.exp(f0) - surrogate
            actual = peak - new_peak
            theta, mu, scal, peak = cand, mu_c, scal_c, new_peak
            best_theta = theta.copy()
            if predicted > 0 and actual > 0.5 * predicted:
                r = min(2 * r, 1.0)
            if callback is not None:
                callback(it, _controller(K0, unpack(theta)), peak)
        else:
            r *= 0.5
            if r < min_radius:
                break
    K = _controller(K0, unpack(best_theta))
    cert = None
    if certify:
        from ..axis import mu_peak
        cert = mu_peak(lower_lft(plant, K), s)
    return DescentResult(K, peak, initial_peak, tuple(records), omega, time.perf_counter() - t_start, cert)


def _controller(K0, mats):
    ak, bk, ck, dk = mats
    return control.ss(ak, bk, ck, dk, inputs=list(K0.input_labels), outputs=list(K0.output_labels),
                      name=f"{K0.name}_descent")
