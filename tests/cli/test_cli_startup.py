"""Start-up cost and help texts: building the parser imports no numpy/scipy/sympy; help says what it means."""

from __future__ import annotations

import importlib
import subprocess
import sys
import textwrap

import pytest

import symplatoon
from symplatoon.cli import main

HEAVY = ("numpy", "scipy", "sympy", "synthesis", "symplatoon.criterion.stability", "symplatoon.design.lqr", "matplotlib")

_CHECK = """
import sys
{prelude}
import symplatoon.cli
symplatoon.cli.build_parser().format_help()
print(" ".join(sorted(name for name in {heavy!r} if name in sys.modules)))
"""

#: Replaces the ``sweep`` command module (owned elsewhere) by a stand-in registering the same name.
_SWEEP_STAND_IN = """
import types
stand_in = types.ModuleType("symplatoon.cli.sweep")
stand_in.register = lambda subparsers: subparsers.add_parser("sweep")
sys.modules["symplatoon.cli.sweep"] = stand_in
"""


def _heavy_modules_after_building_the_parser(prelude: str = "") -> str:
    code = _CHECK.format(prelude=textwrap.dedent(prelude), heavy=HEAVY)
    done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    return done.stdout.strip()


def test_building_the_parser_imports_no_numerical_library():
    assert _heavy_modules_after_building_the_parser(_SWEEP_STAND_IN) == ""


def test_building_the_full_parser_imports_no_numerical_library():
    assert _heavy_modules_after_building_the_parser() == ""


def test_the_package_exports_every_public_name_lazily():
    assert set(symplatoon._EXPORTS) == set(symplatoon.__all__)
    for name in symplatoon.__all__:
        assert getattr(symplatoon, name) is getattr(importlib.import_module(f"symplatoon.{symplatoon._EXPORTS[name]}"), name)
    assert symplatoon.simulation.Simulator  # sub-modules too, as with the eager imports
    with pytest.raises(AttributeError, match="no attribute 'nothing'"):
        symplatoon.nothing  # noqa: B018


def _help(capsys, command: str) -> str:
    with pytest.raises(SystemExit) as info:
        main([command, "--help"])
    assert info.value.code == 0
    return capsys.readouterr().out


def test_critical_help_shows_a_plain_percent_sign(capsys):
    text = _help(capsys, "critical")
    assert "10% grid" in text and "%%" not in text


def test_compare_controllers_help_lists_the_design_names(capsys):
    text = " ".join(_help(capsys, "compare-controllers").split())
    assert "LQR, H2, Hinf, Hinf-kK-convex, Hinf-kK-nonsmooth, delay-LQR, where K is --neighbors" in text


@pytest.mark.parametrize("command", ["critical", "stability", "simulate", "compare-controllers"])
def test_help_gives_the_bound_on_m(capsys, command):
    assert "2 <= M <= 50" in " ".join(_help(capsys, command).split())
