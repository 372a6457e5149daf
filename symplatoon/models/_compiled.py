"""The compiled laws of the built-in models: their numbers without sympy.

A built-in law (OVM, IDM, CACC, range policy) is declared symbolically in its module, but every
number the analyses take from it (the equilibrium gap, the partial derivatives, the spacing and
velocity intervals, the constraints) is computed by plain Python functions that
:mod:`symplatoon.models._compiled_build` wrote once into :mod:`symplatoon.models._compiled_laws`:
``sympy.lambdify`` source (numpy printer) of the symbolic acceleration, of its partials
``(f_s, f_ds, f_v)``, of the shipped closed-form equilibria ``s(v; theta)``
(:mod:`symplatoon.models._equilibria`), of the range bounds and of the constraints, with the
state ``s, ds, v`` and the parameters as arguments. Importing them needs numpy only, so a command
that only linearizes a built-in model never imports sympy; the symbolic model is built on the
first use of anything symbolic (:class:`BuiltinLaw.symbolic`).

A lazy built-in model and the same model once its expression is built both take their numbers
from here, so the Python API and the command line agree to the bit. ``tests/models/test_compiled.py``
checks that regenerating gives the shipped file.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from functools import lru_cache
from typing import Any

__all__: list[str] = []


@dataclass(frozen=True)
class CompiledLaw:
    """The generated functions of one built-in law; ``theta`` are the parameter values in :attr:`parameters` order.

    ``acceleration(s, ds, v, *theta)`` and ``partials(s, ds, v, *theta) -> [f_s, f_ds, f_v]``
    broadcast numpy arrays; ``equilibria`` holds one ``s(v, *theta)`` per closed-form candidate
    (complex ``v`` allowed); ``spacing(*theta)`` and ``velocity(*theta)`` return ``[low, high]``;
    ``constraints`` holds one ``condition(*theta)`` per constraint of the symbolic model, in its order.
    """

    key: str
    parameters: tuple[str, ...]
    acceleration: Callable[..., Any]
    partials: Callable[..., Any]
    equilibria: tuple[Callable[..., Any], ...]
    spacing: Callable[..., Any]
    velocity: Callable[..., Any]
    constraints: tuple[Callable[..., Any], ...]


@dataclass(frozen=True)
class BuiltinLaw:
    """What a lazy built-in model needs: its compiled key, name, description and symbolic builder.

    ``symbolic()`` returns ``(acceleration, spacing_range, velocity_range, constraints)`` as
    sympy objects in the parameter symbols (it imports sympy); it is a module-level function, so
    a model holding this pickles by reference.
    """

    key: str
    name: str
    description: str
    symbolic: Callable[[], tuple[Any, Any, Any, Any]]

    @property
    def compiled(self) -> CompiledLaw:
        """The generated functions of this law."""
        return compiled_law(self.key)


@lru_cache(maxsize=None)
def compiled_law(key: str) -> CompiledLaw:
    """The :class:`CompiledLaw` of the built-in law ``key`` (``"ovm"``, ``"idm"``, ``"cacc"``, ``"range"``)."""
    from ._compiled_laws import LAWS

    return CompiledLaw(key=key, **LAWS[key])
