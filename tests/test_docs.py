"""The API reference (``docs/api``, Sphinx) builds with warnings as errors and has a page for
every public name of ``phsym.__all__`` and for every module of the ``phsym.models`` package."""

from __future__ import annotations

import pkgutil
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

import phsym
from phsym import models

ROOT = Path(__file__).resolve().parents[1]


def build_html(root: Path) -> Path:
    """Sphinx on a copy of ``docs/api`` under ``root`` (autosummary writes its stub pages into
    the source directory: in the checkout, two xdist workers would write the same files, and
    every run would write into the repository); returns the HTML directory."""
    src = root / "src"
    shutil.copytree(ROOT / "docs" / "api", src, ignore=shutil.ignore_patterns("_build", "generated"))
    out = root / "html"
    proc = subprocess.run(
        [sys.executable, "-m", "sphinx", "-W", "--keep-going", "-q", "-b", "html", str(src), str(out)],
        cwd=ROOT,
        capture_output=True,
        text=True,
        timeout=600,
    )
    assert proc.returncode == 0, f"sphinx-build -W failed:\n{proc.stdout}\n{proc.stderr}"
    return out


@pytest.fixture(scope="module")
def html(tmp_path_factory) -> Path:
    pytest.importorskip("sphinx", reason="the docs extra: pip install -e '.[docs]'")
    return build_html(tmp_path_factory.mktemp("docs"))


def test_every_public_name_has_a_page(html):
    missing = [n for n in phsym.__all__ if not (html / "generated" / f"phsym.{n}.html").is_file()]
    assert not missing, f"no API page for phsym.{missing}"
    index = (html / "generated" / "phsym.html").read_text(encoding="utf-8")
    assert all(f"phsym.{n}.html" in index for n in phsym.__all__)


def test_every_models_module_has_a_page(html):
    mods = [m.name for m in pkgutil.iter_modules(models.__path__)]
    assert "paper" in mods and "figures" in mods
    missing = [m for m in mods if not (html / "generated" / f"phsym.models.{m}.html").is_file()]
    assert not missing, f"no API page for phsym.models.{missing}"


def test_a_page_carries_its_docstring(html):
    page = (html / "generated" / "phsym.to_casadi.html").read_text(encoding="utf-8")
    assert "CasADi functions for the vector field" in page
    assert "Parameters" in page and "Examples" in page


def test_a_reexported_constant_has_its_own_description(html):
    page = (html / "generated" / "phsym.STRICT_FLAGS.html").read_text(encoding="utf-8")
    assert "default flags of" in page and "-Werror" in page
    assert "Built-in immutable sequence" not in page  # not the docstring of tuple
