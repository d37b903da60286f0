"""One entry point (issue 13): ``ph.network(graph, nodes=..., edges=...)`` returns the templated
:class:`phsym.Network` for a networkx graph, an edge list or an incidence matrix, with element
types from one PHSystem, a mapping or a function, and parameters per element unless shared.
References: the unrolled composition ``ph.network(..., unrolled=True)`` ([vdSM13] p' = -B dH/dz,
z' = B^T dH/dp) and the kernels' vector field."""

from __future__ import annotations

import shutil

import networkx as nx
import numpy as np
import pytest
import scipy.sparse
import sympy as sp

import phsym as ph
from phsym.models.components import mass, spring

needs_cc = pytest.mark.skipif(
    shutil.which("gcc") is None and shutil.which("cc") is None, reason="no C compiler on this machine"
)


def _chain(graph, **kw):
    return ph.network(graph, nodes=mass("m"), edges=spring("s"), node_port="force", edge_port="in", **kw)


def test_every_graph_form_gives_the_same_network():
    # a directed 4-cycle with a chord, tail -> head as listed
    pairs = [(0, 1), (1, 2), (2, 3), (3, 0), (0, 2)]
    B = sp.zeros(4, 5)
    for j, (t, h) in enumerate(pairs):
        B[h, j], B[t, j] = 1, -1
    forms = [
        nx.DiGraph(pairs),
        pairs,
        B,
        np.array(B.tolist(), dtype=float),
        scipy.sparse.csc_matrix(np.array(B.tolist(), dtype=float)),
    ]
    graphs = [_chain(f).graph for f in forms]
    assert graphs[1].head == (1, 2, 3, 0, 2) and graphs[1].tail == (0, 1, 2, 3, 0)
    assert all(g == graphs[1] for g in graphs[1:])
    # networkx lists a DiGraph's edges by node: the same edges, in its order
    assert set(zip(graphs[0].tail, graphs[0].head, strict=True)) == set(pairs)
    # labels other than 0..N-1: nodes in order of first appearance
    g = _chain([("a", "b"), ("c", "b")]).graph
    assert (g.n_nodes, g.head, g.tail) == (3, (1, 1), (0, 2))


def test_graph_errors_name_the_entry():
    with pytest.raises(ph.GraphError, match=r"column 2: entry \(1, 2\) = 2"):
        _chain(np.array([[-1, 2], [1, -1], [0, 1]]))
    with pytest.raises(ph.GraphError, match=r"entries \[1\] are not pairs"):
        _chain([(0, 1), (1, 2, 3)])
    with pytest.raises(
        ph.PHSymTypeError, match=r"graph must be a phsym\.Graph, a networkx graph, an edge list"
    ):
        _chain(3.5)
    with pytest.raises(ph.GraphError, match=r"edge 1 .* is a self-loop"):
        _chain([(1, 1)])


def test_element_types_from_a_mapping_a_sequence_or_a_function():
    light, heavy = mass("light"), mass("heavy", sp.Symbol("M", positive=True))
    G = nx.path_graph(["a", "b", "c", "d"])
    by_map = ph.network(
        G,
        nodes={"a": heavy, "b": light, "c": light, "d": heavy},
        edges=spring("s"),
        node_port="force",
        edge_port="in",
    )
    by_seq = ph.network(
        G, nodes=[heavy, light, light, heavy], edges=spring("s"), node_port="force", edge_port="in"
    )
    by_fn = ph.network(
        G, nodes=lambda v: heavy if v in "ad" else light, edges=spring("s"), node_port="force", edge_port="in"
    )
    for net in (by_map, by_seq, by_fn):
        assert net.template.node_types == ("heavy", "light") and net.node_type == (0, 1, 1, 0)
    # edges keyed by the networkx edge tuple
    stiff = spring("stiff", sp.Symbol("k2", positive=True))
    net = ph.network(
        G,
        nodes=light,
        edges={("a", "b"): stiff, ("b", "c"): spring("s"), ("c", "d"): stiff},
        node_port="force",
        edge_port="in",
    )
    assert net.edge_type == (0, 1, 0)
    with pytest.raises(ph.GraphError, match=r"edges: no PHSystem for edges \[\('c', 'd'\)\]"):
        ph.network(
            G, nodes=light, edges={("a", "b"): stiff, ("b", "c"): stiff}, node_port="force", edge_port="in"
        )
    with pytest.raises(ph.PHSymTypeError, match=r"nodes: expected PHSystem objects, found \['int'\]"):
        ph.network(G, nodes=lambda v: 3, edges=stiff, node_port="force", edge_port="in")


