"""The site's own Sphinx hooks: the face table, the module constants, the signatures, the
references written through re-exports, and the command-line reference.

Loaded by ``docs/conf.py`` (``extensions = [..., "symplatoon_docs"]``); parallel safe.
"""

from __future__ import annotations

import argparse
import importlib
import inspect
import os
import re

from docutils import nodes
from docutils.parsers.rst import directives
from sphinx.util.docutils import SphinxDirective


def _face_table(app, docname, source):
    """Replace ``FACE_TABLE`` in ``api/face`` by the table of every name of ``symplatoon.__all__``."""
    if docname != "api/face":
        return
    import symplatoon
    from symplatoon import _EXPORTS

    rows = []
    for name in sorted(symplatoon.__all__, key=str.lower):
        module = f"symplatoon.{_EXPORTS[name]}"
        rows.append(f"   * - :py:obj:`~{module}.{name}`\n     - :py:mod:`{module}`")
    table = ".. list-table::\n   :header-rows: 1\n   :widths: 40 60\n\n   * - name\n     - defined in\n" + "\n".join(rows)
    source[0] = source[0].replace("FACE_TABLE", "```{eval-rst}\n" + table + "\n```")


def _clean_signature(app, what, name, obj, options, signature, return_annotation):
    """Two repairs of autodoc's signatures.

    numpy's ``ArrayLike`` is shown by its name (evaluated, it is a long union of numpy's private
    classes), and a dataclass field's ``<factory>`` default becomes ``...`` (``<factory>`` is not
    Python, so the signature parser would fall back to splitting at commas).
    """
    import numpy.typing
    from sphinx.util.typing import stringify_annotation

    expanded = stringify_annotation(numpy.typing.ArrayLike, "fully-qualified")

    def clean(text):
        return None if text is None else text.replace(expanded, "numpy.typing.ArrayLike").replace("<factory>", "...")

    return clean(signature), clean(return_annotation)


#: Names as the annotations spell them, for the functions whose annotations autodoc cannot
#: evaluate (they name a class imported only under ``TYPE_CHECKING``) and so shows as written.
ANNOTATION_ALIASES = {
    "NDArray": "numpy.typing.NDArray",
    "ArrayLike": "numpy.typing.ArrayLike",
    "np.ndarray": "numpy.ndarray",
    **{f"np.{t}": f"numpy.{t}" for t in ("float64", "complex128", "int64", "int8", "intp", "bool_", "bool")},
    "StateSpace": "control.StateSpace",
    "TransferFunction": "control.TransferFunction",
    "Axes": "matplotlib.axes.Axes",
    "Figure": "matplotlib.figure.Figure",
    "pd.DataFrame": "pandas.DataFrame",
    "DataFrame": "pandas.DataFrame",
}


def _annotation_alias(app, env, node, contnode):
    """Resolve a name of :data:`ANNOTATION_ALIASES` through intersphinx under its full name."""
    target = node.get("reftarget")
    if node.get("refdomain") != "py" or target not in ANNOTATION_ALIASES:
        return None
    from sphinx.ext import intersphinx

    node = node.deepcopy()
    node["reftarget"] = ANNOTATION_ALIASES[target]
    return intersphinx.missing_reference(app, env, node, contnode)


def _lookup(target, module):
    """The object a reference names, looked up as written, relative to the module, through the face.

    Returns ``(object, owner, attribute)`` or None.
    """
    target = target.lstrip("~.")
    for candidate in (target, f"{module}.{target}" if module else None, f"symplatoon.{target}"):
        if not candidate:
            continue
        parts = candidate.split(".")
        for cut in range(len(parts) - 1, 0, -1):
            try:
                obj = importlib.import_module(".".join(parts[:cut]))
            except ImportError:
                continue
            try:
                for attribute in parts[cut:]:
                    owner, obj = obj, getattr(obj, attribute)
            except AttributeError:
                break
            return obj, owner, parts[-1]
    return None


_DOCUMENTED: dict[int, str] = {}


def _documented_names(env):
    """id(object) -> documented name, for the classes, functions and modules of the API pages."""
    if not _DOCUMENTED:
        for name, entry in env.get_domain("py").objects.items():
            if entry.objtype in ("class", "exception", "function", "method", "module", "property"):
                found = _lookup(name, None)
                if found is not None:
                    _DOCUMENTED.setdefault(id(found[0]), name)
    return _DOCUMENTED


def _own_name(app, env, node, contnode):
    """Resolve a reference to the package's own objects written through a re-export or the face.

    ``synthesis.hinf_synthesis`` is documented as ``synthesis.lmi.hinf_synthesis``; ``Topology``
    (from a module that does not define it) is the face's ``symplatoon.Topology``, documented in
    ``symplatoon.traffic.topology``. Constants go by their owner's documented name.
    """
    if node.get("refdomain") != "py":
        return None
    found = _lookup(node["reftarget"], node.get("py:module"))
    if found is None:  # relative to the module whose docstring holds the reference (a re-exported object's)
        origin = re.search(r"docstring of ([\w.]+)", str(node.source or ""))
        if origin:
            found = _lookup(node["reftarget"], origin.group(1).rsplit(".", 1)[0])
    if found is None:
        return None
    obj, owner, attribute = found
    documented = _documented_names(env)
    name = documented.get(id(obj))
    if name is None and id(owner) in documented:
        name = f"{documented[id(owner)]}.{attribute}"
    if name is None:
        defined = getattr(obj, "__module__", None) or getattr(owner, "__name__", "")
        if any(part.startswith("_") for part in str(defined).split(".")):
            return contnode  # defined in a private module, not in the API reference: shown as code
        return None
    entry = env.get_domain("py").objects.get(name)
    if entry is None:
        return None
    from sphinx.util.nodes import make_refnode

    return make_refnode(app.builder, node["refdoc"], entry.docname, entry.node_id, contnode, name)


