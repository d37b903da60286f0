"""Every ``--out`` of the CLI is safe (issue 17, "nothing lost, nothing injected"): refused
targets are left untouched, reruns replace only phsym's own files, temporary directories are
cleaned, and the exit codes of errors do not collide with the verdicts."""

from __future__ import annotations

import json
import os
import socket
import subprocess
import sys
from pathlib import Path

import pytest

from phsym import outdir
from phsym.cli import BAD_INPUT, CRASHED, USAGE, main
from phsym.outdir import MARKER, TMP_MARKER, OutputDirError, output_dir, output_file

SHORT = ["--set", "t_final=1", "--set", "report_times=[0, 1]", "--no-figures"]
RESULTS = ["states.csv", "states.npz", "summary.json"]


def simulate(out, *extra: str) -> int:
    return main(["simulate", "triangle", "--out", str(out), *SHORT, *extra])


def tree(root: Path) -> dict[str, bytes]:
    """Every file below ``root`` (links not followed) with its content."""
    found = {}
    for p in sorted(root.rglob("*")):
        if p.is_file() and not p.is_symlink():
            found[p.relative_to(root).as_posix()] = p.read_bytes()
    return found


def listed(d: Path) -> list[str]:
    return json.loads((d / MARKER).read_text())["files"]


@pytest.fixture
def no_run(monkeypatch):
    """Fail the test if a simulation starts: the --out checks must come first."""
    import phsym.models.scenario

    def refuse(*args, **kwargs):
        raise AssertionError("the simulation started before --out was checked")

    monkeypatch.setattr(phsym.models.scenario, "run_scenario", refuse)


@pytest.mark.parametrize("out", [".", "", "..", "/", "./", "sub/..", "sub/."])
def test_names_that_are_not_a_directory_of_their_own_are_refused(out, tmp_path, monkeypatch, capsys, no_run):
    work = tmp_path / "work"
    (work / "sub").mkdir(parents=True)
    (work / "notebook.ipynb").write_text("mine")
    (tmp_path / "sibling.txt").write_text("mine too")
    monkeypatch.chdir(work)
    before = tree(tmp_path)
    assert simulate(out) == BAD_INPUT
    err = capsys.readouterr().err
    assert f"--out {out!r}" in err and "Traceback" not in err
    assert tree(tmp_path) == before
    assert sorted(p.name for p in tmp_path.iterdir()) == ["sibling.txt", "work"]
    assert sorted(p.name for p in work.iterdir()) == ["notebook.ipynb", "sub"]


def test_home_directory_is_refused(tmp_path, monkeypatch, capsys, no_run):
    home = tmp_path / "home"
    (home / ".ssh").mkdir(parents=True)
    (home / ".ssh" / "id_ed25519").write_text("secret")
    monkeypatch.setenv("HOME", str(home))
    monkeypatch.chdir(home)
    before = tree(home)
    for out in (str(home), str(home) + "/", os.path.expanduser("~")):
        assert simulate(out) == BAD_INPUT
        assert "your home directory" in capsys.readouterr().err
    assert simulate(home, "--force") == BAD_INPUT  # --force does not lift the hard refusals
    assert tree(home) == before and sorted(p.name for p in home.iterdir()) == [".ssh"]


def test_repository_root_and_git_directory_are_refused(tmp_path, capsys):
    repo = tmp_path / "repo"
    (repo / ".git").mkdir(parents=True)
    (repo / ".git" / "HEAD").write_text("ref: refs/heads/main\n")
    (repo / "paper.tex").write_text("mine")
    before = tree(repo)
    assert simulate(repo) == BAD_INPUT
    assert "a repository root (it contains .git)" in capsys.readouterr().err
    assert simulate(repo, "--force") == BAD_INPUT
    assert simulate(repo / ".git" / "out") == BAD_INPUT
    assert "inside a .git directory" in capsys.readouterr().err
    worktree = tmp_path / "worktree"  # a worktree's .git is a file
    worktree.mkdir()
    (worktree / ".git").write_text("gitdir: ../repo/.git\n")
    assert simulate(worktree) == BAD_INPUT
    assert tree(repo) == before and not (repo / ".git" / "out").exists()
    assert simulate(repo / "results") == 0  # a subdirectory of a repository is fine
    assert sorted(p.name for p in (repo / "results").iterdir()) == [MARKER, *RESULTS]


