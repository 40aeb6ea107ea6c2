r"""μ lower bounds with exact witnesses (one matrix).

:func:`lower_bound_point` searches for a structured ``Q`` (every block ``σ̄(Q_i) ≤ 1``) such that ``Q M`` has a
large eigenvalue ``λ`` and returns ``Δ = Q / λ``: then ``Δ M`` has the eigenvalue 1, so ``I − Δ M`` (and
``I − M Δ``) is singular and ``μ_Δ(M) ≥ λ / max_i σ̄(Q_i)``.

* one (repeated) real scalar ``δI_k``: exact, ``μ = max{|λ| : λ a real eigenvalue of M}`` (0 if none;
  :func:`one_real_block`);
* complex structures (no real blocks): Packard–Doyle power iteration from all starts at once
  (:mod:`._power`); ``λ`` is any eigenvalue of largest modulus and the division by the complex ``λ`` (a phase
  rotation of every block) is exact (:mod:`._complex`); closed forms for a single block;
* real and mixed structures: candidates from Young–Doyle mixed power iterations, complexified worst cases,
  random vertices and a vertex search, each made exact by a Newton correction of ``Im λ`` and improved by an
  ascent of the real eigenvalue along ``Im λ = 0`` (:mod:`._mixed`, :mod:`._real`).

Every returned value is re-checked with :func:`~mubounds.results.check_lower_witness`; when nothing valid is
found the result is ``value = 0`` with ``Δ = 0``.
"""

from __future__ import annotations

import time

import numpy as np

from ..structure import BlockStructure
from ._complex import best_complex, complex_values
from ._edges import edge_candidates
from ._layout import _Layout
from ._mixed import mixed_candidates, refine_mixed
from ._power import power_batch, random_starts, start_rounds, warm_start
from ._result import LowerPoint, _better, _checked, _zero

__all__ = ["LowerPoint", "lower_bound_point", "closed_form", "one_real_block"]

_NEAR_REAL = 1e-3        # |Im λ| ≤ this·(|λ| + ‖M‖): an eigenvalue worth testing as a real one


def one_real_block(M, s: BlockStructure) -> LowerPoint:
    r"""μ of one (repeated) real scalar ``Δ = δI_k`` (``M`` k×k, real or complex), exactly:

    .. math:: \mu(M) = \max\{1/|\delta| : \det(I - \delta M) = 0,\ \delta \in \mathbb{R}\}
              = \max\{|\lambda| : \lambda \in \operatorname{spec}(M) \cap \mathbb{R}\},

    0 when ``M`` has no nonzero real eigenvalue. A computed eigenvalue ``λ`` of a complex ``M`` is real only
    up to rounding: its real part ``r`` is taken, the witness is ``Δ = I/r`` and it counts when it passes the
    scale-free check ``σ_min(I − ΔM) ≤ tol·(1 + ‖M‖‖Δ‖)`` (:func:`~._result._checked`), largest ``|r|``
    first. The returned value is always checked (or 0)."""
    k = s[0].rows
    lam = np.linalg.eigvals(M)
    nrm = float(np.linalg.norm(M, 2))
    lam = lam[np.isfinite(lam) & (lam.real != 0)]
    near = lam[np.abs(lam.imag) <= _NEAR_REAL * (np.abs(lam) + nrm)]     # the others cannot pass the check
    for r in sorted(near.real, key=lambda x: -abs(x)):
        res = _checked(M, s, np.eye(k, dtype=complex) / r, abs(float(r)), "exact-real-eig", 0,
                       "one real block: μ = the largest |real eigenvalue| of M")
        if res is not None:
            return res
    return _zero(_Layout(s), 0, "one real block: M has no real eigenvalue, μ = 0")


def closed_form(M, s: BlockStructure) -> LowerPoint | None:
    """μ of a single block: ``σ̄(M)`` for a full block, ``ρ(M)`` for a repeated complex scalar, the largest
    |real eigenvalue| for a repeated real scalar (:func:`one_real_block`); ``None`` for other structures or
    when a complex block's witness does not check."""
    if len(s) != 1:
        return None
    if not s.complex_only:
        return one_real_block(M, s)
    b = s[0]
    if b.kind == "full":
        U, sv, Vh = np.linalg.svd(M)
        if sv[0] > 0:
            delta = np.outer(Vh[0].conj(), U[:, 0].conj()) / sv[0]
            return _checked(M, s, delta, sv[0], "exact-svd", 0, "one full block: μ = σ̄(M)")
        return None
    lam = np.linalg.eigvals(M)
    k = int(np.argmax(np.abs(lam)))
    if abs(lam[k]) > 0:
        delta = np.eye(b.rows, dtype=complex) / lam[k]
        return _checked(M, s, delta, abs(lam[k]), "exact-eig", 0, "one repeated complex scalar: μ = ρ(M)")
    return None


