"""The sweep CSV: its columns, the key of a run, reading a table back and checking it before a resume.

One row per run: the topology's columns, the grid point (penetration, seed), the settings
every run of a sweep shares, then the results (:data:`COLUMNS`). Values are written as
:func:`format_cell` prints them, so a run's key (:func:`run_key`: its inputs, as text) is the
same whether it comes from a :class:`~symplatoon.simulation.sweep.RunTask` or from the file.
:func:`read_rows` reads the complete rows (a torn last line is left out) and refuses a table of
an older format; :func:`prepare` refuses a file holding runs of another sweep and rewrites a torn
file atomically before the sweep appends to it.
"""

from __future__ import annotations

import csv
import io
import json
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

from ..errors import ParameterError
from ..traffic.topology import TOPOLOGY_COLUMNS, Topology

__all__ = ["COLUMNS", "DELAY_AXES", "DELAY_SETTINGS", "DRIVER_SETTINGS", "KEY", "SETTINGS", "csv_line", "differences",
           "format_cell", "format_lists", "prepare", "read_rows", "run_key", "topology_key"]

#: The inputs every run of a sweep shares, as CSV columns.
SETTINGS = ("n_vehicles", "duration", "dt", "integrator", "hdv", "hdv_params", "cav_params", "v_eq", "hdv_delay",
            "cav_delay", "actuation_delay", "hdv_spread", "hdv_values")
#: The delay settings, absent from the tables of older versions.
DELAY_SETTINGS = ("hdv_delay", "cav_delay", "actuation_delay")
#: The delay columns that are grid axes (:attr:`~symplatoon.simulation.sweep.SweepSpec.hdv_delays`,
#: :attr:`~symplatoon.simulation.sweep.SweepSpec.cav_delays`).
DELAY_AXES = ("hdv_delay", "cav_delay")
#: The per-driver HDV parameters (JSON: name -> [low, high], name -> [v1, ...]), absent from older tables.
DRIVER_SETTINGS = ("hdv_spread", "hdv_values")
#: Columns of the sweep CSV, inputs first: the topology, the grid point, the settings, then the results.
COLUMNS = (*TOPOLOGY_COLUMNS, "penetration", "seed", *SETTINGS, "cavs", "sd", "mad", "sd_normalized",
           "mad_normalized", "amplification", "min_gap", "min_time_headway", "collision", "status", "stop_time",
           "seconds")
#: The columns of a run's key: its inputs (the topology, the grid point and the settings).
KEY = COLUMNS[:len(TOPOLOGY_COLUMNS) + 2 + len(SETTINGS)]


def format_lists(table: Mapping[str, Sequence[float]]) -> str:
    """The canonical CSV text of a per-driver setting: JSON, names sorted, values as floats."""
    return json.dumps({name: [float(x) for x in table[name]] for name in sorted(table)})


def run_key(row: dict[str, Any]) -> tuple[str, ...]:
    """The key of a run (its :data:`KEY` columns, as CSV text): the same for a task's run and its row in the file."""
    return tuple(format_cell(row[name]) for name in KEY)


def format_cell(value: Any) -> str:
    """A value as the CSV writes it (floats by ``repr``, so a resumed key matches exactly)."""
    if isinstance(value, bool):
        return str(value)
    if isinstance(value, float):
        return repr(value)
    return str(value)


def topology_key(row: Mapping[str, Any]) -> tuple[str, ...]:
    """A topology's columns (:data:`~symplatoon.traffic.topology.TOPOLOGY_COLUMNS`) as CSV text."""
    return tuple(format_cell(row[name]) for name in TOPOLOGY_COLUMNS)


def _topology_shown(row: Mapping[str, str]) -> str:
    """A file row's topology as its label, or its raw columns when they name no topology."""
    try:
        return Topology.from_dict(row).label
    except (ParameterError, ValueError):
        return ", ".join(f"{name}={row[name]}" for name in TOPOLOGY_COLUMNS)


