"""Nonlinear mixed-traffic simulation: batched engine, head-vehicle scenarios, metrics, figures.

>>> from symplatoon import Topology
>>> from symplatoon.simulation import simulate, SimulationConfig
>>> result = simulate(Topology.msl(6), 0.2, seed=0, n_vehicles=40, config=SimulationConfig(duration=60.0))
>>> bool(result.collision[0]), result.peak_deviation.shape
(False, (1, 41))
"""

from .config import SimulationConfig, check_delays, check_step
from .engine import Simulator, simulate
from .results import SimulationResult, Status
from .drivers import draw_hdv_parameters
from .metrics import METRIC_NAMES, MetricAccumulator, harmonic_amplitude, trajectory_metrics
from .linear import (delayed_euler_response, discrete_string_response, linear_euler_trajectories,
                     predicted_amplification, semi_implicit_euler_response)
from .plots import figure3, figure4
from .reproduce import figure3_runs, figure4_runs, figure4_summary, reproduce_figures
from .scenarios import CustomProfile, EmergencyBraking, HeadProfile, PaperPerturbation, Sinusoid

__all__ = [
    "CustomProfile", "EmergencyBraking", "HeadProfile", "METRIC_NAMES", "MetricAccumulator", "PaperPerturbation",
    "SimulationConfig", "SimulationResult", "Simulator", "Sinusoid", "Status", "check_delays", "check_step",
    "delayed_euler_response",
    "discrete_string_response", "draw_hdv_parameters",
    "figure3", "figure3_runs", "figure4", "figure4_runs", "figure4_summary",
    "harmonic_amplitude", "linear_euler_trajectories", "predicted_amplification", "reproduce_figures", "semi_implicit_euler_response", "simulate",
    "trajectory_metrics",
]
