"""The face: every public name of every public module is an attribute of ``symplatoon``, the same object."""

from __future__ import annotations

import ast
import importlib
from pathlib import Path

import pytest

import symplatoon as sp

PACKAGE = Path(sp.__file__).resolve().parent


def _public_modules() -> list[str]:
    """Dotted names of the modules below the command line whose path has no private part."""
    found = []
    for path in sorted(PACKAGE.rglob("*.py")):
        parts = list(path.relative_to(PACKAGE).with_suffix("").parts)
        if parts[-1] == "__init__":
            parts = parts[:-1]
        if not parts or parts[0] in ("cli", "__main__") or any(part.startswith("_") for part in parts):
            continue
        found.append("symplatoon." + ".".join(parts))
    return found


def _defined_exports(module: str) -> list[str]:
    """The names of ``module.__all__`` the module defines itself, or re-exports from a private module."""
    path = PACKAGE.joinpath(*module.split(".")[1:])
    path = path / "__init__.py" if path.is_dir() else path.with_suffix(".py")
    tree = ast.parse(path.read_text(encoding="utf-8"))
    defined, exports = set(), []
    for node in tree.body:
        if isinstance(node, (ast.FunctionDef, ast.ClassDef)):
            defined.add(node.name)
        elif isinstance(node, (ast.Assign, ast.AnnAssign)):
            targets = node.targets if isinstance(node, ast.Assign) else [node.target]
            names = [t.id for t in targets if isinstance(t, ast.Name)]
            if names == ["__all__"]:
                exports = ast.literal_eval(node.value)
            defined.update(names)
    private = {alias.asname or alias.name for node in tree.body if isinstance(node, ast.ImportFrom)
               and node.module and node.module.split(".")[-1].startswith("_") for alias in node.names}
    return [name for name in exports if name in defined or name in private]


MODULES = _public_modules()


@pytest.mark.parametrize("module", MODULES)
def test_every_public_name_is_on_the_face(module):
    names = _defined_exports(module)
    imported = importlib.import_module(module)
    missing = [name for name in names if name not in sp.__all__]
    assert not missing, f"{module}: not exported by symplatoon: {missing}"
    assert all(getattr(sp, name) is getattr(imported, name) for name in names)


def test_the_face_exports_nothing_else_and_no_name_twice():
    owners: dict[str, list[str]] = {}
    for module in MODULES:
        for name in _defined_exports(module):
            owners.setdefault(name, []).append(module)
    assert {name: where for name, where in owners.items() if len(where) > 1} == {}
    assert sorted(sp.__all__) == sorted(owners) and len(set(sp.__all__)) == len(sp.__all__)


def test_the_face_names_the_everyday_objects():
    for name in ("Delays", "DriverPopulation", "H2Design", "HinfDesign", "range_policy", "simulate",
                 "SimulationResult", "analyze_lcc", "region_map", "optimize_gains", "FrequencyGrid", "TrafficSetup"):
        assert callable(getattr(sp, name)), name
    with pytest.raises(AttributeError, match="has no attribute 'not_a_name'"):
        sp.not_a_name  # noqa: B018
