"""Sweeps: one row per run, resume after an interruption, torn lines, process pool and dask executors."""

from __future__ import annotations

import argparse
import csv
import json
import os
import re
import signal
import subprocess
import sys
import time
from concurrent.futures import ThreadPoolExecutor
from dataclasses import replace
from pathlib import Path

import pytest

import symplatoon.simulation.sweep
from symplatoon import ParameterError
from symplatoon.cli import build_parser, main
from symplatoon.errors import EquilibriumError
from symplatoon.simulation.sweep import COLUMNS, SweepSpec, read_rows, run_sweep
from symplatoon.traffic.topology import TOPOLOGY_COLUMNS, Topology

MSL4 = Topology.msl(4)
SMALL = dict(topologies=(MSL4, Topology.cacc()), penetrations=(0.2, 0.5), seeds=(0, 1, 2), n_vehicles=10,
             duration=5.0)


def test_rows_and_resume(tmp_path):
    out = tmp_path / "sweep.csv"
    spec = SweepSpec(**SMALL)
    with ThreadPoolExecutor(2) as pool:
        assert run_sweep(spec, out, executor=pool, chunk=2) == {"total": 12, "skipped": 0, "ran": 12}
        assert run_sweep(spec, out, executor=pool) == {"total": 12, "skipped": 12, "ran": 0}
    rows = read_rows(out)
    assert len(rows) == 12 and list(rows[0]) == list(COLUMNS)
    assert COLUMNS[:len(TOPOLOGY_COLUMNS) + 2] == (*TOPOLOGY_COLUMNS, "penetration", "seed")
    assert "amplification" in COLUMNS and "peak_amplification" not in COLUMNS
    assert {(r["topology"], r["mps"], r["penetration"], r["seed"]) for r in rows} == {
        (name, m, repr(p), str(k)) for name, m in (("MSL", "4"), ("CACC", "1")) for p in (0.2, 0.5) for k in (0, 1, 2)}
    assert {Topology.from_dict(r) for r in rows} == {MSL4, Topology.cacc()}
    assert all(r["collision"] == "False" and float(r["seconds"]) > 0 for r in rows)


def test_default_grid_has_cacc_once():
    spec = SweepSpec()
    assert spec.topologies == (Topology.cacc(), *(Topology.mpf(m) for m in (4, 6, 8)),
                               *(Topology.msl(m) for m in (4, 6, 8)))
    assert spec.n_runs == 7 * 9 * 1 and len(spec.tasks()) == 7 * 9


def test_interrupted_sweep_keeps_finished_rows_and_resumes(tmp_path):
    out = tmp_path / "sweep.csv"
    spec = SweepSpec(**SMALL)

    def interrupt(done, total):
        if done >= 3:
            raise KeyboardInterrupt

    with ThreadPoolExecutor(1) as pool, pytest.raises(KeyboardInterrupt):
        run_sweep(spec, out, executor=pool, chunk=3, progress=interrupt)
    finished = read_rows(out)
    assert 3 <= len(finished) < 12
    with ThreadPoolExecutor(1) as pool:
        counts = run_sweep(spec, out, executor=pool, chunk=3)
    assert counts["skipped"] == len(finished) and counts["ran"] == 12 - len(finished)
    assert len(read_rows(out)) == 12


def test_torn_last_line_is_dropped(tmp_path):
    out = tmp_path / "sweep.csv"
    spec = SweepSpec(**{**SMALL, "topologies": (MSL4,), "penetrations": (0.2,)})
    with ThreadPoolExecutor(1) as pool:
        run_sweep(spec, out, executor=pool)
        text = out.read_text()
        out.write_text(text[: text.rindex("\n", 0, len(text) - 1) + 1] + "MSL,0,3,add,4,0.2,2,10,5.0")  # killed mid-row
        assert len(read_rows(out)) == 2
        assert run_sweep(spec, out, executor=pool)["ran"] == 1
    rows = list(csv.reader(out.read_text().splitlines()))
    assert len(rows) == 4 and all(len(r) == len(COLUMNS) for r in rows)


