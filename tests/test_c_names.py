"""Names and text in generated C (issue 17, "nothing injected"): string literals denote exactly
their text, comments cannot be closed early, prefixes are C identifiers, and two names that
become the same identifier are refused instead of overwriting each other's files."""

from __future__ import annotations

import csv
import io
import shutil
import subprocess

import pytest
import sympy as sp
from hypothesis import given
from hypothesis import strategies as st

import phsym as ph
from phsym.cnames import c_comment, c_identifier, c_string, check_c_identifier, unique_identifiers
from phsym.models.components import mass_spring_damper

needs_cc = pytest.mark.skipif(
    shutil.which("gcc") is None and shutil.which("cc") is None, reason="no C compiler on this machine"
)
STRICT = (*ph.STRICT_FLAGS, "-Wcomment", "-Wtrigraphs")

TRICKY = [
    'q", "p"};',
    "back\\slash",
    "new\nline\r\ttab\x00nul\x07bel",
    "??/ ??= ??' trigraphs ???",
    "é ü 😀 \u2028",
    "*/ /* // comment */",
    "\\",
    "",
    "%s %n",
    "\ud800",  # a lone surrogate: no UTF-8, but still written down without loss
]


def _constructor_payload(marker) -> str:
    """C that creates ``marker`` when the program or library is loaded, if it gets compiled."""
    return (
        "__attribute__((constructor)) static void pwn(void) "
        f'{{ FILE *f = fopen("{marker}", "w"); if (f) fclose(f); }}'
    )


def oscillator(name: str = "osc", q_name: str = "q", p_name: str = "p") -> ph.PHSystem:
    q, p = sp.Symbol(q_name, real=True), sp.Symbol(p_name, real=True)
    return ph.PHSystem(name, (q, p), (q**2 + p**2) / 2, [[0, 1], [-1, 0]])


def chain_template(name: str = "chain") -> ph.NetworkTemplate:
    q, p, a, yh, yt, z = sp.symbols("q p a yh yt z", real=True)
    m, k = sp.symbols("m k", positive=True)
    node = ph.NodeKernel((q, p), (a,), [p / m, a], [p / m], hamiltonian=p**2 / (2 * m))
    edge = ph.EdgeKernel((z,), (yh,), (yt,), [yh - yt], [-k * z], [k * z], hamiltonian=k * z**2 / 2)
    return ph.NetworkTemplate(name, node, edge, (m, k))


# ------------------------------------------------------------------------------ the helpers


@needs_cc
def test_string_literals_denote_exactly_the_utf8_bytes(tmp_path):
    """Compiled under strict flags, each literal holds the bytes of its text, nothing more."""
    texts = [t for t in TRICKY if "\ud800" not in t]
    rows = "\n".join(f"    {{{c_string(t)}, {len(t.encode())}}}," for t in texts)
    src = tmp_path / "lit.c"
    src.write_text(
        "#include <stdio.h>\n"
        "static const struct { const char *s; unsigned long n; } T[] = {\n" + rows + "\n};\n"
        "int main(void) {\n    unsigned long i, j;\n"
        "    for (i = 0; i < sizeof T / sizeof T[0]; ++i) {\n"
        '        for (j = 0; j < T[i].n; ++j) printf("%02x", (unsigned char)T[i].s[j]);\n'
        '        printf(" %d\\n", T[i].s[T[i].n] == 0);\n    }\n    return 0;\n}\n'
    )
    exe = ph.compile_c([src], "lit", shared=False, flags=STRICT, cache_dir=tmp_path / "cache")
    out = subprocess.run([str(exe)], capture_output=True, text=True, check=True).stdout.splitlines()
    assert out == [f"{t.encode().hex()} 1" for t in texts]


@needs_cc
def test_comments_cannot_be_closed_or_continued(tmp_path):
    """Every tricky text inside /* */ and a trailing // comment: still one comment each (the
    program compiles under -Wcomment -Wtrigraphs -Werror and prints what follows them)."""
    lines = [f"/* {c_comment(t)} */ int v{i} = {i}; /* {c_comment(t)} */" for i, t in enumerate(TRICKY)]
    src = tmp_path / "com.c"
    src.write_text(
        "#include <stdio.h>\n" + "\n".join(lines) + "\n"
        'int main(void) { printf("%d\\n", ' + " + ".join(f"v{i}" for i in range(len(TRICKY))) + "); "
        "return 0; }\n"
    )
    exe = ph.compile_c([src], "com", shared=False, flags=STRICT, cache_dir=tmp_path / "cache")
    out = subprocess.run([str(exe)], capture_output=True, text=True, check=True).stdout
    assert int(out) == sum(range(len(TRICKY)))


