"""The suite's guard against python/cpython#126775 (tests/conftest.py): an entry of ``linecache`` collected while
``checkcache`` passes over the cache (sympy's lambdified functions) does not fail the doctest that happens to run."""

from __future__ import annotations

import linecache

import pytest


def test_checkcache_survives_an_entry_collected_mid_pass(monkeypatch: pytest.MonkeyPatch) -> None:
    class Vanishing(dict):
        """A cache whose entry ``<gone>`` is collected the moment ``checkcache`` reaches it."""

        def __getitem__(self, key: str) -> object:
            if key == "<gone>" and key in self:
                del self[key]
                raise KeyError(key)
            return super().__getitem__(key)

    cache = Vanishing({"<gone>": (1, None, ["x\n"], "<gone>"), "<kept>": (1, None, ["y\n"], "<kept>")})
    monkeypatch.setattr(linecache, "cache", cache)
    linecache.checkcache()
    assert "<gone>" not in cache and "<kept>" in cache  # entries without a file on disk (mtime None) are kept
