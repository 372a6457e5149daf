"""The documentation site builds with warnings as errors, and its references cover the package.

The build is the documented command, ``python -m sphinx -W --keep-going -b html docs
docs/_build/html``, run into a temporary folder once for this module (the tests that read it share
one xdist group, so ``--dist loadgroup`` builds it once). Then every name of ``symplatoon.__all__``
must have an entry in the built ``objects.inv`` under the module that defines it, and every
sub-command of the parser must have its section, with its ``--help`` usage, in the command-line
reference: a command added later appears there or this fails.
"""

from __future__ import annotations

import importlib.util
import subprocess
import sys
import zlib
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
DOCS = ROOT / "docs"


def _inventory_names(path: Path) -> dict[str, str]:
    """name -> role of an ``objects.inv`` (Sphinx's format version 2)."""
    data = path.read_bytes()
    header_end = 0
    for _ in range(4):
        header_end = data.index(b"\n", header_end) + 1
    assert data[:header_end].startswith(b"# Sphinx inventory version 2")
    names = {}
    for line in zlib.decompress(data[header_end:]).decode().splitlines():
        name, role, _ = line.split(" ", 2)
        names[name] = role
    return names


@pytest.fixture(scope="module")
def site(tmp_path_factory):
    for module in ("sphinx", "myst_nb", "numpydoc", "pydata_sphinx_theme"):
        pytest.importorskip(module)
    out = tmp_path_factory.mktemp("site")
    done = subprocess.run([sys.executable, "-m", "sphinx", "-W", "--keep-going", "-b", "html", "docs", str(out)],
                          cwd=ROOT, capture_output=True, text=True)
    return out, done




@pytest.mark.slow
@pytest.mark.xdist_group("docs_site")
def test_the_site_builds_with_warnings_as_errors(site):
    out, done = site
    assert done.returncode == 0, done.stderr[-5000:]
    assert "WARNING" not in done.stderr and "ERROR" not in done.stderr, done.stderr[-5000:]
    assert (out / "index.html").is_file() and (out / "api" / "face.html").is_file()


@pytest.mark.slow
@pytest.mark.xdist_group("docs_site")
def test_every_public_name_has_an_api_entry(site):
    import symplatoon
    from symplatoon import _EXPORTS

    out, _ = site
    documented = _inventory_names(out / "objects.inv")
    missing = [name for name in symplatoon.__all__ if f"symplatoon.{_EXPORTS[name]}.{name}" not in documented]
    assert missing == []
    assert len(symplatoon.__all__) > 200  # the face is what is checked, not an empty list


@pytest.mark.slow
@pytest.mark.xdist_group("docs_site")
def test_every_command_is_in_the_cli_reference(site):
    from symplatoon.cli import COMMANDS, build_parser

    sys.path.insert(0, str(DOCS / "_ext"))
    try:
        from symplatoon_docs import subcommands
    finally:
        sys.path.remove(str(DOCS / "_ext"))
    out, _ = site
    page = (out / "cli.html").read_text(encoding="utf-8")
    names = list(subcommands(build_parser()))
    assert len(names) == len(COMMANDS)  # one sub-command per module of COMMANDS
    for name in names:
        assert f'id="cli-{name}"' in page, name
        assert f"usage: symplatoon {name}" in page, name


@pytest.mark.slow
@pytest.mark.xdist_group("docs_site")
def test_the_notebooks_are_rendered_from_their_outputs(site):
    out, _ = site
    page = (out / "notebooks" / "04_string_stability.html").read_text(encoding="utf-8")
    assert "<img" in page  # the stored figures, not re-executed cells


def _load_inventories_script():
    spec = importlib.util.spec_from_file_location("make_inventories", DOCS / "_inventories" / "make_inventories.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


@pytest.mark.parametrize("project", sorted(_load_inventories_script().INVENTORIES))
def test_the_stored_inventories_are_the_script_s(project):
    """``docs/_inventories/*.inv`` hold what ``make_inventories.py`` writes (re-run it after editing it)."""
    script = _load_inventories_script()
    version, entries = script.INVENTORIES[project]
    stored = _inventory_names(DOCS / "_inventories" / f"{project}.inv")
    assert stored == {name: f"py:{role}" for (role, name) in entries}