@given(st.text())
def test_escapes_are_printable_ascii_and_safe(text):
    lit, com = c_string(text), c_comment(text)
    for s in (lit, com):
        assert all(" " <= ch <= "~" for ch in s)
    assert "??" not in lit and "??" not in com
    assert "*/" not in com and "/*" not in com and not com.endswith("\\")
    inner = lit[1:-1].replace("\\\\", "")
    assert '"' not in inner.replace('\\"', "")  # no unescaped quote ends the literal early


@pytest.mark.parametrize(
    ("prefix", "why"),
    [
        ("a;b", "is not a C identifier"),
        ("a b", "is not a C identifier"),
        ("", "is not a C identifier"),
        ("9lives", "is not a C identifier"),
        ("café", "is not a C identifier"),
        ("int", "is a C keyword"),
        ("_Bool", "is a C keyword"),
        ("_X", "is reserved in C"),
        ("__x", "is reserved in C"),
        ("_x", "is reserved in C"),
        ("a__b", "cannot prefix CasADi function names"),
        ("ab_", "cannot prefix CasADi function names"),
    ],
)
def test_bad_prefixes_are_refused_by_name(prefix, why, tmp_path):
    with pytest.raises(ph.ExportError, match=rf"prefix {prefix!r} {why}"):
        check_c_identifier(prefix)
    with pytest.raises(ph.ExportError, match=rf"prefix {prefix!r} {why}"):
        ph.generate_c(mass_spring_damper(), tmp_path / "c", prefix=prefix)
    with pytest.raises(ph.ExportError, match=rf"prefix {prefix!r} {why}"):
        ph.to_casadi(mass_spring_damper(), prefix=prefix)
    with pytest.raises(ph.ExportError, match=rf"prefix {prefix!r} {why}"):
        ph.generate_network_c(chain_template(), tmp_path / "n", prefix=prefix)
    assert not (tmp_path / "c").exists() and not (tmp_path / "n").exists()


def test_derived_identifiers_are_plain_ascii_and_not_reserved():
    for name, ident in [
        ("a.b", "a_b"),
        ("a__b_", "a_b"),
        ("2dof", "m_2dof"),
        ("int", "m_int"),
        ("_X", "m_X"),
        ("__y", "m_y"),
        ("café", "caf"),
        ("x */ y", "x_y"),
        ("", "m"),
        ("*", "m"),
    ]:
        assert c_identifier(name) == ident
        assert check_c_identifier(ident) == ident


@given(st.text())
def test_every_derived_identifier_is_accepted(name):
    assert check_c_identifier(c_identifier(name)) == c_identifier(name)


def test_names_that_collide_after_sanitising_are_named():
    with pytest.raises(
        ph.ExportError, match=r"port 'a\.b' and port 'a_b' both become the C identifier 'a_b'"
    ):
        unique_identifiers(["a.b", "x", "a_b"], "port")
    q, p = sp.symbols("q p", real=True)
    sys = ph.PHSystem(
        "s", (q, p), (q**2 + p**2) / 2, [[0, 1], [-1, 0]], ports={"a.b": [[1], [0]], "a_b": [[0], [1]]}
    )
    with pytest.raises(
        ph.ExportError, match=r"port 'a\.b' and port 'a_b' both become the C identifier 'a_b'"
    ):
        ph.to_casadi(sys)


def test_systems_whose_prefixes_collide_do_not_overwrite_each_other(tmp_path):
    first = ph.generate_c(oscillator("a.b"), tmp_path)
    before = {f.name: f.read_bytes() for f in first.files}
    with pytest.raises(ph.ExportError, match=r"system 'a_b' and the pH system 'a\.b' .*C prefix 'a_b'"):
        ph.generate_c(oscillator("a_b"), tmp_path)
    assert {f.name: f.read_bytes() for f in first.files} == before
    assert not list(tmp_path.glob(".phsym-gen.*"))
    ph.generate_c(oscillator("a.b"), tmp_path)  # the same system again: replaced, fine
    ph.generate_c(oscillator("a_b"), tmp_path, prefix="a_b2")  # a distinct prefix: fine
    ph.generate_network_c(chain_template("n.1"), tmp_path / "net")
    with pytest.raises(ph.ExportError, match=r"network template 'n_1' and the network 'n\.1'"):
        ph.generate_network_c(chain_template("n_1"), tmp_path / "net")


