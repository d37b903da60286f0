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
