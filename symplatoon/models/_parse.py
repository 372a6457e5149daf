"""Model expressions from strings, without ``eval``: a whitelist walk of Python's own syntax tree.

``sympy.sympify`` and ``sympy.parse_expr`` both end in ``eval`` and sympy's documentation
says neither "should be used on unsanitized input" (``sympify("__import__('os').system(...)")``
runs the command; a restricted ``global_dict`` does not help, ``eval`` adds the builtins back).
So a string is parsed by :func:`ast.parse` and rebuilt node by node: numbers, names, the four
operations and powers (``**`` or ``^``), comparisons and ``and``/``or``/``not`` (for
``Piecewise`` conditions), tuples (``Piecewise`` branches) and calls of the functions in
:data:`STRING_FUNCTIONS`. Anything else (attributes, subscripts, lambdas, keywords, strings, ...)
is refused with a one-line :class:`~symplatoon.errors.ModelError`.
"""

from __future__ import annotations

import ast
import operator
from collections.abc import Callable, Collection
from functools import lru_cache
from types import MappingProxyType
from typing import Any

from .._lazy import sympy as sp
from ..errors import ModelError

__all__ = ["STRING_FUNCTIONS", "clip", "parse_expression"]

#: Functions a model string may call, by the name used in the string (sympy's, built on first access).
STRING_FUNCTIONS: MappingProxyType[str, Callable[..., Any]]
_FUNCTION_NAMES = ("sin", "cos", "tan", "cot", "sec", "csc", "asin", "acos", "atan", "atan2", "acot",
                   "sinh", "cosh", "tanh", "coth", "asinh", "acosh", "atanh", "exp", "log", "sqrt", "cbrt",
                   "Abs", "sign", "Min", "Max", "floor", "ceiling", "Heaviside", "erf", "Piecewise",
                   "And", "Or", "Not")
_ALIASES = {"ln": "log", "abs": "Abs", "min": "Min", "max": "Max"}
_BINARY = MappingProxyType({
    ast.Add: operator.add, ast.Sub: operator.sub, ast.Mult: operator.mul, ast.Div: operator.truediv,
    ast.Pow: operator.pow, ast.BitXor: operator.pow, ast.BitAnd: operator.and_, ast.BitOr: operator.or_,
})


@lru_cache(maxsize=1)
def _tables() -> dict[str, MappingProxyType[Any, Any]]:
    """The sympy side of the grammar, built on first use (so importing this module does not import sympy).

    ``"functions"`` is :data:`STRING_FUNCTIONS`; ``"constants"`` the named constants of a model string
    (a parameter of the same name takes precedence); ``"unary"`` and ``"compare"`` the operators.
    """
    return {
        "functions": MappingProxyType({**{name: getattr(sp, name) for name in _FUNCTION_NAMES},
                                       **{alias: getattr(sp, name) for alias, name in _ALIASES.items()}}),
        "constants": MappingProxyType({"pi": sp.pi, "E": sp.E, "I": sp.I, "oo": sp.oo, "zoo": sp.zoo,
                                       "nan": sp.nan}),
        "unary": MappingProxyType({ast.USub: operator.neg, ast.UAdd: operator.pos, ast.Not: sp.Not,
                                   ast.Invert: sp.Not}),
        "compare": MappingProxyType({ast.Lt: sp.StrictLessThan, ast.LtE: sp.LessThan, ast.Gt: sp.StrictGreaterThan,
                                     ast.GtE: sp.GreaterThan, ast.Eq: sp.Eq, ast.NotEq: sp.Ne}),
    }


def __getattr__(name: str) -> Any:
    """``STRING_FUNCTIONS`` (functions a model string may call, by the name used in the string), built on first use."""
    if name == "STRING_FUNCTIONS":
        return _tables()["functions"]
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


#: Largest exact power of two numbers evaluated (bits of the result): ``9**9**9**9`` would never end.
_MAX_POWER_BITS = 100_000


def clip(text: object, limit: int = 80) -> str:
    """``str(text)`` on one line, cut to ``limit`` characters with an ellipsis.

    Examples
    --------
    >>> clip("s" * 100, 10)
    'sssssss...'
    >>> clip("a\\nb")
    'a b'
    """
    flat = " ".join(str(text).split())
    return flat if len(flat) <= limit else flat[: limit - 3] + "..."


def parse_expression(text: str, argument: str, names: Collection[str],
                     of: str = "s, ds, v and the parameters") -> sp.Basic:
    """The sympy object written in ``text``; ``names`` (parameters and states) become symbols.

    Other names become symbols too (the caller reports them as unknown), except the
    constants ``pi``, ``E``, ``I``, ``oo``, ``zoo`` and ``nan``. ``argument`` names the
    argument in error messages and ``of`` what the formula may use.

    Raises
    ------
    ModelError
        ``text`` is not a Python expression, or uses a construct other than the above.

    Examples
    --------
    >>> parse_expression("k*(s - 2*v)^2 + ds", "acceleration", {"k", "s", "ds", "v"})
    ds + k*(s - 2*v)**2
    >>> try:
    ...     parse_expression("().__class__", "acceleration", {"s"})
    ... except ModelError as exc:
    ...     print(exc)
    acceleration must be a formula in s, ds, v and the parameters; got '().__class__' (attribute access is not allowed)
    """
    def refuse(reason: str) -> ModelError:
        return ModelError(f"{argument} must be a formula in {of}; got {clip(text)!r} ({reason})")

    if not text.strip():
        raise refuse("empty")
    try:
        # ``^`` means power, as in sympify; replaced before parsing, where it would bind as xor
        tree = ast.parse(text.strip().replace("^", "**"), mode="eval")
    except SyntaxError as exc:
        position = f" at column {exc.offset}" if exc.offset else ""
        raise refuse(f"{exc.msg}{position}") from None
    except (ValueError, RecursionError, MemoryError) as exc:
        raise refuse(type(exc).__name__) from None
    try:
        return _Builder(frozenset(names), refuse).visit(tree.body)
    except ModelError:
        raise
    except RecursionError:
        raise refuse("nested too deeply") from None
    except Exception as exc:  # noqa: BLE001 - sympy raises many kinds on ill-typed operands
        reason = str(exc).strip().splitlines()[0] if str(exc).strip() else type(exc).__name__
        raise refuse(clip(reason)) from None


