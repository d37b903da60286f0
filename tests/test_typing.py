"""``mypy phsym`` (the ``[tool.mypy]`` configuration of pyproject.toml) reports no errors."""

import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent


def test_mypy_phsym_is_clean(tmp_path):
    proc = subprocess.run(
        [sys.executable, "-m", "mypy", "--cache-dir", str(tmp_path / "mypy_cache"), "phsym"],
        cwd=ROOT,
        capture_output=True,
        text=True,
        timeout=600,
    )
    assert proc.returncode == 0, f"mypy phsym:\n{proc.stdout}{proc.stderr}"
    assert "Success: no issues found" in proc.stdout


def test_mypy_phsym_models_is_clean(tmp_path):
    """``phsym.models`` (the ``models/`` folder, mapped by ``package-dir``) laid out as the wheel
    installs it, ``phsym/models/``: mypy does not follow the mapping in the source tree, and
    ``phsym`` no longer imports it."""
    import shutil

    tree = tmp_path / "tree"
    ignore = shutil.ignore_patterns("__pycache__")
    shutil.copytree(ROOT / "phsym", tree / "phsym", ignore=ignore)
    shutil.copytree(ROOT / "models", tree / "phsym" / "models", ignore=ignore)
    shutil.copy(ROOT / "pyproject.toml", tree)
    proc = subprocess.run(
        [sys.executable, "-m", "mypy", "--cache-dir", str(tmp_path / "mypy_cache"), "-p", "phsym.models"],
        cwd=tree,
        capture_output=True,
        text=True,
        timeout=600,
    )
    assert proc.returncode == 0, f"mypy -p phsym.models:\n{proc.stdout}{proc.stderr}"
    assert "Success: no issues found" in proc.stdout
