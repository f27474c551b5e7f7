"""Sphinx configuration of the diffswarm site.

Build it (offline, from the ``docs`` extra) with::

    python -m sphinx -W -b html docs docs/_build/html

The gallery is rendered from ``examples/gallery/`` without executing it: each page shows the
entry's committed figure and table (written by the script at its published size). Set
``DIFFSWARM_DOCS_GALLERY=run`` to execute every entry as well (``DIFFSWARM_GALLERY_SCALE`` shrinks
them). The walkthrough notebook is executed; ``DIFFSWARM_DOCS_NOTEBOOK=off`` renders it without
outputs.
"""

import os
import sys
from pathlib import Path

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE / "_ext"))

import diffswarm  # noqa: E402

project = "diffswarm"
author = "diffswarm developers"
copyright = "2026, diffswarm developers"
release = diffswarm.__version__
version = ".".join(release.split(".")[:2])

extensions = [
    "sphinx.ext.autodoc",
    "sphinx.ext.autosummary",
    "sphinx.ext.mathjax",
    "numpydoc",
    "sphinx_gallery.gen_gallery",
    "myst_nb",
    "diffswarm_docs",
]

source_suffix = {".rst": "restructuredtext", ".md": "myst-nb", ".ipynb": "myst-nb"}
templates_path = ["_templates"]
exclude_patterns = [
    "_build", "**/.ipynb_checkpoints", "auto_gallery/*.ipynb", "auto_gallery/*.py", "auto_gallery/*.zip",
    "gallery/*.md",  # each is included in its gallery page
    "static/validation.md",  # included in static_validation.md
    "sg_execution_times.rst",
    "reproduction/results.nc", "static/results.nc", "**/__pycache__",
    "studies/communication/*/**",  # the studies' stores and per-study outputs
]

# every reference must resolve; the build is offline (no intersphinx), so names of other
# libraries in docstrings are not links
nitpicky = True
nitpick_ignore_regex = [
    (r"py:.*", r"(numpy|np|xarray|xr|matplotlib|mpl|scipy|dask|distributed|zarr|numba|panel|bokeh|tqdm|argparse|pathlib|"
               r"dataclasses|collections|concurrent|typing|os|io|enum|types|tomllib|datetime|sphinx|imageio)(\..*)?"),
    (r"py:class", r".*\._\w+"),  # a private base class named by show-inheritance is plain text
]

# ---- autodoc, autosummary, numpydoc
autosummary_generate = True
autosummary_ignore_module_all = False
autodoc_default_options = {"members": True, "show-inheritance": True}
autodoc_member_order = "bysource"
autodoc_typehints = "none"  # the numpydoc sections give the types
numpydoc_show_class_members = False
numpydoc_class_members_toctree = False
numpydoc_xref_param_type = False
numpydoc_validation_checks = {"GL08"}  # every public object has a docstring
numpydoc_validation_exclude = {r"\.__\w+__$", r"\._\w+$"}

# ---- MyST and notebooks
myst_enable_extensions = ["dollarmath", "colon_fence", "deflist"]
myst_heading_anchors = 4
# the walkthrough is committed without outputs (tests/test_notebook.py): the build runs it (about 15 s)
nb_execution_mode = "off" if os.environ.get("DIFFSWARM_DOCS_NOTEBOOK") == "off" else "force"
nb_execution_timeout = 1800
nb_execution_raise_on_error = True

# ---- the gallery
_RUN_GALLERY = os.environ.get("DIFFSWARM_DOCS_GALLERY") == "run"
sphinx_gallery_conf = {
    "examples_dirs": str(HERE.parent / "examples" / "gallery"),
    "gallery_dirs": "auto_gallery",
    "filename_pattern": r"/plot_",
    "plot_gallery": _RUN_GALLERY,
    "download_all_examples": False,
    "remove_config_comments": True,
    "within_subsection_order": "FileNameSortKey",
    "matplotlib_animations": False,
    "show_memory": False,
    "write_computation_times": False,  # its page loads scripts from a CDN (the site is offline)
    "abort_on_example_error": True,
    "only_warn_on_example_error": False,
    "reset_modules": ("matplotlib",),
}

# ---- HTML
html_theme = "pydata_sphinx_theme"
html_title = f"diffswarm {release}"
html_theme_options = {
    "navigation_with_keys": False,
    "show_toc_level": 2,
    "header_links_before_dropdown": 4,
}