def test_not_a_sweep_table(tmp_path):
    out = tmp_path / "other.csv"
    out.write_text("a,b\n1,2\n")
    with pytest.raises(ParameterError, match="is not a sweep table"):
        run_sweep(SweepSpec(**SMALL), out)


#: The header of a sweep table written before topologies (strategy and M instead of the topology columns).
OLD_HEADER = ("strategy,mps,penetration,seed,n_vehicles,duration,dt,integrator,hdv,hdv_params,v_eq,cavs,sd,mad,"
              "sd_normalized,mad_normalized,peak_amplification,min_gap,min_time_headway,collision,status,stop_time,"
              "seconds")


def test_a_table_of_the_old_format_is_refused_and_nothing_is_written(tmp_path, capsys):
    out = tmp_path / "old.csv"
    text = OLD_HEADER + "\nMSL,4,0.2,0,10,5.0,0.1,euler,ovm,{},15.0,2,1.0,1.0,1.0,1.0,1.0,20.0,1.0,False,ok,,0.1\n"
    out.write_text(text)
    with ThreadPoolExecutor(1) as pool, pytest.raises(ParameterError, match="written by an older symplatoon") as error:
        run_sweep(SweepSpec(**SMALL), out, executor=pool)
    assert "new file" in str(error.value) and "\n" not in str(error.value)
    assert out.read_text() == text
    code = main(["sweep", "--out", str(out), "--topology", "MSL", "--mps", "4", "--penetration", "0.2", "--seeds", "1",
                 "--n-vehicles", "10", "--duration", "5", "--no-progress"])
    err = capsys.readouterr().err
    assert code == 2 and err.startswith(f"symplatoon: error: {out} was written by an older symplatoon")
    assert err.count("\n") == 1 and "--out" in err
    assert out.read_text() == text and sorted(p.name for p in tmp_path.iterdir()) == ["old.csv"]


@pytest.mark.slow
def test_an_lcc_topology_sweeps(tmp_path, capsys):
    out = tmp_path / "lcc.csv"
    argv = ["sweep", "--out", str(out), "--topology", "LCC", "--ahead", "1", "--behind", "1", "--penetration", "0.3",
            "--seeds", "2", "--n-vehicles", "10", "--duration", "5", "--workers", "1", "--no-progress", "--json"]
    assert main(argv) == 0
    assert json.loads(capsys.readouterr().out)["ran"] == 2
    rows = read_rows(out)
    assert len(rows) == 2
    assert {tuple(r[c] for c in TOPOLOGY_COLUMNS) for r in rows} == {("LCC", "1", "1", "replace", "3")}
    assert {r["seed"] for r in rows} == {"0", "1"} and all(r["status"] == "ok" for r in rows)
    assert main(argv) == 0 and json.loads(capsys.readouterr().out)["skipped"] == 2  # resumes on the new columns
    # another law is another topology: refused on resume, named by its label
    assert main([*argv, "--cav-law", "add"]) == 2
    err = capsys.readouterr().err
    assert "topology LCC (1 ahead, 1 behind, replace) in the file is not in this sweep" in err


def test_lcc_library_sweep_next_to_the_paper_topologies(tmp_path):
    out = tmp_path / "mixed.csv"
    spec = SweepSpec(topologies=(Topology.lcc(1, 2, "add"), Topology.mpf(3)), penetrations=(0.2,), seeds=(0,),
                     n_vehicles=10, duration=5.0)
    with ThreadPoolExecutor(1) as pool:
        assert run_sweep(spec, out, executor=pool)["ran"] == 2
    assert [tuple(r[c] for c in TOPOLOGY_COLUMNS) for r in sorted(read_rows(out), key=lambda r: r["topology"])] == [
        ("LCC", "1", "2", "add", "4"), ("MPF", "2", "0", "replace", "3")]


