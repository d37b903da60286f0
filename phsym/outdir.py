"""Output directories and files of the ``phsym`` commands: nothing lost, nothing injected.

Every ``--out`` of the CLI goes through this module. The rules (compare ``git clone``,
``cargo new``, ``sphinx-build``):

- ``--out`` must name a directory of its own: ``""``, ``.``, ``..``, the filesystem root, the
  home directory, a repository root (a directory that contains ``.git``), anything inside a
  ``.git`` directory and a symbolic link are refused.
- phsym writes into a new directory, an empty one, or one it wrote before: such a directory
  holds the marker :data:`MARKER` (JSON: the command, the phsym version and the list of files
  phsym wrote). A rerun replaces only the files listed there; files added by someone else stay.
  A directory written by another phsym command is refused (a ``simulate`` must not replace a
  ``reproduce``).
- Anything else is refused. With ``force``, phsym writes its files into such a directory too:
  it overwrites files that have the same names as its outputs and deletes nothing (not even the
  files another phsym command listed).
- The outputs are built in a hidden temporary directory ``.<name>.phsym-tmp-<random>`` beside
  the target and moved in when complete, so a failed or interrupted run leaves the earlier
  result as it was. A temporary directory left by a killed run (it holds the marker
  :data:`TMP_MARKER` with the writer's process id) is removed on the next run once that process
  is gone.
- The checks, including a write probe, run when :func:`output_dir` or :func:`output_file` is
  called, i.e. before a long computation starts.

Examples
--------
>>> import shutil, tempfile
>>> from pathlib import Path
>>> base = Path(tempfile.mkdtemp())
>>> out = output_dir(base / "results", "simulate")
>>> out.write(lambda d: (d / "summary.json").write_text("{}"))
('summary.json',)
>>> sorted(p.name for p in (base / "results").iterdir())
['.phsym-output', 'summary.json']
>>> output_dir(base / "results", "reproduce")  # doctest: +ELLIPSIS
Traceback (most recent call last):
...
phsym.outdir.OutputDirError: --out '...results': written by `phsym simulate`, not `phsym reproduce`; ...
>>> shutil.rmtree(base)
"""

from __future__ import annotations

import json
import os
import shutil
import socket
import stat
import tempfile
from collections.abc import Callable, Iterable
from dataclasses import dataclass
from pathlib import Path, PurePosixPath
from typing import Literal

from .errors import PHSymError

__all__ = ["MARKER", "TMP_MARKER", "OutputDir", "OutputDirError", "OutputFile", "output_dir", "output_file"]

MARKER = ".phsym-output"
"""Name of the marker file in every directory phsym writes."""

TMP_MARKER = ".phsym-tmp"
"""Name of the marker file in phsym's temporary build directories."""

_TMP_TAG = ".phsym-tmp-"


class OutputDirError(PHSymError, ValueError):
    """An ``--out`` that phsym refuses to write (the message says why and what to do)."""


def _version() -> str:
    from . import __version__

    return __version__


def _umask() -> int:
    mask = os.umask(0o022)
    os.umask(mask)
    return mask


def _absolute(out: str | os.PathLike[str], what: str) -> Path:
    """``out`` as an absolute, normalised path (symbolic links not followed); refuse the
    names that never denote an output of their own."""
    text = os.fspath(out)
    if not text.strip():
        raise OutputDirError(f"--out {text!r}: empty; give the name of a new {what}")
    if Path(text).name in ("", ".", "..") or text.rstrip("/").rsplit("/", 1)[-1] in (".", ".."):
        raise OutputDirError(
            f"--out {text!r}: names an existing directory of yours (., .. or /), not a {what} of its "
            f"own; give a new {what} such as results/"
        )
    return Path(os.path.abspath(text))


def _refuse_special(path: Path, text: str) -> None:
    """Refuse the root, the home directory, repositories, .git and symbolic links."""
    real = Path(os.path.realpath(path))
    home = Path.home()
    homes = {Path(os.path.abspath(home)), Path(os.path.realpath(home))}
    if path.parent == path or real.parent == real:
        raise OutputDirError(f"--out {text!r}: the filesystem root; give a new directory such as results/")
    if path in homes or real in homes:
        raise OutputDirError(f"--out {text!r}: your home directory; give a new directory such as ~/results")
    if ".git" in path.parts or ".git" in real.parts:
        raise OutputDirError(f"--out {text!r}: inside a .git directory")
    if os.path.islink(path):
        raise OutputDirError(
            f"--out {text!r}: a symbolic link (to {os.readlink(path)}); give the real path, phsym does "
            "not write through links"
        )
    if os.path.lexists(path / ".git"):
        raise OutputDirError(
            f"--out {text!r}: a repository root (it contains .git); give a new subdirectory such as "
            f"{text.rstrip('/')}/results"
        )


