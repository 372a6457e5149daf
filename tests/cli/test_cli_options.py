"""Options the command line used to ignore or override silently, progress bars, and help that names only real options."""

from __future__ import annotations

import argparse
import json
import re

import pytest

from symplatoon.cli import build_parser, main

#: An option token in running text: ``--name`` not glued to a word before it.
OPTION = re.compile(r"(?<![\w-])--[a-z][a-z0-9-]*")
#: ``CMD --option`` or ``CMD1/CMD2 --option``: an option named for other commands.
QUALIFIED = re.compile(r"((?:[a-z][a-z-]*/)*[a-z][a-z-]*) (--[a-z][a-z0-9-]*)")


def run(capsys, *argv):
    code = main(list(argv))
    out, err = capsys.readouterr()
    return code, out, err


def _commands() -> dict[str, argparse.ArgumentParser]:
    parser = build_parser()
    action = next(a for a in parser._actions if isinstance(a, argparse._SubParsersAction))
    return dict(action.choices)


def _unknown_options(text: str, own: argparse.ArgumentParser, commands: dict[str, argparse.ArgumentParser]) -> list[str]:
    """The option tokens of ``text`` that no command it names (``own`` when it names none) accepts exactly."""
    missing = []
    for match in OPTION.finditer(text):
        option = match.group()
        owners = [own]
        qualified = next((q for q in QUALIFIED.finditer(text) if q.start(2) == match.start()), None)
        if qualified is not None and all(name in commands for name in qualified.group(1).split("/")):
            owners = [commands[name] for name in qualified.group(1).split("/")]
        missing += [f"{option} (at ...{text[max(0, match.start() - 60):match.end()]!r})"
                    for parser in owners if option not in parser._option_string_actions]
    return missing


def test_every_option_a_sub_command_s_help_names_exists(monkeypatch):
    monkeypatch.setenv("COLUMNS", "100000")  # no wrapping: argparse may break a long option at its hyphens
    commands = _commands()
    assert len(commands) >= 13
    for name, parser in commands.items():
        text = parser.format_help()
        assert len(OPTION.findall(text)) >= 3, name  # the test reads the options (--help at least)
        assert _unknown_options(text, parser, commands) == [], name


def test_every_option_the_top_level_help_names_exists(monkeypatch):
    monkeypatch.setenv("COLUMNS", "100000")
    commands = _commands()
    parser = build_parser()
    for line in parser.format_help().splitlines():
        words = line.split()
        own = commands[words[0]] if line.startswith("    ") and words and words[0] in commands else parser
        assert _unknown_options(line, own, commands) == [], line


def test_the_help_check_catches_a_lie():
    commands = _commands()
    split = commands["split"]
    assert _unknown_options("unless --per-realization-gains", split, commands)  # split takes no such option
    assert not _unknown_options("written by `symplatoon optimize --out`", split, commands)
    assert _unknown_options("load it with critical/region --gains", split, commands)  # region has no --gains
    assert not _unknown_options("load it with critical/stability --gains", split, commands)


@pytest.mark.parametrize("command", ["lcc", "region"])
def test_lcc_and_region_help_name_every_hdv_model_they_take(command, monkeypatch, capsys):
    monkeypatch.setenv("COLUMNS", "100000")
    help_line = next(line for line in _commands()[command].format_help().splitlines() if line.strip().startswith("--hdv HDV"))
    assert "ovm, idm or range" in help_line
    code, out, _ = run(capsys, "lcc", "--ahead", "1", "--behind", "1", "--gain", "-1:0.5:0.5", "--hdv", "range",
                       "--json")
    assert code == 0 and json.loads(out)["hdv"] == "range"


# -- a single-valued option given twice ------------------------------------------------------------------------------