@pytest.mark.slow
def test_cli_with_the_default_process_pool(tmp_path, capsys):
    out = tmp_path / "s.csv"
    argv = ["sweep", "--out", str(out), "--topology", "MPF", "--mps", "3", "--penetration", "0.3", "--seeds", "2",
            "--n-vehicles", "8", "--duration", "4", "--workers", "2", "--json"]
    assert main(argv) == 0
    captured = capsys.readouterr()
    assert json.loads(captured.out)["ran"] == 2 and "0/2 [" in captured.err and "run/s" in captured.err  # tqdm bar
    assert main(argv) == 0
    assert json.loads(capsys.readouterr().out)["skipped"] == 2


@pytest.mark.slow
def test_cli_on_a_dask_cluster(tmp_path, capsys):
    import distributed
    with distributed.LocalCluster(n_workers=1, threads_per_worker=1, processes=False,
                                  dashboard_address=None) as cluster:
        out = tmp_path / "dask.csv"
        code = main(["sweep", "--out", str(out), "--topology", "MSL", "--mps", "4", "--penetration", "0.2", "0.4",
                     "--seeds", "2", "--n-vehicles", "8", "--duration", "4", "--scheduler", cluster.scheduler_address,
                     "--no-progress", "--json"])
    assert code == 0 and json.loads(capsys.readouterr().out)["ran"] == 4
    assert len(read_rows(out)) == 4


@pytest.mark.parametrize("argv", [
    ["--seeds", "0"], ["--penetration", "1.1"], ["--mps", "1"], ["--topology", "XX"], ["--dt", "0"],
    ["--hdv", "cacc"], ["--workers", "0"], ["--topology", "LCC"], ["--topology", "LCC", "--ahead", "1"],
    ["--hdv-param", "nothing=1"], ["--cav-param", "nothing=1"], ["--chunk", "0"],
])
def test_cli_bad_input_exit_2(tmp_path, capsys, argv):
    code = main(["sweep", "--out", str(tmp_path / "x.csv"), "--duration", "2", *argv])
    assert code == 2 and capsys.readouterr().err.startswith("symplatoon: error: ")
    assert not (tmp_path / "x.csv").exists()


def _sweep_command(out, seeds, workers=2, chunk=1):
    """A process-pool sweep of ``2 * seeds`` tasks of ``chunk`` runs (a one-run task: about 0.25 s, mostly the set-up)."""
    return [sys.executable, "-m", "symplatoon", "sweep", "--out", str(out), "--topology", "MSL", "--mps", "4",
            "--penetration", "0.2", "0.4", "--seeds", str(seeds), "--n-vehicles", "10", "--duration", "5",
            "--workers", str(workers), "--chunk", str(chunk), "--no-progress"]


def _wait_for_rows(out, rows, process, timeout=120.0):
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline and process.poll() is None and len(read_rows(out)) < rows:
        time.sleep(0.05)


@pytest.mark.slow
def test_ctrl_c_stops_the_process_pool_sweep_at_once_and_it_resumes(tmp_path):
    out = tmp_path / "sweep.csv"
    command = _sweep_command(out, seeds=6)
    # a new session, as a terminal's foreground job: Ctrl-C reaches the whole process group
    sweep = subprocess.Popen(command, stderr=subprocess.PIPE, text=True, start_new_session=True)
    _wait_for_rows(out, 3, sweep)
    os.killpg(sweep.pid, signal.SIGINT)
    try:
        sweep.wait(timeout=30)
    finally:
        if sweep.poll() is None:  # pragma: no cover - the failure this test is about
            os.killpg(sweep.pid, signal.SIGKILL)
    assert sweep.returncode == 130 and sweep.stderr.read().strip() == "symplatoon: interrupted"
    time.sleep(0.5)
    with pytest.raises(ProcessLookupError):  # no worker outlived the sweep
        os.killpg(sweep.pid, 0)
    finished = len(read_rows(out))
    assert 3 <= finished < 12
    # the same settings in bigger tasks on one worker (neither is a setting of the sweep): less set-up work
    resumed = subprocess.run([*_sweep_command(out, seeds=6, workers=1, chunk=6), "--json"], capture_output=True,
                             text=True, check=True)
    assert json.loads(resumed.stdout)["skipped"] == finished and len(read_rows(out)) == 12