def test_symlink_is_refused_and_its_target_untouched(tmp_path, capsys, no_run):
    target = tmp_path / "target"
    target.mkdir()
    (target / "data.csv").write_text("mine")
    (tmp_path / "link").symlink_to(target)
    empty = tmp_path / "empty"
    empty.mkdir()
    (tmp_path / "link_to_empty").symlink_to(empty)
    (tmp_path / "dangling").symlink_to(tmp_path / "nowhere")
    for name in ("link", "link_to_empty", "dangling"):
        assert simulate(tmp_path / name) == BAD_INPUT
        assert "a symbolic link" in capsys.readouterr().err
    assert simulate(tmp_path / "link", "--force") == BAD_INPUT
    assert tree(target) == {"data.csv": b"mine"} and not list(empty.iterdir())
    assert not (tmp_path / "nowhere").exists()


def test_existing_directory_with_a_user_file_is_refused(tmp_path, capsys, no_run):
    out = tmp_path / "results"
    out.mkdir()
    (out / "notebook.ipynb").write_text("mine")
    assert simulate(out) == BAD_INPUT
    err = capsys.readouterr().err
    assert "not empty (notebook.ipynb) and not written by phsym" in err and "--force" in err
    assert tree(out) == {"notebook.ipynb": b"mine"}
    assert sorted(p.name for p in tmp_path.iterdir()) == ["results"]  # no temporary left
    assert main(["reproduce", "--out", str(out)]) == BAD_INPUT  # refused before the long job
    assert tree(out) == {"notebook.ipynb": b"mine"}


def test_sibling_old_directory_survives(tmp_path):
    old = tmp_path / "res.old"
    old.mkdir()
    (old / "thesis.pdf").write_text("mine")
    assert simulate(tmp_path / "res") == 0
    assert simulate(tmp_path / "res") == 0  # the rerun used to rename res to res.old
    assert tree(old) == {"thesis.pdf": b"mine"}
    assert sorted(p.name for p in tmp_path.iterdir()) == ["res", "res.old"]


def test_rerun_replaces_phsym_files_and_keeps_the_users(tmp_path):
    out = tmp_path / "run"
    argv = ["simulate", "triangle", "--out", str(out), "--set", "t_final=1", "--set", "report_times=[0, 1]"]
    assert main(argv) == 0
    figures = ["energy.png", "signals.png", "trajectories.png"]
    assert listed(out) == sorted([*RESULTS, *figures])
    (out / "notes.txt").write_text("mine")
    (out / "analysis").mkdir()
    (out / "analysis" / "fit.py").write_text("mine")
    first = (out / "summary.json").read_text()
    assert simulate(out, "--set", "t_final=2", "--set", "report_times=[0, 2]") == 0
    assert sorted(p.name for p in out.iterdir()) == sorted([MARKER, "analysis", "notes.txt", *RESULTS])
    assert (out / "notes.txt").read_text() == "mine" and (out / "analysis" / "fit.py").read_text() == "mine"
    assert (out / "summary.json").read_text() != first  # replaced, not kept
    assert json.loads((out / "summary.json").read_text())["samples"][-1]["t"] == 2.0
    doc = json.loads((out / MARKER).read_text())
    assert doc["command"] == "simulate" and doc["phsym_version"] and doc["complete"] is True
    assert doc["files"] == RESULTS  # the user's files are never listed
    assert sorted(p.name for p in tmp_path.iterdir()) == ["run"]


def test_directory_of_another_command_is_refused(tmp_path, capsys, no_run):
    out = tmp_path / "run"
    out.mkdir()
    (out / MARKER).write_text(json.dumps({"command": "reproduce", "files": ["audit.md"]}))
    (out / "audit.md").write_text("phsym's")
    assert simulate(out) == BAD_INPUT
    assert "written by `phsym reproduce`, not `phsym simulate`" in capsys.readouterr().err
    assert (out / "audit.md").read_text() == "phsym's"


def test_force_writes_into_a_foreign_directory_and_deletes_nothing(tmp_path):
    out = tmp_path / "shared"
    out.mkdir()
    (out / "notebook.ipynb").write_text("mine")
    (out / "summary.json").write_text("my own summary")
    assert simulate(out, "--force") == 0
    assert (out / "notebook.ipynb").read_text() == "mine"
    assert json.loads((out / "summary.json").read_text())["scenario"] == "triangle"  # same name: overwritten
    assert listed(out) == RESULTS
    assert simulate(out) == 0  # now phsym's: a plain rerun works
    assert (out / "notebook.ipynb").read_text() == "mine"


