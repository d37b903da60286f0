"""Every error message of declaration and composition, matched by pytest.raises."""

from __future__ import annotations

import warnings

import networkx as nx
import numpy as np
import pytest
import sympy as sp

import phsym as ph
from phsym.models.components import mass, mass_spring_damper, spring

q, p = sp.symbols("q p", real=True)
m, k, c = sp.symbols("m k c", positive=True)
H = p**2 / (2 * m) + k * q**2 / 2
J = [[0, 1], [-1, 0]]


def msd(**over):
    kw = dict(
        name="msd",
        states=(q, p),
        hamiltonian=H,
        J=J,
        R=[[0, 0], [0, c]],
        ports={"force": [[0], [1]]},
        params=(m, k, c),
    )
    kw.update(over)
    return ph.PHSystem(**kw)


def test_hierarchy():
    assert issubclass(ph.ModelError, ValueError) and issubclass(ph.ModelError, ph.PHSymError)
    assert issubclass(ph.PortError, ValueError)
    assert issubclass(ph.GraphError, ValueError)
    assert issubclass(ph.PHSymTypeError, TypeError)


def test_all_problems_reported_at_once():
    with pytest.raises(ph.ModelError) as info:
        msd(J=[[0, 1, 0], [-1, 0, 0]], R=[[0, 0], [0, c, 1]], hamiltonian=H + sp.Symbol("w", real=True))
    err = info.value
    assert len(err.problems) >= 3
    text = str(err)
    assert "J: expected (2, 2), found (2, 3)" in text
    assert "R: rows have different lengths" in text
    assert "symbols w are free" in text


@pytest.mark.parametrize(
    ("over", "pattern"),
    [
        ({"states": ()}, r"states: a pH system needs at least one state"),
        ({"states": (q, q, p)}, r"states: duplicate symbols q"),
        ({"params": (m, k, c, q)}, r"symbols q are both states and params"),
        (  # review 5: q real and q positive, two sympy symbols shown alike
            {"params": (m, k, c, sp.Symbol("q", positive=True))},
            r"a state and a parameter share the names \['q'\] \(assumptions differ\)",
        ),
        ({"states": (sp.Symbol("q"), p)}, r"symbols q are not declared real"),
        ({"states": ("q", p)}, r"states: 'q' is not a sympy Symbol"),
        ({"states": "qp"}, r"states: expected a sequence of sympy Symbols, found str"),
        ({"hamiltonian": "p**2"}, r"hamiltonian: expected a sympy expression, found the string"),
        (
            {"hamiltonian": sp.Matrix([p, q])},
            r"hamiltonian: expected a scalar, found a matrix of shape \(2, 1\)",
        ),
        ({"hamiltonian": k * m}, r"hamiltonian k\*m does not depend on any state"),
        ({"hamiltonian": H + sp.oo}, r"hamiltonian = oo is not finite"),
        ({"J": [[0, 1], [-1, 0], [0, 0]]}, r"J: expected \(2, 2\), found \(3, 2\)"),
        ({"J": "[[0,1],[-1,0]]"}, r"J: expected a matrix, found the string"),
        ({"J": [[0, "k"], [-1, 0]]}, r"J: entry 'k' is a string"),
        ({"J": [[0, sp.nan], [-1, 0]]}, r"J\[0,1\] = nan is not finite"),
        ({"J": [0, 1]}, r"J: expected a nested list"),
        ({"J": np.zeros((2, 2, 2))}, r"J: expected a 2-D array, found 3-D"),
        ({"J": 3}, r"J: expected a matrix, found int"),
        ({"J": [[0, k], [-c, 0]]}, r"J\[0,1\] \+ J\[1,0\] = -c \+ k, not 0: J must be skew-symmetric"),
        ({"J": [[1, 0], [0, 0]]}, r"J\[0,0\] \+ J\[0,0\] = 2, not 0"),
        ({"R": [[0, c], [0, c]]}, r"R\[0,1\] - R\[1,0\] = c, not 0: R must be symmetric"),
        (
            {"R": [[0, 0], [0, c]], "params": (m, k)},
            r"R: symbols c are free \(declare them as states or params\)",
        ),
        ({"ports": {"force": [[0], [1], [0]]}}, r"port 'force': g: expected \(2, 1\), found \(3, 1\)"),
        (
            {"ports": {"force": [[0], [q * sp.Symbol("u_force", real=True)]]}},
            r"port 'force': g depends on port inputs u_force",
        ),
        ({"ports": {"a": ph.Port("b", [[0], [1]])}}, r"ports\['a'\] is a Port named 'b'"),
        ({"ports": [ph.Port("a", [[0], [1]]), ph.Port("a", [[1], [0]])]}, r"duplicate port name 'a'"),
        ({"ports": [[0], [1]]}, r"ports: expected Port objects, found list"),
        ({"ports": 5}, r"ports: expected a mapping name -> g or a sequence of Port, found int"),
        (
            {
                "ports": {
                    "a": ph.Port("a", [[0], [1]], (sp.Symbol("v", real=True),)),
                    "b": ph.Port("b", [[1], [0]], (sp.Symbol("v", real=True),)),
                }
            },
            r"input symbol v is used by ports 'a' and 'b'",
        ),
        ({"ports": {"a": ph.Port("a", [[0], [1]], (q,))}}, r"port input symbols q are also states or params"),
        ({"params": (m, k, c, sp.Symbol("m"))}, r"params: different symbols share the names \['m'\]"),
    ],
)
def test_declaration_errors(over, pattern):
    with pytest.raises(ph.ModelError, match=pattern):
        msd(**over)


