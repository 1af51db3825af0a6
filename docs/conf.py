"""Sphinx configuration of the atvsteer documentation.

Build (from the repository root, after the README's install):
``.venv/bin/python -m sphinx -W --keep-going -n -b html docs docs/_build/html``
"""

import os
import sys
import tempfile
from importlib.metadata import version as _version
from pathlib import Path

# the local extension (docs/_ext/atvdocs.py); the package itself is installed
sys.path.insert(0, str(Path(__file__).parent / "_ext"))

project = "atvsteer"
author = "the atvsteer developers"
copyright = "2026, the atvsteer developers"  # noqa: A001 - Sphinx's name
release = _version("atvsteer")  # the version is written once, in pyproject.toml
version = release

extensions = [
    "sphinx.ext.autodoc",
    "sphinx.ext.autosummary",
    "sphinx.ext.mathjax",
    # MathJax itself, copied into the site: the equations render without a network
    "sphinx-mathjax-offline",
    "numpydoc",
    "myst_parser",
    "sphinxarg.ext",
    "sphinx_gallery.gen_gallery",
    "atvdocs",
]

source_suffix = {".rst": "restructuredtext", ".md": "markdown"}
exclude_patterns = ["_build", "auto_examples/*.ipynb", "auto_examples/*.py",
                    "auto_examples/*.zip", "auto_examples/*.json", "auto_examples/*.md5",
                    "**/sg_execution_times.rst"]
templates_path = ["_templates"]
root_doc = "index"
nitpicky = True
# types named in numpydoc docstrings and signatures that belong to other projects
# (no intersphinx: the build machine reaches the package registries only)
nitpick_ignore_regex = [
    ("py:class", r"(numpy|np|ca|casadi|control|pathlib|matplotlib|distributed|"
                 r"collections\.abc|typing|pydantic)\..*"),
    ("py:class", r"(ndarray|array_like|callable|optional|sequence|mapping|iterable|"
                 r"Path|Figure|Axes|DM|SX|MX|Function|StateSpace|TransferFunction|"
                 r"Client|BaseModel|ArrayLike)"),
]

# --- MyST: the model's equations (``$...$``, ``$$...$$``) and the guide's tables ---
myst_enable_extensions = ["dollarmath", "amsmath", "colon_fence", "deflist"]
myst_heading_anchors = 3
myst_dmath_double_inline = True
# myst.header: the included results/README.md starts at level 2; config.cache:
# sphinx-gallery's configuration holds functions (the argv hook), which Sphinx cannot pickle
suppress_warnings = ["myst.header", "config.cache"]

# --- the API reference ---
autosummary_generate = True
autodoc_typehints = "none"  # numpydoc's Parameters sections carry the types and units
autodoc_default_options = {"members": False}
numpydoc_show_class_members = False
numpydoc_attributes_as_param_list = True
numpydoc_xref_param_type = False
numpydoc_validation_checks = {"GL08"}  # a documented object without a docstring
numpydoc_validation_exclude = {r"\.__init__$", r"\.model_post_init$"}

# --- the gallery: examples/ run at build time on small settings ---
_GALLERY_OUT = Path(os.environ.get("ATVSTEER_GALLERY_OUT", tempfile.gettempdir())) / \
    "atvsteer-gallery"


def _argv(gallery_conf, script_vars):
    """Each example on small settings (``--quick``), writing into a scratch folder."""
    name = Path(script_vars["src_file"]).stem
    return ["--quick", "--out", str(_GALLERY_OUT / name)]


sphinx_gallery_conf = {
    "examples_dirs": "../examples",
    "gallery_dirs": "auto_examples",
    "filename_pattern": r".*\.py",
    "reset_argv": _argv,
    "image_scrapers": ("atvdocs.written_scraper",),
    "abort_on_example_error": True,
    "download_all_examples": False,
    "line_numbers": False,
    "remove_config_comments": True,
    "show_memory": False,
    "write_computation_times": False,
}

html_theme = "furo"
html_title = f"atvsteer {release}"
html_static_path: list[str] = []
