"""Sphinx configuration of the bipedknee documentation.

Build: ``sphinx-build -W --keep-going -b html docs docs/_build/html`` (``pip install -e ".[docs]"``).
The notebooks (``docs/notebooks`` links to ``notebooks/``) are stored without outputs, so the build
executes them (myst-nb; 15-40 s on 2 cores once the Numba kernels are compiled), so the pages show
what the current code computes.
"""

from __future__ import annotations

from importlib.metadata import version as _version

project = "bipedknee"
author = "bipedknee developers"
copyright = "bipedknee developers, Apache-2.0"
release = _version("bipedknee")
version = ".".join(release.split(".")[:2])

extensions = [
    "sphinx.ext.autodoc",
    "sphinx.ext.napoleon",
    "sphinx.ext.viewcode",
    "myst_nb",
]
exclude_patterns = ["_build", "notebooks/.ipynb_checkpoints", "**/.ipynb_checkpoints"]
source_suffix = {".rst": "restructuredtext", ".md": "myst-nb", ".ipynb": "myst-nb"}

# autodoc + napoleon: Google-style docstrings, members in source order, hints in the signature
napoleon_google_docstring = True
napoleon_numpy_docstring = False
napoleon_use_rtype = False
autodoc_member_order = "bysource"
autodoc_typehints = "signature"
autodoc_default_options = {"members": True, "show-inheritance": True}
autoclass_content = "class"

# MyST: $...$ math in the included Markdown, heading anchors for in-page links
myst_enable_extensions = ["dollarmath", "amsmath", "colon_fence"]
myst_heading_anchors = 3

# myst-nb: the stored notebooks have no outputs; execute them at every build
nb_execution_mode = "force"  # `-D nb_execution_mode=off` builds without outputs, faster
nb_execution_timeout = 300
nb_execution_raise_on_error = True
nb_merge_streams = True

html_theme = "alabaster"
html_title = f"bipedknee {release}"
html_theme_options = {"description": "Knee designs of planar walking robots", "fixed_sidebar": True}
