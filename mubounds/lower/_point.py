r"""μ lower bounds with exact witnesses (one matrix).

:func:`lower_bound_point` searches for a structured ``Q`` (every block ``σ̄(Q_i) ≤ 1``) such that ``Q M`` has a
large eigenvalue ``λ`` and returns ``Δ = Q / λ``: then ``Δ M`` has the eigenvalue 1, so ``I − Δ M`` (and
``I − M Δ``) is singular and ``μ_Δ(M) ≥ λ / max_i σ̄(Q_i)``.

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
from ._layout import _Layout
from ._mixed import mixed_candidates, refine_mixed
from ._power import power_batch, random_starts, start_rounds, warm_start
from ._result import LowerPoint, _better, _checked, _zero

__all__ = ["LowerPoint", "lower_bound_point", "closed_form"]


def closed_form(M, s: BlockStructure) -> LowerPoint | None:
    """μ of a single complex block: ``σ̄(M)`` for a full block, ``ρ(M)`` for a repeated complex scalar
    (``None`` for other structures or when the witness does not check)."""
    if len(s) != 1 or not s.complex_only:
        return None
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
                      warm_delta: np.ndarray | None = None, target: float = np.inf) -> LowerPoint:
    """A checked μ lower bound for one validated complex p×m matrix ``M``.

    ``restarts`` random starts (plus ``warm_delta``, a witness from a neighbouring frequency, if given) of
    the power iteration, at most ``max_iter`` iterations each, all within ``time_limit`` seconds; the
    expensive stages of a mixed search stop once a value reaches ``target`` (e.g. a known upper bound). The
    result passes :func:`~mubounds.results.check_lower_witness` at a relative tolerance of 1e-9, or is 0.
    """
    deadline = time.perf_counter() + float(time_limit)
    M = np.asarray(M, dtype=complex)
    L = _Layout(s)
    restarts = max(int(restarts), 1)
    max_iter = max(int(max_iter), 1)
    if not np.any(M):
        return _zero(L, 0, "M = 0")
    ws = None if warm_delta is None else warm_start(M, L, warm_delta)
    if not s.complex_only:
        cands, total = mixed_candidates(M[None], L, rng, restarts, max_iter, deadline, warm=[ws])
        return refine_mixed(M, s, L, cands[0], deadline, int(total[0]), target=target)
    r = closed_form(M, s)
    if r is not None:
        return r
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
