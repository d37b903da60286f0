"""Compiling generated C: a build cache keyed by a hash of the sources, flags, compiler and
output name, so a stale build is never used, and compile failures raised with the compiler's
message.

A cache entry ``<cache>/<key>/`` holds builds named by their content, ``<sha256[:16]>/<file>``,
and ``manifest.json``, written last and atomically, with the file, its size and its sha256.
An entry is used only if the manifest and the file agree; a truncated, overwritten or missing
library or manifest is rebuilt. A build is made in a temporary directory and renamed into
place, and a published build is never changed, so concurrent builders are safe.
"""

from __future__ import annotations

import hashlib
import json
import os
import re
import shutil
import subprocess
import tempfile
from collections.abc import Sequence
from pathlib import Path

from .errors import PHSymError

__all__ = [
    "SIMULATION_FLAGS",
    "STRICT_FLAGS",
    "CompileError",
    "compile_c",
    "default_cache_dir",
    "find_compiler",
    "is_verified",
]

#: The default flags of :func:`compile_c`: C99, optimised, every warning an error, pedantic.
STRICT_FLAGS: tuple[str, ...] = ("-std=c99", "-O2", "-Wall", "-Wextra", "-Werror", "-pedantic")
#: The flags of the network simulation libraries that Python loads (:func:`phsym.load_network`, and
#: through it ``ph.simulate`` of a network with a C integrator): :data:`STRICT_FLAGS` at ``-O3``.
#: C99 without fast-math keeps IEEE semantics, so the results are those of ``-O2`` (on x86-64 the
#: same bits, tested); the loops over states and blocks vectorise and unroll (14 % faster on the
#: paper's ring). Code for embedded targets keeps ``-O2``.
SIMULATION_FLAGS: tuple[str, ...] = ("-std=c99", "-O3", "-Wall", "-Wextra", "-Werror", "-pedantic")
MANIFEST = "manifest.json"
_OUTPUT_NAME = re.compile(r"[A-Za-z0-9_][A-Za-z0-9_.+-]*")


class CompileError(PHSymError, RuntimeError):
    """The C compiler is missing or failed; the message holds its output."""


def find_compiler(compiler: str | None = None) -> str:
    """The compiler to use: ``compiler`` if given, else ``gcc``, else ``cc`` on the PATH."""
    candidates = [compiler] if compiler else ["gcc", "cc"]
    for c in candidates:
        path = shutil.which(c)
        if path:
            return path
    raise CompileError(f"no C compiler found (looked for {', '.join(candidates)} on the PATH)")


def default_cache_dir() -> Path:
    """``$XDG_CACHE_HOME/phsym`` or ``~/.cache/phsym``."""
    base = os.environ.get("XDG_CACHE_HOME") or str(Path.home() / ".cache")
    return Path(base) / "phsym"


def _compiler_id(cc: str) -> str:
    try:
        out = subprocess.run([cc, "--version"], capture_output=True, text=True, timeout=60)
    except (OSError, subprocess.TimeoutExpired) as exc:
        raise CompileError(f"cannot run the C compiler {cc}: {exc}") from None
    return out.stdout.strip() or out.stderr.strip()


def _sha256(path: Path) -> str:
    h = hashlib.sha256()
    with path.open("rb") as fh:
        for block in iter(lambda: fh.read(1 << 20), b""):
            h.update(block)
    return h.hexdigest()


def _file_ok(path: Path, size: int, sha256: str) -> bool:
    # hashed at every call: a remembered hash, keyed on the file's inode and times, was tried
    # and dropped (review 6: a write through a shared writable mapping to an already dirty page
    # sets no file time, so a changed library kept the times that were remembered)
    try:
        return path.is_file() and path.stat().st_size == size and _sha256(path) == sha256
    except OSError:
        return False


def _verified_build(entry: Path) -> Path | None:
    """The build that the manifest of the cache entry ``entry`` names, if the manifest is intact
    and the file has the size and sha256 it records; else None (the entry must be rebuilt)."""
    try:
        m = json.loads((entry / MANIFEST).read_text())
        rel, size, sha = m["file"], int(m["size"]), str(m["sha256"])
    except (OSError, ValueError, KeyError, TypeError):
        return None
    if not isinstance(rel, str) or Path(rel).is_absolute() or ".." in Path(rel).parts:
        return None
    path = entry / rel
    return path if _file_ok(path, size, sha) else None


def is_verified(library: Path) -> bool:
    """Whether ``library`` (a path returned by :func:`compile_c`) is still the intact file that
    its cache entry's manifest records (not truncated, overwritten or removed since)."""
    library = Path(library)
    return len(library.parents) > 1 and _verified_build(library.parents[1]) == library


