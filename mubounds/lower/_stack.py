r"""μ lower bounds for a whole frequency stack at once.

The power iterations of every point run together (:func:`~._power.power_batch`); for complex structures the
best final vectors of each point then seed a second batched round at both neighbours (for nearby
frequencies they start close to the neighbour's fixed point). For real and mixed structures the batched
candidates of each point, with the neighbour's exact witness in front, are made exact and improved one point
after the other (:func:`~._mixed.refine_mixed`), with a smaller budget than a single-matrix search: the warm
witness already sits near the optimum. With ``targets`` (e.g. the upper bounds) a point whose value reaches
its target stops early, and a complex point left below it gets the full per-matrix search.
"""

from __future__ import annotations

import time

import numpy as np

from ..structure import BlockStructure
from ._complex import best_complex, complex_values
from ._layout import _Layout, _cand_from_Q
from ._mixed import mixed_candidates, refine_mixed
from ._point import lower_bound_point
from ._power import power_batch, random_starts, start_rounds, warm_start
from ._result import LowerPoint, _better, _zero

__all__ = ["lower_bound_stack"]

_STACK_RESTORE = 3       # mixed: candidate eigenvalues made exact per point (the warm one first)
_STACK_ASCENT = 2        # mixed: distinct exact points improved by the ascent (docs/decisions/0012)


def lower_bound_stack(M: np.ndarray, s: BlockStructure, *, rng: np.random.Generator, restarts: int = 4,
                      max_iter: int = 200, time_limit: float = 2.0, warm: bool = True,
                      targets: np.ndarray | None = None) -> list[LowerPoint]:
    """Checked lower bounds for every matrix of a validated stack ``M`` (N, p, m); ``time_limit`` is per
    matrix, ``targets`` (N,) values at which a point's search may stop (``inf``: none)."""
    N = M.shape[0]
    L = _Layout(s)
    deadline = time.perf_counter() + float(time_limit) * N
    targets = np.full(N, np.inf) if targets is None else np.asarray(targets, dtype=float)
    live = np.array([bool(np.any(Mk)) for Mk in M])
    out: list[LowerPoint | None] = [None if live[k] else _zero(L, 0, "M = 0") for k in range(N)]
    idx = np.flatnonzero(live)
    if idx.size == 0:
        return out
    if len(s) == 1:     # one block: a closed form per point (exact, real blocks included)
        for k in idx:
            out[k] = lower_bound_point(M[k], s, rng=rng, restarts=restarts, max_iter=max_iter,
                                       time_limit=time_limit)
        return out
    Ml = M[idx]
    if s.complex_only:
        res = _complex_stack(Ml, s, L, rng, restarts, max_iter, deadline, warm)
        for j, k in enumerate(idx):
            r = res[j]
            if r is None or r.value < targets[k]:   # below its target: the full search, from this witness
                r = _better(r, lower_bound_point(M[k], s, rng=rng, restarts=restarts, max_iter=max_iter,
                                                 time_limit=time_limit,
                                                 warm_delta=None if r is None else r.delta))
            out[k] = r if r is not None else _zero(L, 0, "power iteration found no destabilising perturbation")
        return out
    cands, total = mixed_candidates(Ml, L, rng, restarts, max_iter, deadline)
    prev = None
    for j, k in enumerate(idx):
        cj = cands[j]
        ws = warm_start(M[k], L, prev.delta) if (warm and prev is not None and prev.value > 0) else None
        if ws is not None:
            cj = [_cand_from_Q(L, ws[3], "warm")] + cj
        r = refine_mixed(M[k], s, L, cj, time.perf_counter() + time_limit, int(total[j]),
                         n_restore=_STACK_RESTORE, n_ascent=_STACK_ASCENT, target=targets[k])
        out[k] = prev = r
    return out


def _complex_stack(M, s, L: _Layout, rng, restarts, max_iter, deadline, warm) -> list[LowerPoint | None]:
    """Batched Packard–Doyle over the stack: random rounds, then one round from the neighbours' vectors."""
    N = M.shape[0]
    Qs, vals, lks, labels, srcs, its = [], [], [], [], [], np.zeros(N, dtype=int)
    best_v = np.zeros(N)
    fb, fw, fq = np.zeros((N, L.m), complex), np.zeros((N, L.m), complex), np.zeros((N, L.nb))

    def run(src, b, w, q, origin):
        pr = power_batch(M, src, L, b, w, q, max_iter, deadline)
        val, lk = complex_values(M, src, L, pr.Q)
        np.add.at(its, src, pr.iterations)
        Qs.append(pr.Q), vals.append(val), lks.append(lk), srcs.append(src)
        labels.extend(("power", f"Packard–Doyle power iteration ({origin} start, "
                       f"{'converged' if c else 'not converged'})") for c in pr.converged)
        for j, k in enumerate(src):       # the best final vectors per point seed its neighbours
            if val[j] > best_v[k]:
                best_v[k] = val[j]
                fb[k], fw[k], fq[k] = pr.b[j], pr.w[j], pr.q[j]

    for n in start_rounds(restarts, N, deadline):
        run(np.repeat(np.arange(N), n), *random_starts(rng, L, N * n), "random")
    if warm and N > 1 and time.perf_counter() < deadline:
        k = np.arange(N)
        src = np.r_[k[1:], k[:-1]]                 # point k from k−1, then point k from k+1
        frm = np.r_[k[:-1], k[1:]]
        run(src, fb[frm], fw[frm], fq[frm], "neighbour")
    Q, val, lk, src = (np.concatenate(x) for x in (Qs, vals, lks, srcs))
    order = np.argsort(src, kind="stable")
    bounds = np.searchsorted(src[order], np.arange(N + 1))
    res = []
    for k in range(N):
        sel = order[bounds[k]:bounds[k + 1]]
        res.append(best_complex(M[k], s, Q[sel], val[sel], lk[sel], [labels[j] for j in sel], int(its[k])))
    return res
