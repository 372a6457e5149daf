"""Write the intersphinx inventories of the external projects the docs reference.

The build has no network (this machine and CI reach only the package registries), so the site
cannot download ``objects.inv`` from numpy.org and the others. This script writes, for each
project, a small inventory (Sphinx's format, version 2, zlib-compressed) of the names the docs
actually reference, each with the page and anchor of that project's own site, so that
``intersphinx_mapping`` in ``docs/conf.py`` points at these files and the links go to the real
pages. Run it again after adding a reference to a name not listed here:

    python docs/_inventories/make_inventories.py

A name that the annotations spell by its private path (``concurrent.futures._base.Executor``)
is listed under that path too, pointing at the public entry.
"""

from __future__ import annotations

import zlib
from pathlib import Path

HERE = Path(__file__).resolve().parent

# project -> (version, {(role, name): uri relative to the project's base URL in docs/conf.py}).
# The roles are those the docs' references use: a name met in a type annotation is a py:class
# reference, so numpy's scalar types and typing's special forms are listed as classes here.
# "$" at the end of a uri stands for the name itself (Sphinx's own abbreviation).
PY = "library/"
INVENTORIES: dict[str, tuple[str, dict[tuple[str, str], str]]] = {
    "python": ("3", {
        **{("class", f"collections.abc.{n}"): PY + "collections.abc.html#$" for n in (
            "Callable", "Iterable", "Iterator", "Mapping", "MutableMapping", "Sequence", "Hashable")},
        ("class", "pathlib.Path"): PY + "pathlib.html#$",
        ("class", "os.PathLike"): PY + "os.html#$",
        ("class", "typing.Any"): PY + "typing.html#$",
        ("class", "typing.Literal"): PY + "typing.html#$",
        ("class", "typing.Optional"): PY + "typing.html#$",
        ("class", "typing.Union"): PY + "typing.html#$",
        ("class", "types.MappingProxyType"): PY + "types.html#$",
        ("class", "enum.Enum"): PY + "enum.html#$",
        ("class", "enum.IntEnum"): PY + "enum.html#$",
        ("class", "concurrent.futures.Executor"): PY + "concurrent.futures.html#$",
        ("class", "concurrent.futures._base.Executor"): PY + "concurrent.futures.html#concurrent.futures.Executor",
        ("class", "argparse.ArgumentParser"): PY + "argparse.html#$",
        ("class", "argparse.Namespace"): PY + "argparse.html#$",
        ("class", "random.Random"): PY + "random.html#$",
        ("module", "xml.etree.ElementTree"): PY + "xml.etree.elementtree.html#module-$",
        **{("class", n): PY + "functions.html#$" for n in (
            "int", "float", "complex", "bool", "str", "bytes", "object", "tuple", "list", "dict", "set",
            "frozenset", "range", "slice", "type")},
        **{("exception", n): PY + "exceptions.html#$" for n in (
            "Exception", "ValueError", "RuntimeError", "TypeError", "KeyError", "LookupError", "ArithmeticError",
            "Warning", "UserWarning", "RuntimeWarning", "ZeroDivisionError", "OverflowError", "FloatingPointError")},
    }),
    "numpy": ("2", {
        ("class", "numpy.ndarray"): "reference/generated/numpy.ndarray.html#$",
        ("class", "numpy.dtype"): "reference/generated/numpy.dtype.html#$",
        **{("class", f"numpy.{n}"): "reference/arrays.scalars.html#$" for n in (
            "float64", "complex128", "int64", "int32", "int8", "intp", "uint8")},
        ("class", "numpy.bool"): "reference/arrays.scalars.html#$",
        ("class", "numpy.bool_"): "reference/arrays.scalars.html#$",
        ("class", "numpy.generic"): "reference/arrays.scalars.html#$",
        ("class", "numpy.typing.ArrayLike"): "reference/typing.html#$",
        ("class", "numpy.typing.NDArray"): "reference/typing.html#$",
        ("class", "numpy.random.Generator"): "reference/random/generator.html#$",
        ("class", "numpy.random._generator.Generator"): "reference/random/generator.html#numpy.random.Generator",
        ("function", "numpy.random.default_rng"): "reference/random/generator.html#$",
        ("function", "numpy.linalg.eigvals"): "reference/generated/numpy.linalg.eigvals.html#$",
        ("function", "numpy.linalg.solve"): "reference/generated/numpy.linalg.solve.html#$",
        ("function", "numpy.polyval"): "reference/generated/numpy.polyval.html#$",
        ("function", "numpy.savez"): "reference/generated/numpy.savez.html#$",
    }),
    "scipy": ("1", {
        **{("function", f"scipy.linalg.{n}"): f"reference/generated/scipy.linalg.{n}.html#$" for n in (
            "solve_continuous_are", "solve_continuous_lyapunov", "solve_sylvester", "schur", "eigvals",
            "hessenberg", "expm", "qz", "ordqz")},
        **{("function", f"scipy.optimize.{n}"): f"reference/generated/scipy.optimize.{n}.html#$" for n in (
            "minimize", "fminbound", "brentq", "root_scalar")},
        ("function", "scipy.special.lambertw"): "reference/generated/scipy.special.lambertw.html#$",
    }),
    "control": ("0.10", {
        ("class", "control.StateSpace"): "generated/control.StateSpace.html#$",
        ("class", "control.TransferFunction"): "generated/control.TransferFunction.html#$",
        **{("function", f"control.{n}"): f"generated/control.{n}.html#$" for n in (
            "pade", "lqr", "ss", "tf", "feedback", "frequency_response", "ctrb", "hinfsyn", "h2syn", "norm")},
    }),
    "cvxpy": ("1", {
        ("class", "cvxpy.Problem"): "api_reference/cvxpy.problems.html#$",
        ("class", "cvxpy.Variable"): "api_reference/cvxpy.expressions.html#$",
    }),
    "matplotlib": ("3", {
        ("class", "matplotlib.axes.Axes"): "api/_as_gen/matplotlib.axes.Axes.html#$",
        ("class", "matplotlib.figure.Figure"): "api/_as_gen/matplotlib.figure.Figure.html#$",
        ("class", "matplotlib.colors.Colormap"): "api/_as_gen/matplotlib.colors.Colormap.html#$",
        ("class", "matplotlib.colors.LinearSegmentedColormap"):
            "api/_as_gen/matplotlib.colors.LinearSegmentedColormap.html#$",
    }),
    "pandas": ("2", {
        ("class", "pandas.DataFrame"): "reference/api/pandas.DataFrame.html#$",
        ("class", "pandas.Series"): "reference/api/pandas.Series.html#$",
    }),
    "sympy": ("1", {
        ("class", "sympy.core.expr.Expr"): "modules/core.html#$",
        ("class", "sympy.core.basic.Basic"): "modules/core.html#$",
        ("class", "sympy.core.symbol.Symbol"): "modules/core.html#$",
        ("class", "sympy.matrices.dense.MutableDenseMatrix"): "modules/matrices/dense.html#$",
        ("function", "sympy.core.sympify.sympify"): "modules/core.html#$",
        ("function", "sympy.parsing.sympy_parser.parse_expr"): "modules/parsing.html#$",
        ("function", "sympy.solvers.solvers.solve"): "modules/solvers/solvers.html#$",
    }),
}


def inventory(project: str, version: str, entries: dict[tuple[str, str], str]) -> bytes:
    """The bytes of an objects.inv (format version 2) holding these entries."""
    header = (f"# Sphinx inventory version 2\n# Project: {project}\n# Version: {version}\n"
              "# The remainder of this file is compressed using zlib.\n").encode()
    lines = "".join(f"{name} py:{role} 1 {uri} -\n" for (role, name), uri in sorted(entries.items(), key=lambda e: e[0][1]))
    return header + zlib.compress(lines.encode())


def main() -> None:
    for project, (version, entries) in INVENTORIES.items():
        (HERE / f"{project}.inv").write_bytes(inventory(project, version, entries))
        print(f"{project}.inv: {len(entries)} names")


if __name__ == "__main__":
    main()
