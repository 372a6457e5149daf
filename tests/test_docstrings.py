"""Every public function and class is documented with a numpydoc Examples section (run as doctests)."""

from __future__ import annotations

import importlib
import inspect
import pkgutil

import pytest

import symplatoon
import synthesis


def public_modules():
    names = []
    for package in (symplatoon, synthesis):
        names.append(package.__name__)
        for info in pkgutil.walk_packages(package.__path__, prefix=package.__name__ + "."):
            if not any(part.startswith("_") for part in info.name.split(".")) and "cli" not in info.name.split("."):
                names.append(info.name)
    return names


def public_objects():
    seen = {}
    for name in public_modules():
        module = importlib.import_module(name)
        for attr in getattr(module, "__all__", ()):
            obj = getattr(module, attr)
            if (inspect.isclass(obj) or inspect.isfunction(obj)) and obj.__module__.split(".")[0] in ("symplatoon", "synthesis"):
                seen.setdefault(f"{obj.__module__}.{obj.__qualname__}", obj)
    return sorted(seen.items())


OBJECTS = public_objects()


def test_there_are_public_objects():
    assert len(OBJECTS) > 60


@pytest.mark.parametrize("name, obj", OBJECTS, ids=[name for name, _ in OBJECTS])
def test_documented_with_examples(name, obj):
    doc = inspect.getdoc(obj)
    assert doc, f"{name} has no docstring"
    assert "Examples\n--------" in doc, f"{name} has no numpydoc Examples section"
    assert ">>> " in doc.split("Examples\n--------", 1)[1], f"{name}: the Examples section has no example"
