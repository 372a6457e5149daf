"""The gap deviation a platoon's gains cost (:func:`spacing_peak`): the physical price of a slow controller, which
the string-stability criterion (velocities only) does not see.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
from numpy.typing import NDArray

from ..errors import AnalysisError
from ..linear.state_space import frequency_response, spectral_abscissa
from ..traffic.plant import PlatoonPlant

__all__ = ["spacing_peak"]


def spacing_peak(plant: PlatoonPlant, K: NDArray[np.float64],
                 omega: Sequence[float] | None = None) -> tuple[float, float, int]:
    """The largest gap deviation of a closed-loop platoon per unit velocity deviation of the vehicle ahead.

    ``S_i(s) = e_i' (sI - A + B K)^-1 H`` maps the velocity of the vehicle ahead of the
    platoon to the gap ``s~_i`` of its ``i``-th vehicle (front to back); the result is
    ``max_i sup_w |S_i(jw)|`` in seconds (m of gap per m/s), with the frequency and the vehicle
    where it occurs. It is the physical price of a slow controller: the string-stability
    criterion bounds velocities only, while a sluggish CAV lets its gap drift.

    Parameters
    ----------
    plant : PlatoonPlant
    K : ndarray
        ``(1, 2m)``, ``u = -K x``; the closed loop must be internally stable.
    omega : sequence of float, optional
        Frequencies, rad/s (default: 0 and 2000 log-spaced points over 1e-4..100).

    Returns
    -------
    tuple of (float, float, int)
        Peak, its frequency (rad/s), its vehicle (0-based, front to back).

    Examples
    --------
    MPF, M = 2, under LQR: the front HDV's gap moves by the slope of its equilibrium spacing
    policy, ``(alpha2 - alpha3) / alpha1`` per m/s, at w = 0; the CAV's gap (vehicle 1) moves more:

    >>> from symplatoon.setup import TrafficSetup
    >>> from symplatoon.traffic.topology import Topology
    >>> setup = TrafficSetup()
    >>> plant = setup.plant(Topology.mpf(2))
    >>> peak, frequency, vehicle = spacing_peak(plant, setup.gain(plant))
    >>> round(peak, 4), frequency, vehicle
    (1.0847, 0.0, 1)
    >>> lin = setup.hdv_linearization
    >>> round((lin.alpha2 - lin.alpha3) / lin.alpha1, 4), round(peak, 4) > 0.6366
    (0.6366, True)
    """
    A = plant.closed_loop_matrix(np.asarray(K, dtype=float).reshape(1, -1))
    if spectral_abscissa(A) >= 0.0:
        raise AnalysisError(f"K: expected a gain that makes platoon {plant.platoon} internally stable; "
                            f"got spectral abscissa {spectral_abscissa(A):+.3g}")
    omega = np.concatenate(([0.0], np.logspace(-4, 2, 2000))) if omega is None else np.asarray(omega, dtype=float)
    magnitudes = np.array([np.abs(frequency_response(A, plant.H, np.eye(plant.n_states)[[2 * i]], omega))
                           for i in range(plant.m)])
    vehicle, index = np.unravel_index(int(np.argmax(magnitudes)), magnitudes.shape)
    return float(magnitudes[vehicle, index]), float(omega[index]), int(vehicle)
