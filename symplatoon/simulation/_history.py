"""Delay buffers of the simulator: where a delayed state is read, and the numpy ring buffer.

A law delayed by ``d`` at time ``t_k + c dt`` (``c = 0`` for Euler, ``0, 1/2, 1`` for the RK4
stages) reads the state at ``t_k + c dt - d``. With ``q = d / dt - c``:

- ``q >= 0``: that time lies in the stored past, between samples ``k - m`` and ``k - m - 1``
  (``m = floor(q)``, ``f = q - m``): ``(1 - f) x_{k-m} + f x_{k-m-1}``, exactly the sample
  ``x_{k-m}`` when ``d`` is a multiple of ``dt`` (``f = 0``, no arithmetic);
- ``q < 0`` (an RK4 stage later than ``t_k + d``): between the sample ``x_k`` and the stage's
  own state ``X``: ``x_k + w (X - x_k)`` with ``w = -q / c`` (``w = 1``, the stage state itself,
  for ``d = 0``).

A delay within ``1e-9`` of a multiple of ``dt`` (relative) counts as one. Samples before
``t = 0`` are sample 0: the flow starts at rest at its equilibrium.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from ..errors import ParameterError
from ..traffic.delays import Delays

__all__ = ["DelayHistory", "Tap", "delay_taps", "tap"]

#: Relative tolerance under which ``d / dt`` counts as an integer.
_SNAP = 1e-9


@dataclass(frozen=True)
class Tap:
    """Where a delayed value is read (module docs): samples ``back``/``back + 1`` or the stage."""

    back: int  #: m
    fraction: float  #: f, the weight of sample ``k - m - 1``
    stage_weight: float  #: w > 0 when the value lies between ``x_k`` and the stage state (then back = 0, f = 0)


def tap(name: str, delay: float, dt: float, sampling: str, stage: float = 0.0) -> Tap:
    """The :class:`Tap` of ``delay`` read at stage ``stage`` (in steps); ``sampling='exact'`` refuses a
    delay that ``dt`` does not divide (a :class:`~symplatoon.errors.ParameterError` naming it).

    Examples
    --------
    >>> tap("hdv", 0.3, 0.1, "exact")
    Tap(back=3, fraction=0.0, stage_weight=0.0)
    >>> t = tap("hdv", 0.45, 0.1, "interpolate"); t.back, round(t.fraction, 12)
    (4, 0.5)
    >>> tap("cav", 0.05, 0.1, "interpolate", stage=1.0)
    Tap(back=0, fraction=0.0, stage_weight=0.5)
    >>> tap("hdv", 0.45, 0.1, "exact")
    Traceback (most recent call last):
    ...
    symplatoon.errors.ParameterError: delay_sampling='exact' needs delays that are multiples of dt: setup.delays.hdv = 0.45 s, dt = 0.1 s, remainder 0.05 s (use delay_sampling='interpolate' or a dt that divides it)
    """
    steps = delay / dt
    nearest = round(steps)
    if abs(steps - nearest) <= _SNAP * max(1.0, steps):
        steps = float(nearest)
    elif sampling == "exact":
        raise ParameterError(f"delay_sampling='exact' needs delays that are multiples of dt: setup.delays.{name} = "
                             f"{delay:g} s, dt = {dt:g} s, remainder {delay - math.floor(steps) * dt:.6g} s "
                             f"(use delay_sampling='interpolate' or a dt that divides it)")
    q = steps - stage
    if q >= 0.0:
        back = math.floor(q)
        return Tap(back, q - back, 0.0)
    return Tap(0, 0.0, -q / stage)


def delay_taps(delays: Delays, dt: float, integrator: str, sampling: str) -> tuple[dict[str, Tap], ...] | None:
    """Per integrator stage (one for Euler, three for RK4), the :class:`Tap` of each delay; None without delays.

    Raises :class:`~symplatoon.errors.ParameterError` for what ``sampling='exact'`` cannot read.

    Examples
    --------
    >>> from symplatoon.traffic.delays import Delays
    >>> delay_taps(Delays(), 0.1, "euler", "exact") is None
    True
    >>> [taps["hdv"].back for taps in delay_taps(Delays(hdv=0.3), 0.1, "rk4", "interpolate")]
    [3, 2, 2]
    """
    if not delays.any:
        return None
    if sampling == "exact" and integrator == "rk4":
        raise ParameterError("delay_sampling='exact' reads stored samples only, and RK4's half-step stages fall "
                             f"between samples; with setup.delays = {delays} use integrator='euler' or "
                             "delay_sampling='interpolate'")
    stages = (0.0, 0.5, 1.0) if integrator == "rk4" else (0.0,)
    return tuple({name: tap(name, value, dt, sampling, stage) for name, value in delays.to_dict().items()}
                 for stage in stages)


class DelayHistory:
    """Ring buffer of the last ``depth`` samples of a block's gaps ``(B, N)`` and velocities ``(B, N + 1)``.

    Examples
    --------
    >>> h = DelayHistory(3, np.zeros((1, 2)), np.ones((1, 3)))
    >>> h.push(np.full((1, 2), 2.0), np.full((1, 3), 4.0))
    >>> s, v = h.read(Tap(0, 0.25, 0.0)); s.tolist(), v.tolist()
    ([[1.5, 1.5]], [[3.25, 3.25, 3.25]])
    >>> h.read(Tap(5, 0.0, 0.0))[0].tolist()  # before t = 0: sample 0
    [[0.0, 0.0]]
    """

    def __init__(self, depth: int, s: NDArray[np.float64], v: NDArray[np.float64]) -> None:
        self.depth = depth
        self.s = np.repeat(s[None], depth, axis=0)
        self.v = np.repeat(v[None], depth, axis=0)
        self.count = 1  # sample 0 fills every slot: the history before t = 0

    def push(self, s: NDArray[np.float64], v: NDArray[np.float64]) -> None:
        """Store the next sample."""
        slot = self.count % self.depth
        self.s[slot] = s
        self.v[slot] = v
        self.count += 1

    def _sample(self, back: int) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        """Sample ``k - back`` (sample 0 before t = 0); the engine sizes ``depth`` above every ``back + 1``."""
        slot = max(self.count - 1 - back, 0) % self.depth
        return self.s[slot], self.v[slot]

    def read(self, tap: Tap, s_stage: NDArray[np.float64] | None = None,
             v_stage: NDArray[np.float64] | None = None) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        """The delayed ``(s, v)`` of ``tap`` (``s_stage``/``v_stage``: the RK4 stage state, when it is needed)."""
        s0, v0 = self._sample(tap.back)
        if tap.stage_weight:
            assert s_stage is not None and v_stage is not None
            if tap.stage_weight == 1.0:
                return s_stage, v_stage
            w = tap.stage_weight
            return s0 + w * (s_stage - s0), v0 + w * (v_stage - v0)
        if not tap.fraction:
            return s0, v0
        s1, v1 = self._sample(tap.back + 1)
        f = tap.fraction
        return (1.0 - f) * s0 + f * s1, (1.0 - f) * v0 + f * v1

    def subset(self, keep: NDArray[np.bool_]) -> DelayHistory:
        """The buffer of the rows ``keep`` (after some realizations stopped)."""
        new = DelayHistory.__new__(DelayHistory)
        new.depth, new.count = self.depth, self.count
        new.s, new.v = self.s[:, keep], self.v[:, keep]
        return new
