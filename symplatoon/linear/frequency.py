"""Frequency grids of the responses, rad/s."""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike, NDArray

from ..errors import ParameterError

__all__ = ["check_omega"]


def check_omega(omega: ArrayLike) -> NDArray[np.float64]:
    """``omega`` as a 1-D float array of finite, non-negative frequencies (rad/s).

    Examples
    --------
    >>> check_omega(0.5).tolist()
    [0.5]
    >>> check_omega([-1.0])
    Traceback (most recent call last):
    ...
    symplatoon.errors.ParameterError: omega must be a 1-D array of finite, non-negative frequencies (rad/s)
    """
    omega = np.atleast_1d(np.asarray(omega, dtype=float))
    if omega.ndim != 1 or not np.all(np.isfinite(omega)) or np.any(omega < 0):
        raise ParameterError("omega must be a 1-D array of finite, non-negative frequencies (rad/s)")
    return omega
