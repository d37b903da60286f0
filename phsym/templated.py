"""Graph-templated networks: one kernel per node type and one per edge type, the topology as
run-time data.

A :class:`NetworkTemplate` declares what one agent (node) and one coupling (edge) do:

- node ``i``: ``x_i' = f_n(x_i, a_i, p)`` with the coupling input
  ``a_i = sum over edges j with head i of w_head(j) + sum over edges with tail i of w_tail(j)``,
  and the output ``y_i = h_n(x_i, p)`` that its edges see (no feed-through: ``h_n`` must not
  depend on ``a_i``);
- edge ``j`` from ``tail`` to ``head``: ``x_j' = f_e(x_j, y_head, y_tail, p)`` and the actions
  ``w_head(x_j, y_head, y_tail, p)``, ``w_tail(...)`` on its two nodes.

For a power-conserving ``(B kron I)`` interconnection ``w_tail = -w_head``. The total energy
is ``sum H_n(x_i) + sum H_e(x_j)``.

A :class:`Network` is a template on a :class:`Graph`. Its state is
``[x_node_1, ..., x_node_N, x_edge_1, ..., x_edge_M]``. Exports:

- :meth:`Network.assemble`: the unrolled symbolic :class:`~phsym.VectorField` (small N);
- :func:`network_casadi`: CasADi functions built with ``map`` over the kernels;
- :func:`generate_network_c` / :func:`load_network`: C99 whose size does not depend on N --
  the kernels, loops over the run-time edge list, the sparse Jacobian assembled from
  per-node / per-edge blocks, fixed-step RK4 / SDIRK3 / ROS34PW2 and an adaptive ROS34PW2,
  whose linear solves use the block lower-triangular part of the Jacobian (node blocks, edge
  blocks, edge <- node couplings): no N x N factorisation, no malloc.
"""

from __future__ import annotations

import ctypes
import shutil
import tempfile
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from functools import cached_property, lru_cache
from pathlib import Path
from types import MappingProxyType
from typing import Any

import casadi as ca
import numpy as np
import sympy as sp

from . import _sym
from .build import STRICT_FLAGS, compile_c, is_verified
from .casadi_export import ExportError, _tr, c_prefix, check_assumptions
from .cnames import c_comment
from .codegen import MAX_STEPS, _write_sources, check_steps
from .errors import GraphError, ModelError, PHSymTypeError
from .vector_field import VectorField

__all__ = [
    "CNetwork",
    "EdgeKernel",
    "Graph",
    "Network",
    "NetworkCasadi",
    "NetworkTemplate",
    "NodeKernel",
    "generate_network_c",
    "load_network",
    "network_casadi",
]


def _syms(values: Any, label: str, problems: list[str]) -> tuple[sp.Symbol, ...]:
    out = tuple(values)
    bad = [s for s in out if not isinstance(s, sp.Symbol) or s.is_real is not True]
    if bad:
        problems.append(f"{label}: {bad} must be real sympy Symbols")
    return out


def _column(values: Any, label: str, n: int | None, problems: list[str]) -> sp.ImmutableMatrix | None:
    if isinstance(values, (list, tuple)) and values and not isinstance(values[0], (list, tuple)):
        values = [[e] for e in values]
    M = _sym.as_matrix(values, label, problems)
    if M is None:
        return None
    if n == 0 and M.rows == 0:  # a stateless kernel
        return sp.ImmutableMatrix(sp.zeros(0, 1))
    if M.cols != 1 or (n is not None and M.rows != n):
        problems.append(f"{label}: expected ({n if n is not None else 'k'}, 1), found {M.shape}")
        return None
    return M


def _check_free(obj: Any, allowed: set, label: str, problems: list[str]) -> None:
    if obj is not None:
        extra = obj.free_symbols - allowed
        if extra:
            problems.append(f"{label}: symbols {_sym.names(extra)} are not allowed here")


@dataclass(frozen=True, eq=False)
class NodeKernel:
    """What one node does: ``x' = field(x, coupling, p)``, ``y = output(x, p)``, energy ``H(x, p)``."""

    states: tuple[sp.Symbol, ...]
    coupling: tuple[sp.Symbol, ...]
    field: Any
    output: Any
    hamiltonian: Any = 0


@dataclass(frozen=True, eq=False)
class EdgeKernel:
    """What one edge does: ``x' = field(x, y_head, y_tail, p)``, node actions ``to_head`` and
    ``to_tail`` (same arguments), energy ``H(x, p)``."""

    states: tuple[sp.Symbol, ...]
    head: tuple[sp.Symbol, ...]
    tail: tuple[sp.Symbol, ...]
    field: Any
    to_head: Any
    to_tail: Any
    hamiltonian: Any = 0


def _types(value: Any, cls: type, label: str) -> tuple[tuple[str, Any], ...]:
    """``((type name, kernel), ...)`` from one kernel (the type is named ``label``) or a
    mapping of type names to kernels."""
    if isinstance(value, cls):
        return ((label, value),)
    if isinstance(value, Mapping) and value:
        bad = [k for k, v in value.items() if not isinstance(k, str) or not k or not isinstance(v, cls)]
        if bad:
            raise PHSymTypeError(
                f"NetworkTemplate {label}: types {bad!r} must map non-empty names to {cls.__name__}s"
            )
        return tuple(value.items())
    raise PHSymTypeError(
        f"NetworkTemplate: {label} must be a {cls.__name__} or a non-empty mapping of type names to "
        f"{cls.__name__}s, found {type(value).__name__}"
    )


def _check_node(label: str, n: NodeKernel, P: set, problems: list[str]) -> NodeKernel:
    xs = _syms(n.states, f"{label}.states", problems)
    a = _syms(n.coupling, f"{label}.coupling", problems)
    fn = _column(n.field, f"{label}.field", len(xs), problems)
    hn = _column(n.output, f"{label}.output", None, problems)
    Hn = _sym.as_expr(n.hamiltonian, f"{label}.hamiltonian", problems)
    _check_free(fn, set(xs) | set(a) | P, f"{label}.field", problems)
    _check_free(hn, set(xs) | P, f"{label}.output (no feed-through from {label}.coupling)", problems)
    _check_free(Hn, set(xs) | P, f"{label}.hamiltonian", problems)
    return NodeKernel(xs, a, fn, hn, Hn if Hn is not None else sp.Integer(0))


def _check_edge(label: str, e: EdgeKernel, na: int | None, P: set, problems: list[str]) -> EdgeKernel:
    xe = _syms(e.states, f"{label}.states", problems)
    yh = _syms(e.head, f"{label}.head", problems)
    yt = _syms(e.tail, f"{label}.tail", problems)
    fe = _column(e.field, f"{label}.field", len(xe), problems)
    wh = _column(e.to_head, f"{label}.to_head", na, problems)
    wt = _column(e.to_tail, f"{label}.to_tail", na, problems)
    He = _sym.as_expr(e.hamiltonian, f"{label}.hamiltonian", problems)
    ein = set(xe) | set(yh) | set(yt) | P
    for name, obj in (("field", fe), ("to_head", wh), ("to_tail", wt)):
        _check_free(obj, ein, f"{label}.{name}", problems)
    _check_free(He, set(xe) | P, f"{label}.hamiltonian", problems)
    return EdgeKernel(xe, yh, yt, fe, wh, wt, He if He is not None else sp.Integer(0))