def test_name_errors():
    with pytest.raises(ph.PHSymTypeError, match=r"PHSystem name must be a non-empty string"):
        msd(name="")
    with pytest.raises(ph.PHSymTypeError, match=r"port name must be a non-empty string"):
        ph.Port("", [[1]])


@pytest.mark.parametrize(
    ("kwargs", "pattern"),
    [
        ({"g": np.zeros((2, 0))}, r"g has no columns"),
        ({"g": [[1], [0]], "inputs": ("u",)}, r"inputs must be sympy Symbols"),
        ({"g": [[1, 0]], "inputs": (sp.Symbol("u", real=True),)}, r"1 input symbols for g with 2 columns"),
        ({"g": [[1, 0]], "inputs": (sp.Symbol("u", real=True),) * 2}, r"duplicate input symbols"),
        ({"g": [[1]], "inputs": (sp.Symbol("u"),)}, r"inputs u are not declared real"),
    ],
)
def test_port_errors(kwargs, pattern):
    with pytest.raises(ph.ModelError, match=pattern):
        ph.Port("a", **kwargs)


def test_unknown_port():
    with pytest.raises(ph.PortError, match=r"system 'msd' has no port 'torque'; its ports are: 'force'"):
        msd().port("torque")


# ---------------------------------------------------------------- composition


def test_coupling_errors():
    a, b = ph.Port("a", [[1]]), ph.Port("b", [[1]])
    with pytest.raises(
        ph.ModelError, match=r"Gamma: expected \(2, 2\) for ports \['a', 'b'\], found \(1, 1\)"
    ):
        ph.Coupling((a, b), [[0]])
    with pytest.raises(ph.ModelError, match=r"Gamma\[0,1\] \+ Gamma\[1,0\] = 2, not 0"):
        ph.Coupling((a, b), [[0, 1], [1, 0]])
    with pytest.raises(ph.PHSymTypeError, match=r"Coupling: expected Port objects, found str"):
        ph.Coupling(("a", b), [[0, 1], [-1, 0]])
    with pytest.raises(ph.PortError, match=r"cannot connect a \(dimension 1\) to b2 \(dimension 2\)"):
        ph.Coupling.feedback(a, ph.Port("b2", [[1, 0]]))


