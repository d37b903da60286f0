"""The library's command line stays generic (issue 16): ``phsym.cli`` does not import the paper's
package; packages add commands through ``phsym.commands`` entry points (``register(commands)``),
the paper's pipeline (``phsym.models.cli``) included."""

from __future__ import annotations

import importlib.metadata
import subprocess
import sys
import textwrap
from pathlib import Path

import pytest

import phsym.cli
from phsym.cli import BAD_INPUT, CRASHED, USAGE, build_parser, main

ROOT = Path(__file__).resolve().parents[1]
PAPER_COMMANDS = ["audit", "generate", "simulate", "sweep", "reproduce"]


def _modules_after(code: str) -> list[str]:
    script = f"import sys\n{code}\nprint(' '.join(sorted(sys.modules)))"
    proc = subprocess.run(
        [sys.executable, "-c", script], cwd=ROOT, capture_output=True, text=True, timeout=120
    )
    assert proc.returncode == 0, proc.stderr
    return proc.stdout.split()


def test_importing_the_cli_imports_no_paper_module():
    loaded = _modules_after("import phsym.cli")
    assert "phsym.cli" in loaded
    assert not [m for m in loaded if m.split(".")[:2] == ["phsym", "models"] or m.split(".")[0] == "models"]


def test_listing_the_commands_imports_only_the_paper_cli():
    loaded = _modules_after("import phsym.cli\nphsym.cli.build_parser()")
    paper = sorted(m for m in loaded if m.startswith("phsym.models"))
    assert paper == ["phsym.models", "phsym.models.cli"]  # not paper, scenario, figures, ...


def test_the_paper_registers_through_its_entry_point():
    eps = {ep.name: ep.value for ep in phsym.cli.command_entry_points()}
    assert eps.get("paper") == "phsym.models.cli:register"
    choices = _subcommands(build_parser())
    assert choices == ["verify", *PAPER_COMMANDS]


def _subcommands(parser) -> list[str]:
    (sub,) = [a for a in parser._actions if a.dest == "command"]
    return list(sub.choices)


PLUGIN = textwrap.dedent(
    """
    from phsym.results import Status

    def register(commands):
        p = commands.add("hello", run, help="say hello from a user package")
        p.add_argument("--name", default="world")

    def run(args):
        print(f"hello {args.name}")
        return 5 if args.name == "five" else 0

    def targets(commands):
        commands.verify_targets(checks, "a greeting")

    def checks(target):
        return [{"check": f"greet {target}", "status": Status.PROVED, "detail": "polite"}]

    def broken(commands):
        raise RuntimeError("no luck")

    def twice(commands):
        commands.add("verify", run, help="clash")
    """
)


@pytest.fixture
def plugins(tmp_path, monkeypatch):
    """Install entry points of a user package (``userpkg``, written to tmp_path) instead of the
    discovered ones: ``plugins("register", ...)``."""
    (tmp_path / "userpkg.py").write_text(PLUGIN)
    monkeypatch.syspath_prepend(str(tmp_path))

    def use(*funcs: str) -> None:
        eps = [
            importlib.metadata.EntryPoint(name=f, value=f"userpkg:{f}", group="phsym.commands") for f in funcs
        ]
        monkeypatch.setattr(phsym.cli, "command_entry_points", lambda: eps)

    return use


def test_an_entry_point_adds_a_command(plugins, capsys):
    plugins("register")
    with pytest.raises(SystemExit) as exc:
        main(["--help"])
    assert exc.value.code == 0
    out = capsys.readouterr().out
    assert "hello" in out and "say hello from a user package" in out
    assert "{verify,hello}" in out  # only the discovered packages' commands
    assert main(["hello", "--name", "five"]) == 5
    assert capsys.readouterr().out == "hello five\n"
    with pytest.raises(SystemExit) as exc:
        main(["hello", "--nom", "x"])
    assert exc.value.code == USAGE


def test_an_entry_point_adds_verify_targets(plugins, capsys):
    plugins("targets")
    assert main(["verify", "everyone"]) == 0
    assert capsys.readouterr().out.split() == ["PROVED", "greet", "everyone:", "polite"]
    with pytest.raises(SystemExit):
        main(["verify", "--help"])
    assert "or a greeting" in capsys.readouterr().out


def test_without_registered_targets_verify_wants_a_factory(plugins, capsys):
    plugins()
    assert main(["verify", "line"]) == BAD_INPUT
    assert "expected 'file.py:function' or 'module:function'" in capsys.readouterr().err
    assert main(["verify", "phsym.models.components:mass_spring_damper"]) == 0


def test_a_broken_package_is_reported_and_left_out(plugins, capsys):
    plugins("broken", "register", "twice")
    parser = build_parser()
    err = capsys.readouterr().err
    assert "phsym: broken (userpkg:broken) failed to register its commands: RuntimeError: no luck" in err
    assert "phsym: twice (userpkg:twice) failed to register its commands: CommandError: twice " in err
    assert "command 'verify' is already defined" in err
    assert _subcommands(parser) == ["verify", "hello"]


def test_a_command_error_gives_the_usual_exit_codes(plugins, tmp_path, capsys, monkeypatch):
    plugins("register")
    import userpkg

    def refuse(args):
        raise phsym.cli.TargetError("no such greeting")

    monkeypatch.setattr(userpkg, "run", refuse)
    assert main(["hello"]) == BAD_INPUT
    assert "phsym hello: no such greeting" in capsys.readouterr().err

    def crash(args):
        raise ZeroDivisionError

    monkeypatch.setattr(userpkg, "run", crash)
    assert main(["hello"]) == CRASHED


def test_one_package_only_handles_verify_targets(plugins, capsys):
    plugins("targets", "targets")
    build_parser()
    err = capsys.readouterr().err
    assert "targets (userpkg:targets): verify TARGETs without ':' are already registered" in err


def test_the_paper_describes_its_verify_targets(capsys):
    with pytest.raises(SystemExit):
        main(["verify", "--help"])
    out = " ".join(capsys.readouterr().out.split())
    assert "package.module:function (a model factory), or a scenario (bundled name or .toml" in out


def test_verify_a_file_that_imports_its_sibling_and_returns_a_network(tmp_path, capsys, monkeypatch):
    """A user's factory file imports its own agent module beside it (ModuleNotFoundError
    before: the file's folder was not on the path) and returns a Network (refused before,
    although ph.verify takes it)."""
    (tmp_path / "agent15.py").write_text(
        "import sympy as sp\nimport phsym as ph\n"
        "q, p, z = sp.symbols('q p z', real=True)\n"
        "def agent():\n"
        "    return ph.PHSystem('agent', (q, p), p**2 / 2 + q**2 / 2, J=[[0, 1], [-1, 0]],\n"
        "                       R=sp.diag(0, 1), ports={'f': [[0], [1]]})\n"
        "def spring():\n"
        "    return ph.PHSystem('spring', (z,), z**2 / 2, J=[[0]], ports={'in': [[1]]})\n"
    )
    (tmp_path / "factory15.py").write_text(
        "import phsym as ph\nfrom agent15 import agent, spring\n"
        "def team():\n"
        "    return ph.network([(0, 1), (1, 2)], agent(), spring(), 'f', 'in')\n"
    )
    monkeypatch.chdir(tmp_path.parent)  # not the files' folder
    monkeypatch.setattr(sys, "path", list(sys.path))  # the folder goes onto a copy
    assert main(["verify", f"{tmp_path / 'factory15.py'}:team"]) == 0
    assert "PROVED" in capsys.readouterr().out
