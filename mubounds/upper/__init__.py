"""Upper-bound solvers of the D,G LMI (internal): the structured interior-point method."""

from ._structured import Status, StructuredOutcome, solve_stack, supports

__all__ = ["Status", "StructuredOutcome", "solve_stack", "supports"]
