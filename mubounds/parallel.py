"""Running frequency points in parallel: contiguous chunks on any ``concurrent.futures.Executor``.

Each chunk is a contiguous run of frequencies, so warm starts from the neighbouring point still work inside
it. The default pool uses processes, one BLAS thread each (threaded BLAS on tiny matrices and the GIL:
docs/decisions/0002).
"""

from __future__ import annotations

import atexit
import multiprocessing
import os
import sys
from concurrent.futures import Executor, ProcessPoolExecutor

__all__ = ["default_workers", "default_executor", "shutdown_default_executor", "chunks"]

_POOL: ProcessPoolExecutor | None = None
_BLAS_VARS = ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS")


def default_workers() -> int:
    try:
        return max(1, len(os.sched_getaffinity(0)))
    except AttributeError:  # pragma: no cover - non-Linux
        return max(1, os.cpu_count() or 1)


def default_executor() -> Executor | None:
    """A process pool on all cores, created once and shared (None on a single core)."""
    global _POOL
    n = default_workers()
    if n < 2:
        return None
    if _POOL is None:
        saved = {v: os.environ.get(v) for v in _BLAS_VARS}
        for v in _BLAS_VARS:  # for spawned workers (elsewhere than Linux), before they import numpy
            os.environ[v] = "1"
        try:
            # fork: workers start instantly with everything imported, and scripts without a __main__ guard
            # keep working (spawn/forkserver re-import the main module).
            ctx = multiprocessing.get_context("fork" if sys.platform.startswith("linux") else "spawn")
            _POOL = ProcessPoolExecutor(max_workers=n, mp_context=ctx)
        finally:
            for v, val in saved.items():
                if val is None:
                    os.environ.pop(v, None)
                else:
                    os.environ[v] = val
        atexit.register(shutdown_default_executor)
    return _POOL


def shutdown_default_executor() -> None:
    global _POOL
    if _POOL is not None:
        _POOL.shutdown(wait=False, cancel_futures=True)
        _POOL = None


def chunks(n: int, parts: int) -> list[range]:
    """Split ``range(n)`` into at most ``parts`` contiguous, nearly equal ranges."""
    parts = max(1, min(parts, n))
    bounds = [round(k * n / parts) for k in range(parts + 1)]
    return [range(bounds[k], bounds[k + 1]) for k in range(parts) if bounds[k + 1] > bounds[k]]
