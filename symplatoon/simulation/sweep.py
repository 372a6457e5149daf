"""Resumable parameter sweeps of the simulator over any ``concurrent.futures.Executor``.

A sweep is the product topology x penetration x HDV delay x CAV delay x seed (a topology is a
:class:`~symplatoon.traffic.topology.Topology`: MPF or MSL at some M, CACC, or any LCC). Runs are
grouped in small tasks (same topology, penetration and delays) that an executor runs anywhere: a
local process pool by default, or a dask.distributed cluster (``Client(address).get_executor()``).
Every finished run becomes one CSV row, appended in one write as soon as its task returns,
so an interrupted sweep loses no finished row; the same call resumes by skipping the runs
whose row is already in the file (a torn last line is dropped and the file rewritten
atomically). A file holding runs of another sweep (other settings, or grid points outside
this sweep's grid) is refused before anything is run, so one file never mixes two
configurations; so is a file of the older format, with a ``strategy`` column. A drawn HDV
driver without an equilibrium is refused before the file is made. The workers of the local
process pool exit when the sweep process dies.

The table's format (columns, run keys, reading and resume checks) is
:mod:`symplatoon.simulation._sweep_csv`; the local process pool is :mod:`symplatoon.simulation._pool`.
"""

from __future__ import annotations

import itertools
import json
import os
import time
from collections.abc import Callable, Mapping, Sequence
from concurrent.futures import Executor, Future, as_completed
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any

from .._validation import PENETRATIONS, integer, penetration, real
from ..errors import ParameterError
from ..traffic.topology import TOPOLOGY_COLUMNS, Topology
from ._pool import local_pool, stop_workers
from ._sweep_csv import (COLUMNS, DELAY_SETTINGS, DRIVER_SETTINGS, csv_line, format_cell, format_lists, prepare,
                         read_rows, run_key, topology_key)

__all__ = ["SweepSpec", "RunTask", "COLUMNS", "run_tasks", "run_sweep", "read_rows"]


@dataclass(frozen=True)
class RunTask:
    """A group of runs sharing every input but the seed (picklable: plain values only; one value per delay).

    Built by :meth:`SweepSpec.tasks` and executed by :func:`run_tasks`.

    Examples
    --------
    >>> import pickle
    >>> spec = SweepSpec(topologies=(Topology.msl(4),), penetrations=(0.2,), seeds=(0, 1, 2), n_vehicles=10)
    >>> task = spec.tasks(chunk=2)[0]
    >>> task.ahead, task.behind, task.cav_law, task.penetration, task.seeds
    (0, 3, 'add', 0.2, (0, 1))
    >>> task.keys()[0]  # the CSV key of the first run: the inputs, formatted as in the file
    ('MSL', '0', '3', 'add', '4', '0.2', '0', '10', '150.0', '0.1', 'euler', 'ovm', '{}', '{}', '15.0', '0.0', '0.0', '0.0', '{}', '{}')
    >>> pickle.loads(pickle.dumps(task)) == task
    True
    """

    ahead: int
    behind: int
    cav_law: str
    penetration: float
    seeds: tuple[int, ...]
    n_vehicles: int
    duration: float
    dt: float
    integrator: str
    hdv: str
    hdv_params: tuple[tuple[str, float], ...]
    cav_params: tuple[tuple[str, float], ...]
    v_eq: float
    hdv_delay: float = 0.0
    cav_delay: float = 0.0
    actuation_delay: float = 0.0
    delay_sampling: str = "interpolate"
    hdv_spread: tuple[tuple[str, tuple[float, ...]], ...] = ()
    hdv_values: tuple[tuple[str, tuple[float, ...]], ...] = ()

    @property
    def topology(self) -> Topology:
        """The task's :class:`~symplatoon.traffic.topology.Topology`."""
        return Topology(self.ahead, self.behind, self.cav_law)  # type: ignore[arg-type]

    def keys(self) -> list[tuple[str, ...]]:
        """The CSV key of every run of the task."""
        return [run_key({**self._inputs(), "seed": seed}) for seed in self.seeds]

    def _inputs(self) -> dict[str, Any]:
        return {**self.topology.to_dict(), "penetration": self.penetration, "n_vehicles": self.n_vehicles,
                "duration": self.duration, "dt": self.dt, "integrator": self.integrator, "hdv": self.hdv,
                "hdv_params": json.dumps(dict(self.hdv_params), sort_keys=True),
                "cav_params": json.dumps(dict(self.cav_params), sort_keys=True), "v_eq": self.v_eq,
                **{name: getattr(self, name) for name in DELAY_SETTINGS},
                **{name: format_lists(dict(getattr(self, name))) for name in DRIVER_SETTINGS}}

    def population(self) -> Any:
        """The :class:`~symplatoon.models.drivers.DriverPopulation` of :attr:`hdv_spread` / :attr:`hdv_values` (None without)."""
        return _population(self.hdv, dict(self.hdv_params), dict(self.hdv_spread), dict(self.hdv_values))


