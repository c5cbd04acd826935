"""Sphinx configuration of dlreward's API reference (`bash scripts/docs.sh` builds it, warnings
as errors; scripts/test.sh runs that in CI)."""

import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]
# the checkout's package, and the generated example module the page on it documents
sys.path[:0] = [str(ROOT), str(ROOT / "generated")]

project = "dlreward"
author = "the dlreward authors"
extensions = ["sphinx.ext.autodoc"]
# the package's docstrings write `name` for code, as Markdown does
default_role = "code"
autodoc_member_order = "bysource"
autodoc_typehints = "signature"
autodoc_inherit_docstrings = False  # a wrapper's step is not Gymnasium's own documented step
autodoc_default_options = {"undoc-members": False}
html_theme = "alabaster"
html_static_path: list = []
exclude_patterns = ["_build"]


def _plain_text_docstring(app, what, name, obj, options, lines):
    """A generated module's own docstring is plain text (the monitor and Q in KeYmaera X
    syntax, laid out by indentation), not reStructuredText: shown as it is, a literal block."""
    if what == "module" and "MONITORS" in vars(obj) and lines:
        lines[:] = ["::", ""] + ["    " + line for line in lines]


def setup(app):
    app.connect("autodoc-process-docstring", _plain_text_docstring)