def _probe(directory: Path, text: str) -> None:
    """Create and remove a temporary entry in ``directory``: it is writable now."""
    try:
        fd, name = tempfile.mkstemp(prefix=".phsym-probe-", dir=directory)
        os.close(fd)
        os.unlink(name)
    except OSError as exc:
        raise OutputDirError(f"--out {text!r}: cannot write in {directory}: {exc.strerror}") from None


def _existing_ancestor(path: Path, text: str) -> Path:
    """The nearest existing ancestor of ``path``; it must be a directory."""
    parent = path.parent
    while not os.path.lexists(parent):
        parent = parent.parent
    if not parent.is_dir():
        raise OutputDirError(f"--out {text!r}: {parent} is not a directory")
    return parent


def _pid_alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:
        return True
    return True


def _clean_stale(path: Path) -> list[Path]:
    """Remove temporary build directories of ``path`` left by a killed run: only entries named
    ``.<name>.phsym-tmp-*`` that are real directories holding :data:`TMP_MARKER` whose writer
    (a process on this host) is gone."""
    parent = path.parent
    prefix = f".{path.name}{_TMP_TAG}"
    removed: list[Path] = []
    try:
        names = os.listdir(parent)
    except OSError:
        return removed
    for name in names:
        cand = parent / name
        if not name.startswith(prefix) or os.path.islink(cand) or not cand.is_dir():
            continue
        marker = cand / TMP_MARKER
        if os.path.islink(marker) or not marker.is_file():
            continue
        try:
            info = json.loads(marker.read_text())
            pid, host = int(info["pid"]), str(info["host"])
        except (OSError, ValueError, KeyError, TypeError):
            continue
        if host != socket.gethostname() or _pid_alive(pid):
            continue
        shutil.rmtree(cand, ignore_errors=True)
        removed.append(cand)
    return removed


def _relative(entry: object) -> str | None:
    """A marker entry as a safe relative POSIX path, or None."""
    if not isinstance(entry, str) or not entry:
        return None
    p = PurePosixPath(entry)
    if p.is_absolute() or any(part in ("", ".", "..") for part in entry.split("/")):
        return None
    if p.parts[0] in (MARKER, ".git"):
        return None
    return str(p)


@dataclass(frozen=True)
class _Marker:
    command: str
    files: tuple[str, ...]
    stores: tuple[str, ...]


def _read_marker(path: Path, text: str) -> _Marker:
    marker = path / MARKER
    if os.path.islink(marker) or not marker.is_file():
        raise OutputDirError(f"--out {text!r}: {MARKER} is not a regular file")
    try:
        data = json.loads(marker.read_text(encoding="utf-8"))
        command = data["command"]
        files, stores = data["files"], data.get("stores", [])
        if not isinstance(command, str) or not isinstance(files, list) or not isinstance(stores, list):
            raise TypeError("wrong types")
    except (OSError, ValueError, KeyError, TypeError) as exc:
        raise OutputDirError(f"--out {text!r}: its {MARKER} cannot be read ({exc})") from None
    good = [f for f in map(_relative, files) if f is not None]
    good_stores = [s for s in map(_relative, stores) if s is not None and "/" not in s]
    return _Marker(command, tuple(sorted(set(good))), tuple(sorted(set(good_stores))))


def _write_marker(
    path: Path, command: str, files: Iterable[str], stores: Iterable[str], complete: bool
) -> None:
    doc = {
        "command": command,
        "phsym_version": _version(),
        "complete": complete,
        "files": sorted(set(files)),
        "stores": sorted(set(stores)),
    }
    tmp = path / f".{MARKER}.tmp-{os.getpid()}"
    tmp.write_text(json.dumps(doc, indent=1) + "\n", encoding="utf-8")
    os.replace(tmp, path / MARKER)


