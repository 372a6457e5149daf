"""symplatoon: symbolic modeling, controller synthesis and string-stability analysis of mixed traffic.

The face: every public name of the layers (each module's ``__all__``: models, drivers, topologies,
delays, plants, designs, the criterion and its studies, LCC maps, optimal gains, the simulator and
its results) is an attribute of this package, so ``import symplatoon as sp`` is all a user needs::

    model -> linearize -> topology -> plant -> design -> criterion -> figure

>>> import symplatoon as sp
>>> lin = sp.ovm().linearize(15.0)                      # alpha1..alpha3 at v* = 15 m/s
>>> plant = sp.assemble(sp.Topology.msl(4), lin)       # eq. 10-14
>>> K = sp.LQRDesign()(plant)                           # Q = I, R = 1, u = -K x
>>> sp.critical_penetration(sp.Topology.msl(4)).grid_critical     # Fig. 2(a) reading
0.3

Heavy optional dependencies (cvxpy, casadi, matplotlib) are imported only by the
functions that need them.
"""

from __future__ import annotations

import importlib
from typing import TYPE_CHECKING, Any

if TYPE_CHECKING:
    from .criterion.comparison import compare_designs, default_designs, design_names, DesignRow, DESIGNS, format_table
    from .criterion.critical_delay import critical_delay, CriticalDelay
    from .criterion.delay_charts import critical_rate_chart, CriticalRateChart
    from .criterion.expectation import (
        ExpectedSubsystem, MAX_DESIGNS, member_response, realization_gain, STACK_METHODS
    )
    from .criterion.plots import fig2_panel, figure_format, plot_magnitude, shade_stability_regions
    from .criterion.realization import (
        monte_carlo_stability, MonteCarloStability, RealizationStability, segment_models, string_frequency_response,
        string_stability_of
    )
    from .criterion.robust import robust_critical_penetration, RobustAnalysis, RobustCritical
    from .criterion.spectra import (
        DB_PER_NEPER, describe_unstable, Evaluation, PAPER_GRID, Segment, subsystem_label, subsystem_model,
        SubsystemSpectra
    )
    from .criterion.splits import plot_splits, split_study, SplitStudy
    from .criterion.stability import (
        critical_penetration, CriticalPenetration, string_stability, StringStabilityAnalysis, StringStabilityResult
    )
    from .criterion.subsystems import delayed_subsystem_model
    from .design.delay_aware import AugmentedPlatoon, DelayAwareLQRDesign
    from .design.lmi import H2Design, HinfDesign, StructuredHinfDesign
    from .design.lqr import Design, LQRDesign
    from .design.precomputed import PrecomputedDesign
    from .design.static import state_index, StaticGainDesign, vehicle_ids
    from .errors import AnalysisError, EquilibriumError, ModelError, ParameterError, SymplatoonError
    from .lcc.affine import AffineResponse
    from .lcc.analysis import analyze_lcc, LCC_GRID, LCCResult
    from .lcc.crossings import crossing_gains, plant_stability, PlantStability
    from .lcc.regions import grid_axis, hurwitz, MAX_POINTS, region_map, RegionMap
    from .linear.chain import CANCELLATION, chain_form, ChainBatch, ChainForm
    from .linear.delayed import DELAYED_METHODS, DelayedStateSpace, pade_realization
    from .linear.frequency import check_omega, FrequencyGrid, from_db, interior_maxima, refine_maxima, to_db
    from .linear.quasipolynomial import (
        characteristic_matrix, rightmost_roots, spectral_abscissa_delayed, winding_number
    )
    from .linear.rational import COEFFICIENT_RTOL, low_frequency_coefficient, RationalTransferFunction
    from .linear.state_space import (
        frequency_response, RESPONSE_METHODS, SisoResponse, spectral_abscissa, StateSpaceResponse
    )
    from .models import BUILTIN_MODELS, model_from_name
    from .models.base import (
        car_following_transfer_function, CarFollowingModel, DS, Linearization, Parameter, S, STRING_FUNCTIONS, V
    )
    from .models.cacc import cacc
    from .models.drivers import Distribution, DriverPopulation, Fixed, GAINS, Normal, Uniform
    from .models.idm import idm
    from .models.ovm import ovm
    from .models.range_policy import range_policy
    from .models.vectorized import DriverLinearizations, VectorLinearizer
    from .optimal.closed_form import DelayedShape, DelayFreeShape, PadeRouth
    from .optimal.nlp import CriterionProblem
    from .optimal.options import (
        DEFAULT_MAX_ACCELERATION_GAIN, DEFAULT_MAX_TIME_GAP, NLP_GRID, OptimizationOptions, single_threaded, SOLVERS,
        SPACING_GRID
    )
    from .optimal.plots import plot_aggregate
    from .optimal.search import optimize_gains, OptimizedGains, STARTS
    from .optimal.spacing import (
        acceleration_gains, acceleration_peak, DELAYED_SPACING_GRID, fixed_time_gap, spacing_peak, time_gaps
    )
    from .optimal.uncertainty import Scenario, Verdict, WorstCase, WorstCaseCritical
    from .ring.charts import CHART_QUANTITIES, ring_stability_chart, RingStabilityChart
    from .ring.controllability import (
        PBH_CLUSTER_RTOL, PBH_RTOL, ring_controllability, RingControllability, UncontrollableMode
    )
    from .ring.delayed import delayed_mode_roots, mode_delay_terms, reduced_delay_terms, ring_delay_terms
    from .ring.formation import (
        formation_study, FormationStudy, platoon_cav_positions, RingPlacement, uniform_cav_positions
    )
    from .ring.h2 import ring_h2, ring_objective, RingDesign, RingWeights, SDPCertificate
    from .ring.plant import ReducedRing, RingEquilibrium, RingPlant, RingRoad
    from .ring.spectrum import (
        identical_ring_spectrum, mode_eigenvalues, ring_spectrum, RING_STABILITY_RTOL, RingSpectrum, SPECTRUM_METHODS
    )
    from .ring.structured import communication_pattern, invariant_blocks, structured_ring_h2, StructuredRingDesign
    from .setup import TrafficSetup
    from .simulation.config import check_delays, check_step, SimulationConfig
    from .simulation.drivers import draw_hdv_parameters, hdv_drivers, HdvDrivers
    from .simulation.engine import simulate, Simulator
    from .simulation.linear import (
        delayed_euler_response, discrete_string_response, linear_euler_trajectories, predicted_amplification,
        semi_implicit_euler_response
    )
    from .simulation.metrics import harmonic_amplitude, METRIC_NAMES, MetricAccumulator, trajectory_metrics
    from .simulation.plots import figure3, figure4, plot_velocity_field, VELOCITY_CMAP, velocity_limits
    from .simulation.reproduce import (
        FIG3_TOPOLOGIES, FIG4_TOPOLOGIES, figure3_runs, figure4_runs, figure4_summary, reproduce_figures
    )
    from .simulation.results import SimulationResult, Status
    from .simulation.ring import RingSimulator, simulate_ring
    from .simulation.ring_controllers import (
        CAV_CONTROLLERS, FollowerStopper, PISaturation, ring_h2_controller, RingController, RingGainController
    )
    from .simulation.ring_linear import fitted_growth_rate, linear_ring_trajectories
    from .simulation.ring_metrics import (
        ring_trajectory_metrics, RingMetricAccumulator, settling_time, vehicle_specific_power, VSP_COEFFICIENTS
    )
    from .simulation.ring_plots import plot_ring_spacetime
    from .simulation.ring_results import RingSimulationResult
    from .simulation.scenarios import CustomProfile, EmergencyBraking, HeadProfile, PaperPerturbation, Sinusoid
    from .simulation.sumo.engine import simulate_sumo, SumoSimulator
    from .simulation.sumo.export import export_scenario
    from .simulation.sumo.install import sumo_binary, sumo_environment, SUMO_RELEASE, SumoNotInstalledError
    from .simulation.sumo.mapping import check_representable, VehicleType
    from .simulation.sumo.ring_engine import simulate_ring_sumo, SumoRingSimulator
    from .simulation.sumo.ring_export import export_ring_scenario
    from .simulation.sumo.ring_scenario import SumoRingScenario
    from .simulation.sumo.scenario import SumoScenario
    from .simulation.sweep import COLUMNS, read_rows, run_sweep, run_tasks, RunTask, SweepSpec
    from .traffic.composition import decompose, Decomposition, generator, random_placement, Role
    from .traffic.delays import as_delays, Delays
    from .traffic.plant import assemble, assemble_symbolic, block_pattern, PlatoonPlant, vehicle_chain
    from .traffic.responses import car_following_state_space, closed_loop, delayed_car_following, symbolic_closed_loop
    from .traffic.topology import (
        CAV_LAWS, CavLaw, MixtureWeights, Platoon, SubsystemKey, Topology, TOPOLOGY_COLUMNS, TOPOLOGY_NAMES
    )