def test_force_over_another_commands_output_deletes_none_of_its_files(tmp_path):
    out = tmp_path / "res"
    output_dir(out, "simulate").write(lambda d: (d / "summary.json").write_text("simulate"))
    with pytest.raises(OutputDirError, match="written by `phsym simulate`, not `phsym generate`"):
        output_dir(out, "generate")
    output_dir(out, "generate", force=True).write(lambda d: (d / "a.c").write_text("generate"))
    assert (out / "summary.json").read_text() == "simulate"
    doc = json.loads((out / MARKER).read_text())
    assert doc["command"] == "generate" and doc["files"] == ["a.c"]
    output_dir(out, "generate").write(lambda d: (d / "b.c").write_text("generate"))
    assert sorted(tree(out)) == [MARKER, "b.c", "summary.json"]  # a.c was generate's, summary.json not


def test_stale_temporary_directories_are_cleaned(tmp_path):
    done = subprocess.Popen([sys.executable, "-c", "pass"])
    done.wait()
    host = socket.gethostname()

    def tmpdir(name: str, pid: int | None) -> Path:
        d = tmp_path / name
        (d / "scenarios").mkdir(parents=True)
        (d / "scenarios" / "half.npz").write_text("half-written")
        if pid is not None:
            (d / TMP_MARKER).write_text(json.dumps({"pid": pid, "host": host, "command": "simulate"}))
        return d

    stale = tmpdir(".res.phsym-tmp-k9x2", done.pid)  # killed with kill -9
    live = tmpdir(".res.phsym-tmp-live", os.getpid())  # a run still going
    unmarked = tmpdir(".res.phsym-tmp-mine", None)  # not phsym's marker: not phsym's
    other = tmpdir(".other.phsym-tmp-k9x2", done.pid)  # another target's
    assert simulate(tmp_path / "res") == 0
    assert not stale.exists()
    assert live.exists() and unmarked.exists() and other.exists()
    assert (unmarked / "scenarios" / "half.npz").read_text() == "half-written"
    assert sorted(p.name for p in tmp_path.iterdir()) == sorted(
        [".other.phsym-tmp-k9x2", ".res.phsym-tmp-live", ".res.phsym-tmp-mine", "res"]
    )


@pytest.mark.parametrize(("umask", "mode"), [(0o022, 0o755), (0o027, 0o750), (0o002, 0o775)])
def test_output_directory_respects_the_umask(tmp_path, umask, mode):
    old = os.umask(umask)
    try:
        assert simulate(tmp_path / "res") == 0
    finally:
        os.umask(old)
    assert (tmp_path / "res").stat().st_mode & 0o777 == mode
    assert (tmp_path / "res" / "summary.json").stat().st_mode & 0o777 == 0o666 & ~umask


def test_unwritable_out_is_found_before_the_simulation(tmp_path, capsys, no_run, monkeypatch):
    (tmp_path / "file").write_text("mine")
    assert simulate(tmp_path / "file" / "res") == BAD_INPUT
    assert "is not a directory" in capsys.readouterr().err
    assert simulate(tmp_path / "file") == BAD_INPUT
    assert "exists and is not a directory" in capsys.readouterr().err

    def denied(*args, **kwargs):
        raise PermissionError(13, "Permission denied")

    monkeypatch.setattr(outdir.tempfile, "mkstemp", denied)  # as for a read-only directory
    assert simulate(tmp_path / "res") == BAD_INPUT
    err = capsys.readouterr().err
    assert "cannot write in" in err and "Permission denied" in err
    assert sorted(p.name for p in tmp_path.iterdir()) == ["file"]


@pytest.mark.skipif(os.name != "posix" or os.geteuid() == 0, reason="root writes anywhere")
def test_read_only_parent_is_found_before_the_simulation(tmp_path, capsys, no_run):
    ro = tmp_path / "ro"
    ro.mkdir()
    ro.chmod(0o500)
    try:
        assert simulate(ro / "res") == BAD_INPUT
        assert "cannot write in" in capsys.readouterr().err
    finally:
        ro.chmod(0o700)