def _real_dir_or_absent(root: Path, rel: str) -> bool:
    """Every directory on the way from ``root`` to ``root/rel`` (exclusive) is a real directory
    or does not exist yet (and then neither do the ones below it)."""
    cur = root
    for part in PurePosixPath(rel).parts[:-1]:
        cur = cur / part
        if not os.path.lexists(cur):
            return True
        if os.path.islink(cur) or not cur.is_dir():
            return False
    return True


def _remove_owned(root: Path, rel: str) -> None:
    """Delete ``root/rel`` if it is a file (or link) reached through real directories only,
    then the directories above it that became empty."""
    target = root / rel
    if not _real_dir_or_absent(root, rel) or not os.path.lexists(target):
        return
    mode = os.lstat(target).st_mode
    if stat.S_ISDIR(mode):
        return
    os.unlink(target)
    parent = target.parent
    while parent != root:
        try:
            parent.rmdir()
        except OSError:
            break
        parent = parent.parent


def _walk(tmp: Path) -> tuple[list[str], list[str]]:
    """Files (and links) and directories below ``tmp``, relative, without :data:`TMP_MARKER`."""
    files, dirs = [], []
    for here, dirnames, filenames in os.walk(tmp):
        rel = Path(here).relative_to(tmp)
        for d in list(dirnames):
            if os.path.islink(Path(here) / d):
                dirnames.remove(d)
                files.append((rel / d).as_posix())
            else:
                dirs.append((rel / d).as_posix())
        files += [(rel / f).as_posix() for f in filenames]
    files = [f for f in files if f not in (TMP_MARKER, MARKER)]
    return sorted(files), sorted(dirs)


def _inspect(path: Path, text: str, command: str, force: bool) -> _Marker:
    """What is at ``path`` now: nothing, an empty directory, phsym's output, or (with ``force``)
    a directory of someone else's; anything else is refused."""
    none = _Marker(command, (), ())
    if not os.path.lexists(path):
        return none
    if os.path.islink(path):
        _refuse_special(path, text)
    if not path.is_dir():
        raise OutputDirError(f"--out {text!r}: exists and is not a directory")
    if os.path.lexists(path / MARKER):
        try:
            marker = _read_marker(path, text)
        except OutputDirError:
            if force:
                return none
            raise
        if marker.command != command and not force:
            raise OutputDirError(
                f"--out {text!r}: written by `phsym {marker.command}`, not `phsym {command}`; give "
                "another directory, or --force to add this command's files (nothing is deleted)"
            )
        return marker
    others = os.listdir(path)
    if others and not force:
        shown = ", ".join(sorted(others)[:5]) + (", ..." if len(others) > 5 else "")
        raise OutputDirError(
            f"--out {text!r}: not empty ({shown}) and not written by phsym (no {MARKER}); phsym "
            f"deletes nothing it did not write. Give a new or empty directory, or --force to write "
            f"phsym's files into it (same-named files are overwritten, nothing is deleted)"
        )
    return none


