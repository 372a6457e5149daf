"""The CAV controllers of the ring simulator: a state-feedback gain, FollowerStopper and PI with saturation.

Every controller is a frozen dataclass with an activation time ``t_on``: before it the CAV drives
as its human driver would (its car-following law, the experiment's "human first" phase), from the
first sample ``t_k >= t_on`` on it follows the controller. One controller drives every CAV of the
ring.

- :class:`RingGainController`: ``u = -K x~`` on the deviation from the ring's equilibrium,
  ``x~ = [s_0 - s*_0, v_0 - v*, s_1 - s*_1, ...]`` (the state order of
  :class:`~symplatoon.ring.plant.RingPlant`); the CAV's acceleration is ``u`` under the road's
  ``"replace"`` law and its driver's law ``+ u`` under ``"add"``. :func:`ring_h2_controller`
  designs ``K`` by :func:`symplatoon.ring.h2.ring_h2`.
- :class:`FollowerStopper` and :class:`PISaturation`: the two wave-dampening controllers of
  Stern et al. (2018), "Dissipation of stop-and-go waves via control of autonomous vehicles:
  field experiments", Transp. Res. C 89, 205-221, with their published parameters. Both command
  a velocity ``v_cmd``; they replace the driver's law (the road must use ``cav_law="replace"``).

**From command velocity to acceleration** (a stated choice): ``a = (v_cmd - v) / tracking_time``,
then clipped to the simulator's acceleration bounds like every other vehicle; the default
``tracking_time = dt`` reaches the command in one step whenever the bounds allow, as Flow does
(``(v_cmd - this_vel) / sim_step``, flow-project/flow, flow/controllers/velocity_controllers.py).
The two laws are sampled-data laws: they are evaluated once per step, at the sample, and held over
the step (RK4's stages see the same acceleration).

**FollowerStopper** (the paper's piecewise law): with ``dv- = min(v_lead - v, 0)`` and
``dx_k = dx_k^0 + dv-^2 / (2 d_k)``, ``k = 1, 2, 3``, and ``r = min(max(v_lead, 0), U)``::

    v_cmd = 0                                          gap <= dx_1
            r (gap - dx_1) / (dx_2 - dx_1)             dx_1 < gap <= dx_2
            r + (U - r) (gap - dx_2) / (dx_3 - dx_2)   dx_2 < gap <= dx_3
            U                                          gap > dx_3

continuous in the gap. Flow's implementation writes ``(U - this_vel)`` in the third region (the
CAV's own velocity instead of ``r``), which jumps at ``dx_2`` and ``dx_3``; this module follows the
paper. ``U`` is the desired velocity (default: the ring's equilibrium velocity).

**PI with saturation** (the paper's law, as Flow writes it): ``U`` is the mean of the CAV's own
velocity over the last ``history`` seconds (38 s; the samples so far at the start; the CAV
measures it from t = 0, human-driven or not), ``v_target = U + v_catch min(max((gap - g_l) /
(g_u - g_l), 0), 1)``, ``alpha = min(max((gap - dx_s) / gamma, 0), 1)`` with the safe gap
``dx_s = max(2 (v_lead - v), 4 m)``, ``beta = 1 - alpha / 2``, and
``v_cmd <- beta (alpha v_target + (1 - alpha) v_lead) + (1 - beta) v_cmd``. At activation
``v_cmd`` starts from the CAV's velocity (Flow starts it from 0, which halves a moving CAV's
command on its first step). Below the safe gap (``alpha = 0``) the law copies the leader's
velocity: a CAV switched on inside a saturated jam whose gaps stay under 4 m keeps its gap and
cannot dissipate the jam (``tests/simulation/test_ring_controllers.py`` shows it on Flow's ring).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import TYPE_CHECKING, ClassVar, Union

import numpy as np
from numpy.typing import ArrayLike, NDArray

from .._validation import real
from ..errors import ParameterError

if TYPE_CHECKING:  # pragma: no cover
    from ..ring.h2 import RingWeights
    from ..ring.plant import RingRoad

__all__ = ["CAV_CONTROLLERS", "FollowerStopper", "PISaturation", "RingController", "RingGainController", "ring_h2_controller"]

#: The controllers by their command-line names.
CAV_CONTROLLERS = ("gain", "follower-stopper", "pi-saturation")

#: Codes of the encoded controllers (the numba loop branches on them).
NONE, GAIN, FOLLOWER_STOPPER, PI_SATURATION = 0, 1, 2, 3


def _activation(t_on: float) -> float:
    return real("t_on", t_on, low=0.0)


def _tracking(value: float | None) -> float | None:
    return None if value is None else real("tracking_time", value, low=0.0, low_open=True)


def activation_step(t_on: float, dt: float) -> int:
    """The first step ``k`` with ``k dt >= t_on`` (to 1e-9 of a step), the one both backends switch at.

    Examples
    --------
    >>> activation_step(0.0, 0.1), activation_step(30.0, 0.1), activation_step(0.25, 0.1)
    (0, 300, 3)
    """
    return max(0, math.ceil(t_on / dt - 1e-9))


@dataclass(frozen=True, eq=False)
class EncodedController:
    """A controller bound to a road and a step: what both backends read (private to a run).

    ``params`` are the law's numbers in the order the kernels read them (see each controller's
    ``encode``); ``K`` is ``(n_cav, 2N)`` (empty but for the gain), ``x_eq`` the equilibrium
    ``[s*_0, v*, s*_1, ...]``, ``history`` the PI's window in samples.
    """

    code: int
    params: NDArray[np.float64]
    K: NDArray[np.float64]
    x_eq: NDArray[np.float64]
    on_step: int
    additive: bool
    history: int
    sampled: bool  #: evaluated once per step and held (the velocity-command laws)

    @staticmethod
    def none(n_vehicles: int) -> EncodedController:
        """No controller: every CAV drives as its driver."""
        return EncodedController(NONE, np.zeros(1), np.zeros((0, 2 * n_vehicles)), np.zeros(2 * n_vehicles),
                                 0, False, 1, False)


def _equilibrium_state(road: RingRoad) -> NDArray[np.float64]:
    eq = road.equilibrium
    x_eq = np.empty(2 * road.n_vehicles)
    x_eq[0::2] = eq.spacings
    x_eq[1::2] = eq.v_eq
    return x_eq


def _needs_cavs(road: RingRoad, name: str) -> None:
    if not road.cav_positions:
        raise ParameterError(f"a {name} controller needs CAVs on the ring; got cav_positions = ()")


def _velocity_command_road(road: RingRoad, name: str) -> None:
    _needs_cavs(road, name)
    if road.cav_law != "replace":
        raise ParameterError(f"{name} commands the CAV's velocity: it replaces the driver's law, so the road must "
                             f"use cav_law='replace'; got cav_law={road.cav_law!r} (the 'add' law applies to the "
                             "gain controller)")


@dataclass(frozen=True, eq=False)
class RingGainController:
    """State feedback ``u = -K x~`` on the deviation from the ring's equilibrium (module docs).

    Parameters
    ----------
    K : array_like, shape (n_cav, 2N)
        One row per CAV in :attr:`RingRoad.cav_positions <symplatoon.ring.plant.RingRoad.cav_positions>` order,
        on the state ``[s~_0, v~_0, s~_1, v~_1, ...]``.
    t_on : float
        Activation time, s (default 0: from the start).

    Examples
    --------
    >>> import numpy as np
    >>> from symplatoon.ring.plant import RingRoad
    >>> road = RingRoad(4, (1,), s_eq=17.0)
    >>> K = np.zeros((1, 8)); K[0, 3] = 0.5                  # u = -0.5 (v_1 - v*)
    >>> controller = RingGainController(K, t_on=10.0)
    >>> encoded = controller.encode(road, dt=0.1)
    >>> encoded.on_step, encoded.K.shape, encoded.additive
    (100, (1, 8), False)
    >>> controller.encode(RingRoad(5, (1,), s_eq=17.0), dt=0.1)
    Traceback (most recent call last):
    ...
    symplatoon.errors.ParameterError: gain K must have shape (1, 10) (one row per CAV, 2N columns); got (1, 8)
    """

    K: NDArray[np.float64]
    t_on: float = 0.0
    name: ClassVar[str] = "gain"

    def __post_init__(self) -> None:
        try:
            gain = np.array(self.K, dtype=float, ndmin=2)
        except (TypeError, ValueError):
            raise ParameterError(f"gain K must be a numeric array; got {self.K!r}") from None
        if gain.ndim != 2 or not np.all(np.isfinite(gain)):
            raise ParameterError(f"gain K must be a finite 2-D array (n_cav, 2N); got shape {gain.shape}")
        gain.setflags(write=False)
        object.__setattr__(self, "K", gain)
        object.__setattr__(self, "t_on", _activation(self.t_on))

    def encode(self, road: RingRoad, dt: float) -> EncodedController:
        """The controller bound to ``road`` (its CAVs, equilibrium and law) and the step ``dt``."""
        _needs_cavs(road, self.name)
        shape = (len(road.cav_positions), 2 * road.n_vehicles)
        if self.K.shape != shape:
            raise ParameterError(f"gain K must have shape {shape} (one row per CAV, 2N columns); got {self.K.shape}")
        return EncodedController(GAIN, np.zeros(1), np.ascontiguousarray(self.K), _equilibrium_state(road),
                                 activation_step(self.t_on, dt), road.cav_law == "add", 1, False)


def ring_h2_controller(road: RingRoad, weights: RingWeights | None = None, *, t_on: float = 0.0) -> RingGainController:
    """The H2-optimal ring gain of :func:`symplatoon.ring.h2.ring_h2` (reduced Riccati route) as a controller.

    Examples
    --------
    >>> from symplatoon.models import ovm
    >>> from symplatoon.ring.plant import RingRoad
    >>> controller = ring_h2_controller(RingRoad(8, (3, 7), hdv=ovm(s_min=5, s_max=35), s_eq=20.0), t_on=5.0)
    >>> controller.K.shape, controller.t_on
    ((2, 16), 5.0)
    """
    from ..ring.h2 import RingWeights, ring_h2

    design = ring_h2(road.plant, RingWeights() if weights is None else weights, method="riccati")
    return RingGainController(design.K, t_on=t_on)


@dataclass(frozen=True)
class FollowerStopper:
    """Stern et al. (2018)'s FollowerStopper: a velocity command from the gap and the leader's velocity.

    Parameters
    ----------
    desired_velocity : float, optional
        ``U``, m/s (default: the ring's equilibrium velocity).
    dx0 : (float, float, float)
        ``dx_1^0, dx_2^0, dx_3^0``, m (the paper's 4.5, 5.25, 6.0), increasing.
    decelerations : (float, float, float)
        ``d_1, d_2, d_3``, m/s^2 (the paper's 1.5, 1.0, 0.5), positive and non-increasing, so
        that ``dx_1 < dx_2 < dx_3`` at every closing speed.
    t_on : float
        Activation time, s.
    tracking_time : float, optional
        s: ``a = (v_cmd - v) / tracking_time`` (default: the step ``dt``).

    Examples
    --------
    The command at the gaps of the four regions, behind a leader at 5 m/s with ``U = 6`` m/s:

    >>> fs = FollowerStopper(desired_velocity=6.0)
    >>> [round(float(fs.command(gap, 5.0, 5.0)), 6) for gap in (4.0, 5.0, 5.5, 7.0)]
    [0.0, 3.333333, 5.333333, 6.0]
    >>> FollowerStopper(dx0=(4.5, 4.0, 6.0))
    Traceback (most recent call last):
    ...
    symplatoon.errors.ParameterError: dx0 must be increasing (dx_1^0 < dx_2^0 < dx_3^0); got (4.5, 4.0, 6.0)
    """

    desired_velocity: float | None = None
    dx0: tuple[float, float, float] = (4.5, 5.25, 6.0)
    decelerations: tuple[float, float, float] = (1.5, 1.0, 0.5)
    t_on: float = 0.0
    tracking_time: float | None = None
    name: ClassVar[str] = "follower-stopper"

    def __post_init__(self) -> None:
        if self.desired_velocity is not None:
            object.__setattr__(self, "desired_velocity",
                               real("desired_velocity", self.desired_velocity, low=0.0, low_open=True))
        for name, low in (("dx0", 0.0), ("decelerations", 0.0)):
            values = tuple(getattr(self, name))
            if len(values) != 3:
                raise ParameterError(f"{name} must hold three numbers; got {values!r}")
            object.__setattr__(self, name, tuple(real(f"{name}[{i}]", x, low=low, low_open=True)
                                                 for i, x in enumerate(values)))
        if not self.dx0[0] < self.dx0[1] < self.dx0[2]:
            raise ParameterError(f"dx0 must be increasing (dx_1^0 < dx_2^0 < dx_3^0); got {self.dx0}")
        if not self.decelerations[0] >= self.decelerations[1] >= self.decelerations[2]:
            raise ParameterError(f"decelerations must be non-increasing (d_1 >= d_2 >= d_3); got {self.decelerations}")
        object.__setattr__(self, "t_on", _activation(self.t_on))
        object.__setattr__(self, "tracking_time", _tracking(self.tracking_time))

    def command(self, gap: ArrayLike, velocity: ArrayLike, leader_velocity: ArrayLike,
                desired_velocity: float | None = None) -> NDArray[np.float64]:
        """The paper's command velocity ``v_cmd`` (module docs), elementwise; ``desired_velocity``
        overrides :attr:`desired_velocity` (one of them must be given: the ring's v* is not known here)."""
        U = self.desired_velocity if desired_velocity is None else real("desired_velocity", desired_velocity,
                                                                         low=0.0, low_open=True)
        if U is None:
            raise ParameterError("desired_velocity must be given (the controller has none: it takes the ring's v* "
                                 "in a simulation)")
        params = self._params(U, 1.0)
        return follower_stopper_command(np.asarray(gap, dtype=float), np.asarray(velocity, dtype=float),
                                        np.asarray(leader_velocity, dtype=float), params)

    def _params(self, U: float, tau: float) -> NDArray[np.float64]:
        c = [1.0 / (2.0 * d) for d in self.decelerations]
        return np.array([U, *self.dx0, *c, tau])

    def encode(self, road: RingRoad, dt: float) -> EncodedController:
        """The controller bound to ``road`` (``U`` resolved to its v* when not given) and the step ``dt``.

        ``params = [U, dx_1^0, dx_2^0, dx_3^0, 1/(2 d_1), 1/(2 d_2), 1/(2 d_3), tracking_time]``.
        """
        _velocity_command_road(road, self.name)
        U = road.equilibrium.v_eq if self.desired_velocity is None else self.desired_velocity
        tau = dt if self.tracking_time is None else self.tracking_time
        n = road.n_vehicles
        return EncodedController(FOLLOWER_STOPPER, self._params(U, tau), np.zeros((0, 2 * n)), _equilibrium_state(road),
                                 activation_step(self.t_on, dt), False, 1, True)


def follower_stopper_command(gap: NDArray[np.float64], v: NDArray[np.float64], v_lead: NDArray[np.float64],
                             params: NDArray[np.float64]) -> NDArray[np.float64]:
    """The FollowerStopper command of the numpy kernel (``params`` as :meth:`FollowerStopper.encode` lays them out).

    Examples
    --------
    >>> import numpy as np
    >>> params = FollowerStopper()._params(6.0, 0.1)
    >>> follower_stopper_command(np.array([5.0]), np.array([5.0]), np.array([5.0]), params).round(6).tolist()
    [3.333333]
    """
    U = params[0]
    dv_minus = np.minimum(v_lead - v, 0.0)
    square = dv_minus * dv_minus
    dx1, dx2, dx3 = params[1] + params[4] * square, params[2] + params[5] * square, params[3] + params[6] * square
    r = np.minimum(np.maximum(v_lead, 0.0), U)
    with np.errstate(invalid="ignore", divide="ignore"):
        second = r * (gap - dx1) / (dx2 - dx1)
        third = r + (U - r) * (gap - dx2) / (dx3 - dx2)
    return np.where(gap <= dx1, 0.0, np.where(gap <= dx2, second, np.where(gap <= dx3, third, U)))


@dataclass(frozen=True)
class PISaturation:
    """Stern et al. (2018)'s PI controller with saturation (module docs), their published parameters.

    Parameters
    ----------
    history : float
        s, the window of the CAV's velocity average ``U`` (38 s).
    g_l, g_u : float
        m, the gaps between which ``v_catch`` is phased in (7 and 30 m).
    v_catch : float
        m/s (1).
    gamma : float
        m, the width of the blend ``alpha`` (2 m).
    safety_gap, safety_gain : float
        The safe gap ``dx_s = max(safety_gain (v_lead - v), safety_gap)`` (4 m and 2 s).
    t_on : float
        Activation time, s.
    tracking_time : float, optional
        s: ``a = (v_cmd - v) / tracking_time`` (default: the step ``dt``).

    Examples
    --------
    >>> from symplatoon.ring.plant import RingRoad
    >>> encoded = PISaturation(t_on=60.0).encode(RingRoad(5, (0,), s_eq=17.0), dt=0.1)
    >>> encoded.history, encoded.on_step, encoded.params.tolist()
    (380, 600, [7.0, 30.0, 1.0, 2.0, 4.0, 2.0, 0.1])
    >>> PISaturation(g_l=30.0, g_u=7.0)
    Traceback (most recent call last):
    ...
    symplatoon.errors.ParameterError: g_u must be > g_l = 30 m; got 7 m
    """

    history: float = 38.0
    g_l: float = 7.0
    g_u: float = 30.0
    v_catch: float = 1.0
    gamma: float = 2.0
    safety_gap: float = 4.0
    safety_gain: float = 2.0
    t_on: float = 0.0
    tracking_time: float | None = None
    name: ClassVar[str] = "pi-saturation"

    def __post_init__(self) -> None:
        object.__setattr__(self, "history", real("history", self.history, low=0.0, low_open=True))
        object.__setattr__(self, "g_l", real("g_l", self.g_l, low=0.0))
        g_u = real("g_u", self.g_u)
        if not g_u > self.g_l:
            raise ParameterError(f"g_u must be > g_l = {self.g_l:g} m; got {g_u:g} m")
        object.__setattr__(self, "g_u", g_u)
        object.__setattr__(self, "v_catch", real("v_catch", self.v_catch, low=0.0))
        object.__setattr__(self, "gamma", real("gamma", self.gamma, low=0.0, low_open=True))
        object.__setattr__(self, "safety_gap", real("safety_gap", self.safety_gap, low=0.0))
        object.__setattr__(self, "safety_gain", real("safety_gain", self.safety_gain, low=0.0))
        object.__setattr__(self, "t_on", _activation(self.t_on))
        object.__setattr__(self, "tracking_time", _tracking(self.tracking_time))

    def encode(self, road: RingRoad, dt: float) -> EncodedController:
        """The controller bound to ``road`` and the step ``dt``.

        ``params = [g_l, g_u, v_catch, gamma, safety_gap, safety_gain, tracking_time]``; the
        window holds ``max(1, round(history / dt))`` samples.
        """
        _velocity_command_road(road, self.name)
        tau = dt if self.tracking_time is None else self.tracking_time
        params = np.array([self.g_l, self.g_u, self.v_catch, self.gamma, self.safety_gap, self.safety_gain, tau])
        n = road.n_vehicles
        return EncodedController(PI_SATURATION, params, np.zeros((0, 2 * n)), _equilibrium_state(road),
                                 activation_step(self.t_on, dt), False, max(1, int(round(self.history / dt))), True)


class PIState:
    """The PI's memory for ``(B, n_cav)`` CAVs in the numpy kernel: the velocity window and ``v_cmd``.

    The window's sum is kept running (``(sum - oldest) + newest`` once full), as the numba loop
    keeps it, so both backends round alike.

    Examples
    --------
    >>> import numpy as np
    >>> state = PIState(1, 1, window=2)
    >>> [float(state.push(np.array([[v]]))[0, 0]) for v in (1.0, 3.0, 5.0)]   # the mean of the last two
    [1.0, 2.0, 4.0]
    """

    def __init__(self, rows: int, n_cav: int, window: int) -> None:
        self.window = window
        self.buffer = np.zeros((rows, n_cav, window))
        self.total = np.zeros((rows, n_cav))
        self.count = 0
        self.command = np.zeros((rows, n_cav))

    def push(self, v: NDArray[np.float64]) -> NDArray[np.float64]:
        """Store the CAVs' velocities of this sample; returns the window's mean ``U``."""
        slot = self.count % self.window
        if self.count >= self.window:
            self.total = (self.total - self.buffer[:, :, slot]) + v
        else:
            self.total = self.total + v
        self.buffer[:, :, slot] = v
        self.count += 1
        return self.total / min(self.count, self.window)

    def subset(self, keep: NDArray[np.bool_]) -> None:
        """Keep the rows ``keep`` (after some runs stopped)."""
        self.buffer, self.total, self.command = self.buffer[keep], self.total[keep], self.command[keep]


def pi_saturation_command(state: PIState, gap: NDArray[np.float64], v: NDArray[np.float64],
                          v_lead: NDArray[np.float64], params: NDArray[np.float64], mean: NDArray[np.float64],
                          first: bool) -> NDArray[np.float64]:
    """One PI update of the numpy kernel (``mean`` the window's ``U``; ``first``: the activation step).

    Examples
    --------
    A CAV 20 m behind a leader at its own 5 m/s, averaging 5 m/s: ``alpha = 1``, so the command moves
    halfway from its 5 m/s towards ``v_target = 5 + (20 - 7) / 23``:

    >>> import numpy as np
    >>> params = np.array([7.0, 30.0, 1.0, 2.0, 4.0, 2.0, 0.1])
    >>> state = PIState(1, 1, 380)
    >>> one = np.ones((1, 1))
    >>> float(pi_saturation_command(state, 20 * one, 5 * one, 5 * one, params, 5 * one, True)[0, 0]) == 5 + 0.5 * 13 / 23
    True
    """
    g_l, g_u, v_catch, gamma, safety_gap, safety_gain = params[:6]
    if first:
        state.command = v.copy()
    target = mean + v_catch * np.minimum(np.maximum((gap - g_l) / (g_u - g_l), 0.0), 1.0)
    safe = np.maximum(safety_gain * (v_lead - v), safety_gap)
    alpha = np.minimum(np.maximum((gap - safe) / gamma, 0.0), 1.0)
    beta = 1.0 - 0.5 * alpha
    state.command = beta * (alpha * target + (1.0 - alpha) * v_lead) + (1.0 - beta) * state.command
    return state.command


#: Any of the ring's CAV controllers.
RingController = Union[RingGainController, FollowerStopper, PISaturation]