def _kernel_symbols(k: NodeKernel | EdgeKernel) -> set:
    out: set = set()
    for v in (k.field, getattr(k, "output", None), getattr(k, "to_head", None), getattr(k, "to_tail", None)):
        if v is not None:
            out |= v.free_symbols
    return out | sp.sympify(k.hamiltonian).free_symbols


@dataclass(frozen=True, eq=False)
class NetworkTemplate:
    """Node kernels, edge kernels and the shared parameters (run-time inputs).

    ``node`` and ``edge`` are one kernel each (every node, every edge the same type) or
    mappings from type names to kernels (a heterogeneous network: :meth:`on` then takes the
    type of every element). Node types may differ in their states and fields but share the
    port: the same number of coupling inputs and outputs; every edge type reads outputs of
    that size and returns actions of the coupling's size.

    ``shared``: the parameters with one value for the whole network (default: all of them).
    With ``shared`` given, every other parameter has one value per node (if node kernels use
    it) or per edge (if edge kernels use it), given as arrays at run time
    (:meth:`Network.param_vector`); nothing is regenerated or recompiled for new values.

    Examples
    --------
    Masses on the nodes, springs on the edges (a chain of oscillators):

    >>> import sympy as sp
    >>> q, p, a, yh, yt, z = sp.symbols("q p a yh yt z", real=True)
    >>> m, k = sp.symbols("m k", positive=True)
    >>> node = NodeKernel((q, p), (a,), [p / m, a], [p / m], hamiltonian=p**2 / (2 * m))
    >>> edge = EdgeKernel((z,), (yh,), (yt,), [yh - yt], [-k * z], [k * z], hamiltonian=k * z**2 / 2)
    >>> chain = NetworkTemplate("chain", node, edge, (m, k)).on(Graph.line(3))
    >>> chain.n
    8

    Two node types (a mass and a massless damper-driven node with one state):

    >>> c = sp.Symbol("c", positive=True)
    >>> light = NodeKernel((q,), (a,), [a / c], [q / c], hamiltonian=q**2 / (2 * c))
    >>> mixed = NetworkTemplate("mixed", {"heavy": node, "light": light}, edge, (m, k, c))
    >>> mixed.on(Graph.line(3), node_type=["heavy", "light", "heavy"]).n
    7
    """

    name: str
    node: NodeKernel | Mapping[str, NodeKernel]
    edge: EdgeKernel | Mapping[str, EdgeKernel]
    params: tuple[sp.Symbol, ...] = ()
    shared: tuple[sp.Symbol, ...] | None = None

    def __post_init__(self) -> None:
        if not isinstance(self.name, str) or not self.name:
            raise PHSymTypeError(f"NetworkTemplate name must be a non-empty string, found {self.name!r}")
        ntypes = _types(self.node, NodeKernel, "node")
        etypes = _types(self.edge, EdgeKernel, "edge")
        problems: list[str] = []
        params = _syms(self.params, "params", problems)
        P = set(params)
        single_n, single_e = isinstance(self.node, NodeKernel), isinstance(self.edge, EdgeKernel)

        def lab(kind: str, tname: str, single: bool) -> str:
            return kind if single else f"{kind} type {tname!r}"

        nodes = tuple((t, _check_node(lab("node", t, single_n), k, P, problems)) for t, k in ntypes)
        na = {t: len(k.coupling) for t, k in nodes}
        ny = {t: k.output.rows for t, k in nodes if k.output is not None}
        if len(set(na.values())) > 1 or len(set(ny.values())) > 1:
            problems.append(
                "node types must share one port: coupling inputs "
                + ", ".join(f"{t!r}: {v}" for t, v in na.items())
                + "; outputs "
                + ", ".join(f"{t!r}: {v}" for t, v in ny.items())
            )
        na0 = next(iter(na.values()))
        edges = tuple((t, _check_edge(lab("edge", t, single_e), k, na0, P, problems)) for t, k in etypes)
        ny0 = next(iter(ny.values()), None)
        if ny0 is not None:
            for t, k in edges:
                if len(k.head) != ny0 or len(k.tail) != ny0:
                    who = "node.output has" if single_n else "the node types' outputs have"
                    problems.append(
                        f"{who} {ny0} entries but {lab('edge', t, single_e)}.head has {len(k.head)} "
                        f"and .tail {len(k.tail)}"
                    )
        for tn, kn in nodes:
            for te, ke in edges:
                names = [s.name for s in (*params, *kn.states, *kn.coupling, *ke.states, *ke.head, *ke.tail)]
                dup = sorted({x for x in names if names.count(x) > 1})
                if dup:
                    both = (
                        ""
                        if single_n and single_e
                        else f" ({lab('node', tn, False)}, {lab('edge', te, False)})"
                    )
                    msg = f"symbols {dup} are declared twice{both}"
                    if msg not in problems:
                        problems.append(msg)
        shared = params if self.shared is None else self._shared(params, nodes, edges, problems)
        if problems:
            raise ModelError(problems, context=f"NetworkTemplate {self.name!r}")
        object.__setattr__(self, "params", params)
        object.__setattr__(self, "shared", shared)
        object.__setattr__(self, "node", nodes[0][1] if single_n else MappingProxyType(dict(nodes)))
        object.__setattr__(self, "edge", edges[0][1] if single_e else MappingProxyType(dict(edges)))

    def _shared(self, params, nodes, edges, problems: list[str]) -> tuple[sp.Symbol, ...]:
        """The shared parameters (in ``params`` order); the others must be used by node kernels
        only or by edge kernels only (they are then one value per node, or per edge)."""
        byname = {p.name: p for p in params}
        given = [byname.get(x, x) if isinstance(x, str) else x for x in self.shared]
        unknown = [x for x in given if x not in params]
        if unknown:
            problems.append(
                f"shared: {[getattr(x, 'name', x) for x in unknown]} are not parameters of the template "
                f"({[p.name for p in params]})"
            )
        in_nodes = set().union(*(_kernel_symbols(k) for _, k in nodes))
        in_edges = set().union(*(_kernel_symbols(k) for _, k in edges))
        both = [p.name for p in params if p not in given and p in in_nodes and p in in_edges]
        if both:
            problems.append(
                f"parameters {both} are used by node and by edge kernels: declare them shared "
                "(shared=(...)) or give the edges their own symbols"
            )
        return tuple(p for p in params if p in given or (p not in in_nodes and p not in in_edges))

    def __reduce__(self):
        # the type mappings are read-only views (not picklable): rebuild from plain dicts
        def plain(v):
            return v if isinstance(v, (NodeKernel, EdgeKernel)) else dict(v)

        return (type(self), (self.name, plain(self.node), plain(self.edge), self.params, self.shared))

    @property
    def per_node(self) -> tuple[sp.Symbol, ...]:
        """Parameters with one value per node (not shared, used by node kernels)."""
        used = set().union(*(_kernel_symbols(k) for k in self.node_kernels))
        return tuple(p for p in self.params if p not in self.shared and p in used)

    @property
    def per_edge(self) -> tuple[sp.Symbol, ...]:
        """Parameters with one value per edge (not shared, used by edge kernels)."""
        used = set().union(*(_kernel_symbols(k) for k in self.edge_kernels))
        return tuple(p for p in self.params if p not in self.shared and p in used)

    @property
    def node_types(self) -> tuple[str, ...]:
        """The node type names (``("node",)`` for one kernel)."""
        return ("node",) if isinstance(self.node, NodeKernel) else tuple(self.node)

    @property
    def edge_types(self) -> tuple[str, ...]:
        """The edge type names (``("edge",)`` for one kernel)."""
        return ("edge",) if isinstance(self.edge, EdgeKernel) else tuple(self.edge)

    @property
    def node_kernels(self) -> tuple[NodeKernel, ...]:
        """The node kernels, in :attr:`node_types` order."""
        return (self.node,) if isinstance(self.node, NodeKernel) else tuple(self.node.values())

    @property
    def edge_kernels(self) -> tuple[EdgeKernel, ...]:
        """The edge kernels, in :attr:`edge_types` order."""
        return (self.edge,) if isinstance(self.edge, EdgeKernel) else tuple(self.edge.values())

    @property
    def heterogeneous(self) -> bool:
        """More than one node type or more than one edge type."""
        return len(self.node_kernels) > 1 or len(self.edge_kernels) > 1

    @property
    def sizes(self) -> dict[str, int]:
        """Numbers of node states, coupling inputs, outputs and edge states (the largest over the
        types for the state counts)."""
        n0 = self.node_kernels[0]
        return {
            "nx_node": max(len(k.states) for k in self.node_kernels),
            "n_coupling": len(n0.coupling),
            "n_output": n0.output.rows,
            "nx_edge": max(len(k.states) for k in self.edge_kernels),
        }

    def on(self, graph: Graph | Any, node_type: Any = None, edge_type: Any = None) -> Network:
        """This template on ``graph`` (a :class:`Graph`, an incidence matrix or a networkx graph).

        ``node_type`` / ``edge_type`` give each element's type (needed when there are several):
        a sequence (one entry per node / edge, in graph order), a mapping from the element's
        0-based index, or a function of that index; each entry a type name or index."""
        g = graph if isinstance(graph, Graph) else Graph.from_incidence(graph)
        return Network(self, g, node_type, edge_type)


