"""The symbolic half of the exact structured Newton solve of a network: an elimination order
and the fill pattern of a block LU, computed once per graph (the numeric half is
``<pre>_block_factor`` / ``<pre>_block_solve`` in the generated C).

The vertices of the block graph are the nodes and edges with states; vertex ``v`` owns the
states ``offsets[v] .. offsets[v] + dims[v] - 1``, so block sizes may differ per vertex. Two
vertices are adjacent when the Jacobian couples them either way. The order is minimum degree
(counted in blocks; ties: the lower ``kind`` first, edges before nodes, then the lower index):
on a network this eliminates the edges first (the Schur complement onto the nodes) and leaves
before hubs, so a tree or a star gets no fill at all and a ring gets one row of fill blocks.
"""

from __future__ import annotations

import ctypes
import heapq
from array import array
from dataclasses import dataclass

import numpy as np

__all__ = ["BlockPlan", "block_plan"]

CLONG = np.dtype(f"i{ctypes.sizeof(ctypes.c_long)}")  # the C long of the generated code
BLOCK_MAX = 64  # the largest vertex block of the generated C (BLOCK_MAX in network.c.in)


@dataclass(frozen=True, eq=False)
class BlockPlan:
    """Elimination order and fill pattern (arrays as the C ``<pre>_block_plan`` reads them,
    indexed by elimination position ``k``; read-only, since one plan is shared by every binding
    of its graph and element types).

    Attributes
    ----------
    order : vertex at each position (node ``i``, or edge ``j`` as ``N + j``)
    dim, soff, doff : block size, state offset and diagonal-block offset per position
    nptr, npos, loff, uoff : later neighbours of each position (CSR), with the offsets of the
        blocks (neighbour, k) and (k, neighbour)
    uptr, ua, ub, ut : the Schur updates of each pivot (CSR): block ``ut -= (ua, k) inv(k, k)
        (k, ub)``, ``ua`` and ``ub`` indexing ``npos``
    nvals : doubles of the C ``lu`` buffer: the factor values (``nfac``), then 4 bytes per block
        (the diagonal ones, then two per entry of ``npos``) for the bounding box of its nonzeros
    nfac : doubles of the factor values
    dest : where each Jacobian entry goes in the factor values
    blocks, fill : off-diagonal block pairs of the Jacobian's pattern, and pairs added by fill
    exact : the factors are those of the whole matrix; False if the elimination needed more Schur
        updates than ``max_updates``, and the plan was made again as an incomplete block LU (fill
        only from the pivots of the lowest kind, none if all are of one kind; the updates outside
        that pattern dropped), which only a Newton iteration that tests its own convergence may use
    updates : the block Schur updates of one factorisation (``ut.size``)
    """

    order: np.ndarray
    dim: np.ndarray
    soff: np.ndarray
    doff: np.ndarray
    nptr: np.ndarray
    npos: np.ndarray
    loff: np.ndarray
    uoff: np.ndarray
    uptr: np.ndarray
    ua: np.ndarray
    ub: np.ndarray
    ut: np.ndarray
    nvals: int
    dest: np.ndarray
    blocks: int
    fill: int
    nfac: int
    exact: bool = True
    updates: int = 0


def _eliminate(
    nv: int,
    pairs: tuple[list[int], list[int]],
    kd: list[int],
    max_updates: int | None,
    fill_from: frozenset[int] | None,
) -> tuple[list[int] | None, list[list[int]] | None, int, int]:
    """Minimum-degree elimination of the block graph with the off-diagonal ``pairs`` (each
    direction): (order, later neighbours per position, fill pairs, Schur updates). ``fill_from``:
    only the pivots of those kinds add fill (``None``: every pivot; empty: none).
    ``(None, None, fill, updates)`` as soon as the updates pass ``max_updates``."""
    adj: list[set[int]] = [set() for _ in range(nv)]
    for a, b in zip(*pairs, strict=True):
        adj[a].add(b)
        adj[b].add(a)
    # minimum degree counted in blocks, with lazy heap entries. (Counted in states, a ring's
    # 5-state nodes would go before its 4-state edges: 16 % fewer factor values, but without
    # pivoting across blocks the solve lost 3 digits at c = 10 on the formation ring.)
    sdeg = [len(adj[v]) for v in range(nv)]
    heap = [(sdeg[v], kd[v], v) for v in range(nv)]
    heapq.heapify(heap)
    done = [False] * nv
    order: list[int] = []
    later: list[list[int]] = []
    fill = updates = 0
    while heap:
        deg, _, v = heapq.heappop(heap)
        if done[v] or deg != sdeg[v]:
            continue
        done[v] = True
        nb = adj[v]
        order.append(v)
        later.append(list(nb))
        updates += len(nb) ** 2
        if max_updates is not None and updates > max_updates:
            return None, None, fill // 2, updates
        grow = fill_from is None or kd[v] in fill_from
        for u in nb:
            au = adj[u]
            au.discard(v)
            new = [w for w in nb if w != u and w not in au] if grow else []
            au.update(new)
            sdeg[u] = len(au)
            fill += len(new)
            heapq.heappush(heap, (sdeg[u], kd[u], u))
        adj[v] = set()
    return order, later, fill // 2, updates