def test_audit_out_directory_is_a_clear_error(tmp_path, capsys):
    d = tmp_path / "docs"
    d.mkdir()
    (d / "index.md").write_text("mine")
    assert main(["audit", "--out", str(d)]) == BAD_INPUT
    err = capsys.readouterr().err
    assert "a directory; give a file path such as" in err and "IsADirectoryError" not in err
    assert tree(tmp_path) == {"docs/index.md": b"mine"}
    assert sorted(p.name for p in d.iterdir()) == ["index.md"]  # no temporary file left
    assert main(["audit", "--out", str(d / "index.md")]) == BAD_INPUT  # not phsym's file
    assert "not written by phsym" in capsys.readouterr().err
    assert main(["audit", "--out", "."]) == BAD_INPUT
    assert tree(tmp_path) == {"docs/index.md": b"mine"}


def test_output_file_replaces_only_its_own_file_and_leaves_no_temporary(tmp_path, monkeypatch):
    f = tmp_path / "audit.md"
    f.write_text("# Audit\n\nGenerated by `phsym audit` ...\n")
    output_file(f, signature="Generated by `phsym audit`").write_text("new report")
    assert f.read_text() == "new report"
    with pytest.raises(OutputDirError, match="not written by phsym"):
        output_file(f, signature="Generated by `phsym audit`")
    target = output_file(f, signature="Generated by `phsym audit`", force=True)

    def crash(*args):
        raise OSError(28, "No space left on device")

    monkeypatch.setattr(outdir.os, "replace", crash)
    with pytest.raises(OSError, match="No space left"):
        target.write_text("half")
    assert f.read_text() == "new report" and sorted(p.name for p in tmp_path.iterdir()) == ["audit.md"]
    (tmp_path / "link.md").symlink_to(f)
    with pytest.raises(OutputDirError, match="a symbolic link"):
        output_file(tmp_path / "link.md")


def test_a_failed_build_leaves_the_earlier_result(tmp_path):
    out = output_dir(tmp_path / "res", "simulate")
    out.write(lambda d: (d / "summary.json").write_text("first"))

    def half(d: Path) -> None:
        (d / "summary.json").write_text("half")
        raise RuntimeError("killed")

    with pytest.raises(RuntimeError, match="killed"):
        output_dir(tmp_path / "res", "simulate").write(half)
    assert tree(tmp_path / "res") == {
        MARKER: (tmp_path / "res" / MARKER).read_bytes(),
        "summary.json": b"first",
    }
    assert sorted(p.name for p in tmp_path.iterdir()) == ["res"]


def test_marker_entries_never_reach_outside_or_through_links(tmp_path):
    (tmp_path / "outside.txt").write_text("mine")
    user = tmp_path / "user"
    user.mkdir()
    (user / "a.txt").write_text("mine")
    out = tmp_path / "res"
    output_dir(out, "simulate").write(lambda d: ((d / "sub").mkdir(), (d / "sub" / "a.txt").write_text("x")))
    doc = json.loads((out / MARKER).read_text())
    doc["files"] += ["../outside.txt", str(tmp_path / "outside.txt"), ".git/config", "sub/../../outside.txt"]
    (out / MARKER).write_text(json.dumps(doc))
    (out / "sub" / "a.txt").unlink()
    (out / "sub").rmdir()
    (out / "sub").symlink_to(user)  # someone replaced phsym's subdirectory by a link
    output_dir(out, "simulate").write(lambda d: (d / "summary.json").write_text("{}"))
    assert (tmp_path / "outside.txt").read_text() == "mine" and (user / "a.txt").read_text() == "mine"
    assert listed(out) == ["summary.json"]
    with pytest.raises(OutputDirError, match=r"sub/a.txt \(a directory on its way is a file or a link\)"):
        output_dir(out, "simulate").write(
            lambda d: ((d / "sub").mkdir(), (d / "sub" / "a.txt").write_text(""))
        )
    assert (user / "a.txt").read_text() == "mine"


