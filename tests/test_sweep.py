"""Sweeps: one row per run, resume after an interruption, torn lines, process pool and dask executors."""

from __future__ import annotations

import csv
import json
from concurrent.futures import ThreadPoolExecutor

import pytest

from symplatoon import ParameterError
from symplatoon.cli import main
from symplatoon.sweep import COLUMNS, SweepSpec, read_rows, run_sweep

SMALL = dict(strategies=("MSL", "CACC"), mps=(4,), penetrations=(0.2, 0.5), seeds=(0, 1, 2), n_vehicles=10,
             duration=5.0)


def test_rows_and_resume(tmp_path):
    out = tmp_path / "sweep.csv"
    spec = SweepSpec(**SMALL)
    with ThreadPoolExecutor(2) as pool:
        assert run_sweep(spec, out, executor=pool, chunk=2) == {"total": 12, "skipped": 0, "ran": 12}
        assert run_sweep(spec, out, executor=pool) == {"total": 12, "skipped": 12, "ran": 0}
    rows = read_rows(out)
    assert len(rows) == 12 and list(rows[0]) == list(COLUMNS)
    assert {(r["strategy"], r["penetration"], r["seed"]) for r in rows} == {
        (s, repr(p), str(k)) for s in ("MSL", "CACC") for p in (0.2, 0.5) for k in (0, 1, 2)}
    assert all(r["collision"] == "False" and float(r["seconds"]) > 0 for r in rows)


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
    spec = SweepSpec(**{**SMALL, "strategies": ("MSL",), "penetrations": (0.2,)})
    with ThreadPoolExecutor(1) as pool:
        run_sweep(spec, out, executor=pool)
        text = out.read_text()
        out.write_text(text[: text.rindex("\n", 0, len(text) - 1) + 1] + "MSL,4,0.2,2,10,5.0")  # killed mid-row
        assert len(read_rows(out)) == 2
        assert run_sweep(spec, out, executor=pool)["ran"] == 1
    rows = list(csv.reader(out.read_text().splitlines()))
    assert len(rows) == 4 and all(len(r) == len(COLUMNS) for r in rows)


def test_not_a_sweep_table(tmp_path):
    out = tmp_path / "other.csv"
    out.write_text("a,b\n1,2\n")
    with pytest.raises(ParameterError):
        run_sweep(SweepSpec(**SMALL), out)


def test_cli_with_the_default_process_pool(tmp_path, capsys):
    out = tmp_path / "s.csv"
    argv = ["sweep", "--out", str(out), "--topology", "MPF", "--mps", "3", "--penetration", "0.3", "--seeds", "2",
            "--n-vehicles", "8", "--duration", "4", "--workers", "2", "--json"]
    assert main(argv) == 0
    captured = capsys.readouterr()
    assert json.loads(captured.out)["ran"] == 2 and "2/2 runs" in captured.err
    assert main(argv) == 0
    assert json.loads(capsys.readouterr().out)["skipped"] == 2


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
    ["--hdv", "cacc"], ["--workers", "0"],
])
def test_cli_bad_input_exit_2(tmp_path, capsys, argv):
    code = main(["sweep", "--out", str(tmp_path / "x.csv"), "--duration", "2", *argv])
    assert code == 2 and capsys.readouterr().err.startswith("symplatoon: error: ")


def test_ctrl_c_stops_the_process_pool_sweep_at_once_and_it_resumes(tmp_path):
    import os
    import signal
    import subprocess
    import sys
    import time

    out = tmp_path / "sweep.csv"
    command = [sys.executable, "-m", "symplatoon", "sweep", "--out", str(out), "--topology", "MSL", "--mps", "4",
               "--penetration", "0.2", "0.4", "--seeds", "60", "--n-vehicles", "30", "--duration", "60",
               "--workers", "2", "--chunk", "1", "--no-progress"]
    # a new session, as a terminal's foreground job: Ctrl-C reaches the whole process group
    sweep = subprocess.Popen(command, stderr=subprocess.PIPE, text=True, start_new_session=True)
    deadline = time.monotonic() + 120
    while time.monotonic() < deadline and (not out.exists() or len(out.read_text().splitlines()) < 4):
        time.sleep(0.1)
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
    assert 3 <= finished < 120
    resumed = subprocess.run([*command, "--json"], capture_output=True, text=True, check=True)
    assert json.loads(resumed.stdout)["skipped"] == finished and len(read_rows(out)) == 120
