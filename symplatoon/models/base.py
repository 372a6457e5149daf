"""Car-following models declared once, symbolically, and linearized automatically.

A model is an acceleration law ``dv/dt = f(s, ds, v; theta)`` written as a sympy
expression in the three state symbols :data:`S` (bumper-to-bumper gap, m),
:data:`DS` (``v_{i-1} - v_i``, m/s) and :data:`V` (own speed, m/s), plus named
parameters. Everything else (equilibrium, linearization, the CasADi function, the
vectorized numeric callable used by the simulator) is derived from that one
expression.

sympy is imported on first use (``sp`` is the stand-in of :mod:`symplatoon._lazy`): a built-in
model (:mod:`symplatoon.models._compiled`) builds its expression only when something symbolic is
asked of it, and :data:`S`, :data:`DS`, :data:`V` and :data:`STRING_FUNCTIONS` are created on
first access (PEP 562).
"""

from __future__ import annotations

import math
import warnings
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field, replace
from functools import cached_property, lru_cache, partial
from types import MappingProxyType
from typing import TYPE_CHECKING, Any, ClassVar, Literal

import numpy as np

from .._lazy import sympy as sp
from .._validation import real
from ..errors import EquilibriumError, ModelError, ParameterError
from ..linear.rational import RationalTransferFunction
from ._compiled import BuiltinLaw
from ._parse import clip, parse_expression

if TYPE_CHECKING:  # pragma: no cover
    import casadi

__all__ = ["S", "DS", "V", "STRING_FUNCTIONS", "Parameter", "Linearization", "CarFollowingModel", "car_following_transfer_function"]

#: Gap to the preceding vehicle (bumper to bumper), m: the real sympy symbol ``s`` (created on first access).
S: sp.Symbol
#: Velocity difference ``v_{i-1} - v_i`` (predecessor minus own), m/s: the real symbol ``ds``.
DS: sp.Symbol
#: Own velocity, m/s: the real symbol ``v``.
V: sp.Symbol
#: The functions a model string may call (:data:`symplatoon.models._parse.STRING_FUNCTIONS`).
STRING_FUNCTIONS: MappingProxyType[str, Callable[..., Any]]
#: The names of :data:`S`, :data:`DS`, :data:`V`.
_STATE_NAMES = ("s", "ds", "v")
_PUBLIC_STATE = ("S", "DS", "V")
#: The fields of :class:`CarFollowingModel` that hold sympy objects (built late by a lazy built-in).
_SYMBOLIC_FIELDS = ("acceleration", "spacing_range", "velocity_range", "constraints")

#: Absolute acceleration residual (m/s^2) below which a candidate equilibrium is accepted.
_RESIDUAL = 1e-8
#: Time budget of ``sympy.solve`` for a closed-form equilibrium; past it the numeric root is used.
_SOLVE_SECONDS = 5.0
#: Roots listed in a message before the rest are only counted.
_ROOTS_SHOWN = 5
#: Points of the spacing grid on which equilibria are searched (sign changes of ``f(s, 0, v*)``).
EQUILIBRIUM_GRID = 4001
#: Non-finite gaps of the grid re-evaluated one by one to tell an overflow from a domain error.
_OVERFLOW_PROBES = 32


@lru_cache(maxsize=1)
def _state() -> tuple[sp.Symbol, sp.Symbol, sp.Symbol]:
    """The state symbols ``(S, DS, V)``, created (and sympy imported) on first use."""
    return tuple(sp.Symbol(name, real=True) for name in _STATE_NAMES)  # type: ignore[return-value]


def __getattr__(name: str) -> Any:
    """:data:`S`, :data:`DS`, :data:`V` and :data:`STRING_FUNCTIONS`, built on first access (PEP 562)."""
    if name in _PUBLIC_STATE:
        return _state()[_PUBLIC_STATE.index(name)]
    if name == "STRING_FUNCTIONS":
        from . import _parse

        return _parse.STRING_FUNCTIONS
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


class _SolveTimeout(BaseException):
    """Raised by the SIGALRM handler of :func:`_solve_within` to stop ``sympy.solve``.

    A ``BaseException`` (like ``KeyboardInterrupt``): parts of sympy catch ``Exception`` and
    carry on, which swallowed an ``Exception``-based timeout and let a solve run for minutes.
    """


def _solve_within(expr: sp.Expr, symbol: sp.Symbol, seconds: float) -> list[Any] | None:
    """``sympy.solve(expr, symbol)``, or None if it fails or runs past ``seconds``.

    sympy can run for minutes on innocent-looking transcendental equations (an FVD law with
    ``tanh(C1 (s - lc) - C2)`` was seen to), so the attempt is bounded by ``SIGALRM`` when
    called from the main thread of a POSIX process. Elsewhere (worker threads, Windows) there
    is no safe way to interrupt sympy, and only polynomial or rational equations, which sympy
    solves quickly, are attempted; the numeric root takes over otherwise.
    """
    import signal
    import threading

    bounded = hasattr(signal, "setitimer") and threading.current_thread() is threading.main_thread()
    if not bounded and not sp.together(expr).as_numer_denom()[0].is_polynomial(symbol):
        return None

    armed = [True]

    def alarm(signum: int, frame: Any) -> None:
        if armed[0]:
            raise _SolveTimeout

    previous = signal.signal(signal.SIGALRM, alarm) if bounded else None
    if bounded:  # then every 0.1 s, in case a bare ``except`` in sympy swallowed the first alarm
        signal.setitimer(signal.ITIMER_REAL, seconds, 0.1)
    try:
        try:
            with warnings.catch_warnings():
                warnings.simplefilter("ignore")
                roots = list(sp.solve(expr, symbol))
        finally:
            armed[0] = False
            if bounded:
                signal.setitimer(signal.ITIMER_REAL, 0)
    except (_SolveTimeout, NotImplementedError, ValueError, TypeError, AttributeError):
        return None
    finally:
        if bounded:
            signal.signal(signal.SIGALRM, previous)
    return roots