def block_plan(
    dims: np.ndarray,
    offsets: np.ndarray,
    kinds: np.ndarray,
    rows: np.ndarray,
    cols: np.ndarray,
    max_updates: int | None = None,
) -> BlockPlan:
    """The plan for a matrix whose entries ``(rows[e], cols[e])`` (state indices; duplicates
    allowed) lie in the blocks of vertices with ``dims`` states from ``offsets``.

    A graph without small separators (a random regular graph, a small world) fills in: its
    Schur updates grow like the cube of its size (3.7 million at 1,000 nodes of a random
    3-regular graph, 270 million at 4,000), which no memory holds at 10,000. With
    ``max_updates``, an elimination whose updates would pass that number is made again as an
    incomplete block LU (``exact=False``): fill only from the edges, none from the nodes.

    Examples
    --------
    A path of three scalar vertices, 0 - 1 - 2, eliminated from its ends (no fill):

    >>> import numpy as np
    >>> r, c = np.array([0, 1, 1, 2, 0, 1, 2]), np.array([1, 0, 2, 1, 0, 1, 2])
    >>> plan = block_plan(np.ones(3, int), np.arange(3), np.zeros(3, int), r, c)
    >>> plan.order.tolist(), plan.fill, plan.blocks
    ([0, 1, 2], 0, 2)
    """
    dims = np.asarray(dims, dtype=np.int64)
    offsets = np.asarray(offsets, dtype=np.int64)
    kinds = np.asarray(kinds, dtype=np.int64)
    rows = np.asarray(rows, dtype=np.int64)
    cols = np.asarray(cols, dtype=np.int64)
    big = np.flatnonzero(dims > BLOCK_MAX)
    if big.size:
        raise ValueError(
            f"block_plan: vertices {big[:5].tolist()} have {dims[big[:5]].tolist()} states; the "
            f"structured solve takes blocks of at most {BLOCK_MAX} (network.c.in BLOCK_MAX)"
        )
    has = np.flatnonzero(dims > 0)  # vertices without states take no part
    nv = has.size
    n = int((offsets + dims).max()) if dims.size else 0
    vertex_of = np.full(n, -1, dtype=np.int64)
    d = dims[has]
    so = offsets[has]
    kd = kinds[has]
    if nv:  # vertex i owns the states so[i] .. so[i] + d[i] - 1 (a later vertex wins an overlap)
        first = np.repeat(np.cumsum(d) - d, d)
        vertex_of[np.repeat(so, d) + np.arange(int(d.sum())) - first] = np.repeat(np.arange(nv), d)
    if rows.size and (rows.min() < 0 or cols.min() < 0 or rows.max() >= n or cols.max() >= n):
        raise ValueError(f"block_plan: pattern entries outside the {n} states")
    rv, cv = vertex_of[rows], vertex_of[cols]
    if np.any(rv < 0) or np.any(cv < 0):
        raise ValueError("block_plan: pattern entries in states that no vertex owns")
    # the block pair of every entry; the pattern comes block by block, so the runs of equal
    # pairs are found first and only those sorted (a sort of every entry took 0.2 s at N = 10,000)
    key = rv * nv + cv
    starts = np.flatnonzero(np.concatenate(([True], key[1:] != key[:-1]))) if key.size else key
    ukeys, rinv = np.unique(key[starts], return_inverse=True)
    inv = np.repeat(rinv.reshape(-1), np.diff(np.concatenate((starts, [key.size]))))
    off_keys = ukeys[ukeys // nv != ukeys % nv]
    pairs = ((off_keys // nv).tolist(), (off_keys % nv).tolist())
    lo, hi = np.minimum(off_keys // nv, off_keys % nv), np.maximum(off_keys // nv, off_keys % nv)
    blocks = int(np.unique(lo * nv + hi).size)  # adjacent pairs, either direction
    kinds_l = [int(k) for k in kd]
    order, later, fill, updates = _eliminate(nv, pairs, kinds_l, max_updates, fill_from=None)
    exact = order is not None
    if not exact:
        # an incomplete block LU: fill only from eliminating a vertex of the lower kind (the
        # edges: their Schur complement onto the nodes, the graph Laplacian's pattern, is
        # exact), none from the nodes; the updates outside the pattern are dropped. Vertices of
        # one kind only (edges without states: the nodes are coupled directly) take no fill at
        # all, a block ILU(0): their fill is the exact elimination's, which passed the budget
        lowest = min(kinds_l)
        grow = frozenset((lowest,)) if max(kinds_l) > lowest else frozenset()
        order, later, fill, updates = _eliminate(nv, pairs, kinds_l, None, fill_from=grow)
    assert order is not None and later is not None
    pos = np.empty(nv, dtype=np.int64)
    pos[np.asarray(order, dtype=np.int64)] = np.arange(nv)
    # storage: per pivot its diagonal block, then (j, k) and (k, j) for every later neighbour j
    boff: dict[tuple[int, int], int] = {}
    doff = np.zeros(nv, dtype=np.int64)
    nptr = np.zeros(nv + 1, dtype=np.int64)
    npos_l: list[int] = []
    loff_l: list[int] = []
    uoff_l: list[int] = []
    off = 0
    for k, v in enumerate(order):
        dk = int(d[v])
        doff[k] = off
        boff[(v, v)] = off
        off += dk * dk
        nbs = sorted(later[k], key=lambda w: pos[w])
        later[k] = nbs
        for w in nbs:
            dw = int(d[w])
            npos_l.append(int(pos[w]))
            loff_l.append(off)
            boff[(w, v)] = off
            off += dw * dk
            uoff_l.append(off)
            boff[(v, w)] = off
            off += dk * dw
        nptr[k + 1] = len(npos_l)
    uptr = np.zeros(nv + 1, dtype=np.int64)
    ua_l, ub_l, ut_l = array("q"), array("q"), array("q")  # 8 bytes an entry, not a Python int's 36
    for k in range(nv):
        base, nbs = int(nptr[k]), later[k]
        for ia, wa in enumerate(nbs):
            for ib, wb in enumerate(nbs):
                t = boff.get((wa, wb))
                if t is None:  # only in an incomplete plan: a fill block it does not keep
                    continue
                ua_l.append(base + ia)
                ub_l.append(base + ib)
                ut_l.append(t)
        uptr[k + 1] = len(ut_l)
    # every Jacobian entry's place: block offset + local row + local column * block rows (every
    # pair of the pattern is stored: a diagonal block, or a neighbour's, which elimination keeps)
    bkeys = np.fromiter((a * nv + b for a, b in boff), dtype=np.int64, count=len(boff))
    boffs = np.fromiter(boff.values(), dtype=np.int64, count=len(boff))
    srt = np.argsort(bkeys)
    at = np.searchsorted(bkeys[srt], ukeys)
    bo = boffs[srt][at]
    dest = bo[inv.reshape(-1)] + (rows - so[rv]) + (cols - so[cv]) * d[rv]
    ordv = np.asarray(order, dtype=np.int64)

    def c(a) -> np.ndarray:
        out = np.array(np.asarray(a, dtype=np.int64), dtype=CLONG, order="C")  # a copy of its own
        out.flags.writeable = False  # shared by every binding of the graph (the plan cache)
        return out

    return BlockPlan(
        order=c(has[ordv]),
        dim=c(d[ordv]),
        soff=c(so[ordv]),
        doff=c(doff),
        nptr=c(nptr),
        npos=c(npos_l),
        loff=c(loff_l),
        uoff=c(uoff_l),
        uptr=c(uptr),
        ua=c(ua_l),
        ub=c(ub_l),
        ut=c(ut_l),
        nvals=off + (4 * (nv + 2 * len(npos_l)) + 7) // 8,
        dest=c(dest),
        blocks=blocks,
        fill=fill,
        nfac=off,
        exact=exact,
        updates=len(ut_l),
    )
