"""Closed-form equilibria ``s(v)`` of the built-in models, solved by sympy once and shipped.

``sympy.solve`` of the OVM's cosine branch takes 0.6-1.2 s, paid again by every new model instance
(``ovm()``, ``with_parameters``): most of the start-up of a command. The solutions depend only on the
*symbolic* law (the parameters stay symbols), so they are solved here once per built-in law, written
to :mod:`symplatoon.models._equilibrium_table` (sympy's ``srepr``, keyed by the SHA-256 of the
branch's ``srepr``) and substituted at run time. A law not in the table (a user's, or the same law
printed differently by another sympy version) is solved as before; either way every candidate is
checked against the residual ``f(s*, 0, v) = 0`` and the spacing range before it is used, and
``tests/models/test_equilibria.py`` checks that the table is what sympy solves today.

Regenerate after changing a built-in model::

    python -m symplatoon.models._equilibria_build
"""

from __future__ import annotations

import hashlib

import sympy as sp

from ._equilibrium_table import TABLE

__all__: list[str] = []


def branch_key(branch: sp.Expr) -> str:
    """The table key of one branch of ``f(s, 0, v)``: SHA-256 of its ``srepr``."""
    return hashlib.sha256(sp.srepr(branch).encode()).hexdigest()


def shipped_solutions(branch: sp.Expr) -> list[sp.Expr] | None:
    """The shipped solutions ``s(v; theta)`` of ``branch = 0``, or None if the branch is not in the table."""
    texts = TABLE.get(branch_key(branch))
    if texts is None:
        return None
    return [sp.sympify(text) for text in texts]  # trusted: written by build_table from sympy's own srepr


def symbolic_branches(acceleration: sp.Expr, ds: sp.Symbol, s: sp.Symbol) -> list[sp.Expr]:
    """The Piecewise branches of ``f(s, 0, v)`` (parameters as symbols) that depend on the gap."""
    folded = sp.piecewise_fold(acceleration.subs(ds, 0))
    branches = [arg.expr for arg in folded.args] if isinstance(folded, sp.Piecewise) else [folded]
    return [branch for branch in branches if s in branch.free_symbols]
