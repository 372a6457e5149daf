"""The toolkit's models and settings as SUMO vehicle types, and the refusal of what SUMO cannot represent.

**HDVs (IDM).** SUMO's ``carFollowModel="IDM"`` (``MSCFModel_IDM``) with

==================  ============================  ====================================================
ours                SUMO vType attribute          why
==================  ============================  ====================================================
``v0``              ``maxSpeed``                  IDM's desired speed is ``min(maxSpeed, lane speed x
                                                  speedFactor)``; ``speedFactor`` is set so high that
                                                  the lane speed never binds (``SPEED_FACTOR``)
``T``               ``tau``                       the safe time headway
``s0``              ``minGap``                    SUMO's ``gap2pred`` is the bumper gap minus
                                                  ``minGap``, and its IDM adds ``minGap`` back: ``s*``
                                                  then starts at ``s0`` and the gap is bumper to bumper
``a``, ``b``        ``accel``, ``decel``          IDM's ``a`` and ``b`` (``2 sqrt(a b)`` in ``s*``)
``delta``           ``delta``
``dt``              ``stepping`` = ``dt``         one internal iteration per step: the Euler step
                                                  ``v + dt a(s, ds, v)``
clip ``[lo, hi]``   ``emergencyDecel`` = ``-lo``  SUMO bounds a step's deceleration by
                                                  ``emergencyDecel`` (``max(v + dt a, v + lo dt)``);
                                                  IDM never exceeds ``a``, so ``hi >= a`` never binds
                                                  (``hi < a`` is refused)
``vehicle_length``  ``length``
``v >= 0``          (built in)                    SUMO's speeds are ``>= 0`` under the Euler update
==================  ============================  ====================================================

with ``speedDev = 0`` (no random speed factor), ``collisionMinGapFactor = 0`` (a collision is a
bumper gap ``< 0``, as ours ``<= 0``), and the semi-implicit Euler position update that is
SUMO's default (``x += dt v_{k+1}``; not ``--step-method.ballistic``), the one our ``"euler"``
integrator uses. SUMO's IDM then computes, step for step, what ours does, except:

- SUMO writes ``s* = s0 + max(0, v T + v (v - v_lead) / (2 sqrt(a b)))``: when the leader is
  faster by more than ``2 sqrt(a b) T`` (3.67 m/s with the defaults) its ``s*`` stops at ``s0``
  while ours drops below it, and the two accelerations differ;
- once a vehicle ahead stands still (0 m/s), SUMO's vehicles two and more behind it brake at
  ``emergencyDecel`` instead of by their IDM (observed with SUMO 1.28: a head braking to 0 m/s;
  braking to 1 m/s the engines agree up to the collision);
- a gap below ``NUMERICAL_EPS`` is floored there (only after a collision, where ours stops);
- everything else agrees to rounding (1e-13 m/s over a run in the tests).

**CAVs.** Driven by TraCI: every step the toolkit's own laws (the platoon feedback of the topology,
under its ``"replace"`` or ``"add"`` law, and the independent CAVs' CACC law) are evaluated on the
states read out of SUMO and commanded as ``setSpeed(max(0, v + dt a))`` with ``speedMode 0`` (no
safety check of SUMO's), which is exactly our Euler step. Their vType (``carFollowModel="IDM"``
with the CACC's time headway and standstill gap) only matters for a run without TraCI
(``sumo -c`` alone): there every CAV drives as an IDM vehicle, not as our controller.

**The head.** Commanded by ``setSpeed`` with ``speedMode 0`` to the profile's next sample; for a run
without TraCI a variable speed sign on the lane carries the same samples (see
:mod:`~symplatoon.simulation.sumo.export`).

**Refused** (a ``ParameterError`` naming the reason): an HDV model other than the IDM (SUMO has
no OVM, no range policy and no user formula), delays (SUMO's ``actionStepLength`` is a sampling
period, not a reaction delay), the RK4 integrator, an upper acceleration bound below IDM's ``a``.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field

import sympy as sp

from ...errors import ParameterError
from ...models.base import CarFollowingModel
from ...models.idm import idm
from ...setup import TrafficSetup
from ...traffic.delays import Delays
from ..config import SimulationConfig

__all__ = ["VehicleType", "check_representable"]

#: ``speedFactor`` of the HDVs: their desired speed ``min(maxSpeed, lane speed x speedFactor)`` is ``maxSpeed`` while
#: the lane speed (set by the head's variable speed sign) stays above ``maxSpeed / SPEED_FACTOR``.
SPEED_FACTOR = 1000.0
#: Deceleration bounds of the head and the CAVs (their speeds are commanded; these never bind).
_FREE = 1.0e4


def _number(value: float) -> str:
    """A float as SUMO reads it back exactly (``repr`` round-trips)."""
    return repr(float(value))


@dataclass(frozen=True)
class VehicleType:
    """One SUMO ``<vType>``: its id and attributes (strings, as written).

    Examples
    --------
    >>> VehicleType("hdv", {"carFollowModel": "IDM", "tau": "1.5"}).attributes["tau"]
    '1.5'
    """

    id: str
    attributes: Mapping[str, str] = field(default_factory=dict)


def is_idm(model: CarFollowingModel) -> bool:
    """Whether ``model``'s law is the IDM's (:func:`symplatoon.models.idm`) at its parameter values.

    Examples
    --------
    >>> from symplatoon.models import idm, ovm
    >>> is_idm(idm(T=1.2)), is_idm(ovm())
    (True, False)
    """
    names = ("v0", "T", "s0", "a", "b", "delta")
    if model.name != "IDM" or set(model.values) != set(names):
        return False
    reference = idm(**{name: model.values[name] for name in names})
    return bool(sp.simplify(model.numeric_acceleration - reference.numeric_acceleration) == 0)


def check_representable(setup: TrafficSetup, config: SimulationConfig) -> None:
    """Refuse (``ParameterError``) a setup or configuration SUMO cannot run exactly (module docs).

    Examples
    --------
    >>> check_representable(TrafficSetup(), SimulationConfig())
    Traceback (most recent call last):
    ...
    symplatoon.errors.ParameterError: hdv: SUMO has no car-following model equal to OVM (its IDM is the only one mapped exactly); use the IDM (--hdv idm) or the symplatoon engine
    >>> from symplatoon.models import idm
    >>> check_representable(TrafficSetup(hdv=idm()), SimulationConfig())
    """
    check_model(setup.hdv, setup.delays, config)


def check_model(hdv: CarFollowingModel, delays: Delays, config: SimulationConfig) -> None:
    """The checks of :func:`check_representable` on a driver model, delays and a configuration (both roads).

    Examples
    --------
    >>> from symplatoon.models import idm
    >>> check_model(idm(), Delays(hdv=0.2), SimulationConfig())  # doctest: +ELLIPSIS
    Traceback (most recent call last):
    ...
    symplatoon.errors.ParameterError: delays: SUMO has no reaction or actuation delay of a car-following law ...
    """
    if not is_idm(hdv):
        raise ParameterError(f"hdv: SUMO has no car-following model equal to {hdv.name} (its IDM is the only one "
                             "mapped exactly); use the IDM (--hdv idm) or the symplatoon engine")
    if delays.any:
        raise ParameterError(f"delays: SUMO has no reaction or actuation delay of a car-following law (its "
                             f"actionStepLength is a sampling period); got {delays.to_dict()}")
    if config.integrator != "euler":
        raise ParameterError(f"integrator: SUMO steps by semi-implicit Euler only; got {config.integrator!r}")
    low, high = config.acceleration_bounds
    a = hdv.values["a"]
    if high < a:
        raise ParameterError(f"acceleration_bounds[1] must be >= the IDM's a = {a:g} m/s^2 (SUMO does not clip an "
                             f"IDM acceleration from above); got {high:g}")
    milliseconds = config.dt * 1000.0
    if abs(milliseconds - round(milliseconds)) > 1e-9 * milliseconds:
        raise ParameterError(f"dt must be a whole number of milliseconds for SUMO's clock; got {config.dt!r} s")


def hdv_type(type_id: str, model: CarFollowingModel, config: SimulationConfig,
             values: Mapping[str, float] | None = None) -> VehicleType:
    """The vType of an IDM driver: ``model``'s parameters, overridden by ``values`` (one driver's own).

    Examples
    --------
    >>> from symplatoon.models import idm
    >>> t = hdv_type("hdv", idm(), SimulationConfig())
    >>> t.attributes["carFollowModel"], t.attributes["tau"], t.attributes["minGap"], t.attributes["stepping"]
    ('IDM', '1.5', '2.0', '0.1')
    """
    p = {**model.values, **(values or {})}
    if p["a"] > config.acceleration_bounds[1]:
        raise ParameterError(f"a must be <= acceleration_bounds[1] = {config.acceleration_bounds[1]:g} m/s^2 for SUMO "
                             f"(type {type_id}); got {p['a']:g}")
    return VehicleType(type_id, {
        "carFollowModel": "IDM", "length": _number(config.vehicle_length), "minGap": _number(p["s0"]),
        "maxSpeed": _number(p["v0"]), "accel": _number(p["a"]), "decel": _number(p["b"]),
        "emergencyDecel": _number(-config.acceleration_bounds[0]), "apparentDecel": _number(p["b"]),
        "tau": _number(p["T"]), "delta": _number(p["delta"]), "stepping": _number(config.dt),
        "speedFactor": _number(SPEED_FACTOR), "speedDev": "0", "collisionMinGapFactor": "0",
        "sigma": "0", "color": "0.6,0.6,0.6"})


def cav_type(type_id: str, setup: TrafficSetup, config: SimulationConfig) -> VehicleType:
    """The vType of a CAV: TraCI commands its speed; without TraCI it drives as an IDM with the CACC's headway.

    Examples
    --------
    >>> t = cav_type("cav", TrafficSetup(), SimulationConfig())
    >>> t.attributes["tau"], t.attributes["minGap"], t.attributes["color"]
    ('1.0', '2.0', '0.1,0.4,0.9')
    """
    cav = setup.cav.values
    hdv = setup.hdv.values if is_idm(setup.hdv) else idm().values
    t_h, s0 = cav.get("t_h", hdv["T"]), cav.get("s0", hdv["s0"])
    attributes = dict(hdv_type(type_id, idm(**{**hdv, "T": t_h, "s0": s0}), config).attributes)
    attributes.update(decel=_number(max(hdv["b"], 1e-3)), emergencyDecel=_number(_FREE), color="0.1,0.4,0.9")
    return VehicleType(type_id, attributes)


def head_type(type_id: str, config: SimulationConfig, top_speed: float) -> VehicleType:
    """The vType of the head: it takes the lane's speed (its variable speed sign) at once, or TraCI's ``setSpeed``.

    ``Krauss`` with ``sigma = 0`` and acceleration bounds far beyond any profile's reaches the lane's
    speed in one step.

    Examples
    --------
    >>> head_type("head", SimulationConfig(), 15.0).attributes["carFollowModel"]
    'Krauss'
    """
    return VehicleType(type_id, {
        "carFollowModel": "Krauss", "length": _number(config.vehicle_length), "minGap": "0",
        "maxSpeed": _number(max(top_speed, 1.0) * 2.0), "accel": _number(_FREE), "decel": _number(_FREE),
        "emergencyDecel": _number(_FREE), "apparentDecel": _number(_FREE), "sigma": "0", "tau": _number(config.dt),
        "speedFactor": "1", "speedDev": "0", "collisionMinGapFactor": "0", "color": "0.9,0.2,0.1"})
