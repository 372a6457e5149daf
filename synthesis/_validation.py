"""The one validator for matrices entering :mod:`synthesis`."""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike, NDArray

from .errors import DimensionError


def as_matrix(
    value: ArrayLike,
    name: str,
    *,
    rows: int | None = None,
    cols: int | None = None,
    square: bool = False,
) -> NDArray[np.float64]:
    """Return ``value`` as a finite 2-D float array, or raise :class:`DimensionError`.

    Scalars become 1 x 1 and 1-D arrays become one row. The message names the
    matrix, the expected and the actual shape.
    """
    try:
        array = np.array(value, dtype=float)
    except (TypeError, ValueError) as exc:
        raise DimensionError(f"matrix {name} must be numeric; got {value!r}") from exc
    if array.ndim == 0:
        array = array.reshape(1, 1)
    elif array.ndim == 1:
        array = array.reshape(1, -1)
    elif array.ndim > 2:
        raise DimensionError(f"matrix {name} must be 2-D; got shape {array.shape}")
    if square and array.shape[0] != array.shape[1]:
        raise DimensionError(f"matrix {name} must be square; got shape {array.shape}")
    expected = (rows if rows is not None else array.shape[0], cols if cols is not None else array.shape[1])
    if array.shape != expected:
        raise DimensionError(
            f"matrix {name} has the wrong shape; expected {expected}, got {array.shape}"
        )
    if not np.all(np.isfinite(array)):
        raise DimensionError(f"matrix {name} has non-finite entries")
    return array


def is_hurwitz(matrix: NDArray[np.float64], margin: float = 0.0) -> bool:
    """True when every eigenvalue of ``matrix`` has real part below ``-margin``."""
    return bool(np.all(np.linalg.eigvals(matrix).real < -margin))
