"""The linear commands start without sympy: the built-in models take their numbers from the compiled laws."""

from __future__ import annotations

import subprocess
import sys

import pytest

_RUN = """
import contextlib, io, sys
from symplatoon.cli import main
with contextlib.redirect_stdout(io.StringIO()) as out:
    main({argv!r})
print("sympy" in sys.modules, "critical" in out.getvalue() or "alpha" in out.getvalue() or "stable" in out.getvalue())
"""


@pytest.mark.parametrize("argv", [
    ["critical", "--topology", "MSL", "--mps", "4"],
    ["critical", "--topology", "MPF", "--mps", "3", "--hdv", "idm", "--json"],
    ["stability", "--topology", "MSL", "--mps", "4", "--penetration", "0.3"],
    ["linearize", "--model", "range", "--v-eq", "12"],
])
def test_a_linear_command_imports_no_sympy(argv):
    done = subprocess.run([sys.executable, "-c", _RUN.format(argv=argv)], capture_output=True, text=True, check=True)
    imported, printed = done.stdout.split()
    assert printed == "True"  # the command ran and printed its result
    assert imported == "False"


def test_something_symbolic_imports_sympy_on_first_use():
    code = ("import sys\nfrom symplatoon.models import ovm\nm = ovm()\nm.linearize(15.0)\n"
            "before = 'sympy' in sys.modules\nm.acceleration\nprint(before, 'sympy' in sys.modules)")
    done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert done.stdout.split() == ["False", "True"]
