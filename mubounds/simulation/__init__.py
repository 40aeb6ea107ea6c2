"""Simulation: time responses of a continuous LTI plant in closed loop, under a digital (zero-order-hold)
controller or a continuous one (:mod:`.sampled_data`)."""

from .sampled_data import (SimulationResult, discretize_zoh, sampled_data_eigen_gradients, sampled_data_radius,
                           simulate_continuous, simulate_sampled_data, upper_lft_constant)
from .margins import ChannelMargins, LoopMargins, disk_gain_phase, loop_margins, sampled_loop_margins

__all__ = ["SimulationResult", "simulate_sampled_data", "simulate_continuous", "upper_lft_constant",
           "sampled_data_radius", "sampled_data_eigen_gradients", "discretize_zoh",
           "ChannelMargins", "LoopMargins", "loop_margins", "sampled_loop_margins", "disk_gain_phase"]
