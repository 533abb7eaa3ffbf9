"""Sphinx configuration: the API reference from the docstrings, and the docs/*.md pages.

Built by ``bash scripts/build_docs.sh`` (warnings are errors) into ``target/docs/html``.
"""

from __future__ import annotations

import exoctl

project = "exoctl"
author = "exoctl developers"
release = version = exoctl.__version__

extensions = [
    "myst_parser",
    "numpydoc",
    "sphinx.ext.autodoc",
    "sphinx.ext.autosummary",
]
source_suffix = {".rst": "restructuredtext", ".md": "markdown"}
root_doc = "index"
exclude_patterns = ["_build", "api/_templates"]
templates_path = ["api/_templates"]

# Every public module of the installed package gets a page (docs/api/index.rst), so a module
# that is added, moved or renamed is documented without editing the docs.
autosummary_generate = True
autodoc_default_options = {"members": True, "show-inheritance": True}
autodoc_typehints = "none"  # numpydoc's Parameters/Returns sections carry the types
numpydoc_show_class_members = False  # autodoc already lists them
numpydoc_xref_param_type = False

myst_heading_anchors = 3

html_theme = "alabaster"
html_title = f"exoctl {release}"
