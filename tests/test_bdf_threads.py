"""Issue 14: ``c_bdf`` on two threads. The block LU's plan splits the graph at a small
separator into two parts (``phsym._blockplan._split``) that are factorised and solved
independently, and every pass of the BDF (the RHS's nodes and edges, the vector passes and
their sums) is cut into the same two halves whether one thread or two run them. So the
results must be the same to the bit with ``threads=1``, ``threads=2`` and a library built
without threads; the plan's split must keep the parts apart (the C refuses a plan whose
parts meet), and the solve of a split plan must equal a dense solve (also
``test_structured_solve.test_block_lu_solve_equals_dense_solve``, whose graphs split)."""

from __future__ import annotations

import ctypes
import shutil

import networkx as nx
import numpy as np
import pytest
from test_structured_solve import _mixed, _params

import phsym as ph
from phsym import IntegratorError
from phsym.models.formation import formation_template
from phsym.networks import binding

pytestmark = pytest.mark.skipif(
    shutil.which("gcc") is None and shutil.which("cc") is None, reason="no C compiler on this machine"
)

GRAPHS = {
    "ring": ph.Graph.ring(40),
    "line": ph.Graph.line(31),
    "tree": ph.Graph.from_networkx(nx.random_labeled_tree(45, seed=8)),
    "star": ph.Graph.from_networkx(nx.star_graph(30)),
    "grid": ph.Graph.from_networkx(nx.convert_node_labels_to_integers(nx.grid_2d_graph(16, 16))),
}


@pytest.fixture(scope="module")
def cache(tmp_path_factory):
    return tmp_path_factory.mktemp("phsym-threads")


def _x0(net, seed: int = 3) -> np.ndarray:
    return np.random.default_rng(seed).normal(size=net.n) * 0.3