def _type_index(spec: Any, names: tuple[str, ...], count: int, kind: str) -> tuple[int, ...]:
    """The 0-based type index of each of ``count`` elements from ``spec`` (see
    :meth:`NetworkTemplate.on`)."""
    if spec is None:
        if len(names) > 1:
            raise GraphError(
                f"{kind}_type: the template has {len(names)} {kind} types {list(names)}; give the type of "
                f"every {kind}"
            )
        return (0,) * count
    if callable(spec) and not isinstance(spec, (Mapping, Sequence, np.ndarray)):
        vals = [spec(i) for i in range(count)]
    elif isinstance(spec, Mapping):
        missing = [i for i in range(count) if i not in spec]
        if missing:
            raise GraphError(f"{kind}_type: no type for {kind}s {missing[:10]} (0-based)")
        vals = [spec[i] for i in range(count)]
    else:
        vals = list(spec)
        if len(vals) != count:
            raise GraphError(f"{kind}_type: expected {count} entries (one per {kind}), found {len(vals)}")
    pos = {n: i for i, n in enumerate(names)}
    out, bad = [], []
    for i, v in enumerate(vals):
        if isinstance(v, str) and v in pos:
            out.append(pos[v])
        elif isinstance(v, (int, np.integer)) and not isinstance(v, bool) and 0 <= v < len(names):
            out.append(int(v))
        else:
            bad.append((i, v))
    if bad:
        shown = ", ".join(f"{kind} {i}: {v!r}" for i, v in bad[:5])
        raise GraphError(f"{kind}_type: {shown} is not one of the types {list(names)} (or their index)")
    return tuple(out)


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
        head = tuple(int(h) for h in self.head)
        tail = tuple(int(t) for t in self.tail)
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
        from .graphs import incidence_matrix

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