def test_interconnect_errors():
    m1, s = mass("m1"), spring("s")
    with pytest.raises(ph.ModelError, match=r"interconnect: no systems given"):
        ph.interconnect()
    with pytest.raises(ph.PHSymTypeError, match=r"expected PHSystem, found int"):
        ph.interconnect(m1, 3)
    with pytest.raises(ph.ModelError, match=r"systems must have distinct names; repeated: \['m1'\]"):
        ph.interconnect(m1, ph.rename(mass("m1"), "x", name="m1"))
    with pytest.raises(ph.ModelError, match=r"state p belongs to both 'm1' and 'm2'"):
        ph.interconnect(m1, mass("m2"))
    other = ph.rename(mass("m3"), "3")
    with pytest.raises(
        ph.PortError, match=r"port m3_3.force does not belong to any of the systems \['m1', 's'\]"
    ):
        ph.interconnect(m1, s, connections=[(other.port("force"), s.port("in"))])
    m2 = ph.rename(mass("m2"), "2")
    with pytest.raises(ph.PortError, match=r"port s.in is connected 2 times \(at most once\)"):
        ph.interconnect(
            m1, s, m2, connections=[(m1.port("force"), s.port("in")), (m2.port("force"), s.port("in"))]
        )
    with pytest.raises(ph.PortError, match=r"connection 'x': expected a pair of Ports or a Coupling"):
        ph.interconnect(m1, s, connections=["x"])


def test_add_damper_errors():
    sys = mass_spring_damper()
    f = sys.port("force")
    with pytest.raises(ph.ModelError, match=r"port m1.force is not a port of 'mass_spring_damper'"):
        ph.add_damper(sys, mass("m1").port("force"), [[c]])
    with pytest.raises(ph.ModelError, match=r"a port is damped twice"):
        ph.add_damper(sys, [f, f], [[c, 0], [0, c]])
    with pytest.raises(ph.ModelError, match=r"D: expected \(1, 1\), found \(2, 2\)"):
        ph.add_damper(sys, f, [[c, 0], [0, c]])
    d = sp.Symbol("d", positive=True)
    with pytest.raises(ph.ModelError, match=r"D: symbols d are free .* pass the damper's own parameters"):
        ph.add_damper(sys, f, [[d]])
    with pytest.raises(ph.ModelError, match=r"damper parameter c is already a state or parameter"):
        ph.add_damper(sys, f, [[c]], params=(c,))
    sys2 = ph.PHSystem("two", (q, p), H, J, ports={"a": [[1], [0]], "b": [[0], [1]]}, params=(m, k))
    with pytest.raises(ph.ModelError, match=r"D\[0,1\] - D\[1,0\] = 1, not 0: D must be symmetric"):
        ph.add_damper(sys2, [sys2.port("a"), sys2.port("b")], [[1, 1], [0, 1]])


def test_negative_damper_refuted_not_rejected():
    sys = mass_spring_damper()
    d = sp.Symbol("d", positive=True)
    bad = ph.add_damper(sys, sys.port("force"), [[-d]], params=(d,))
    res = ph.verify(bad)
    assert res.status is ph.Status.REFUTED
    assert res.check("R >= 0").counterexample[d] > res.check("R >= 0").counterexample[c]


