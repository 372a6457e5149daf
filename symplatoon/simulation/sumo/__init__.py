"""The simulator's scenario in Eclipse SUMO: vType mapping, export to a ``sumo -c`` folder, runs through libsumo / TraCI.

Needs the optional packages (``pip install "symplatoon[sumo]"``); they are imported when a run or
an export starts, never on import of this package or of :mod:`symplatoon.simulation`.

>>> from symplatoon import Topology
>>> from symplatoon.models import idm
>>> from symplatoon.setup import TrafficSetup
>>> from symplatoon.simulation import SimulationConfig
>>> from symplatoon.simulation.sumo import SumoSimulator
>>> result = SumoSimulator(Topology.msl(4), TrafficSetup(hdv=idm()), SimulationConfig(duration=20.0)).run([0, 1, 0, 0])
>>> result.summary()["status"]
'ok'
"""

from ._install import SUMO_RELEASE, SumoNotInstalledError
from .engine import SumoSimulator, simulate_sumo
from .export import CONFIG_NAME, FILES, export_scenario
from .mapping import (
    VehicleType,
    cav_type,
    check_representable,
    hdv_type,
    head_type,
    is_idm,
)
from .scenario import SumoScenario

__all__ = [
    "CONFIG_NAME", "FILES", "SUMO_RELEASE", "SumoNotInstalledError", "SumoScenario", "SumoSimulator", "VehicleType",
    "cav_type", "check_representable", "export_scenario", "hdv_type", "head_type", "is_idm", "simulate_sumo",
]