@dataclass(frozen=True, eq=False)
class Network:
    """A :class:`NetworkTemplate` on a :class:`Graph`, with the type of every node and edge
    (``node_type`` / ``edge_type``: 0-based type indices after construction; see
    :meth:`NetworkTemplate.on` for what they accept)."""

    template: NetworkTemplate
    graph: Graph
    node_type: tuple[int, ...] | Any = None
    edge_type: tuple[int, ...] | Any = None

    def __post_init__(self) -> None:
        if not isinstance(self.template, NetworkTemplate):
            raise PHSymTypeError(
                f"Network: template must be a NetworkTemplate, found {type(self.template).__name__}"
            )
        if not isinstance(self.graph, Graph):
            raise PHSymTypeError(f"Network: graph must be a Graph, found {type(self.graph).__name__}")
        t, g = self.template, self.graph
        object.__setattr__(self, "node_type", _type_index(self.node_type, t.node_types, g.n_nodes, "node"))
        object.__setattr__(self, "edge_type", _type_index(self.edge_type, t.edge_types, g.n_edges, "edge"))

    @property
    def name(self) -> str:
        return f"{self.template.name}_{self.graph.n_nodes}"

    @cached_property
    def offsets(self) -> tuple[np.ndarray, np.ndarray]:
        """Start of every node's and every edge's states in the state vector (node states first,
        then edge states)."""
        t = self.template
        nxn = np.array([len(k.states) for k in t.node_kernels], dtype=np.int64)[list(self.node_type)]
        nxe = np.array([len(k.states) for k in t.edge_kernels], dtype=np.int64)[list(self.edge_type)]
        on = np.concatenate(([0], np.cumsum(nxn)))
        oe = on[-1] + np.concatenate(([0], np.cumsum(nxe)))
        return on[:-1], oe[:-1]

    @property
    def n(self) -> int:
        t = self.template
        sn = [len(k.states) for k in t.node_kernels]
        se = [len(k.states) for k in t.edge_kernels]
        return int(sum(sn[i] for i in self.node_type) + sum(se[j] for j in self.edge_type))

    @property
    def params(self) -> tuple[sp.Symbol, ...]:
        """The template's parameters (each named once; see :attr:`run_params` for the values
        the exports take)."""
        return self.template.params

    @property
    def n_p(self) -> int:
        """Length of the run-time parameter vector: the shared values, then one value per node
        for each per-node parameter, then one per edge for each per-edge parameter."""
        t, g = self.template, self.graph
        return len(t.shared) + g.n_nodes * len(t.per_node) + g.n_edges * len(t.per_edge)

    @cached_property
    def run_params(self) -> tuple[sp.Symbol, ...]:
        """The symbols of the run-time parameter vector (its order): shared parameters as
        declared, then ``<p>_<i>`` for node ``i`` and ``<p>_e<j>`` for edge ``j`` (1-based),
        with the assumptions of ``p``."""
        t, g = self.template, self.graph

        def copy(s: sp.Symbol, name: str) -> sp.Symbol:
            return sp.Symbol(name, **s.assumptions0)

        out = list(t.shared)
        out += [copy(s, f"{s.name}_{i}") for s in t.per_node for i in range(1, g.n_nodes + 1)]
        out += [copy(s, f"{s.name}_e{j}") for s in t.per_edge for j in range(1, g.n_edges + 1)]
        return tuple(out)

    @property
    def inputs(self) -> tuple[sp.Symbol, ...]:
        return ()

    def node_kernel(self, i: int) -> NodeKernel:
        """The kernel of node ``i`` (0-based)."""
        return self.template.node_kernels[self.node_type[i]]

    def edge_kernel(self, j: int) -> EdgeKernel:
        """The kernel of edge ``j`` (0-based)."""
        return self.template.edge_kernels[self.edge_type[j]]

    @cached_property
    def state_names(self) -> tuple[str, ...]:
        """``<node state>_<i>`` then ``<edge state>_<j>`` (1-based)."""
        t = self.template
        nk, ek = t.node_kernels, t.edge_kernels
        out = [f"{s.name}_{i + 1}" for i, ti in enumerate(self.node_type) for s in nk[ti].states]
        out += [f"{s.name}_{j + 1}" for j, tj in enumerate(self.edge_type) for s in ek[tj].states]
        return tuple(out)

    @cached_property
    def states(self) -> tuple[sp.Symbol, ...]:
        return tuple(sp.Symbol(n, real=True) for n in self.state_names)

    def assemble(self) -> Any:
        """The unrolled form (every node and edge written out); for small N.

        A network of pH types (:func:`phsym.network`, :func:`phsym.ph_template`) gives the
        unrolled :class:`~phsym.PHSystem` (every element's states suffixed ``_<i>``, its own
        parameters ``<p>_<i>`` / ``<p>_e<j>``, shared ones kept once; its proof cites the
        types'), any other template the :meth:`vector_field`."""
        from .network_proof import unrolled_ph

        ph_form = unrolled_ph(self)
        return self.vector_field() if ph_form is None else ph_form

    def vector_field(self) -> VectorField:
        """The unrolled symbolic closed loop as a :class:`~phsym.VectorField`; for small N.

        It is built from the kernels by substitution, independently of the CasADi and C
        exports, so it serves as their reference."""
        t, g = self.template, self.graph
        X = self.states
        on, oe = self.offsets
        nk = [self.node_kernel(i) for i in range(g.n_nodes)]
        ek = [self.edge_kernel(j) for j in range(g.n_edges)]
        xn = [X[on[i] : on[i] + len(nk[i].states)] for i in range(g.n_nodes)]
        xe = [X[oe[j] : oe[j] + len(ek[j].states)] for j in range(g.n_edges)]
        run = self.run_params
        ns, pn, pe = len(t.shared), t.per_node, t.per_edge
        N, M = g.n_nodes, g.n_edges

        def node_p(i: int) -> dict:
            return {s: run[ns + k * N + i] for k, s in enumerate(pn)}

        def edge_p(j: int) -> dict:
            return {s: run[ns + len(pn) * N + k * M + j] for k, s in enumerate(pe)}

        clash = {s.name for s in run} & set(self.state_names)
        if clash:
            raise ModelError(f"per-element parameters {sorted(clash)} have the names of states: rename one")
        ys = [
            nk[i].output.xreplace(dict(zip(nk[i].states, xn[i], strict=True)) | node_p(i))
            for i in range(g.n_nodes)
        ]
        na = t.sizes["n_coupling"]
        acts = [sp.zeros(na, 1) for _ in range(g.n_nodes)]
        fields: list = [None] * (g.n_nodes + g.n_edges)
        for j, (h, tl) in enumerate(zip(g.head, g.tail, strict=True)):
            e = ek[j]
            sub = dict(zip(e.states, xe[j], strict=True)) | edge_p(j)
            sub |= dict(zip(e.head, ys[h], strict=True)) | dict(zip(e.tail, ys[tl], strict=True))
            fields[g.n_nodes + j] = e.field.xreplace(sub)
            acts[h] += e.to_head.xreplace(sub)
            acts[tl] += e.to_tail.xreplace(sub)
        for i in range(g.n_nodes):
            n = nk[i]
            sub = dict(zip(n.states, xn[i], strict=True)) | dict(zip(n.coupling, acts[i], strict=True))
            fields[i] = n.field.xreplace(sub | node_p(i))
        H = sum(
            (
                nk[i].hamiltonian.xreplace(dict(zip(nk[i].states, xn[i], strict=True)) | node_p(i))
                for i in range(g.n_nodes)
            ),
            sp.Integer(0),
        ) + sum(
            (
                ek[j].hamiltonian.xreplace(dict(zip(ek[j].states, xe[j], strict=True)) | edge_p(j))
                for j in range(g.n_edges)
            ),
            sp.Integer(0),
        )
        return VectorField(self.name, X, sp.Matrix.vstack(*fields), hamiltonian=H, params=run)

    def param_vector(self, params: Mapping | Sequence[float] | None) -> np.ndarray:
        """The run-time parameter vector (:attr:`run_params` order).

        ``params``: a mapping from parameter (symbol or name) to a value -- for a per-node
        parameter a scalar (every node) or an array of one value per node, for a per-edge one
        a scalar or one value per edge -- or the whole vector as a sequence of :attr:`n_p`
        values.

        Examples
        --------
        >>> import sympy as sp
        >>> q, p, a, yh, yt, z = sp.symbols("q p a yh yt z", real=True)
        >>> m, k = sp.symbols("m k", positive=True)
        >>> node = NodeKernel((q, p), (a,), [p / m, a], [p / m], hamiltonian=p**2 / (2 * m))
        >>> edge = EdgeKernel((z,), (yh,), (yt,), [yh - yt], [-k * z], [k * z], hamiltonian=k * z**2 / 2)
        >>> net = NetworkTemplate("chain", node, edge, (m, k), shared=(k,)).on(Graph.line(3))
        >>> net.param_vector({"m": [1.0, 2.0, 3.0], "k": 5.0}).tolist()
        [5.0, 1.0, 2.0, 3.0]
        """
        t, g = self.template, self.graph
        ps = t.params
        if params is None:
            if ps:
                raise ExportError(f"params: no values given for {[s.name for s in ps]}")
            return np.zeros(0)
        if not isinstance(params, Mapping):
            v = np.asarray(params, dtype=float).reshape(-1) if len(params) else np.zeros(0)
            if v.size != self.n_p:
                raise ExportError(f"params: expected {self.n_p} values, found {v.size}")
        else:
            byname = {(k.name if isinstance(k, sp.Symbol) else str(k)): val for k, val in params.items()}
            unknown = sorted(set(byname) - {s.name for s in ps})
            missing = [s.name for s in ps if s.name not in byname]
            if unknown or missing:
                raise ExportError(f"params: unknown {unknown}, missing {missing}")
            problems: list[str] = []
            pieces = []
            groups = ((t.shared, None, ""), (t.per_node, g.n_nodes, "node"), (t.per_edge, g.n_edges, "edge"))
            for group, count, what in groups:
                for s in group:
                    val = np.asarray(byname[s.name], dtype=float)
                    if count is None:
                        if val.ndim != 0:
                            problems.append(
                                f"params: {s.name} is shared: expected one value, found shape {val.shape}"
                            )
                            continue
                        pieces.append(val.reshape(1))
                    elif val.ndim == 0:
                        pieces.append(np.full(count, float(val)))
                    elif val.shape != (count,):
                        problems.append(
                            f"params: {s.name} has one value per {what}: expected a scalar or {count} values "
                            f"(one per {what}), found shape {val.shape}"
                        )
                    else:
                        pieces.append(val)
            if problems:
                raise ExportError(problems)
            v = np.concatenate(pieces) if pieces else np.zeros(0)
        if not np.all(np.isfinite(v)):
            run = self.run_params
            bad = [run[i].name for i in np.flatnonzero(~np.isfinite(v))[:10]]
            raise ExportError(f"params: values of {bad} are not finite")
        check_assumptions(self.run_params, list(v))
        return v


