"""The gap deviation a platoon's gains cost (:func:`spacing_peak`, per shape :func:`time_gaps`): the physical price
of a slow controller, which the string-stability criterion (velocities only) does not see.

Delay-free the peak is exact: per vehicle the H-infinity norm of ``S_i(s) = e_i' (sI - A + B K)^-1 H`` by the
Hamiltonian level-set iteration (:func:`synthesis.norms.hinf_norm`, relative accuracy 1e-10; the value returned is
one that ``|S_i(jw)|`` takes, so it never overshoots), not a grid maximum. With delays (no Hamiltonian test exists
for a quasi-polynomial) it is the maximum over :data:`DELAYED_SPACING_GRID` and w = 0 of the exact delayed gap
responses, refined by a bounded scalar search between the grid neighbours of every local maximum (a resonance may
sit below the grid's largest value between two grid points): again a value ``|S_i(jw)|`` takes.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence

import numpy as np
from numpy.typing import NDArray

from ..errors import AnalysisError, ParameterError
from ..linear.delayed import DelayedStateSpace
from ..linear.frequency import FrequencyGrid
from ..linear.state_space import frequency_response, spectral_abscissa
from ..traffic.delays import Delays
from ..traffic.plant import PlatoonPlant
from ..traffic.responses import delayed_closed_loop

__all__ = ["DELAYED_SPACING_GRID", "acceleration_gains", "acceleration_peak", "fixed_time_gap", "spacing_peak",
           "time_gaps"]

#: The frequencies (w = 0 added) whose largest delayed gap response :func:`spacing_peak` refines: 600 from 1e-3 to
#: 30 rad/s (a lightly damped delayed platoon resonates at 1-3 rad/s).
DELAYED_SPACING_GRID = FrequencyGrid(omega_min=1e-3, omega_max=30.0, n_omega=600)


def spacing_peak(plant: PlatoonPlant, K: NDArray[np.float64], omega: Sequence[float] | None = None, *,
                 delays: Delays | None = None, first_vehicle: int = 0,
                 closed_loop: DelayedStateSpace | None = None) -> tuple[float, float, int]:
    """The largest gap deviation of a closed-loop platoon per unit velocity deviation of the vehicle ahead.

    ``S_i(s) = e_i' (sI - A + B K)^-1 H`` maps the velocity of the vehicle ahead of the
    platoon to the gap ``s~_i`` of its ``i``-th vehicle (front to back); the result is
    ``max_i sup_w |S_i(jw)|`` in seconds (m of gap per m/s), with the frequency and the vehicle
    where it occurs. It is the physical price of a slow controller: the string-stability
    criterion bounds velocities only, while a sluggish CAV lets its gap drift. At ``w = 0`` it is
    the slope of the vehicle's equilibrium spacing policy, its equivalent time gap (a constant
    time-gap policy ``s = s0 + h v`` gives ``h``); the supremum also counts an overshoot at ``w > 0``.

    Parameters
    ----------
    plant : PlatoonPlant
    K : ndarray
        ``(1, 2m)``, ``u = -K x``; the closed loop must be internally stable.
    omega : sequence of float, optional
        Frequencies, rad/s: the maximum over this grid. Default: the exact supremum over every
        frequency (the H-infinity norm of each ``S_i``, :func:`synthesis.norms.hinf_norm`; with delays
        the refined maximum of the module docs).
    delays : Delays, optional
        The closed loop of :func:`~symplatoon.traffic.responses.delayed_closed_loop` (HDV reaction delay,
        the CAV's delays); its rightmost root must lie in the open left half-plane. None: delay-free.
    first_vehicle : int
        The peak over vehicles ``first_vehicle, ...`` only (e.g. the CAV's index: the HDVs ahead of it keep their
        own gaps, whatever the gain).
    closed_loop : DelayedStateSpace, optional
        With ``delays``: ``delayed_closed_loop(plant, K, delays)`` if the caller has it already (its rightmost roots
        are computed once for the spacing and the acceleration peak); ignored delay-free.

    Returns
    -------
    tuple of (float, float, int)
        Peak, its frequency (rad/s), its vehicle (0-based, front to back).

    Examples
    --------
    MPF, M = 2, under LQR: the front HDV's gap moves by the slope of its equilibrium spacing
    policy, ``(alpha2 - alpha3) / alpha1`` per m/s, at w = 0 (its own peak, 0.809 s, is at 0.76 rad/s);
    the CAV's gap (vehicle 1) moves more:

    >>> from symplatoon.setup import TrafficSetup
    >>> from symplatoon.traffic.topology import Topology
    >>> setup = TrafficSetup()
    >>> plant = setup.plant(Topology.mpf(2))
    >>> peak, frequency, vehicle = spacing_peak(plant, setup.gain(plant))
    >>> round(peak, 4), frequency, vehicle
    (1.0847, 0.0, 1)
    >>> lin = setup.hdv_linearization
    >>> round((lin.alpha2 - lin.alpha3) / lin.alpha1, 4), round(spacing_peak(plant, setup.gain(plant), [0.0])[0], 4)
    (0.6366, 1.0847)

    With every HDV reacting after 0.3 s, LQR's MPF(3) platoon (two HDVs ahead of the CAV): the second HDV's gap
    now peaks highest; a dense grid (1e-5 rad/s steps) around it agrees with the refined peak and never exceeds it:

    >>> from symplatoon.traffic.delays import Delays
    >>> plant = setup.plant(Topology.mpf(3))
    >>> K = setup.gain(plant)
    >>> round(spacing_peak(plant, K)[0], 4)
    0.809
    >>> peak, frequency, vehicle = spacing_peak(plant, K, delays=Delays(hdv=0.3))
    >>> round(peak, 4), round(frequency, 3), vehicle
    (0.9018, 1.045, 1)
    >>> dense = spacing_peak(plant, K, np.linspace(0.9, 1.2, 30001), delays=Delays(hdv=0.3))[0]
    >>> bool(dense <= peak + 1e-12 and peak - dense < 1e-9)
    True

    The closed loop built once serves both peaks, with the same numbers:

    >>> from symplatoon.traffic.responses import delayed_closed_loop
    >>> model = delayed_closed_loop(plant, K, Delays(hdv=0.3))
    >>> spacing_peak(plant, K, delays=Delays(hdv=0.3), closed_loop=model) == (peak, frequency, vehicle)
    True
    >>> acceleration_peak(plant, K, delays=Delays(hdv=0.3), closed_loop=model) == acceleration_peak(
    ...     plant, K, delays=Delays(hdv=0.3))
    True
    """
    K = np.asarray(K, dtype=float).reshape(1, -1)
    vehicles = range(_first(first_vehicle, plant), plant.m)
    if delays is not None and delays.any:
        return _delayed_peak(plant, K, delays, vehicles, omega, "gap", closed_loop)
    A = plant.closed_loop_matrix(K)
    if spectral_abscissa(A) >= 0.0:
        raise AnalysisError(f"K: expected a gain that makes platoon {plant.platoon} internally stable; "
                            f"got spectral abscissa {spectral_abscissa(A):+.3g}")
    if omega is None:
        from synthesis.norms import hinf_norm

        norms = {i: hinf_norm(A, plant.H, np.eye(plant.n_states)[[2 * i]]) for i in vehicles}
        vehicle = max(norms, key=lambda i: norms[i].norm)
        return float(norms[vehicle].norm), float(norms[vehicle].peak_frequency), vehicle
    omega = np.asarray(omega, dtype=float)
    magnitudes = np.array([np.abs(frequency_response(A, plant.H, np.eye(plant.n_states)[[2 * i]], omega))
                           for i in vehicles])
    row, index = np.unravel_index(int(np.argmax(magnitudes)), magnitudes.shape)
    return float(magnitudes[row, index]), float(omega[index]), vehicles[row]


def acceleration_peak(plant: PlatoonPlant, K: NDArray[np.float64], omega: Sequence[float] | None = None, *,
                      delays: Delays | None = None, first_vehicle: int | None = None,
                      closed_loop: DelayedStateSpace | None = None) -> tuple[float, float, int]:
    """The largest acceleration of a closed-loop platoon's CAV (and the vehicles behind it) per unit velocity
    deviation of the vehicle ahead, 1/s: the control effort the gains ask for.

    ``dv_i/dt`` in response to the velocity of the vehicle ahead of the platoon is ``j w V_i(jw)``; the result is
    ``max_i sup_w |j w V_i(jw)|`` over the vehicles ``first_vehicle, ...`` (default: from the CAV back: no gain moves
    the HDVs ahead of it), with the frequency and the vehicle. A 1 m/s oscillation of the lead at the peak frequency
    makes that vehicle accelerate by up to the peak in m/s^2; an HDV of the default OVM reaches its
    velocity-difference gain ``beta = 0.9`` (1/s) at high frequencies. The string-stability criterion does not see
    it; a real vehicle's acceleration is bounded (the simulator clips it at +-2 m/s^2 by default), so a design that
    asks for much more stops behaving like its linear model.

    Delay-free the peak is exact, the H-infinity norm of ``(A - B K, H, e' (A - B K), e' H)`` with ``e`` the
    vehicle's velocity row (:func:`synthesis.norms.hinf_norm`); with ``delays``, the refined maximum of the module
    docs. Parameters and returns as :func:`spacing_peak`.

    Examples
    --------
    LQR's MSL(2) platoon: its CAV accelerates by at most 0.92 m/s^2 per m/s, near 3 rad/s; a dense grid agrees, and
    the same platoon with every HDV reacting after 0.3 s asks for nearly twice as much:

    >>> from symplatoon.setup import TrafficSetup
    >>> from symplatoon.traffic.topology import Topology
    >>> from symplatoon.traffic.delays import Delays
    >>> from symplatoon.linear.state_space import frequency_response
    >>> setup = TrafficSetup()
    >>> plant = setup.plant(Topology.msl(2))
    >>> K = setup.gain(plant)
    >>> peak, frequency, vehicle = acceleration_peak(plant, K)
    >>> round(peak, 4), round(frequency, 2), vehicle
    (0.9227, 2.97, 0)
    >>> w = np.linspace(0.01, 20.0, 20000)
    >>> dense = np.abs(1j * w * frequency_response(plant.closed_loop_matrix(K), plant.H, np.eye(4)[[1]], w)).max()
    >>> bool(dense <= peak + 1e-12 and peak - dense < 1e-6)
    True
    >>> round(acceleration_peak(plant, K, delays=Delays(hdv=0.3))[0], 4)
    1.7139
    """
    K = np.asarray(K, dtype=float).reshape(1, -1)
    first = plant.platoon.cav_index if first_vehicle is None else first_vehicle
    vehicles = range(_first(first, plant), plant.m)
    if delays is not None and delays.any:
        return _delayed_peak(plant, K, delays, vehicles, omega, "acceleration", closed_loop)
    A = plant.closed_loop_matrix(K)
    if spectral_abscissa(A) >= 0.0:
        raise AnalysisError(f"K: expected a gain that makes platoon {plant.platoon} internally stable; "
                            f"got spectral abscissa {spectral_abscissa(A):+.3g}")
    rows = {i: np.eye(plant.n_states)[[2 * i + 1]] for i in vehicles}
    if omega is None:
        from synthesis.norms import hinf_norm

        norms = {i: hinf_norm(A, plant.H, e @ A, e @ plant.H) for i, e in rows.items()}
        vehicle = max(norms, key=lambda i: norms[i].norm)
        return float(norms[vehicle].norm), float(norms[vehicle].peak_frequency), vehicle
    omega = np.asarray(omega, dtype=float)
    magnitudes = np.array([np.abs(1j * omega * frequency_response(A, plant.H, e, omega)) for e in rows.values()])
    row, index = np.unravel_index(int(np.argmax(magnitudes)), magnitudes.shape)
    return float(magnitudes[row, index]), float(omega[index]), vehicles[row]


def _first(first_vehicle: int, plant: PlatoonPlant) -> int:
    if isinstance(first_vehicle, bool) or not isinstance(first_vehicle, (int, np.integer)) \
            or not 0 <= first_vehicle < plant.m:
        raise ParameterError(f"first_vehicle: expected an integer in 0..{plant.m - 1} (a vehicle of {plant.platoon}); "
                             f"got {first_vehicle!r}")
    return int(first_vehicle)


def _delayed_peak(plant: PlatoonPlant, K: NDArray[np.float64], delays: Delays, vehicles: range,
                  omega: Sequence[float] | None, output: str,
                  closed_loop: DelayedStateSpace | None) -> tuple[float, float, int]:
    """:func:`spacing_peak` (``output="gap"``) or :func:`acceleration_peak` (``"acceleration"``) with delays: the
    responses by one batched solve per frequency (module docs), of ``closed_loop`` when given."""
    model = delayed_closed_loop(plant, K, delays) if closed_loop is None else closed_loop
    if model.spectral_abscissa >= 0.0:
        raise AnalysisError(f"K: expected a gain that makes platoon {plant.platoon} internally stable with {delays}; "
                            f"got rightmost root {model.spectral_abscissa:+.3g}")
    n = plant.n_states
    columns = [2 * i for i in vehicles] if output == "gap" else [2 * i + 1 for i in vehicles]

    def responses(w: NDArray[np.float64]) -> NDArray[np.float64]:
        phases = [(np.exp(-1j * w * d), A, H) for d, A, H in model.terms]
        delta = 1j * w[:, None, None] * np.eye(n) - sum(A[None] * e[:, None, None] for e, A, _ in phases)
        inputs = sum(H.reshape(1, n) * e[:, None] for e, _, H in phases)
        states = np.linalg.solve(delta, inputs[:, :, None])[:, :, 0][:, columns]
        return np.abs(states if output == "gap" else 1j * w[:, None] * states).T  # (vehicles, F)

    grid = np.concatenate(([0.0], DELAYED_SPACING_GRID.omega)) if omega is None else np.asarray(omega, dtype=float)
    magnitudes = responses(grid)
    row, index = np.unravel_index(int(np.argmax(magnitudes)), magnitudes.shape)
    peak, frequency = float(magnitudes[row, index]), float(grid[index])
    if omega is None:  # every interior local maximum of every vehicle: a resonance may sit below the grid's maximum
        import scipy.optimize

        inner = (magnitudes[:, 1:-1] >= magnitudes[:, :-2]) & (magnitudes[:, 1:-1] >= magnitudes[:, 2:])
        for r, j in zip(*np.nonzero(inner)):
            j = int(j) + 1
            search = scipy.optimize.minimize_scalar(lambda w: -responses(np.array([w]))[r, 0], method="bounded",
                                                    bounds=(grid[j - 1], grid[j + 1]),
                                                    options={"xatol": 1e-9 * grid[j + 1]})
            if -search.fun > peak:
                row, peak, frequency = int(r), float(-search.fun), float(search.x)
    return peak, frequency, vehicles[row]


def time_gaps(plants: Sequence[PlatoonPlant], gains: Sequence[NDArray[np.float64]]) -> tuple[float, ...]:
    """Each platoon shape's exact :func:`spacing_peak` (its largest gap deviation per m/s, over every vehicle and
    frequency), in seconds: the ``time_gap`` the criterion-optimal design bounds by ``max_time_gap``.

    Examples
    --------
    >>> from symplatoon.setup import TrafficSetup
    >>> from symplatoon.traffic.topology import Topology
    >>> setup = TrafficSetup()
    >>> plants = [setup.plant(shape) for shape in Topology.mpf(3).platoons]
    >>> [round(gap, 4) for gap in time_gaps(plants, [setup.gain(plant) for plant in plants])]
    [1.0847, 0.809]
    """
    return _per_shape(plants, gains, spacing_peak)


def acceleration_gains(plants: Sequence[PlatoonPlant], gains: Sequence[NDArray[np.float64]]) -> tuple[float, ...]:
    """Each platoon shape's exact :func:`acceleration_peak` (the CAV's and its followers' largest acceleration per m/s
    of the lead's velocity, over every frequency), 1/s: what ``max_acceleration_gain`` bounds.

    Examples
    --------
    >>> from symplatoon.setup import TrafficSetup
    >>> from symplatoon.traffic.topology import Topology
    >>> setup = TrafficSetup()
    >>> plants = [setup.plant(shape) for shape in Topology.mpf(3).platoons]
    >>> [round(gain, 4) for gain in acceleration_gains(plants, [setup.gain(plant) for plant in plants])]
    [0.5875, 0.5483]
    """
    return _per_shape(plants, gains, acceleration_peak)


def _per_shape(plants: Sequence[PlatoonPlant], gains: Sequence[NDArray[np.float64]],
               peak_of: Callable[..., tuple[float, float, int]]) -> tuple[float, ...]:
    """``peak_of(plant, K)``'s peak for each platoon shape and its gain."""
    if len(plants) != len(gains):
        raise ParameterError(f"gains: expected one per platoon ({len(plants)}); got {len(gains)}")
    return tuple(peak_of(plant, K)[0] for plant, K in zip(plants, gains))


def fixed_time_gap(plant: PlatoonPlant) -> float:
    """The largest spacing peak of the HDVs ahead of the platoon's CAV (0 if it leads): no gain moves it.

    Information flows backwards only (vehicle ``i`` follows ``i - 1``), so the HDVs ahead of the CAV form a chain
    of their own, the leading block of ``A``; a bound ``max_time_gap`` below this value cannot be met.

    Examples
    --------
    >>> from symplatoon.setup import TrafficSetup
    >>> from symplatoon.traffic.topology import Topology
    >>> setup = TrafficSetup()
    >>> round(fixed_time_gap(setup.plant(Topology.mpf(3))), 4), fixed_time_gap(setup.plant(Topology.msl(3)))
    (0.809, 0.0)
    """
    from synthesis.norms import hinf_norm

    n = 2 * plant.platoon.cav_index
    if n == 0:
        return 0.0
    A, H = plant.A[:n, :n], plant.H[:n]
    return max(hinf_norm(A, H, np.eye(n)[[2 * i]]).norm for i in range(n // 2))
