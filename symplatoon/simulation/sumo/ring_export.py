"""A :class:`~symplatoon.simulation.sumo.ring_scenario.SumoRingScenario` as a SUMO folder that ``sumo -c`` runs as is.

Files (``RING_FILES``):

- ``ring.nod.xml``, ``ring.edg.xml``: three nodes on a circle and the three one-lane edges of the
  loop, each with ``length = L / 3`` written as ``repr`` (module docs of
  :mod:`~symplatoon.simulation.sumo.ring_scenario`);
- ``ring.net.xml``: the network, compiled by the package's ``netconvert`` with
  ``--no-internal-links`` (no junction lanes: the lanes alone make the ring) and ``--precision 17``
  (the lane lengths to the last bit; at netconvert's usual 6 decimals the ring would be off by up
  to 1e-6 m and the velocities by about 1e-7 m/s);
- ``vehicles.rou.xml``: one vType per model (or per driver), three routes (the loop from each
  edge, ``repeat`` = :attr:`~symplatoon.simulation.sumo.ring_scenario.SumoRingScenario.laps`), and
  the vehicles, all departing at t = 0 at their exact initial positions and speeds
  (``insertionChecks="none"``);
- ``scenario.sumocfg``: the straight road's configuration (``export.write_config``:
  step ``dt``, no teleports, collisions reported, outputs at 12 decimals), ending after the
  ``K + 1`` steps of the run. The vehicles are inserted in SUMO's first step (at time 0) in their
  initial state, so sample ``k`` is the state SUMO's outputs stamp ``k dt`` (``sumo -c ...
  --fcd-output`` writes samples ``0..K``), and the one a TraCI client reads after its
  ``(k + 1)``-th ``simulationStep`` (there is no head whose speed sign needs the straight road's
  one-step shift);
- ``symplatoon.json``: ids, roles, the ring, the controller and the settings.

The folder is written through a temporary folder and moved into place, as on the straight road.
"""

from __future__ import annotations

import json
import os
import xml.etree.ElementTree as ET
from pathlib import Path

from ..results import Status
from .export import (
    CONFIG_NAME,
    compile_network,
    install_folder,
    write_config,
    write_xml,
    xml_number,
)
from .ring_scenario import RING_EDGES, SumoRingScenario

__all__ = ["export_ring_scenario"]

#: Every file a ring export writes.
RING_FILES = ("ring.nod.xml", "ring.edg.xml", "ring.net.xml", "vehicles.rou.xml", CONFIG_NAME, "symplatoon.json")


def edge_id(k: int) -> str:
    """The id of edge ``k`` of the loop (its lane is ``ring{k}_0``)."""
    return f"ring{k % RING_EDGES}"


def _network(scenario: SumoRingScenario, folder: Path) -> None:
    nodes = ET.Element("nodes")
    for k, (x, y) in enumerate(scenario.nodes):
        ET.SubElement(nodes, "node", id=f"n{k}", x=xml_number(x), y=xml_number(y))
    write_xml(nodes, folder / "ring.nod.xml")
    edges = ET.Element("edges")
    for k in range(RING_EDGES):
        ET.SubElement(edges, "edge", id=edge_id(k), attrib={
            "from": f"n{k}", "to": f"n{(k + 1) % RING_EDGES}", "numLanes": "1", "speed": xml_number(scenario.lane_speed),
            "length": xml_number(scenario.edge_length)})
    write_xml(edges, folder / "ring.edg.xml")
    compile_network(folder, "ring", precision=17)


def _routes(scenario: SumoRingScenario, folder: Path) -> None:
    routes = ET.Element("routes")
    for vtype in scenario.types:
        ET.SubElement(routes, "vType", id=vtype.id, attrib=dict(vtype.attributes))
    for k in range(RING_EDGES):
        ET.SubElement(routes, "route", id=f"from{k}", edges=" ".join(edge_id(k + j) for j in range(RING_EDGES)),
                      repeat=str(scenario.laps))
    for vid, kind, (edge, position), speed in zip(scenario.ids, scenario.type_of, scenario.departures, scenario.v0):
        ET.SubElement(routes, "vehicle", id=vid, type=kind, route=f"from{edge}", depart="0", departLane="0",
                      departPos=xml_number(position), departSpeed=xml_number(speed), insertionChecks="none")
    write_xml(routes, folder / "vehicles.rou.xml")


def _manifest(scenario: SumoRingScenario, folder: Path) -> None:
    road, eq, c = scenario.road, scenario.road.equilibrium, scenario.controller
    payload = {
        "format": "symplatoon-sumo/1", "road": "ring", "edges": [edge_id(k) for k in range(RING_EDGES)],
        "edge_length": scenario.edge_length, "length": eq.length, "n_vehicles": road.n_vehicles,
        "cav_positions": list(road.cav_positions), "cav_law": road.cav_law, "ids": scenario.ids,
        "types": scenario.type_of, "hdv": road.hdv.name, "v_eq": eq.v_eq, "s_eq": eq.s_eq,
        "controller": None if c is None else c.name, "t_on": None if c is None else c.t_on,
        "initial_positions": scenario.y0.tolist(), "initial_velocities": scenario.v0.tolist(),
        "dt": scenario.config.dt, "duration": scenario.config.duration, "vehicle_length": road.vehicle_length,
        "first_sample_time": 0.0, "status_codes": {"ok": Status.OK},
        "note": "CAVs follow the toolkit's ring controllers only when driven over TraCI "
                "(symplatoon.simulation.sumo.SumoRingSimulator); sumo -c alone drives them as their drivers' IDM",
    }
    (folder / "symplatoon.json").write_text(json.dumps(payload, indent=1) + "\n", encoding="utf-8")


def export_ring_scenario(scenario: SumoRingScenario, folder: str | os.PathLike[str]) -> Path:
    """Write ``scenario`` into ``folder`` (created if missing; its parent must exist); returns the ``.sumocfg``.

    Examples
    --------
    >>> import pathlib, tempfile
    >>> from symplatoon.models import idm
    >>> from symplatoon.ring.plant import RingRoad
    >>> from symplatoon.simulation import SimulationConfig
    >>> scenario = SumoRingScenario.build(RingRoad(6, (3,), hdv=idm(), length=150.0),
    ...                                   config=SimulationConfig(duration=20.0), initial_perturbation=0.5)
    >>> cfg = export_ring_scenario(scenario, pathlib.Path(tempfile.mkdtemp()) / "ring")
    >>> cfg.name, sorted(p.name for p in cfg.parent.iterdir()) == sorted(RING_FILES)
    ('scenario.sumocfg', True)
    """
    def write(staging: Path) -> None:
        _network(scenario, staging)
        _routes(scenario, staging)
        write_config(staging, {"net-file": "ring.net.xml", "route-files": "vehicles.rou.xml"}, scenario.config,
                     last_sample=scenario.config.n_steps)
        _manifest(scenario, staging)

    return install_folder(folder, RING_FILES, write)
