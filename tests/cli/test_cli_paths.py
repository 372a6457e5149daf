"""Output paths of ``simulate --out`` and ``reproduce --out``: checked before any work, one line, exit 2, nothing written."""

from __future__ import annotations

import os
from pathlib import Path

import pytest

import symplatoon.simulation
import symplatoon.criterion.stability
from symplatoon.cli import main, reproduce
from symplatoon.cli._output import output_directory, output_file
from symplatoon.errors import ParameterError

SIMULATE = ["simulate", "--topology", "MSL", "--mps", "4", "--penetration", "0.2", "--n-vehicles", "10",
            "--duration", "10"]


def _snapshot(folder: Path) -> list[tuple[str, bytes | None]]:
    return sorted((str(p.relative_to(folder)), p.read_bytes() if p.is_file() else None) for p in folder.rglob("*"))


def _bad_folders(tmp_path: Path) -> list[tuple[str, str]]:
    """(``--out`` value, expected message) for every kind of unusable output folder."""
    (tmp_path / "a_file").write_text("keep me")
    return [
        ("", "--out must name a folder; got ''"),
        ("   ", "--out must name a folder; got '   '"),
        (str(tmp_path / "a_file"), "--out must be a folder; got the file"),
        (str(tmp_path / "missing" / "out"), "the parent folder"),
        (str(tmp_path / "a_file" / "out"), "a_file is not a folder"),
        ("/proc/symplatoon-out", "cannot create files in /proc"),  # unwritable, for root too
    ]


class WorkStarted(AssertionError):
    """Raised by the patched simulator / analysis: the path check came too late."""


def _forbid_work(monkeypatch):
    def boom(*args, **kwargs):
        raise WorkStarted("the work started before --out was checked")

    monkeypatch.setattr(symplatoon.simulation, "Simulator", boom)
    monkeypatch.setattr(symplatoon.criterion.stability, "TrafficSetup", boom)
    monkeypatch.setattr(reproduce, "STAGES", (boom,))


@pytest.mark.parametrize("command", ["simulate", "reproduce"])
@pytest.mark.parametrize("case", range(6))
def test_bad_out_fails_first_in_one_line_and_writes_nothing(tmp_path, capsys, monkeypatch, command, case):
    value, message = _bad_folders(tmp_path)[case]
    before = _snapshot(tmp_path)
    _forbid_work(monkeypatch)
    argv = (SIMULATE if command == "simulate" else ["reproduce"]) + ["--out", value]
    monkeypatch.chdir(tmp_path)  # "" must not mean "here"
    code = main(argv)
    out, err = capsys.readouterr()
    assert code == 2 and out == ""
    assert err.startswith("symplatoon: error: ") and err.count("\n") == 1 and message in err, err
    assert _snapshot(tmp_path) == before
    assert not Path("/proc/symplatoon-out").exists()


@pytest.mark.skipif(os.geteuid() == 0, reason="root may write into a read-only folder")
def test_read_only_folder_is_refused(tmp_path, capsys, monkeypatch):
    locked = tmp_path / "locked"
    locked.mkdir(mode=0o555)
    _forbid_work(monkeypatch)
    assert main(SIMULATE + ["--out", str(locked / "out")]) == 2
    assert "permission denied" in capsys.readouterr().err
    assert list(locked.iterdir()) == []


def test_simulate_creates_the_folder_but_not_its_parents(tmp_path, capsys):
    assert main(SIMULATE + ["--out", str(tmp_path / "run")]) == 0
    assert sorted(p.name for p in (tmp_path / "run").iterdir()) == ["trajectories.npz", "velocity.png"]
    capsys.readouterr()


def test_reproduce_into_an_existing_folder_keeps_the_neighbors_clean(tmp_path, capsys, monkeypatch):
    out = tmp_path / "results"
    out.mkdir()
    (out / "notes.txt").write_text("mine")

    def stage(folder, setup, report):
        report("writing a stand-in")
        (folder / "fig.txt").write_text("figure")
        return [folder / "fig.txt"], "table"

    monkeypatch.setattr(reproduce, "STAGES", (stage,))
    assert main(["reproduce", "--out", str(out)]) == 0
    captured = capsys.readouterr()
    assert sorted(p.name for p in out.iterdir()) == ["fig.txt", "notes.txt"]  # no staging folder left
    assert sorted(p.name for p in tmp_path.iterdir()) == ["results"]
    assert captured.err == "symplatoon: writing a stand-in\n" and "table" in captured.out


@pytest.mark.parametrize("kind", ["new", "existing"])
def test_output_file_accepts_a_new_or_regular_file(tmp_path, kind):
    target = tmp_path / "sweep.csv"
    if kind == "existing":
        target.write_text("a,b\n")
    assert output_file(str(target), "--out") == target
    assert sorted(p.name for p in tmp_path.iterdir()) == ([] if kind == "new" else ["sweep.csv"])


def test_output_file_refuses_every_unusable_path(tmp_path):
    (tmp_path / "a_file").write_text("x")
    (tmp_path / "a_folder").mkdir()
    cases = [
        ("", "--out must name a file; got ''"),
        (str(tmp_path / "a_folder"), "--out must be a file; got the folder"),
        (str(tmp_path / "new") + "/", "--out must name a file; got the folder name"),
        (str(tmp_path / "missing" / "sweep.csv"), "the parent folder"),
        (str(tmp_path / "a_file" / "sweep.csv"), "a_file is not a folder"),
        ("/proc/symplatoon.csv", "cannot create files in /proc"),
    ]
    before = _snapshot(tmp_path)
    for value, message in cases:
        with pytest.raises(ParameterError, match="^--out") as info:
            output_file(value, "--out")
        assert message in str(info.value)
    assert _snapshot(tmp_path) == before


def test_a_dangling_link_is_refused(tmp_path):
    (tmp_path / "link").symlink_to(tmp_path / "gone")
    for check in (output_directory, output_file):
        with pytest.raises(ParameterError, match="is a link to the missing"):
            check(tmp_path / "link", "--out")


def test_output_directory_accepts_an_existing_or_new_folder_and_creates_nothing(tmp_path):
    assert output_directory(str(tmp_path), "--out") == tmp_path
    assert output_directory(tmp_path / "new", "--out") == tmp_path / "new"
    assert list(tmp_path.iterdir()) == []
