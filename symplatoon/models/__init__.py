"""Car-following models: the base class and the built-in OVM, IDM and CACC.

``BUILTIN_MODELS`` maps the command-line names to the factories.
"""

from __future__ import annotations

from collections.abc import Callable
from types import MappingProxyType

from .base import DS, S, V, CarFollowingModel, Linearization, Parameter
from .cacc import cacc
from .idm import idm
from .ovm import ovm

__all__ = ["BUILTIN_MODELS", "DS", "S", "V", "CarFollowingModel", "Linearization", "Parameter",
           "cacc", "idm", "ovm"]

#: Built-in model factories by their command-line name (read-only).
BUILTIN_MODELS: MappingProxyType[str, Callable[..., CarFollowingModel]] = MappingProxyType(
    {"ovm": ovm, "idm": idm, "cacc": cacc}
)