@pytest.mark.parametrize("argv, message", [
    (["critical", "--topology", "MSL", "--mps", "4", "--hdv-delay", "0.3", "--hdv-delay", "0.5"],
     "argument --hdv-delay: given twice (0.3 and then 0.5); give it once"),
    (["critical", "--topology", "MSL", "--mps", "4", "--mps", "6"], "argument --mps: given twice (4 and then 6)"),
    (["critical", "--topology", "MSL", "--topology", "MPF", "--mps", "4"], "argument --topology: given twice"),
    (["stability", "--topology", "MSL", "--mps", "4", "--penetration", "0.2", "--penetration", "0.3"],
     "argument --penetration: given twice (0.2 and then 0.3)"),
    (["lcc", "--ahead", "1", "--behind", "1", "--v-eq", "15", "--v-eq", "20"], "argument --v-eq: given twice"),
    (["region", "--ahead", "1", "--behind", "1", "--vary", "1", "--mu-range", "-1", "1", "--mu-range", "-2", "2",
      "--k-range", "-1", "1", "--step", "0.5"],
     "argument --mu-range: given twice (-1 1 and then -2 2); give it once, with all its values"),
    (["sweep", "--out", "x.csv", "--hdv-delay", "0", "0.3", "--hdv-delay", "0.5"],
     "argument --hdv-delay: given twice (0 0.3 and then 0.5); give it once, with all its values"),
    (["linearize", "--model", "ovm", "--model", "idm", "--v-eq", "15"], "argument --model: given twice (ovm and then idm)"),
    (["simulate", "--topology", "MSL", "--mps", "4", "--penetration", "0.2", "--seed", "1", "--seed", "2"],
     "argument --seed: given twice (1 and then 2)"),
])
def test_a_single_valued_option_given_twice_is_refused(capsys, tmp_path, monkeypatch, argv, message):
    monkeypatch.chdir(tmp_path)
    code, out, err = run(capsys, *argv)
    assert code == 2 and out == "" and err == f"symplatoon: error: {err.split('error: ', 1)[1]}"
    assert err.count("\n") == 1 and message in err
    assert list(tmp_path.iterdir()) == []


def test_repeatable_and_multi_valued_options_keep_working():
    parser = build_parser()
    sweep = parser.parse_args(["sweep", "--out", "x.csv", "--hdv-delay", "0", "0.3", "--mps", "4", "6"])
    assert sweep.hdv_delay == [0.0, 0.3] and sweep.mps == [4, 6]
    lcc = parser.parse_args(["lcc", "--ahead", "2", "--behind", "1", "--gain", "-2:1:-1", "--gain", "1:0.5:0",
                             "--hdv-param", "alpha=0.5", "--hdv-param", "beta=0.8", "--json", "--json"])
    assert lcc.gain == ["-2:1:-1", "1:0.5:0"] and lcc.hdv_param == ["alpha=0.5", "beta=0.8"] and lcc.json
    # every parse starts afresh: the same parser takes the option again in a new command line
    assert parser.parse_args(["linearize", "--model", "ovm", "--v-eq", "15"]).v_eq == 15.0
    assert parser.parse_args(["linearize", "--model", "ovm", "--v-eq", "16"]).v_eq == 16.0


# -- options without the option they qualify --------------------------------------------------------------------------

@pytest.mark.parametrize("argv, message", [
    (["critical", "--topology", "MSL", "--mps", "4", "--robust-param", "alpha"],
     "--robust-param alpha: names a parameter of the robust box, which needs --robust PERCENT; got no --robust"),
    (["critical", "--topology", "MSL", "--mps", "4", "--samples", "100"],
     "--samples 100: the Monte Carlo samples of heterogeneous drivers need --hdv-spread/--hdv-values; got neither"),
    (["stability", "--topology", "MSL", "--mps", "4", "--penetration", "0.3", "--seed", "3"],
     "--seed 3: the Monte Carlo samples of heterogeneous drivers need --hdv-spread/--hdv-values; got neither"),
    (["split", "--mps", "2", "--samples", "10", "--seed", "1"], "--samples 10 and --seed 1: the Monte Carlo samples"),
    (["split", "--mps", "2", "--figure", "out.txt"],
     "--figure out.txt: expected a figure extension matplotlib writes (.png, .pdf, .svg, "),
    (["split", "--mps", "2", "--figure", "out"], "--figure out: expected a figure extension matplotlib writes"),
    (["sweep", "--out", "x.csv", "--chunk", "0"], "--chunk must be >= 1 (seeds per task); got 0"),
])
def test_an_ignored_option_is_refused_in_one_line_and_nothing_is_written(capsys, tmp_path, monkeypatch, argv, message):
    monkeypatch.chdir(tmp_path)
    code, out, err = run(capsys, *argv)
    assert code == 2 and out == ""
    assert err.count("\n") == 1 and err.startswith("symplatoon: error: ") and message in err
    assert list(tmp_path.iterdir()) == []


