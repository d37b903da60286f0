"""Graphs as incidence matrices (convention: +1 at an edge's head, -1 at its tail)."""

from __future__ import annotations

from typing import Any

import numpy as np
import sympy as sp

from . import _sym
from .errors import GraphError

__all__ = ["incidence_matrix", "is_connected", "line_incidence", "ring_incidence"]


def line_incidence(n: int) -> sp.ImmutableMatrix:
    """Incidence matrix of the path 1 -> 2 -> ... -> n (edge j goes from node j to j+1).

    Examples
    --------
    >>> line_incidence(3)
    Matrix([
    [-1,  0],
    [ 1, -1],
    [ 0,  1]])
    """
    _check_count(n, 2)
    B = sp.zeros(n, n - 1)
    for j in range(n - 1):
        B[j, j], B[j + 1, j] = -1, 1
    return sp.ImmutableMatrix(B)


def ring_incidence(n: int) -> sp.ImmutableMatrix:
    """Incidence matrix of the ring 1 -> 2 -> ... -> n -> 1 (edge n goes from n to 1).

    Examples
    --------
    >>> ring_incidence(3)
    Matrix([
    [-1,  0,  1],
    [ 1, -1,  0],
    [ 0,  1, -1]])
    """
    _check_count(n, 3)
    B = sp.zeros(n, n)
    for j in range(n):
        B[j, j], B[(j + 1) % n, j] = -1, 1
    return sp.ImmutableMatrix(B)


def _check_count(n: Any, least: int) -> None:
    if not isinstance(n, (int, np.integer)) or isinstance(n, bool) or n < least:
        raise GraphError(f"number of nodes must be an integer >= {least}, found {n!r}")


def incidence_matrix(graph: Any) -> sp.ImmutableMatrix:
    """Validated incidence matrix from a matrix or a networkx graph.

    Every column must have exactly one +1 (head) and one -1 (tail), all else 0. A networkx
    ``DiGraph`` gives edges tail -> head; an undirected graph orients edge (u, v) as u -> v.
    Nodes are ordered as ``list(graph.nodes)``, edges as ``list(graph.edges)``.

    Raises
    ------
    GraphError
        Naming every column that is not a valid edge.
    """
    if hasattr(graph, "nodes") and hasattr(graph, "edges") and not isinstance(graph, sp.MatrixBase):
        nodes = list(graph.nodes)
        pos = {v: i for i, v in enumerate(nodes)}
        edges = list(graph.edges)
        if getattr(graph, "is_multigraph", lambda: False)():
            raise GraphError("multigraphs are not supported: give one edge per node pair")
        B = sp.zeros(len(nodes), len(edges))
        for j, e in enumerate(edges):
            u, v = e[0], e[1]
            if u == v:
                raise GraphError(f"edge {j + 1} ({u!r}, {v!r}) is a self-loop")
            B[pos[u], j], B[pos[v], j] = -1, 1
        return sp.ImmutableMatrix(B)
    problems: list[str] = []
    B = _sym.as_matrix(graph, "incidence", problems)
    if B is None:
        raise GraphError(problems)
    if B.rows < 1 or B.cols < 1:
        raise GraphError(f"incidence: expected at least one node and one edge, found shape {B.shape}")
    for j in range(B.cols):
        col = list(B[:, j])
        heads = sum(1 for e in col if e == 1)
        tails = sum(1 for e in col if e == -1)
        others = [e for e in col if e not in (0, 1, -1)]
        if heads != 1 or tails != 1 or others:
            problems.append(
                f"incidence column {j} (edge {j + 1}) has {heads} entries +1, {tails} entries -1"
                + (f" and entries {others}" if others else "")
                + "; expected exactly one +1 (head) and one -1 (tail), all others 0"
            )
    if problems:
        raise GraphError(problems, context="incidence matrix")
    return B


def is_connected(B: sp.MatrixBase) -> bool:
    """Whether the graph of incidence matrix ``B`` is connected."""
    pairs = []
    for j in range(B.cols):
        ends = [i for i in range(B.rows) if B[i, j] != 0]
        pairs.append((ends[0], ends[1]))
    return len(_sym.connected_components(B.rows, pairs)) == 1
