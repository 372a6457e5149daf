"""Progress bars on stderr for long studies (tqdm, the field's convention), off unless asked for.

A study that runs for seconds to minutes (a region map, a robust search, an optimization, a
split table, a critical-delay scan) takes ``progress: bool = False`` and wraps its outer loop
in :func:`progress_bar`. The bar goes to stderr, so stdout (and JSON on it) stays clean; the
command line turns it on unless ``--no-progress`` is given. With ``enabled=False`` nothing is
imported and nothing printed.

Examples
--------
>>> with progress_bar(3, "points", enabled=False) as tick:
...     for _ in range(3):
...         tick(1)
"""

from __future__ import annotations

import sys
from collections.abc import Callable, Iterator
from contextlib import contextmanager

__all__ = ["progress_bar"]


def _ignore(n: int = 1) -> None:
    """The tick of a disabled bar."""


@contextmanager
def progress_bar(total: float | None, description: str, *, enabled: bool,
                 unit: str = "it") -> Iterator[Callable[[int], None]]:
    """A tqdm bar on stderr with rate and time left; yields ``tick(n)`` that advances it by ``n``.

    Parameters
    ----------
    total : float or None
        The number of units the work has (None: unknown, rate only).
    description : str
        What is being counted, shown before the bar.
    enabled : bool
        False: no bar, ``tick`` does nothing (the library default).
    unit : str
        The unit's name (``"pt"``, ``"rate"``, ...).

    Examples
    --------
    >>> import contextlib, io
    >>> err = io.StringIO()
    >>> with contextlib.redirect_stderr(err), progress_bar(2, "splits", enabled=True, unit="split") as tick:
    ...     tick(2)
    >>> err.getvalue().split("|")[2].split()[0]  # drawn on stderr: count, elapsed, time left, rate
    '0/2'
    """
    if not enabled:
        yield _ignore
        return
    from tqdm import tqdm

    with tqdm(total=total, desc=description, unit=unit, file=sys.stderr, leave=False, dynamic_ncols=True,
              mininterval=0.5) as bar:
        yield bar.update
