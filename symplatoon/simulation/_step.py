"""The largest time step at which the simulator's integrators are stable for the linearized dynamics.

Around the equilibrium the string is a cascade of sub-systems (independent HDVs, independent
CAVs, platoons), each driven only by the vehicle ahead of it, so its one-step map is block
lower-triangular and its spectrum the union of the sub-systems' (inside a platoon, the HDVs
ahead of the CAV look only ahead too: their blocks are the independent HDV's, and only the CAV
with the HDVs behind it forms a new block). A sub-system ``x' = A x`` in the simulator's layout
``[s~_1, v~_1, s~_2, v~_2, ...]`` (``s~' = D v~``, ``v~' = F s~ + G v~``, its predecessor's
velocity set to 0) advances by

- ``"euler"``, the semi-implicit scheme ``v+ = v + dt (F s + G v)``, ``s+ = s + dt D v+``:
  ``M = [[I + dt^2 D F, dt D (I + dt G)], [dt F, I + dt G]]`` in ``(s~, v~)`` order;
- ``"rk4"``: ``M = R(dt A)``, ``R(z) = 1 + z + z^2/2 + z^3/6 + z^4/24``.

A step is stable when the spectral radius of ``M`` is at most 1 (to :data:`RADIUS_SLACK`) for
every sub-system whose continuous dynamics are asymptotically stable (an unstable sub-system
diverges at any step, and is the analysis's business, not the integrator's). Accelerations are
clipped and velocities kept >= 0 in the simulator; those nonlinearities act only far from the
equilibrium, where this linear test says nothing.

Examples
--------
One OVM HDV of Table I (``alpha1 = 0.3 pi``, ``alpha2 = 1.5``): semi-implicit Euler is stable
iff ``dt^2 alpha1 + 2 dt alpha2 < 4`` (Jury's test on ``M``), i.e. ``dt < 1.0117`` s:

>>> import numpy as np
>>> A = np.array([[0.0, -1.0], [0.3 * np.pi, -1.5]])
>>> round(largest_stable_step(A, "euler", 10.0), 4)
1.0117
>>> largest_stable_step(A, "euler", 0.1) is None  # 0.1 s is stable: nothing to report
True
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

__all__ = ["RADIUS_SLACK", "largest_stable_step", "spectral_radius", "step_matrix"]

#: A step counts as stable while the spectral radius of its map is at most ``1 + RADIUS_SLACK``:
#: room for the rounding of the eigenvalues of a well-conditioned map (1e-12 relative) and for
#: a mode within 1e-9 of marginal, which grows by less than 1e-5 over 10^4 steps.
RADIUS_SLACK = 1e-9
#: Bisection steps of :func:`largest_stable_step` (the limit to about 2^-40 of the given step).
_BISECTIONS = 40


def step_matrix(A: NDArray[np.float64], dt: float, integrator: str) -> NDArray[np.float64]:
    """The one-step map of ``integrator`` for ``x' = A x`` in the layout ``[s~_1, v~_1, ...]`` (module docs).

    Examples
    --------
    >>> import numpy as np
    >>> A = np.array([[0.0, -1.0], [0.5, -1.0]])
    >>> step_matrix(A, 0.1, "euler").round(6).tolist()  # (s~, v~) order: v+ first, then s+ with v+
    [[0.995, -0.09], [0.05, 0.9]]
    """
    n = A.shape[0]
    if integrator == "rk4":
        z = dt * A
        term, result = np.eye(n), np.eye(n)
        for k in range(1, 5):
            term = term @ z / k
            result = result + term
        return result
    s, v = np.arange(0, n, 2), np.arange(1, n, 2)
    D, F, G = A[np.ix_(s, v)], A[np.ix_(v, s)], A[np.ix_(v, v)]
    velocity = np.hstack([dt * F, np.eye(v.size) + dt * G])  # v+ from (s, v)
    gap = np.hstack([np.eye(s.size), np.zeros((s.size, v.size))]) + dt * D @ velocity  # s+ = s + dt D v+
    M = np.empty((n, n))
    M[np.ix_(s, np.r_[s, v])] = gap
    M[np.ix_(v, np.r_[s, v])] = velocity
    return M


def spectral_radius(A: NDArray[np.float64], dt: float, integrator: str) -> float:
    """``max |eig(M)|`` of the one-step map :func:`step_matrix`."""
    return float(np.max(np.abs(np.linalg.eigvals(step_matrix(A, dt, integrator)))))


def largest_stable_step(A: NDArray[np.float64], integrator: str, dt: float) -> float | None:
    """None if ``dt`` is a stable step for ``x' = A x``; else a stable step below ``dt`` at the stability limit.

    ``A`` must be Hurwitz (every step small enough is then stable). The limit is bisected
    between 0 and ``dt``, always keeping a stable lower end, so the value returned is stable.
    """
    if spectral_radius(A, dt, integrator) <= 1.0 + RADIUS_SLACK:
        return None
    low, high = 0.0, dt
    for _ in range(_BISECTIONS):
        middle = 0.5 * (low + high)
        if spectral_radius(A, middle, integrator) <= 1.0 + RADIUS_SLACK:
            low = middle
        else:
            high = middle
    return low


def tightest_step(blocks: list[tuple[str, NDArray[np.float64], float]], integrator: str,
                  dt: float) -> tuple[float, str] | None:
    """The smallest :func:`largest_stable_step` over the ``(what, A, abscissa)`` blocks whose continuous dynamics
    are stable (``abscissa < 0``; an unstable block grows whatever the step), with its ``what``; None if no block
    limits ``dt``."""
    limits = []
    for what, A, abscissa in blocks:
        if abscissa >= 0.0:
            continue
        limit = largest_stable_step(A, integrator, dt)
        if limit is not None:
            limits.append((limit, what))
    return min(limits) if limits else None
