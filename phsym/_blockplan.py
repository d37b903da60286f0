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
from dataclasses import dataclass, field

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
    nvals : doubles of the C ``lu`` buffer: the factor values (``nfac``), the side region
        (``nside``), the packed offsets of ``dq`` (``dq.size``), then 4 bytes per block (the
        diagonal ones, then two per entry of ``npos``) for the bounding box of its nonzeros
    nfac : doubles of the factor values
    dest : where each Jacobian entry goes in the factor values
    blocks, fill : off-diagonal block pairs of the Jacobian's pattern, and pairs added by fill
    exact : the factors are those of the whole matrix; False if the elimination needed more Schur
        updates than ``max_updates``, and the plan was made again as an incomplete block LU (fill
        only from the pivots of the lowest kind, none if all are of one kind; the updates outside
        that pattern dropped), which only a Newton iteration that tests its own convergence may use
    updates : the block Schur updates of one factorisation (``ut.size``)
    p1, p2 : the split of the positions into two parts and their separator, ``[0, p1)``,
        ``[p1, p2)`` and ``[p2, nv)`` (``p1 = p2 = nv``: no split). A pivot of one part has
        later neighbours only in its own part and the separator, so the two parts are
        factorised and solved independently (by two threads, or one after the other with the
        same arithmetic): the second part's Schur updates of separator blocks go to a side
        region of ``nside`` doubles after the factor values (``ut`` points there), added to
        the separator's blocks once both parts are done
    dq, dk : the neighbour entries (indices of ``npos``) of second-part pivots that lie in
        the separator, and their pivots' positions: the forward solve subtracts their terms
        from the separator's right-hand side after both parts (their packed offsets are kept
        as ``dq.size`` doubles after the side region)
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
    p1: int = 0
    p2: int = 0
    nside: int = 0
    dq: np.ndarray = field(default_factory=lambda: np.zeros(0, dtype=CLONG))
    dk: np.ndarray = field(default_factory=lambda: np.zeros(0, dtype=CLONG))


def _adjacency(nv: int, pairs: tuple[list[int], list[int]]) -> list[set[int]]:
    adj: list[set[int]] = [set() for _ in range(nv)]
    for a, b in zip(*pairs, strict=True):
        adj[a].add(b)
        adj[b].add(a)
    return adj


def _bfs(adj: list[set[int]], start: int) -> list[int]:
    """Breadth-first levels from ``start`` (-1: not reached)."""
    level = [-1] * len(adj)
    level[start] = 0
    front = [start]
    while front:
        nxt = []
        for v in front:
            for u in adj[v]:
                if level[u] < 0:
                    level[u] = level[v] + 1
                    nxt.append(u)
        front = nxt
    return level


