"""The package layout (issue 16): the ``models/`` folder is installed as ``phsym.models`` (a
``package-dir`` mapping in pyproject.toml), never as a top-level ``models`` package, and nothing
imports it under that name (from the repository root, ``import models`` would still find the
folder and load every module a second time, under another name)."""

from __future__ import annotations

import re
import subprocess
import sys
import tomllib
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
SETUPTOOLS = tomllib.loads((ROOT / "pyproject.toml").read_text(encoding="utf-8"))["tool"]["setuptools"]


def test_every_package_folder_is_listed_and_models_is_inside_phsym():
    dirs = {name: ROOT / folder for name, folder in SETUPTOOLS["package-dir"].items()}
    assert dirs == {"phsym": ROOT / "phsym", "phsym.models": ROOT / "models"}
    found = set()
    for name, folder in dirs.items():
        for init in folder.rglob("__init__.py"):
            rel = init.parent.relative_to(folder).parts
            found.add(".".join((name, *rel)))
    assert sorted(found) == sorted(SETUPTOOLS["packages"]), "pyproject.toml [tool.setuptools] packages"
    assert not any(p == "models" or p.startswith("models.") for p in SETUPTOOLS["packages"])
    assert SETUPTOOLS["package-data"]["phsym.models"] == ["scenarios/*.toml", "schemas/*.json"]


BARE = re.compile(r"^\s*(from models(\.\w+)* import|import models\b)|(?<![\w./-])models\.\w+:\w+", re.M)


def test_no_source_imports_a_top_level_models():
    files = [ROOT / "README.md", ROOT / "examples" / "tutorial.ipynb"]
    for d in ("phsym", "models", "tests", "benchmarks", "examples"):
        files += (ROOT / d).rglob("*.py")
    offenders = [
        f"{p.relative_to(ROOT)}:{text[: m.start()].count(chr(10)) + 1}"
        for p in files
        for text in [p.read_text(encoding="utf-8")]
        for m in BARE.finditer(text)
    ]
    assert not offenders, f"import phsym.models, not models: {offenders}"


def test_importing_every_module_from_the_repository_root_loads_no_top_level_models():
    script = (
        "import pkgutil, sys\n"
        "import phsym, phsym.cli, phsym.models\n"
        "names = [m.name for m in pkgutil.iter_modules(phsym.models.__path__, 'phsym.models.')]\n"
        "for n in names:\n"
        "    __import__(n)\n"
        "assert 'phsym.models.paper' in names and 'phsym.models.cli' in names, names\n"
        "bad = sorted(m for m in sys.modules if m == 'models' or m.startswith('models.'))\n"
        "assert not bad, bad\n"
        "from phsym.models import scenario\n"
        "assert scenario.load_scenario('line').name == 'line'\n"  # the bundled TOML files
        "print(len(names))\n"
    )
    proc = subprocess.run(
        [sys.executable, "-c", script], cwd=ROOT, capture_output=True, text=True, timeout=300
    )
    assert proc.returncode == 0, proc.stderr
    assert int(proc.stdout.split()[-1]) >= 10