class _Builder:
    """Rebuild a whitelisted :mod:`ast` expression as sympy objects."""

    def __init__(self, names: frozenset[str], refuse: Callable[[str], ModelError]) -> None:
        self.names = names
        self.refuse = refuse
        self.tables = _tables()

    def visit(self, node: ast.AST) -> Any:
        method = getattr(self, f"visit_{type(node).__name__}", None)
        if method is None:
            raise self.refuse(f"{_describe(node)} is not allowed")
        return method(node)

    def visit_Constant(self, node: ast.Constant) -> Any:
        value = node.value
        if isinstance(value, bool):
            return sp.true if value else sp.false
        if isinstance(value, int):
            return sp.Integer(value)
        if isinstance(value, float):
            return sp.Float(value)
        raise self.refuse(f"the literal {clip(repr(value), 20)} is not a real number")

    def visit_Name(self, node: ast.Name) -> Any:
        name = node.id
        if name in self.names:
            return sp.Symbol(name)
        if name.startswith("_"):
            raise self.refuse(f"names may not start with an underscore: {name!r}")
        if name in self.tables["constants"]:
            return self.tables["constants"][name]
        if name in self.tables["functions"]:
            raise self.refuse(f"the function {name} must be called with arguments")
        return sp.Symbol(name)

    def visit_BinOp(self, node: ast.BinOp) -> Any:
        function = _BINARY.get(type(node.op))
        if function is None:
            raise self.refuse(f"the operator {type(node.op).__name__} is not allowed")
        left, right = self.visit(node.left), self.visit(node.right)
        if function is operator.pow:
            self._check_power(left, right)
        return function(left, right)

    def _check_power(self, base: Any, exponent: Any) -> None:
        if not (isinstance(base, sp.Rational) and isinstance(exponent, sp.Rational)):
            return
        bits = max(abs(base.p).bit_length(), abs(base.q).bit_length())
        if abs(exponent) * bits > _MAX_POWER_BITS:
            raise self.refuse(f"the power {clip(base, 20)}**{clip(exponent, 20)} is too large to evaluate")

    def visit_UnaryOp(self, node: ast.UnaryOp) -> Any:
        return self.tables["unary"][type(node.op)](self.visit(node.operand))

    def visit_BoolOp(self, node: ast.BoolOp) -> Any:
        combine = sp.And if isinstance(node.op, ast.And) else sp.Or
        return combine(*(self.visit(value) for value in node.values))

    def visit_Compare(self, node: ast.Compare) -> Any:
        operands = [self.visit(node.left)] + [self.visit(c) for c in node.comparators]
        relations = []
        for op, left, right in zip(node.ops, operands, operands[1:]):
            relation = self.tables["compare"].get(type(op))
            if relation is None:
                raise self.refuse(f"the comparison {type(op).__name__} is not allowed")
            relations.append(relation(left, right))
        return relations[0] if len(relations) == 1 else sp.And(*relations)

    def visit_Tuple(self, node: ast.Tuple) -> tuple[Any, ...]:
        return tuple(self.visit(element) for element in node.elts)

    def visit_Call(self, node: ast.Call) -> Any:
        if not isinstance(node.func, ast.Name):
            raise self.refuse(f"{_describe(node.func)} is not allowed")
        if node.func.id not in self.tables["functions"]:
            raise self.refuse(f"unknown function {clip(node.func.id, 30)!r}; the allowed ones are "
                              "listed in symplatoon.models.STRING_FUNCTIONS")
        if node.keywords or any(isinstance(arg, ast.Starred) for arg in node.args):
            raise self.refuse(f"{node.func.id}() takes positional arguments only")
        return self.tables["functions"][node.func.id](*(self.visit(arg) for arg in node.args))


def _describe(node: ast.AST) -> str:
    """A short phrase for an :mod:`ast` node kind (``"an attribute access"``, ...)."""
    kinds = {"Attribute": "attribute access", "Subscript": "indexing", "Lambda": "lambda",
             "List": "a list", "Dict": "a dict", "Set": "a set", "JoinedStr": "an f-string",
             "NamedExpr": "assignment", "IfExp": "if-else (use Piecewise)",
             "ListComp": "a comprehension", "GeneratorExp": "a generator", "Await": "await",
             "Starred": "unpacking"}
    return kinds.get(type(node).__name__, type(node).__name__)
