"""Head-vehicle velocity profiles (the scenarios of the simulator).

A profile is any object with a float attribute ``v_eq`` (the velocity the string starts at)
and a method ``velocity(t)`` mapping an array of times (s) to the head's velocity (m/s).
The engine samples it once on its time grid (and on the half steps for RK4) and checks that
it is finite and non-negative there.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import Protocol, runtime_checkable

import numpy as np
from numpy.typing import ArrayLike, NDArray

from .._validation import real
from ..errors import ParameterError

__all__ = ["HeadProfile", "PaperPerturbation", "Sinusoid", "EmergencyBraking", "CustomProfile"]


@runtime_checkable
class HeadProfile(Protocol):
    """What the engine needs from a scenario.

    Examples
    --------
    Any object with ``v_eq`` and a vectorized ``velocity(t)`` will do, here a 1 m/s step down
    at t = 5 s:

    >>> import numpy as np
    >>> from symplatoon import Topology
    >>> from symplatoon.simulation import SimulationConfig, simulate
    >>> class Step:
    ...     v_eq = 15.0
    ...     def velocity(self, t):
    ...         return np.where(t < 5.0, 15.0, 14.0)
    >>> isinstance(Step(), HeadProfile), isinstance(PaperPerturbation(), HeadProfile)
    (True, True)
    >>> result = simulate(Topology.msl(4), 0.25, seed=0, n_vehicles=8, profile=Step(),
    ...                   config=SimulationConfig(duration=40.0))
    >>> result.summary()["status"], round(float(result.peak_deviation[0, 0]), 3)
    ('ok', 1.0)
    """

    v_eq: float

    def velocity(self, t: NDArray[np.float64]) -> NDArray[np.float64]: ...


def _times(t: ArrayLike) -> NDArray[np.float64]:
    return np.asarray(t, dtype=float)


@dataclass(frozen=True)
class PaperPerturbation:
    """Paper eq. 30: at ``start`` decelerate at ``rate`` for ``duration`` s, then accelerate back as long.

    Examples
    --------
    >>> PaperPerturbation().velocity([0.0, 11.0, 13.0, 14.5, 20.0]).tolist()
    [15.0, 14.0, 12.0, 13.5, 15.0]
    """

    v_eq: float = 15.0
    start: float = 10.0
    duration: float = 3.0
    rate: float = 1.0

    def __post_init__(self) -> None:
        object.__setattr__(self, "v_eq", real("v_eq", self.v_eq, low=0.0, low_open=True))
        object.__setattr__(self, "start", real("start", self.start, low=0.0))
        object.__setattr__(self, "duration", real("duration", self.duration, low=0.0, low_open=True))
        object.__setattr__(self, "rate", real("rate", self.rate))

    def velocity(self, t: ArrayLike) -> NDArray[np.float64]:
        """Triangular dip of depth ``rate * duration``."""
        tau = _times(t) - self.start
        dip = np.clip(tau, 0.0, self.duration) - np.clip(tau - self.duration, 0.0, self.duration)
        return self.v_eq - self.rate * dip


@dataclass(frozen=True)
class Sinusoid:
    """``v* + amplitude sin(omega (t - start))`` for ``t >= start``, ``v*`` before.

    Examples
    --------
    >>> np.round(Sinusoid(15.0, 0.5, np.pi / 2).velocity([0.0, 1.0, 2.0]), 12).tolist()
    [15.0, 15.5, 15.0]
    """

    v_eq: float = 15.0
    amplitude: float = 0.01
    omega: float = 0.3
    start: float = 0.0

    def __post_init__(self) -> None:
        object.__setattr__(self, "v_eq", real("v_eq", self.v_eq, low=0.0, low_open=True))
        object.__setattr__(self, "amplitude", real("amplitude", self.amplitude))
        object.__setattr__(self, "omega", real("omega", self.omega, low=0.0, low_open=True))
        object.__setattr__(self, "start", real("start", self.start, low=0.0))

    def velocity(self, t: ArrayLike) -> NDArray[np.float64]:
        """The sampled sinusoid."""
        tau = _times(t) - self.start
        return self.v_eq + np.where(tau >= 0.0, self.amplitude * np.sin(self.omega * tau), 0.0)


@dataclass(frozen=True)
class EmergencyBraking:
    """Brake at ``deceleration`` from ``start`` down to ``final_velocity``, hold ``hold`` s, then recover.

    Recovery is at ``recovery`` m/s^2 back to ``v*`` (``recovery = 0``: stay at the final velocity).

    Examples
    --------
    >>> EmergencyBraking(15.0, deceleration=5.0, start=1.0, hold=2.0, recovery=1.0).velocity(
    ...     [0.0, 2.0, 4.0, 6.0, 7.0, 30.0]).tolist()
    [15.0, 10.0, 0.0, 0.0, 1.0, 15.0]
    """

    v_eq: float = 15.0
    deceleration: float = 6.0
    start: float = 10.0
    final_velocity: float = 0.0
    hold: float = 5.0
    recovery: float = 1.0

    def __post_init__(self) -> None:
        object.__setattr__(self, "v_eq", real("v_eq", self.v_eq, low=0.0, low_open=True))
        object.__setattr__(self, "deceleration", real("deceleration", self.deceleration, low=0.0, low_open=True))
        object.__setattr__(self, "start", real("start", self.start, low=0.0))
        object.__setattr__(self, "final_velocity", real("final_velocity", self.final_velocity, low=0.0,
                                                        high=self.v_eq))
        object.__setattr__(self, "hold", real("hold", self.hold, low=0.0))
        object.__setattr__(self, "recovery", real("recovery", self.recovery, low=0.0))

    def velocity(self, t: ArrayLike) -> NDArray[np.float64]:
        """Piecewise-linear brake, hold and recovery."""
        tau = _times(t) - self.start
        drop = self.v_eq - self.final_velocity
        braking = np.clip(tau, 0.0, None) * self.deceleration
        v = self.v_eq - np.minimum(braking, drop)
        if self.recovery > 0.0:
            t_recover = drop / self.deceleration + self.hold
            v = v + np.minimum(np.clip(tau - t_recover, 0.0, None) * self.recovery, drop)
        return v


@dataclass(frozen=True)
class CustomProfile:
    """A user callable ``function(t) -> velocity`` (vectorized over a numpy array of times).

    Examples
    --------
    >>> CustomProfile(lambda t: 15.0 + 0.0 * t, v_eq=15.0).velocity(np.arange(3.0)).tolist()
    [15.0, 15.0, 15.0]
    """

    function: Callable[[NDArray[np.float64]], ArrayLike]
    v_eq: float = 15.0
    name: str = "custom"

    def __post_init__(self) -> None:
        if not callable(self.function):
            raise ParameterError(f"function must be callable t -> velocity; got {self.function!r}")
        object.__setattr__(self, "v_eq", real("v_eq", self.v_eq, low=0.0, low_open=True))

    def velocity(self, t: ArrayLike) -> NDArray[np.float64]:
        """The callable, broadcast to the shape of ``t``."""
        t = _times(t)
        return np.broadcast_to(np.asarray(self.function(t), dtype=float), t.shape).copy()
