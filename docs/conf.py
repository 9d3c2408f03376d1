"""Sphinx configuration of the wamrc documentation.

Build (warnings are errors, internal references checked):

    python -m sphinx -W -n --keep-going -b html docs docs/_build/html
    python -m sphinx -W -n --keep-going -b doctest docs docs/_build/doctest
"""

import sys
from pathlib import Path

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE.parent))
sys.path.insert(0, str(HERE / "_ext"))

import gen  # noqa: E402

project = "wamrc"
author = "The wamrc developers"
copyright = "the wamrc developers, MIT licence"
version = release = gen.__version__

extensions = [
    "myst_parser",
    "sphinx.ext.autodoc",
    "sphinx.ext.autosummary",
    "sphinx.ext.doctest",
    "sphinx.ext.mathjax",
    "wamrc_docs",
]
source_suffix = {".md": "markdown", ".rst": "restructuredtext"}
exclude_patterns = ["_build", "_tools", "Thumbs.db", ".DS_Store"]
templates_path = ["_templates"]

myst_enable_extensions = ["dollarmath", "amsmath", "colon_fence", "deflist"]
myst_heading_anchors = 4

autosummary_generate = True
autosummary_imported_members = False
autodoc_default_options = {"members": True, "undoc-members": False, "show-inheritance": False}
autodoc_typehints = "none"          # signatures stay as written; types are in the prose
autodoc_member_order = "bysource"
add_module_names = False

# The doctest builder runs every {doctest} / {testcode} block from the repository's root.
doctest_global_setup = f"""
import os
os.chdir({str(HERE.parent)!r})
"""
doctest_test_doctest_blocks = ""

html_theme = "furo"
html_title = f"wamrc {release}"
html_static_path = []

# Types from other packages are not documented here.
nitpick_ignore_regex = [(r"py:.*", r"(numpy|np|casadi|ca|scipy|mujoco|pathlib|collections|typing|dask|cvxpy)\..*")]


# --- docstrings are plain text -------------------------------------------------------------------
# The packages' docstrings are written as plain text (|e| for absolute values, indented tables,
# x*y), not reStructuredText. So that they render exactly as written, the first paragraph (the
# summary autosummary shows) is escaped and the rest is shown as a literal block.

_RST_SPECIALS = str.maketrans({c: "\\" + c for c in "\\*`|_[]<>"})


def _plain_docstring(app, what, name, obj, options, lines):
    if not lines:
        return
    text = list(lines)
    while text and not text[0].strip():
        text.pop(0)
    split = next((i for i, line in enumerate(text) if not line.strip()), len(text))
    summary = [line.strip().translate(_RST_SPECIALS) for line in text[:split]]
    rest = text[split:]
    while rest and not rest[0].strip():
        rest.pop(0)
    lines[:] = summary + ([""] + ["::", ""] + ["    " + line for line in rest] + [""] if rest else [])


def setup(app):
    app.connect("autodoc-process-docstring", _plain_docstring)
