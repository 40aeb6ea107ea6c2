"""The peak of a function of one variable between grid points: one copy, used by sweeps and certificates."""

from __future__ import annotations

__all__ = ["bounded_max"]


def bounded_max(f, a: float, b: float, evals: int, xatol: float = 1e-5):
    """Maximise ``f(x) -> (value, payload)`` on [a, b] (typically log ω) by Brent's bounded method (golden
    section with parabolic steps: a smooth peak converges superlinearly); returns the best
    ``(x, value, payload)`` evaluated."""
    from scipy.optimize import minimize_scalar

    seen = []

    def neg(x):
        v, p = f(x)
        seen.append((x, v, p))
        return -v

    minimize_scalar(neg, bounds=(a, b), method="bounded", options=dict(xatol=xatol, maxiter=evals))
    return max(seen, key=lambda t: t[1])