@dataclass(frozen=True)
class OutputDir:
    """A checked output directory of one command; see the module docstring for the rules.

    Create it with :func:`output_dir` (which runs the checks) before the long computation,
    then fill it with :meth:`write` (and :meth:`store` for resumable stores).

    Attributes
    ----------
    path : Path
        The absolute target (symbolic links in the parents kept as given).
    text : str
        The ``--out`` as given, for messages.
    command : str
        The command that writes, e.g. ``"simulate"``; recorded in :data:`MARKER`.
    force : bool
        Write into a non-empty directory that phsym did not write (deleting nothing).
    """

    path: Path
    text: str
    command: str
    force: bool = False

    def _check(self) -> _Marker:
        _refuse_special(self.path, self.text)
        return _inspect(self.path, self.text, self.command, self.force)

    def write(
        self, build: Callable[[Path], object], prune: Literal["all", "touched"] = "all"
    ) -> tuple[str, ...]:
        """Run ``build(tmp)`` on a fresh hidden directory beside the target, then move its files in.

        Parameters
        ----------
        build : callable
            Writes the outputs into the directory it is given (it must not write :data:`MARKER`).
        prune : {"all", "touched"}
            Which files of an earlier run of this command that ``build`` did not write again are
            deleted: all of them, or only those in the top-level entries ``build`` wrote (for
            ``generate``, which writes one subdirectory per scenario). Files phsym did not write
            are never deleted; stores (:meth:`store`) are kept.

        Returns
        -------
        tuple of str
            The files written, relative to the target.

        Raises
        ------
        OutputDirError
            The target changed since :func:`output_dir` and is no longer acceptable, or a new
            output would replace a file or directory that is not phsym's (without ``force``) or
            a directory (even with ``force``). The target is then left as it was.
        """
        before = self._check()
        parent = self.path.parent
        parent.mkdir(parents=True, exist_ok=True)
        _clean_stale(self.path)
        tmp = Path(tempfile.mkdtemp(prefix=f".{self.path.name}{_TMP_TAG}", dir=parent))
        try:
            os.chmod(tmp, 0o777 & ~_umask())
            info = {"pid": os.getpid(), "host": socket.gethostname(), "command": self.command}
            (tmp / TMP_MARKER).write_text(json.dumps(info) + "\n")
            build(tmp)
            files, dirs = _walk(tmp)
            if not os.path.lexists(self.path):
                (tmp / TMP_MARKER).unlink()
                _write_marker(tmp, self.command, files, before.stores, complete=True)
                try:
                    os.rename(tmp, self.path)  # atomic: complete or absent
                    return tuple(files)
                except OSError:
                    if not os.path.lexists(self.path):
                        raise
                before = self._check()  # created meanwhile: merge as below
            self._merge(tmp, files, dirs, before, prune)
            return tuple(files)
        finally:
            if tmp.exists():
                shutil.rmtree(tmp, ignore_errors=True)

    def _merge(self, tmp: Path, files: list[str], dirs: list[str], before: _Marker, prune: str) -> None:
        root = self.path
        ours = set(before.files)
        problems = []
        for rel in files:
            dest = root / rel
            if not _real_dir_or_absent(root, rel):
                problems.append(f"{rel} (a directory on its way is a file or a link)")
            elif os.path.lexists(dest) and (os.path.isdir(dest) and not os.path.islink(dest)):
                problems.append(f"{rel} (a directory)")
            elif os.path.lexists(dest) and rel not in ours and not self.force:
                problems.append(rel)
        for rel in dirs:
            dest = root / rel
            if os.path.lexists(dest) and (os.path.islink(dest) or not dest.is_dir()):
                problems.append(f"{rel}/ (exists and is not a directory)")
        if problems:
            shown = ", ".join(problems[:5]) + (f", ... ({len(problems)} in all)" if len(problems) > 5 else "")
            raise OutputDirError(
                f"--out {self.text!r}: would replace what phsym did not write: {shown}; move them away"
                + ("" if self.force else ", or give --force to overwrite same-named files")
            )
        new = set(files)
        if before.command != self.command:  # --force into another command's output: its files
            ours, stale = set(), set()  # are left alone and no longer listed (like a user's)
        elif prune == "all":
            stale = ours - new
        else:
            tops = {PurePosixPath(f).parts[0] for f in files}
            stale = {f for f in ours - new if PurePosixPath(f).parts[0] in tops}
        kept = ours - stale
        stores = before.stores
        _write_marker(root, self.command, ours | new, stores, complete=False)  # a kill from here on
        for rel in dirs:
            (root / rel).mkdir(exist_ok=True)
        for rel in files:
            os.replace(tmp / rel, root / rel)
        for rel in sorted(stale):
            _remove_owned(root, rel)
        _write_marker(root, self.command, kept | new, stores, complete=True)

    def store(self, name: str) -> Path:
        """A subdirectory that the command fills in place as it goes (a resumable store).

        The target is created if needed and marked as phsym's, so an interrupted run can be
        resumed; files in a store are never deleted by phsym.

        Parameters
        ----------
        name : str
            A plain directory name, e.g. ``"cases"``.

        Returns
        -------
        Path
            ``path / name``, created.
        """
        if _relative(name) is None or "/" in name:
            raise OutputDirError(f"store {name!r}: expected a plain directory name")
        before = self._check()
        self.path.mkdir(parents=True, exist_ok=True)
        sub = self.path / name
        if os.path.lexists(sub) and (os.path.islink(sub) or not sub.is_dir()):
            raise OutputDirError(f"--out {self.text!r}: {name} exists and is not a directory")
        _write_marker(self.path, self.command, before.files, {*before.stores, name}, complete=False)
        sub.mkdir(exist_ok=True)
        return sub


