"""The composition layer sits below both branches: the simulator loads neither the criterion nor the LMIs."""

from __future__ import annotations

import subprocess
import sys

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
