"""A module imported on first use: ``from .._lazy import sympy as sp`` keeps sympy out of the start-up.

:class:`LazyModule` is a stand-in bound to a module-level name; the first attribute asked of it
imports the real module (:func:`importlib.import_module`, thread-safe) and every attribute is then
read from it. So ``sp.Expr`` in an annotation resolves for tools that evaluate annotations (Sphinx,
``typing.get_type_hints``), and code that touches ``sp.anything`` imports sympy then, not before.

Unlike the ``importlib.util.LazyLoader`` recipe of the Python documentation, nothing is placed in
``sys.modules`` until the real import happens, so ``"sympy" in sys.modules`` stays a true answer to
"was sympy imported?". Its limits: the stand-in is not a module (``isinstance(sp, ModuleType)``
is false, ``from sp import x`` is not possible) and it cannot be pickled; only attribute access is
forwarded, which is all the package uses it for.
"""

from __future__ import annotations

import importlib
from typing import Any

__all__: list[str] = []


class LazyModule:
    """Forwards attribute access to the module ``name``, importing it on the first access.

    Examples
    --------
    >>> json = LazyModule("json")
    >>> json.dumps([1, 2])
    '[1, 2]'
    """

    __slots__ = ("_name",)

    def __init__(self, name: str) -> None:
        object.__setattr__(self, "_name", name)

    def __getattr__(self, attribute: str) -> Any:
        return getattr(importlib.import_module(object.__getattribute__(self, "_name")), attribute)

    def __repr__(self) -> str:
        return f"<lazy module {object.__getattribute__(self, '_name')!r}>"


#: sympy, imported on first attribute access.
sympy = LazyModule("sympy")
