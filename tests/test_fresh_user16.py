"""Faults a fresh user met in session 16 (a heterogeneous network, a controller, the CLI), each
fixed: an integer edge list with gaps silently added phantom nodes; a misspelt controller gain
was ignored; the single-system C main silently stopped short of a T_FINAL that DT does not
divide (the network main refused it); ``--time-limit -1`` named an internal function."""

from __future__ import annotations

import shutil
import subprocess
import sys

import networkx as nx
import pytest
import sympy as sp

import phsym as ph
from phsym.build import STRICT_FLAGS
from phsym.models.components import mass_spring_damper, spring

p = sp.Symbol("p", real=True)
m = sp.Symbol("m", positive=True)
MASS = ph.PHSystem("mass", (p,), p**2 / (2 * m), [[0]], ports={"f": [[1]]}, params=(m,))


def test_an_integer_edge_list_with_gaps_is_refused_naming_the_missing_nodes():
    """Robot ids 10, 20, 30, 40 made a network of 41 nodes, 37 of them in no edge and declared by
    nobody. Refused, naming them and the way to keep the ids as labels; 0..N-1 as before; a
    networkx graph of the same edges has its 4 labelled nodes."""
    edges = [(10, 20), (30, 20), (20, 40)]
    with pytest.raises(ph.GraphError, match=r"nodes \[0, 1, 2, 3, 4, 5, 6, 7, 8, 9\] \.\.\. \(37 of 41\)"):
        ph.network(edges, MASS, spring("k"), "f", "in", shared=True)
    assert ph.network([(0, 1), (2, 1)], MASS, spring("k"), "f", "in", shared=True).graph.n_nodes == 3
    net = ph.network(nx.Graph(edges), MASS, spring("k"), "f", "in", shared=True)
    assert net.graph.n_nodes == 4 and net.graph.n_edges == 3


def test_a_misspelt_controller_gain_is_refused(tmp_path):
    """{**defaults, "Kp": 5} baked the default kp into the C without a word. A near miss of a
    parameter's name (another case, other underscores) is refused; other names are
    allowed (one mapping of the plant's and the controllers' values, as the paper's
    controller_values)."""
    q = sp.Symbol("q", real=True)
    kp = sp.Symbol("kp_gain", positive=True)
    ctrl = ph.Controller("c", (q,), law=sp.Matrix([-kp * q]), params=(kp,))
    for typo in ("Kp_gain", "kpgain"):
        with pytest.raises(
            ph.ModelError, match=rf"'{typo}' is no parameter of the controllers: did you mean 'kp_gain'"
        ):
            ph.generate_controller_c(ctrl, tmp_path, {"kp_gain": 2.0, typo: 5.0}, prefix="cc")
    ph.generate_controller_c(ctrl, tmp_path, {"kp_gain": 2.0, "m": 1.0, "I_cm": 0.3}, prefix="cc")


def test_a_t_final_that_dt_does_not_divide_is_refused(tmp_path):
    """generate_c refuses dt = 0.3, t_final = 1 as its main's defaults, and the main refuses them
    on its command line (it ended at t = 0.9, exit 0), as the network main does."""
    with pytest.raises(ph.ExportError, match=r"t_final = 1.0 is not a whole number of steps dt = 0.3"):
        ph.generate_c(
            mass_spring_damper(), tmp_path / "bad", params=[1, 1, 0.1], x0=[1, 0], dt=0.3, t_final=1.0
        )
    cc = shutil.which("gcc") or shutil.which("cc")
    if cc is None:
        pytest.skip("no C compiler on this machine")
    gen = ph.generate_c(mass_spring_damper(), tmp_path, params=[1, 1, 0.1], x0=[1, 0], dt=0.25, t_final=1.0)
    exe = tmp_path / "main"
    sources = [str(f) for f in gen.files if f.suffix == ".c"]
    subprocess.run([cc, *STRICT_FLAGS, *sources, "-lm", "-o", str(exe)], check=True, capture_output=True)
    bad = subprocess.run([str(exe), "rk4", "0.3", "1", "1"], capture_output=True, text=True)
    assert bad.returncode == 1 and "T_FINAL = 1 is not a whole number of steps DT = 0.3" in bad.stderr
    ok = subprocess.run([str(exe), "rk4", "0.25", "1", "1"], capture_output=True, text=True, check=True)
    assert ok.stdout.splitlines()[-1].startswith("1,")  # the last row at t = 1


def test_a_negative_time_limit_is_refused_in_the_users_words():
    res = subprocess.run(
        [sys.executable, "-m", "phsym", "verify", "ring_N", "--time-limit", "-1"],
        capture_output=True,
        text=True,
    )
    assert res.returncode == 64 or res.returncode == 2
    assert "expected a number of seconds >= 0, found '-1'" in res.stderr and "_seconds" not in res.stderr


def test_a_symbol_of_the_same_name_with_other_assumptions_is_named_in_a_match():
    """verify_match said only 'symbols k are free' when f's k was real and the system's k > 0."""
    q, pp = sp.symbols("q p", real=True)
    k = sp.Symbol("k", positive=True)
    osc = ph.PHSystem("osc", (q, pp), pp**2 / 2 + k * q**2 / 2, [[0, 1], [-1, 0]], params=(k,))
    with pytest.raises(
        ph.ModelError,
        match=r"'k' is declared with other assumptions than in 'osc' \(f: k real; 'osc': k > 0\)",
    ):
        ph.verify_match([pp, -sp.Symbol("k", real=True) * q], osc)


def test_an_unknown_fixed_step_method_is_refused_when_made():
    """CFixedStep("euler") was accepted, and simulate then named a "c_euler" the user never wrote,
    in a list of network integrators that left out c_bdf, c_rosenbrock_exact, cvodes and idas."""
    with pytest.raises(ph.IntegratorError, match=r"CFixedStep: method 'euler': expected one of \['rk4', "):
        ph.CFixedStep("euler", 1e-3)
    assert ph.CFixedStep("rosenbrock", 1e-3).name == "c_rosenbrock"
