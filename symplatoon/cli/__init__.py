"""The ``symplatoon`` command.

Each sub-command lives in its own module exposing ``register(subparsers)``; the
module sets ``func`` on its parser, a callable ``func(args) -> int``. Errors of the
package's own hierarchy (and argparse usage errors) become one line on stderr and
exit status 2, never a traceback.

Registering a sub-command must stay light: the modules import numpy, scipy, sympy and the
analysis inside ``run``, so ``symplatoon --help`` does not pay for them.
"""

from __future__ import annotations

import argparse
import os
import sys
from collections.abc import Mapping, MutableMapping, Sequence
from typing import Any, NoReturn

from ..errors import SymplatoonError
from . import (
    compare,
    critical,
    critical_delay,
    export_sumo,
    lcc,
    linearize,
    optimize,
    region,
    reproduce,
    response,
    ring,
    simulate,
    split,
    stability,
    sweep,
)
from ._parsing import StoreOnce

#: Sub-command modules, in the order they appear in ``--help``.
COMMANDS = (reproduce, critical, critical_delay, stability, response, split, lcc, region, linearize, simulate, sweep,
            compare, optimize, ring, export_sumo)

__all__ = ["build_parser", "main", "COMMANDS"]


class UsageError(SymplatoonError, ValueError):
    """Malformed command line."""


class _Parser(argparse.ArgumentParser):
    """An ArgumentParser whose errors raise instead of printing usage and exiting.

    Its plain options refuse to be given twice (:class:`~symplatoon.cli._parsing.StoreOnce`);
    repeatable ones say so with ``action="append"``.
    """

    def __init__(self, *args: Any, **kwargs: Any) -> None:
        super().__init__(*args, **kwargs)
        self.register("action", None, StoreOnce)
        self.register("action", "store", StoreOnce)

    def parse_known_args(self, args: Sequence[str] | None = None,  # type: ignore[override]
                         namespace: argparse.Namespace | None = None) -> tuple[argparse.Namespace, list[str]]:
        StoreOnce.reset(self)
        return super().parse_known_args(args, namespace)

    def error(self, message: str) -> NoReturn:
        raise UsageError(message)


def build_parser() -> argparse.ArgumentParser:
    """The full argument parser (used by :func:`main` and by the help tests)."""
    parser = _Parser(prog="symplatoon",
                     description="String stability of mixed traffic: where the CAV looks, ahead (MPF), behind (MSL) "
                                 "or both (LCC), and which penetration rate makes the flow string stable.")
    parser.add_argument("--version", action="version", version=f"%(prog)s {_version()}")
    subparsers = parser.add_subparsers(dest="command", metavar="COMMAND", parser_class=_Parser)
    subparsers.required = True
    for command in COMMANDS:
        command.register(subparsers)
    return parser


def _version() -> str:
    from .. import __version__

    return __version__


def main(argv: Sequence[str] | None = None) -> int:
    """Run the command line; returns the exit status.

    Examples
    --------
    >>> main(["linearize", "--model", "ovm", "--v-eq", "15"])
    model OVM at v* = 15 m/s (closed form equilibrium)
      s*     = 17 m
      alpha1 = 0.942477796077
      alpha2 = 1.5
      alpha3 = 0.9
      alpha2^2 - alpha3^2 - 2 alpha1 = -0.444956 (string unstable)
    0
    """
    single_blas_thread(os.environ, sys.modules)
    try:
        args = build_parser().parse_args(argv)
        return int(args.func(args))
    except Exception as exc:
        if not _is_own_error(exc):
            raise
        print(f"symplatoon: error: {exc}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print("symplatoon: interrupted", file=sys.stderr)
        return 130
    except BrokenPipeError:  # the reader went away (``| head``): stop quietly, as a Unix filter does
        os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
        return 141


#: The BLAS thread-count variables :func:`single_blas_thread` sets (OpenBLAS, MKL).
BLAS_THREAD_VARIABLES = ("OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS")


def single_blas_thread(environ: MutableMapping[str, str], modules: Mapping[str, object]) -> bool:
    """Ask for one BLAS thread (unless the user set a count) before numpy is loaded; True if it could.

    The analyses solve many small dense systems (eigenvalues of collocation matrices, batched
    frequency responses), where OpenBLAS's threads gain nothing and lose much as soon as
    another process wants the cores. ``symplatoon critical --topology MSL --mps 8 --hdv-delay
    0.3`` on the 2-core machine of the README: idle, 1.35-1.60 s with the default threads
    against 1.22-1.61 s with one; beside one busy process, 2.25-2.34 s against 1.16-1.90 s;
    on the machine shared with other jobs, 11.3 s against 1.4 s. The command line is its own process, so
    it sets this for itself; the library never does (set the variables yourself when you call
    it from Python). Once numpy is imported the setting has no effect, so it is left alone.

    Examples
    --------
    >>> environ = {"MKL_NUM_THREADS": "4"}
    >>> single_blas_thread(environ, {}), environ
    (True, {'MKL_NUM_THREADS': '4', 'OPENBLAS_NUM_THREADS': '1'})
    >>> single_blas_thread({}, {"numpy": object()})
    False
    """
    if "numpy" in modules:
        return False
    for variable in BLAS_THREAD_VARIABLES:
        environ.setdefault(variable, "1")
    return True


def _is_own_error(exc: BaseException) -> bool:
    """An error of symplatoon's or synthesis' hierarchy (synthesis is not imported just to ask)."""
    if isinstance(exc, SymplatoonError):
        return True
    errors = sys.modules.get("synthesis.errors")  # only an imported synthesis can have raised
    return errors is not None and isinstance(exc, errors.SynthesisError)


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