def _stat(pid):
    """(state, parent pid, start time) of a process from /proc, or None when there is none."""
    try:
        text = Path(f"/proc/{pid}/stat").read_text()
    except OSError:
        return None
    fields = text[text.rindex(")") + 2:].split()
    return fields[0], int(fields[1]), fields[19]


def _descendants(pid):
    """{pid: start time} of the processes below ``pid`` (the start time tells a reused pid apart)."""
    parents = {}
    for entry in os.listdir("/proc"):
        stat = _stat(entry) if entry.isdigit() else None
        if stat is not None:
            parents[int(entry)] = stat
    found, todo = {}, [pid]
    while todo:
        parent = todo.pop()
        for child, (_, ppid, started) in parents.items():
            if ppid == parent and child not in found:
                found[child] = started
                todo.append(child)
    return found


def _alive(pid, started):
    stat = _stat(pid)
    return stat is not None and stat[2] == started and stat[0] not in "ZX"  # a zombie is dead, just not reaped


@pytest.mark.slow
@pytest.mark.skipif(not Path("/proc/self/stat").exists(), reason="finds the workers through /proc")
@pytest.mark.parametrize("start_method", ["default", "forkserver"])  # forkserver: the default from Python 3.14
def test_the_workers_exit_when_the_sweep_is_killed(tmp_path, start_method):
    out = tmp_path / "sweep.csv"
    command = _sweep_command(out, seeds=200)  # minutes of work
    if start_method != "default":  # the fork server is the workers' parent, not the sweep
        command[1:3] = ["-c", f"import multiprocessing, sys; multiprocessing.set_start_method({start_method!r}); "
                              "from symplatoon.cli import main; sys.exit(main(sys.argv[1:]))"]
    sweep = subprocess.Popen(command, stderr=subprocess.DEVNULL)
    workers = {}
    try:
        _wait_for_rows(out, 1, sweep)  # the workers are up and working
        workers = _descendants(sweep.pid)
        assert sweep.poll() is None and len(workers) >= 2
        sweep.kill()
        sweep.wait(timeout=10)
        deadline = time.monotonic() + 10
        while time.monotonic() < deadline and any(_alive(pid, started) for pid, started in workers.items()):
            time.sleep(0.05)
        assert [pid for pid, started in workers.items() if _alive(pid, started)] == []
    finally:
        if sweep.poll() is None:  # pragma: no cover - a failure before the kill
            sweep.kill()
            sweep.wait(timeout=10)
        for pid, started in workers.items():  # without the fix: the orphans, by pid
            if _alive(pid, started):  # pragma: no cover
                os.kill(pid, signal.SIGKILL)


def test_repeated_grid_values_are_refused(tmp_path, capsys):
    with pytest.raises(ParameterError, match=r"topologies: 'MSL \(M = 4\)' is given twice"):
        SweepSpec(topologies=(Topology.msl(4), Topology.msl(6), Topology(0, 3, "add")))
    with pytest.raises(ParameterError, match=r"penetrations: 0.2 is given twice"):
        SweepSpec(penetrations=(0.2, 0.5, 0.2))
    with pytest.raises(ParameterError, match=r"seeds: 1 is given twice"):
        SweepSpec(seeds=(0, 1, 1))
    out = tmp_path / "x.csv"
    for option, values, shown in (("--mps", ["4", "4"], "4"), ("--penetration", ["0.2", "0.5", "0.20"], "0.2")):
        assert main(["sweep", "--out", str(out), option, *values, "--duration", "2"]) == 2
        assert capsys.readouterr().err == f"symplatoon: error: {option}: {shown} is given twice; give each value once\n"
    for values, shown in ((["MSL", "msl"], "MSL (M = 4)"), (["CACC", "cacc"], "CACC")):
        assert main(["sweep", "--out", str(out), "--topology", *values, "--duration", "2"]) == 2
        assert capsys.readouterr().err == (f"symplatoon: error: --topology: {shown} is given twice; "
                                           "give each topology once\n")
    assert not out.exists()


