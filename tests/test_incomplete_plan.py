"""Graphs that fill in: the exact structured Newton solve of a network has a budget of block Schur
updates (``phsym.networks.binding.MAX_EXACT_UPDATES``), past which its plan is an incomplete
block LU that only the BDF's Newton iteration uses.

Why: a user's random 3-regular graph of 10,000 agents took more than 20 GB of memory in the plan
alone (its updates grow like the cube of the size: 63 thousand at 250 nodes, 3.7 million at
1,000, 270 million at 4,000; minimum degree, counted in ``benchmarks``' way below).
"""

import networkx as nx
import numpy as np
import pytest
import sympy as sp

import phsym as ph
from phsym._blockplan import block_plan
from phsym.networks import binding


def _pattern(G: nx.Graph):
    """Scalar node and edge vertices of a network over ``G``: node i, edge j as N + j, each
    edge coupled to its two end nodes both ways, every diagonal entry."""
    N, E = G.number_of_nodes(), list(G.edges())
    rows, cols = list(range(N + len(E))), list(range(N + len(E)))
    for j, (a, b) in enumerate(E):
        for u in (a, b):
            rows += [N + j, u]
            cols += [u, N + j]
    nv = N + len(E)
    kinds = np.array([1] * N + [0] * len(E))
    return np.ones(nv, int), np.arange(nv), kinds, np.array(rows), np.array(cols)


def test_budget_makes_an_incomplete_plan_with_the_pattern_kept():
    G = nx.random_regular_graph(3, 60, seed=7)
    exact = block_plan(*_pattern(G))
    assert exact.exact and exact.updates > 2000 and exact.fill > 0
    cut = block_plan(*_pattern(G), max_updates=500)
    assert not cut.exact
    assert cut.updates < exact.updates and cut.fill < exact.fill and cut.nfac < exact.nfac
    # a tree needs no fill and stays exact under any budget it fits
    T = nx.random_labeled_tree(60, seed=1)
    assert block_plan(*_pattern(T), max_updates=10**6).exact


def _rr_network(n: int, seed: int):
    q, p, z = sp.symbols("q p z", real=True)
    m, d, k = sp.symbols("m d k", positive=True)
    agent = ph.PHSystem(
        "rr_agent", (q, p), p**2 / (2 * m) + q**2 / 2, J=[[0, 1], [-1, 0]], R=[[0, 0], [0, d]],
        ports={"f": [[0], [1]]}, params=(m, d),
    )  # fmt: skip
    spring = ph.PHSystem(
        "rr_spring", (z,), k * z**2 / 2 + z**4 / 4, J=[[0]], ports={"in": [[1]]}, params=(k,)
    )
    G = nx.random_regular_graph(3, n, seed=seed)
    return ph.network(list(G.edges()), agent, spring, "f", "in"), {"m": 1.0, "d": 0.5, "k": 30.0}


def test_c_bdf_on_an_incomplete_plan_matches_cvodes(monkeypatch):
    """The incomplete block LU is the Newton matrix of c_bdf: the Newton iteration tests its own
    convergence, so the result keeps c_bdf's accuracy (against CVODES at rtol 1e-11). The
    methods whose order needs the exact solve refuse such a plan, naming it."""
    monkeypatch.setattr(binding, "MAX_EXACT_UPDATES", 300)
    net, params = _rr_network(40, seed=11)  # a graph of its own: the plan cache is per graph
    x0 = np.random.default_rng(0).normal(size=net.n) * 0.5
    t = np.linspace(0, 3, 7)
    ref = ph.simulate(net, x0, t, params=params, integrator=ph.Cvodes(rtol=1e-11, atol=1e-13))
    errors = []
    for rtol in (1e-7, 1e-9):
        got = ph.simulate(net, x0, t, params=params, integrator=ph.CBDF(rtol=rtol, atol=rtol * 1e-3))
        errors.append(np.abs(got.x - ref.x).max())
    # converges with the tolerance (measured: 6e-6 and 1.2e-7; the exact plan gives the same)
    assert errors[1] < 5e-7 and errors[1] < errors[0] / 10
    lib = ph.load_network(net)
    assert not lib.block_plan.exact
    for integrator in ("c_rosenbrock_exact", ph.CFixedStep("discrete_gradient", dt=0.01)):
        with pytest.raises(ph.ExportError, match="incomplete block LU"):
            ph.simulate(net, x0, t, params=params, integrator=integrator)
    with pytest.raises(ph.ExportError, match="newton_solve needs the exact Newton solve"):
        lib.newton_solve(x0, params, 0.1, np.ones(net.n))