def test_network_errors():
    B = ph.line_incidence(3)
    with pytest.raises(ph.GraphError, match=r"nodes: the incidence matrix has 3 nodes, found 2 systems"):
        ph.network(
            B,
            nodes=[mass("a"), mass("b")],
            edges=spring("s"),
            node_port="force",
            edge_port="in",
            unrolled=True,
        )
    with pytest.raises(ph.GraphError, match=r"edges: expected a PHSystem or a sequence of them, found int"):
        ph.network(B, nodes=mass("a"), edges=3, node_port="force", edge_port="in", unrolled=True)
    with pytest.raises(ph.PortError, match=r"node 1 \('a_1'\) has no port 'velocity'; its ports: 'force'"):
        ph.network(B, nodes=mass("a"), edges=spring("s"), node_port="velocity", edge_port="in", unrolled=True)
    two = ph.PHSystem("two", (q, p), H, J, ports={"in": [[1, 0], [0, 1]]}, params=(m, k))
    with pytest.raises(ph.PortError, match=r"node and edge ports must share one dimension"):
        ph.network(B, nodes=mass("a"), edges=two, node_port="force", edge_port="in", unrolled=True)
    with pytest.raises(ph.ModelError, match=r"state symbols repeat across components: \['p_1', 'p_2'\]"):
        ph.network(
            B,
            nodes=mass("a"),
            edges=[ph.rename(mass("s"), "1"), ph.rename(mass("t"), "2")],
            node_port="force",
            edge_port="force",
            unrolled=True,
        )


def test_disconnected_graph_warns():
    B = [[-1, 0], [1, 0], [0, -1], [0, 1]]
    with pytest.warns(ph.PHSymWarning, match=r"the graph is not connected"):
        ph.network(B, nodes=mass("a"), edges=spring("s"), node_port="force", edge_port="in", unrolled=True)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        ph.network(
            ph.line_incidence(2),
            nodes=mass("a"),
            edges=spring("s"),
            node_port="force",
            edge_port="in",
            unrolled=True,
        )


def test_disconnected_graph_warns_for_a_templated_network_too():
    # the fresh-user review: a networkx random geometric graph fell apart into pieces and only
    # unrolled=True said so
    g = nx.Graph([(0, 1), (2, 3)])
    with pytest.warns(ph.PHSymWarning, match=r"the graph is not connected"):
        ph.network(g, nodes=mass("a"), edges=spring("s"), node_port="force", edge_port="in")
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        ph.network(nx.path_graph(4), nodes=mass("a"), edges=spring("s"), node_port="force", edge_port="in")


@pytest.mark.parametrize(
    ("B", "pattern"),
    [
        ([[1, 0], [1, -1], [0, 1]], r"column 0 \(edge 1\) has 2 entries \+1, 0 entries -1"),
        ([[-1], [2]], r"column 0 \(edge 1\) has 0 entries \+1, 1 entries -1 and entries \[2\]"),
        ([[-1], [0]], r"expected exactly one \+1 \(head\) and one -1 \(tail\)"),
    ],
)
def test_incidence_errors(B, pattern):
    with pytest.raises(ph.GraphError, match=pattern):
        ph.incidence_matrix(B)


def test_graph_helpers_errors_and_networkx():
    with pytest.raises(ph.GraphError, match=r"number of nodes must be an integer >= 2, found 1"):
        ph.line_incidence(1)
    with pytest.raises(ph.GraphError, match=r"number of nodes must be an integer >= 3, found 2"):
        ph.ring_incidence(2)
    G = nx.DiGraph([(0, 0)])
    with pytest.raises(ph.GraphError, match=r"edge 1 \(0, 0\) is a self-loop"):
        ph.incidence_matrix(G)
    with pytest.raises(ph.GraphError, match=r"multigraphs are not supported"):
        ph.incidence_matrix(nx.MultiGraph([(0, 1), (0, 1)]))
    assert ph.incidence_matrix(nx.DiGraph([(1, 2), (2, 3)])) == ph.line_incidence(3)
    assert ph.incidence_matrix(nx.cycle_graph(3)) != ph.ring_incidence(3)  # undirected: u -> v as listed