def _population(hdv: str, hdv_params: dict[str, float], spread: Mapping[str, Sequence[float]],
                values: Mapping[str, Sequence[float]]) -> Any:
    if not spread and not values:
        return None
    from ..models.drivers import DriverPopulation, Fixed, Uniform
    from ..models import model_from_name

    doubled = sorted(set(spread) & set(values))
    if doubled:
        raise ParameterError(f"hdv_spread and hdv_values both give {', '.join(doubled)}; give each parameter once")
    for name, bounds in spread.items():
        if len(bounds) != 2:
            raise ParameterError(f"hdv_spread {name} must be [low, high]; got {list(bounds)}")
    table = {**{n: Uniform(*b) for n, b in spread.items()}, **{n: Fixed(tuple(v)) for n, v in values.items()}}
    return DriverPopulation(model_from_name(hdv, hdv_params), table)


#: The default topologies: CACC (once), then MPF and MSL at M = 4, 6, 8.
DEFAULT_TOPOLOGIES: tuple[Topology, ...] = (Topology.cacc(), *(Topology.mpf(m) for m in (4, 6, 8)),
                                            *(Topology.msl(m) for m in (4, 6, 8)))


@dataclass(frozen=True)
class SweepSpec:
    """Inputs of a sweep (validated; the defaults are the paper's Sec. IV set-up).

    ``topologies`` are :class:`~symplatoon.traffic.topology.Topology` values (or ``"CACC"``, the one
    name that needs no size); ``hdv_params`` and ``cav_params`` override parameters of the
    HDV model and of the independent CAVs' CACC law; ``hdv_delays`` and ``cav_delays`` (seconds,
    each value once) are grid axes like ``penetrations`` (CSV columns ``hdv_delay`` and
    ``cav_delay``) and ``actuation_delay`` a setting: together the setup's
    :class:`~symplatoon.traffic.delays.Delays`; ``delay_sampling`` is the simulator's (it changes no number,
    only what is refused, so it is no column). ``hdv_spread`` (name -> ``(low, high)``, uniform) and ``hdv_values``
    (name -> per-vehicle list, cycled) give every HDV its own parameters, drawn per run with
    the run's seed (:func:`~symplatoon.simulation.drivers.draw_hdv_parameters`); they are
    settings columns too (JSON, canonical), so a resumed file must have the same.

    Examples
    --------
    >>> spec = SweepSpec(topologies=(Topology.msl(4), Topology.msl(6), Topology.lcc(1, 1)),
    ...                  penetrations=(0.1, 0.2), seeds=(0, 1, 2))
    >>> spec.n_runs, len(spec.tasks(chunk=2))
    (18, 12)
    >>> spec = SweepSpec(topologies=(Topology.msl(4),), penetrations=(0.2,), hdv_delays=(0.0, 0.3, 0.6))
    >>> spec.n_runs, [task.hdv_delay for task in spec.tasks()]  # the reaction time as a grid axis
    (3, [0.0, 0.3, 0.6])
    >>> len(SweepSpec().topologies), SweepSpec().topologies[0].label  # CACC once, MPF and MSL at M = 4, 6, 8
    (7, 'CACC')
    """

    topologies: tuple[Topology, ...] = DEFAULT_TOPOLOGIES
    penetrations: tuple[float, ...] = PENETRATIONS
    seeds: tuple[int, ...] = (0,)
    n_vehicles: int = 100
    duration: float = 150.0
    dt: float = 0.1
    integrator: str = "euler"
    hdv: str = "ovm"
    hdv_params: dict[str, float] = field(default_factory=dict)
    cav_params: dict[str, float] = field(default_factory=dict)
    v_eq: float = 15.0
    hdv_delays: tuple[float, ...] = (0.0,)
    cav_delays: tuple[float, ...] = (0.0,)
    actuation_delay: float = 0.0
    delay_sampling: str = "interpolate"
    hdv_spread: dict[str, tuple[float, float]] = field(default_factory=dict)
    hdv_values: dict[str, tuple[float, ...]] = field(default_factory=dict)

    def __post_init__(self) -> None:
        object.__setattr__(self, "topologies", tuple(Topology.parse(t) for t in self.topologies))
        object.__setattr__(self, "penetrations", tuple(penetration(p) for p in self.penetrations))
        object.__setattr__(self, "seeds", tuple(integer("seed", s, low=0) for s in self.seeds))
        for name in ("topologies", "penetrations", "seeds"):
            values = getattr(self, name)
            if not values:
                raise ParameterError(f"{name} must not be empty")
            _distinct(name, [t.label for t in values] if name == "topologies" else values)
        object.__setattr__(self, "n_vehicles", integer("n_vehicles", self.n_vehicles, low=1))
        object.__setattr__(self, "dt", real("dt", self.dt, low=0.0, low_open=True))
        object.__setattr__(self, "duration", real("duration", self.duration, low=self.dt))
        object.__setattr__(self, "v_eq", real("v_eq", self.v_eq, low=0.0, low_open=True))
        from ..traffic.delays import Delays
        from . import SimulationConfig
        from . import check_delays
        from ._history import delay_taps

        # integrator and delay_sampling, checked by their owner
        SimulationConfig(duration=self.duration, dt=self.dt, integrator=self.integrator,  # type: ignore[arg-type]
                         delay_sampling=self.delay_sampling)  # type: ignore[arg-type]
        for name, model in (("hdv_params", "hdv"), ("cav_params", "cav")):
            values = getattr(self, name)
            object.__setattr__(self, name, {str(k): real(f"{model} parameter {k}", v) for k, v in values.items()})
        for name in ("hdv_delays", "cav_delays"):
            values = getattr(self, name)
            if isinstance(values, (str, bytes)) or not isinstance(values, Sequence) or not values:
                raise ParameterError(f"{name} must be a non-empty sequence of delays in seconds; got {values!r}")
        object.__setattr__(self, "actuation_delay", Delays(actuation=self.actuation_delay).actuation)
        object.__setattr__(self, "hdv_delays", tuple(Delays(hdv=d).hdv for d in self.hdv_delays))
        object.__setattr__(self, "cav_delays", tuple(Delays(cav=d).cav for d in self.cav_delays))
        for name in ("hdv_delays", "cav_delays"):
            _distinct(name, getattr(self, name))
        for hdv, cav in itertools.product(self.hdv_delays, self.cav_delays):  # what the runs would refuse, refused now
            delays = Delays(hdv, cav, self.actuation_delay)
            delay_taps(delays, self.dt, self.integrator, self.delay_sampling)
            check_delays(delays, self.duration)
        for name in DRIVER_SETTINGS:
            table = getattr(self, name)
            if not isinstance(table, Mapping):
                raise ParameterError(f"{name} must be a mapping parameter name -> numbers; got {table!r}")
            object.__setattr__(self, name, {str(k): tuple(real(f"{name} {k}", x) for x in v) for k, v in table.items()})
        _population(self.hdv, self.hdv_params, self.hdv_spread, self.hdv_values)  # unknown names fail now

    def _settings(self) -> dict[str, str]:
        """The inputs shared by every run, formatted as in the CSV."""
        return {"n_vehicles": str(self.n_vehicles), "duration": format_cell(self.duration),
                "dt": format_cell(self.dt), "integrator": self.integrator, "hdv": self.hdv,
                "hdv_params": json.dumps(self.hdv_params, sort_keys=True),
                "cav_params": json.dumps(self.cav_params, sort_keys=True), "v_eq": format_cell(self.v_eq),
                "actuation_delay": format_cell(self.actuation_delay),
                **{name: format_lists(getattr(self, name)) for name in DRIVER_SETTINGS}}

    def _grid(self) -> dict[tuple[str, ...], set[tuple[str, ...]]]:
        """The CSV columns of each grid axis -> its values, formatted as in the CSV."""
        return {TOPOLOGY_COLUMNS: {topology_key(t.to_dict()) for t in self.topologies},
                ("penetration",): {(format_cell(p),) for p in self.penetrations},
                ("hdv_delay",): {(format_cell(d),) for d in self.hdv_delays},
                ("cav_delay",): {(format_cell(d),) for d in self.cav_delays},
                ("seed",): {(str(k),) for k in self.seeds}}

    @property
    def n_runs(self) -> int:
        """Runs in the sweep: one per topology, penetration, HDV delay, CAV delay and seed."""
        return len(self.topologies) * len(self.penetrations) * len(self.hdv_delays) * len(self.cav_delays) * \
            len(self.seeds)

    def tasks(self, chunk: int = 4) -> list[RunTask]:
        """The runs grouped ``chunk`` seeds at a time."""
        chunk = integer("chunk", chunk, low=1)
        seeds = [self.seeds[i:i + chunk] for i in range(0, len(self.seeds), chunk)]
        hdv_params = tuple(sorted(self.hdv_params.items()))
        cav_params = tuple(sorted(self.cav_params.items()))
        spread, values = (tuple(sorted(getattr(self, name).items())) for name in DRIVER_SETTINGS)
        return [RunTask(t.ahead, t.behind, t.cav_law, p, group, self.n_vehicles, self.duration, self.dt,
                        self.integrator, self.hdv, hdv_params, cav_params, self.v_eq, hdv_delay, cav_delay,
                        self.actuation_delay, self.delay_sampling, spread, values)
                for t, p, hdv_delay, cav_delay, group in itertools.product(self.topologies, self.penetrations,
                                                                           self.hdv_delays, self.cav_delays, seeds)]

    def check_step(self) -> None:
        """Raise what every run would raise when ``dt`` is beyond the integrator's stable step
        (:func:`~symplatoon.simulation.check_step`) for one of the topologies; :func:`run_sweep` calls it before
        the file is made.

        The check is delay-free and uses the nominal models, as the simulator's own.

        Examples
        --------
        >>> SweepSpec(topologies=(Topology.msl(4),), dt=5.0, duration=50.0).check_step()  # doctest: +ELLIPSIS
        Traceback (most recent call last):
        ...
        symplatoon.errors.ParameterError: dt must be <= 0.7... s, the largest step at which the euler integrator ...
        """
        from ..models import model_from_name
        from ..setup import TrafficSetup
        from . import SimulationConfig, check_step

        setup = TrafficSetup(hdv=model_from_name(self.hdv, dict(self.hdv_params)),
                             cav=model_from_name("cacc", dict(self.cav_params)), v_eq=self.v_eq,
                             n_vehicles=self.n_vehicles)
        config = SimulationConfig(duration=self.duration, dt=self.dt, integrator=self.integrator,  # type: ignore[arg-type]
                                  delay_sampling=self.delay_sampling)  # type: ignore[arg-type]
        for topology in self.topologies:
            check_step(topology, setup, config)

    def check_drivers(self) -> None:
        """Raise what a run would raise when one of its drawn HDV drivers has no equilibrium at ``v_eq`` (or a
        parameter out of its range).

        Exact and cheap: every seed's draw of :attr:`hdv_spread` / :attr:`hdv_values` is solved once
        for all vehicles; only when a driver fails are the seed's placements looked at, since a
        CAV's entry is ignored (the HDVs of a placement are the same in every topology). The
        delays change no equilibrium. :func:`run_sweep` calls it before the file is made.

        Raises
        ------
        EquilibriumError, ParameterError
            Naming the seed, the penetration, the vehicle and its parameters.

        Examples
        --------
        >>> spec = SweepSpec(topologies=(Topology.msl(4),), penetrations=(0.0, 0.5), seeds=(0, 1), n_vehicles=4,
        ...                  hdv_values={"v_max": (30.0, 12.0)})
        >>> spec.check_drivers()  # doctest: +ELLIPSIS
        Traceback (most recent call last):
        ...
        symplatoon.errors.EquilibriumError: seed 0, penetration 0.0: hdv_parameters: vehicle 2 of realization 0 (v_max=12) of model OVM has no equilibrium at v = 15 m/s; ...
        >>> replace(spec, hdv_values={"v_max": (30.0, 25.0)}).check_drivers()  # every driver has one
        """
        population = _population(self.hdv, self.hdv_params, self.hdv_spread, self.hdv_values)
        if population is None:
            return
        import numpy as np

        from ..traffic.composition import decompose, random_placement
        from ..models.vectorized import VectorLinearizer
        from ..errors import EquilibriumError
        from ..setup import TrafficSetup
        from . import draw_hdv_parameters
        from .drivers import hdv_drivers

        setup = TrafficSetup(hdv=population.model, v_eq=self.v_eq, n_vehicles=self.n_vehicles)
        linearizer = VectorLinearizer(setup.hdv)
        draws = {seed: draw_hdv_parameters(population, self.n_vehicles, seed) for seed in self.seeds}
        everyone = decompose([False] * self.n_vehicles, Topology.cacc())  # all human: one solve of every draw
        stacked = {name: np.stack([d[name] for d in draws.values()]) for name in draws[self.seeds[0]]}
        try:
            hdv_drivers(setup, stacked, [everyone] * len(draws), linearizer)
            return
        except (EquilibriumError, ParameterError):
            pass
        for seed, drivers in draws.items():
            for p in self.penetrations:
                placement = decompose(random_placement(self.n_vehicles, p, seed=seed), Topology.cacc())
                try:
                    hdv_drivers(setup, drivers, [placement], linearizer)
                except (EquilibriumError, ParameterError) as exc:
                    raise type(exc)(f"seed {seed}, penetration {p!r}: {exc}") from None