# ---------------------------------------------------------------------------- CasADi kernels


def _bind(syms, vec) -> dict:
    return dict(zip(syms, ca.vertsplit(vec), strict=True)) if len(syms) else {}


def _node_exprs(t: NetworkTemplate, n: NodeKernel) -> dict[str, ca.SX]:
    """A node kernel's SX inputs and outputs: x, a, p -> f, y, H."""
    s = t.sizes
    X = {
        "x": ca.SX.sym("x", len(n.states)),
        "a": ca.SX.sym("a", s["n_coupling"]),
        "p": ca.SX.sym("p", len(t.params)),
    }
    mp = _bind(n.states, X["x"]) | _bind(n.coupling, X["a"]) | _bind(t.params, X["p"])
    memo: dict = {}
    X["fn"] = ca.vertcat(*[_tr(v, mp, memo) for v in n.field])
    X["hn"] = ca.vertcat(*[_tr(v, mp, memo) for v in n.output])
    X["Hn"] = _tr(n.hamiltonian, mp, memo)
    return X


def _edge_exprs(t: NetworkTemplate, e: EdgeKernel) -> dict[str, ca.SX]:
    """An edge kernel's SX inputs and outputs: xe, yh, yt, p -> f, w_head, w_tail, H."""
    s = t.sizes
    X = {
        "xe": ca.SX.sym("xe", len(e.states)),
        "yh": ca.SX.sym("yh", s["n_output"]),
        "yt": ca.SX.sym("yt", s["n_output"]),
        "p": ca.SX.sym("p", len(t.params)),
    }
    me = _bind(e.states, X["xe"]) | _bind(e.head, X["yh"]) | _bind(e.tail, X["yt"]) | _bind(t.params, X["p"])
    memo: dict = {}
    X["fe"] = ca.vertcat(*[_tr(v, me, memo) for v in e.field])
    X["wh"] = ca.vertcat(*[_tr(v, me, memo) for v in e.to_head])
    X["wt"] = ca.vertcat(*[_tr(v, me, memo) for v in e.to_tail])
    X["He"] = _tr(e.hamiltonian, me, memo)
    return X


def _kernel_name(kind: str, index: int, heterogeneous: bool) -> str:
    """``node`` / ``edge`` for a template of one type each, else ``node<i>`` / ``edge<j>``."""
    return f"{kind}{index}" if heterogeneous else kind


def _kernel_functions(t: NetworkTemplate, pre: str) -> dict[str, ca.Function]:
    """The per-node-type and per-edge-type CasADi kernels (and their dense Jacobian blocks),
    keyed ``<kind>_<what>`` with ``kind`` from :func:`_kernel_name`."""
    d = ca.densify
    J = ca.jacobian
    out: dict[str, ca.Function] = {}
    het = t.heterogeneous
    for i, n in enumerate(t.node_kernels):
        X = _node_exprs(t, n)
        xn, a, p, fn, hn = (X[k] for k in ("x", "a", "p", "fn", "hn"))
        kn = _kernel_name("node", i, het)
        out[f"{kn}_f"] = ca.Function(f"{pre}_{kn}_f", [xn, a, p], [fn])
        out[f"{kn}_y"] = ca.Function(f"{pre}_{kn}_y", [xn, p], [hn])
        out[f"{kn}_H"] = ca.Function(f"{pre}_{kn}_H", [xn, p], [X["Hn"]])
        out[f"{kn}_jac"] = ca.Function(
            f"{pre}_{kn}_jac", [xn, a, p], [d(J(fn, xn)), d(J(fn, a)), d(J(hn, xn))]
        )
    for j, e in enumerate(t.edge_kernels):
        X = _edge_exprs(t, e)
        xe, yh, yt, p, fe, wh, wt = (X[k] for k in ("xe", "yh", "yt", "p", "fe", "wh", "wt"))
        ke = _kernel_name("edge", j, het)
        out[f"{ke}_f"] = ca.Function(f"{pre}_{ke}_f", [xe, yh, yt, p], [fe, wh, wt])
        out[f"{ke}_H"] = ca.Function(f"{pre}_{ke}_H", [xe, p], [X["He"]])
        out[f"{ke}_jac"] = ca.Function(
            f"{pre}_{ke}_jac",
            [xe, yh, yt, p],
            [d(J(v, w)) for v in (fe, wh, wt) for w in (xe, yh, yt)],
        )
    return out


def _structurally_nonzero(t: NetworkTemplate) -> dict[str, bool]:
    """Which Jacobian blocks of the kernels are structurally nonzero in some type (zero blocks
    are skipped; a block nonzero in one type is formed for every type)."""
    out = {"fn_a": False} | {f"{v}_{w}": False for v in ("fe", "wh", "wt") for w in ("xe", "yh", "yt")}
    for n in t.node_kernels:
        X = _node_exprs(t, n)
        out["fn_a"] |= ca.jacobian(X["fn"], X["a"]).nnz() > 0
    for e in t.edge_kernels:
        X = _edge_exprs(t, e)
        for vn in ("fe", "wh", "wt"):
            for wn in ("xe", "yh", "yt"):
                out[f"{vn}_{wn}"] |= ca.jacobian(X[vn], X[wn]).nnz() > 0 if X[wn].numel() else False
    return out