#: Public name -> sub-module defining it. The sub-modules (and numpy, scipy, sympy with them) are
#: imported on first use, so ``python -m symplatoon --help`` and ``import symplatoon.errors`` stay light.
_EXPORTS: dict[str, str] = {
    **dict.fromkeys([
        "compare_designs", "default_designs", "design_names", "DesignRow", "DESIGNS", "format_table"
    ], "criterion.comparison"),
    **dict.fromkeys(["critical_delay", "CriticalDelay"], "criterion.critical_delay"),
    **dict.fromkeys(["critical_rate_chart", "CriticalRateChart"], "criterion.delay_charts"),
    **dict.fromkeys([
        "ExpectedSubsystem", "MAX_DESIGNS", "member_response", "realization_gain", "STACK_METHODS"
    ], "criterion.expectation"),
    **dict.fromkeys(["fig2_panel", "figure_format", "plot_magnitude", "shade_stability_regions"], "criterion.plots"),
    **dict.fromkeys([
        "monte_carlo_stability", "MonteCarloStability", "RealizationStability", "segment_models",
        "string_frequency_response", "string_stability_of"
    ], "criterion.realization"),
    **dict.fromkeys(["robust_critical_penetration", "RobustAnalysis", "RobustCritical"], "criterion.robust"),
    **dict.fromkeys([
        "DB_PER_NEPER", "describe_unstable", "Evaluation", "PAPER_GRID", "Segment", "subsystem_label",
        "subsystem_model", "SubsystemSpectra"
    ], "criterion.spectra"),
    **dict.fromkeys(["plot_splits", "split_study", "SplitStudy"], "criterion.splits"),
    **dict.fromkeys([
        "critical_penetration", "CriticalPenetration", "string_stability", "StringStabilityAnalysis",
        "StringStabilityResult"
    ], "criterion.stability"),
    **dict.fromkeys(["delayed_subsystem_model"], "criterion.subsystems"),
    **dict.fromkeys(["AugmentedPlatoon", "DelayAwareLQRDesign"], "design.delay_aware"),
    **dict.fromkeys(["H2Design", "HinfDesign", "StructuredHinfDesign"], "design.lmi"),
    **dict.fromkeys(["Design", "LQRDesign"], "design.lqr"),
    **dict.fromkeys(["PrecomputedDesign"], "design.precomputed"),
    **dict.fromkeys(["state_index", "StaticGainDesign", "vehicle_ids"], "design.static"),
    **dict.fromkeys([
        "AnalysisError", "EquilibriumError", "ModelError", "ParameterError", "SymplatoonError"
    ], "errors"),
    **dict.fromkeys(["AffineResponse"], "lcc.affine"),
    **dict.fromkeys(["analyze_lcc", "LCC_GRID", "LCCResult"], "lcc.analysis"),
    **dict.fromkeys(["crossing_gains", "plant_stability", "PlantStability"], "lcc.crossings"),
    **dict.fromkeys(["grid_axis", "hurwitz", "MAX_POINTS", "region_map", "RegionMap"], "lcc.regions"),
    **dict.fromkeys(["CANCELLATION", "chain_form", "ChainBatch", "ChainForm"], "linear.chain"),
    **dict.fromkeys(["DELAYED_METHODS", "DelayedStateSpace", "pade_realization"], "linear.delayed"),
    **dict.fromkeys([
        "check_omega", "FrequencyGrid", "from_db", "interior_maxima", "refine_maxima", "to_db"
    ], "linear.frequency"),
    **dict.fromkeys([
        "characteristic_matrix", "rightmost_roots", "spectral_abscissa_delayed", "winding_number"
    ], "linear.quasipolynomial"),
    **dict.fromkeys(["COEFFICIENT_RTOL", "low_frequency_coefficient", "RationalTransferFunction"], "linear.rational"),
    **dict.fromkeys([
        "frequency_response", "RESPONSE_METHODS", "SisoResponse", "spectral_abscissa", "StateSpaceResponse"
    ], "linear.state_space"),
    **dict.fromkeys(["BUILTIN_MODELS", "model_from_name"], "models"),
    **dict.fromkeys([
        "car_following_transfer_function", "CarFollowingModel", "DS", "Linearization", "Parameter", "S",
        "STRING_FUNCTIONS", "V"
    ], "models.base"),
    **dict.fromkeys(["cacc"], "models.cacc"),
    **dict.fromkeys(["Distribution", "DriverPopulation", "Fixed", "GAINS", "Normal", "Uniform"], "models.drivers"),
    **dict.fromkeys(["idm"], "models.idm"),
    **dict.fromkeys(["ovm"], "models.ovm"),
    **dict.fromkeys(["range_policy"], "models.range_policy"),
    **dict.fromkeys(["DriverLinearizations", "VectorLinearizer"], "models.vectorized"),
    **dict.fromkeys(["DelayedShape", "DelayFreeShape", "PadeRouth"], "optimal.closed_form"),
    **dict.fromkeys(["CriterionProblem"], "optimal.nlp"),
    **dict.fromkeys([
        "DEFAULT_MAX_ACCELERATION_GAIN", "DEFAULT_MAX_TIME_GAP", "NLP_GRID", "OptimizationOptions",
        "single_threaded", "SOLVERS", "SPACING_GRID"
    ], "optimal.options"),
    **dict.fromkeys(["plot_aggregate"], "optimal.plots"),
    **dict.fromkeys(["optimize_gains", "OptimizedGains", "STARTS"], "optimal.search"),
    **dict.fromkeys([
        "acceleration_gains", "acceleration_peak", "DELAYED_SPACING_GRID", "fixed_time_gap", "spacing_peak",
        "time_gaps"
    ], "optimal.spacing"),
    **dict.fromkeys(["Scenario", "Verdict", "WorstCase", "WorstCaseCritical"], "optimal.uncertainty"),
    **dict.fromkeys(["CHART_QUANTITIES", "ring_stability_chart", "RingStabilityChart"], "ring.charts"),
    **dict.fromkeys([
        "PBH_CLUSTER_RTOL", "PBH_RTOL", "ring_controllability", "RingControllability", "UncontrollableMode"
    ], "ring.controllability"),
    **dict.fromkeys([
        "delayed_mode_roots", "mode_delay_terms", "reduced_delay_terms", "ring_delay_terms"
    ], "ring.delayed"),
    **dict.fromkeys([
        "formation_study", "FormationStudy", "platoon_cav_positions", "RingPlacement",
        "uniform_cav_positions"
    ], "ring.formation"),
    **dict.fromkeys(["ring_h2", "ring_objective", "RingDesign", "RingWeights", "SDPCertificate"], "ring.h2"),
    **dict.fromkeys(["ReducedRing", "RingEquilibrium", "RingPlant", "RingRoad"], "ring.plant"),
    **dict.fromkeys([
        "identical_ring_spectrum", "mode_eigenvalues", "ring_spectrum", "RING_STABILITY_RTOL",
        "RingSpectrum", "SPECTRUM_METHODS"
    ], "ring.spectrum"),
    **dict.fromkeys([
        "communication_pattern", "invariant_blocks", "structured_ring_h2", "StructuredRingDesign"
    ], "ring.structured"),
    **dict.fromkeys(["TrafficSetup"], "setup"),
    **dict.fromkeys(["check_delays", "check_step", "SimulationConfig"], "simulation.config"),
    **dict.fromkeys(["draw_hdv_parameters", "hdv_drivers", "HdvDrivers"], "simulation.drivers"),
    **dict.fromkeys(["simulate", "Simulator"], "simulation.engine"),
    **dict.fromkeys([
        "delayed_euler_response", "discrete_string_response", "linear_euler_trajectories",
        "predicted_amplification", "semi_implicit_euler_response"
    ], "simulation.linear"),
    **dict.fromkeys([
        "harmonic_amplitude", "METRIC_NAMES", "MetricAccumulator", "trajectory_metrics"
    ], "simulation.metrics"),
    **dict.fromkeys([
        "figure3", "figure4", "plot_velocity_field", "VELOCITY_CMAP", "velocity_limits"
    ], "simulation.plots"),
    **dict.fromkeys([
        "FIG3_TOPOLOGIES", "FIG4_TOPOLOGIES", "figure3_runs", "figure4_runs", "figure4_summary",
        "reproduce_figures"
    ], "simulation.reproduce"),
    **dict.fromkeys(["SimulationResult", "Status"], "simulation.results"),
    **dict.fromkeys(["RingSimulator", "simulate_ring"], "simulation.ring"),
    **dict.fromkeys([
        "CAV_CONTROLLERS", "FollowerStopper", "PISaturation", "ring_h2_controller", "RingController",
        "RingGainController"
    ], "simulation.ring_controllers"),
    **dict.fromkeys(["fitted_growth_rate", "linear_ring_trajectories"], "simulation.ring_linear"),
    **dict.fromkeys([
        "ring_trajectory_metrics", "RingMetricAccumulator", "settling_time", "vehicle_specific_power",
        "VSP_COEFFICIENTS"
    ], "simulation.ring_metrics"),
    **dict.fromkeys(["plot_ring_spacetime"], "simulation.ring_plots"),
    **dict.fromkeys(["RingSimulationResult"], "simulation.ring_results"),
    **dict.fromkeys([
        "CustomProfile", "EmergencyBraking", "HeadProfile", "PaperPerturbation", "Sinusoid"
    ], "simulation.scenarios"),
    **dict.fromkeys(["simulate_sumo", "SumoSimulator"], "simulation.sumo.engine"),
    **dict.fromkeys(["export_scenario"], "simulation.sumo.export"),
    **dict.fromkeys([
        "sumo_binary", "sumo_environment", "SUMO_RELEASE", "SumoNotInstalledError"
    ], "simulation.sumo.install"),
    **dict.fromkeys(["check_representable", "VehicleType"], "simulation.sumo.mapping"),
    **dict.fromkeys(["simulate_ring_sumo", "SumoRingSimulator"], "simulation.sumo.ring_engine"),
    **dict.fromkeys(["export_ring_scenario"], "simulation.sumo.ring_export"),
    **dict.fromkeys(["SumoRingScenario"], "simulation.sumo.ring_scenario"),
    **dict.fromkeys(["SumoScenario"], "simulation.sumo.scenario"),
    **dict.fromkeys(["COLUMNS", "read_rows", "run_sweep", "run_tasks", "RunTask", "SweepSpec"], "simulation.sweep"),
    **dict.fromkeys(["decompose", "Decomposition", "generator", "random_placement", "Role"], "traffic.composition"),
    **dict.fromkeys(["as_delays", "Delays"], "traffic.delays"),
    **dict.fromkeys([
        "assemble", "assemble_symbolic", "block_pattern", "PlatoonPlant", "vehicle_chain"
    ], "traffic.plant"),
    **dict.fromkeys([
        "car_following_state_space", "closed_loop", "delayed_car_following", "symbolic_closed_loop"
    ], "traffic.responses"),
    **dict.fromkeys([
        "CAV_LAWS", "CavLaw", "MixtureWeights", "Platoon", "SubsystemKey", "Topology", "TOPOLOGY_COLUMNS",
        "TOPOLOGY_NAMES"
    ], "traffic.topology"),
}


