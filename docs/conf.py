"""Sphinx configuration of the sb3-peril documentation (``sphinx-build -W -b html docs docs/_build/html``).

The pages are Markdown (MyST); the API reference is generated from the docstrings by autodoc, which imports the
installed package: nothing is mocked, and the optional Meta-World adapter imports without ``metaworld``.
"""

from __future__ import annotations

import sb3_peril

project = "sb3-peril"
author = "sb3-peril contributors"
copyright = "sb3-peril contributors"
release = sb3_peril.__version__
version = release

extensions = [
    "myst_parser",
    "sphinx.ext.autodoc",
    "sphinx.ext.mathjax",
    "sphinx.ext.viewcode",
]

source_suffix = {".rst": "restructuredtext", ".md": "markdown"}
exclude_patterns = ["_build"]

#: MyST: ``$...$`` / ``$$...$$`` maths, ``:::`` fences for directives, definition lists, anchors for ``##`` headings
myst_enable_extensions = ["amsmath", "colon_fence", "deflist", "dollarmath"]
myst_heading_anchors = 3

autodoc_member_order = "bysource"
autodoc_typehints = "description"
autodoc_default_options = {"members": True, "show-inheritance": True}
#: type hints name SB3, torch and gymnasium types that no inventory resolves offline: left as text, not warnings
nitpicky = False

html_theme = "furo"
html_title = f"sb3-peril {release}"
