"""Package conventions of the command line: --version, python -m phsym, -q/-v via logging."""

from __future__ import annotations

import importlib.metadata
import logging
import os
import subprocess
import sys
from pathlib import Path

import pytest

import phsym
from phsym.cli import USAGE, main

ROOT = Path(__file__).resolve().parents[1]


def test_version(capsys):
    with pytest.raises(SystemExit) as exc:
        main(["--version"])
    assert exc.value.code == 0
    assert capsys.readouterr().out.strip() == f"phsym {phsym.__version__}"
    assert phsym.__version__ == importlib.metadata.version("phsym")


def _run_module(*args: str) -> subprocess.CompletedProcess:
    env = {**os.environ, "PYTHONPATH": str(ROOT)}
    return subprocess.run(
        [sys.executable, "-m", "phsym", *args], capture_output=True, text=True, cwd=ROOT, env=env, timeout=300
    )


def test_python_dash_m():
    out = _run_module("--version")
    assert out.returncode == 0 and out.stdout.strip() == f"phsym {phsym.__version__}"
    out = _run_module("verify", "phsym.models.components:mass_spring_damper")
    assert out.returncode == 0 and "PROVED" in out.stdout
    out = _run_module()  # no subcommand: a usage error
    assert out.returncode == USAGE and "usage: phsym" in out.stderr


@pytest.fixture
def chatty(tmp_path):
    f = tmp_path / "chatty.py"
    f.write_text(
        "import logging\nfrom phsym.models.components import mass_spring_damper\n"
        "log = logging.getLogger('phsym.chatty')\n"
        "def model():\n"
        "    log.debug('debug-line'); log.info('info-line'); log.warning('warning-line')\n"
        "    return mass_spring_damper()\n"
    )
    return f"{f}:model"


@pytest.mark.parametrize(
    ("flags", "shown", "hidden"),
    [
        ([], ["warning-line"], ["info-line", "debug-line"]),
        (["-v"], ["warning-line", "info-line"], ["debug-line"]),
        (["-vv"], ["warning-line", "info-line", "debug-line"], []),
        (["-q"], [], ["warning-line", "info-line", "debug-line"]),
    ],
)
def test_verbosity_goes_through_logging(capsys, chatty, flags, shown, hidden):
    assert main([*flags, "verify", chatty]) == 0
    err = capsys.readouterr().err
    for s in shown:
        assert f"phsym: {s.split('-')[0].upper()}: {s}" in err
    for s in hidden:
        assert s not in err
    # main leaves the logger as it found it
    log = logging.getLogger("phsym")
    assert all(type(h).__name__ != "_CLIHandler" for h in log.handlers)


def test_quiet_and_verbose_exclude_each_other(capsys):
    with pytest.raises(SystemExit) as exc:
        main(["-q", "-v", "verify", "phsym.models.components:mass_spring_damper"])
    assert exc.value.code == USAGE
    assert "not allowed with argument" in capsys.readouterr().err


def test_library_has_a_null_handler_only():
    hs = logging.getLogger("phsym").handlers
    assert any(isinstance(h, logging.NullHandler) for h in hs)


def test_py_typed_is_shipped():
    import importlib.resources
    import tomllib

    assert importlib.resources.files("phsym").joinpath("py.typed").is_file()
    cfg = tomllib.loads((ROOT / "pyproject.toml").read_text())
    assert "py.typed" in cfg["tool"]["setuptools"]["package-data"]["phsym"]