def __getattr__(name: str) -> Any:
    """Import the sub-module behind a public name (or a sub-module itself) on first access."""
    if name in _EXPORTS:
        value = getattr(importlib.import_module(f".{_EXPORTS[name]}", __name__), name)
    elif not name.startswith("__"):
        try:
            value = importlib.import_module(f".{name}", __name__)
        except ModuleNotFoundError as exc:
            if exc.name != f"{__name__}.{name}":
                raise
            raise AttributeError(f"module {__name__!r} has no attribute {name!r}") from None
    else:
        raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
    globals()[name] = value
    return value


def __dir__() -> list[str]:
    return sorted(set(globals()) | set(_EXPORTS))


__version__ = "0.1.0"

__all__ = [
    "acceleration_gains", "acceleration_peak", "AffineResponse", "AnalysisError", "analyze_lcc", "as_delays",
    "assemble", "assemble_symbolic", "AugmentedPlatoon", "block_pattern", "BUILTIN_MODELS", "cacc",
    "CANCELLATION", "car_following_state_space", "car_following_transfer_function", "CarFollowingModel",
    "CAV_CONTROLLERS", "CAV_LAWS", "CavLaw", "chain_form", "ChainBatch", "ChainForm", "characteristic_matrix",
    "CHART_QUANTITIES", "check_delays", "check_omega", "check_representable", "check_step", "closed_loop",
    "COEFFICIENT_RTOL", "COLUMNS", "communication_pattern", "compare_designs", "CriterionProblem",
    "critical_delay", "critical_penetration", "critical_rate_chart", "CriticalDelay", "CriticalPenetration",
    "CriticalRateChart", "crossing_gains", "CustomProfile", "DB_PER_NEPER", "decompose", "Decomposition",
    "default_designs", "DEFAULT_MAX_ACCELERATION_GAIN", "DEFAULT_MAX_TIME_GAP", "DelayAwareLQRDesign",
    "delayed_car_following", "delayed_euler_response", "DELAYED_METHODS", "delayed_mode_roots",
    "DELAYED_SPACING_GRID", "delayed_subsystem_model", "DelayedShape", "DelayedStateSpace", "DelayFreeShape",
    "Delays", "describe_unstable", "Design", "design_names", "DesignRow", "DESIGNS", "discrete_string_response",
    "Distribution", "draw_hdv_parameters", "DriverLinearizations", "DriverPopulation", "DS", "EmergencyBraking",
    "EquilibriumError", "Evaluation", "ExpectedSubsystem", "export_ring_scenario", "export_scenario",
    "fig2_panel", "FIG3_TOPOLOGIES", "FIG4_TOPOLOGIES", "figure3", "figure3_runs", "figure4", "figure4_runs",
    "figure4_summary", "figure_format", "fitted_growth_rate", "Fixed", "fixed_time_gap", "FollowerStopper",
    "format_table", "formation_study", "FormationStudy", "frequency_response", "FrequencyGrid", "from_db",
    "GAINS", "generator", "grid_axis", "H2Design", "harmonic_amplitude", "hdv_drivers", "HdvDrivers",
    "HeadProfile", "HinfDesign", "hurwitz", "identical_ring_spectrum", "idm", "interior_maxima",
    "invariant_blocks", "LCC_GRID", "LCCResult", "linear_euler_trajectories", "linear_ring_trajectories",
    "Linearization", "low_frequency_coefficient", "LQRDesign", "MAX_DESIGNS", "MAX_POINTS", "member_response",
    "METRIC_NAMES", "MetricAccumulator", "MixtureWeights", "mode_delay_terms", "mode_eigenvalues",
    "model_from_name", "ModelError", "monte_carlo_stability", "MonteCarloStability", "NLP_GRID", "Normal",
    "OptimizationOptions", "optimize_gains", "OptimizedGains", "ovm", "pade_realization", "PadeRouth",
    "PAPER_GRID", "PaperPerturbation", "Parameter", "ParameterError", "PBH_CLUSTER_RTOL", "PBH_RTOL",
    "PISaturation", "plant_stability", "PlantStability", "Platoon", "platoon_cav_positions", "PlatoonPlant",
    "plot_aggregate", "plot_magnitude", "plot_ring_spacetime", "plot_splits", "plot_velocity_field",
    "PrecomputedDesign", "predicted_amplification", "random_placement", "range_policy",
    "RationalTransferFunction", "read_rows", "realization_gain", "RealizationStability", "reduced_delay_terms",
    "ReducedRing", "refine_maxima", "region_map", "RegionMap", "reproduce_figures", "RESPONSE_METHODS",
    "rightmost_roots", "ring_controllability", "ring_delay_terms", "ring_h2", "ring_h2_controller",
    "ring_objective", "ring_spectrum", "ring_stability_chart", "RING_STABILITY_RTOL", "ring_trajectory_metrics",
    "RingControllability", "RingController", "RingDesign", "RingEquilibrium", "RingGainController",
    "RingMetricAccumulator", "RingPlacement", "RingPlant", "RingRoad", "RingSimulationResult", "RingSimulator",
    "RingSpectrum", "RingStabilityChart", "RingWeights", "robust_critical_penetration", "RobustAnalysis",
    "RobustCritical", "Role", "run_sweep", "run_tasks", "RunTask", "S", "Scenario", "SDPCertificate", "Segment",
    "segment_models", "semi_implicit_euler_response", "settling_time", "shade_stability_regions", "simulate",
    "simulate_ring", "simulate_ring_sumo", "simulate_sumo", "SimulationConfig", "SimulationResult", "Simulator",
    "single_threaded", "Sinusoid", "SisoResponse", "SOLVERS", "SPACING_GRID", "spacing_peak", "spectral_abscissa",
    "spectral_abscissa_delayed", "SPECTRUM_METHODS", "split_study", "SplitStudy", "STACK_METHODS", "STARTS",
    "state_index", "StateSpaceResponse", "StaticGainDesign", "Status", "string_frequency_response",
    "STRING_FUNCTIONS", "string_stability", "string_stability_of", "StringStabilityAnalysis",
    "StringStabilityResult", "structured_ring_h2", "StructuredHinfDesign", "StructuredRingDesign",
    "subsystem_label", "subsystem_model", "SubsystemKey", "SubsystemSpectra", "sumo_binary", "sumo_environment",
    "SUMO_RELEASE", "SumoNotInstalledError", "SumoRingScenario", "SumoRingSimulator", "SumoScenario",
    "SumoSimulator", "SweepSpec", "symbolic_closed_loop", "SymplatoonError", "time_gaps", "to_db", "Topology",
    "TOPOLOGY_COLUMNS", "TOPOLOGY_NAMES", "TrafficSetup", "trajectory_metrics", "UncontrollableMode", "Uniform",
    "uniform_cav_positions", "V", "VectorLinearizer", "vehicle_chain", "vehicle_ids", "vehicle_specific_power",
    "VehicleType", "VELOCITY_CMAP", "velocity_limits", "Verdict", "VSP_COEFFICIENTS", "winding_number",
    "WorstCase", "WorstCaseCritical"
]
