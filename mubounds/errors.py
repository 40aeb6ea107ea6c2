"""Exceptions and warnings raised by :mod:`mubounds`.

Every input problem is a :class:`MuInputError` (a ``ValueError``) or :class:`MuTypeError` (a ``TypeError``)
whose message names the argument and what is wrong with it, so a caller never sees a traceback from deep
inside a solver for a mistake in its own data.
"""

from __future__ import annotations

__all__ = ["MuError", "MuInputError", "MuTypeError", "UnstableSystemError", "MuSolverWarning"]


class MuError(Exception):
    """Base class of every error raised by mubounds."""


class MuInputError(MuError, ValueError):
    """An argument has the wrong shape, structure or values (NaN/Inf, negative sizes, ...)."""


class MuTypeError(MuError, TypeError):
    """An argument has the wrong type."""


class UnstableSystemError(MuInputError):
    """The nominal closed loop is unstable (or has poles on the imaginary axis): μ is meaningless there."""


class MuSolverWarning(UserWarning):
    """A solver failed or was inaccurate; a still-valid fallback bound was returned instead."""