@dataclass(frozen=True)
class Parameter:
    """A named model parameter with its admissible (open or closed) range.

    Examples
    --------
    >>> Parameter("alpha", 0.6, lower=0.0, unit="1/s")
    Parameter(name='alpha', value=0.6, lower=0.0, upper=None, lower_open=True, unit='1/s', description='')
    """

    name: str
    value: float
    lower: float | None = None
    upper: float | None = None
    lower_open: bool = True
    unit: str = ""
    description: str = ""

    def __post_init__(self) -> None:
        if not isinstance(self.name, str) or not self.name.isidentifier() or self.name in _STATE_NAMES:
            raise ModelError(f"parameter name must be an identifier other than s, ds, v; got {self.name!r}")
        value = real(f"parameter {self.name}", self.value, low=self.lower, high=self.upper,
                     low_open=self.lower_open)
        object.__setattr__(self, "value", value)

    @property
    def symbol(self) -> sp.Symbol:
        """The sympy symbol of this parameter (real)."""
        return sp.Symbol(self.name, real=True)


@dataclass(frozen=True)
class Linearization:
    """Linearized car-following dynamics at an equilibrium (paper eq. 4-5).

    ``d(v~)/dt = alpha1 s~ - alpha2 v~ + alpha3 v~_{i-1}`` with
    ``alpha1 = f_s``, ``alpha2 = f_ds - f_v``, ``alpha3 = f_ds`` at ``(s*, 0, v*)``.

    Examples
    --------
    >>> lin = Linearization(alpha1=0.3 * math.pi, alpha2=1.5, alpha3=0.9, s_eq=17.0, v_eq=15.0)
    >>> round(lin.hdv_stability_margin, 4), lin.is_string_stable
    (-0.445, False)
    """

    alpha1: float
    alpha2: float
    alpha3: float
    s_eq: float
    v_eq: float
    model: str = ""
    equilibrium_method: str = ""

    def __post_init__(self) -> None:
        for name in ("alpha1", "alpha2", "alpha3", "s_eq", "v_eq"):
            object.__setattr__(self, name, real(name, getattr(self, name)))

    @property
    def alphas(self) -> tuple[float, float, float]:
        """``(alpha1, alpha2, alpha3)``."""
        return (self.alpha1, self.alpha2, self.alpha3)

    @property
    def hdv_stability_margin(self) -> float:
        """``alpha2^2 - alpha3^2 - 2 alpha1``: non-negative iff a string of such vehicles is string stable."""
        return self.alpha2**2 - self.alpha3**2 - 2.0 * self.alpha1

    @property
    def is_magnitude_bounded(self) -> bool:
        """Whether ``|G(jw)| <= 1`` for all w: ``alpha2^2 - alpha3^2 - 2 alpha1 >= 0`` (the closed-form HDV criterion)."""
        return self.hdv_stability_margin >= 0.0

    @property
    def is_internally_stable(self) -> bool:
        """Whether ``s^2 + alpha2 s + alpha1`` is Hurwitz (``alpha1 > 0`` and ``alpha2 > 0``)."""
        return self.alpha1 > 0.0 and self.alpha2 > 0.0

    @property
    def is_string_stable(self) -> bool:
        """Magnitude bounded and internally stable: the one meaning of string stable in the package."""
        return self.is_magnitude_bounded and self.is_internally_stable

    def transfer_function(self) -> RationalTransferFunction:
        """``G(s) = (alpha3 s + alpha1) / (s^2 + alpha2 s + alpha1)`` (paper eq. 20, eq. 23)."""
        return car_following_transfer_function(self)

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready dictionary (keys ``s_eq``, ``v_eq``, ``alpha1``..``alpha3``, ``model``)."""
        return {"model": self.model, "v_eq": self.v_eq, "s_eq": self.s_eq, "alpha1": self.alpha1,
                "alpha2": self.alpha2, "alpha3": self.alpha3,
                "equilibrium_method": self.equilibrium_method}


def _as_parameters(parameters: Mapping[str, float] | tuple[Parameter, ...]) -> tuple[Parameter, ...]:
    if isinstance(parameters, Mapping):
        return tuple(Parameter(name, value) for name, value in parameters.items())
    result = tuple(parameters) if isinstance(parameters, (tuple, list)) else None
    if result is None or not all(isinstance(p, Parameter) for p in result):
        raise ModelError("parameters must be a mapping name -> value or a tuple of Parameter; "
                         f"got {clip(repr(parameters))}")
    return result


def _to_sympy(model: str, argument: str, value: Any, names: Any, of: str) -> sp.Basic:
    """``value`` as a sympy object: strings through :func:`parse_expression`, others by strict sympify."""
    if isinstance(value, str):
        return parse_expression(value, f"model {model}: {argument}", names, of)
    try:
        return sp.sympify(value, strict=True)
    except (sp.SympifyError, TypeError, ValueError):
        raise ModelError(f"model {model}: {argument} must be a sympy expression or a string formula "
                         f"in {of}; got {type(value).__name__} {clip(repr(value))}") from None


def _is_scalar(expr: sp.Basic) -> bool:
    return isinstance(expr, sp.Expr) and not getattr(expr, "is_Matrix", False)


def _format_roots(roots: list[float]) -> str:
    """``s = [r1, ..., r5] and N more`` for messages (a flat law can have thousands of roots)."""
    shown = ", ".join(f"{r:.6g}" for r in roots[:_ROOTS_SHOWN])
    more = f" and {len(roots) - _ROOTS_SHOWN} more" if len(roots) > _ROOTS_SHOWN else ""
    return f"s = [{shown}]{more}"


@lru_cache(maxsize=128)
def _compile_scalar(name: str, expr: sp.Expr) -> Callable[[float, float, float], float]:
    """numba-jitted scalar ``expr`` in (s, ds, v); memoized so each expression compiles once per process."""
    try:
        import numba
    except ImportError as exc:
        raise ModelError(f"model {name}: compiling the acceleration needs numba "
                         "(pip install 'symplatoon[fast]')") from exc
    signature = numba.types.float64(numba.types.float64, numba.types.float64, numba.types.float64)
    try:
        function = sp.lambdify(_state(), expr, modules="math")
        return numba.njit(signature, error_model="numpy")(function)
    except Exception as exc:  # noqa: BLE001 - sympy printers and numba typing raise many kinds
        reason = str(exc).strip().splitlines()[0] if str(exc).strip() else type(exc).__name__
        raise ModelError(f"model {name}: numba cannot compile the acceleration {expr} ({reason})") from exc


def _unbounded() -> tuple[Any, Any]:
    """The default range ``(0, oo)`` (``math.inf`` becomes sympy's ``oo`` on validation)."""
    return (0, math.inf)


@dataclass(frozen=True, eq=False)
class CarFollowingModel:
    """A car-following law ``dv/dt = f(s, ds, v; theta)`` held as a sympy expression.

    Parameters
    ----------
    name : str
        Short name used in messages and tables.
    acceleration : sympy expression or str
        In the symbols named ``s``, ``ds``, ``v`` (use :data:`S`, :data:`DS`, :data:`V`)
        and one symbol per parameter (matched by name). A string is parsed without ``eval``
        (see :mod:`symplatoon.models._parse`): numbers, names, ``+ - * / ** ^``, comparisons,
        tuples and the functions of :data:`STRING_FUNCTIONS` only.
    parameters : mapping or tuple of Parameter
        Parameter values, with their admissible ranges when given as :class:`Parameter`.
    spacing_range : (low, high)
        Open interval of gaps in which equilibria are searched; sympy expressions
        in the parameters are allowed (e.g. ``(s_min, s_max)``).
    velocity_range : (low, high)
        Open interval of velocities that admit an equilibrium (used for messages
        and as a precondition).
    constraints : tuple of sympy relationals
        Conditions on parameters that must hold (e.g. ``s_max > s_min``).
    description : str
        One line for documentation.

    Raises
    ------
    ModelError
        At construction, for what is known before any equilibrium is sought: an unparsable
        string or one using another construct, a non-scalar acceleration, symbols that are
        neither states nor parameters, undefined functions or unevaluated integrals and
        derivatives, an imaginary unit or a non-finite number, a law that depends on none of
        ``s, ds, v`` (a constant, also after sympy simplified it: ``k + 0*s`` is ``k``), and a
        law that at ``ds = 0`` does not depend on the gap (its equilibrium gap would be undetermined); malformed
        ranges or constraints.
    ParameterError
        A parameter value out of its range, or the constraints violated.

    Notes
    -----
    The built-in factories (:func:`~symplatoon.models.ovm.ovm`, ``idm``, ``cacc``, ``range_policy``)
    return instances of this class that are *lazy*: their sympy expression (the fields
    ``acceleration``, ``spacing_range``, ``velocity_range``, ``constraints``) is built through this
    constructor on first access, and their equilibria, intervals and (sympy-backend)
    linearizations come from the compiled law (:mod:`symplatoon.models._compiled`) before and after,
    so a command that only linearizes them never imports sympy. A model built with this
    constructor is symbolic from the start and linearized through ``sympy.lambdify``.

    Examples
    --------
    A full velocity difference (FVD) model in three lines:

    >>> import sympy as sp
    >>> from symplatoon.models import S, DS, V, CarFollowingModel
    >>> k, lam, v0, b, sc = sp.symbols("k lam v0 b sc")
    >>> fvd = CarFollowingModel("FVD", k * (v0 * (sp.tanh(S / b - sc) + sp.tanh(sc)) / 2 - V) + lam * DS,
    ...                         {"k": 0.41, "lam": 0.5, "v0": 16.8, "b": 1.0, "sc": 2.0})
    >>> lin = fvd.linearize(10.0)
    >>> round(lin.alpha3, 6), round(lin.alpha2, 6)
    (0.5, 0.91)

    The same law can be given as a string; a law without the gap is refused at once:

    >>> fvd_text = CarFollowingModel("FVD", "k*(v0*(tanh(s/b - sc) + tanh(sc))/2 - v) + lam*ds", fvd.values)
    >>> round(fvd_text.linearize(10.0).alpha2, 6)
    0.91
    >>> try:
    ...     CarFollowingModel("cruise", "k*(20 - v)", {"k": 0.5})
    ... except ModelError as exc:
    ...     print(exc)
    model cruise: acceleration must depend on the gap s at ds = 0, or its equilibrium gap (f(s, 0, v) = 0) is undetermined; got f(s, 0, v) = '10.0 - 0.5*v'
    """

    name: str
    acceleration: sp.Expr
    parameters: tuple[Parameter, ...] = field(default=())
    spacing_range: tuple[Any, Any] = field(default_factory=_unbounded)
    velocity_range: tuple[Any, Any] = field(default_factory=_unbounded)
    constraints: tuple[Any, ...] = field(default_factory=tuple)
    description: str = ""
    #: The compiled law of a built-in model (None for a user's law); set by :func:`builtin_model`.
    _law: ClassVar[BuiltinLaw | None] = None

    def __getattr__(self, name: str) -> Any:
        """The symbolic fields of a lazy built-in model, built on first use (only called when missing)."""
        if name in _SYMBOLIC_FIELDS and self.__dict__.get("_law") is not None:
            self._materialize()
            return self.__dict__[name]
        raise AttributeError(f"{type(self).__name__!r} object has no attribute {name!r}")

    def _materialize(self) -> None:
        """Build the symbolic law of a lazy built-in model through the full constructor (all its checks)."""
        law = self.__dict__["_law"]
        acceleration, spacing_range, velocity_range, constraints = law.symbolic()
        eager = CarFollowingModel(self.name, acceleration, self.parameters, spacing_range, velocity_range,
                                  constraints, self.description)
        for name in _SYMBOLIC_FIELDS:
            self.__dict__[name] = eager.__dict__[name]

    @property
    def _theta(self) -> tuple[float, ...]:
        """The parameter values in declaration order (the arguments of the compiled law)."""
        return tuple(p.value for p in self.parameters)

    def __post_init__(self) -> None:
        parameters = _as_parameters(self.parameters)
        names = [p.name for p in parameters]
        if len(set(names)) != len(names):
            raise ModelError(f"model {self.name}: duplicate parameter names {names}")
        object.__setattr__(self, "parameters", parameters)
        object.__setattr__(self, "acceleration", self._validated_acceleration(self.acceleration))
        object.__setattr__(self, "spacing_range", self._validated_range("spacing_range", self.spacing_range))
        object.__setattr__(self, "velocity_range", self._validated_range("velocity_range", self.velocity_range))
        object.__setattr__(self, "constraints", tuple(self._validated_constraint(c) for c in self.constraints))
        for constraint in self.constraints:
            holds = constraint.subs(self.symbol_values)
            if holds is not sp.true:
                values = ", ".join(f"{sym}={self.values[str(sym)]:g}" for sym in sorted(constraint.free_symbols, key=str))
                raise ParameterError(f"model {self.name}: parameters must satisfy {constraint}; got {values}")
        for argument in ("spacing_range", "velocity_range"):
            self._check_interval(argument)
        self._check_numeric_acceleration()

    # -- validation -------------------------------------------------------------------------
    def _validated_acceleration(self, value: Any) -> sp.Expr:
        """The acceleration parsed, checked for what is known before any equilibrium, canonicalized."""
        expr = _to_sympy(self.name, "acceleration", value, self._canonical_symbols(),
                         "s, ds, v and the parameters")
        if not _is_scalar(expr):
            raise ModelError(f"model {self.name}: acceleration must be a scalar expression in s, ds, v; "
                             f"got {type(expr).__name__} {clip(expr)!r}")
        canonical = self._canonical_symbols()
        unknown = sorted(str(sym) for sym in expr.free_symbols if str(sym) not in canonical)
        if unknown:
            hint = (" (the states are spelled s, ds, v)"
                    if set(unknown) & {"S", "DS", "V"} and isinstance(value, str) else "")
            raise ModelError(
                f"model {self.name}: acceleration uses symbols {unknown} that are neither s, ds, v "
                f"nor parameters {[p.name for p in self.parameters]}{hint}"
            )
        undefined = sorted({str(call.func) for call in expr.atoms(sp.core.function.AppliedUndef)})
        if undefined:
            raise ModelError(f"model {self.name}: acceleration must use defined sympy functions only; "
                             f"got the undefined {undefined} in {clip(expr)!r}")
        unevaluated = sorted({type(node).__name__ for node in sp.preorder_traversal(expr)
                              if isinstance(node, (sp.Derivative, sp.Integral, sp.Sum, sp.Product,
                                                   sp.Limit, sp.Subs))})
        if unevaluated:
            raise ModelError(f"model {self.name}: acceleration must be a closed-form expression; got "
                             f"an unevaluated {', '.join(unevaluated)} in {clip(expr)!r} (call .doit() first?)")
        self._check_real_finite(expr, "")
        return self._canonicalize(expr)

    def _check_real_finite(self, expr: sp.Basic, qualifier: str) -> None:
        if expr.has(sp.I):
            raise ModelError(f"model {self.name}: acceleration{qualifier} must be real; got {clip(expr)!r}, "
                             "which contains the imaginary unit I")
        present = [str(number) for number in (sp.nan, sp.zoo, sp.oo, -sp.oo) if expr.has(number)]
        if present:
            raise ModelError(f"model {self.name}: acceleration{qualifier} must be finite; got {clip(expr)!r}, "
                             f"which contains {', '.join(present)}")

    def _check_numeric_acceleration(self) -> None:
        """With the parameter values: still real and finite, and the gap still matters at rest."""
        self._check_real_finite(self.numeric_acceleration, " with the parameter values")
        for expr, qualifier in ((self.acceleration, ""), (self.numeric_acceleration, " with the parameter values")):
            if not expr.free_symbols & set(_state()):
                raise ModelError(
                    f"model {self.name}: acceleration{qualifier} must depend on the states s, ds, v; got the "
                    f"constant {clip(expr)!r} (as sympy simplified it), which depends on none of them, so the "
                    "model has no equilibrium gap"
                )
        s, ds, _ = _state()
        at_rest = self.numeric_acceleration.subs(ds, 0)
        if s not in at_rest.free_symbols:
            raise ModelError(
                f"model {self.name}: acceleration must depend on the gap s at ds = 0, or its equilibrium gap "
                f"(f(s, 0, v) = 0) is undetermined; got f(s, 0, v) = {clip(at_rest)!r}"
            )

    def _validated_range(self, argument: str, bounds: Any) -> tuple[sp.Expr, sp.Expr]:
        try:
            low, high = bounds
        except (TypeError, ValueError):
            raise ModelError(f"model {self.name}: {argument} must be a pair (low, high); "
                             f"got {clip(repr(bounds))}") from None
        parameters = set(self.symbols)
        result = []
        for bound in (low, high):
            expr = _to_sympy(self.name, argument, bound, parameters, "the parameters")
            unknown = sorted(str(sym) for sym in expr.free_symbols if str(sym) not in parameters)
            if not _is_scalar(expr) or unknown or expr.has(sp.I, sp.nan, sp.zoo):
                raise ModelError(f"model {self.name}: {argument} bounds must be real numbers or expressions "
                                 f"in the parameters {sorted(parameters)}; got {clip(expr)!r}")
            result.append(self._canonicalize(expr))
        return result[0], result[1]

    def _check_interval(self, argument: str) -> None:
        low, high = self._range(getattr(self, argument))
        if not low < high:
            bounds = getattr(self, argument)
            symbolic = any(b.free_symbols for b in bounds)
            values = f" = ({low:g}, {high:g})" if symbolic else ""
            raise (ParameterError if symbolic else ModelError)(
                f"model {self.name}: {argument} must be (low, high) with low < high; "
                f"got ({', '.join(clip(sp.sstr(b, full_prec=False), 40) for b in bounds)}){values}")

    def _validated_constraint(self, constraint: Any) -> sp.Basic:
        parameters = set(self.symbols)
        expr = _to_sympy(self.name, "constraints", constraint, parameters, "the parameters")
        unknown = sorted(str(sym) for sym in expr.free_symbols if str(sym) not in parameters)
        condition = getattr(expr, "is_Relational", False) or isinstance(
            expr, (sp.logic.boolalg.BooleanFunction, sp.logic.boolalg.BooleanAtom))
        if not condition or unknown:
            raise ModelError(f"model {self.name}: constraints must be conditions on the parameters "
                             f"{sorted(parameters)} (such as s_max > s_min); got {clip(expr)!r}")
        return self._canonicalize(expr)

    # -- parameters -------------------------------------------------------------------------
    def _canonical_symbols(self) -> dict[str, sp.Symbol]:
        table = dict(zip(_STATE_NAMES, _state()))
        table.update({p.name: p.symbol for p in _as_parameters(self.parameters)})
        return table

    def _canonicalize(self, expr: sp.Basic) -> sp.Basic:
        table = self._canonical_symbols()
        return expr.xreplace({sym: table[str(sym)] for sym in expr.free_symbols if str(sym) in table})

    @property
    def values(self) -> dict[str, float]:
        """Parameter values by name (a fresh dict)."""
        return {p.name: p.value for p in self.parameters}

    def __getstate__(self) -> dict[str, Any]:
        """Pickle the definition only: the cached callables (lambdified, not picklable) are rebuilt on use.

        A built-in model also keeps its compiled law, and a lazy one stays lazy (no sympy objects).
        """
        state = {name: self.__dict__[name] for name in self.__dataclass_fields__ if name in self.__dict__}
        if self._law is not None:
            state["_law"] = self._law
        return state

    @property
    def symbols(self) -> dict[str, sp.Symbol]:
        """Parameter symbols by name."""
        return {p.name: p.symbol for p in self.parameters}

    @property
    def symbol_values(self) -> dict[sp.Symbol, float]:
        """Parameter values keyed by their sympy symbols, for ``expr.subs(model.symbol_values)``.

        (``expr.subs(model.values)`` would not work: sympy turns string keys into symbols
        without the ``real=True`` assumption, which do not match the model's.)

        Examples
        --------
        >>> from symplatoon.models import cacc
        >>> model = cacc()
        >>> model.symbolic_alphas()[2].subs(model.symbol_values)
        0.714285714285714
        """
        return {p.symbol: p.value for p in self.parameters}

    def with_parameters(self, **values: float) -> CarFollowingModel:
        """A copy with some parameter values replaced (ranges are re-validated).

        Examples
        --------
        >>> from symplatoon.models import ovm
        >>> ovm().with_parameters(alpha=0.5).values["alpha"]
        0.5
        """
        known = {p.name for p in self.parameters}
        unknown = sorted(set(values) - known)
        if unknown:
            raise ParameterError(
                f"model {self.name} has no parameter {', '.join(unknown)}; expected one of {sorted(known)}"
            )
        parameters = tuple(replace(p, value=values[p.name]) if p.name in values else p for p in self.parameters)
        if self._law is not None:
            return builtin_model(self._law, parameters)
        return replace(self, parameters=parameters)

    # -- derived expressions ----------------------------------------------------------------
    @cached_property
    def numeric_acceleration(self) -> sp.Expr:
        """The acceleration with the parameter values substituted (only s, ds, v remain)."""
        # sympify: an acceleration that is a bare parameter symbol xreplaces to a Python float
        return sp.sympify(self.acceleration.xreplace(self.symbol_values))

    def partial_derivatives(self, numeric: bool = False) -> tuple[sp.Expr, sp.Expr, sp.Expr]:
        """Symbolic ``(f_s, f_ds, f_v)``; with ``numeric=True`` the parameters are substituted."""
        expr = self.numeric_acceleration if numeric else self.acceleration
        return tuple(sp.diff(expr, sym) for sym in _state())  # type: ignore[return-value]

    def symbolic_alphas(self) -> tuple[sp.Expr, sp.Expr, sp.Expr]:
        """``(alpha1, alpha2, alpha3)`` as expressions in s, v and the parameters, at ds = 0.

        Examples
        --------
        >>> from symplatoon.models import ovm
        >>> ovm().symbolic_alphas()[2]
        beta
        """
        f_s, f_ds, f_v = (sp.simplify(d.subs(_state()[1], 0)) for d in self.partial_derivatives())
        return (f_s, sp.simplify(f_ds - f_v), f_ds)

    def _range(self, bounds: tuple[Any, Any]) -> tuple[float, float]:
        low, high = (float(sp.sympify(b).xreplace(self.symbol_values)) for b in bounds)
        return low, high

    @property
    def spacing_interval(self) -> tuple[float, float]:
        """Numeric open interval of gaps searched for equilibria, m."""
        if self._law is not None:
            return _interval(self._law.compiled.spacing(*self._theta))
        return self._range(self.spacing_range)

    @property
    def velocity_interval(self) -> tuple[float, float]:
        """Numeric open interval of velocities that admit an equilibrium, m/s."""
        if self._law is not None:
            return _interval(self._law.compiled.velocity(*self._theta))
        return self._range(self.velocity_range)

    # -- numeric callables ------------------------------------------------------------------
    @cached_property
    def _numpy_acceleration(self) -> Callable[..., Any]:
        return self._lambdify(self.numeric_acceleration, "numpy")

    def _lambdify(self, expr: Any, module: str) -> Callable[..., Any]:
        """``sympy.lambdify`` in (s, ds, v), tried once: a function the printer does not know fails here."""
        try:
            function = sp.lambdify(_state(), expr, modules=module)
            with np.errstate(all="ignore"), warnings.catch_warnings():
                warnings.simplefilter("ignore")
                try:
                    function(*(np.ones(1) if module == "numpy" else 1.0 for _ in _STATE_NAMES))
                except NameError:
                    raise
                except Exception:  # noqa: BLE001, S110 - a domain error at the probe point is legitimate
                    pass
            return function
        except Exception as exc:  # noqa: BLE001 - sympy printers raise many kinds
            reason = str(exc).strip().splitlines()[0] if str(exc).strip() else type(exc).__name__
            raise ModelError(f"model {self.name}: acceleration {clip(self.acceleration)!r} cannot be "
                             f"evaluated with {module} ({clip(reason)})") from exc

    def acceleration_function(self) -> Callable[[Any, Any, Any], np.ndarray]:
        """A vectorized numpy callable ``f(s, ds, v)`` that broadcasts its arguments.

        Examples
        --------
        >>> from symplatoon.models import ovm
        >>> f = ovm().acceleration_function()
        >>> abs(float(f(17.0, 0.0, 15.0))) < 1e-12, f([17.0, 20.0], 0.0, 15.0).shape
        (True, (2,))
        """
        compiled = self._numpy_acceleration

        def acceleration(s: Any, ds: Any, v: Any) -> np.ndarray:
            s, ds, v = np.broadcast_arrays(np.asarray(s, float), np.asarray(ds, float), np.asarray(v, float))
            return np.broadcast_to(np.asarray(compiled(s, ds, v), dtype=float), s.shape)

        return acceleration

    def compiled_acceleration(self) -> Callable[[float, float, float], float]:
        """The acceleration as a numba-compiled scalar function ``f(s, ds, v) -> float``.

        ``sympy.lambdify`` of :attr:`numeric_acceleration` for the ``math`` module, compiled
        eagerly by ``numba.njit`` for ``float64(float64, float64, float64)``, fastmath off and
        numpy's floating-point error model (``1/0`` is ``inf``, ``sqrt(-1)`` is NaN, never an
        exception). The result is a numba dispatcher: callable from Python and from jitted
        code. Compiled once per process for each distinct expression; numba is imported here
        only (the simulator's numba backend uses it).

        Raises
        ------
        ModelError
            numba is not installed, or it cannot compile the expression.

        Examples
        --------
        >>> from symplatoon.models import ovm
        >>> f = ovm().compiled_acceleration()
        >>> abs(f(17.0, 0.0, 15.0)) < 1e-12, f(40.0, 0.0, 30.0)
        (True, 0.0)
        """
        return _compile_scalar(self.name, self.numeric_acceleration)

    def to_casadi(self) -> casadi.Function:
        """The acceleration as a CasADi ``Function('f', [s, ds, v], [a])`` (parameters substituted)."""
        import casadi

        from ._casadi import sympy_to_casadi

        s, ds, v = (casadi.SX.sym(name) for name in _STATE_NAMES)
        S, DS, V = _state()
        expr = sympy_to_casadi(self.numeric_acceleration, {S: s, DS: ds, V: v})
        return casadi.Function("acceleration", [s, ds, v], [expr], ["s", "ds", "v"], ["a"])

    # -- equilibrium ------------------------------------------------------------------------
    @cached_property
    def _closed_form_equilibria(self) -> tuple[Callable[[float], Any], ...]:
        """Solutions ``s(v)`` of ``f(s, 0, v) = 0``, one list per Piecewise branch (may be empty)."""
        if self._law is not None:  # a built-in law: the compiled candidates, parameters as arguments
            theta = self._theta
            return tuple(partial(_bind, solution, theta) for solution in self._law.compiled.equilibria)
        from ._equilibria import shipped_solutions, symbolic_branches

        S, DS, V = _state()
        values = self.symbol_values
        found: list[Any] = []
        for branch in symbolic_branches(self.acceleration, DS, S):
            shipped = shipped_solutions(branch)
            if shipped is None:
                break
            found.extend(sol.xreplace(values) for sol in shipped)
        else:  # every branch of a built-in law: the shipped solutions, parameters substituted
            return tuple(sp.lambdify(V, sol, modules="numpy") for sol in found)
        solutions = []
        for branch in symbolic_branches(self.numeric_acceleration, DS, S):
            solved = _solve_within(branch, S, _SOLVE_SECONDS)
            if solved is None:
                continue
            solutions.extend(sp.lambdify(V, sol, modules="numpy") for sol in solved if isinstance(sol, sp.Expr))
        return tuple(solutions)

    def _check_velocity(self, v: float) -> float:
        v = real("equilibrium velocity v", v)
        low, high = self.velocity_interval
        if not low < v < high:
            raise EquilibriumError(
                f"model {self.name} has no equilibrium at v = {v:g} m/s; admissible velocities are "
                f"{low:g} < v < {high:g} m/s"
            )
        return v

    def _residual(self, s: float, v: float) -> float:
        with np.errstate(all="ignore"):  # a non-finite residual rejects the candidate; overflow is diagnosed later
            if self._law is not None:
                return float(self._law.compiled.acceleration(s, 0.0, v, *self._theta))
            return float(self._numpy_acceleration(s, 0.0, v))

    def equilibrium(self, v: float) -> tuple[float, str]:
        """Equilibrium gap at velocity ``v`` and how it was found (``"closed form"`` or ``"numeric"``).

        Raises
        ------
        EquilibriumError
            No equilibrium (or more than one) in the model's spacing range.
        """
        v = self._check_velocity(v)
        low, high = self.spacing_interval
        candidates = []
        for solution in self._closed_form_equilibria:
            try:
                value = complex(solution(complex(v)))
            except (ValueError, ZeroDivisionError, OverflowError, TypeError):
                continue
            if abs(value.imag) > 1e-9 * max(1.0, abs(value.real)) or not math.isfinite(value.real):
                continue
            s_eq = value.real
            if low < s_eq < high and abs(self._residual(s_eq, v)) <= _RESIDUAL:
                if not any(math.isclose(s_eq, c, rel_tol=1e-9, abs_tol=1e-9) for c in candidates):
                    candidates.append(s_eq)
        if len(candidates) > 1:
            raise EquilibriumError(
                f"model {self.name} has several equilibria at v = {v:g} m/s: {_format_roots(sorted(candidates))}"
            )
        if candidates:
            return candidates[0], "closed form"
        return self._numeric_equilibrium(v, low, high), "numeric"

    def _numeric_equilibrium(self, v: float, low: float, high: float) -> float:
        upper = high if math.isfinite(high) else low + 10.0
        while True:
            roots = self._roots_between(low, upper, v)
            if len(roots) == 1:
                return roots[0]
            if len(roots) > 1:
                self._check_not_flat(v, low, upper)
                raise EquilibriumError(
                    f"model {self.name} has no unique equilibrium at v = {v:g} m/s: f(s, 0, v) = 0 at "
                    f"{_format_roots(roots)}"
                )
            if math.isfinite(high) or upper > 1e6:
                self._check_no_overflow(v, low, upper)
                raise EquilibriumError(
                    f"model {self.name} has no equilibrium at v = {v:g} m/s: f(s, 0, v) = 0 has no root "
                    f"for {low:g} < s < {high:g} m"
                )
            upper = low + 4.0 * (upper - low)

    def _check_no_overflow(self, v: float, low: float, high: float) -> None:
        """Raise :class:`ParameterError` if ``f(s, 0, v)`` overflows float64 on the grid of the open interval.

        Called when no equilibrium was found: a law whose evaluation overflows (``1e308 * v``)
        is NaN or infinite at every gap, so the search finds no sign change, and "no
        equilibrium" would blame the model instead of the parameter values. A gap counts only
        where the value is non-finite *and* numpy reports an overflow computing it (a domain
        error such as ``sqrt(-1)`` is no overflow); at most :data:`_OVERFLOW_PROBES` such gaps
        are re-evaluated one by one.
        """
        grid = np.linspace(low, high, EQUILIBRIUM_GRID)[1:-1]
        with np.errstate(all="ignore"):
            f = np.asarray(self.acceleration_function()(grid, 0.0, v))
        suspects = grid[~np.isfinite(f)]
        if not suspects.size:
            return
        probes = suspects[np.linspace(0, suspects.size - 1, min(suspects.size, _OVERFLOW_PROBES)).astype(int)]
        overflowed = 0
        for s in probes:
            try:
                with np.errstate(all="ignore", over="raise"):
                    self._numpy_acceleration(np.array([s]), np.zeros(1), np.array([v]))
            except FloatingPointError:
                overflowed += 1
        if not overflowed:
            return
        largest = max(self.parameters, key=lambda p: abs(p.value), default=None)
        culprit = f"; got {largest.name} = {largest.value:g}, its largest parameter" if largest is not None else ""
        raise ParameterError(
            f"model {self.name}: the acceleration overflows float64 at v = {v:g} m/s (f(s, 0, v) is not finite at "
            f"{suspects.size} of {grid.size} gaps in {low:g} < s < {high:g} m), so no equilibrium can be computed; "
            f"the parameter values must be small enough for f to stay finite{culprit}")

    def _check_not_flat(self, v: float, low: float, high: float) -> None:
        """Raise if ``f(s, 0, v)`` is zero (to :data:`_RESIDUAL`) at every gap of the grid."""
        grid = np.linspace(low, high, EQUILIBRIUM_GRID)[1:-1]
        with np.errstate(all="ignore"):
            f = np.asarray(self.acceleration_function()(grid, 0.0, v))
        finite = f[np.isfinite(f)]
        if finite.size > grid.size // 2 and np.all(np.abs(finite) <= _RESIDUAL):
            raise EquilibriumError(
                f"model {self.name} has no unique equilibrium at v = {v:g} m/s: f(s, 0, v) = 0 (to {_RESIDUAL:g}) "
                f"for every gap tried, {low:g} < s < {high:g} m, so the equilibrium gap is undetermined"
            )

    def _roots_between(self, low: float, high: float, v: float) -> list[float]:
        """Sign changes of ``f(s, 0, v)`` on a fine grid of the open interval, polished by Brent."""
        from scipy.optimize import brentq

        grid = np.linspace(low, high, EQUILIBRIUM_GRID)[1:-1]
        with np.errstate(all="ignore"):
            f = np.asarray(self.acceleration_function()(grid, 0.0, v))
        finite = np.isfinite(f)
        roots = [float(x) for x in grid[(f == 0.0) & finite]]
        crossing = (np.sign(f[:-1]) * np.sign(f[1:]) < 0) & finite[:-1] & finite[1:]
        roots += [float(brentq(self._residual, grid[i], grid[i + 1], args=(v,), xtol=1e-14, rtol=1e-15))
                  for i in np.nonzero(crossing)[0]]
        return sorted(roots)

    def equilibrium_spacing(self, v: float) -> float:
        """Equilibrium gap ``s*`` solving ``f(s*, 0, v) = 0``, m.

        Examples
        --------
        >>> from symplatoon.models import ovm
        >>> round(ovm().equilibrium_spacing(15.0), 12)
        17.0
        """
        return self.equilibrium(v)[0]

    def equilibrium_velocity(self, s: float) -> float:
        """Equilibrium velocity ``v*`` solving ``f(s, 0, v*) = 0`` at the gap ``s``, m/s (the inverse of
        :meth:`equilibrium_spacing`).

        The root is sought on a grid of the open velocity interval and polished by Brent's method; it
        must be unique, and the gap inside the model's spacing range.

        Raises
        ------
        EquilibriumError
            ``s`` outside the spacing range, or no (or more than one) velocity in the velocity range.

        Examples
        --------
        >>> from symplatoon.models import ovm
        >>> round(ovm().equilibrium_velocity(17.0), 12)
        15.0
        >>> ovm().equilibrium_velocity(40.0)
        Traceback (most recent call last):
        ...
        symplatoon.errors.EquilibriumError: model OVM has no equilibrium at the gap s = 40 m; admissible gaps are 2 < s < 32 m
        """
        from scipy.optimize import brentq

        s = real("equilibrium gap s", s)
        s_low, s_high = self.spacing_interval
        if not s_low < s < s_high:
            raise EquilibriumError(f"model {self.name} has no equilibrium at the gap s = {s:g} m; admissible gaps are "
                                   f"{s_low:g} < s < {s_high:g} m")
        low, high = self.velocity_interval
        upper = high if math.isfinite(high) else low + 100.0
        grid = np.linspace(low, upper, EQUILIBRIUM_GRID)[1:-1]

        def residual(v: float) -> float:
            with np.errstate(all="ignore"):
                return float(self._numpy_acceleration(s, 0.0, v))

        with np.errstate(all="ignore"):
            f = np.asarray(self.acceleration_function()(s, 0.0, grid), dtype=float) * np.ones_like(grid)
        finite = np.isfinite(f)
        roots = [float(x) for x in grid[(f == 0.0) & finite]]
        crossing = (np.sign(f[:-1]) * np.sign(f[1:]) < 0) & finite[:-1] & finite[1:]
        roots += [float(brentq(residual, grid[i], grid[i + 1], xtol=1e-300, rtol=1e-15))
                  for i in np.nonzero(crossing)[0]]
        if len(roots) != 1:
            found = f"f(s, 0, v) = 0 at {_format_roots(sorted(roots))}" if roots else "f(s, 0, v) = 0 has no root"
            raise EquilibriumError(f"model {self.name} has no unique equilibrium velocity at the gap s = {s:g} m: "
                                   f"{found} for {low:g} < v < {upper:g} m/s")
        return roots[0]

    # -- linearization ----------------------------------------------------------------------
    @cached_property
    def _numeric_partials(self) -> Callable[..., Any]:
        return self._lambdify(list(self.partial_derivatives(numeric=True)), "math")

    def linearize(self, v: float, backend: Literal["sympy", "casadi"] = "sympy") -> Linearization:
        """Linearize at the equilibrium of velocity ``v`` (paper eq. 4-5).

        Parameters
        ----------
        v : float
            Equilibrium velocity, m/s.
        backend : {"sympy", "casadi"}
            Exact symbolic derivatives, or CasADi automatic differentiation of the same expression.

        Examples
        --------
        >>> from symplatoon.models import ovm
        >>> lin = ovm().linearize(15.0)
        >>> round(lin.alpha1 / math.pi, 12), round(lin.alpha2, 12), round(lin.alpha3, 12)
        (0.3, 1.5, 0.9)
        """
        if backend not in ("sympy", "casadi"):
            raise ParameterError(f"backend must be 'sympy' or 'casadi'; got {backend!r}")
        s_eq, method = self.equilibrium(v)
        if backend == "sympy" and self._law is not None:
            compiled = self._compiled_partials(s_eq, v)
            if compiled is not None:
                f_s, f_ds, f_v = compiled
                return Linearization(alpha1=f_s, alpha2=f_ds - f_v, alpha3=f_ds, s_eq=s_eq, v_eq=v,
                                     model=self.name, equilibrium_method=method)
        try:
            if backend == "sympy":
                f_s, f_ds, f_v = (float(d) for d in self._numeric_partials(s_eq, 0.0, v))
            else:
                f_s, f_ds, f_v = self._casadi_partials(s_eq, v)
        except (ValueError, ZeroDivisionError, OverflowError, TypeError) as exc:
            if isinstance(exc, ModelError):
                raise
            raise EquilibriumError(f"model {self.name}: the derivatives of the acceleration cannot be evaluated "
                                   f"at its equilibrium s = {s_eq:g} m, v = {v:g} m/s ({clip(exc)})") from exc
        if not all(math.isfinite(d) for d in (f_s, f_ds, f_v)):
            raise EquilibriumError(
                f"model {self.name} is not differentiable at its equilibrium s = {s_eq:g} m, v = {v:g} m/s: "
                f"(f_s, f_ds, f_v) = ({f_s:g}, {f_ds:g}, {f_v:g}); expected finite derivatives")
        return Linearization(alpha1=f_s, alpha2=f_ds - f_v, alpha3=f_ds, s_eq=s_eq, v_eq=v,
                             model=self.name, equilibrium_method=method)

    def _compiled_partials(self, s_eq: float, v: float) -> tuple[float, float, float] | None:
        """``(f_s, f_ds, f_v)`` of a built-in law from its compiled partials; None if they are not all finite
        (then :meth:`linearize` takes the symbolic route, which words the error)."""
        assert self._law is not None  # noqa: S101 - called for built-in laws only
        try:
            with np.errstate(all="ignore"):
                partials = tuple(float(d) for d in self._law.compiled.partials(s_eq, 0.0, v, *self._theta))
        except (ValueError, ZeroDivisionError, OverflowError, TypeError):
            return None
        return partials if all(math.isfinite(d) for d in partials) else None  # type: ignore[return-value]

    def _casadi_partials(self, s_eq: float, v: float) -> tuple[float, float, float]:
        import casadi

        function = self.to_casadi()
        x = casadi.SX.sym("x", 3)
        gradient = casadi.Function("grad", [x], [casadi.jacobian(function(x[0], x[1], x[2]), x)])
        values = np.asarray(gradient([s_eq, 0.0, v])).ravel()
        return float(values[0]), float(values[1]), float(values[2])


def _bind(solution: Callable[..., Any], theta: tuple[float, ...], v: Any) -> Any:
    """``solution(v, *theta)``: a compiled closed-form equilibrium with the model's parameter values."""
    with np.errstate(all="ignore"):  # a non-finite candidate is rejected by the caller
        return solution(v, *theta)


def _interval(bounds: Any) -> tuple[float, float]:
    low, high = bounds
    return float(low), float(high)


def builtin_model(law: BuiltinLaw, parameters: tuple[Parameter, ...]) -> CarFollowingModel:
    """A built-in model whose sympy expression is built on first use (see :mod:`symplatoon.models._compiled`).

    The parameters are already validated (their :class:`Parameter` objects); the constraints and
    the spacing and velocity intervals are checked with the compiled law, and if one fails the
    symbolic model is built through the full constructor, which raises today's error.
    """
    compiled = law.compiled
    names = tuple(p.name for p in parameters)
    if names != compiled.parameters:
        raise ModelError(f"model {law.name}: the compiled law takes the parameters {list(compiled.parameters)}; "
                         f"got {list(names)} (regenerate it: python -m symplatoon.models._compiled_build)")
    model = object.__new__(CarFollowingModel)
    model.__dict__.update(name=law.name, parameters=parameters, description=law.description, _law=law)
    theta = model._theta
    with np.errstate(all="ignore"):
        holds = all(bool(condition(*theta)) for condition in compiled.constraints)
        intervals = (_interval(compiled.spacing(*theta)), _interval(compiled.velocity(*theta)))
    if not (holds and all(low < high for low, high in intervals)):
        model._materialize()  # raises the constructor's error
    return model


def car_following_transfer_function(linearization: Linearization) -> RationalTransferFunction:
    """``(alpha3 s + alpha1) / (s^2 + alpha2 s + alpha1)``: eq. 20 for HDVs, eq. 23 for CACC.

    Examples
    --------
    >>> from symplatoon.models import cacc
    >>> G = car_following_transfer_function(cacc().linearize(15.0))
    >>> np.round(G.den * 0.35, 12).tolist()  # s^2 + (kd + kp th)/0.35 s + kp/0.35
    [0.35, 0.7, 0.45]
    """
    a1, a2, a3 = linearization.alphas
    return RationalTransferFunction([a3, a1], [1.0, a2, a1])
