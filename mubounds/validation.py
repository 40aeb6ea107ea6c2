"""Checks on user input, done once at the public entry points so that solvers only ever see clean data."""

from __future__ import annotations

import numpy as np

from .errors import MuInputError, MuTypeError
from .structure import BlockStructure

__all__ = ["as_matrix_stack", "check_positive_int", "check_positive_float", "check_frequencies",
           "check_per_point", "check_options"]


def as_matrix_stack(M, blk: BlockStructure, name: str = "M") -> tuple[np.ndarray, bool]:
    """Return ``(stack, single)``: ``M`` as a complex (nw, p, m) array and whether a single matrix was given.

    Raises :class:`MuInputError` when ``M`` is not 2-D or 3-D, is empty, holds NaN/Inf, or does not fit ``blk``.
    """
    if isinstance(M, (str, bytes)) or M is None:
        raise MuTypeError(f"{name} must be a numeric matrix or a stack of matrices, got {type(M).__name__}")
    try:
        arr = np.asarray(M)
    except Exception as exc:  # ragged lists and the like
        raise MuTypeError(f"{name} could not be read as a numeric array: {exc}") from None
    if arr.dtype == object or not (np.issubdtype(arr.dtype, np.number) or arr.dtype == bool):
        raise MuTypeError(f"{name} must be numeric, got dtype {arr.dtype}")
    if arr.ndim not in (2, 3):
        raise MuInputError(f"{name} must be a p×m matrix or an (nw, p, m) stack, got an array of shape {arr.shape}")
    if arr.size == 0:
        raise MuInputError(f"{name} is empty (shape {arr.shape})")
    arr = arr.astype(complex)
    if not np.all(np.isfinite(arr)):
        bad = np.argwhere(~np.isfinite(arr))[0]
        raise MuInputError(f"{name} has a NaN or Inf entry (first at index {tuple(int(i) for i in bad)})")
    blk.check_shape(arr.shape, name)
    single = arr.ndim == 2
    return (arr[None] if single else arr), single


def check_positive_int(value, name: str) -> int:
    if isinstance(value, bool) or not isinstance(value, (int, np.integer)) or value < 1:
        raise MuInputError(f"{name} must be a positive integer, got {value!r}")
    return int(value)


def check_positive_float(value, name: str) -> float:
    try:
        v = float(value)
    except (TypeError, ValueError):
        raise MuTypeError(f"{name} must be a number, got {value!r}") from None
    if not np.isfinite(v) or v <= 0:
        raise MuInputError(f"{name} must be a positive finite number, got {value!r}")
    return v


def check_frequencies(omega, name: str = "omega", dt: float = 0.0) -> np.ndarray:
    """A 1-D array of finite, non-negative, strictly increasing frequencies (rad/s); for a discrete-time
    system of sampling period ``dt = T > 0`` also ``ω ≤ π/T`` (the Nyquist frequency: ``e^{jωT}`` covers the
    unit circle once); up to a relative 10⁻¹² above it is rounding, clipped to π/T."""
    try:
        w = np.asarray(omega, dtype=float)
    except (TypeError, ValueError):
        raise MuTypeError(f"{name} must be an array of frequencies in rad/s") from None
    w = np.atleast_1d(w)
    if w.ndim != 1 or w.size == 0:
        raise MuInputError(f"{name} must be a non-empty 1-D array, got shape {w.shape}")
    if not np.all(np.isfinite(w)):
        raise MuInputError(f"{name} has NaN or Inf entries")
    if np.any(w < 0):
        raise MuInputError(f"{name} has negative frequencies (min {w.min():g}); give ω ≥ 0 in rad/s")
    if w.size > 1 and np.any(np.diff(w) <= 0):
        raise MuInputError(f"{name} must be strictly increasing")
    if dt:
        nyquist = np.pi / float(dt)
        if w[-1] > nyquist * (1 + 1e-12):
            raise MuInputError(f"{name} has frequencies above the Nyquist frequency π/T = {nyquist:.6g} rad/s of "
                               f"the discrete-time system (T = {float(dt):g} s; max {w[-1]:.6g}): give "
                               f"0 ≤ ω ≤ π/T")
        w = np.minimum(w, nyquist)
        if w.size > 1 and np.any(np.diff(w) <= 0):
            raise MuInputError(f"{name} must be strictly increasing (two frequencies round to π/T)")
    return w


def check_per_point(value, n: int, name: str) -> np.ndarray:
    """A float, or an array with one finite value ≥ 0 per point, as an array of length ``n``."""
    try:
        arr = np.asarray(value, dtype=float)
    except (TypeError, ValueError):
        raise MuTypeError(f"{name} must be a number or an array of numbers, got {type(value).__name__}") from None
    if arr.ndim > 1 or arr.ndim == 1 and arr.size != n:
        raise MuInputError(f"{name} must be a number or hold one value per point ({n}), got shape {arr.shape}")
    if not np.all(np.isfinite(arr)) or np.any(arr < 0):
        raise MuInputError(f"{name} must be finite and non-negative")
    return np.broadcast_to(arr, (n,)).copy()


def check_options(options, allowed, name: str) -> dict:
    """``options`` (None or a mapping) as a dict whose keys are all in ``allowed``."""
    if options is None:
        return {}
    if not isinstance(options, dict):
        raise MuTypeError(f"{name} must be a dict of keyword arguments, got {type(options).__name__}")
    unknown = sorted(set(options) - set(allowed))
    if unknown:
        raise MuInputError(f"{name} has unknown option(s) {unknown}; allowed: {sorted(allowed)}")
    return dict(options)