@pytest.mark.slow
def test_resume_with_other_settings_is_refused_and_writes_nothing(tmp_path, capsys):
    out = tmp_path / "sweep.csv"
    spec = SweepSpec(**{**SMALL, "topologies": (MSL4,), "seeds": (0, 1)})
    with ThreadPoolExecutor(1) as pool:
        run_sweep(spec, out, executor=pool)
        text = out.read_text()
        for other, message in ((replace(spec, n_vehicles=12), "n_vehicles is 10 in the file, 12 in this sweep"),
                               (replace(spec, duration=6.0, dt=0.05), "duration is 5.0 in the file, 6.0 in this sweep; "
                                                                      "dt is 0.1 in the file, 0.05 in this sweep"),
                               (replace(spec, hdv_params={"alpha": 0.5}), 'hdv_params is {} in the file, '
                                                                         '{"alpha": 0.5} in this sweep'),
                               (replace(spec, cav_params={"kp": 0.5}), 'cav_params is {} in the file, '
                                                                       '{"kp": 0.5} in this sweep'),
                               (replace(spec, topologies=(Topology.msl(6),)),
                                "topology MSL (M = 4) in the file is not in this sweep"),
                               (replace(spec, topologies=(Topology.lcc(0, 3),)),
                                "topology MSL (M = 4) in the file is not in this sweep"),
                               (replace(spec, seeds=(1, 2)), "seed 0 in the file is not in this sweep"),
                               (replace(spec, penetrations=(0.2,)), "penetration 0.5 in the file is not in this sweep")):
            with pytest.raises(ParameterError, match="holds runs of another sweep") as error:
                run_sweep(other, out, executor=pool)
            assert message in str(error.value)
            assert out.read_text() == text  # nothing appended or rewritten
        # the same settings resume; a grid may grow
        assert run_sweep(spec, out, executor=pool) == {"total": 4, "skipped": 4, "ran": 0}
        assert run_sweep(replace(spec, seeds=(0, 1, 2)), out, executor=pool)["ran"] == 2
    argv = ["sweep", "--out", str(out), "--topology", "MSL", "--mps", "4", "--penetration", "0.2", "0.5", "--seeds", "3",
            "--duration", "5"]
    text = out.read_text()
    assert main([*argv, "--n-vehicles", "30", "--no-progress"]) == 2
    err = capsys.readouterr().err
    assert err.startswith("symplatoon: error: ") and err.count("\n") == 1 and "n_vehicles is 10 in the file, 30" in err
    assert main([*argv, "--n-vehicles", "10", "--cav-param", "kp=0.5", "--no-progress"]) == 2  # a setting too
    assert 'cav_params is {} in the file, {"kp": 0.5} in this sweep' in capsys.readouterr().err
    assert out.read_text() == text


@pytest.mark.parametrize("case", ["empty", "folder", "missing folder", "parent is a file", "read-only folder",
                                  "read-only file"])