def _node_pattern(G: nx.Graph):
    """Scalar nodes coupled directly (the edges have no states, so every vertex is a node)."""
    N = G.number_of_nodes()
    rows, cols = list(range(N)), list(range(N))
    for a, b in G.edges():
        rows += [a, b]
        cols += [b, a]
    return np.ones(N, int), np.arange(N), np.ones(N, int), np.array(rows), np.array(cols)


def test_an_incomplete_plan_of_nodes_only_takes_no_fill():
    """Review 11: with stateless edges every vertex is a node, so "fill from the lowest kind"
    was fill from every pivot: the incomplete plan was the exact elimination again (the same
    fill and updates, without the budget: the memory the budget is there to bound), only
    labelled inexact. It is a block ILU(0) now."""
    G = nx.random_regular_graph(3, 200, seed=3)
    exact = block_plan(*_node_pattern(G))
    cut = block_plan(*_node_pattern(G), max_updates=500)
    assert exact.exact and exact.fill > 1000 and not cut.exact
    assert cut.fill == 0 and cut.updates <= 4 * G.number_of_nodes() and cut.nfac < exact.nfac / 4


def test_c_bdf_on_a_node_only_incomplete_plan_matches_cvodes(monkeypatch):
    """The block ILU(0) of a network with stateless (damper) edges as c_bdf's Newton matrix."""
    q, p, yh, yt = sp.symbols("q p yh yt", real=True)
    m, b = sp.symbols("m b", positive=True)
    node = ph.NodeKernel((q, p), (sp.Symbol("a", real=True),), [p / m, sp.Symbol("a", real=True) - q],
                         [p / m], hamiltonian=p**2 / (2 * m) + q**2 / 2)  # fmt: skip
    damper = ph.EdgeKernel((), (yh,), (yt,), [], [-b * (yh - yt)], [b * (yh - yt)])
    t = ph.NetworkTemplate("rr_damped", node, damper, (m, b))
    monkeypatch.setattr(binding, "MAX_EXACT_UPDATES", 300)
    net = t.on(ph.Graph.from_networkx(nx.random_regular_graph(3, 50, seed=13)))
    params = {"m": 1.0, "b": 20.0}
    lib = ph.load_network(net)
    P = lib.block_plan
    assert not P.exact and P.fill == 0
    x0 = np.random.default_rng(1).normal(size=net.n) * 0.5
    tt = np.linspace(0, 2, 5)
    ref = ph.simulate(net, x0, tt, params=params, integrator=ph.Cvodes(rtol=1e-11, atol=1e-13))
    got = ph.simulate(net, x0, tt, params=params, integrator=ph.CBDF(rtol=1e-9, atol=1e-12))
    assert np.abs(got.x - ref.x).max() < 1e-6


def test_a_changed_budget_makes_its_own_plan(monkeypatch):
    """Review 11: the plan cache was keyed on the graph and types only, so a budget changed after
    a first plan got the cached one back."""
    net, _ = _rr_network(30, seed=23)
    assert ph.load_network(net).block_plan.exact
    monkeypatch.setattr(binding, "MAX_EXACT_UPDATES", 50)
    assert not ph.load_network(net).block_plan.exact