@dataclass(frozen=True, eq=False)
class NetworkCasadi:
    """CasADi functions of a :class:`Network` built with ``map`` over its kernels, with the
    signatures of :class:`phsym.CasadiModel` (``u`` is empty): ``f(x, u, p) -> xdot``,
    ``H(x, p)``, ``dHdt(x, u, p)``. The node and edge kernels are the same functions for every
    N; only the ``map`` size and the gather/scatter matrices depend on the graph.
    """

    network: Network
    f: ca.Function
    H: ca.Function
    dHdt: ca.Function
    kernels: Mapping[str, ca.Function]

    @property
    def system(self) -> Network:
        return self.network

    @property
    def nx(self) -> int:
        return self.network.n

    @property
    def nu(self) -> int:
        return 0

    @property
    def np(self) -> int:
        return self.network.n_p

    @property
    def is_ph(self) -> bool:
        return False

    @property
    def outputs(self) -> dict:
        return {}


def network_casadi(net: Network, prefix: str | None = None) -> NetworkCasadi:
    """CasADi functions of ``net`` as MX graphs over mapped kernels.

    Examples
    --------
    >>> from models.formation import formation_template
    >>> cas = network_casadi(formation_template().on(Graph.ring(3)))
    >>> cas.f.size1_out(0)
    27
    """
    t, g = net.template, net.graph
    pre = c_prefix(t.name, prefix)
    k = _kernel_functions(t, pre)
    het = t.heterogeneous
    N = g.n_nodes
    x = ca.MX.sym("x", net.n)
    u = ca.MX.sym("u", 0)
    p = ca.MX.sym("p", net.n_p)
    on, oe = net.offsets
    ns, npn = len(t.shared), len(t.per_node)

    def kernel_params(idx: np.ndarray, kind: str) -> ca.MX:
        """len(t.params) x len(idx): each element's kernel parameters, shared ones repeated"""
        if t.shared == t.params:
            return ca.repmat(p, 1, idx.size)
        if not (t.per_node if kind == "node" else t.per_edge):
            rows = [ca.repmat(p[t.shared.index(s)], 1, idx.size) for s in t.params]
            return ca.vertcat(*rows) if rows else ca.MX(0, idx.size)
        group, base, count = (t.per_node, ns, N) if kind == "node" else (t.per_edge, ns + npn * N, g.n_edges)
        rows = []
        for s in t.params:
            if s in t.shared:
                rows.append(ca.repmat(p[t.shared.index(s)], 1, idx.size))
            elif s in group:
                rows.append(ca.transpose(p[(base + group.index(s) * count + idx).tolist()]))
            else:  # a per-element parameter of the other kind: not used by these kernels
                rows.append(ca.MX.zeros(1, idx.size))
        return ca.vertcat(*rows)

    ntype, etype = np.asarray(net.node_type), np.asarray(net.edge_type)

    def members(types: np.ndarray, ti: int) -> np.ndarray:
        return np.flatnonzero(types == ti)

    def block(offs: np.ndarray, idx: np.ndarray, size: int) -> list[int]:
        return (offs[idx][None, :] + np.arange(size)[:, None]).T.reshape(-1).tolist()

    def select(rows: int, idx: np.ndarray) -> ca.DM:
        """rows x len(idx): column c picks element idx[c]"""
        return ca.DM(ca.Sparsity.triplet(rows, len(idx), idx.tolist(), list(range(len(idx)))), 1.0)

    # node outputs of every type into one NY x N matrix
    pieces: list = []
    positions: list[int] = []
    H = ca.MX(0)
    nodes = []
    Y = ca.MX(t.sizes["n_output"], N)
    for ti, kern in enumerate(t.node_kernels):
        idx = members(ntype, ti)
        if not idx.size:
            continue
        kn, nx = _kernel_name("node", ti, het), len(kern.states)
        Xn = ca.reshape(x[block(on, idx, nx)], nx, idx.size) if nx else ca.MX(0, idx.size)
        Pn = kernel_params(idx, "node")
        S = select(N, idx)
        Y = Y + ca.mtimes(k[f"{kn}_y"].map(idx.size)(Xn, Pn), S.T)
        H = H + ca.sum2(k[f"{kn}_H"].map(idx.size)(Xn, Pn))
        nodes.append((kn, idx, nx, Xn, Pn, S))
    A = ca.MX(t.sizes["n_coupling"], N)
    for ti, kern in enumerate(t.edge_kernels):
        idx = members(etype, ti)
        if not idx.size:
            continue
        ke, nx = _kernel_name("edge", ti, het), len(kern.states)
        Xe = ca.reshape(x[block(oe, idx, nx)], nx, idx.size) if nx else ca.MX(0, idx.size)
        Pe = kernel_params(idx, "edge")
        Sh = select(N, np.asarray(g.head)[idx])
        St = select(N, np.asarray(g.tail)[idx])
        Fe, Wh, Wt = k[f"{ke}_f"].map(idx.size)(Xe, ca.mtimes(Y, Sh), ca.mtimes(Y, St), Pe)
        A = A + ca.mtimes(Wh, Sh.T) + ca.mtimes(Wt, St.T)
        H = H + ca.sum2(k[f"{ke}_H"].map(idx.size)(Xe, Pe))
        pieces.append(ca.vec(Fe))
        positions += block(oe, idx, nx)
    for kn, idx, nx, Xn, Pn, S in nodes:
        pieces.insert(0, ca.vec(k[f"{kn}_f"].map(idx.size)(Xn, ca.mtimes(A, S), Pn)))
        positions[:0] = block(on, idx, nx)
    stacked = ca.vertcat(*pieces)
    if positions == list(range(net.n)):
        xdot = stacked
    else:  # the types' blocks back into state order
        xdot = ca.mtimes(
            ca.DM(ca.Sparsity.triplet(net.n, net.n, positions, list(range(net.n))), 1.0), stacked
        )
    dHdt = ca.jtimes(H, x, xdot)
    return NetworkCasadi(
        net,
        ca.Function(f"{pre}_f", [x, u, p], [xdot], ["x", "u", "p"], ["xdot"]),
        ca.Function(f"{pre}_H", [x, p], [H], ["x", "p"], ["H"]),
        ca.Function(f"{pre}_dHdt", [x, u, p], [dHdt], ["x", "u", "p"], ["dHdt"]),
        k,
    )


# ---------------------------------------------------------------------------- C generation


@dataclass(frozen=True)
class GeneratedNetworkC:
    """Files written by :func:`generate_network_c` (independent of the graph)."""

    directory: Path
    prefix: str
    header: Path
    sources: tuple[Path, ...]
    main: Path


