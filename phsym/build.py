"""Compiling generated C: a build cache keyed by a hash of the sources, flags and compiler,
so a stale build is never used, and compile failures raised with the compiler's message."""

from __future__ import annotations

import hashlib
import os
import shutil
import subprocess
import tempfile
from collections.abc import Sequence
from pathlib import Path

from .errors import PHSymError

__all__ = ["STRICT_FLAGS", "CompileError", "compile_c", "default_cache_dir", "find_compiler"]

STRICT_FLAGS: tuple[str, ...] = ("-std=c99", "-O2", "-Wall", "-Wextra", "-Werror", "-pedantic")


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

    The cache key hashes the compiler identity, the flags, and the name and content of every
    source and of every header beside them, so any change rebuilds. The build happens in a
    temporary directory that is renamed into place only when the compiler succeeds.

    Raises
    ------
    CompileError
        No compiler, or the compiler failed (its full output is in the message).
    """
    cc = find_compiler(compiler)
    sources = [Path(s).resolve() for s in sources]
    dirs = sorted({s.parent for s in sources})
    h = hashlib.sha256()
    h.update(_compiler_id(cc).encode())
    h.update("\0".join(flags).encode())
    h.update(b"shared" if shared else b"exe")
    files = sorted(set(sources) | {p for d in dirs for p in d.glob("*.h")})
    for f in files:
        h.update(f.name.encode() + b"\0" + f.read_bytes() + b"\0")
    key = h.hexdigest()[:24]
    root = Path(cache_dir) if cache_dir is not None else default_cache_dir()
    target_dir = root / key
    target = target_dir / (f"lib{output_name}.so" if shared else output_name)
    if target.exists():
        return target
    root.mkdir(parents=True, exist_ok=True)
    tmp = Path(tempfile.mkdtemp(prefix=f".{key}.", dir=root))
    try:
        out = tmp / target.name
        cmd = [
            cc,
            *flags,
            *(["-shared", "-fPIC"] if shared else []),
            *map(str, sources),
            "-o",
            str(out),
            "-lm",
        ]
        proc = subprocess.run(cmd, capture_output=True, text=True)
        if proc.returncode != 0:
            raise CompileError(
                f"C compilation failed (exit {proc.returncode}):\n$ {' '.join(cmd)}\n{proc.stderr.strip()}"
            )
        try:
            tmp.rename(target_dir)
        except OSError:
            if not target.exists():  # another process may have won the race
                raise
    finally:
        shutil.rmtree(tmp, ignore_errors=True)
    return target