@pytest.mark.parametrize("graph", list(GRAPHS), ids=list(GRAPHS))
def test_two_threads_give_the_same_result_to_the_bit(graph, cache):
    """The formation law (24) on five graphs, all split: the trajectory at 41 output times
    (dense output) and the step statistics of threads=2 equal those of threads=1 exactly."""
    net = formation_template("24").on(GRAPHS[graph])
    lib = ph.load_network(net, cache_dir=cache)
    P = lib.block_plan
    assert 0 < P.p1 < P.p2 < P.dim.size, (graph, P.p1, P.p2)  # split, with a separator
    assert P.dim.size - P.p2 <= max(2, P.dim.size // 20)
    p = net.run_vector(net.param_vector(_params(net)), np.zeros(0))
    t = np.linspace(0.0, 4.0, 41)
    one, st1, s1 = lib.integrate_bdf(t, _x0(net), p, 1e-6, 1e-9, threads=1)
    two, st2, s2 = lib.integrate_bdf(t, _x0(net), p, 1e-6, 1e-9, threads=2)
    assert st1 == st2 == 0
    assert s1 == s2 and s1["steps"] > 20
    assert np.array_equal(one, two)


def test_heterogeneous_network_on_two_threads_through_simulate(cache):
    """Two node types, three edge types (one without states), per-element parameters on a
    ring: ph.simulate with CBDF(threads=2) equals threads=1 to the bit, and a library built
    without PHSYM_THREADS (plain SIMULATION_FLAGS: the embedded build, one thread doing both
    halves) gives the same bits too."""
    net, vals = _mixed(ph.Graph.ring(24))
    x0 = _x0(net, 5)
    t = np.linspace(0.0, 2.0, 21)
    runs = [
        ph.simulate(net, x0, t, params=vals, integrator=ph.CBDF(1e-7, 1e-10, cache, threads=th))
        for th in (1, 2)
    ]
    assert np.array_equal(runs[0].x, runs[1].x)
    assert runs[0].stats["steps"] == runs[1].stats["steps"] > 10
    plain = ph.load_network(net, cache_dir=cache, flags=ph.SIMULATION_FLAGS)
    assert "-DPHSYM_THREADS" not in ph.SIMULATION_FLAGS
    pv = net.run_vector(net.param_vector(vals), np.zeros(0))
    traj, st, _ = plain.integrate_bdf(t, x0, pv, 1e-7, 1e-10, threads=2)
    assert st == 0 and np.array_equal(traj, runs[0].x)


def test_a_graph_without_a_small_separator_is_not_split_and_still_runs_on_two_threads(cache):
    """A small world has no small separator: no split (the whole plan is one part, the
    second thread takes only the vector and RHS halves), the same bits on two threads."""
    G = ph.Graph.from_networkx(nx.connected_watts_strogatz_graph(60, 6, 0.5, seed=2))
    net = formation_template("24").on(G)
    lib = ph.load_network(net, cache_dir=cache)
    P = lib.block_plan
    assert P.p1 == P.p2 == P.dim.size and P.nside == 0 and P.dq.size == 0
    p = net.run_vector(net.param_vector(_params(net)), np.zeros(0))
    a = lib.integrate_bdf([0.0, 1.0, 2.0], _x0(net), p, threads=1)
    b = lib.integrate_bdf([0.0, 1.0, 2.0], _x0(net), p, threads=2)
    assert a[1] == b[1] == 0 and np.array_equal(a[0], b[0])


def test_split_plan_of_a_tree_cuts_at_one_vertex_without_fill():
    """A tree is cut at its weighted centroid: a separator of one vertex (the last position),
    two non-empty parts, and no fill (leaves first within each part)."""
    from test_incomplete_plan import _pattern

    from phsym._blockplan import block_plan

    G = nx.convert_node_labels_to_integers(nx.random_labeled_tree(400, seed=12))
    P = block_plan(*_pattern(G))
    nv = P.dim.size
    assert P.p2 == nv - 1 and 0 < P.p1 < P.p2 and P.fill == 0
    # every pivot of a part has its later neighbours in its own part or the separator
    for k in range(nv):
        part = 0 if k < P.p1 else 1 if k < P.p2 else 2
        for q in range(P.nptr[k], P.nptr[k + 1]):
            j = int(P.npos[q])
            assert j >= P.p2 or (0 if j < P.p1 else 1) == part


def test_the_c_refuses_a_plan_whose_parts_meet(cache):
    """plan_fits checks the split: a plan whose first part is made one position longer (its
    last pivot then has a neighbour in the other part's region, or writes there) is refused
    with BAD_ARGUMENT before any factorisation, as is a wrong count of deferred entries."""
    net = formation_template("24").on(ph.Graph.ring(12))
    lib = ph.load_network(net, cache_dir=cache)
    good = lib._cplan
    mark = np.zeros(net.n, dtype=np.intc)
    ip = ctypes.POINTER(ctypes.c_int)

    def check(plan) -> int:
        return lib._fn["plan_check"](*lib._g(), ctypes.byref(plan), lib._work, mark.ctypes.data_as(ip))

    assert check(good) == 0
    for field, delta in (("p1", 1), ("p1", -1), ("p2", -1), ("ndq", -1), ("nside", 1)):
        bad = binding._CPlan.from_buffer_copy(good)
        setattr(bad, field, getattr(good, field) + delta)
        assert check(bad) != 0, field


def test_threads_must_be_one_or_two(cache):
    with pytest.raises(IntegratorError, match=r"c_bdf: threads must be 1 or 2, found 3"):
        ph.CBDF(threads=3)
    with pytest.raises(IntegratorError, match=r"threads must be 1 or 2, found True"):
        ph.CBDF(threads=True)
    net = formation_template("24").on(ph.Graph.ring(5))
    lib = ph.load_network(net, cache_dir=cache)
    p = net.run_vector(net.param_vector(_params(net)), np.zeros(0))
    with pytest.raises(ValueError, match=r"integrate_bdf: threads must be 1 or 2, found 0"):
        lib.integrate_bdf([0.0, 1.0], _x0(net), p, threads=0)


def test_a_split_that_passes_the_budget_falls_back_to_the_unsplit_exact_elimination(monkeypatch):
    """Review 20: on some graphs the split's order takes more Schur updates than plain minimum
    degree (a 30 x 30 grid: 200,876 against 185,929). With a budget between the two, the plan
    was made incomplete although an exact elimination within the budget exists (the plan before
    the split was exact there); the unsplit exact elimination must be tried first."""
    from test_incomplete_plan import _pattern

    from phsym import _blockplan

    G = nx.convert_node_labels_to_integers(nx.grid_2d_graph(30, 30))
    # minimum degree's orders only (nested dissection, since session 16, gives this grid's split
    # order fewer updates than the unsplit one: the premise is of minimum degree)
    monkeypatch.setattr(_blockplan, "_dissect", lambda adj, weight, group: None)
    split = _blockplan.block_plan(*_pattern(G))
    with monkeypatch.context() as m:
        m.setattr(_blockplan, "_split", lambda adj, weight: None)
        plain = _blockplan.block_plan(*_pattern(G))
    assert split.p1 < split.p2 and split.updates > plain.updates  # the case this test is about
    P = _blockplan.block_plan(*_pattern(G), max_updates=plain.updates)
    assert P.exact and P.updates == plain.updates and P.p1 == P.p2 == P.dim.size
