"""Sphinx configuration of the stressbot-gym documentation (MyST Markdown pages, furo theme).

Build it with ``bash scripts/docs.sh`` (warnings are errors); ``tests/test_docs.py`` builds it too.
"""

from __future__ import annotations

import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))  # the checkout's packages (stressbot_gym, agents), as the tests see them

import stressbot_gym  # noqa: E402

project = "stressbot-gym"
author = "stressbot-gym contributors"
copyright = "2026, stressbot-gym contributors"
release = stressbot_gym.__version__
version = release

extensions = [
    "myst_parser",
    "sphinx.ext.autodoc",
    "sphinx.ext.napoleon",
    "sphinx.ext.viewcode",
]

source_suffix = {".md": "markdown", ".rst": "restructuredtext"}
root_doc = "index"
exclude_patterns = ["_build", "Thumbs.db", ".DS_Store"]

myst_enable_extensions = ["colon_fence", "dollarmath"]
myst_heading_anchors = 4  # [text](page.md#a-heading) links, as GitHub writes them

# members defined in each module only: the re-exports (stressbot_gym.planning.nc, stressbot_gym.verification,
# ...) are
# documented where they are defined
autodoc_default_options = {"members": True, "show-inheritance": True, "ignore-module-all": True}
autodoc_member_order = "bysource"
autodoc_typehints = "none"  # signatures as written; the docstrings say what each argument is
autodoc_preserve_defaults = True
autodoc_inherit_docstrings = False  # a method without its own docstring shows none (not gymnasium's or SB3's)
napoleon_google_docstring = True
napoleon_numpy_docstring = True

html_theme = "furo"
html_title = f"stressbot-gym {release}"
html_static_path = ["_static"]
