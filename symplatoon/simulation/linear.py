"""Linear predictions of the simulator's small-perturbation response, continuous and discrete.

For a small sinusoidal head perturbation the simulated steady-state amplitude of the last
vehicle divided by the head's is ``|G(j w)|`` for the continuous dynamics, the product of the
realization's sub-system transfer functions (:func:`symplatoon.criterion.realization.string_frequency_response`).
A finely integrated run (``dt = 0.01`` s, or RK4) matches it.

The default scheme, semi-implicit Euler at ``dt = 0.1`` s, is itself a linear discrete-time
system near equilibrium. With each sub-system's closed-loop ``(A, H, C)`` in per-vehicle
``[s~, v~]`` order, the scheme updates the velocity rows from the old state,
``v_{k+1} = v_k + dt (A_v x_k + H_v u_k)``, and then the gap rows from the *new* velocities
(its own and its predecessor's), ``s_{k+1} = s_k + dt (A_s [s_k, v_{k+1}] + H_s u_{k+1})``.
In the z-domain that is ``X = (P(z))^-1 R(z) U`` with ``P(z) = (z - 1) I - dt (A o Z)``,
where ``Z`` holds ``z`` in the (gap row, velocity column) entries and 1 elsewhere, and
``R(z) = dt (H o z_s)`` (``z`` on the gap rows). At ``z = exp(j w dt)`` this gives
:func:`semi_implicit_euler_response`; it tends to ``C (j w I - A)^-1 H`` as ``dt -> 0``.

Per vehicle the two responses differ by ``O(w dt)`` in magnitude, which compounds along
the string: over 50 OVM HDVs at 0.3 rad/s and ``dt = 0.1`` s the discrete amplification is
about 10 % below the continuous one (see ``docs/simulation.md``). That gap is the
discretization, not a simulator error: the discrete prediction matches the default scheme.

**Delays.** With the setup's delays each sub-system is ``sum_k A_k x(t - tau_k) + H_k u(t - tau_k)``
(:mod:`symplatoon.traffic.delays`); the scheme reads the delayed terms ``tau_k / dt = m + f`` samples
back (linearly interpolated when ``f > 0``, as the simulator does), which in the z-domain is the
factor ``z^-m ((1 - f) + f z^-1)`` (:func:`delayed_euler_response`). The time-domain recursion
:func:`linear_euler_trajectories` gives the same discrete system sample by sample, for any head
signal: the simulator matches it to ~1e-7 of a 1e-5 m/s perturbation.

**Per-vehicle drivers.** With ``hdv_parameters`` (arrays of shape ``(N,)``, as
:meth:`Simulator.run <symplatoon.simulation.engine.Simulator.run>` takes them) every
sub-system is built from its own HDVs' linearizations
(:func:`symplatoon.criterion.realization.segment_models`; with delays, the same per-member plants with
the delay rule of :mod:`symplatoon.traffic.delays`), the CAVs and gains nominal.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from .._validation import real
from ..errors import ParameterError
from ..traffic.composition import Decomposition
from ..setup import TrafficSetup

__all__ = ["delayed_euler_response", "discrete_string_response", "linear_euler_trajectories", "predicted_amplification",
           "semi_implicit_euler_response"]


def semi_implicit_euler_response(A: ArrayLike, H: ArrayLike, C: ArrayLike, omega: ArrayLike,
                                 dt: float) -> NDArray[np.complex128]:
    """Frequency response of one sub-system as integrated by semi-implicit Euler with step ``dt``.

    States must be per-vehicle ``[s~, v~]`` pairs (gap rows even, velocity rows odd).

    Examples
    --------
    >>> A = np.array([[0.0, -1.0], [0.3 * np.pi, -1.5]]); H = np.array([[1.0], [0.9]])
    >>> C = np.array([[0.0, 1.0]])
    >>> g = semi_implicit_euler_response(A, H, C, [0.0, 0.3], 1e-6)
    >>> from symplatoon.linear.state_space import frequency_response
    >>> bool(np.allclose(g, frequency_response(A, H, C, [0.0, 0.3]), rtol=1e-5))
    True
    """
    return delayed_euler_response([(0.0, A, H)], C, omega, dt)


def _shift(delay: float, dt: float) -> tuple[int, float]:
    """``delay / dt = m + f``: the delayed sample ``k - m`` weighted ``1 - f`` and ``k - m - 1`` weighted ``f``."""
    steps = delay / dt
    if abs(steps - round(steps)) <= 1e-9 * max(1.0, steps):
        return int(round(steps)), 0.0
    m = int(np.floor(steps))
    return m, steps - m


def delayed_euler_response(terms: Sequence[tuple[float, ArrayLike, ArrayLike]], C: ArrayLike, omega: ArrayLike,
                           dt: float) -> NDArray[np.complex128]:
    """Frequency response of ``dx/dt = sum_k A_k x(t - tau_k) + H_k u(t - tau_k)`` under semi-implicit Euler.

    The delays are sample shifts: ``e^{-s tau}`` becomes ``z^-m ((1 - f) + f z^-1)`` with
    ``tau / dt = m + f`` (a pure shift ``z^-m`` when ``dt`` divides ``tau``; otherwise the
    linear interpolation between samples that the simulator uses). The kinematic (gap) rows,
    undelayed, use the new velocities as in :func:`semi_implicit_euler_response`.

    Examples
    --------
    A delay of three steps is the factor ``z^-3`` on the law's rows; at ``omega = 0`` the DC gain stays 1:

    >>> from symplatoon.linear.delayed import DelayedStateSpace
    >>> from symplatoon.models import ovm
    >>> from symplatoon.traffic.responses import delayed_car_following
    >>> G = delayed_car_following(ovm().linearize(15.0), 0.3)
    >>> g = delayed_euler_response(G.terms, G.C, [0.0, 0.3], 0.1)
    >>> round(float(abs(g[0])), 12), bool(abs(delayed_euler_response(G.terms, G.C, [0.3], 1e-4)[0]
    ...                                       - G.frequency_response([0.3])[0]) < 1e-3)
    (1.0, True)
    """
    terms = [(real("delay", d, low=0.0), np.asarray(A, dtype=float), np.asarray(H, dtype=float)) for d, A, H in terms]
    n = terms[0][1].shape[0]
    if n % 2 or any(A.shape != (n, n) for _, A, _ in terms):
        raise ParameterError(f"every A_k must be square with an even number of states; got "
                             f"{[A.shape for _, A, _ in terms]}")
    C = np.asarray(C, dtype=float).reshape(n)
    dt = real("dt", dt, low=0.0, low_open=True)
    omega = np.atleast_1d(np.asarray(omega, dtype=float))
    z = np.exp(1j * omega * dt)[:, None, None]
    gap_rows = (np.arange(n) % 2 == 0)
    scaled = gap_rows[:, None] & ~gap_rows[None, :]
    pencil = (z - 1.0) * np.eye(n)
    rhs = np.zeros((omega.size, n, 1), dtype=complex)
    for delay, A, H in terms:
        m, f = _shift(delay, dt)
        factor = z ** -m * ((1.0 - f) + f / z) if delay else 1.0
        pencil = pencil - dt * factor * np.where(scaled, z * A, A)
        rhs = rhs + dt * factor * np.where(gap_rows, z[:, :, 0] * H.reshape(n), H.reshape(n))[:, :, None]
    return np.linalg.solve(pencil, rhs)[:, :, 0] @ C


def _model_terms(model: object) -> tuple[list[tuple[float, NDArray[np.float64], NDArray[np.float64]]], NDArray[np.float64]]:
    """``(terms, C)`` of a sub-system model, delayed or not."""
    terms = getattr(model, "terms", None)
    if terms is None:
        terms = [(0.0, model.A, model.H)]  # type: ignore[attr-defined]
    return [(d, np.asarray(A, dtype=float), np.asarray(H, dtype=float).reshape(-1)) for d, A, H in terms], \
        np.asarray(model.C, dtype=float).reshape(-1)  # type: ignore[attr-defined]


def _segment_models(decomposition: Decomposition, setup: TrafficSetup,
                    hdv_parameters: Mapping[str, ArrayLike] | None) -> list[Any]:
    """The linear model of every sub-system of the realization, front to back (per-vehicle drivers optional)."""
    from ..criterion.spectra import subsystem_model

    if hdv_parameters is None:
        return [subsystem_model(setup, key) for _, key in decomposition.subsystems()]
    from ..criterion.realization import segment_models

    return list(segment_models(decomposition, setup, hdv_parameters).values())  # delayed when the setup has delays


def _delayed(history: NDArray[np.float64], k: int, m: int, f: float) -> NDArray[np.float64]:
    """``(1 - f) x_{k-m} + f x_{k-m-1}`` of a history indexed from sample 0 (zero before it)."""
    def sample(j: int) -> NDArray[np.float64]:
        return history[j] if j >= 0 else np.zeros_like(history[0])

    return sample(k - m) if not f else (1.0 - f) * sample(k - m) + f * sample(k - m - 1)


def linear_euler_trajectories(decomposition: Decomposition, head_deviation: ArrayLike, dt: float,
                              setup: TrafficSetup | None = None, *,
                              hdv_parameters: Mapping[str, ArrayLike] | None = None,
                              ) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """Gap and velocity deviations of the linearized (delayed) string under semi-implicit Euler, step by step.

    A time-domain recursion independent of the simulator: each sub-system of the realization
    (front to back, :meth:`~symplatoon.traffic.composition.Decomposition.subsystems`) is the linear model
    of the linear branch (:func:`symplatoon.criterion.spectra.subsystem_model`, delayed when the setup has
    delays), driven by the velocity deviation of the vehicle ahead of it, with
    ``v_{k+1} = v_k + dt sum_j (A_j x + H_j u)(k - tau_j / dt)`` on the velocity rows (a delay
    between samples interpolated linearly), then the undelayed gap rows from the new velocities.
    Zero deviation before t = 0. ``hdv_parameters``: per-vehicle HDV parameters (module docs);
    the deviations are then from each vehicle's own equilibrium.

    Parameters
    ----------
    decomposition : Decomposition
    head_deviation : array_like, shape (K + 1,)
        ``v_0(t_k) - v*`` of the head vehicle.
    dt : float
    setup : TrafficSetup, optional
    hdv_parameters : mapping, optional
        Name -> array of shape ``(N,)``.

    Returns
    -------
    gaps : ndarray, shape (K + 1, N)
        ``s_i - s*`` of the followers.
    velocities : ndarray, shape (K + 1, N + 1)
        ``v_i - v*``, head in column 0.

    Examples
    --------
    A step of 1 cm/s of the head reaches the last of three HDVs, which ends 1 cm/s faster:

    >>> from symplatoon import Topology, decompose
    >>> gaps, velocities = linear_euler_trajectories(decompose([0, 0, 0], Topology.cacc()), np.full(3001, 0.01), 0.1)
    >>> velocities.shape, round(float(velocities[-1, -1]), 6)
    ((3001, 4), 0.01)
    """
    setup = TrafficSetup() if setup is None else setup
    dt = real("dt", dt, low=0.0, low_open=True)
    u = np.asarray(head_deviation, dtype=float)
    if u.ndim != 1 or u.size < 1:
        raise ParameterError(f"head_deviation must have shape (K + 1,); got {u.shape}")
    samples = u.size
    gaps, velocities = [], [u]
    for model in _segment_models(decomposition, setup, hdv_parameters):
        terms, C = _model_terms(model)
        n = C.size
        velocity = np.arange(n) % 2 == 1
        kinematics = sum(A for _, A, _ in terms)[~velocity], sum(H for _, _, H in terms)[~velocity]
        shifts = [_shift(d, dt) for d, _, _ in terms]
        x = np.zeros((samples, n))
        for k in range(samples - 1):
            rate = np.zeros(n)
            for (_, A, H), (m, f) in zip(terms, shifts):
                rate += A @ _delayed(x, k, m, f) + H * _delayed(u, k, m, f)
            x[k + 1, velocity] = x[k, velocity] + dt * rate[velocity]
            moved = np.where(velocity, x[k + 1], x[k])  # gap rows read the new velocities
            x[k + 1, ~velocity] = x[k, ~velocity] + dt * (kinematics[0] @ moved + kinematics[1] * u[k + 1])
        gaps.append(x[:, ~velocity])
        velocities.append(x[:, velocity])
        u = x @ C
    return np.concatenate(gaps, axis=1), np.column_stack(velocities)


def discrete_string_response(decomposition: Decomposition, omega: ArrayLike, dt: float,
                             setup: TrafficSetup | None = None, *,
                             hdv_parameters: Mapping[str, ArrayLike] | None = None) -> NDArray[np.complex128]:
    """Head-to-tail response of one realization under semi-implicit Euler (product over its sub-systems).

    ``hdv_parameters``: per-vehicle HDV parameters (module docs).

    Examples
    --------
    >>> from symplatoon import Topology, decompose
    >>> d = decompose([0] * 50, Topology.cacc())
    >>> g = discrete_string_response(d, [0.3], 0.1)
    >>> round(float(abs(g[0])), 3)
    2.086
    """
    from ..criterion.spectra import subsystem_model

    setup = TrafficSetup() if setup is None else setup
    response = np.ones(np.atleast_1d(omega).size, dtype=complex)
    if hdv_parameters is not None:
        for model in _segment_models(decomposition, setup, hdv_parameters):
            response *= delayed_euler_response(*_model_terms(model), omega, dt)
        return response
    for key, count in decomposition.counts().items():
        if count:
            terms, C = _model_terms(subsystem_model(setup, key))
            response *= delayed_euler_response(terms, C, omega, dt) ** count
    return response


def predicted_amplification(decomposition: Decomposition, omega: float, *, dt: float | None = None,
                            setup: TrafficSetup | None = None,
                            hdv_parameters: Mapping[str, ArrayLike] | None = None) -> float:
    """``|v~_N / v~_0|`` at frequency ``omega``: continuous (``dt=None``) or as the default scheme integrates it.

    ``hdv_parameters``: per-vehicle HDV parameters (module docs).

    Examples
    --------
    >>> from symplatoon import Topology, decompose
    >>> d = decompose([0] * 50, Topology.cacc())
    >>> continuous = predicted_amplification(d, 0.3)
    >>> discrete = predicted_amplification(d, 0.3, dt=0.1)
    >>> round(continuous, 3), round(1 - discrete / continuous, 2)
    (2.328, 0.1)
    """
    from ..criterion.realization import string_frequency_response

    omega = real("omega", omega, low=0.0)
    if dt is None and hdv_parameters is not None:
        models = _segment_models(decomposition, TrafficSetup() if setup is None else setup, hdv_parameters)
        return float(abs(np.prod([model.frequency_response([omega])[0] for model in models])))
    if dt is None:
        return float(abs(string_frequency_response(decomposition, [omega], setup)[0]))
    return float(abs(discrete_string_response(decomposition, [omega], dt, setup, hdv_parameters=hdv_parameters)[0]))
