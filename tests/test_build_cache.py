"""The build cache (issue 17, "nothing lost"): an entry is used only when its manifest (size and
sha256 of the build, written last) agrees with the file; a damaged entry is rebuilt, never
loaded, and concurrent builders all get a verified build."""

from __future__ import annotations

import ctypes
import json
import shutil
import stat
from concurrent.futures import ProcessPoolExecutor

import pytest

import phsym as ph
from phsym.build import MANIFEST, is_verified
from phsym.models.components import mass_spring_damper

pytestmark = pytest.mark.skipif(
    shutil.which("gcc") is None and shutil.which("cc") is None, reason="no C compiler on this machine"
)


@pytest.fixture
def sources(tmp_path):
    return ph.generate_c(mass_spring_damper(), tmp_path / "src")


def _build(gen, cache):
    return ph.compile_c(gen.sources, gen.prefix, cache_dir=cache)


def _damage(lib, how: str) -> None:
    entry = lib.parents[1]
    if how == "truncated":
        data = lib.read_bytes()
        lib.write_bytes(data[: len(data) // 3])
    elif how == "garbage":
        lib.write_bytes(b"\x7fELF not really a library" * 100)
    elif how == "empty":
        lib.write_bytes(b"")
    elif how == "same size, other bytes":
        data = bytearray(lib.read_bytes())
        data[len(data) // 2] ^= 0xFF
        lib.write_bytes(bytes(data))
    elif how == "library deleted":
        lib.unlink()
    elif how == "build directory deleted":
        shutil.rmtree(lib.parent)
    elif how == "manifest deleted":
        (entry / MANIFEST).unlink()
    elif how == "manifest garbage":
        (entry / MANIFEST).write_text("{not json")
    elif how == "manifest points elsewhere":
        m = json.loads((entry / MANIFEST).read_text())
        (entry / MANIFEST).write_text(json.dumps({**m, "file": "../../../etc/passwd"}))
    else:  # pragma: no cover
        raise AssertionError(how)


DAMAGE = [
    "truncated",
    "garbage",
    "empty",
    "same size, other bytes",
    "library deleted",
    "build directory deleted",
    "manifest deleted",
    "manifest garbage",
    "manifest points elsewhere",
]


@pytest.mark.parametrize("how", DAMAGE)
def test_a_damaged_entry_is_rebuilt_and_works(how, sources, tmp_path):
    """The library is never loaded before it is damaged (a truncated mapped library would
    SIGBUS this process); after the damage, compile_c and load rebuild it and it works."""
    cache = tmp_path / "cache"
    lib = _build(sources, cache)
    assert is_verified(lib)
    good = lib.read_bytes()
    _damage(lib, how)
    assert not is_verified(lib)
    again = _build(sources, cache)
    assert is_verified(again) and again.read_bytes() == good
    c = ph.load(mass_spring_damper(), cache_dir=cache)  # the same key: the repaired build
    assert c.library == again
    assert list(c.rhs([1.0, 2.0], [0.0], [2.0, 3.0, 0.5])) == [1.0, -3.5]
    assert sorted(p.name for p in cache.iterdir()) == [again.parents[1].name]  # nothing left over
    assert sorted(p.name for p in again.parents[1].iterdir()) == sorted([MANIFEST, again.parent.name])


def test_an_intact_entry_is_reused_and_the_manifest_describes_it(sources, tmp_path):
    lib = _build(sources, tmp_path / "cache")
    m = json.loads((lib.parents[1] / MANIFEST).read_text())
    assert m["file"] == f"{lib.parent.name}/{lib.name}" and m["size"] == lib.stat().st_size
    mtime = lib.stat().st_mtime_ns
    assert _build(sources, tmp_path / "cache") == lib and lib.stat().st_mtime_ns == mtime
    ctypes.CDLL(str(lib))


def test_the_output_name_is_part_of_the_key(sources, tmp_path):
    gen_sources = sources.sources
    a = ph.compile_c(gen_sources, "one", cache_dir=tmp_path / "cache")
    b = ph.compile_c(gen_sources, "two", cache_dir=tmp_path / "cache")
    assert a.name == "libone.so" and b.name == "libtwo.so" and a.parents[1] != b.parents[1]
    assert is_verified(a) and is_verified(b)
    exe = ph.compile_c([sources.main, *gen_sources], "one", shared=False, cache_dir=tmp_path / "cache")
    assert exe.parents[1] not in (a.parents[1], b.parents[1]) and exe.stat().st_mode & stat.S_IXUSR


@pytest.mark.parametrize("name", ["../evil", "a/b", "", "-o", ".hidden"])
def test_output_names_must_be_plain_file_names(name, sources, tmp_path):
    with pytest.raises(ph.ExportError, match=r"output_name .* must be a file name"):
        ph.compile_c(sources.sources, name, cache_dir=tmp_path / "cache")


def _compile_in_child(args):
    sources, prefix, cache = args
    lib = ph.compile_c(sources, prefix, cache_dir=cache)
    return str(lib), is_verified(lib), lib.read_bytes()


@pytest.mark.parametrize("start", ["empty cache", "damaged entry"])
def test_concurrent_builders_all_get_a_verified_build(start, sources, tmp_path):
    cache = tmp_path / "cache"
    if start == "damaged entry":
        _damage(_build(sources, cache), "truncated")
    args = [(list(sources.sources), sources.prefix, cache)] * 6
    with ProcessPoolExecutor(6) as pool:
        results = list(pool.map(_compile_in_child, args))
    assert all(ok for _, ok, _ in results)
    assert len({data for _, _, data in results}) == 1
    lib = _build(sources, cache)
    assert is_verified(lib) and not list(cache.glob(".*"))


def test_compile_errors_carry_the_compilers_output(tmp_path):
    bad = tmp_path / "bad.c"
    bad.write_text("int f(void) { return undeclared_thing; }\n")
    with pytest.raises(ph.CompileError, match=r"(?s)exit 1.*bad\.c:1.*undeclared_thing"):
        ph.compile_c([bad], "bad", cache_dir=tmp_path / "cache")
    assert not list((tmp_path / "cache").rglob("*bad*"))
    # a compiler that reports on stdout (and fails): its words are in the message too
    fake = tmp_path / "fakecc"
    fake.write_text("#!/bin/sh\necho 'fakecc: diagnostics on stdout'\necho 'and on stderr' >&2\nexit 3\n")
    fake.chmod(0o755)
    with pytest.raises(ph.CompileError, match=r"(?s)exit 3.*diagnostics on stdout.*and on stderr"):
        ph.compile_c([bad], "bad", compiler=str(fake), cache_dir=tmp_path / "cache")
    quiet = tmp_path / "quietcc"  # "succeeds" but writes nothing: not a build
    quiet.write_text("#!/bin/sh\nexit 0\n")
    quiet.chmod(0o755)
    with pytest.raises(ph.CompileError, match=r"(?s)exit 0.*the compiler printed nothing"):
        ph.compile_c([bad], "bad", compiler=str(quiet), cache_dir=tmp_path / "cache")
    with pytest.raises(ph.CompileError, match=r"no C compiler found \(looked for no-such-cc on the PATH\)"):
        ph.compile_c([bad], "bad", compiler="no-such-cc", cache_dir=tmp_path / "cache")
