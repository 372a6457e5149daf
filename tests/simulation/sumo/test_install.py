"""Without the SUMO packages: one error of the package's hierarchy saying how to install them; no SUMO on import."""

from __future__ import annotations

import subprocess
import sys

import pytest

from symplatoon.cli import main
from symplatoon.errors import SymplatoonError
from symplatoon.simulation.sumo import SumoNotInstalledError
from symplatoon.simulation.sumo.install import import_libsumo


def test_missing_packages_raise_one_install_hint(monkeypatch):
    monkeypatch.setitem(sys.modules, "sumo", None)  # import then raises ImportError
    monkeypatch.setitem(sys.modules, "libsumo", None)
    with pytest.raises(SumoNotInstalledError, match=r'pip install "symplatoon\[sumo\]"') as caught:
        import_libsumo()
    assert isinstance(caught.value, SymplatoonError) and isinstance(caught.value, ImportError)


def test_the_cli_says_it_in_one_line(monkeypatch, capsys):
    monkeypatch.setitem(sys.modules, "sumo", None)
    monkeypatch.setitem(sys.modules, "libsumo", None)
    code = main(["simulate", "--topology", "MPF", "--mps", "4", "--penetration", "0.3", "--n-vehicles", "6",
                 "--duration", "5", "--hdv", "idm", "--engine", "sumo"])
    out, err = capsys.readouterr()
    assert code == 2 and out == "" and 'pip install "symplatoon[sumo]"' in err and err.count("\n") == 1


def test_importing_the_simulation_loads_no_sumo():
    code = ("import sys, symplatoon.simulation, symplatoon.simulation.sumo, symplatoon.cli; "
            "print(sorted(m for m in sys.modules if m.split('.')[0] in ('libsumo', 'traci', 'sumolib', 'sumo')))")
    done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert done.stdout.strip() == "[]"