def test_cli_bad_output_path_exit_2_before_any_work(tmp_path, capsys, monkeypatch, case):
    def no_work(*args, **kwargs):  # pragma: no cover - the failure this test is about
        raise AssertionError("the sweep started")

    monkeypatch.setattr(symplatoon.simulation.sweep, "run_sweep", no_work)
    (tmp_path / "file").write_text("x")
    (tmp_path / "ro").mkdir()
    (tmp_path / "ro.csv").write_text(",".join(COLUMNS) + "\n")
    out = {"empty": "", "folder": str(tmp_path), "missing folder": str(tmp_path / "no" / "s.csv"),
           "parent is a file": str(tmp_path / "file" / "s.csv"), "read-only folder": str(tmp_path / "ro" / "s.csv"),
           "read-only file": str(tmp_path / "ro.csv")}[case]
    denied = {"read-only folder": tmp_path / "ro", "read-only file": tmp_path / "ro.csv"}.get(case)
    if denied is not None:
        os.chmod(denied, 0o555 if denied.is_dir() else 0o444)
        if os.access(denied, os.W_OK):  # root: permission bits do not bind, so the system says no instead
            access = os.access
            monkeypatch.setattr(os, "access", lambda path, mode: str(path) != str(denied) and access(path, mode))
    try:
        code = main(["sweep", "--out", out, "--seeds", "1"])
    finally:
        os.chmod(tmp_path / "ro", 0o755)
    err = capsys.readouterr().err
    assert code == 2 and err.startswith("symplatoon: error: --out") and err.count("\n") == 1
    assert sorted(p.name for p in tmp_path.rglob("*")) == ["file", "ro", "ro.csv"]
    assert (tmp_path / "ro.csv").read_text() == ",".join(COLUMNS) + "\n"


def test_sweep_help_gives_every_default():
    subcommands = next(a for a in build_parser()._actions if isinstance(a, argparse._SubParsersAction))
    sweep = subcommands.choices["sweep"]
    with_default = [a for a in sweep._actions if a.default not in (None, False, argparse.SUPPRESS) and a.help]
    assert {a.dest for a in with_default} >= {"mps", "topology", "penetration", "seeds", "chunk", "n_vehicles"}
    assert [a.dest for a in with_default if "default" not in a.help] == []
    text = sweep.format_help()
    assert "(default: 4 6 8)" in text and "(default: CACC MPF MSL)" in text and "(default: 20)" in text


@pytest.mark.slow
def test_the_delays_are_grid_axes_and_a_resume_runs_only_the_new_values(tmp_path, capsys):
    out = tmp_path / "sweep.csv"
    argv = ["sweep", "--out", str(out), "--topology", "MSL", "--mps", "4", "--penetration", "0.3", "--seeds", "2",
            "--n-vehicles", "10", "--duration", "10", "--workers", "1", "--no-progress", "--json"]
    assert main([*argv, "--hdv-delay", "0.3"]) == 0
    assert json.loads(capsys.readouterr().out)["ran"] == 2
    assert main([*argv, "--hdv-delay", "0", "0.3", "--cav-delay", "0.0"]) == 0
    assert {k: v for k, v in json.loads(capsys.readouterr().out).items() if k != "out"} == {
        "total": 4, "skipped": 2, "ran": 2}
    rows = read_rows(out)
    assert [(r["hdv_delay"], r["cav_delay"], r["seed"]) for r in rows] == [
        ("0.3", "0.0", "0"), ("0.3", "0.0", "1"), ("0.0", "0.0", "0"), ("0.0", "0.0", "1")]
    # independent: every row is the simulator's run at its own delays
    from symplatoon import TrafficSetup
    from symplatoon.traffic.composition import random_placement
    from symplatoon.traffic.delays import Delays
    from symplatoon.simulation import SimulationConfig, Simulator

    for row in rows:
        setup = TrafficSetup(delays=Delays(hdv=float(row["hdv_delay"])), n_vehicles=10)
        result = Simulator(MSL4, setup, SimulationConfig(duration=10.0)).run(
            random_placement(10, 0.3, seed=int(row["seed"])))
        assert float(row["sd"]) == pytest.approx(result.sd[0], rel=1e-12)
    assert rows[0]["sd"] != rows[2]["sd"]  # the delay changed the run
    text = out.read_text()
    assert main([*argv, "--hdv-delay", "0"]) == 2  # a grid may grow, not shrink
    assert "hdv_delay 0.3 in the file is not in this sweep" in capsys.readouterr().err
    for option in ("--hdv-delay", "--cav-delay"):
        assert main([*argv, option, "0.3", "0.30"]) == 2
        assert capsys.readouterr().err == f"symplatoon: error: {option}: 0.3 is given twice; give each value once\n"
    assert out.read_text() == text
    spec = SweepSpec(topologies=(MSL4,), penetrations=(0.3,), hdv_delays=(0.0, 0.2), cav_delays=(0.0, 0.1, 0.2))
    assert spec.n_runs == 6 and {(t.hdv_delay, t.cav_delay) for t in spec.tasks()} == {
        (h, c) for h in (0.0, 0.2) for c in (0.0, 0.1, 0.2)}
    with pytest.raises(ParameterError, match=r"cav_delays: 0.1 is given twice"):
        SweepSpec(cav_delays=(0.1, 0.1))
    with pytest.raises(ParameterError, match=r"hdv_delays must be a non-empty sequence of delays in seconds; got 0.3"):
        SweepSpec(hdv_delays=0.3)  # type: ignore[arg-type]