def output_dir(out: str | os.PathLike[str], command: str, *, force: bool = False) -> OutputDir:
    """Check ``--out`` for ``command`` now, before any long computation.

    Parameters
    ----------
    out : str or path
        The ``--out`` as given on the command line.
    command : str
        The writing command (``"simulate"``, ``"reproduce"``, ...), recorded in :data:`MARKER`.
    force : bool
        Also accept a non-empty directory that phsym did not write, or one written by another
        phsym command; phsym then overwrites same-named files and deletes nothing it did not write.

    Returns
    -------
    OutputDir
        Fill it with :meth:`OutputDir.write`.

    Raises
    ------
    OutputDirError
        ``out`` is empty, ``.``, ``..``, the root, the home directory, a repository root, a
        symbolic link, a file, a non-empty directory not written by phsym (without ``force``),
        or not writable. Temporary directories of killed runs are removed first.

    Examples
    --------
    >>> output_dir(".", "simulate")  # doctest: +ELLIPSIS
    Traceback (most recent call last):
    ...
    phsym.outdir.OutputDirError: --out '.': names an existing directory of yours (., .. or /), ...
    """
    text = os.fspath(out)
    path = _absolute(text, "directory")
    target = OutputDir(path, text, command, force)
    target._check()
    if os.path.lexists(path):
        _probe(path, text)
    _probe(_existing_ancestor(path, text), text)
    _clean_stale(path)
    return target


@dataclass(frozen=True)
class OutputFile:
    """A checked single-file output (``phsym audit --out FILE``).

    Attributes
    ----------
    path : Path
        The absolute target.
    text : str
        The ``--out`` as given, for messages.
    force : bool
        Overwrite an existing file that does not carry ``signature``.
    signature : str or None
        Text near the start of the files this command writes; an existing file without it is
        not replaced (without ``force``).
    """

    path: Path
    text: str
    force: bool = False
    signature: str | None = None

    def _check(self) -> None:
        path, text = self.path, self.text
        if ".git" in path.parts or ".git" in Path(os.path.realpath(path)).parts:
            # a file there (.git/hooks/pre-commit, .git/config) is read or run by git
            raise OutputDirError(f"--out {text!r}: inside a .git directory")
        if os.path.islink(path):
            raise OutputDirError(f"--out {text!r}: a symbolic link; give the real path")
        if path.is_dir():
            raise OutputDirError(
                f"--out {text!r}: a directory; give a file path such as {text.rstrip('/')}/audit.md"
            )
        if os.path.lexists(path):
            if not path.is_file():
                raise OutputDirError(f"--out {text!r}: exists and is not a regular file")
            if self.signature is not None and not self.force:
                with open(path, "rb") as fh:
                    head = fh.read(4096)
                if self.signature.encode() not in head:
                    raise OutputDirError(
                        f"--out {text!r}: exists and was not written by phsym (no {self.signature!r} "
                        "at its start); give another path, or --force to overwrite it"
                    )

    def write_text(self, content: str) -> None:
        """Write ``content`` to a hidden temporary file beside the target, then rename it over
        the target: the file is complete or as it was, and no temporary file is left."""
        self._check()
        self.path.parent.mkdir(parents=True, exist_ok=True)
        fd, name = tempfile.mkstemp(prefix=f".{self.path.name}{_TMP_TAG}", dir=self.path.parent)
        try:
            with os.fdopen(fd, "w", encoding="utf-8") as fh:
                fh.write(content)
            os.chmod(name, 0o666 & ~_umask())
            os.replace(name, self.path)
        except BaseException:
            if os.path.lexists(name):
                os.unlink(name)
            raise


def output_file(
    out: str | os.PathLike[str], *, signature: str | None = None, force: bool = False
) -> OutputFile:
    """Check a single-file ``--out`` now: not empty, ``.``, ``..``, a directory or a link, its
    parent writable, and an existing file replaced only if it carries ``signature`` (or ``force``).

    Raises
    ------
    OutputDirError
        With the reason, naming ``out``.
    """
    text = os.fspath(out)
    path = _absolute(text, "file")
    target = OutputFile(path, text, force, signature)
    target._check()
    _probe(_existing_ancestor(path, text), text)
    return target