def test_parameters_are_per_element_unless_shared():
    # two couplings that both use k: one k per edge, not one silently shared value
    net = ph.network(
        [(0, 1), (1, 2)], nodes=mass("m"), edges=[spring("a"), spring("b")], node_port="force", edge_port="in"
    )
    assert [s.name for s in net.run_params] == ["m_1", "m_2", "m_3", "k_e1", "k_e2"]
    net = ph.network(
        [(0, 1), (1, 2)], nodes=mass("m"), edges=spring("s"), node_port="force", edge_port="in", shared=("m",)
    )
    assert [s.name for s in net.run_params] == ["m", "k_e1", "k_e2"]
    assert [s.name for s in _chain([(0, 1), (1, 2)], shared=True).run_params] == ["m", "k"]


def test_assemble_is_the_unrolled_composition():
    # shared parameters: exactly the unrolled ph.network (states, dynamics, energy)
    B = ph.line_incidence(4)
    net = _chain(B, shared=True)
    ref = _chain(B, unrolled=True)
    loop = net.assemble()
    assert isinstance(loop, ph.PHSystem)
    assert loop.states == ref.states and sp.simplify(loop.dynamics - ref.dynamics) == sp.zeros(ref.n, 1)
    assert sp.simplify(loop.hamiltonian - ref.hamiltonian) == 0
    # per-element parameters: m_i and k_ej in the unrolled system, equal to the kernels' field
    net = _chain(B)
    loop = net.assemble()
    assert sorted(s.name for s in loop.params) == ["k_e1", "k_e2", "k_e3", "m_1", "m_2", "m_3", "m_4"]
    vf = net.vector_field()
    sub = {s: x for s, x in zip(loop.states, vf.states, strict=True)}
    assert sp.simplify(loop.dynamics.xreplace(sub) - vf.field) == sp.zeros(net.n, 1)
    assert ph.verify(loop).status is ph.Status.PROVED
    assert ph.verify(net).status is ph.Status.PROVED


def test_unrolled_keeps_the_old_behaviour_and_errors_say_how_to_fix():
    with pytest.raises(
        ph.ModelError,
        match=r"state symbols repeat across components: \['p'\] \(give each part its own symbols with "
        r"phsym\.rename",
    ):
        ph.network(
            ph.line_incidence(2),
            nodes=[mass("a"), mass("b")],
            edges=spring("s"),
            node_port="force",
            edge_port="in",
            unrolled=True,
        )
    # the templated form namespaces every element: the same parts are fine
    net = ph.network(
        ph.line_incidence(2),
        nodes=[mass("a"), mass("b")],
        edges=spring("s"),
        node_port="force",
        edge_port="in",
    )
    assert net.state_names == ("p_1", "p_2", "z_1")
    with pytest.raises(ph.PHSymTypeError, match="unrolled=True shares every parameter"):
        _chain(ph.line_incidence(2), unrolled=True, shared=("m",))


@needs_cc
def test_generated_c_is_the_same_at_10_and_1000_nodes(tmp_path):
    sizes = {}
    for n in (10, 1000):
        net = _chain(nx.star_graph(n - 1))
        gen = ph.generate_network_c(net.template, tmp_path / str(n))
        sizes[n] = {p.name: p.read_bytes() for p in (gen.header, *gen.sources)}
        lib = ph.load_network(net, cache_dir=tmp_path / "cache")
        x = np.random.default_rng(n).normal(size=net.n)
        pv = net.param_vector({"m": np.linspace(1.0, 2.0, n), "k": 3.0})
        assert np.all(np.isfinite(lib.rhs(x, pv)))
    assert sizes[10] == sizes[1000]  # byte for byte: nothing in the C depends on N
