"""Simulation: time responses of a continuous LTI plant in closed loop, under a digital (zero-order-hold)
controller or a continuous one (:mod:`.sampled_data`)."""

from .sampled_data import (SimulationResult, discretize_zoh, simulate_continuous, simulate_sampled_data,
                           upper_lft_constant)

__all__ = ["SimulationResult", "simulate_sampled_data", "simulate_continuous", "upper_lft_constant",
           "discretize_zoh"]