def test_samples_and_seed_with_drivers_are_used(capsys):
    argv = ["critical", "--topology", "MSL", "--mps", "3", "--hdv-spread", "alpha=0.5:0.7", "--json"]
    default = json.loads(run(capsys, *argv)[1])
    assert json.loads(run(capsys, *argv, "--samples", "256", "--seed", "0")[1]) == default  # the defaults, spelled out


# -- split: the figure's format, no best without a stable split -------------------------------------------------------

@pytest.mark.slow
@pytest.mark.parametrize("name, magic", [("f.svg", b"<?xml"), ("f.PDF", b"%PDF"), ("f.png", b"\x89PNG")])
def test_split_figure_is_written_in_the_format_its_extension_names(capsys, tmp_path, monkeypatch, name, magic):
    from symplatoon.cli import split

    monkeypatch.setattr(split, "FIGURE_MPS", (2, 3))  # the figure's M = 2..10 takes half a minute
    code, out, _ = run(capsys, "split", "--mps", "2", "--figure", str(tmp_path / name), "--no-progress")
    assert code == 0 and f"wrote {tmp_path / name}" in out
    assert (tmp_path / name).read_bytes().startswith(magic)
    assert [p.name for p in tmp_path.iterdir()] == [name]


def test_split_marks_no_best_when_no_split_is_stable_and_says_why(capsys):
    from symplatoon.setup import TrafficSetup
    from symplatoon.traffic.delays import Delays
    from symplatoon.criterion.spectra import subsystem_model

    # independently: with tau = 0.8 s the OVM HDV itself has a root in the right half plane
    assert subsystem_model(TrafficSetup(delays=Delays(hdv=0.8)), "hdv").spectral_abscissa > 0
    code, out, _ = run(capsys, "split", "--mps", "2", "--hdv-delay", "0.8", "--no-progress")
    assert code == 0 and "<- best" not in out
    assert "no best split: no split is string stable below p = 1" in out
    assert "the independent HDV is not internally stable" in out
    payload = json.loads(run(capsys, "split", "--mps", "2", "--hdv-delay", "0.8", "--json")[1])
    assert [row["critical_penetration"] for row in payload["rows"]] == [1.0] * 4
    assert not any(row["best"] for row in payload["rows"]) and payload["reason"].startswith("no split is string")
    stable = json.loads(run(capsys, "split", "--mps", "2", "--json")[1])
    assert sum(row["best"] for row in stable["rows"]) == 1 and stable["reason"] == ""


# -- progress bars ----------------------------------------------------------------------------------------------------

REGION = ["region", "--ahead", "1", "--behind", "1", "--vary", "1", "--mu-range", "-2", "2", "--k-range", "-2", "2",
          "--step", "0.5", "--json"]


@pytest.mark.slow
@pytest.mark.parametrize("argv, bar", [
    (REGION, "region map"),
    (["split", "--mps", "2", "--json"], "splits of M = 2"),
    (["critical", "--topology", "CACC", "--mps", "4", "--robust", "10", "--robust-param", "alpha", "--json"],
     "robust points"),
])
def test_long_work_draws_a_bar_on_stderr_and_json_stays_clean(capsys, argv, bar):
    code, out, err = run(capsys, *argv)
    assert code == 0 and json.loads(out)
    assert bar in err and re.search(r"\d+/\d+ \[\d\d:\d\d<", err)  # tqdm: count/total [elapsed<left, rate]
    code, quiet, err = run(capsys, *argv, "--no-progress")
    assert code == 0 and err == "" and json.loads(quiet) == {**json.loads(out), **{
        k: json.loads(quiet)[k] for k in ("seconds",) if k in json.loads(out)}}