def test_substitute_errors():
    sys = mass_spring_damper()
    mm, kk, cc = sys.params
    qq, pp = sys.states
    with pytest.raises(
        ph.ModelError, match=r"z is not a parameter of 'mass_spring_damper' \(parameters: c, k, m\)"
    ):
        ph.substitute(sys, {sp.Symbol("z", real=True): 1})
    with pytest.raises(ph.ModelError, match=r"value for m depends on states q"):
        ph.substitute(sys, {mm: qq})
    with pytest.raises(ph.ModelError, match=r"value for m: symbols w are not declared real"):
        ph.substitute(sys, {mm: sp.Symbol("w")})
    with pytest.raises(ph.ModelError, match=r"value for m: expected a sympy expression, found the string"):
        ph.substitute(sys, {mm: "2"})
    with pytest.raises(ph.PHSymTypeError, match=r"values must be a mapping"):
        ph.substitute(sys, [(mm, 2)])


def test_substitute_takes_names_and_explains_a_look_alike_symbol():
    """Parameters by name, as :func:`phsym.simulate` takes them: ``{"m": 2}`` used to be refused
    as "m is not a parameter (parameters: c, k, m)". A symbol named like a parameter but with
    other assumptions (``Symbol("c")`` for a positive ``c``) is refused, saying why."""
    sys = mass_spring_damper()
    mm, kk, cc = sys.params
    by_name, by_symbol = ph.substitute(sys, {"m": 2, kk: 3}), ph.substitute(sys, {mm: 2, kk: 3})
    assert (by_name.hamiltonian, by_name.R, by_name.params) == (by_symbol.hamiltonian, by_symbol.R, (cc,))
    assert ph.verify(by_name).status is ph.Status.PROVED
    with pytest.raises(ph.ModelError, match=r"c is not a parameter .*; the parameter c is another symbol"):
        ph.substitute(sys, {sp.Symbol("c", real=True): 1})
    with pytest.raises(ph.ModelError, match=r"m is given twice \(by symbol and by name\)"):
        ph.substitute(sys, {mm: 2, "m": 3})


def test_change_coordinates_errors():
    sys = mass_spring_damper()
    qq, pp = sys.states
    Q, P = sp.symbols("Q P", real=True)
    with pytest.raises(ph.ModelError, match=r"no expression for old states p"):
        ph.change_coordinates(sys, (Q, P), {qq: Q})
    with pytest.raises(ph.ModelError, match=r"Z are not states of"):
        ph.change_coordinates(sys, (Q, P), {qq: Q, pp: P, sp.Symbol("Z", real=True): Q})
    with pytest.raises(ph.ModelError, match=r"new state Q must be a real sympy Symbol"):
        ph.change_coordinates(sys, (sp.Symbol("Q"), P), {qq: Q, pp: P})
    with pytest.raises(ph.ModelError, match=r"1 new states for 2 old states"):
        ph.change_coordinates(sys, (Q,), {qq: Q, pp: Q})
    with pytest.raises(ph.ModelError, match=r"expression for q: symbols W are free"):
        ph.change_coordinates(sys, (Q, P), {qq: sp.Symbol("W", real=True), pp: P})
    with pytest.raises(
        ph.ModelError, match=r"cannot show the Jacobian of x = phi\(xi\) is invertible: det = 0"
    ):
        ph.change_coordinates(sys, (Q, P), {qq: Q + P, pp: 2 * Q + 2 * P})
    with pytest.raises(ph.ModelError, match=r"new states m are parameters"):
        ph.change_coordinates(
            sys, (sp.Symbol("m", positive=True), P), {qq: sp.Symbol("m", positive=True), pp: P}
        )
    # review 5: a list or a single symbol in place of the mapping or the states raised a raw
    # AttributeError / TypeError
    with pytest.raises(ph.ModelError, match=r"old_in_new: expected a mapping .* found list"):
        ph.change_coordinates(sys, (Q, P), [2 * Q, P])
    with pytest.raises(ph.ModelError, match=r"new_states: expected a sequence of sympy Symbols, found Sym"):
        ph.change_coordinates(sys, Q, {qq: 2 * Q, pp: P})


