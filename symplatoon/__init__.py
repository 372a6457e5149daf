"""symplatoon: symbolic modeling, controller synthesis and string-stability analysis of mixed traffic.

The public API, re-exported from the sub-modules::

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
    from .traffic.composition import Decomposition, Role, decompose, random_placement
    from .design.delay_aware import DelayAwareLQRDesign
    from .design.lqr import Design, LQRDesign
    from .errors import AnalysisError, EquilibriumError, ModelError, ParameterError, SymplatoonError
    from .models import BUILTIN_MODELS, DS, S, V, CarFollowingModel, Linearization, Parameter, cacc, idm, ovm
    from .traffic.plant import PlatoonPlant, assemble, assemble_symbolic
    from .setup import TrafficSetup
    from .criterion.spectra import PAPER_GRID
    from .criterion.stability import (
        CriticalPenetration,
        StringStabilityAnalysis,
        StringStabilityResult,
        critical_penetration,
        string_stability,
    )
    from .traffic.topology import MixtureWeights, Platoon, Topology
    from .linear.frequency import FrequencyGrid
    from .linear.rational import RationalTransferFunction
    from .linear.state_space import StateSpaceResponse, frequency_response
    from .models.base import car_following_transfer_function
    from .traffic.responses import closed_loop, symbolic_closed_loop

#: Public name -> sub-module defining it. The sub-modules (and numpy, scipy, sympy with them) are
#: imported on first use, so ``python -m symplatoon --help`` and ``import symplatoon.errors`` stay light.
_EXPORTS: dict[str, str] = {
    **dict.fromkeys(["Decomposition", "Role", "decompose", "random_placement"], "traffic.composition"),
    **dict.fromkeys(["Design", "LQRDesign"], "design.lqr"),
    **dict.fromkeys(["DelayAwareLQRDesign"], "design.delay_aware"),
    **dict.fromkeys(["AnalysisError", "EquilibriumError", "ModelError", "ParameterError", "SymplatoonError"], "errors"),
    **dict.fromkeys(["BUILTIN_MODELS", "DS", "S", "V", "CarFollowingModel", "Linearization", "Parameter", "cacc",
                     "idm", "ovm"], "models"),
    **dict.fromkeys(["PlatoonPlant", "assemble", "assemble_symbolic"], "traffic.plant"),
    **dict.fromkeys(["TrafficSetup"], "setup"),
    **dict.fromkeys(["PAPER_GRID"], "criterion.spectra"),
    **dict.fromkeys(["CriticalPenetration", "StringStabilityAnalysis", "StringStabilityResult",
                     "critical_penetration", "string_stability"], "criterion.stability"),
    **dict.fromkeys(["MixtureWeights", "Platoon", "Topology"], "traffic.topology"),
    **dict.fromkeys(["FrequencyGrid"], "linear.frequency"),
    **dict.fromkeys(["RationalTransferFunction"], "linear.rational"),
    **dict.fromkeys(["StateSpaceResponse", "frequency_response"], "linear.state_space"),
    **dict.fromkeys(["car_following_transfer_function"], "models.base"),
    **dict.fromkeys(["closed_loop", "symbolic_closed_loop"], "traffic.responses"),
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
    "AnalysisError", "BUILTIN_MODELS", "CarFollowingModel", "CriticalPenetration", "DS",
    "Decomposition", "DelayAwareLQRDesign", "Design", "EquilibriumError", "FrequencyGrid", "LQRDesign", "Linearization", "MixtureWeights", "ModelError",
    "PAPER_GRID", "Parameter", "ParameterError", "Platoon", "PlatoonPlant", "RationalTransferFunction", "Role", "S",
    "StateSpaceResponse", "StringStabilityAnalysis", "StringStabilityResult", "SymplatoonError", "Topology",
    "TrafficSetup", "V", "assemble", "assemble_symbolic", "cacc", "car_following_transfer_function", "closed_loop",
    "critical_penetration", "decompose", "frequency_response", "idm", "ovm", "random_placement",
    "string_stability", "symbolic_closed_loop",
]
