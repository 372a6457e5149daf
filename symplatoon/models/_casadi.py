"""Translate a sympy expression tree into a CasADi expression (for automatic differentiation)."""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

import sympy as sp

from ..errors import ModelError

_UNARY = {
    sp.sin: "sin", sp.cos: "cos", sp.tan: "tan", sp.asin: "asin", sp.acos: "acos", sp.atan: "atan",
    sp.sinh: "sinh", sp.cosh: "cosh", sp.tanh: "tanh", sp.exp: "exp", sp.log: "log",
    sp.Abs: "fabs", sp.sign: "sign", sp.floor: "floor", sp.ceiling: "ceil",
}
_RELATIONAL = {
    sp.StrictLessThan: lambda a, b: a < b, sp.LessThan: lambda a, b: a <= b,
    sp.StrictGreaterThan: lambda a, b: a > b, sp.GreaterThan: lambda a, b: a >= b,
    sp.Equality: lambda a, b: a == b, sp.Unequality: lambda a, b: a != b,
}


def sympy_to_casadi(expr: sp.Basic, variables: Mapping[sp.Symbol, Any]) -> Any:
    """Rebuild ``expr`` with CasADi operations, mapping each free symbol through ``variables``.

    Supports arithmetic, powers, the elementary functions, ``Min``/``Max``, relations,
    ``And``/``Or``/``Not`` and ``Piecewise`` (as nested ``if_else``). Anything else raises
    :class:`~symplatoon.errors.ModelError` naming the construct.
    """
    import casadi

    def convert(node: sp.Basic) -> Any:
        if node.is_Symbol:
            if node not in variables:
                raise ModelError(f"symbol {node} has no CasADi counterpart")
            return variables[node]
        if node is sp.true:
            return 1
        if node is sp.false:
            return 0
        if node.is_Number or node.is_NumberSymbol:
            return float(node)
        if node.is_Add:
            result = convert(node.args[0])
            for arg in node.args[1:]:
                result = result + convert(arg)
            return result
        if node.is_Mul:
            result = convert(node.args[0])
            for arg in node.args[1:]:
                result = result * convert(arg)
            return result
        if node.is_Pow:
            base, exponent = node.args
            if exponent == sp.Rational(1, 2):
                return casadi.sqrt(convert(base))
            return convert(base) ** convert(exponent)
        if node.func in _UNARY:
            return getattr(casadi, _UNARY[node.func])(convert(node.args[0]))
        if isinstance(node, (sp.Min, sp.Max)):
            combine = casadi.fmin if isinstance(node, sp.Min) else casadi.fmax
            result = convert(node.args[0])
            for arg in node.args[1:]:
                result = combine(result, convert(arg))
            return result
        if node.func in _RELATIONAL:
            return _RELATIONAL[node.func](convert(node.args[0]), convert(node.args[1]))
        if isinstance(node, sp.And):
            return casadi.logic_and(convert(node.args[0]), convert(sp.And(*node.args[1:])))
        if isinstance(node, sp.Or):
            return casadi.logic_or(convert(node.args[0]), convert(sp.Or(*node.args[1:])))
        if isinstance(node, sp.Not):
            return casadi.logic_not(convert(node.args[0]))
        if isinstance(node, sp.Piecewise):
            (value, condition), *rest = node.args
            if condition is sp.true or not rest:
                return convert(value)
            return casadi.if_else(convert(condition), convert(value), convert(sp.Piecewise(*rest)))
        raise ModelError(f"cannot translate {node.func.__name__} ({node}) to CasADi")

    return convert(expr)
