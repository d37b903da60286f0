"""Generated C headers list the state layout, the inputs, the parameter order and the status
codes; the network example main prints the state names as its CSV header row."""

from __future__ import annotations

import csv
import io
import re
import shutil
import subprocess

import pytest
import sympy as sp

import phsym as ph
from phsym.codegen import _STATUS
from phsym.models.components import mass_spring_damper
from phsym.networks.c_code import _NET_STATUS

needs_cc = pytest.mark.skipif(
    shutil.which("gcc") is None and shutil.which("cc") is None, reason="no C compiler on this machine"
)


def _rows(header: str, section: str) -> list[tuple[str, str]]:
    """The ``label  text`` rows of one section of a header comment (up to the next section)."""
    lines = header.split(" * " + section + "\n", 1)[1].splitlines()
    out = []
    for line in lines:
        m = re.fullmatch(r" \*   (\S+(?: \S+)*?)  +(.*)", line)
        if not m:
            break
        out.append((m.group(1), m.group(2)))
    return out


def test_system_header_lists_layout_parameters_and_status_codes(tmp_path):
    sys = mass_spring_damper()
    gen = ph.generate_c(sys, tmp_path)
    h = gen.header.read_text()
    assert _rows(h, "states") == [("x[0]", "q"), ("x[1]", "p")]
    assert _rows(h, "port inputs") == [("u[0]", "u_force (port force)")]
    assert _rows(h, "parameters") == [(f"p[{i}]", s.name) for i, s in enumerate(sys.params)]
    status = _rows(h, "The functions that return int return a status code:")
    assert status[0] == ("MASS_SPRING_DAMPER_OK (0)", "success")
    assert [text for _, text in status[1:]] == [_STATUS[k] for k in sorted(_STATUS)]
    for label, _ in status:  # every listed code is the #define of that name and value
        name, code = re.fullmatch(r"(\w+) \((\d)\)", label).groups()
        assert re.search(rf"#define {name} {code}\b", h)


def test_network_header_lists_layout_parameters_and_status_codes(tmp_path):
    from phsym.models.formation import formation_template

    t = formation_template("24")
    h = ph.generate_network_c(t, tmp_path).header.read_text()
    n_names = ", ".join(s.name for s in t.node.states)
    e_names = ", ".join(s.name for s in t.edge.states)
    assert f" * node type 0: node ({len(t.node.states)} states: {n_names})" in h
    assert f" * edge type 0: edge ({len(t.edge.states)} states: {e_names})" in h
    assert "in this order: " + ", ".join(s.name for s in t.params) + "." in h
    status = _rows(h, "The functions that return int return a status code:")
    assert [text for _, text in status[1:]] == [_NET_STATUS[k] for k in sorted(_NET_STATUS)]


@needs_cc
def test_network_main_prints_state_names_as_one_csv_field_each(tmp_path):
    """State names a CSV reader must see unquoted (q, z) or quoted ('p,with comma', 'quote"d',
    a line break), one of them trying to close the header comment: the header row is
    ``t`` and ``Network.state_names``, compiled under the strict flags."""
    names = ["q", "p,with comma", 'quote"d */ x', "new\nline"]
    q, p, r, s = (sp.Symbol(n, real=True) for n in names)
    a, yh, yt, z = sp.symbols("a yh yt z", real=True)
    m, k = sp.symbols("m k", positive=True)
    node = ph.NodeKernel((q, p, r, s), (a,), [p / m, a, -r, -s], [p / m], hamiltonian=p**2 / (2 * m))
    edge = ph.EdgeKernel((z,), (yh,), (yt,), [yh - yt], [-k * z], [k * z], hamiltonian=k * z**2 / 2)
    t = ph.NetworkTemplate("names", node, edge, (m, k))
    gen = ph.generate_network_c(t, tmp_path / "src")
    exe = ph.compile_c([gen.main, *gen.sources], "names_main", shared=False, cache_dir=tmp_path / "cache")
    net = t.on(ph.Graph.line(3))
    text = "3 2\n1 0\n2 1\n1 1\n" + " ".join(["0"] * net.n) + "\n"
    out = subprocess.run(
        [str(exe), "rk4", "0.1", "0.1", "1"], input=text, capture_output=True, text=True, check=True
    ).stdout
    rows = list(csv.reader(io.StringIO(out)))
    assert rows[0] == ["t", *net.state_names]
    assert net.state_names[1] == "p,with comma_1" and net.state_names[-1] == "z_2"
    assert len(rows) == 3 and all(len(r) == 1 + net.n for r in rows)