def read_rows(path: Path) -> list[dict[str, str]]:
    """The complete rows of a sweep CSV (a torn or malformed last line is left out).

    Values are the strings of the file; a missing file has no rows.

    Examples
    --------
    >>> import tempfile, pathlib
    >>> from concurrent.futures import ThreadPoolExecutor
    >>> from symplatoon.simulation.sweep import SweepSpec, run_sweep
    >>> from symplatoon.traffic.topology import Topology
    >>> path = pathlib.Path(tempfile.mkdtemp()) / "sweep.csv"
    >>> read_rows(path)
    []
    >>> spec = SweepSpec(topologies=(Topology.msl(4),), penetrations=(0.2,), seeds=(0, 1), n_vehicles=10,
    ...                  duration=5.0)
    >>> with ThreadPoolExecutor(1) as pool:
    ...     _ = run_sweep(spec, path, executor=pool)
    >>> rows = read_rows(path)
    >>> len(rows), rows[0]["topology"], rows[0]["behind"], rows[0]["mps"], rows[0]["seed"], rows[0]["status"]
    (2, 'MSL', '3', '4', '0', 'ok')
    >>> with open(path, "a", encoding="utf-8") as handle:  # an interrupted write
    ...     _ = handle.write("MSL,0,3,add,4,0.2")
    >>> len(read_rows(path))
    2

    A table of the older format (a ``strategy`` column, before topologies) is refused:

    >>> old = pathlib.Path(tempfile.mkdtemp()) / "old.csv"
    >>> _ = old.write_text("strategy,mps,penetration,seed\\n")
    >>> read_rows(old)  # doctest: +ELLIPSIS
    Traceback (most recent call last):
    ...
    symplatoon.errors.ParameterError: .../old.csv was written by an older symplatoon (...) and cannot be resumed: write this sweep to a new file (--out)
    """
    path = Path(path)
    if not path.exists():
        return []
    text = path.read_text(encoding="utf-8")
    lines = text.splitlines(keepends=True)
    if not lines:
        return []
    header = lines[0].rstrip("\r\n").split(",")
    if "strategy" in header:
        raise ParameterError(f"{path} was written by an older symplatoon (it has a strategy column; sweep tables "
                             f"now start with {','.join(TOPOLOGY_COLUMNS)}) and cannot be resumed: write this "
                             "sweep to a new file (--out)")
    for missing in (DELAY_SETTINGS + DRIVER_SETTINGS, DELAY_SETTINGS, DRIVER_SETTINGS):
        if header == [c for c in COLUMNS if c not in missing]:
            raise ParameterError(f"{path} was written by an older symplatoon (no {', '.join(missing)} columns) "
                                 "and cannot be resumed: write this sweep to a new file (--out)")
    if header != list(COLUMNS):
        raise ParameterError(f"{path} is not a sweep table: expected the header {','.join(COLUMNS)}")
    rows = []
    for line in lines[1:]:
        if not line.endswith("\n"):
            break
        values = next(csv.reader([line]))
        if len(values) != len(COLUMNS):
            break
        rows.append(dict(zip(COLUMNS, values)))
    return rows


def csv_line(row: dict[str, Any]) -> str:
    """One row as a CSV line (None as an empty cell)."""
    buffer = io.StringIO()
    cells = ["" if row.get(k) is None else format_cell(row[k]) for k in COLUMNS]
    csv.writer(buffer, lineterminator="\n").writerow(cells)
    return buffer.getvalue()


def _shown(values: list[str], limit: int = 5) -> str:
    return ", ".join(values[:limit]) + (f" and {len(values) - limit} more" if len(values) > limit else "")


def differences(settings: Mapping[str, str], grid: Mapping[tuple[str, ...], set[tuple[str, ...]]],
                rows: list[dict[str, str]]) -> list[str]:
    """How the rows of a file disagree with a sweep: other settings, or grid points outside its grid.

    ``settings``: the sweep's shared inputs as CSV text (column -> value); ``grid``: the CSV
    columns of each grid axis -> its values as CSV text.
    """
    found = []
    for column, expected in settings.items():
        other = list(dict.fromkeys(r[column] for r in rows if r[column] != expected))
        if other:
            found.append(f"{column} is {_shown(other)} in the file, {expected} in this sweep")
    for columns, values in grid.items():
        outside = [r for r in rows if tuple(r[c] for c in columns) not in values]
        if columns == TOPOLOGY_COLUMNS:
            shown = [_topology_shown(r) for r in outside]
        else:
            shown = [r[columns[0]] for r in outside]
        if shown:
            found.append(f"{columns[0]} {_shown(list(dict.fromkeys(shown)))} in the file is not in this sweep")
    return found


def prepare(path: Path, settings: Mapping[str, str],
            grid: Mapping[tuple[str, ...], set[tuple[str, ...]]]) -> set[tuple[str, ...]]:
    """Done keys; refuses rows of another sweep (see :func:`differences`); (re)writes the file atomically when it
    is new or torn."""
    from .._files import atomic_write_text

    rows = read_rows(path)
    found = differences(settings, grid, rows)
    if found:
        raise ParameterError(f"{path} holds runs of another sweep ({'; '.join(found)}); resume with the "
                             "settings the file was made with, or write to another file")
    clean = ",".join(COLUMNS) + "\n" + "".join(csv_line(r) for r in rows)
    if not path.exists() or path.read_text(encoding="utf-8") != clean:
        atomic_write_text(path, clean)
    return {run_key(r) for r in rows}