@pytest.mark.slow
def test_a_driver_without_equilibrium_is_refused_before_the_file_is_made(tmp_path, capsys):
    out = tmp_path / "sweep.csv"
    argv = ["sweep", "--out", str(out), "--topology", "MSL", "--mps", "4", "--seeds", "2", "--n-vehicles", "10",
            "--duration", "5", "--workers", "1", "--no-progress"]
    assert main([*argv, "--penetration", "0.2", "--hdv-spread", "v_max=10:40"]) == 2
    err = capsys.readouterr().err
    assert err.startswith("symplatoon: error: seed 0, penetration 0.2: hdv_parameters: vehicle ") and \
        err.count("\n") == 1 and "has no equilibrium at v = 15 m/s" in err
    assert not out.exists()
    # exact, not a box test: a driver on a CAV's place is ignored by the run, so by the check too
    spec = SweepSpec(topologies=(MSL4,), penetrations=(1.0,), seeds=(0,), n_vehicles=4, duration=2.0,
                     hdv_values={"v_max": (12.0,)})
    with ThreadPoolExecutor(1) as pool:
        assert run_sweep(spec, out, executor=pool)["ran"] == 1
        text = out.read_text()
        with pytest.raises(EquilibriumError, match=r"seed 0, penetration 0.5: .*no equilibrium"):
            run_sweep(replace(spec, penetrations=(1.0, 0.5)), out, executor=pool)
    assert out.read_text() == text  # a refused resume leaves the file alone


@pytest.mark.parametrize("options, message", [({"chunk": 0}, "chunk must be >= 1; got 0"),
                                               ({"workers": 0}, "workers must be >= 1; got 0")])
def test_a_bad_chunk_or_worker_count_is_refused_before_the_file_is_made(tmp_path, options, message):
    spec = SweepSpec(topologies=(Topology.msl(4),), penetrations=(0.2,), seeds=(0,), n_vehicles=8, duration=2.0)
    with pytest.raises(ParameterError, match=re.escape(message)):
        run_sweep(spec, tmp_path / "s.csv", **options)
    assert list(tmp_path.iterdir()) == []


@pytest.mark.parametrize("settings, message", [
    ({"dt": 5.0, "duration": 50.0}, "dt must be <= 0.726 s"),
    ({"hdv_delays": (0.0, 30.0), "duration": 20.0}, "setup.delays.hdv must be shorter than the run's duration = 20 s"),
])
def test_a_step_or_delay_every_run_would_refuse_is_refused_before_the_file_is_made(tmp_path, settings, message):
    spec_settings = {"topologies": (Topology.msl(4),), "penetrations": (0.2,), "seeds": (0,), "n_vehicles": 8,
                     **settings}
    with pytest.raises(ParameterError, match=re.escape(message)):
        run_sweep(SweepSpec(**spec_settings), tmp_path / "s.csv")
    assert list(tmp_path.iterdir()) == []
