"""The optional SUMO packages: their import on demand, the binaries they bring, and the error without them.

The packages (``eclipse-sumo``, ``libsumo``, ``traci``, ``sumolib``, pinned to one release by the
``sumo`` extra) are imported only inside the functions here, so importing
:mod:`symplatoon.simulation` or this sub-package never loads them.
"""

from __future__ import annotations

import os
from pathlib import Path
from types import ModuleType

from ...errors import SymplatoonError

__all__ = ["SUMO_RELEASE", "SumoNotInstalledError", "sumo_binary", "sumo_environment"]

#: The SUMO release of the ``sumo`` extra (the four packages are pinned to it).
SUMO_RELEASE = "1.28.0"

_HINT = 'SUMO is not installed: pip install "symplatoon[sumo]"'


class SumoNotInstalledError(SymplatoonError, ImportError):
    """The optional SUMO packages are missing (``pip install "symplatoon[sumo]"``).

    Examples
    --------
    >>> issubclass(SumoNotInstalledError, ImportError), str(SumoNotInstalledError())
    (True, 'SUMO is not installed: pip install "symplatoon[sumo]"')
    """

    def __init__(self, message: str = _HINT) -> None:
        super().__init__(message)


def _module(name: str) -> ModuleType:
    import importlib

    try:
        return importlib.import_module(name)
    except ImportError as exc:
        raise SumoNotInstalledError(f"{_HINT} (module {name} is missing)") from exc


def sumo_home() -> Path:
    """``SUMO_HOME`` of the ``eclipse-sumo`` package (its ``bin/`` holds ``sumo`` and ``netconvert``).

    Examples
    --------
    >>> (sumo_home() / "bin").is_dir()
    True
    """
    return Path(_module("sumo").SUMO_HOME)


def sumo_environment() -> dict[str, str]:
    """The process environment with ``SUMO_HOME`` set to the package's (the binaries then find their data).

    Examples
    --------
    >>> "SUMO_HOME" in sumo_environment()
    True
    """
    return {**os.environ, "SUMO_HOME": str(sumo_home())}


def sumo_binary(name: str = "sumo") -> Path:
    """The path of one of the package's binaries (``sumo``, ``netconvert``, ...).

    Raises
    ------
    SumoNotInstalledError
        ``eclipse-sumo`` is missing, or has no such binary.

    Examples
    --------
    >>> sumo_binary().name
    'sumo'
    """
    path = sumo_home() / "bin" / name
    if not path.is_file():
        raise SumoNotInstalledError(f"{_HINT} (the eclipse-sumo package has no binary {name} at {path})")
    return path


def import_libsumo() -> ModuleType:
    """The ``libsumo`` module (SUMO in this process), with ``SUMO_HOME`` set for it.

    Examples
    --------
    >>> hasattr(import_libsumo(), "simulationStep")
    True
    """
    os.environ.setdefault("SUMO_HOME", str(sumo_home()))
    return _module("libsumo")


def import_traci() -> ModuleType:
    """The ``traci`` module (SUMO in a child process, over a socket).

    Examples
    --------
    >>> hasattr(import_traci(), "start")
    True
    """
    return _module("traci")
