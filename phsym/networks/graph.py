"""The graph of a templated network as run-time data (:class:`Graph`)."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np
import sympy as sp

from ..errors import GraphError

__all__ = ["Graph"]


@dataclass(frozen=True)
class Graph:
    """A directed graph as run-time data: ``n_nodes`` and the 0-based ``head`` and ``tail``
    of every edge (incidence convention: +1 at the head, -1 at the tail).

    Examples
    --------
    >>> Graph.ring(3).tail, Graph.ring(3).head
    ((0, 1, 2), (1, 2, 0))
    """

    n_nodes: int
    head: tuple[int, ...]
    tail: tuple[int, ...]

    def __post_init__(self) -> None:
        n = self.n_nodes
        if not isinstance(n, (int, np.integer)) or isinstance(n, bool) or n < 1:
            raise GraphError(f"n_nodes must be a positive integer, found {n!r}")
        try:
            if isinstance(self.head, (str, bytes)) or isinstance(self.tail, (str, bytes)):
                raise TypeError
            ends = {"head": tuple(self.head), "tail": tuple(self.tail)}
        except TypeError:
            raise GraphError(
                f"head and tail must be sequences of node indices, found {type(self.head).__name__} and "
                f"{type(self.tail).__name__}"
            ) from None
        # node indices are integers: int(1.7) == 1 and int("1") == 1 would silently move an edge
        bad = [
            f"{side}[{j}] = {v!r} is not an integer node index"
            for side, seq in ends.items()
            for j, v in enumerate(seq)
            if not isinstance(v, (int, np.integer)) or isinstance(v, (bool, np.bool_))
        ]
        if bad:
            raise GraphError(bad[:10], context="graph")
        head = tuple(int(h) for h in ends["head"])
        tail = tuple(int(t) for t in ends["tail"])
        if len(head) != len(tail):
            raise GraphError(f"head has {len(head)} entries but tail has {len(tail)}")
        problems = [
            f"edge {j + 1} (tail {t}, head {h}): "
            + ("is a self-loop" if h == t else f"node indices must lie in 0..{n - 1}")
            for j, (h, t) in enumerate(zip(head, tail, strict=True))
            if h == t or not (0 <= h < n and 0 <= t < n)
        ]
        if problems:
            raise GraphError(problems, context="graph")
        object.__setattr__(self, "n_nodes", int(n))
        object.__setattr__(self, "head", head)
        object.__setattr__(self, "tail", tail)

    @property
    def n_edges(self) -> int:
        return len(self.head)

    @classmethod
    def ring(cls, n: int) -> Graph:
        """1 -> 2 -> ... -> n -> 1, as :func:`phsym.ring_incidence`."""
        if not isinstance(n, (int, np.integer)) or n < 3:
            raise GraphError(f"a ring needs an integer number of nodes >= 3, found {n!r}")
        return cls(int(n), tuple((j + 1) % n for j in range(n)), tuple(range(n)))

    @classmethod
    def line(cls, n: int) -> Graph:
        """1 -> 2 -> ... -> n, as :func:`phsym.line_incidence`."""
        if not isinstance(n, (int, np.integer)) or n < 2:
            raise GraphError(f"a line needs an integer number of nodes >= 2, found {n!r}")
        return cls(int(n), tuple(range(1, n)), tuple(range(n - 1)))

    @classmethod
    def from_incidence(cls, B: Any) -> Graph:
        """From a validated incidence matrix or networkx graph (see :func:`phsym.incidence_matrix`)."""
        from ..graphs import incidence_matrix

        if hasattr(B, "nodes") and hasattr(B, "edges") and not isinstance(B, sp.MatrixBase):
            return cls.from_networkx(B)
        M = incidence_matrix(B)
        head = [list(M[:, j]).index(1) for j in range(M.cols)]
        tail = [list(M[:, j]).index(-1) for j in range(M.cols)]
        return cls(M.rows, tuple(head), tuple(tail))

    @classmethod
    def from_networkx(cls, graph: Any) -> Graph:
        """From a networkx graph's edge list, in O(N + M): nodes in ``list(graph.nodes)``
        order, edges in ``list(graph.edges)`` order, each oriented tail -> head as listed (a
        ``DiGraph`` as it is directed), as :func:`phsym.incidence_matrix` orients them.

        Examples
        --------
        >>> import networkx as nx
        >>> g = Graph.from_networkx(nx.star_graph(3))
        >>> g.n_nodes, g.tail, g.head
        (4, (0, 0, 0), (1, 2, 3))
        """
        if getattr(graph, "is_multigraph", lambda: False)():
            raise GraphError("multigraphs are not supported: give one edge per node pair")
        pos = {v: i for i, v in enumerate(graph.nodes)}
        tail, head = [], []
        for j, e in enumerate(graph.edges):
            u, v = e[0], e[1]
            if u == v:
                raise GraphError(f"edge {j + 1} ({u!r}, {v!r}) is a self-loop")
            tail.append(pos[u])
            head.append(pos[v])
        return cls(len(pos), tuple(head), tuple(tail))

    def incidence(self) -> sp.ImmutableMatrix:
        """The incidence matrix (dense; for small graphs)."""
        B = sp.zeros(self.n_nodes, self.n_edges)
        for j, (h, t) in enumerate(zip(self.head, self.tail, strict=True)):
            B[h, j], B[t, j] = 1, -1
        return sp.ImmutableMatrix(B)
