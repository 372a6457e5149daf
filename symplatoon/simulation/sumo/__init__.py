"""The simulator's scenarios in Eclipse SUMO (the straight road and the ring): vType mapping, export to a ``sumo -c``
folder, runs through libsumo / TraCI.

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

from .engine import SumoSimulator, simulate_sumo
from .export import export_scenario
from .install import SUMO_RELEASE, SumoNotInstalledError
from .mapping import VehicleType, check_representable
from .ring_engine import SumoRingSimulator, simulate_ring_sumo
from .ring_export import export_ring_scenario
from .ring_scenario import SumoRingScenario
from .scenario import SumoScenario

__all__ = [
    "SUMO_RELEASE", "SumoNotInstalledError", "SumoRingScenario", "SumoRingSimulator", "SumoScenario", "SumoSimulator",
    "VehicleType", "check_representable", "export_ring_scenario", "export_scenario", "simulate_ring_sumo",
    "simulate_sumo",
]
