"""Write files through a temporary sibling and a rename, so none is ever left half-written."""

from __future__ import annotations

import os
import tempfile
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import Any

__all__ = ["atomic_path", "atomic_write_text", "save_figure"]


@contextmanager
def atomic_path(path: Path) -> Iterator[Path]:
    """Yield a temporary path next to ``path``; on success it replaces ``path``, on error it is removed.

    Examples
    --------
    >>> import tempfile, pathlib
    >>> target = pathlib.Path(tempfile.mkdtemp()) / "a.txt"
    >>> with atomic_path(target) as tmp:
    ...     _ = tmp.write_text("done")
    >>> target.read_text()
    'done'
    """
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    handle, name = tempfile.mkstemp(dir=path.parent, prefix=f".{path.stem}.", suffix=path.suffix)
    os.close(handle)
    temporary = Path(name)
    os.chmod(temporary, 0o644)  # mkstemp creates 0600; give the result the usual permissions
    try:
        yield temporary
        os.replace(temporary, path)
    finally:
        temporary.unlink(missing_ok=True)


def atomic_write_text(path: Path, text: str) -> Path:
    """Write ``text`` (UTF-8) to ``path`` through :func:`atomic_path`; returns ``path``."""
    with atomic_path(Path(path)) as temporary:
        temporary.write_text(text, encoding="utf-8")
    return Path(path)


def save_figure(figure: Any, path: Path, dpi: int = 120, **savefig: Any) -> Path:
    """Save a matplotlib figure to ``path`` through :func:`atomic_path`, close it, return ``path``.

    Examples
    --------
    >>> import tempfile, pathlib
    >>> import matplotlib
    >>> matplotlib.use("Agg")
    >>> import matplotlib.pyplot as plt
    >>> figure = plt.figure()
    >>> path = save_figure(figure, pathlib.Path(tempfile.mkdtemp()) / "f.png")
    >>> path.read_bytes()[:4], plt.fignum_exists(figure.number)  # written, and closed
    (b'\x89PNG', False)
    """
    import matplotlib.pyplot as plt

    with atomic_path(Path(path)) as temporary:
        figure.savefig(temporary, dpi=dpi, **savefig)
    plt.close(figure)
    return Path(path)
