"""Sphinx configuration of the phsym API reference (``docs/api``).

Build (warnings are errors)::

    pip install -e ".[docs]"
    sphinx-build -W --keep-going -b html docs/api docs/api/_build/html
"""

from __future__ import annotations

import phsym

project = "phsym"
author = "the phsym authors"
release = phsym.__version__
version = phsym.__version__

extensions = [
    "sphinx.ext.autodoc",
    "sphinx.ext.autosummary",
    "sphinx.ext.napoleon",
    "sphinx.ext.mathjax",
    "sphinx.ext.viewcode",
]

# numpydoc-style docstrings, read by napoleon
napoleon_google_docstring = False
napoleon_numpy_docstring = True
napoleon_use_rtype = False
napoleon_preprocess_types = False

autosummary_generate = True
autosummary_imported_members = False
# the phsym page lists exactly phsym.__all__
autosummary_ignore_module_all = False
autodoc_default_options: dict[str, bool] = {}
autodoc_member_order = "bysource"
autodoc_typehints = "description"
autodoc_typehints_format = "short"
# type hints name third-party types that have no reference target here
nitpicky = False
# type fields such as "(K, n) array" make cross-references of their words; a word that names
# several attributes (Network.n, PHSystem.n) is ambiguous there, not an error of the docs
suppress_warnings = ["ref.python"]

templates_path = ["_templates"]
exclude_patterns = ["_build", "generated/*.md"]
html_theme = "alabaster"
html_static_path: list[str] = []


def _data_docstring(app, what, name, obj, options, lines):
    """A constant re-exported by ``phsym`` (``phsym.STRICT_FLAGS``) has no docstring of its own:
    autodoc would show its type's (``tuple``). Use the ``#:`` comment where it is defined."""
    from sphinx.pycode import ModuleAnalyzer

    if what != "data" or not name.startswith("phsym."):
        return
    short = name.rsplit(".", 1)[1]
    for module in sorted({m.__name__ for m in _phsym_modules()}):
        docs = ModuleAnalyzer.for_module(module).find_attr_docs()
        if ("", short) in docs:
            lines[:] = list(docs[("", short)])
            return


def _phsym_modules():
    import sys

    return [m for n, m in sys.modules.items() if n.startswith("phsym.") and m is not None]


def setup(app):
    app.connect("autodoc-process-docstring", _data_docstring)