def generate_network_c(
    template: NetworkTemplate, directory: str | Path, *, prefix: str | None = None
) -> GeneratedNetworkC:
    """Write C99 for ``template``: kernels, network RHS / Jacobian / H over a run-time graph,
    and the fixed-step integrators. The files do not depend on the graph or on N.

    Examples
    --------
    >>> import tempfile
    >>> from models.formation import formation_template
    >>> gen = generate_network_c(formation_template(), tempfile.mkdtemp())
    >>> sorted(p.name for p in gen.directory.iterdir())
    ['formation_24.c', 'formation_24.h', 'formation_24_kernels.c', 'formation_24_kernels.h', \
'formation_24_main.c']
    """
    pre = c_prefix(template.name, prefix)
    k = _kernel_functions(template, pre)
    nz = _structurally_nonzero(template)
    s = template.sizes
    het = template.heterogeneous
    nks, eks = template.node_kernels, template.edge_kernels

    def table(kind: str, what: str, count: int) -> str:
        return ", ".join(f"{pre}_{_kernel_name(kind, i, het)}_{what}" for i in range(count))

    types = "".join(
        f" * {kind} type {i}: {c_comment(name)} ({len(k.states)} states: "
        f"{c_comment(', '.join(x.name for x in k.states))})\n"
        for kind, names, kernels in (("node", template.node_types, nks), ("edge", template.edge_types, eks))
        for i, (name, k) in enumerate(zip(names, kernels, strict=True))
    )

    def idx(group: tuple[sp.Symbol, ...]) -> str:
        return ", ".join(str(template.params.index(x)) for x in group)

    subs = {
        "pre": pre,
        "PRE": pre.upper(),
        "name": c_comment(template.name),
        "max_steps": f"{MAX_STEPS}.0",
        "TYPES": types,
        "NTN": len(nks),
        "NTE": len(eks),
        "NX_NODE_T": ", ".join(str(len(k.states)) for k in nks),
        "NX_EDGE_T": ", ".join(str(len(k.states)) for k in eks),
        **{f"NODE_{w.upper()}": table("node", w, len(nks)) for w in ("f", "y", "H", "jac")},
        **{f"EDGE_{w.upper()}": table("edge", w, len(eks)) for w in ("f", "H", "jac")},
        "NXN": s["nx_node"],
        "NA": s["n_coupling"],
        "NY": s["n_output"],
        "NXE": s["nx_edge"],
        "NP": len(template.shared),
        "NP_K": len(template.params),
        "NS": len(template.shared),
        "NPN": len(template.per_node),
        "NPE": len(template.per_edge),
        "SHARED_IDX": idx(template.shared) or "0",
        "PN_IDX": idx(template.per_node) or "0",
        "PE_IDX": idx(template.per_edge) or "0",
        "PARAMS": c_comment(
            ", ".join(x.name for x in template.shared)
            + "".join(f", {x.name}[N]" for x in template.per_node)
            + "".join(f", {x.name}[M]" for x in template.per_edge)
        ).lstrip(", "),
        "SZ_ARG": max(4, *(f.sz_arg() for f in k.values())),
        "SZ_RES": max(9, *(f.sz_res() for f in k.values())),
        "SZ_IW": max(1, *(f.sz_iw() for f in k.values())),
        "SZ_W": max(1, *(f.sz_w() for f in k.values())),
        **{f"NZ_{key.upper()}": int(v) for key, v in nz.items()},
    }
    out = Path(directory)
    templates = (
        ("network.h.in", f"{pre}.h"),
        ("network.c.in", f"{pre}.c"),
        ("network_main.c.in", f"{pre}_main.c"),
    )
    _write_sources(out, pre, k.values(), templates, subs, f"network template {template.name!r}")
    return GeneratedNetworkC(
        out, pre, out / f"{pre}.h", (out / f"{pre}.c", out / f"{pre}_kernels.c"), out / f"{pre}_main.c"
    )


_NET_METHODS = {"rk4": 0, "implicit": 1, "rosenbrock": 2}
_NET_STATUS = {
    1: "Newton did not converge (reduce dt or raise newton_maxit)",
    2: "a state became NaN or infinite (reduce dt or use the implicit method)",
    3: "a Newton block is singular",
    4: "bad argument (dt <= 0, bad graph, non-finite state or unknown method)",
}