def lower_bound_point(M: np.ndarray, s: BlockStructure, *, rng: np.random.Generator,
                      restarts: int = 4, max_iter: int = 200, time_limit: float = 2.0,
                      warm_delta: np.ndarray | None = None, target: float = np.inf,
                      edges: bool = True) -> LowerPoint:
    """A checked μ lower bound for one validated complex p×m matrix ``M``.

    ``restarts`` random starts (plus ``warm_delta``, a witness from a neighbouring frequency, if given) of
    the power iteration, at most ``max_iter`` iterations each, all within ``time_limit`` seconds; the
    expensive stages of a mixed search stop once a value reaches ``target`` (e.g. a known upper bound);
    ``edges`` runs the deterministic edge/vertex/axis enumeration of :mod:`._edges` first. The
    result passes :func:`~mubounds.results.check_lower_witness` at a relative tolerance of 1e-9, or is 0.
    """
    deadline = time.perf_counter() + float(time_limit)
    M = np.asarray(M, dtype=complex)
    L = _Layout(s)
    restarts = max(int(restarts), 1)
    max_iter = max(int(max_iter), 1)
    if not np.any(M):
        return _zero(L, 0, "M = 0")
    r = closed_form(M, s)
    if r is not None:
        return r
    ws = None if warm_delta is None else warm_start(M, L, warm_delta)
    if not s.complex_only:
        return _real_or_mixed(M, s, L, rng, restarts, max_iter, deadline, ws, target, edges)
    best, total = None, 0
    if ws is not None:
        val, lk = complex_values(M[None], np.zeros(1, int), L, ws[3][None])
        best = best_complex(M, s, ws[3][None], val, lk, [("warm", "warm start witness")], 0)
    first = True
    for n in start_rounds(restarts, 1, deadline):
        b, w, q = random_starts(rng, L, n)
        origins = ["random"] * n
        if first and ws is not None:    # the warm start runs with the first round
            b, w, q = np.r_[ws[0][None], b], np.r_[ws[1][None], w], np.r_[ws[2][None], q]
            origins = ["warm"] + origins
        first = False
        src = np.zeros(len(b), int)
        pr = power_batch(M[None], src, L, b, w, q, max_iter, deadline)
        total += int(np.sum(pr.iterations))
        val, lk = complex_values(M[None], src, L, pr.Q)
        labels = [("power", f"Packard–Doyle power iteration ({o} start, "
                   f"{'converged' if c else 'not converged'})") for o, c in zip(origins, pr.converged)]
        best = _better(best, best_complex(M, s, pr.Q, val, lk, labels, total))
    if best is None:
        return _zero(L, total, "power iteration found no destabilising perturbation")
    return LowerPoint(best.value, best.delta, best.method, total, best.note)


def _unit_complex_part(L: _Layout, delta: np.ndarray) -> np.ndarray | None:
    """The complex blocks of a witness, each scaled to unit norm, real blocks zero (None if all vanish)."""
    Q = np.zeros((L.m, L.p), complex)
    s = L.s
    for i in L.phase_blocks:
        Di = delta[s.w_slice(i), s.z_slice(i)]
        n = np.linalg.norm(Di, 2)
        if n > 0:
            Q[s.w_slice(i), s.z_slice(i)] = Di / n
    return Q if np.any(Q) else None


def _real_or_mixed(M, s, L, rng, restarts, max_iter, deadline, ws, target, edges) -> LowerPoint:
    r"""Real and mixed structures. More effort never gives less: the deterministic edge enumeration, then
    ``restarts`` independent searches, start ``j`` drawing from its own child stream of ``rng`` (the same
    for every ``restarts ≥ j``), and the best checked witness of all of them is kept."""
    best, total = None, 0
    if edges:
        cands = edge_candidates(M, L, None, deadline)
        if cands:
            best = refine_mixed(M, s, L, cands, deadline, 0, n_restore=len(cands), target=target)
    for j in range(restarts):
        if (best is not None and best.value >= target) or (j > 0 and time.perf_counter() > deadline):
            break
        child = rng.spawn(1)[0]        # the j-th child stream: the same whatever `restarts` is
        cands, its = mixed_candidates(M[None], L, child, 1, max_iter, deadline, warm=[ws if j == 0 else None])
        total += int(its[0])
        best = _better(best, refine_mixed(M, s, L, cands[0], deadline, total, target=target))
    # mixed: the edges again with the complex blocks of the best witness
    if edges and L.phase_blocks.size and best is not None and best.value > 0 and best.value < target:
        Qc = _unit_complex_part(L, best.delta)
        cands = edge_candidates(M, L, Qc, deadline) if Qc is not None else []
        if cands:
            best = _better(best, refine_mixed(M, s, L, cands, deadline, total, n_restore=len(cands),
                                              target=target))
    if best is None:
        return _zero(L, total, "no real destabilising perturbation found")
    return best