def test_remaining_messages():
    with pytest.raises(ph.ModelError, match=r"J: entry <object .*> of type object is not a number"):
        msd(J=[[0, object()], [-1, 0]])
    with pytest.raises(ph.ModelError, match=r"port 'a': g: expected a matrix, found the string"):
        msd(ports={"a": "[[1],[0]]"})
    f, g = sp.Function("f"), sp.Function("g")
    a, b = ph.Port("a", [[1]]), ph.Port("b", [[1]])
    with pytest.raises(
        ph.ModelError, match=r"Gamma\[0,1\] \+ Gamma\[1,0\] = f\(q\) \+ g\(q\): cannot prove it is 0"
    ):
        ph.Coupling((a, b), [[0, f(q)], [g(q), 0]])
    with pytest.raises(ph.ModelError, match=r"symbols w are not declared real"):
        ph.verify_dynamics([p, q], (q, p), H, (m, k), inputs=(sp.Symbol("w"),))
    with pytest.raises(
        ph.GraphError, match=r"nodes: expected PHSystem objects, found \['int', 'int', 'int'\]"
    ):
        ph.network(
            ph.line_incidence(3),
            nodes=[1, 2, 3],
            edges=spring("s"),
            node_port="force",
            edge_port="in",
            unrolled=True,
        )
    Q = sp.Symbol("Q", real=True)
    with pytest.raises(ph.ModelError, match=r"new states repeat"):
        ph.change_coordinates(msd(), (Q, Q), {q: Q, p: Q})
    with pytest.raises(ph.ModelError, match=r"damper parameter 'd' must be a real sympy Symbol"):
        ph.add_damper(msd(), msd().port("force"), [[c]], params=("d",))


@pytest.mark.parametrize(
    ("states", "params", "pattern"),
    [
        ((q, q), (), r"states: duplicate symbols q"),
        ((q,), (q,), r"symbols q are both states and params"),
        ((q,), (sp.Symbol("q", positive=True),), r"a state and a parameter share the names \['q'\]"),
        ((q, sp.Symbol("q", positive=True)), (), r"states: different symbols share the names \['q'\]"),
    ],
    ids=["duplicate state", "state and param", "alike names", "alike states"],
)
def test_vector_field_declarations(states, params, pattern):
    """A VectorField was built with a state twice or a state that is also a parameter, and its
    dH/dt summed over the repeated state (review 5's name check, then the same for vector fields)."""
    with pytest.raises(ph.ModelError, match=pattern):
        ph.VectorField("v", states, [-s for s in states], hamiltonian=q**2 / 2, params=params)


def test_x0_shape_and_non_finite_values_are_named():
    """A user's (N, k) table of start states has the right number of values but no layout phsym
    can know: refused, naming its shape (it used to be flattened silently). Non-finite start
    values on a large network name the first ten states and count the rest (the message used to
    list all of them: 220,000 characters at 3,000 nodes)."""
    vals = {"m": 1.0, "k": 2.0}
    chain = ph.network(nx.path_graph(4), mass("m"), spring("s"), "force", "in", shared=True)
    with pytest.raises(
        ph.ExportError, match=r"x0: expected a 1-D sequence of 7 values, found an array of shape \(7, 1\)"
    ):
        ph.simulate(chain, np.zeros((7, 1)), [0.0, 1.0], params=vals)
    with pytest.raises(ph.ExportError, match=r"shape \(2, 2\)"):
        ph.simulate(mass_spring_damper(), np.zeros((2, 2)), [0.0, 1.0], params={"m": 1, "k": 1, "c": 1})
    big = ph.network(nx.path_graph(50), mass("m"), spring("s"), "force", "in", shared=True)
    with pytest.raises(
        ph.ExportError, match=r"x0: values of \['p_1', .*, 'p_10'\] and 89 more are not finite$"
    ):
        ph.simulate(big, np.full(big.n, np.nan), [0.0, 1.0], params=vals)
