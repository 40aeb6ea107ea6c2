"""Upper-bound solvers of the D,G LMI (internal): the structured interior-point method."""

from ._structured import StructuredOutcome, solve_stack, supports

__all__ = ["StructuredOutcome", "solve_stack", "supports"]
