"""Output of the sub-commands: JSON on stdout, progress on stderr, output paths checked before any work.

Only the standard library is imported here at module level.
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import tempfile
from pathlib import Path
from typing import Any

from ..errors import ParameterError


def print_json(payload: Any) -> None:
    """One JSON object on stdout (NaN is not JSON: callers pass None instead)."""
    print(json.dumps(payload, indent=2, allow_nan=False))


def add_progress_argument(parser: argparse.ArgumentParser) -> None:
    """``--no-progress``: silence the progress bar of a long study (it goes to stderr; stdout stays clean)."""
    parser.add_argument("--no-progress", action="store_true",
                        help="do not draw the progress bar on stderr (rate and time left of the long work)")


def progress(message: str) -> None:
    """Report a stage of long work: one line ``symplatoon: message`` on stderr (stdout keeps the results).

    Examples
    --------
    >>> import contextlib, io
    >>> err = io.StringIO()
    >>> with contextlib.redirect_stderr(err):
    ...     progress("analyzing platoons 2..40")
    >>> err.getvalue()
    'symplatoon: analyzing platoons 2..40\\n'
    """
    print(f"symplatoon: {message}", file=sys.stderr, flush=True)


def _raw(path: str | os.PathLike[str], option: str, kind: str) -> str:
    text = os.fspath(path)
    if not isinstance(text, str) or not text.strip():
        raise ParameterError(f"{option} must name a {kind}; got {text!r}")
    return text


def _probe(folder: Path, option: str, path: str) -> None:
    """Fail unless an entry can be created in the existing folder ``folder`` (leaves nothing behind).

    ``os.access`` alone is not enough: it says yes to root everywhere, even in /proc.
    """
    if not os.access(folder, os.W_OK | os.X_OK):
        raise ParameterError(f"{option} {path}: cannot create files in {folder} (permission denied)")
    try:
        probe = tempfile.mkdtemp(prefix=".symplatoon-probe-", dir=folder)
    except OSError as exc:
        raise ParameterError(f"{option} {path}: cannot create files in {folder} ({exc.strerror})") from None
    os.rmdir(probe)


def _existing_parent(target: Path, option: str, path: str) -> Path:
    if target.is_symlink():  # and it does not exist: a dangling link
        raise ParameterError(f"{option} {path}: is a link to the missing {os.readlink(target)}")
    parent = target.parent
    if not parent.exists():
        raise ParameterError(f"{option} {path}: the parent folder {parent} does not exist")
    if not parent.is_dir():
        raise ParameterError(f"{option} {path}: {parent} is not a folder")
    return parent


def output_directory(path: str | os.PathLike[str], option: str) -> Path:
    """Check an output folder before any work starts and return it; creates nothing.

    ``path`` is accepted if it is an existing folder we can write into, or if it does not exist
    and its parent is an existing folder we can write into (the command creates the folder
    itself, but never its missing parents: a mistyped parent is an error, not a new tree).
    Anything else raises :class:`ParameterError` naming ``option``: the empty string, an
    existing file, a missing parent, a parent that is a file, an unwritable location.

    Examples
    --------
    >>> import pathlib, tempfile
    >>> base = pathlib.Path(tempfile.mkdtemp())
    >>> output_directory(base / "results", "--out") == base / "results"
    True
    >>> (base / "results").exists()
    False
    >>> output_directory("", "--out")
    Traceback (most recent call last):
    ...
    symplatoon.errors.ParameterError: --out must name a folder; got ''
    """
    text = _raw(path, option, "folder")
    target = Path(text)
    if target.exists():
        if not target.is_dir():
            raise ParameterError(f"{option} must be a folder; got the file {target}")
        _probe(target, option, text)
        return target
    _probe(_existing_parent(target, option, text), option, text)
    return target


def output_file(path: str | os.PathLike[str], option: str) -> Path:
    """Check an output file before any work starts and return it; creates nothing.

    ``path`` is accepted if its parent is an existing folder we can write into and ``path``
    itself is either absent or an existing regular file we may overwrite (or append to).
    Anything else raises :class:`ParameterError` naming ``option``: the empty string, a name
    ending in a path separator, an existing folder, a missing parent, a parent that is a file,
    an unwritable location. Pass the option's raw string: ``argparse``'s ``type=Path`` turns
    ``""`` into ``"."``.

    Examples
    --------
    >>> import pathlib, tempfile
    >>> base = pathlib.Path(tempfile.mkdtemp())
    >>> output_file(base / "sweep.csv", "--out").name
    'sweep.csv'
    >>> output_file(base, "--out")  # doctest: +ELLIPSIS
    Traceback (most recent call last):
    ...
    symplatoon.errors.ParameterError: --out must be a file; got the folder ...
    """
    text = _raw(path, option, "file")
    if text.endswith(("/", os.sep)):
        raise ParameterError(f"{option} must name a file; got the folder name {text!r}")
    target = Path(text)
    if target.is_dir():
        raise ParameterError(f"{option} must be a file; got the folder {target}")
    if target.exists():
        if not target.is_file():
            raise ParameterError(f"{option} must be a regular file; got {target}")
        if not os.access(target, os.W_OK):
            raise ParameterError(f"{option} {text}: cannot write to {target} (permission denied)")
    _probe(_existing_parent(target, option, text), option, text)
    return target
