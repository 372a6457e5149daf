"""Sphinx configuration of the symplatoon site.

Build: ``python -m sphinx -W --keep-going -b html docs docs/_build/html``. No network: the
intersphinx inventories are the local files of ``docs/_inventories`` (written by
``docs/_inventories/make_inventories.py``), and the notebooks are rendered from their stored
outputs (``nb_execution_mode = "off"``).
"""

from __future__ import annotations

import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))
sys.path.insert(0, str(Path(__file__).resolve().parent / "_ext"))

import symplatoon  # noqa: E402

project = "symplatoon"
author = "symplatoon developers"
copyright = "symplatoon developers"
release = version = symplatoon.__version__

extensions = [
    "sphinx.ext.autodoc",
    "sphinx.ext.intersphinx",
    "numpydoc",
    "myst_nb",
    "symplatoon_docs",
]

source_suffix = {".rst": "restructuredtext", ".md": "myst-nb", ".ipynb": "myst-nb"}
exclude_patterns = ["_build", "_inventories", "notebooks/README.md", "**/.ipynb_checkpoints"]
root_doc = "index"

# --- the notebooks: rendered from their committed outputs, never executed here
nb_execution_mode = "off"
nb_merge_streams = True
myst_enable_extensions = ["dollarmath", "amsmath"]
myst_heading_anchors = 3

# --- API reference
autodoc_member_order = "bysource"
autodoc_typehints = "signature"
autodoc_preserve_defaults = True
# Full names in the signatures (the short form's "~" trips the annotation parser inside unions),
# shown unqualified.
autodoc_typehints_format = "fully-qualified"
python_use_unqualified_type_names = True
numpydoc_show_class_members = False
numpydoc_class_members_toctree = False
numpydoc_xref_param_type = False

# --- references: every one must resolve
nitpicky = True
nitpick_ignore: list[tuple[str, str]] = [
    ("py:class", "casadi.Function"),  # CasADi's documentation is Doxygen: no Sphinx inventory to point at
    ("py:class", "threadpool_limits"),  # threadpoolctl's documentation is its README: no inventory either
]
# Private modules and names (a dotted component starting with one underscore) are not part of the
# API reference; a docstring that mentions one shows it as code, unlinked.
nitpick_ignore_regex = [(r"py:.*", r"(.+\.)?_[A-Za-z][^.]*(\..*)?")]

intersphinx_mapping = {
    "python": ("https://docs.python.org/3/", "_inventories/python.inv"),
    "numpy": ("https://numpy.org/doc/stable/", "_inventories/numpy.inv"),
    "scipy": ("https://docs.scipy.org/doc/scipy/", "_inventories/scipy.inv"),
    "control": ("https://python-control.readthedocs.io/en/latest/", "_inventories/control.inv"),
    "cvxpy": ("https://www.cvxpy.org/", "_inventories/cvxpy.inv"),
    "matplotlib": ("https://matplotlib.org/stable/", "_inventories/matplotlib.inv"),
    "pandas": ("https://pandas.pydata.org/docs/", "_inventories/pandas.inv"),
    "sympy": ("https://docs.sympy.org/latest/", "_inventories/sympy.inv"),
}

# --- HTML
html_theme = "pydata_sphinx_theme"
html_title = "symplatoon"
html_static_path: list[str] = []
html_theme_options = {"navigation_with_keys": False, "show_toc_level": 2, "header_links_before_dropdown": 4}