def test_prune_touched_keeps_the_other_subdirectories(tmp_path):
    def files(*names: str):
        def build(d: Path) -> None:
            for n in names:
                (d / n).parent.mkdir(parents=True, exist_ok=True)
                (d / n).write_text(n)

        return build

    out = tmp_path / "generated"
    output_dir(out, "generate").write(files("line/a.c", "line/old.c", "network/n.c"))
    output_dir(out, "generate").write(files("line/a.c"), prune="touched")
    assert sorted(tree(out)) == [MARKER, "line/a.c", "network/n.c"]
    assert listed(out) == ["line/a.c", "network/n.c"]
    output_dir(out, "generate").write(files("network/n.c"))  # prune="all"
    assert sorted(tree(out)) == [MARKER, "network/n.c"] and not (out / "line").exists()


def test_sweep_out_is_checked_before_the_cases_run(tmp_path, capsys):
    out = tmp_path / "sw"
    out.mkdir()
    (out / "cases.xlsx").write_text("mine")
    args = ["sweep", "triangle", "--grid", "kf_x=1,2", "--out", str(out), "--set", "t_final=1"]
    assert main(args) == BAD_INPUT
    assert "not written by phsym" in capsys.readouterr().err
    assert tree(out) == {"cases.xlsx": b"mine"}


def test_verify_exit_codes_do_not_collide(tmp_path, capsys):
    f = tmp_path / "targets.py"
    f.write_text("def typo():\n    return len(3)\n")
    assert main(["verify", f"{f}:typo"]) == CRASHED
    err = capsys.readouterr().err
    assert "crashed: TypeError" in err and "targets.py, line 2" in err and "Traceback" not in err
    bad = tmp_path / "syntax.py"
    bad.write_text("def f(:\n")
    assert main(["verify", f"{bad}:f"]) == CRASHED
    assert "crashed: SyntaxError" in capsys.readouterr().err
    latin = tmp_path / "latin.py"
    latin.write_bytes(b"def f():\n    return '\xe9t\xe9'\n")  # Latin-1, not UTF-8
    assert main(["verify", f"{latin}:f"]) == CRASHED
    toml = tmp_path / "scenario.toml"
    toml.write_bytes(b"robots = \xff\n")
    assert main(["verify", str(toml)]) == BAD_INPUT
    assert len({0, 1, 2, BAD_INPUT, CRASHED, USAGE}) == 6
    for argv in ([], ["verify"], ["simulate", "triangle"], ["verify", "x", "--bogus"]):
        with pytest.raises(SystemExit) as exc:
            main(argv)
        assert exc.value.code == USAGE, argv


def test_missing_compiler_is_one_line_not_a_traceback(tmp_path, monkeypatch, capsys):
    empty = tmp_path / "bin"
    empty.mkdir()
    monkeypatch.setenv("PATH", str(empty))
    out = tmp_path / "gen"
    assert main(["generate", "ring_N", "--out", str(out)]) == BAD_INPUT
    err = capsys.readouterr().err
    assert "phsym generate: no C compiler found (looked for gcc, cc on the PATH)" in err
    assert "Traceback" not in err and len(err.strip().splitlines()) == 1
    assert sorted(p.name for p in tmp_path.iterdir()) == ["bin"]  # nothing half-written


def test_an_internal_error_has_its_own_code(monkeypatch, capsys):
    import phsym.cli

    def boom(*args, **kwargs):
        raise RuntimeError("a bug in phsym")

    monkeypatch.setattr(phsym.cli, "verify", boom)
    assert main(["verify", "phsym.models.components:mass_spring_damper"]) == CRASHED
    err = capsys.readouterr().err
    assert "Traceback" in err and "RuntimeError: a bug in phsym" in err and "internal error" in err


def test_output_file_inside_a_git_directory_is_refused(tmp_path):
    """Review 8: output_dir refused paths inside .git but output_file (audit --out) did not; a
    file there (a hook, the config) is read or run by git."""
    (tmp_path / "repo" / ".git" / "hooks").mkdir(parents=True)
    for target in (tmp_path / "repo" / ".git" / "hooks" / "pre-commit", tmp_path / "repo" / ".git" / "x.md"):
        with pytest.raises(OutputDirError, match=r"inside a \.git directory"):
            output_file(target, signature="Generated by `phsym audit`")
        assert not target.exists()
    (tmp_path / "g").symlink_to(tmp_path / "repo" / ".git")
    with pytest.raises(OutputDirError, match=r"inside a \.git directory"):
        output_file(tmp_path / "g" / "audit.md")
