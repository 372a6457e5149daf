"""A :class:`~symplatoon.simulation.sumo.scenario.SumoScenario` as a SUMO folder that ``sumo -c`` runs as is.

Files (``FILES``):

- ``road.nod.xml``, ``road.edg.xml``: the straight one-lane road as plain nodes and edges;
- ``road.net.xml``: the network, compiled from them by the package's ``netconvert`` (the
  ``.net.xml`` format has lane shapes, junction shapes and internal invariants that netconvert
  guarantees and hand-written XML would have to imitate);
- ``vehicles.rou.xml``: one vType per model (or per driver with own parameters, see
  :mod:`~symplatoon.simulation.sumo.mapping`), the route, and the vehicles, all departing at
  t = 0 at their equilibrium positions and speed (``insertionChecks="none"``: the CAVs' gaps are
  the CACC's, shorter than a SUMO model would insert at);
- ``head.add.xml``: a variable speed sign on the lane carrying the head's profile, one sample per
  step, so that ``sumo -c`` without TraCI drives the head as the profile does (the HDVs'
  ``speedFactor`` keeps the sign from binding them);
- ``scenario.sumocfg``: the configuration (step length ``dt``, no teleports, collisions only
  reported, outputs at 12 decimals: ``sumo -c scenario.sumocfg --fcd-output fcd.xml`` writes the
  trajectories);
- ``symplatoon.json``: what the toolkit needs to drive the folder over TraCI again (ids, roles,
  the topology, the settings).

Everything but the network is plain XML written through :mod:`xml.etree.ElementTree`. The folder
is assembled in a temporary directory beside the target and moved into place: a new folder by one
rename, an existing one file by file (each file replaced whole); nothing is half-written on failure.

**SUMO's clock.** SUMO inserts vehicles at the end of the step at their departure time: after
its first step (SUMO time ``dt``) the vehicles stand at their departure state, our sample 0, and
sample ``k`` is SUMO time ``(k + 1) dt``. A speed sign's step at time ``t`` is in force for the
step that ends at ``t``, so the sign switches to the head's sample ``k`` at SUMO time
``(k + 1) dt``; the run ends at ``(K + 2) dt`` (SUMO stops before its end time).
"""

from __future__ import annotations

import json
import os
import shutil
import subprocess
import tempfile
import xml.etree.ElementTree as ET
from collections.abc import Callable
from pathlib import Path

import numpy as np

from ...errors import ParameterError
from ..config import SimulationConfig
from ..results import Status
from .install import sumo_binary, sumo_environment
from .scenario import SumoScenario

__all__ = ["export_scenario"]

#: The file of the configuration in an exported folder.
CONFIG_NAME = "scenario.sumocfg"
#: Every file an export writes.
FILES = ("road.nod.xml", "road.edg.xml", "road.net.xml", "vehicles.rou.xml", "head.add.xml", CONFIG_NAME,
         "symplatoon.json")
#: The lane of the straight road.
LANE = "road_0"
_EDGE = "road"


def sumo_time(sample: int, dt: float) -> float:
    """The SUMO time at which sample ``sample`` of ours is the state (see the module docs).

    Examples
    --------
    >>> sumo_time(0, 0.1), sumo_time(9, 0.1)
    (0.1, 1.0)
    """
    return round((sample + 1) * dt, 6)



def write_xml(element: ET.Element, path: Path) -> None:
    """Write ``element`` indented, as UTF-8 with a declaration."""
    ET.indent(element)
    ET.ElementTree(element).write(path, encoding="UTF-8", xml_declaration=True)


def xml_number(value: float) -> str:
    """A float as SUMO reads it back exactly (``repr`` round-trips)."""
    return repr(float(value))


def _network(scenario: SumoScenario, folder: Path) -> None:
    nodes = ET.Element("nodes")
    ET.SubElement(nodes, "node", id="start", x="0", y="0")
    ET.SubElement(nodes, "node", id="end", x=xml_number(scenario.road_length), y="0")
    write_xml(nodes, folder / "road.nod.xml")
    edges = ET.Element("edges")
    lane_speed = 2.0 * max(float(np.max(scenario.head)), 1.0)
    ET.SubElement(edges, "edge", id=_EDGE, attrib={"from": "start", "to": "end", "numLanes": "1",
                                                   "speed": xml_number(lane_speed)})
    write_xml(edges, folder / "road.edg.xml")
    compile_network(folder, "road", precision=6)


def compile_network(folder: Path, stem: str, *, precision: int) -> None:
    """``STEM.net.xml`` from ``STEM.nod.xml`` and ``STEM.edg.xml`` in ``folder`` by the package's ``netconvert``:
    no junction lanes, no turnarounds, coordinates as written, ``precision`` decimals."""
    command = [str(sumo_binary("netconvert")), "--node-files", f"{stem}.nod.xml", "--edge-files", f"{stem}.edg.xml",
               "--output-file", f"{stem}.net.xml", "--no-internal-links", "--precision", str(precision),
               "--no-turnarounds", "--offset.disable-normalization"]
    done = subprocess.run(command, cwd=folder, env=sumo_environment(), capture_output=True, text=True, check=False)
    if done.returncode != 0:  # pragma: no cover - netconvert accepts every network the exports write
        raise ParameterError(f"netconvert refused the {stem} network: {done.stderr.strip().splitlines()[-1:]}")