def _intact(build: Path) -> bool:
    """A published build directory holds one file whose sha256 starts with the directory name."""
    try:
        files = list(build.iterdir())
        return len(files) == 1 and files[0].is_file() and _sha256(files[0]).startswith(build.name)
    except OSError:
        return False


def _discard(build: Path, root: Path) -> None:
    """Set a damaged build directory aside with one atomic rename (it is removed later)."""
    try:
        build.rename(Path(tempfile.mkdtemp(prefix=".stale.", dir=root)) / "build")
    except OSError:
        pass  # already set aside or replaced by another process


def _publish(entry: Path, built: Path, root: Path) -> Path:
    """Move the finished build directory ``built`` into ``entry`` under its content hash and
    write the manifest (last, by an atomic rename). Returns the published file."""
    (name,) = [p.name for p in built.iterdir()]
    sha = _sha256(built / name)
    size = (built / name).stat().st_size
    entry.mkdir(parents=True, exist_ok=True)
    dest = entry / sha[:16]
    for _ in range(3):
        try:
            built.rename(dest)
            break
        except OSError:
            if _file_ok(dest / name, size, sha):  # the same build by another process
                break
            _discard(dest, root)  # a damaged build of the same content: set it aside, then retry
    else:
        raise CompileError(f"cannot place the build in the cache directory {dest}")
    fd, tmpname = tempfile.mkstemp(prefix=".manifest.", dir=entry)
    with os.fdopen(fd, "w") as fh:
        json.dump({"file": f"{dest.name}/{name}", "size": size, "sha256": sha}, fh)
        fh.flush()
        os.fsync(fh.fileno())
    os.replace(tmpname, entry / MANIFEST)
    for other in entry.iterdir():  # damaged builds are of no use to anyone: remove them
        if other.is_dir() and other != dest and not _intact(other):
            _discard(other, root)
    for stale in root.glob(".stale.*"):
        shutil.rmtree(stale, ignore_errors=True)
    return dest / name


def compile_c(
    sources: Sequence[Path],
    output_name: str,
    *,
    shared: bool = True,
    flags: Sequence[str] = STRICT_FLAGS,
    compiler: str | None = None,
    cache_dir: Path | None = None,
) -> Path:
    """Compile C sources to a shared library (or an executable) in a content-addressed cache.

    The cache key hashes the compiler identity, the flags, the output name, and the name and
    content of every source and of every header beside them, so any change rebuilds. The build
    happens in a temporary directory that is renamed into place only when the compiler
    succeeds; a cache entry whose manifest does not match its file (truncated, overwritten or
    deleted) is rebuilt.

    Raises
    ------
    CompileError
        No compiler, or the compiler failed (its full output is in the message).
    ExportError
        ``output_name`` is not a plain file name.
    """
    if not isinstance(output_name, str) or not _OUTPUT_NAME.fullmatch(output_name):
        from .casadi_export import ExportError

        raise ExportError(f"output_name {output_name!r} must be a file name ([A-Za-z0-9_.+-], no path)")
    cc = find_compiler(compiler)
    sources = [Path(s).resolve() for s in sources]
    dirs = sorted({s.parent for s in sources})
    h = hashlib.sha256()
    h.update(_compiler_id(cc).encode())
    h.update(b"\0" + "\0".join(flags).encode())
    h.update(b"\0shared\0" if shared else b"\0exe\0")
    h.update(output_name.encode() + b"\0")
    files = sorted(set(sources) | {p for d in dirs for p in d.glob("*.h")})
    for f in files:
        h.update(f.name.encode() + b"\0" + f.read_bytes() + b"\0")
    key = h.hexdigest()[:24]
    root = Path(cache_dir) if cache_dir is not None else default_cache_dir()
    entry = root / key
    found = _verified_build(entry)
    if found is not None:
        return found
    root.mkdir(parents=True, exist_ok=True)
    tmp = Path(tempfile.mkdtemp(prefix=f".{key}.", dir=root))
    try:
        built = tmp / "build"
        built.mkdir()
        out = built / (f"lib{output_name}.so" if shared else output_name)
        cmd = [
            cc,
            *flags,
            *(["-shared", "-fPIC"] if shared else []),
            *map(str, sources),
            "-o",
            str(out),
            "-lm",
        ]
        try:
            proc = subprocess.run(cmd, capture_output=True, text=True, errors="replace")
        except OSError as exc:
            raise CompileError(f"cannot run the C compiler {cc}: {exc}\n$ {' '.join(cmd)}") from None
        if proc.returncode != 0 or not out.is_file():
            output = "\n".join(t.strip() for t in (proc.stdout, proc.stderr) if t.strip())
            raise CompileError(
                f"C compilation failed (exit {proc.returncode}):\n$ {' '.join(cmd)}\n"
                + (output or "(the compiler printed nothing)")
            )
        return _publish(entry, built, root)
    finally:
        shutil.rmtree(tmp, ignore_errors=True)