def _distinct(name: str, values: Sequence[Any]) -> None:
    """Raise :class:`ParameterError` when a value of the grid axis ``name`` is given more than once.

    A repeated value would run the same grid point twice and write its rows twice.

    Examples
    --------
    >>> _distinct("--mps", [4, 6])
    >>> _distinct("--mps", [4, 6, 4])
    Traceback (most recent call last):
    ...
    symplatoon.errors.ParameterError: --mps: 4 is given twice; give each value once
    """
    seen: set[Any] = set()
    for value in values:
        if value in seen:
            raise ParameterError(f"{name}: {value!r} is given twice; give each value once")
        seen.add(value)


def run_tasks(task: RunTask) -> list[dict[str, Any]]:
    """Run one task (in a worker process): one row per seed.

    :func:`run_sweep` submits it to the executor; it can also be called directly.

    Examples
    --------
    >>> spec = SweepSpec(topologies=(Topology.msl(4),), penetrations=(0.2,), seeds=(0, 1), n_vehicles=10,
    ...                  duration=30.0)
    >>> rows = run_tasks(spec.tasks()[0])
    >>> [(row["seed"], row["cavs"], row["status"], round(row["sd"], 3)) for row in rows]
    [(0, 2, 'ok', 7.95), (1, 2, 'ok', 7.995)]
    >>> set(rows[0]) == set(COLUMNS)  # one value per CSV column
    True
    """
    from ..traffic.composition import random_placement
    from ..models import model_from_name
    from ..setup import TrafficSetup
    from ..traffic.delays import Delays
    from . import SimulationConfig, Simulator, draw_hdv_parameters

    hdv = model_from_name(task.hdv, dict(task.hdv_params))
    cav = model_from_name("cacc", dict(task.cav_params))
    delays = Delays(task.hdv_delay, task.cav_delay, task.actuation_delay)
    setup = TrafficSetup(hdv=hdv, cav=cav, v_eq=task.v_eq, n_vehicles=task.n_vehicles, delays=delays)
    config = SimulationConfig(duration=task.duration, dt=task.dt, integrator=task.integrator,  # type: ignore[arg-type]
                              delay_sampling=task.delay_sampling)  # type: ignore[arg-type]
    simulator = Simulator(task.topology, setup, config)
    population = task.population()
    rows = []
    for seed in task.seeds:
        started = time.perf_counter()
        drivers = None if population is None else draw_hdv_parameters(population, task.n_vehicles, seed)
        result = simulator.run(random_placement(task.n_vehicles, task.penetration, seed=seed), hdv_parameters=drivers)
        summary = result.summary()
        row = {**task._inputs(), "seed": seed, **{k: summary[k] for k in COLUMNS if k in summary}}
        row["seconds"] = time.perf_counter() - started
        rows.append(row)
    return rows