def _routes(scenario: SumoScenario, folder: Path) -> None:
    routes = ET.Element("routes")
    for vtype in scenario.types:
        ET.SubElement(routes, "vType", id=vtype.id, attrib=dict(vtype.attributes))
    ET.SubElement(routes, "route", id="road", edges=_EDGE)
    for vid, kind, position in zip(scenario.ids, scenario.type_of, scenario.positions):
        ET.SubElement(routes, "vehicle", id=vid, type=kind, route="road", depart="0", departLane="0",
                      departPos=xml_number(position), departSpeed=xml_number(scenario.setup.v_eq), insertionChecks="none")
    write_xml(routes, folder / "vehicles.rou.xml")


def _head_sign(scenario: SumoScenario, folder: Path) -> None:
    root = ET.Element("additional")
    sign = ET.SubElement(root, "variableSpeedSign", id="head_profile", lanes=LANE)
    head, dt = scenario.head, scenario.config.dt
    floor = 1e-3  # a speed sign of 0 m/s would stop the HDVs' desired speed too
    ET.SubElement(sign, "step", time="0", speed=xml_number(max(head[0], floor)))
    for k in range(len(head) - 1):
        if head[k + 1] != head[k]:
            ET.SubElement(sign, "step", time=xml_number(sumo_time(k + 1, dt)), speed=xml_number(max(head[k + 1], floor)))
    write_xml(root, folder / "head.add.xml")


def _config(scenario: SumoScenario, folder: Path) -> None:
    write_config(folder, {"net-file": "road.net.xml", "route-files": "vehicles.rou.xml",
                          "additional-files": "head.add.xml"}, scenario.config)


def write_config(folder: Path, inputs: dict[str, str], cfg: SimulationConfig, *, last_sample: int | None = None) -> None:
    """``scenario.sumocfg`` in ``folder``: the ``inputs`` files, the clock of ``cfg`` (module docs; the run ends after
    the step at ``sumo_time(last_sample)``, default ``K + 1``), no teleports, collisions only reported, outputs at 12
    decimals."""
    last = cfg.n_steps + 1 if last_sample is None else last_sample
    root = ET.Element("configuration")
    sections = {
        "input": inputs,
        "time": {"begin": "0", "end": xml_number(sumo_time(last, cfg.dt)), "step-length": xml_number(cfg.dt)},
        "processing": {"time-to-teleport": "-1", "collision.action": "warn", "collision.mingap-factor": "0",
                       "collision.check-junctions": "false", "default.speeddev": "0"},
        "output": {"precision": "12"},
        "report": {"no-step-log": "true", "no-warnings": "true", "duration-log.disable": "true"},
        "random_number": {"seed": "0"},
    }
    for section, options in sections.items():
        node = ET.SubElement(root, section)
        for name, value in options.items():
            ET.SubElement(node, name, value=value)
    write_xml(root, folder / CONFIG_NAME)


def _manifest(scenario: SumoScenario, folder: Path) -> None:
    d = scenario.decomposition
    payload = {
        "format": "symplatoon-sumo/1", "road": "straight", "lane": LANE, "topology": scenario.topology.to_dict(),
        "placement": d.describe(), "cav": [bool(c) for c in d.cav], "ids": scenario.ids,
        "types": scenario.type_of, "hdv": scenario.setup.hdv.name, "cav_model": scenario.setup.cav.name,
        "v_eq": scenario.setup.v_eq, "dt": scenario.config.dt, "duration": scenario.config.duration,
        "vehicle_length": scenario.config.vehicle_length, "head_start": scenario.head_start,
        "first_sample_time": sumo_time(0, scenario.config.dt), "status_codes": {"ok": Status.OK},
        "note": "CAVs follow the toolkit's controllers only when driven over TraCI "
                "(symplatoon.simulation.sumo.SumoSimulator); sumo -c alone drives them as IDM vehicles",
    }
    (folder / "symplatoon.json").write_text(json.dumps(payload, indent=1) + "\n", encoding="utf-8")


def export_scenario(scenario: SumoScenario, folder: str | os.PathLike[str]) -> Path:
    """Write ``scenario`` into ``folder`` (created if missing; its parent must exist); returns the ``.sumocfg``.

    Examples
    --------
    >>> import pathlib, tempfile
    >>> from symplatoon import Topology
    >>> from symplatoon.models import idm
    >>> from symplatoon.setup import TrafficSetup
    >>> from symplatoon.simulation import SimulationConfig
    >>> scenario = SumoScenario.build(Topology.mpf(4), [0, 1, 0, 0], TrafficSetup(hdv=idm()),
    ...                               SimulationConfig(duration=20.0))
    >>> cfg = export_scenario(scenario, pathlib.Path(tempfile.mkdtemp()) / "run")
    >>> cfg.name, sorted(p.name for p in cfg.parent.iterdir()) == sorted(FILES)
    ('scenario.sumocfg', True)
    """
    def write(staging: Path) -> None:
        _network(scenario, staging)
        _routes(scenario, staging)
        _head_sign(scenario, staging)
        _config(scenario, staging)
        _manifest(scenario, staging)

    return install_folder(folder, FILES, write)


def install_folder(folder: str | os.PathLike[str], files: tuple[str, ...], write: Callable[[Path], None]) -> Path:
    """Let ``write`` fill a temporary folder beside ``folder`` with ``files``, then move them into place (module
    docs); returns the ``.sumocfg``."""
    target = Path(folder)
    if target.exists() and not target.is_dir():
        raise ParameterError(f"folder must be a folder; got the file {target}")
    if not target.parent.is_dir():
        raise ParameterError(f"folder's parent must exist; got {target}")
    staging = Path(tempfile.mkdtemp(prefix=f".{target.name}.", dir=target.parent))
    try:
        write(staging)
        if target.exists():
            for name in files:
                os.replace(staging / name, target / name)
        else:
            os.replace(staging, target)
    finally:
        shutil.rmtree(staging, ignore_errors=True)
    return target / CONFIG_NAME
