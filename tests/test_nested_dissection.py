"""The plan of the structured Newton solve on graphs that fill in (issue 14, a user's 100 x 100
grid: its first ``c_bdf`` call spent 35 s of 50 in ``block_plan``): nested dissection where
minimum degree takes many Schur updates, and the plan's storage and updates listed with numpy
(they were listed one by one in Python: 14 million updates on that grid).

What could go wrong: the listing could put an update in another block than the one it names, or
drop or reorder one (the factorisation would be wrong, and the solve with it); nested dissection
could break the split of the two threads' parts (a pivot of one part with a later neighbour in
the other), or be taken where it costs more. Checked against a direct listing (the loop the
numpy one replaced, kept here), against dense solves, and on one and two threads."""

from __future__ import annotations

import shutil

import networkx as nx
import numpy as np
import pytest
import sympy as sp

import phsym as ph
import phsym._blockplan as bp

pytestmark = pytest.mark.skipif(
    shutil.which("gcc") is None and shutil.which("cc") is None, reason="no C compiler on this machine"
)


def _pattern(G, rng=None):
    """Block layout and Jacobian pattern of a network on G: nodes of 2 states, edges of 1
    (with ``rng``: nodes of 1-3 states, edges of 0-2; an edge without states couples its two
    nodes directly)."""
    G = nx.convert_node_labels_to_integers(G)
    N, edges = G.number_of_nodes(), list(G.edges())
    dn = rng.integers(1, 4, N) if rng is not None else np.full(N, 2)
    de = rng.integers(0, 3, len(edges)) if rng is not None else np.full(len(edges), 1)
    dims = np.concatenate([dn, de]).astype(np.int64)
    offs = np.concatenate([[0], np.cumsum(dims)[:-1]]).astype(np.int64)
    kinds = np.array([1] * N + [0] * len(edges), dtype=np.int64)
    R, C = [], []

    def blk(a, b):
        for j in range(dims[b]):
            for i in range(dims[a]):
                R.append(offs[a] + i)
                C.append(offs[b] + j)

    for v in range(N):
        blk(v, v)
    for j, (h, t) in enumerate(edges):
        e = N + j
        blk(e, e)
        if dims[e]:
            blk(e, h), blk(h, e), blk(e, t), blk(t, e)
        else:
            blk(h, t), blk(t, h)
    return dims, offs, kinds, np.array(R, dtype=np.int64), np.array(C, dtype=np.int64)


def _direct(pos, dpos, later, p1, p2):
    """The storage and updates listed one by one (block_plan's loop before the numpy listing)."""
    nv = dpos.size
    order = np.argsort(pos)
    boff, doff, nptr, npos, loff, uoff, off = {}, [], [0], [], [], [], 0
    nbs_of = []
    for k in range(nv):
        v, dk = order[k], int(dpos[k])
        doff.append(off)
        boff[(v, v)] = off
        off += dk * dk
        nbs = sorted(later[k], key=lambda w: pos[w])
        nbs_of.append(nbs)
        for w in nbs:
            dw = int(dpos[pos[w]])
            npos.append(int(pos[w]))
            loff.append(off)
            boff[(w, v)] = off
            off += dw * dk
            uoff.append(off)
            boff[(v, w)] = off
            off += dk * dw
        nptr.append(len(npos))
    sbase = doff[p2] if p2 < nv else off
    uptr, ua, ub, ut, dq, dkk = [0], [], [], [], [], []
    for k in range(nv):
        second = p1 <= k < p2
        for ia, wa in enumerate(nbs_of[k]):
            for ib, wb in enumerate(nbs_of[k]):
                t = boff.get((wa, wb))
                if t is None:
                    continue
                ua.append(nptr[k] + ia)
                ub.append(nptr[k] + ib)
                ut.append(off + t - sbase if second and t >= sbase else t)
        uptr.append(len(ut))
        if second:
            for q in range(nptr[k], nptr[k + 1]):
                if npos[q] >= p2:
                    dq.append(q)
                    dkk.append(k)
    return dict(
        doff=doff,
        nptr=nptr,
        npos=npos,
        loff=loff,
        uoff=uoff,
        uptr=uptr,
        ua=ua,
        ub=ub,
        ut=ut,
        dq=dq,
        dk=dkk,
        nfac=off,
    )