def run_sweep(spec: SweepSpec, path: Path, *, executor: Executor | None = None, chunk: int = 4,
              workers: int | None = None,
              progress: Callable[[int, int], None] | None = None) -> dict[str, int]:
    """Run every run of ``spec`` whose row is not yet in ``path``; returns counts of done / skipped runs.

    Every row already in ``path`` must be a run of ``spec``: the same ``n_vehicles``,
    ``duration``, ``dt``, ``integrator``, ``hdv``, ``hdv_params``, ``cav_params``, ``v_eq``, ``actuation_delay``,
    ``hdv_spread`` and ``hdv_values``, and a topology, penetration, HDV delay, CAV delay and seed of its grid (so
    a grid may grow on resume, not shrink); otherwise :class:`ParameterError` names the differences and nothing
    is run or written; so is a drawn HDV driver without equilibrium (:meth:`SweepSpec.check_drivers`), a ``dt``
    beyond the integrator's stable step (:meth:`SweepSpec.check_step`), a delay as long as the run, or a ``chunk``
    or ``workers`` below 1 (checked before the file is made). Without an
    ``executor`` the runs go to a local process pool whose workers exit if this process dies.

    Examples
    --------
    >>> import tempfile, pathlib
    >>> from concurrent.futures import ThreadPoolExecutor
    >>> out = pathlib.Path(tempfile.mkdtemp()) / "sweep.csv"
    >>> spec = SweepSpec(topologies=(Topology.msl(4),), penetrations=(0.2,), seeds=(0, 1), n_vehicles=10,
    ...                  duration=5.0)
    >>> with ThreadPoolExecutor(1) as pool:
    ...     run_sweep(spec, out, executor=pool)
    {'total': 2, 'skipped': 0, 'ran': 2}
    >>> with ThreadPoolExecutor(1) as pool:
    ...     run_sweep(spec, out, executor=pool)
    {'total': 2, 'skipped': 2, 'ran': 0}
    >>> from dataclasses import replace
    >>> run_sweep(replace(spec, n_vehicles=12), out)  # doctest: +ELLIPSIS
    Traceback (most recent call last):
    ...
    symplatoon.errors.ParameterError: ... (n_vehicles is 10 in the file, 12 in this sweep); ...
    >>> run_sweep(replace(spec, topologies=(Topology.msl(6),)), out)  # doctest: +ELLIPSIS
    Traceback (most recent call last):
    ...
    symplatoon.errors.ParameterError: ... (topology MSL (M = 4) in the file is not in this sweep); ...
    """
    path = Path(path)
    chunk = integer("chunk", chunk, low=1)  # checked before prepare makes the file
    if workers is not None:
        workers = integer("workers", workers, low=1)
    spec.check_step()
    spec.check_drivers()
    done = prepare(path, spec._settings(), spec._grid())
    tasks = []
    for task in spec.tasks(chunk):
        pending = tuple(seed for seed, key in zip(task.seeds, task.keys()) if key not in done)
        if pending:
            tasks.append(replace(task, seeds=pending))
    todo = sum(len(t.seeds) for t in tasks)
    counts = {"total": spec.n_runs, "skipped": spec.n_runs - todo, "ran": 0}
    if progress is not None:
        progress(0, todo)
    if not tasks:
        return counts
    own = executor is None
    pool = local_pool(workers) if executor is None else executor
    futures: list[Future[list[dict[str, Any]]]] = []
    handle = os.open(path, os.O_WRONLY | os.O_APPEND)
    try:
        futures = [pool.submit(run_tasks, task) for task in tasks]
        for future in as_completed(futures):
            rows = future.result()
            os.write(handle, "".join(csv_line(r) for r in rows).encode("utf-8"))
            counts["ran"] += len(rows)
            if progress is not None:
                progress(counts["ran"], todo)
    except BaseException:
        if own:  # interrupted or failed: the running runs are lost anyway, do not wait for them
            stop_workers(pool)
        raise
    finally:
        os.close(handle)
        for future in futures:
            future.cancel()
        if own:
            pool.shutdown(wait=True, cancel_futures=True)
    return counts
