"""``H >= 0`` of a network is about the sum over its nodes and edges, not about one type (review
12's note: nodes with ``H >= -1`` and springs with ``H >= 5`` on a ring of 4, whose ``H`` is at
least ``-4 + 20 = 16``, were REFUTED at one node's state)."""

from __future__ import annotations

import networkx as nx
import sympy as sp

import phsym as ph

q, p, z = sp.symbols("q p z", real=True)
m, k = sp.symbols("m k", positive=True)


def _ring(offset: sp.Expr, n: int = 4, low: sp.Expr = -1) -> ph.Network:
    """Nodes with H = p^2/(2m) + q^2/2 + low (>= low) and springs with H = k z^2/2 + offset on a ring."""
    agent = ph.PHSystem(
        "a", (q, p), p**2 / (2 * m) + q**2 / 2 + low, J=[[0, 1], [-1, 0]], R=[[0, 0], [0, 1]],
        ports={"f": [[0], [1]]}, params=(m,),
    )  # fmt: skip
    spring = ph.PHSystem("s", (z,), k * z**2 / 2 + offset, J=[[0]], ports={"in": [[1]]}, params=(k,))
    return ph.network(list(nx.cycle_graph(n).edges()), agent, spring, "f", "in")


def _unrolled_H(net: ph.Network, point: dict) -> sp.Expr:
    """The network's H with every node at (q, p) and every edge at z of ``point``: the closed form
    N (p^2/(2m) + q^2/2 - 1) + M (k z^2/2 + offset), evaluated exactly."""
    src = ph.network_proof._source_of(net.template)
    (_, agent), (_, spring) = src.nodes[0], src.edges[0]
    vals = {s: sp.Rational(v) for s, v in point.items()}
    return net.graph.n_nodes * agent.hamiltonian.subs(vals) + net.graph.n_edges * spring.hamiltonian.subs(
        vals
    )


def test_a_type_below_zero_made_up_for_by_the_others_is_not_refuted():
    net = _ring(5)
    res = ph.verify(net, require_lower_bound=True)
    # truth: H >= 4 (-1) + 4 (5) = 16 > 0 everywhere, so "H >= 0" holds; the node type alone can be -1
    assert res.check("dH/dt <= 0").status is ph.Status.PROVED
    assert res.check("H >= 0").status is ph.Status.INCONCLUSIVE
    assert res.status is ph.Status.INCONCLUSIVE
    assert "not found negative" in res.check("H >= 0").reason


def test_a_network_whose_sum_is_negative_is_refuted_at_a_network_state():
    net = _ring(sp.Rational(1, 2))
    res = ph.verify(net, require_lower_bound=True)
    bound = res.check("H >= 0")
    assert bound.status is ph.Status.REFUTED
    # truth: at the counterexample (every node at one state, every edge at one state) the closed
    # form of the network's H is negative (near 4 (-1) + 4 (1/2) = -2)
    assert _unrolled_H(net, bound.counterexample) < 0
    assert "every node of type 'a' (4)" in bound.reason and "every edge of type 's' (4)" in bound.reason


def test_the_sum_decides_with_the_copies_of_each_type():
    # springs H >= 1.2: on a ring (4 nodes, 4 edges) H >= 0.8; on a line (4 nodes, 3 edges) H can
    # be 4 (-1) + 3 (1.2) = -0.4
    offset = sp.Rational(6, 5)
    ring = ph.verify(_ring(offset), require_lower_bound=True).check("H >= 0")
    assert ring.status is ph.Status.INCONCLUSIVE
    src = _ring(offset)
    line = src.template.on(ph.Graph.from_networkx(nx.path_graph(4)))
    res = ph.verify(line, require_lower_bound=True).check("H >= 0")
    assert res.status is ph.Status.REFUTED
    assert _unrolled_H(line, res.counterexample) < 0


