"""symplatoon: symbolic modelling, controller synthesis and string-stability analysis of mixed traffic.

The public API, re-exported from the sub-modules::

    model -> linearize -> plant -> design -> criterion -> figure

>>> import symplatoon as sp
>>> lin = sp.ovm().linearize(15.0)                      # alpha1..alpha3 at v* = 15 m/s
>>> plant = sp.assemble("MSL", 4, lin)                  # eq. 10-14
>>> K = sp.LQRDesign()(plant)                           # Q = I, R = 1, u = -K x
>>> sp.critical_penetration("MSL", 4).grid_critical     # Fig. 2(a) reading
0.3

Heavy optional dependencies (cvxpy, casadi, matplotlib) are imported only by the
functions that need them.
"""

from __future__ import annotations

import importlib
from typing import TYPE_CHECKING, Any

if TYPE_CHECKING:
    from .design import Design, LQRDesign
    from .errors import AnalysisError, EquilibriumError, ModelError, ParameterError, SymplatoonError
    from .models import BUILTIN_MODELS, DS, S, V, CarFollowingModel, Linearization, Parameter, cacc, idm, ovm
    from .platoon import PlatoonPlant, Topology, assemble, assemble_symbolic
    from .stability import (
        PAPER_GRID,
        CriticalPenetration,
        MixtureWeights,
        Strategy,
        StringStabilityAnalysis,
        StringStabilityResult,
        TrafficSetup,
        critical_penetration,
        mixture_weights,
        string_stability,
    )
    from .transfer import (
        RationalTransferFunction,
        StateSpaceResponse,
        car_following_transfer_function,
        closed_loop,
        frequency_response,
        symbolic_closed_loop,
    )

#: Public name -> sub-module defining it. The sub-modules (and numpy, scipy, sympy with them) are
#: imported on first use, so ``python -m symplatoon --help`` and ``import symplatoon.errors`` stay light.
_EXPORTS: dict[str, str] = {
    **dict.fromkeys(["Design", "LQRDesign"], "design"),
    **dict.fromkeys(["AnalysisError", "EquilibriumError", "ModelError", "ParameterError", "SymplatoonError"], "errors"),
    **dict.fromkeys(["BUILTIN_MODELS", "DS", "S", "V", "CarFollowingModel", "Linearization", "Parameter", "cacc",
                     "idm", "ovm"], "models"),
    **dict.fromkeys(["PlatoonPlant", "Topology", "assemble", "assemble_symbolic"], "platoon"),
    **dict.fromkeys(["PAPER_GRID", "CriticalPenetration", "MixtureWeights", "Strategy", "StringStabilityAnalysis",
                     "StringStabilityResult", "TrafficSetup", "critical_penetration", "mixture_weights",
                     "string_stability"], "stability"),
    **dict.fromkeys(["RationalTransferFunction", "StateSpaceResponse", "car_following_transfer_function",
                     "closed_loop", "frequency_response", "symbolic_closed_loop"], "transfer"),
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
    "AnalysisError", "BUILTIN_MODELS", "CarFollowingModel", "CriticalPenetration", "DS", "Design",
    "EquilibriumError", "LQRDesign", "Linearization", "MixtureWeights", "ModelError", "PAPER_GRID",
    "Parameter", "ParameterError", "PlatoonPlant", "RationalTransferFunction", "S", "StateSpaceResponse",
    "Strategy", "StringStabilityAnalysis", "StringStabilityResult", "SymplatoonError", "Topology",
    "TrafficSetup", "V", "assemble", "assemble_symbolic", "cacc", "car_following_transfer_function",
    "closed_loop", "critical_penetration", "frequency_response", "idm", "mixture_weights", "ovm",
    "string_stability", "symbolic_closed_loop",
]
