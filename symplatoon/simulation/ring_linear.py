"""The linear ring integrated as the simulator integrates the nonlinear one, and growth-rate fits.

Near its equilibrium the ring is ``dx~/dt = A x~(t - tau) + G x~(t)`` in the plant's state
``x~ = [s~_0, v~_0, s~_1, ...]`` (:class:`~symplatoon.ring.plant.RingPlant`): ``A``'s velocity
rows are the drivers' laws, linearized (delayed by the human reaction time ``tau``), its gap rows
the kinematics ``s~_i' = v~_{i-1} - v~_i`` (undelayed), and ``G = -B K`` the CAVs' gain
(undelayed). :func:`linear_ring_trajectories` steps it by the simulator's semi-implicit Euler
scheme, ``v_{k+1} = v_k + dt (A_v x_{k - tau/dt} + G_v x_k)`` then the gaps from the new
velocities, a delay between samples interpolated linearly and the state before t = 0 the initial
one, as the simulator's history holds it. It shares nothing with the simulator but the scheme:
the matrices come from the models' symbolic derivatives, the simulator evaluates the nonlinear
laws, so for a small perturbation the two agree to the perturbation's square.

:func:`fitted_growth_rate` is the slope of ``log ||x~(t)||`` over a window: on an unstable ring,
once the fastest mode dominates, the spectral abscissa (of the scheme's one-step map, which tends
to the continuous one as ``dt -> 0``).
"""

from __future__ import annotations

import dataclasses

import numpy as np
from numpy.typing import ArrayLike, NDArray

from .._validation import integer, real
from ..errors import ParameterError
from ..ring.plant import RingRoad
from .linear import _shift

__all__ = ["fitted_growth_rate", "linear_ring_trajectories"]


def linear_ring_trajectories(road: RingRoad, x0: ArrayLike, dt: float, n_steps: int, *, K: ArrayLike | None = None,
                             hdv_delay: float = 0.0) -> NDArray[np.float64]:
    """The deviations ``x~_k`` ``(n_steps + 1, 2N)`` of the linearized ring under semi-implicit Euler (module docs).

    ``K=None``: every vehicle drives by its driver (the human ring, as the simulator without a
    controller); else the road's plant (the CAVs' rows by its ``cav_law``) with ``u = -K x~``.

    Examples
    --------
    A stable OVM ring sheds a 1 cm/s kick; the total spacing stays 0 at every step:

    >>> from symplatoon.models import ovm
    >>> road = RingRoad(8, hdv=ovm(s_min=5, s_max=35), s_eq=20.0)
    >>> x0 = np.zeros(16); x0[1] = 0.01
    >>> x = linear_ring_trajectories(road, x0, 0.1, 600)
    >>> x.shape, bool(np.abs(x[-1]).max() < 1e-4), bool(np.abs(x[:, 0::2].sum(axis=1)).max() < 1e-15)
    ((601, 16), True, True)
    """
    if not isinstance(road, RingRoad):
        raise ParameterError(f"road must be a RingRoad; got {type(road).__name__}")
    dt = real("dt", dt, low=0.0, low_open=True)
    steps = integer("n_steps", n_steps, low=0)
    tau = real("hdv_delay", hdv_delay, low=0.0)
    n = road.n_vehicles
    x = np.asarray(x0, dtype=float)
    if x.shape != (2 * n,) or not np.all(np.isfinite(x)):
        raise ParameterError(f"x0 must be a finite array of shape (2N,) = ({2 * n},); got shape {x.shape}")
    if K is None:
        plant = (dataclasses.replace(road, cav_law="add") if road.cav_positions else road).plant
        gain = np.zeros((2 * n, 2 * n))
    else:
        plant = road.plant
        gain = plant.closed_loop_matrix(K) - plant.A  # -B K
    velocity = np.arange(2 * n) % 2 == 1
    law, feedback, kinematics = plant.A[velocity], gain[velocity], plant.A[~velocity]
    m, f = _shift(tau, dt)  # tau = (m + f) dt, as the simulator's taps read it
    out = np.empty((steps + 1, 2 * n))
    out[0] = x
    for k in range(steps):
        delayed = out[max(k - m, 0)] if not f else (1.0 - f) * out[max(k - m, 0)] + f * out[max(k - m - 1, 0)]
        out[k + 1, velocity] = out[k, velocity] + dt * (law @ delayed + feedback @ out[k])
        moved = np.where(velocity, out[k + 1], out[k])  # the gap rows read the new velocities
        out[k + 1, ~velocity] = out[k, ~velocity] + dt * (kinematics @ moved)
    return out


def fitted_growth_rate(t: ArrayLike, deviations: ArrayLike, t_start: float, t_end: float) -> float:
    """The least-squares slope of ``log ||x~(t)||`` over ``t_start <= t <= t_end``, 1/s.

    ``deviations`` is ``(samples, n)``, one deviation vector per sample time ``t``.

    Examples
    --------
    >>> t = np.linspace(0.0, 100.0, 1001)
    >>> x = np.exp(0.02 * t)[:, None] * np.array([[3.0, 4.0]])
    >>> round(fitted_growth_rate(t, x, 20.0, 80.0), 12)
    0.02
    """
    t = np.asarray(t, dtype=float)
    x = np.asarray(deviations, dtype=float)
    if x.ndim != 2 or x.shape[0] != t.size:
        raise ParameterError(f"deviations must have shape (samples, n) with samples = {t.size}; got {x.shape}")
    window = (t >= real("t_start", t_start)) & (t <= real("t_end", t_end))
    norm = np.linalg.norm(x[window], axis=1)
    if np.count_nonzero(window) < 2 or not np.all(norm > 0.0) or not np.all(np.isfinite(norm)):
        raise ParameterError(f"the window [{t_start:g}, {t_end:g}] s must hold at least 2 samples of finite, nonzero "
                             "deviations")
    return float(np.polyfit(t[window], np.log(norm), 1)[0])
