r"""Exact power-of-two rescaling of a realisation, so that the covering's products neither under- nor overflow.

The pointwise test is already scale-free (:func:`mubounds.certificate.well_scaled`), but the crossing test is
not: the Hamiltonian of :mod:`._kyp` holds ``C̃ᴴC̃``, ``B̃R⁻¹B̃ᴴ`` and ``R ≈ −β²I``, which for a gain ``|M| ~ 10⁻¹⁶⁰``
(``β² ~ 10⁻³²⁰``) underflow to subnormals or zero, and for ``|M| ~ 10¹⁵⁵`` overflow. With ``t = 2^k`` (a state
scaling ``x → t x``) and ``f = 2^e``,

.. math::  \hat M(s) = (tC/f)(sI − A)^{-1}(B/t) + D/f = M(s)/f

exactly (a power of two commutes with floating-point arithmetic), and scalings ``(P_z, P_w, G)`` certify the
level ``β`` for ``M`` iff ``(P_z, P_w, G/f)`` certify ``β/f`` for ``M̂``: ``Φ̂ = Φ/f²``. ``e`` brings the gain
estimate ``max|D|`` or ``max|C|·max|B|`` near one, ``k`` balances ``max|B̂|`` against ``max|Ĉ|``. Data whose
entries are all within ``2^±EXP_LIMIT`` are left exactly as given (``k = e = 0``): their products are far
from the floating-point limits, and the covering's arithmetic stays bit for bit that of the given system.
"""

from __future__ import annotations

import numpy as np

from ..certificate import Scalings

__all__ = ["exponents", "scaled_data", "times_pow2", "to_scaled", "to_given"]

# Binary exponent of the largest entry of B, C or D beyond which the data are rescaled: squares of entries
# below 2^64 (and their products with the level²) stay ~2^±256 away from the double range's ends.
EXP_LIMIT = 64


def _exp(X: np.ndarray) -> int | None:
    """The binary exponent of the largest entry of ``X`` (``None`` when ``X`` is zero or empty)."""
    m = float(np.max(np.abs(X), initial=0.0))
    return int(np.frexp(m)[1]) if m > 0 else None


def exponents(B: np.ndarray, C: np.ndarray, D: np.ndarray) -> tuple[int, int]:
    """``(k, e)``: ``t = 2^k``, ``f = 2^e`` of the module docstring for the data ``(B, C, D)``."""
    eb, ec, ed = _exp(B), _exp(C), _exp(D)
    present = [x for x in (eb, ec, ed) if x is not None]
    if not present or max(abs(x) for x in present) <= EXP_LIMIT:
        return 0, 0
    dyn = eb + ec if eb is not None and ec is not None else None
    e = max(x for x in (ed, dyn) if x is not None) if (ed is not None or dyn is not None) else 0
    if eb is not None and ec is not None:
        k = (eb - ec + e) // 2  # max|B/t| ≈ max|tC/f|
    elif eb is not None:
        k = eb  # C = 0: only B's own size matters
    elif ec is not None:
        k = e - ec  # B = 0: bring tC/f near one
    else:
        k = 0
    return int(k), int(e)


def times_pow2(X, n: int):
    """``X·2^n`` exactly (real or complex arrays, or floats; any ``n`` whose result is representable)."""
    X = np.asarray(X)
    if np.iscomplexobj(X):
        return np.ldexp(X.real, n) + 1j * np.ldexp(X.imag, n)
    return np.ldexp(X.astype(float), n)


def scaled_data(B: np.ndarray, C: np.ndarray, D: np.ndarray, k: int, e: int):
    """``(B/t, tC/f, D/f)`` with ``t = 2^k``, ``f = 2^e``."""
    return times_pow2(B, -k), times_pow2(C, k - e), times_pow2(D, -e)


def to_scaled(sc: Scalings, e: int) -> Scalings:
    """Scalings of ``M`` (level β) as scalings of ``M̂ = M/2^e`` (level β/2^e): ``G → G/2^e``."""
    return sc if e == 0 or sc.g is None else Scalings(sc.pz, sc.pw, times_pow2(sc.g, -e))


def to_given(sc: Scalings, e: int) -> Scalings:
    """The inverse of :func:`to_scaled`: scalings of ``M̂`` as scalings of ``M = 2^e M̂``."""
    return sc if e == 0 or sc.g is None else Scalings(sc.pz, sc.pw, times_pow2(sc.g, e))