def test_files_that_phsym_did_not_write_are_not_replaced(tmp_path):
    mine = tmp_path / "osc.h"
    mine.write_text("/* my own header */\n")
    with pytest.raises(ph.ExportError, match=r"osc\.h was not written by phsym: not replaced"):
        ph.generate_c(oscillator(), tmp_path)
    assert mine.read_text() == "/* my own header */\n"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["osc.h"]


# ------------------------------------------------------------------------ injection payloads


@needs_cc
def test_state_names_cannot_inject_code_into_the_example_main(tmp_path):
    marker = tmp_path / "pwned"
    tail = 'static const char *const zz[] __attribute__((unused)) = {"'
    evil = f'q", "p"}}; {_constructor_payload(marker)} {tail}'
    names = [evil, "p,with comma", 'quote"d', "new\nline"]
    q = [sp.Symbol(n, real=True) for n in names]
    sys = ph.PHSystem("evil", tuple(q), sum(s**2 for s in q) / 2, sp.zeros(4, 4))
    gen = ph.generate_c(sys, tmp_path / "src", x0=[1, 2, 3, 4])
    exe = ph.compile_c([gen.main, *gen.sources], "evil_main", shared=False, cache_dir=tmp_path / "cache")
    out = subprocess.run([str(exe), "rk4", "0.5", "1"], capture_output=True, text=True, check=True).stdout
    assert not marker.exists()
    rows = list(csv.reader(io.StringIO(out)))
    assert rows[0] == ["t", *names, "H"]  # the header holds each name, verbatim, as one CSV field
    assert [float(v) for v in rows[1]] == [0.0, 1.0, 2.0, 3.0, 4.0, 15.0]
    lib = ph.load(sys, cache_dir=tmp_path / "cache")  # the library, loaded into this process
    assert not marker.exists()
    assert list(lib.rhs([1, 2, 3, 4], [], [])) == [0.0] * 4


@needs_cc
def test_a_system_name_cannot_close_the_header_comment(tmp_path):
    marker = tmp_path / "pwned"
    name = f"x */ {_constructor_payload(marker)} /* \\\n ??/"
    sys = oscillator(name)
    gen = ph.generate_c(sys, tmp_path / "src", x0=[1, 0])
    assert f"the pH system '{c_comment(name)}'" in gen.header.read_text().splitlines()[0]
    exe = ph.compile_c([gen.main, *gen.sources], "x_main", shared=False, cache_dir=tmp_path / "cache")
    subprocess.run([str(exe), "rk4", "0.5", "1"], capture_output=True, check=True)
    lib = ph.load(sys, cache_dir=tmp_path / "cache")
    assert lib.hamiltonian([1.0, 0.0], []) == 0.5
    assert not marker.exists()
    with pytest.raises(ph.ExportError, match=r"prefix 'x \*/ __attribute__.* is not a C identifier"):
        ph.generate_c(sys, tmp_path / "src2", prefix=name)  # given as prefix: refused, not sanitised


@needs_cc
def test_a_template_name_cannot_close_the_network_comments(tmp_path):
    marker = tmp_path / "pwned"
    name = f"c */ {_constructor_payload(marker)} /*"
    t = chain_template(name)
    gen = ph.generate_network_c(t, tmp_path / "src")
    exe = ph.compile_c([gen.main, *gen.sources], "c_main", shared=False, cache_dir=tmp_path / "cache")
    text = "2 1\n1 0\n1 1\n1 0 0 0 0\n"
    subprocess.run(
        [str(exe), "rk4", "0.1", "0.2", "1"], input=text, capture_output=True, text=True, check=True
    )
    net = ph.load_network(t.on(ph.Graph.line(2)), cache_dir=tmp_path / "cache")
    assert net.hamiltonian([1, 0, 0, 0, 0], [1, 1]) == 0.0
    assert not marker.exists()
