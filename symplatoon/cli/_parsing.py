"""Option parsing shared by the sub-commands: options given once, NAME=VALUE assignments, number lists.

Only the standard library is imported here at module level, so that registering the sub-commands,
and ``symplatoon --help``, stays fast.
"""

from __future__ import annotations

import argparse
import math
from collections.abc import Iterable
from typing import Any

from ..errors import ParameterError


class StoreOnce(argparse._StoreAction):
    """A single-valued option (or one list of values) that refuses to be given twice.

    argparse keeps the last of a repeated ``--hdv-delay 0.3 --hdv-delay 0.5`` and drops the
    first without a word; this action refuses the second occurrence instead (the command-line
    parser registers it as the default ``store`` action, so every option without an explicit
    ``action`` is covered). Options meant to repeat (``--gain``, ``--hdv-param``) use
    ``action="append"``; flags (``--json``) are harmless to repeat and stay as they are. The
    options of one parse are remembered on the parser being run, reset by
    :meth:`StoreOnce.reset` at the start of each parse.

    Examples
    --------
    >>> parser = argparse.ArgumentParser(exit_on_error=False)
    >>> _ = parser.add_argument("--v-eq", type=float, action=StoreOnce)
    >>> StoreOnce.reset(parser)
    >>> parser.parse_args(["--v-eq", "15"]).v_eq
    15.0
    >>> StoreOnce.reset(parser)
    >>> parser.parse_args(["--v-eq", "15", "--v-eq", "20"])
    Traceback (most recent call last):
    ...
    argparse.ArgumentError: argument --v-eq: given twice (15 and then 20); give it once
    """

    _SEEN = "_symplatoon_store_once_seen"

    @classmethod
    def reset(cls, parser: argparse.ArgumentParser) -> None:
        """Forget the options ``parser`` has seen (call before each parse)."""
        setattr(parser, cls._SEEN, set())

    def __call__(self, parser: argparse.ArgumentParser, namespace: argparse.Namespace, values: Any,
                 option_string: str | None = None) -> None:
        seen: set[str] | None = getattr(parser, self._SEEN, None)
        if seen is None:
            seen = set()
            setattr(parser, self._SEEN, seen)
        if self.dest in seen:
            several = isinstance(values, list)
            before = getattr(namespace, self.dest)
            raise argparse.ArgumentError(self, f"given twice ({_shown(before)} and then {_shown(values)}); give it "
                                               + ("once, with all its values" if several else "once"))
        seen.add(self.dest)
        super().__call__(parser, namespace, values, option_string)


def _shown(value: Any) -> str:
    """A parsed option value as the user typed it (``0.3``, ``0.3 0.5``)."""
    if isinstance(value, (list, tuple)):
        return " ".join(_shown(v) for v in value)
    return f"{value:g}" if isinstance(value, float) else str(value)


def parse_assignments(items: Iterable[str] | None, option: str) -> dict[str, float]:
    """``["alpha=0.5", ...]`` -> ``{"alpha": 0.5}``; malformed or repeated names raise :class:`ParameterError`.

    Examples
    --------
    >>> parse_assignments(["alpha=0.5", "v_max=25"], "--hdv-param")
    {'alpha': 0.5, 'v_max': 25.0}
    >>> parse_assignments(["alpha=0.5", "alpha=0.6"], "--hdv-param")
    Traceback (most recent call last):
    ...
    symplatoon.errors.ParameterError: --hdv-param alpha is given twice (0.5 and 0.6); give each parameter once
    """
    values: dict[str, float] = {}
    for item in items or ():
        name, sep, text = item.partition("=")
        name = name.strip()
        if not sep or not name:
            raise ParameterError(f"{option} expects NAME=VALUE; got {item!r}")
        try:
            value = float(text)
        except ValueError:
            raise ParameterError(f"{option} {name}: expected a number; got {text!r}") from None
        if not math.isfinite(value):
            raise ParameterError(f"{option} {name}: expected a finite number; got {text!r}")
        if name in values:
            raise ParameterError(f"{option} {name} is given twice ({values[name]:g} and {value:g}); "
                                 "give each parameter once")
        values[name] = value
    return values


def parse_numbers(text: str, option: str, name: str) -> list[float]:
    try:
        values = [float(x) for x in text.split(",")]
    except ValueError:
        raise ParameterError(f"{option} {name}: expected numbers; got {text!r}") from None
    if not all(math.isfinite(v) for v in values):
        raise ParameterError(f"{option} {name}: expected finite numbers; got {text!r}")
    return values
