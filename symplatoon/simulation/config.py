"""The simulator's settings (:class:`SimulationConfig`) and the settings it refuses for a setup.

:func:`check_step` refuses a ``dt`` beyond the integrator's stable step for the linearized
dynamics (:mod:`~symplatoon.simulation._step`), :func:`check_delays` a delay at least as long as
the run; :class:`~symplatoon.simulation.engine.Simulator` calls both when it is built.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Literal

import numpy as np
from numpy.typing import NDArray

from .._validation import integer, real
from ..errors import ParameterError
from ..setup import TrafficSetup
from ..traffic.delays import Delays
from ..traffic.topology import Topology

__all__ = ["SimulationConfig", "check_delays", "check_step"]


@dataclass(frozen=True)
class SimulationConfig:
    """Numerical and physical settings (defaults: the paper's Sec. IV-A).

    Parameters
    ----------
    duration : float
        T, s; the number of steps is ``round(T / dt)``.
    dt : float
        Time step, s.
    vehicle_length : float
        m (gaps are bumper to bumper).
    acceleration_bounds : (float, float)
        Clip of every follower's acceleration, m/s^2.
    integrator : {"euler", "rk4"}
        Semi-implicit Euler (default) or classical RK4.
    record : bool
        Keep full trajectories ``x``, ``v`` (samples, B, N + 1).
    record_every : int
        Keep every k-th sample when recording.
    threads : int
        Threads over blocks of realizations (numpy releases the GIL).
    block_elements : int
        Target vehicles per block (realizations per block = ``max(1, block_elements // N)``).
    backend : {"auto", "numpy", "numba"}
        ``"numba"``: the fused jitted loop (needs numba, ``integrator="euler"``,
        ``record=False``; ``threads`` caps its threads); ``"numpy"``: the reference engine;
        ``"auto"``: numba when it is installed, these hold and the models compile, else numpy.
    delay_sampling : {"interpolate", "exact"}
        How the setup's delays read the history: ``"interpolate"`` (default) reads a delay that
        is a multiple of ``dt`` exactly and interpolates any other linearly between samples;
        ``"exact"`` refuses (a ``ParameterError`` when the simulator is built) a delay that
        ``dt`` does not divide, and RK4 with positive delays (its half-step stages fall between
        samples). The default accepts every delay, and is exact whenever exactness is possible.

    Examples
    --------
    >>> SimulationConfig().n_steps
    1500
    """

    duration: float = 150.0
    dt: float = 0.1
    vehicle_length: float = 5.0
    acceleration_bounds: tuple[float, float] = (-2.0, 2.0)
    integrator: Literal["euler", "rk4"] = "euler"
    record: bool = False
    record_every: int = 1
    threads: int = 1
    block_elements: int = 20000
    backend: Literal["auto", "numpy", "numba"] = "auto"
    delay_sampling: Literal["interpolate", "exact"] = "interpolate"

    def __post_init__(self) -> None:
        object.__setattr__(self, "dt", real("dt", self.dt, low=0.0, low_open=True))
        object.__setattr__(self, "duration", real("duration", self.duration, low=self.dt))
        object.__setattr__(self, "vehicle_length", real("vehicle_length", self.vehicle_length, low=0.0))
        bounds = tuple(self.acceleration_bounds)
        if len(bounds) != 2:
            raise ParameterError(f"acceleration_bounds must be (low, high); got {self.acceleration_bounds!r}")
        low = real("acceleration_bounds[0]", bounds[0], high=0.0, high_open=True)
        high = real("acceleration_bounds[1]", bounds[1], low=0.0, low_open=True)
        object.__setattr__(self, "acceleration_bounds", (low, high))
        if self.integrator not in ("euler", "rk4"):
            raise ParameterError(f"integrator must be 'euler' or 'rk4'; got {self.integrator!r}")
        if not isinstance(self.record, bool):
            raise ParameterError(f"record must be a bool; got {self.record!r}")
        object.__setattr__(self, "record_every", integer("record_every", self.record_every, low=1))
        object.__setattr__(self, "threads", integer("threads", self.threads, low=1))
        object.__setattr__(self, "block_elements", integer("block_elements", self.block_elements, low=1))
        if self.backend not in ("auto", "numpy", "numba"):
            raise ParameterError(f"backend must be 'auto', 'numpy' or 'numba'; got {self.backend!r}")
        if self.backend == "numba" and (self.integrator != "euler" or self.record):
            raise ParameterError("backend 'numba' runs integrator='euler' with record=False; got "
                                 f"integrator={self.integrator!r}, record={self.record!r} (use 'numpy' or 'auto')")
        if self.delay_sampling not in ("interpolate", "exact"):
            raise ParameterError(f"delay_sampling must be 'interpolate' or 'exact'; got {self.delay_sampling!r}")

    @property
    def n_steps(self) -> int:
        """K, the number of steps (samples are ``0..K``)."""
        return int(round(self.duration / self.dt))

    @property
    def times(self) -> NDArray[np.float64]:
        """Sample times ``k dt``, ``k = 0..K``."""
        return np.arange(self.n_steps + 1) * self.dt


def check_delays(delays: Delays, duration: float) -> None:
    """Refuse a delay at least as long as the run: the vehicles it delays would never react within it.

    Before t = 0 the history is the equilibrium, so a law delayed by ``tau >= duration``
    reads the equilibrium at every step: its vehicles drive on at v* whatever happens, and
    the metrics (SD ~ 1e-12, status ok) describe a run in which nobody reacted.

    Examples
    --------
    >>> from symplatoon.traffic.delays import Delays
    >>> check_delays(Delays(hdv=30.0), duration=20.0)  # doctest: +ELLIPSIS
    Traceback (most recent call last):
    ...
    symplatoon.errors.ParameterError: setup.delays.hdv must be shorter than the run's duration = 20 s; got 30 s: ...
    """
    for name, what in (("hdv", "the HDVs (and the HDV part of an additive platoon CAV)"),
                       ("cav", "the independent CAVs and the platoon CAVs' feedback on the other members"),
                       ("actuation", "the platoon CAVs' feedback on their own states")):
        delay = getattr(delays, name)
        if delay >= duration:
            raise ParameterError(
                f"setup.delays.{name} must be shorter than the run's duration = {duration:g} s; got {delay:g} s: "
                f"{what} would never react within the run")


def check_step(topology: Topology, setup: TrafficSetup, config: SimulationConfig,
               gains: NDArray[np.float64] | None = None) -> None:
    """Refuse a ``dt`` beyond the integrator's stable step for the linearized dynamics (:mod:`._step`).

    The sub-systems checked are the independent HDV and CAV and, for every platoon shape, the
    CAV with the HDVs behind it under its gain (the HDVs ahead of it are independent-HDV
    blocks), each only when its delay-free continuous dynamics are asymptotically stable; the
    nominal models at v* (per-vehicle HDV parameters are not checked). ``gains`` is the
    simulator's table ``[ahead, behind, :2 size]`` of platoon gains (designed here when None).

    Examples
    --------
    >>> check_step(Topology.msl(4), TrafficSetup(), SimulationConfig(dt=5.0))  # doctest: +ELLIPSIS
    Traceback (most recent call last):
    ...
    symplatoon.errors.ParameterError: dt must be <= 0.7... s, the largest step at which the euler integrator is ...
    """
    from ..linear.state_space import spectral_abscissa
    from ..traffic.responses import car_following_state_space
    from ._step import tightest_step

    blocks = [(f"independent {setup.hdv.name} HDV", car_following_state_space(setup.hdv_linearization).A),
              (f"independent {setup.cav.name} CAV", car_following_state_space(setup.cav_linearization).A)]
    for shape in topology.platoons:
        plant = setup.plant(shape)
        gain = setup.gain(plant) if gains is None else gains[shape.ahead, shape.behind, :2 * shape.size]
        A = plant.closed_loop_matrix(gain)
        blocks.append((f"platoon {shape} (its CAV and the HDVs behind it, under its gain)",
                       A[2 * shape.ahead:, 2 * shape.ahead:]))
    tightest = tightest_step([(what, A, spectral_abscissa(A)) for what, A in blocks], config.integrator, config.dt)
    if tightest is not None:
        limit, what = tightest
        raise ParameterError(
            f"dt must be <= {limit:.3g} s, the largest step at which the {config.integrator} integrator is stable "
            f"for the linearized dynamics of the {what} at v* = {setup.v_eq:g} m/s; got dt = {config.dt:g} s (a "
            f"collision or blow-up there would be an artifact of the step)")