def _split(adj: list[set[int]], weight: list[int]) -> list[int] | None:
    """Two parts and a separator of a connected block graph (group 0, 1, 2 per vertex), or
    None where no small separator is found. A tree is cut at its centroid (one vertex: the
    parts' elimination takes no fill); another graph at the breadth-first level, from a
    pseudo-peripheral vertex, of fewest vertices among those that leave 35-65 % of the
    states on either side (a ring: two opposite vertices, a grid: a diagonal). Kept only if
    the separator has at most 5 % of the vertices (at least 1 or 2 allowed)."""
    nv = len(adj)
    if nv < 3:
        return None
    level = _bfs(adj, 0)
    if min(level) < 0:  # not connected
        return None
    total = sum(weight)
    n_links = sum(len(a) for a in adj) // 2
    if n_links == nv - 1:  # a tree: its weighted centroid
        parent, seen, order = [-1] * nv, [False] * nv, []
        stack, seen[0] = [0], True
        while stack:
            v = stack.pop()
            order.append(v)
            for u in adj[v]:
                if not seen[u]:
                    seen[u], parent[u] = True, v
                    stack.append(u)
        sub = list(weight)
        for v in reversed(order):
            if parent[v] >= 0:
                sub[parent[v]] += sub[v]
        best, cen = total + 1, 0
        for v in range(nv):
            worst = max([total - sub[v]] + [sub[u] for u in adj[v] if u != parent[v]])
            if worst < best:
                best, cen = worst, v
        if len(adj[cen]) < 2:
            return None
        group = [2] * nv
        load = [0, 0]
        comps = []
        for u in adj[cen]:  # the components of the tree without the centroid
            comp, stack = [u], [u]
            seen_c = {cen, u}
            while stack:
                v = stack.pop()
                for w in adj[v]:
                    if w not in seen_c:
                        seen_c.add(w)
                        comp.append(w)
                        stack.append(w)
            comps.append((sum(weight[v] for v in comp), min(comp), comp))
        for wsum, _, comp in sorted(comps, key=lambda c: (-c[0], c[1])):
            part = 0 if load[0] <= load[1] else 1
            load[part] += wsum
            for v in comp:
                group[v] = part
        return group if load[0] and load[1] else None
    for _ in range(2):  # a pseudo-peripheral start: the farthest vertex of a farthest one
        far = max(range(nv), key=lambda v: (level[v], -v))
        level = _bfs(adj, far)
    depth = max(level) + 1
    lw, lc = [0] * depth, [0] * depth
    for v in range(nv):
        lw[level[v]] += weight[v]
        lc[level[v]] += 1
    best_l = -1
    best_key: tuple[int, int] | None = None
    below = 0
    for lv in range(depth):
        above = total - below - lw[lv]
        if below >= 0.35 * total and above >= 0.35 * total:
            key = (lc[lv], abs(below - above))
            if best_key is None or key < best_key:
                best_l, best_key = lv, key
        below += lw[lv]
    if best_l < 0 or lc[best_l] > max(2, nv // 20):
        return None
    return [0 if level[v] < best_l else 1 if level[v] > best_l else 2 for v in range(nv)]


# nested dissection stops at parts of this many vertices (minimum degree orders them)
_ND_LEAF = 64


def _dissect(adj: list[set[int]], weight: list[int], group: list[int] | None) -> list[int]:
    """A nested dissection of the block graph (George 1973): each part is cut at the
    breadth-first level, from a pseudo-peripheral vertex, of fewest vertices among those that
    leave 30-70 % of its states on either side, its two sides ordered first (recursively), the
    level last; a part of at most ``_ND_LEAF`` vertices, or without such a level, is left
    whole. Returns the priority of every vertex for ``_eliminate`` (minimum degree within
    each part or level). With ``group`` (``_split``'s two parts and separator) the two parts are
    dissected each and the separator comes last, so that the split still holds. On a 2-D grid
    this cuts minimum degree's Schur updates (100 x 100 nodes: 8.3 million against 14.0)."""
    nv = len(adj)
    prio = [0] * nv
    mark = [-1] * nv
    count = 0
    token = 0

    def bfs(start: int, tok: int) -> dict[int, int]:
        lev = {start: 0}
        front = [start]
        d = 0
        while front:
            d += 1
            nxt = []
            for v in front:
                for u in adj[v]:
                    if mark[u] == tok and u not in lev:
                        lev[u] = d
                        nxt.append(u)
            front = nxt
        return lev

    def rec(vs: list[int]) -> None:
        nonlocal count, token
        stack: list[tuple[list[int], bool]] = [(vs, False)]
        while stack:
            part, done = stack.pop()
            if done or len(part) <= _ND_LEAF:
                for v in part:
                    prio[v] = count
                count += 1
                continue
            token += 1
            tok = token
            for v in part:
                mark[v] = tok
            lev = bfs(part[0], tok)
            if len(lev) < len(part):  # not connected: its first component, then the rest
                rest = [v for v in part if v not in lev]
                stack.append((rest, False))
                stack.append((list(lev), False))
                continue
            for _ in range(2):  # a pseudo-peripheral start: the farthest vertex of a farthest one
                far = max(lev, key=lambda v: (lev[v], -v))
                lev = bfs(far, tok)
            depth = max(lev.values()) + 1
            lw, lc = [0] * depth, [0] * depth
            for v, lv in lev.items():
                lw[lv] += weight[v]
                lc[lv] += 1
            total, below, best, best_key = sum(lw), 0, -1, None
            for lv in range(depth):
                above = total - below - lw[lv]
                if below >= 0.3 * total and above >= 0.3 * total:
                    key = (lc[lv], abs(below - above))
                    if best_key is None or key < best_key:
                        best, best_key = lv, key
                below += lw[lv]
            if best < 0:
                stack.append((part, True))
                continue
            # popped last to first: the low side, the high side, then the level
            stack.append(([v for v in part if lev[v] == best], True))
            stack.append(([v for v in part if lev[v] > best], False))
            stack.append(([v for v in part if lev[v] < best], False))

    if group is None:
        rec(list(range(nv)))
    else:
        rec([v for v in range(nv) if group[v] == 0])
        rec([v for v in range(nv) if group[v] == 1])
        for v in range(nv):
            if group[v] == 2:
                prio[v] = count
    return prio


def _eliminate(
    nv: int,
    pairs: tuple[list[int], list[int]],
    kd: list[int],
    max_updates: int | None,
    fill_from: frozenset[int] | None,
    group: list[int] | None = None,
    adj: list[set[int]] | None = None,
    priority: list[int] | None = None,
) -> tuple[list[int] | None, list[list[int]] | None, int, int]:
    """Minimum-degree elimination of the block graph with the off-diagonal ``pairs`` (each
    direction): (order, later neighbours per position, fill pairs, Schur updates). ``fill_from``:
    only the pivots of those kinds add fill (``None``: every pivot; empty: none). ``group``
    (0, 1, 2 per vertex, from ``_split``): the vertices of group 0 first, then 1, then 2, each
    by minimum degree. ``priority`` (from ``_dissect``, ascending with ``group``): the vertices
    by priority first, then by minimum degree (``group`` only keeps its tie-break). ``adj``: the
    adjacency of ``pairs`` (``_adjacency``) if already made, which the elimination consumes.
    ``(None, None, fill, updates)`` as soon as the updates pass ``max_updates``."""
    if adj is None:
        adj = _adjacency(nv, pairs)
    grp = priority if priority is not None else group if group is not None else [0] * nv
    # ties of degree and kind go to the vertex farther from the separator: a part's path (an
    # arc of a ring between the two separator vertices) is then eliminated from its middle
    # outwards, so that only its two ends gain the separator as a neighbour (from one end
    # onwards, every pivot would: a serial term of the solve per pivot)
    far = [0] * nv
    if group is not None:
        front = [v for v in range(nv) if group[v] == 2]
        seen = [group[v] == 2 for v in range(nv)]
        dist = 0
        while front:
            dist += 1
            nxt = []
            for v in front:
                for u in adj[v]:
                    if not seen[u]:
                        seen[u] = True
                        far[u] = -dist
                        nxt.append(u)
            front = nxt
    # minimum degree counted in blocks, with lazy heap entries. (Counted in states, a ring's
    # 5-state nodes would go before its 4-state edges: 16 % fewer factor values, but without
    # pivoting across blocks the solve lost 3 digits at c = 10 on the formation ring.)
    sdeg = [len(adj[v]) for v in range(nv)]
    heap = [(grp[v], sdeg[v], kd[v], far[v], v) for v in range(nv)]
    heapq.heapify(heap)
    done = [False] * nv
    order: list[int] = []
    later: list[list[int]] = []
    fill = updates = 0
    while heap:
        _, deg, _, _, v = heapq.heappop(heap)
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
            heapq.heappush(heap, (grp[u], sdeg[u], kd[u], far[u], u))
        adj[v] = set()
    return order, later, fill // 2, updates


@dataclass(frozen=True, eq=False)
class _Layout:
    """The storage of an elimination (arrays indexed by position ``k`` and neighbour entry
    ``q``; see :class:`BlockPlan`)."""

    doff: np.ndarray
    nptr: np.ndarray
    npos: np.ndarray
    loff: np.ndarray
    uoff: np.ndarray
    uptr: np.ndarray
    ua: np.ndarray
    ub: np.ndarray
    ut: np.ndarray
    dq: np.ndarray
    dk: np.ndarray
    nfac: int
    nside: int
    ekey: np.ndarray  # k * nv + npos per entry (ascending)

    def lookup(self, a: np.ndarray, b: np.ndarray) -> np.ndarray:
        """The offset of the block of positions (a, b) in the factor values (:func:`_lookup`)."""
        return _lookup(self.doff, self.loff, self.uoff, self.ekey, a, b)


def _lookup(doff, loff, uoff, ekey, a, b) -> np.ndarray:
    """The offset of the block of positions (a, b) in the factor values, -1 where it is not
    stored: a diagonal block, (k, neighbour) of k = a < b, or (neighbour, k) of k = b < a."""
    nv = doff.size
    a, b = np.asarray(a, dtype=np.int64), np.asarray(b, dtype=np.int64)
    out = np.full(a.shape, -1, dtype=np.int64)
    if ekey.size:
        key = np.minimum(a, b) * nv + np.maximum(a, b)
        at = np.minimum(np.searchsorted(ekey, key), ekey.size - 1)
        out = np.where(ekey[at] == key, np.where(a < b, uoff[at], loff[at]), -1)
    return np.where(a == b, doff[a], out)


# nested dissection is tried where minimum degree takes more Schur updates than this per vertex
# (a ring or a tree: 4-7; a 30 x 30 grid: 76, a 100 x 100 grid: 470)
_ND_FROM = 50
# solves per factorisation in the cost of an order (c_bdf on a 100 x 100 grid: 447 and 9)
_SOLVES = 50


def _cost(elim: tuple) -> int:
    """The work of an elimination: its Schur updates (the factorisation) and, ``_SOLVES`` times,
    its off-diagonal blocks (each solve multiplies by every one twice)."""
    return elim[3] + _SOLVES * sum(len(nb) for nb in elim[1])


# the Schur updates are listed this many at a time (bounds the scratch memory at about 50 bytes each)
_CHUNK = 1 << 16


def _assemble(pos: np.ndarray, dpos: np.ndarray, later: list[list[int]], p1: int, p2: int) -> _Layout:
    """The storage of an elimination: per position ``k`` (block size ``dpos[k]``) its diagonal
    block, then ``(j, k)`` and ``(k, j)`` for every later neighbour ``j`` in the order of
    positions; the Schur updates of every pivot, ``(a, k) X(k, b)`` for every pair of its
    neighbours (``a`` outer, ``b`` inner), into the stored block ``(a, b)`` (a pair not stored,
    only in an incomplete plan, is dropped); for a split plan the second part's updates of
    separator blocks redirected to the side region, and its separator entries (``dq``, ``dk``).
    ``pos``: the position of each vertex; ``later[k]``: the later neighbours of position k
    (vertices)."""
    nv = dpos.size
    m = np.fromiter((len(nb) for nb in later), dtype=np.int64, count=nv)
    nq = int(m.sum())
    kpos = np.repeat(np.arange(nv, dtype=np.int64), m)
    npos = pos[np.fromiter((w for nb in later for w in nb), dtype=np.int64, count=nq)]
    srt = np.lexsort((npos, kpos))  # by position, then neighbour position
    npos = npos[srt]
    nptr = np.zeros(nv + 1, dtype=np.int64)
    nptr[1:] = np.cumsum(m)
    dk_q, dw_q = dpos[kpos], dpos[npos]
    ent = 2 * dk_q * dw_q
    size = dpos * dpos + np.bincount(kpos, weights=ent, minlength=nv).astype(np.int64)
    doff = np.zeros(nv, dtype=np.int64)
    if nv:
        doff[1:] = np.cumsum(size)[:-1]
    nfac = int(size.sum())
    excl = np.cumsum(ent) - ent  # the entries' sizes before each, from the start of its position
    within = excl - excl[nptr[kpos]] if nq else excl
    loff = doff[kpos] + dk_q * dk_q + within
    uoff = loff + dw_q * dk_q
    ekey = kpos * nv + npos
    sbase = int(doff[p2]) if p2 < nv else nfac  # the separator's factor values: [sbase, nfac)
    nside = nfac - sbase if p2 > p1 else 0
    # the updates, position by position, a chunk of about _CHUNK at a time (small arrays that
    # stay in cache: fresh large ones cost page faults), written into the plan's own arrays
    cnt = m * m
    cum = np.cumsum(cnt)
    total = int(cum[-1]) if nv else 0
    ua, ub, ut = (np.empty(total, dtype=CLONG) for _ in range(3))
    uptr = np.zeros(nv + 1, dtype=np.int64)
    k0 = w = 0
    while k0 < nv:
        k1 = max(int(np.searchsorted(cum, (cum[k0 - 1] if k0 else 0) + _CHUNK, side="right")), k0 + 1)
        # per entry q of these positions (the neighbour a), a run over its position's entries (b)
        q = np.arange(nptr[k0], nptr[k1], dtype=np.int64)
        run = m[kpos[q]]
        ia = np.repeat(q, run)
        ib = np.arange(ia.size, dtype=np.int64) - np.repeat(np.cumsum(run) - run - nptr[kpos[q]], run)
        kk = kpos[ia]
        t = _lookup(doff, loff, uoff, ekey, npos[ia], npos[ib])
        keep = t >= 0
        if not keep.all():  # an incomplete plan: the blocks it does not keep
            kk, ia, ib, t = kk[keep], ia[keep], ib[keep], t[keep]
        if p2 > p1:  # the second part's updates of separator blocks: to the side region
            t = np.where((kk >= p1) & (kk < p2) & (t >= sbase), nfac + t - sbase, t)
        uptr[k0 + 1 : k1 + 1] = w + np.cumsum(np.bincount(kk - k0, minlength=k1 - k0))
        ua[w : w + t.size], ub[w : w + t.size], ut[w : w + t.size] = ia, ib, t
        w += t.size
        k0 = k1
    if w < total:
        ua, ub, ut = ua[:w].copy(), ub[:w].copy(), ut[:w].copy()
    sep = np.flatnonzero((kpos >= p1) & (kpos < p2) & (npos >= p2)) if p2 > p1 else np.zeros(0, np.int64)
    return _Layout(doff, nptr, npos, loff, uoff, uptr, ua, ub, ut, sep, kpos[sep], nfac, nside, ekey)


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
    A path of three scalar vertices, 0 - 1 - 2, cut at its centroid: the parts are its two
    ends, eliminated first, and the separator, vertex 1, comes last (no fill):

    >>> import numpy as np
    >>> r, c = np.array([0, 1, 1, 2, 0, 1, 2]), np.array([1, 0, 2, 1, 0, 1, 2])
    >>> plan = block_plan(np.ones(3, int), np.arange(3), np.zeros(3, int), r, c)
    >>> plan.order.tolist(), plan.fill, plan.blocks, (plan.p1, plan.p2)
    ([0, 2, 1], 0, 2, (1, 2))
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
    adj = _adjacency(nv, pairs)  # made once for the split and the first elimination (which consumes it)
    weight = [int(v) for v in d]
    group = _split(adj, weight)
    # a tree, if connected (whose minimum degree takes no fill); a disconnected graph of as many
    # links only skips nested dissection
    tree = len(pairs[0]) // 2 == nv - 1
    order, later, fill, updates = _eliminate(
        nv, pairs, kinds_l, max_updates, fill_from=None, group=group, adj=adj
    )
    prio = (
        None
        if tree or not (order is None or updates > _ND_FROM * nv)
        else _dissect(_adjacency(nv, pairs), weight, group)
    )
    if prio is not None:
        # a graph that fills in (a grid, a mesh): nested dissection, kept if it costs less
        nd = _eliminate(nv, pairs, kinds_l, max_updates, fill_from=None, group=group, priority=prio)
        if nd[0] is not None and (order is None or _cost(nd) < _cost((order, later, fill, updates))):
            order, later, fill, updates = nd
    if order is None and group is not None:
        # the split's order can take more updates than plain minimum degree (a 30 x 30 grid:
        # 8 % more): past the budget, the unsplit exact elimination is tried before an
        # incomplete one (each attempt stops at the budget)
        group = None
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
        group = None
    assert order is not None and later is not None
    if group is None:
        p1 = p2 = nv
    else:
        p1 = sum(1 for g in group if g == 0)
        p2 = p1 + sum(1 for g in group if g == 1)
    pos = np.empty(nv, dtype=np.int64)
    pos[np.asarray(order, dtype=np.int64)] = np.arange(nv)
    lay = _assemble(pos, d[np.asarray(order, dtype=np.int64)], later, p1, p2)
    # every Jacobian entry's place: block offset + local row + local column * block rows (every
    # pair of the pattern is stored: a diagonal block, or a neighbour's, which elimination keeps)
    bo = lay.lookup(pos[ukeys // nv], pos[ukeys % nv])
    if np.any(bo < 0):  # (every pair of the pattern is stored: a plan that breaks this is wrong)
        raise AssertionError("block_plan: a block of the pattern has no place in the factor values")
    dest = bo[inv.reshape(-1)] + (rows - so[rv]) + (cols - so[cv]) * d[rv]
    off, nside = lay.nfac, lay.nside
    ordv = np.asarray(order, dtype=np.int64)

    def c(a) -> np.ndarray:
        if isinstance(a, np.ndarray) and a.dtype == CLONG and a.flags.c_contiguous and a.base is None:
            out = a  # made here, for the plan only (the updates' arrays: no copy of 100s of MB)
        else:
            out = np.array(np.asarray(a, dtype=np.int64), dtype=CLONG, order="C")  # a copy of its own
        out.flags.writeable = False  # shared by every binding of the graph (the plan cache)
        return out

    return BlockPlan(
        order=c(has[ordv]),
        dim=c(d[ordv]),
        soff=c(so[ordv]),
        doff=c(lay.doff),
        nptr=c(lay.nptr),
        npos=c(lay.npos),
        loff=c(lay.loff),
        uoff=c(lay.uoff),
        uptr=c(lay.uptr),
        ua=c(lay.ua),
        ub=c(lay.ub),
        ut=c(lay.ut),
        nvals=off + nside + lay.dq.size + (4 * (nv + 2 * lay.npos.size) + 7) // 8,
        dest=c(dest),
        blocks=blocks,
        fill=fill,
        nfac=off,
        exact=exact,
        updates=lay.ut.size,
        p1=p1,
        p2=p2,
        nside=nside,
        dq=c(lay.dq),
        dk=c(lay.dk),
    )
