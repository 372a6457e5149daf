"""The numpy reference kernel of the simulator: blocks of realizations stepped as ``(B, N)`` arrays.

:class:`~symplatoon.simulation.engine.Simulator` builds a :class:`NumpyKernel` per run and hands
it blocks of realizations (:meth:`NumpyKernel.run_block`, possibly on several threads); each
block keeps its state in one buffer (:class:`Block`), evaluates the laws (the HDV law, the
independent CAVs' CACC law, the platoon feedback ``u = -K x``, reading the delay history when
the setup has delays), steps by semi-implicit Euler or RK4, adds every sample to the metrics
and drops the realizations that collide or blow up. The numba backend
(:mod:`symplatoon.simulation._numba`) does the same in one fused loop.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import numpy as np
from numpy.typing import NDArray

from ..traffic.composition import Decomposition
from ._history import DelayHistory, Tap
from ._layout import BatchLayout, initial_positions
from .config import SimulationConfig
from .drivers import HdvDrivers
from .metrics import MetricAccumulator
from .results import Status, _Outputs

__all__ = ["Block", "NumpyKernel"]


def _flat_state(s: NDArray[np.float64], v: NDArray[np.float64]) -> NDArray[np.float64]:
    """Gaps ``(B, N)`` and velocities ``(B, N + 1)`` as one vector, laid out as :attr:`Block.state`."""
    return np.concatenate([s.reshape(-1), v.reshape(-1)])


class Block:
    """The mutable working state of one block of realizations (private to a run)."""

    def __init__(self, rows: NDArray[np.intp], decompositions: list[Decomposition], layout: BatchLayout,
                 v_eq: float, length: float, hdv_law: Any, drivers: HdvDrivers | None) -> None:
        self.rows = rows
        self.decompositions = decompositions
        self.layout = layout
        self.hdv_law = hdv_law  # f(s, ds, v) of the block's HDVs, with their own parameters
        self.drivers = drivers
        b, n = layout.n_rows, layout.n_vehicles
        self.state = np.empty(b * n + b * (n + 1))
        self.ds = np.empty((b, n))
        self.acc = MetricAccumulator(b, n, v_eq)
        self.length = length
        self.v[:] = v_eq
        self.y = initial_positions(layout)  # y_i = x_i + i L, so y_{i-1} - y_i is the gap
        self.history: DelayHistory | None = None  # created at sample 0 when the setup has delays

    @property
    def s(self) -> NDArray[np.float64]:
        b, n = self.layout.n_rows, self.layout.n_vehicles
        return self.state[:b * n].reshape(b, n)

    @property
    def v(self) -> NDArray[np.float64]:
        b, n = self.layout.n_rows, self.layout.n_vehicles
        return self.state[b * n:].reshape(b, n + 1)

    def positions(self) -> NDArray[np.float64]:
        return self.y - self.length * np.arange(self.layout.n_vehicles + 1)


class NumpyKernel:
    """The numpy steps of one run's blocks (the simulator's laws, delays and layout; no state of its own).

    ``taps`` and ``depth`` are the simulator's delay taps per RK4 stage (None without delays) and
    its history depth; ``hdv_law`` and ``cav_law`` the models' vectorized accelerations;
    ``layout(decompositions, rows, drivers)`` builds a block's
    :class:`~symplatoon.simulation._layout.BatchLayout`.
    """

    def __init__(self, config: SimulationConfig, taps: tuple[dict[str, Tap], ...] | None, depth: int,
                 hdv_law: Any, cav_law: Any,
                 layout: Callable[[list[Decomposition], NDArray[np.intp], HdvDrivers | None], BatchLayout],
                 v_eq: float) -> None:
        self.config = config
        self._taps = taps
        self._depth = depth
        self._hdv = hdv_law
        self._cav = cav_law
        self._layout = layout
        self.v_eq = v_eq

    # -- dynamics -----------------------------------------------------------------------------
    def _acceleration(self, block: Block, s: NDArray[np.float64], ds: NDArray[np.float64],
                      v: NDArray[np.float64], out: NDArray[np.float64], stage: int = 0) -> NDArray[np.float64]:
        """Clipped accelerations ``(B, N)`` of the followers at the state ``(s, ds, v)`` (``v`` is ``(B, N + 1)``)
        of RK4 stage ``stage`` (0 for Euler); with delays the laws read the block's history."""
        layout = block.layout
        low, high = self.config.acceleration_bounds
        if block.history is None:
            hdv_in = cav_in = (s, ds, v)
            platoon_values = None
            if layout.n_platoons:  # the gathered states of the feedback (the block's own buffer at the step)
                platoon_values = (block.state if v is block.v else _flat_state(s, v))[layout.platoon_cols]
        else:
            hdv_in, cav_in, platoon_values = self._delayed_inputs(block, s, v, stage)
        hdv = block.hdv_law(hdv_in[0], hdv_in[1], hdv_in[2][:, 1:])
        np.clip(hdv, low, high, out=out)
        flat = out.reshape(-1)
        if layout.cacc_gap.size:
            idx = layout.cacc_gap
            cs, cds, cv = cav_in
            cacc = self._cav(cs.reshape(-1)[idx], cds.reshape(-1)[idx], cv.reshape(-1)[layout.cacc_velocity])
            flat[idx] = np.clip(cacc, low, high)
        if layout.n_platoons:
            u = np.bincount(layout.platoon_rows, weights=platoon_values * layout.platoon_weights,
                            minlength=layout.n_platoons) + layout.platoon_offset
            if layout.additive:
                u += hdv.reshape(-1)[layout.platoon_gap]
            flat[layout.platoon_gap] = np.clip(u, low, high)
        return out

    def _delayed_inputs(self, block: Block, s: NDArray[np.float64], v: NDArray[np.float64],
                        stage: int) -> tuple[Any, Any, NDArray[np.float64] | None]:
        """``(s, ds, v)`` read by the HDV law (tau) and the CACC law (sigma), and the platoon feedback's
        gathered states (sigma for the other members, actuation for the CAV's own)."""
        assert self._taps is not None and block.history is not None
        taps, layout = self._taps[stage], block.layout
        read: dict[Tap, tuple[NDArray[np.float64], NDArray[np.float64]]] = {}

        def delayed(name: str) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
            key = taps[name]
            if key not in read:
                read[key] = block.history.read(key, s, v)  # type: ignore[union-attr]
            return read[key]

        def with_ds(name: str) -> tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.float64]]:
            s_, v_ = delayed(name)
            return s_, v_[:, :-1] - v_[:, 1:], v_

        platoon_values = None
        if layout.n_platoons:
            cols, own = layout.platoon_cols, layout.platoon_own
            platoon_values = _flat_state(*delayed("cav"))[cols]
            if taps["actuation"] != taps["cav"]:
                platoon_values[own] = _flat_state(*delayed("actuation"))[cols[own]]
        return with_ds("hdv"), with_ds("cav") if layout.cacc_gap.size else None, platoon_values

    def _euler_step(self, block: Block, head_next: float, accel: NDArray[np.float64],
                    scratch: NDArray[np.float64]) -> None:
        dt = self.config.dt
        v = block.v
        self._acceleration(block, block.s, block.ds, v, accel)
        accel *= dt
        followers = v[:, 1:]
        followers += accel
        np.maximum(followers, 0.0, out=followers)
        v[:, 0] = head_next
        block.y += np.multiply(v, dt, out=scratch)

    def _rk4_step(self, block: Block, head_half: float, head_next: float, accel: NDArray[np.float64]) -> None:
        dt = self.config.dt
        y0, v0 = block.y.copy(), block.v.copy()

        def slope(y: NDArray[np.float64], v: NDArray[np.float64], stage: int) -> NDArray[np.float64]:
            return self._acceleration(block, y[:, :-1] - y[:, 1:], v[:, :-1] - v[:, 1:], v, accel, stage).copy()

        def stage(weight: float, dy: NDArray[np.float64], dv: NDArray[np.float64],
                  v_head: float) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
            v = v0.copy()
            v[:, 1:] += weight * dt * dv
            v[:, 0] = v_head
            return y0 + weight * dt * dy, v

        dv1 = slope(y0, v0, 0)
        y2, v2 = stage(0.5, v0, dv1, head_half)
        dv2 = slope(y2, v2, 1)
        y3, v3 = stage(0.5, v2, dv2, head_half)
        dv3 = slope(y3, v3, 1)
        y4, v4 = stage(1.0, v3, dv3, head_next)
        dv4 = slope(y4, v4, 2)
        block.y[:] = y0 + dt / 6.0 * (v0 + 2.0 * v2 + 2.0 * v3 + v4)
        block.v[:, 1:] = np.maximum(v0[:, 1:] + dt / 6.0 * (dv1 + 2.0 * dv2 + 2.0 * dv3 + dv4), 0.0)
        block.v[:, 0] = head_next

    # -- blocks -------------------------------------------------------------------------------
    def _block(self, rows: NDArray[np.intp], decompositions: list[Decomposition],
               drivers: HdvDrivers | None) -> Block:
        """A block of the realizations ``rows`` (indices into the batch), its HDV law reading their parameters."""
        law = self._hdv
        if drivers is not None:
            f, theta = drivers.linearizer.acceleration, drivers.theta(rows)

            def law(s: NDArray[np.float64], ds: NDArray[np.float64], v: NDArray[np.float64]) -> NDArray[np.float64]:
                return np.broadcast_to(np.asarray(f(s, ds, v, *theta), dtype=float), s.shape)

        return Block(rows, decompositions, self._layout(decompositions, rows, drivers), self.v_eq,
                     self.config.vehicle_length, law, drivers)

    def run_block(self, rows: NDArray[np.intp], decompositions: list[Decomposition], head: NDArray[np.float64],
                  half: NDArray[np.float64], out: _Outputs, drivers: HdvDrivers | None) -> None:
        """Step the realizations ``rows`` (one block) through the run, writing their metrics and stops to ``out``."""
        cfg = self.config
        block = self._block(rows, decompositions, drivers)
        accel = np.empty_like(block.ds)
        scratch = np.empty_like(block.y)
        block.acc.add_velocities(block.v)
        out.record(block, 0)
        for k in range(cfg.n_steps):
            block = self._check(block, k, out, gaps=True)
            if block is None:
                return
            if self._taps is not None:
                if block.history is None:
                    block.history = DelayHistory(self._depth, block.s, block.v)
                else:
                    block.history.push(block.s, block.v)
            if accel.shape != block.ds.shape:
                accel, scratch = np.empty_like(block.ds), np.empty_like(block.y)
            if cfg.integrator == "euler":
                self._euler_step(block, head[k + 1], accel, scratch)
            else:
                self._rk4_step(block, half[k], head[k + 1], accel)
            block = self._check(block, k + 1, out, gaps=False)
            if block is None:
                return
            out.record(block, k + 1)
        block = self._check(block, cfg.n_steps, out, gaps=True)
        if block is not None:
            out.finish(block, block.acc.finalize())

    def _check(self, block: Block, k: int, out: _Outputs, *, gaps: bool) -> Block | None:
        """Add sample ``k`` (gaps or velocities) to the metrics and stop failed rows; None when none is left."""
        if gaps:
            s, v = block.s, block.v
            np.subtract(block.y[:, :-1], block.y[:, 1:], out=s)
            np.subtract(v[:, :-1], v[:, 1:], out=block.ds)
            bad = ~(block.acc.add_gaps(s, v[:, 1:]) > 0.0)
        else:
            bad = ~np.isfinite(block.acc.add_velocities(block.v))
        if not bad.any():
            return block
        rows = np.flatnonzero(bad)
        if gaps:
            finite = np.isfinite(block.s[rows]).all(axis=1) & np.isfinite(block.v[rows]).all(axis=1)
            status = np.where(finite, Status.COLLISION, Status.NON_FINITE)
            culprit = np.argmax(~(block.s[rows] > 0.0), axis=1) + 1
        else:
            status = np.full(rows.size, Status.NON_FINITE)
            culprit = np.argmax(~np.isfinite(block.v[rows]), axis=1)
        out.stop(block.rows[rows], status, culprit, k * self.config.dt, block.acc.finalize(bad))
        keep = ~bad
        if not keep.any():
            return None
        kept = [d for d, flag in zip(block.decompositions, keep) if flag]
        new = self._block(block.rows[keep], kept, block.drivers)
        new.y[:] = block.y[keep]
        new.state[:] = _flat_state(block.s[keep], block.v[keep])
        new.ds[:] = block.ds[keep]
        new.history = None if block.history is None else block.history.subset(keep)
        block.acc.subset(keep)
        new.acc = block.acc
        return new
