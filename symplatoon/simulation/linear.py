"""Linear predictions of the simulator's small-perturbation response, continuous and discrete.

For a small sinusoidal head perturbation the simulated steady-state amplitude of the last
vehicle divided by the head's is ``|G(j w)|`` for the continuous dynamics, the product of the
realisation's sub-system transfer functions (:func:`symplatoon.realisation.string_frequency_response`).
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
discretisation, not a simulator error: the discrete prediction matches the default scheme.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike, NDArray

from .._validation import real
from ..errors import ParameterError
from ..composition import Decomposition
from ..setup import TrafficSetup

__all__ = ["semi_implicit_euler_response", "discrete_string_response", "predicted_amplification"]


def semi_implicit_euler_response(A: ArrayLike, H: ArrayLike, C: ArrayLike, omega: ArrayLike,
                                 dt: float) -> NDArray[np.complex128]:
    """Frequency response of one sub-system as integrated by semi-implicit Euler with step ``dt``.

    States must be per-vehicle ``[s~, v~]`` pairs (gap rows even, velocity rows odd).

    Examples
    --------
    >>> A = np.array([[0.0, -1.0], [0.3 * np.pi, -1.5]]); H = np.array([[1.0], [0.9]])
    >>> C = np.array([[0.0, 1.0]])
    >>> g = semi_implicit_euler_response(A, H, C, [0.0, 0.3], 1e-6)
    >>> from symplatoon.transfer import frequency_response
    >>> bool(np.allclose(g, frequency_response(A, H, C, [0.0, 0.3]), rtol=1e-5))
    True
    """
    A = np.asarray(A, dtype=float)
    n = A.shape[0]
    if A.shape != (n, n) or n % 2:
        raise ParameterError(f"A must be square with an even number of states; got shape {A.shape}")
    H = np.asarray(H, dtype=float).reshape(n)
    C = np.asarray(C, dtype=float).reshape(n)
    dt = real("dt", dt, low=0.0, low_open=True)
    omega = np.atleast_1d(np.asarray(omega, dtype=float))
    z = np.exp(1j * omega * dt)[:, None, None]
    gap_rows = (np.arange(n) % 2 == 0)
    scaled = gap_rows[:, None] & ~gap_rows[None, :]
    pencil = (z - 1.0) * np.eye(n) - dt * np.where(scaled, z * A, A)
    rhs = dt * np.where(gap_rows, z[:, :, 0] * H, H)[:, :, None]
    return np.linalg.solve(pencil, rhs)[:, :, 0] @ C


def discrete_string_response(decomposition: Decomposition, omega: ArrayLike, dt: float,
                             setup: TrafficSetup | None = None) -> NDArray[np.complex128]:
    """Head-to-tail response of one realisation under semi-implicit Euler (product over its sub-systems).

    Examples
    --------
    >>> from symplatoon import Topology, decompose
    >>> d = decompose([0] * 50, Topology.cacc())
    >>> g = discrete_string_response(d, [0.3], 0.1)
    >>> round(float(abs(g[0])), 3)
    2.086
    """
    from ..spectra import subsystem_model  # the linear branch, imported only when a prediction is asked for

    setup = TrafficSetup() if setup is None else setup
    response = np.ones(np.atleast_1d(omega).size, dtype=complex)
    for key, count in decomposition.counts().items():
        if count:
            model = subsystem_model(setup, key)
            response *= semi_implicit_euler_response(model.A, model.H, model.C, omega, dt) ** count
    return response


def predicted_amplification(decomposition: Decomposition, omega: float, *, dt: float | None = None,
                            setup: TrafficSetup | None = None) -> float:
    """``|v~_N / v~_0|`` at frequency ``omega``: continuous (``dt=None``) or as the default scheme integrates it.

    Examples
    --------
    >>> from symplatoon import Topology, decompose
    >>> d = decompose([0] * 50, Topology.cacc())
    >>> continuous = predicted_amplification(d, 0.3)
    >>> discrete = predicted_amplification(d, 0.3, dt=0.1)
    >>> round(continuous, 3), round(1 - discrete / continuous, 2)
    (2.328, 0.1)
    """
    from ..realisation import string_frequency_response

    omega = real("omega", omega, low=0.0)
    if dt is None:
        return float(abs(string_frequency_response(decomposition, [omega], setup)[0]))
    return float(abs(discrete_string_response(decomposition, [omega], dt, setup)[0]))