def _module_data(app, docname, source):
    """After each ``automodule`` of the API pages, an ``autodata`` for its undocumented constants.

    autodoc documents a module's constant only when a ``#:`` comment precedes it in that module's
    source; a constant of ``__all__`` without one (or re-exported from a private module) would
    otherwise have no entry.
    """
    if not docname.startswith("api/"):
        return
    from sphinx.pycode import ModuleAnalyzer

    def extra(match):
        name = match.group(1)
        module = importlib.import_module(name)
        try:
            documented = {attr for (_, attr) in ModuleAnalyzer.for_module(name).find_attr_docs()}
        except Exception:
            documented = set()
        lines = []
        for member in getattr(module, "__all__", ()):
            value = getattr(module, member)
            if inspect.isclass(value) or inspect.isroutine(value) or inspect.ismodule(value) or member in documented:
                continue
            lines.append(f"\n.. autodata:: {name}.{member}\n   :no-value:\n")
        return match.group(0) + "".join(lines)

    source[0] = re.sub(r"^\.\. automodule:: (\S+)\n   :members:\n(?:   :\S.*\n)*", extra, source[0], flags=re.M)


def _help_text(parser: argparse.ArgumentParser) -> str:
    """``parser.format_help()`` at a fixed width of 100 columns (argparse reads ``COLUMNS``)."""
    saved = os.environ.get("COLUMNS")
    os.environ["COLUMNS"] = "100"
    try:
        return parser.format_help()
    finally:
        if saved is None:
            del os.environ["COLUMNS"]
        else:
            os.environ["COLUMNS"] = saved


def subcommands(parser: argparse.ArgumentParser) -> dict[str, tuple[str, argparse.ArgumentParser]]:
    """Each sub-command's name -> (its one-line help, its parser), in ``--help`` order."""
    (action,) = [a for a in parser._actions if isinstance(a, argparse._SubParsersAction)]
    helps = {choice.dest: choice.help or "" for choice in action._choices_actions}
    return {name: (helps.get(name, ""), sub) for name, sub in action.choices.items()}


class CommandLineReference(SphinxDirective):
    """``.. cli-reference:: module.function``: a section per sub-command of the parser it returns.

    Each section holds the sub-command's description and its ``--help`` text verbatim, so the
    page is what the command prints and cannot drift from it; a table of the commands comes first.
    """

    required_arguments = 1
    option_spec = {"prog": directives.unchanged}

    def run(self) -> list[nodes.Node]:
        module, function = self.arguments[0].rsplit(".", 1)
        parser = getattr(importlib.import_module(module), function)()
        commands = subcommands(parser)
        result: list[nodes.Node] = []

        table = nodes.table(classes=["cli-commands"])
        group = nodes.tgroup(cols=2)
        table += group
        group += [nodes.colspec(colwidth=30), nodes.colspec(colwidth=70)]
        head = nodes.thead()
        head += self._row(nodes.Text("command"), nodes.Text("what it does"))
        body = nodes.tbody()
        for name, (summary, _) in commands.items():
            ref = nodes.reference("", "", internal=True, refid=f"cli-{name}")
            ref += nodes.literal(text=name)
            body += self._row(ref, nodes.Text(summary))
        group += [head, body]
        result.append(table)

        top = nodes.section(ids=["cli-symplatoon"], names=["symplatoon"])
        top += nodes.title(text="symplatoon")
        top += nodes.literal_block(text=_help_text(parser), language="text")
        result.append(top)
        for name, (summary, sub) in commands.items():
            section = nodes.section(ids=[f"cli-{name}"], names=[f"symplatoon {name}"])
            section += nodes.title(text=f"symplatoon {name}")
            if summary:
                section += nodes.paragraph(text=summary[:1].upper() + summary[1:] + ".")
            section += nodes.literal_block(text=_help_text(sub), language="text")
            result.append(section)
        return result

    @staticmethod
    def _row(*cells: nodes.Node) -> nodes.row:
        row = nodes.row()
        for cell in cells:
            entry = nodes.entry()
            paragraph = nodes.paragraph()
            paragraph += cell
            entry += paragraph
            row += entry
        return row


def setup(app):
    app.add_directive("cli-reference", CommandLineReference)
    app.connect("missing-reference", _own_name)
    app.connect("source-read", _face_table)
    app.connect("source-read", _module_data)
    app.connect("autodoc-process-signature", _clean_signature)
    app.connect("missing-reference", _annotation_alias)
    return {"parallel_read_safe": True, "parallel_write_safe": True}