class CNetwork:
    """The compiled C of a :class:`NetworkTemplate` bound to a :class:`Graph` and the element
    types of a :class:`Network` (ctypes)."""

    def __init__(self, gen: GeneratedNetworkC, library: Path, net: Network) -> None:
        self.gen, self.library, self.network = gen, library, net
        lib = ctypes.CDLL(str(library))
        pre = gen.prefix
        dp, lp, ip = (
            ctypes.POINTER(ctypes.c_double),
            ctypes.POINTER(ctypes.c_long),
            ctypes.POINTER(ctypes.c_int),
        )
        graph = [ctypes.c_long, ctypes.c_long, ip, ip, ip, ip]  # N, M, head, tail, node/edge types
        self._fn = {}
        for name, args, res in (
            ("work_size", [ctypes.c_long, ctypes.c_long], ctypes.c_ulong),
            ("n_states", [ctypes.c_long, ctypes.c_long, ip, ip], ctypes.c_long),
            ("rhs", [*graph, dp, dp, dp, ctypes.c_void_p], ctypes.c_int),
            ("hamiltonian", [*graph, dp, dp, ctypes.c_void_p], ctypes.c_double),
            ("jac_nnz", graph, ctypes.c_long),
            ("jac_pattern", [*graph, lp, lp, ctypes.c_void_p], ctypes.c_int),
            ("jac_values", [*graph, dp, dp, dp, ctypes.c_void_p], ctypes.c_int),
            (
                "integrate_adaptive",
                [
                    *graph,
                    *[ctypes.c_double] * 4,
                    dp,
                    dp,
                    dp,
                    ctypes.c_void_p,
                    lp,
                ],
                ctypes.c_int,
            ),
            (
                "simulate",
                [
                    *graph,
                    ctypes.c_int,
                    ctypes.c_double,
                    ctypes.c_long,
                    ctypes.c_long,
                    dp,
                    dp,
                    dp,
                    ctypes.c_void_p,
                    lp,
                    lp,
                ],
                ctypes.c_int,
            ),
        ):
            fn = getattr(lib, f"{pre}_{name}")
            fn.argtypes, fn.restype = args, res
            self._fn[name] = fn
        g = net.graph
        self._head = np.ascontiguousarray(g.head, dtype=np.intc)
        self._tail = np.ascontiguousarray(g.tail, dtype=np.intc)
        self._ntype = np.ascontiguousarray(net.node_type, dtype=np.intc)
        self._etype = np.ascontiguousarray(net.edge_type, dtype=np.intc)
        if int(self._fn["n_states"](g.n_nodes, g.n_edges, *self._types())) != net.n:
            raise ExportError(
                f"{library}: its C has other element types than the network {net.name!r} (stale build?)"
            )
        self._work = ctypes.create_string_buffer(int(self._fn["work_size"](g.n_nodes, g.n_edges)))
        self._lib = lib

    def _types(self):
        ip = ctypes.POINTER(ctypes.c_int)
        return (self._ntype.ctypes.data_as(ip), self._etype.ctypes.data_as(ip))

    def _g(self):
        ip = ctypes.POINTER(ctypes.c_int)
        g = self.network.graph
        return (
            g.n_nodes,
            g.n_edges,
            self._head.ctypes.data_as(ip),
            self._tail.ctypes.data_as(ip),
            *self._types(),
        )

    @staticmethod
    def _p(a: np.ndarray):
        return a.ctypes.data_as(ctypes.POINTER(ctypes.c_double))

    def _x(self, x) -> np.ndarray:
        a = np.ascontiguousarray(np.asarray(x, dtype=float).reshape(-1))
        if a.size != self.network.n:
            raise ExportError(f"x: expected {self.network.n} values, found {a.size}")
        return a

    def _pv(self, p) -> np.ndarray:
        v = np.ascontiguousarray(self.network.param_vector(p), dtype=float)
        return v if v.size else np.zeros(1)

    def rhs(self, x, p) -> np.ndarray:
        """The network vector field, evaluated by the compiled kernels."""
        xv, pv, out = self._x(x), self._pv(p), np.zeros(self.network.n)
        st = self._fn["rhs"](*self._g(), self._p(xv), self._p(pv), self._p(out), self._work)
        if st:
            raise ExportError(f"rhs: {_NET_STATUS.get(st, st)}")
        return out

    def hamiltonian(self, x, p) -> float:
        return float(
            self._fn["hamiltonian"](*self._g(), self._p(self._x(x)), self._p(self._pv(p)), self._work)
        )

    @cached_property
    def jacobian_pattern(self) -> tuple[np.ndarray, np.ndarray]:
        """(rows, cols) of the Jacobian's block entries (duplicates are summed)."""
        nnz = int(self._fn["jac_nnz"](*self._g()))
        r, c = np.zeros(nnz, dtype=np.int_), np.zeros(nnz, dtype=np.int_)
        lp = ctypes.POINTER(ctypes.c_long)
        st = self._fn["jac_pattern"](*self._g(), r.ctypes.data_as(lp), c.ctypes.data_as(lp), self._work)
        if st:
            raise ExportError(f"jacobian pattern: {_NET_STATUS.get(st, st)}")
        return r, c

    def jacobian(self, x, p):
        """The sparse Jacobian df/dx (scipy CSR), assembled from per-node/per-edge blocks."""
        from scipy.sparse import coo_matrix

        r, c = self.jacobian_pattern
        vals = np.zeros(r.size)
        st = self._fn["jac_values"](
            *self._g(), self._p(self._x(x)), self._p(self._pv(p)), self._p(vals), self._work
        )
        if st:
            raise ExportError(f"jacobian: {_NET_STATUS.get(st, st)}")
        n = self.network.n
        return coo_matrix((vals, (r, c)), shape=(n, n)).tocsr()

    def simulate(self, method: str, dt: float, nsteps: int, stride: int, x0, p):
        """``nsteps`` fixed steps of ``method``: ``"rk4"``; ``"implicit"`` (SDIRK3, Newton with
        the block lower-triangular Jacobian); ``"rosenbrock"`` (ROS34PW2 with that W).
        Returns (states every ``stride`` steps, status, steps done, Newton iterations)."""
        if method not in _NET_METHODS:
            raise ExportError(f"method {method!r}: expected one of {sorted(_NET_METHODS)}")
        check_steps(dt, nsteps, stride)
        x = self._x(x0).copy()
        pv = self._pv(p)
        traj = np.zeros((nsteps // stride + 1, self.network.n))
        done, iters = ctypes.c_long(0), ctypes.c_long(0)
        st = self._fn["simulate"](
            *self._g(),
            _NET_METHODS[method],
            float(dt),
            int(nsteps),
            int(stride),
            self._p(x),
            self._p(pv),
            self._p(traj),
            self._work,
            ctypes.byref(done),
            ctypes.byref(iters),
        )
        return traj, int(st), int(done.value), int(iters.value)

    def integrate_adaptive(self, t, x0, p, rtol: float = 1e-6, atol: float = 1e-9):
        """Adaptive ROS34PW2 (Rosenbrock-W, order 3 with an order-2 error estimate, L-stable;
        W = the block-diagonal Jacobian) through the times ``t``. Returns (states at ``t``,
        status, stats dict: steps, rejected, rhs, jacobians)."""
        tt = np.asarray(t, dtype=float).reshape(-1)
        if tt.size < 1 or np.any(np.diff(tt) <= 0) or not np.all(np.isfinite(tt)):
            raise ExportError("t: expected finite, strictly increasing times")
        x = self._x(x0).copy()
        pv = self._pv(p)
        traj = np.zeros((tt.size, self.network.n))
        traj[0] = x
        h = ctypes.c_double(0.0)
        stats = np.zeros(4, dtype=np.int_)
        lp = ctypes.POINTER(ctypes.c_long)
        st = 0
        for k in range(1, tt.size):
            st = self._fn["integrate_adaptive"](
                *self._g(),
                tt[k - 1],
                tt[k],
                float(rtol),
                float(atol),
                self._p(x),
                self._p(pv),
                ctypes.byref(h),
                self._work,
                stats.ctypes.data_as(lp),
            )
            if st:
                traj = traj[:k]
                break
            traj[k] = x
        names = ("steps", "rejected", "rhs", "jacobians")
        return traj, int(st), {n: int(v) for n, v in zip(names, stats, strict=True)}

    @staticmethod
    def status_message(code: int) -> str:
        return _NET_STATUS.get(code, f"status {code}")


@lru_cache(maxsize=32)
def _built(template: NetworkTemplate, cache_dir, flags, compiler) -> tuple[GeneratedNetworkC, Path]:
    """Generate (into a temporary directory) and compile once per template and options; the
    library itself lives in the content-addressed build cache."""
    tmp = tempfile.mkdtemp(prefix="phsym-net-")
    try:
        gen = generate_network_c(template, tmp)
        lib = compile_c(
            gen.sources,
            gen.prefix,
            flags=STRICT_FLAGS if flags is None else flags,
            compiler=compiler,
            cache_dir=cache_dir,
        )
    finally:
        shutil.rmtree(tmp, ignore_errors=True)
    return gen, lib


def load_network(
    net: Network,
    *,
    directory: str | Path | None = None,
    cache_dir: Path | None = None,
    flags: Sequence[str] | None = None,
    compiler: str | None = None,
) -> CNetwork:
    """Generate the template's C, compile it (or reuse an identical cached build) and bind it
    to ``net.graph``. The build depends on the template only: every N shares it, and within a
    process a template is generated once (sweeps reuse it for every case)."""
    if directory is None:
        key = (net.template, cache_dir, None if flags is None else tuple(flags), compiler)
        gen, lib = _built(*key)
        if not is_verified(lib):  # the build cache was cleared or damaged meanwhile: build again
            _built.cache_clear()
            gen, lib = _built(*key)
        return CNetwork(gen, lib, net)
    gen = generate_network_c(net.template, directory)
    lib = compile_c(
        gen.sources,
        gen.prefix,
        flags=STRICT_FLAGS if flags is None else tuple(flags),
        compiler=compiler,
        cache_dir=cache_dir,
    )
    return CNetwork(gen, lib, net)
