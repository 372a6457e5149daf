"""Delayed sub-system models built from a traffic setup (exact ``e^{-jw tau}`` responses)."""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
from numpy.typing import NDArray

from ..errors import ParameterError
from ..linear.delayed import DelayedStateSpace
from ..linear.state_space import StateSpaceResponse
from ..models.base import Linearization
from ..setup import TrafficSetup
from ..traffic.plant import assemble
from ..traffic.responses import delayed_car_following, delayed_closed_loop
from ..traffic.topology import Platoon, SubsystemKey

__all__ = ['delayed_subsystem_model']


def delayed_subsystem_model(setup: TrafficSetup, key: SubsystemKey, *, members: Sequence[Linearization] | None = None,
                            gain: NDArray[np.float64] | None = None) -> StateSpaceResponse | DelayedStateSpace:
    """The closed loop of one sub-system kind with the setup's delays (module docs).

    Returns today's :class:`~symplatoon.linear.state_space.StateSpaceResponse` when none of the delays
    that act on this sub-system is positive. ``members`` gives the HDVs of ``"hdv"`` (one) or
    of a platoon (``size - 1``, front to back) their own linearizations, as in
    :func:`~symplatoon.traffic.plant.assemble` (heterogeneous drivers); ``gain`` replaces the
    platoon's design. With ``members``, an internally unstable platoon is returned, not refused.

    Examples
    --------
    >>> from symplatoon.setup import TrafficSetup
    >>> from symplatoon.traffic.delays import Delays
    >>> setup = TrafficSetup(delays=Delays(hdv=0.5))
    >>> type(delayed_subsystem_model(setup, "hdv")).__name__, type(delayed_subsystem_model(setup, "cav")).__name__
    ('DelayedStateSpace', 'StateSpaceResponse')
    >>> model = delayed_subsystem_model(setup, Platoon(0, 2, "add"))
    >>> [delay for delay, _, _ in model.terms], round(model.dc_gain, 12)
    ([0.0, 0.5], 1.0)

    The same platoon whose two HDVs are slower drivers (the gain stays the nominal design):

    >>> from symplatoon.models import ovm
    >>> slow = ovm(alpha=0.5).linearize(15.0)
    >>> mixed = delayed_subsystem_model(setup, Platoon(0, 2, "add"), members=[slow, slow])
    >>> round(float(mixed.terms[1][1][5, 4]), 6), mixed.is_internally_stable
    (0.785398, True)
    """
    from ..traffic.responses import car_following_state_space

    delays = setup.delays
    if key == "hdv":
        lin = setup.hdv_linearization if members is None else _single(members)
        if not delays.hdv:
            return car_following_state_space(lin)
        return delayed_car_following(lin, delays.hdv)
    if key == "cav":
        if members is not None or gain is not None:
            raise ParameterError("members, gain: the independent CAV has neither HDVs nor a platoon gain")
        if not delays.cav:
            return car_following_state_space(setup.cav_linearization)
        return delayed_car_following(setup.cav_linearization, delays.cav)
    if isinstance(key, Platoon):
        if members is None and gain is None and not delays.any:
            return setup.closed_loop(key)
        plant = setup.plant(key) if members is None else assemble(key, setup.hdv_linearization, members)
        if gain is None:  # the design on the nominal plant
            gain = setup.gain(plant if members is None else setup.plant(key))
        K = np.asarray(gain, dtype=float).reshape(1, -1)
        if not delays.any:
            return StateSpaceResponse(A=plant.closed_loop_matrix(K), H=plant.H, C=plant.C)
        return delayed_closed_loop(plant, K, delays)
    raise ParameterError(f"sub-system must be 'hdv', 'cav' or a Platoon; got {key!r}")


def _single(members: Sequence[Linearization]) -> Linearization:
    if len(members) != 1 or not isinstance(members[0], Linearization):
        raise ParameterError(f"members: the independent HDV takes 1 Linearization; got {len(members)} values")
    return members[0]
