"""The numpy reference kernel of the ring simulator: blocks of runs stepped as ``(B, N)`` arrays.

:class:`~symplatoon.simulation.ring.RingSimulator` hands it blocks of runs
(:meth:`RingKernel.run_block`). Per sample it computes the gaps from the unwrapped positions
(vehicle 0's leader is vehicle ``N - 1`` one lap ahead), adds the sample to the metrics, stops the
runs that collided or blew up, evaluates every vehicle's driver law (reading the delay history
when the HDVs have a reaction time), overrides the active CAVs' accelerations by the controller,
clips, and steps by semi-implicit Euler or RK4. The numba backend
(:mod:`symplatoon.simulation._ring_numba`) does the same in one fused loop, in the same order.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray

from ._history import DelayHistory, Tap
from .config import SimulationConfig
from .results import Status
from .ring_controllers import (
    FOLLOWER_STOPPER,
    GAIN,
    PI_SATURATION,
    EncodedController,
    PIState,
    follower_stopper_command,
    pi_saturation_command,
)
from .ring_metrics import RingMetricAccumulator

__all__ = ["RingGeometry", "RingKernel", "RingOutputs", "ring_gaps"]


@dataclass(frozen=True, eq=False)
class RingGeometry:
    """What the kernels need of the road: N, L, the vehicle length, the CAVs and their leaders."""

    n_vehicles: int
    length: float
    vehicle_length: float
    cavs: NDArray[np.intp]  #: CAV positions, sorted (the order of the gain's rows)
    leaders: NDArray[np.intp]  #: the vehicle ahead of each CAV


def ring_gaps(y: NDArray[np.float64], geometry: RingGeometry, out: NDArray[np.float64] | None = None) -> NDArray[np.float64]:
    """Bumper-to-bumper gaps ``(b, N)`` of unwrapped positions ``y``: ``s_i = y_{i-1} - y_i - ell``, ``s_0`` one lap on.

    Examples
    --------
    >>> import numpy as np
    >>> g = RingGeometry(3, 30.0, 5.0, np.zeros(0, np.intp), np.zeros(0, np.intp))
    >>> ring_gaps(np.array([[0.0, -10.0, -22.0]]), g).tolist()
    [[3.0, 5.0, 7.0]]
    """
    s = np.empty_like(y) if out is None else out
    np.subtract(y[:, :-1], y[:, 1:], out=s[:, 1:])
    s[:, 1:] -= geometry.vehicle_length
    s[:, 0] = ((y[:, -1] + geometry.length) - y[:, 0]) - geometry.vehicle_length
    return s


def _leader_difference(v: NDArray[np.float64]) -> NDArray[np.float64]:
    """``ds_i = v_{i-1} - v_i`` around the ring."""
    ds = np.empty_like(v)
    np.subtract(v[:, :-1], v[:, 1:], out=ds[:, 1:])
    ds[:, 0] = v[:, -1] - v[:, 0]
    return ds


class RingOutputs:
    """Result arrays of ``B`` runs, shared by the blocks (each writes its own rows)."""

    def __init__(self, total: int, n: int, cfg: SimulationConfig) -> None:
        self.cfg = cfg
        self.acc = RingMetricAccumulator(total, n, cfg.n_steps + 1)
        self.status = np.zeros(total, dtype=np.int8)
        self.stop_vehicle = np.full(total, -1, dtype=np.int64)
        self.stop_time = np.full(total, np.nan)
        self.final_positions = np.full((total, n), np.nan)
        self.final_velocities = np.full((total, n), np.nan)
        self.t = cfg.times[::cfg.record_every] if cfg.record else None
        shape = (0 if self.t is None else self.t.size, total, n)
        self.x = np.full(shape, np.nan) if cfg.record else None
        self.s = np.full(shape, np.nan) if cfg.record else None
        self.v = np.full(shape, np.nan) if cfg.record else None

    def record(self, rows: NDArray[np.intp], k: int, y: NDArray[np.float64], s: NDArray[np.float64],
               v: NDArray[np.float64], length: float) -> None:
        if self.x is not None and k % self.cfg.record_every == 0:
            j = k // self.cfg.record_every
            self.x[j, rows] = np.mod(y, length)
            self.s[j, rows] = s  # type: ignore[index]
            self.v[j, rows] = v  # type: ignore[index]

    def finish(self, rows: NDArray[np.intp], y: NDArray[np.float64], v: NDArray[np.float64]) -> None:
        self.final_positions[rows] = y
        self.final_velocities[rows] = v


class _Block:
    """The working state of one block of runs (private to a run)."""

    def __init__(self, rows: NDArray[np.intp], y: NDArray[np.float64], v: NDArray[np.float64]) -> None:
        self.rows = rows
        self.y = y
        self.v = v
        self.history: DelayHistory | None = None
        self.pi: PIState | None = None

    def subset(self, keep: NDArray[np.bool_]) -> None:
        self.rows, self.y, self.v = self.rows[keep], self.y[keep], self.v[keep]
        if self.history is not None:
            self.history = self.history.subset(keep)
        if self.pi is not None:
            self.pi.subset(keep)


class RingKernel:
    """The numpy steps of one ring run's blocks (the laws, delays, controller; no state of its own).

    ``hdv_law(s, ds, v)`` is every vehicle's driver law over ``(b, N)`` arrays; ``taps``/``depth``
    the HDV delay's taps per RK4 stage (None without a delay) and the history depth.
    """

    def __init__(self, config: SimulationConfig, geometry: RingGeometry, controller: EncodedController,
                 hdv_law: Callable[[Any, Any, Any], Any], taps: tuple[dict[str, Tap], ...] | None, depth: int) -> None:
        self.config = config
        self.geometry = geometry
        self.controller = controller
        self._hdv = hdv_law
        self._taps = taps
        self._depth = depth

    # -- laws ---------------------------------------------------------------------------------
    def _driver_accelerations(self, block: _Block, s: NDArray[np.float64], v: NDArray[np.float64],
                              stage: int) -> NDArray[np.float64]:
        """Every vehicle's driver law (unclipped) at the state of ``stage``, delayed inputs when it has a delay."""
        if block.history is not None and self._taps is not None:
            s, v = block.history.read(self._taps[stage]["hdv"], s, v)
        return np.array(np.broadcast_to(self._hdv(s, _leader_difference(v), v), s.shape), dtype=float)

    def _gain(self, s: NDArray[np.float64], v: NDArray[np.float64]) -> NDArray[np.float64]:
        """``u = -K (x - x*)`` of every CAV ``(b, n_cav)``, summed in numpy's pairwise order."""
        c = self.controller
        x = np.empty((s.shape[0], 2 * s.shape[1]))
        x[:, 0::2], x[:, 1::2] = s, v
        dx = x - c.x_eq
        return -(dx[:, None, :] * c.K[None, :, :]).sum(axis=2)

    def _sampled(self, block: _Block, k: int, s: NDArray[np.float64], v: NDArray[np.float64]) -> NDArray[np.float64] | None:
        """The velocity-command laws' CAV accelerations at sample ``k`` (None before activation)."""
        c, g = self.controller, self.geometry
        if c.code == PI_SATURATION:
            assert block.pi is not None
            mean = block.pi.push(v[:, g.cavs])
        if k < c.on_step:
            return None
        gap, own, lead = s[:, g.cavs], v[:, g.cavs], v[:, g.leaders]
        if c.code == FOLLOWER_STOPPER:
            command = follower_stopper_command(gap, own, lead, c.params)
        else:
            command = pi_saturation_command(block.pi, gap, own, lead, c.params, mean, k == c.on_step)  # type: ignore[arg-type]
        return (command - own) / c.params[-1]

    def _accelerations(self, block: _Block, k: int, s: NDArray[np.float64], v: NDArray[np.float64], stage: int,
                       held: NDArray[np.float64] | None) -> NDArray[np.float64]:
        """Clipped accelerations ``(b, N)`` at stage ``stage`` of step ``k`` (``held``: the sampled CAV law)."""
        low, high = self.config.acceleration_bounds
        c, cavs = self.controller, self.geometry.cavs
        driver = self._driver_accelerations(block, s, v, stage)
        out = np.clip(driver, low, high)
        if c.code == GAIN and k >= c.on_step:
            u = self._gain(s, v)
            if c.additive:
                u = u + driver[:, cavs]
            out[:, cavs] = np.clip(u, low, high)
        elif held is not None:
            out[:, cavs] = np.clip(held, low, high)
        return out

    # -- steps --------------------------------------------------------------------------------
    def _euler(self, block: _Block, k: int, s: NDArray[np.float64], acc: RingMetricAccumulator) -> None:
        dt = self.config.dt
        held = self._sampled(block, k, s, block.v) if self.controller.sampled else None
        a = self._accelerations(block, k, s, block.v, 0, held)
        v_new = np.maximum(block.v + dt * a, 0.0)
        acc.add_step(block.rows, block.v, v_new, dt)
        block.v = v_new
        block.y = block.y + dt * v_new

    def _rk4(self, block: _Block, k: int, s: NDArray[np.float64], acc: RingMetricAccumulator) -> None:
        dt, g = self.config.dt, self.geometry
        y0, v0 = block.y, block.v
        held = self._sampled(block, k, s, v0) if self.controller.sampled else None

        def slope(y: NDArray[np.float64], v: NDArray[np.float64], stage: int) -> NDArray[np.float64]:
            return self._accelerations(block, k, ring_gaps(y, g), v, stage, held)

        dv1 = self._accelerations(block, k, s, v0, 0, held)
        y2, v2 = y0 + 0.5 * dt * v0, v0 + 0.5 * dt * dv1
        dv2 = slope(y2, v2, 1)
        y3, v3 = y0 + 0.5 * dt * v2, v0 + 0.5 * dt * dv2
        dv3 = slope(y3, v3, 1)
        y4, v4 = y0 + dt * v3, v0 + dt * dv3
        dv4 = slope(y4, v4, 2)
        v_new = np.maximum(v0 + dt / 6.0 * (dv1 + 2.0 * dv2 + 2.0 * dv3 + dv4), 0.0)
        acc.add_step(block.rows, v0, v_new, dt)
        block.y = y0 + dt / 6.0 * (v0 + 2.0 * v2 + 2.0 * v3 + v4)
        block.v = v_new

    def run_block(self, rows: NDArray[np.intp], y0: NDArray[np.float64], v0: NDArray[np.float64],
                  out: RingOutputs) -> None:
        """Step the runs ``rows`` (initial unwrapped positions and velocities ``(b, N)``) through the run."""
        cfg, g = self.config, self.geometry
        block = _Block(rows, y0.copy(), v0.copy())
        if self.controller.code == PI_SATURATION:
            block.pi = PIState(rows.size, g.cavs.size, self.controller.history)
        step = self._euler if cfg.integrator == "euler" else self._rk4
        for k in range(cfg.n_steps + 1):
            s = ring_gaps(block.y, g)
            gap = out.acc.add_sample(block.rows, k, s, block.v)
            out.record(block.rows, k, block.y, s, block.v, g.length)
            finite = np.isfinite(s).all(axis=1) & np.isfinite(block.v).all(axis=1)
            bad = ~finite | ~(gap > 0.0)
            if bad.any():
                self._stop(block, bad, finite, s, k, out)
                if not (~bad).any():
                    return
                block.subset(~bad)
                s = s[~bad]
            if k == cfg.n_steps:
                break
            if self._taps is not None:
                if block.history is None:
                    block.history = DelayHistory(self._depth, s, block.v)
                else:
                    block.history.push(s, block.v)
            step(block, k, s, out.acc)
        out.finish(block.rows, block.y, block.v)

    def _stop(self, block: _Block, bad: NDArray[np.bool_], finite: NDArray[np.bool_], s: NDArray[np.float64],
              k: int, out: RingOutputs) -> None:
        """Record the stop of the rows ``bad`` at sample ``k``: status, the vehicle, the time, the state."""
        index = np.flatnonzero(bad)
        rows = block.rows[index]
        broken = ~(np.isfinite(s[index]) & np.isfinite(block.v[index]))
        culprit = np.where(finite[index], np.argmax(~(s[index] > 0.0), axis=1), np.argmax(broken, axis=1))
        out.status[rows] = np.where(finite[index], Status.COLLISION, Status.NON_FINITE)
        out.stop_vehicle[rows] = culprit
        out.stop_time[rows] = k * self.config.dt
        out.finish(rows, block.y[index], block.v[index])