def test_nonnegative_types_still_prove_the_network():
    res = ph.verify(_ring(0, low=0), require_lower_bound=True)
    assert res.status is ph.Status.PROVED
    assert res.check("H >= 0").certificate.method == "sum"


def test_hand_written_kernels_are_bounded_by_the_sum_too():
    a, yh, yt = sp.symbols("a yh yt", real=True)
    d = sp.Symbol("d", positive=True)
    node = ph.NodeKernel(
        (q, p), (a,), [p / m, a - d * p / m], [p / m], hamiltonian=p**2 / (2 * m) + q**2 / 2 - 1
    )
    for offset, expected in ((5, ph.Status.INCONCLUSIVE), (sp.Rational(1, 2), ph.Status.REFUTED)):
        spr = ph.EdgeKernel(
            (z,), (yh,), (yt,), [yh - yt], [-k * z], [k * z], hamiltonian=k * z**2 / 2 + offset
        )
        tpl = ph.NetworkTemplate("hand", node, spr, (m, k, d))
        net = tpl.on(ph.Graph.from_networkx(nx.cycle_graph(4)))
        bound = ph.verify(net, require_lower_bound=True).check("H >= 0")
        # truth: H >= 4 (-1) + 4 offset: 16 for offset 5; -2 reached for offset 1/2
        assert bound.status is expected, str(bound)
        if expected is ph.Status.REFUTED:
            vals = {s: sp.Rational(v) for s, v in bound.counterexample.items()}
            assert (4 * node.hamiltonian + 4 * spr.hamiltonian).subs(vals) < 0


def test_every_graph_is_refuted_with_the_graph_that_witnesses_it():
    # "for every graph": nodes with H >= -1 make the one-node graph (no edges, which ph.Graph
    # takes) a witness; springs with H >= -1/2 and nodes with H >= 0 make a graph with many edges
    # one (the complete graph on n nodes: n (n - 1) / 2 (-1/2) < 0 for n >= 2)
    res = ph.verify(_ring(5).template, require_lower_bound=True).check("H >= 0")
    assert res.status is ph.Status.REFUTED
    assert "a graph of one such node and no edges" in res.reason
    src = ph.network_proof._source_of(_ring(5).template)
    agent = src.nodes[0][1]
    vals = {s: sp.Rational(v) for s, v in res.counterexample.items()}
    assert agent.hamiltonian.subs(vals) < 0  # the one node's H is the network's
    edge = ph.verify(_ring(-sp.Rational(1, 2), low=0).template, require_lower_bound=True).check("H >= 0")
    assert edge.status is ph.Status.REFUTED
    assert "the complete graph on n nodes" in edge.reason
    K = _ring(-sp.Rational(1, 2), low=0).template.on(ph.Graph.from_networkx(nx.complete_graph(5)))
    assert ph.verify(K, require_lower_bound=True).check("H >= 0").status is ph.Status.REFUTED


def test_every_graph_from_hand_written_kernels_names_the_witness_too():
    # review 19's leftover: the kernel path's refuted type bound carried no witness graph
    a, yh, yt = sp.symbols("a yh yt", real=True)
    d = sp.Symbol("d", positive=True)
    node = ph.NodeKernel(
        (q, p), (a,), [p / m, a - d * p / m], [p / m], hamiltonian=p**2 / (2 * m) + q**2 / 2 - 1
    )
    spr = ph.EdgeKernel((z,), (yh,), (yt,), [yh - yt], [-k * z], [k * z], hamiltonian=k * z**2 / 2)
    res = ph.verify(ph.NetworkTemplate("hand", node, spr, (m, k, d)), require_lower_bound=True)
    bound = res.check("H_node >= 0")
    assert bound.status is ph.Status.REFUTED
    assert "a graph of one such node and no edges has this H" in bound.reason
    vals = {s: sp.Rational(v) for s, v in bound.counterexample.items()}
    assert node.hamiltonian.subs(vals) < 0  # the one-node graph's H