def _elimination(args, max_updates=None, incomplete=False, nd=False):
    dims, offs, kinds, R, C = args
    nv = dims.size
    vo = np.repeat(np.arange(nv), dims)
    a, b = vo[R], vo[C]
    keys = np.unique(a[a != b] * nv + b[a != b])
    pairs = ((keys // nv).tolist(), (keys % nv).tolist())
    adj = bp._adjacency(nv, pairs)
    group = None if incomplete else bp._split(adj, [int(x) for x in dims])
    prio = bp._dissect(adj, [int(x) for x in dims], group) if nd else None
    fill_from = frozenset((0,)) if incomplete else None
    order, later, _, _ = bp._eliminate(
        nv, pairs, kinds.tolist(), max_updates, fill_from, group=group, priority=prio
    )
    p1 = sum(g == 0 for g in group) if group else nv
    p2 = p1 + sum(g == 1 for g in group) if group else nv
    pos = np.empty(nv, dtype=np.int64)
    pos[np.asarray(order)] = np.arange(nv)
    return pos, dims[np.asarray(order)], later, p1, p2


CASES = {
    "ring": (nx.cycle_graph(40), {}),
    "tree": (nx.random_labeled_tree(60, seed=2), {}),
    "grid": (nx.grid_2d_graph(9, 9), {}),
    "grid, nested dissection": (nx.grid_2d_graph(9, 9), {"nd": True}),
    "random 3-regular, incomplete": (nx.random_regular_graph(3, 60, seed=3), {"incomplete": True}),
    "small world": (nx.connected_watts_strogatz_graph(50, 4, 0.3, seed=4), {}),
    "two components": (nx.disjoint_union(nx.cycle_graph(8), nx.path_graph(5)), {}),
}


@pytest.mark.parametrize("hetero", [False, True], ids=["uniform", "heterogeneous"])
@pytest.mark.parametrize("case", list(CASES))
def test_the_numpy_listing_equals_the_direct_one(case, hetero):
    """Every array of the storage and the Schur updates, to the entry, as the direct loop lists
    them: uniform blocks and blocks of 0-3 states, split and unsplit, exact and incomplete."""
    G, kw = CASES[case]
    args = _pattern(G, np.random.default_rng(7) if hetero else None)
    pos, dpos, later, p1, p2 = _elimination(args, **kw)
    want = _direct(pos, dpos, [list(nb) for nb in later], p1, p2)
    got = bp._assemble(pos, dpos, later, p1, p2)
    for name, w in want.items():
        g = getattr(got, name)
        assert np.array_equal(np.asarray(g), np.asarray(w)), (case, name)
    assert got.ut.size > 0


def test_the_listing_in_chunks_equals_one_pass(monkeypatch):
    """The updates are listed a chunk of positions at a time: chunks of one position each give
    the same arrays."""
    args = _pattern(nx.grid_2d_graph(7, 7))
    el = _elimination(args)
    one = bp._assemble(*el)
    monkeypatch.setattr(bp, "_CHUNK", 1)
    many = bp._assemble(*el)
    for name in ("uptr", "ua", "ub", "ut", "dq", "dk"):
        assert np.array_equal(getattr(one, name), getattr(many, name)), name


def test_nested_dissection_cuts_the_updates_of_a_grid_and_keeps_the_split():
    """A 40 x 40 grid: minimum degree takes more than _ND_FROM updates per vertex, so the plan
    is nested dissection's, with fewer updates (442,634 against 526,390; on a 100 x 100 grid
    8.3 million against 14.0) and fewer off-diagonal blocks, and the two parts
    of the split still meet only in the separator. A ring and a tree keep minimum degree's plan."""
    args = _pattern(nx.grid_2d_graph(40, 40))
    P = bp.block_plan(*args)
    md = _elimination(args)
    md_updates = sum(len(nb) ** 2 for nb in md[2])
    assert md_updates > bp._ND_FROM * args[0].size  # (the premise: minimum degree fills in)
    assert P.updates < 0.9 * md_updates
    assert P.npos.size < sum(len(nb) for nb in md[2])
    assert P.p1 < P.p2 < P.dim.size
    kpos = np.repeat(np.arange(P.dim.size), np.diff(P.nptr))
    first, second = kpos < P.p1, (kpos >= P.p1) & (kpos < P.p2)
    assert np.all((P.npos[first] < P.p1) | (P.npos[first] >= P.p2))
    assert np.all(P.npos[second] >= P.p1)
    for G in (nx.cycle_graph(300), nx.random_labeled_tree(300, seed=1)):
        a = _pattern(G)
        el = _elimination(a)
        assert np.array_equal(bp.block_plan(*a).npos, bp._assemble(*el).npos)


@pytest.fixture(scope="module")
def grid_net():
    q, p, z = sp.symbols("q p z", real=True)
    m, g0, c0, k, k3 = sp.symbols("m g0 c0 k k3", positive=True)
    cart = ph.PHSystem(
        "cart",
        (q, p),
        p**2 / (2 * m) + g0 * (1 - sp.cos(q)),
        J=[[0, 1], [-1, 0]],
        R=sp.diag(0, c0 * (1 + q**2)),
        ports={"force": [[0], [1]]},
        params=(m, g0, c0),
    )
    spring = ph.PHSystem(
        "hspring", (z,), k * z**2 / 2 + k3 * z**4 / 4, J=[[0]], ports={"in": [[1]]}, params=(k, k3)
    )
    net = ph.network(
        nx.grid_2d_graph(30, 30), nodes=cart, edges=spring, node_port="force", edge_port="in", shared=True
    )
    return net, {"m": 1.0, "g0": 2.0, "c0": 0.3, "k": 3.0, "k3": 0.5}


def test_a_grid_solves_as_dense_and_runs_the_same_on_two_threads(grid_net, tmp_path):
    """A user's 30 x 30 grid (carts and hardening springs, 2,640 states), on the nested
    dissection's plan: (I - c J) v = b as numpy's dense solve to 1e-10 relative, and c_bdf with
    the same bits on one and two threads, within 1e-6 of CVODES at rtol 1e-10."""
    net, pv = grid_net
    lib = ph.load_network(net, cache_dir=tmp_path)
    P = lib.block_plan
    md = _elimination(tuple([*lib.vertex_layout(), *lib.jacobian_pattern]))
    assert P.updates < sum(len(nb) ** 2 for nb in md[2])  # nested dissection's plan
    rng = np.random.default_rng(3)
    for c in (1e-3, 0.1, 10.0):
        x, b = rng.normal(size=net.n), rng.normal(size=net.n)
        J = lib.jacobian(x, pv).toarray()
        want = np.linalg.solve(np.eye(net.n) - c * J, b)
        assert np.abs(lib.newton_solve(x, pv, c, b) - want).max() <= 1e-10 * np.abs(want).max(), c
    x0 = rng.normal(size=net.n)
    t = [0.0, 1.0, 2.0]
    one = ph.simulate(net, x0, t, params=pv, integrator=ph.CBDF(1e-7, 1e-10, tmp_path))
    two = ph.simulate(net, x0, t, params=pv, integrator=ph.CBDF(1e-7, 1e-10, tmp_path, threads=2))
    assert np.array_equal(one.x, two.x)
    ref = ph.simulate(net, x0, t, params=pv, integrator=ph.Cvodes(1e-10, 1e-12))
    assert np.abs(one.x - ref.x).max() < 1e-6


@pytest.mark.parametrize(
    "dims", [[], [3], [2, 1, 4]], ids=["no vertex", "one vertex", "diagonal blocks only"]
)
def test_plans_without_neighbours(dims):
    """No vertex, one, or blocks without off-diagonal neighbours: the diagonal blocks end to end."""
    d = np.array(dims, dtype=np.int64)
    offs = np.concatenate([[0], np.cumsum(d)[:-1]]).astype(np.int64) if d.size else d
    rows = np.concatenate([np.repeat(np.arange(o, o + k), k) for o, k in zip(offs, d, strict=True)] or [[]])
    cols = np.concatenate([np.tile(np.arange(o, o + k), k) for o, k in zip(offs, d, strict=True)] or [[]])
    P = bp.block_plan(d, offs, np.ones(d.size, dtype=np.int64), rows.astype(np.int64), cols.astype(np.int64))
    assert P.npos.size == 0 and P.updates == 0 and P.nfac == int((d * d).sum())
    assert P.doff.tolist() == np.concatenate([[0], np.cumsum(d * d)[:-1]]).tolist()[: d.size]
