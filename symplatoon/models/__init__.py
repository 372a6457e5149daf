"""Car-following models: the base class and the built-in OVM, IDM, CACC and range policy.

``BUILTIN_MODELS`` maps the command-line names to the factories. The sympy objects ``S``, ``DS``,
``V`` and ``STRING_FUNCTIONS`` are created on first access, so importing this package does not import sympy.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping
from types import MappingProxyType
from typing import Any

from ..errors import ParameterError
from . import base
from .base import CarFollowingModel, Linearization, Parameter
from .cacc import cacc
from .idm import idm
from .ovm import ovm
from .range_policy import range_policy

__all__ = ["BUILTIN_MODELS", "DS", "S", "STRING_FUNCTIONS", "V", "CarFollowingModel", "Linearization", "Parameter",
           "cacc", "idm", "model_from_name", "ovm", "range_policy"]

#: Built-in model factories by their command-line name (read-only).
BUILTIN_MODELS: MappingProxyType[str, Callable[..., CarFollowingModel]] = MappingProxyType(
    {"ovm": ovm, "idm": idm, "cacc": cacc, "range": range_policy}
)


def __getattr__(name: str) -> Any:
    """``S``, ``DS``, ``V`` and ``STRING_FUNCTIONS`` from :mod:`symplatoon.models.base`, on first access (PEP 562)."""
    if name in ("S", "DS", "V", "STRING_FUNCTIONS"):
        return getattr(base, name)
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


def model_from_name(name: str, parameters: Mapping[str, float] | None = None) -> CarFollowingModel:
    """A built-in model by its command-line name, with some parameters overridden.

    Examples
    --------
    >>> model_from_name("idm", {"T": 1.2}).values["T"]
    1.2
    """
    factory = BUILTIN_MODELS.get(str(name).lower())
    if factory is None:
        raise ParameterError(f"unknown model {name!r}; expected one of {sorted(BUILTIN_MODELS)}")
    return factory().with_parameters(**dict(parameters or {}))
