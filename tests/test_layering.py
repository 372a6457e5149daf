"""The composition layer sits below both branches: the simulator loads neither the criterion nor the LMIs."""

from __future__ import annotations

import re
import subprocess
import sys
from pathlib import Path

import pytest

CRITERION = ("symplatoon.criterion.stability", "symplatoon.criterion.spectra", "symplatoon.criterion.realization", "symplatoon.criterion.splits",
             "synthesis.lmi", "cvxpy")


def _loaded_after(statement: str, names: tuple[str, ...]) -> list[str]:
    code = f"import sys\n{statement}\nprint(' '.join(n for n in {names!r} if n in sys.modules))"
    done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    return done.stdout.split()


@pytest.mark.slow
def test_the_simulator_imports_no_criterion_and_no_lmi():
    assert _loaded_after("import symplatoon.simulation", CRITERION) == []
    # and it still runs a platoon topology end to end without them
    run = ("from symplatoon import Topology\nfrom symplatoon.simulation import SimulationConfig, simulate\n"
           "simulate(Topology.lcc(1, 1), 0.3, seed=0, n_vehicles=12, config=SimulationConfig(duration=5.0))")
    assert _loaded_after(run, CRITERION) == []


def test_the_composition_layer_imports_neither_branch():
    branches = CRITERION + ("symplatoon.simulation", "symplatoon.traffic.responses", "symplatoon.linear.state_space")
    assert _loaded_after("import symplatoon.traffic.composition, symplatoon.traffic.topology, symplatoon.setup", branches) == []


ROOT = Path(__file__).resolve().parents[1]


def _contract_layers() -> list[str]:
    tomllib = pytest.importorskip("tomllib")
    config = tomllib.loads((ROOT / "pyproject.toml").read_text())["tool"]["importlinter"]
    (layers,) = [c["layers"] for c in config["contracts"] if c["type"] == "layers"]
    return layers


def _documented_layers() -> list[str]:
    """The layer table of the docs' layout page (the README's Layout section links to it)."""
    text = (ROOT / "docs" / "layout.md").read_text()
    block = text.split("# Layout", 1)[1].split("```\n", 2)[1]
    rows = block.splitlines()[1:]  # after the header row
    return [re.split(r"\s{2,}", row.strip())[0] for row in rows if row.strip()]


def test_the_documented_layout_lists_the_contract_layers_in_order():
    assert _documented_layers() == _contract_layers()


def test_every_package_module_sits_in_a_layer():
    named = {name.strip() for layer in _contract_layers() for name in layer.split("|")}
    package = ROOT / "symplatoon"
    top = {p.stem for p in package.glob("*.py") if p.stem != "__init__"} | {
        p.parent.name for p in package.glob("*/__init__.py")}
    assert top == named


def test_the_import_contracts_are_kept():
    """Layers point down, synthesis never imports symplatoon, no import cycle (function-level imports too)."""
    pytest.importorskip("importlinter")
    code = ("import sys; from importlinter.cli import lint_imports; "
            "sys.exit(lint_imports(config_filename='pyproject.toml', no_cache=True, no_logo=True))")
    done = subprocess.run([sys.executable, "-c", code], cwd=ROOT, capture_output=True, text=True)
    assert done.returncode == 0, done.stdout + done.stderr
    assert "0 broken" in done.stdout


def test_every_sub_command_is_in_the_independence_contract():
    tomllib = pytest.importorskip("tomllib")
    config = tomllib.loads((ROOT / "pyproject.toml").read_text())["tool"]["importlinter"]
    (listed,) = [c["modules"] for c in config["contracts"] if c["type"] == "independence"]
    commands = {f"symplatoon.cli.{p.stem}" for p in (ROOT / "symplatoon" / "cli").glob("*.py") if not p.stem.startswith("_")}
    assert set(listed) == commands
