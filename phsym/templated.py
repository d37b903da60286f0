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
  blocks, edge <- node couplings): no N x N factorisation, no malloc;
- the exact structured Newton solve: a block LU of ``I - c J`` on the graph's pattern, its
  minimum-degree order and fill computed once per graph (:mod:`phsym._blockplan`), with an
  adaptive ROS34PW2 and a variable-order BDF on it (:meth:`CNetwork.integrate_exact`,
  :meth:`CNetwork.integrate_bdf`).

The builds are cached in bounded LRU maps keyed on content (:attr:`NetworkTemplate.content_key`
and the graph), never on object identity: the generated library per template, the CasADi
export per template and graph, the elimination plan per graph.
"""

from __future__ import annotations

import ctypes
import hashlib
import shutil
import tempfile
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from functools import cached_property
from pathlib import Path
from typing import Any

import casadi as ca
import numpy as np
import sympy as sp

from . import _sym
from ._blockplan import CLONG, BlockPlan, block_plan
from ._memo import ContentLRU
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


@dataclass(frozen=True, eq=False)
class NetworkTemplate:
    """A node kernel, an edge kernel and the shared parameters (run-time inputs).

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
    """

    name: str
    node: NodeKernel
    edge: EdgeKernel
    params: tuple[sp.Symbol, ...] = ()

    def __post_init__(self) -> None:
        if not isinstance(self.name, str) or not self.name:
            raise PHSymTypeError(f"NetworkTemplate name must be a non-empty string, found {self.name!r}")
        if not isinstance(self.node, NodeKernel) or not isinstance(self.edge, EdgeKernel):
            raise PHSymTypeError("NetworkTemplate: node must be a NodeKernel and edge an EdgeKernel")
        problems: list[str] = []
        n, e = self.node, self.edge
        params = _syms(self.params, "params", problems)
        xs = _syms(n.states, "node.states", problems)
        a = _syms(n.coupling, "node.coupling", problems)
        xe = _syms(e.states, "edge.states", problems)
        yh = _syms(e.head, "edge.head", problems)
        yt = _syms(e.tail, "edge.tail", problems)
        fn = _column(n.field, "node.field", len(xs), problems)
        hn = _column(n.output, "node.output", None, problems)
        fe = _column(e.field, "edge.field", len(xe), problems)
        wh = _column(e.to_head, "edge.to_head", len(a), problems)
        wt = _column(e.to_tail, "edge.to_tail", len(a), problems)
        Hn = _sym.as_expr(n.hamiltonian, "node.hamiltonian", problems)
        He = _sym.as_expr(e.hamiltonian, "edge.hamiltonian", problems)
        if hn is not None and (hn.rows != len(yh) or hn.rows != len(yt)):
            problems.append(
                f"node.output has {hn.rows} entries but edge.head has {len(yh)} and edge.tail {len(yt)}"
            )
        names = [s.name for s in (*params, *xs, *a, *xe, *yh, *yt)]
        dup = sorted({x for x in names if names.count(x) > 1})
        if dup:
            problems.append(f"symbols {dup} are declared twice")
        P = set(params)
        _check_free(fn, set(xs) | set(a) | P, "node.field", problems)
        _check_free(hn, set(xs) | P, "node.output (no feed-through from node.coupling)", problems)
        _check_free(Hn, set(xs) | P, "node.hamiltonian", problems)
        ein = set(xe) | set(yh) | set(yt) | P
        for label, obj in (("edge.field", fe), ("edge.to_head", wh), ("edge.to_tail", wt)):
            _check_free(obj, ein, label, problems)
        _check_free(He, set(xe) | P, "edge.hamiltonian", problems)
        if problems:
            raise ModelError(problems, context=f"NetworkTemplate {self.name!r}")
        object.__setattr__(self, "params", params)
        object.__setattr__(self, "node", NodeKernel(xs, a, fn, hn, Hn if Hn is not None else sp.Integer(0)))
        object.__setattr__(
            self, "edge", EdgeKernel(xe, yh, yt, fe, wh, wt, He if He is not None else sp.Integer(0))
        )

    @property
    def sizes(self) -> dict[str, int]:
        """Numbers of node states, coupling inputs, outputs and edge states."""
        return {
            "nx_node": len(self.node.states),
            "n_coupling": len(self.node.coupling),
            "n_output": self.node.output.rows,
            "nx_edge": len(self.edge.states),
        }

    @cached_property
    def content_key(self) -> str:
        """A sha256 digest of everything the exports depend on (name, kernels, parameters with
        their assumptions): equal templates built twice share it, any change gives another.
        The build caches are keyed on it, never on the object's identity."""
        n, e = self.node, self.edge
        parts = (
            self.name,
            n.states,
            n.coupling,
            n.field,
            n.output,
            n.hamiltonian,
            e.states,
            e.head,
            e.tail,
            e.field,
            e.to_head,
            e.to_tail,
            e.hamiltonian,
            self.params,
        )
        return hashlib.sha256(sp.srepr(parts).encode()).hexdigest()

    def on(self, graph: Graph | Any) -> Network:
        """This template on ``graph`` (a :class:`Graph`, an incidence matrix or a networkx graph)."""
        return Network(self, graph if isinstance(graph, Graph) else Graph.from_incidence(graph))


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
    """A :class:`NetworkTemplate` on a :class:`Graph`."""

    template: NetworkTemplate
    graph: Graph

    @property
    def name(self) -> str:
        return f"{self.template.name}_{self.graph.n_nodes}"

    @property
    def n(self) -> int:
        s = self.template.sizes
        return self.graph.n_nodes * s["nx_node"] + self.graph.n_edges * s["nx_edge"]

    @property
    def params(self) -> tuple[sp.Symbol, ...]:
        return self.template.params

    @property
    def inputs(self) -> tuple[sp.Symbol, ...]:
        return ()

    @cached_property
    def state_names(self) -> tuple[str, ...]:
        """``<node state>_<i>`` then ``<edge state>_<j>`` (1-based)."""
        t = self.template
        out = [f"{s.name}_{i}" for i in range(1, self.graph.n_nodes + 1) for s in t.node.states]
        out += [f"{s.name}_{j}" for j in range(1, self.graph.n_edges + 1) for s in t.edge.states]
        return tuple(out)

    @cached_property
    def states(self) -> tuple[sp.Symbol, ...]:
        return tuple(sp.Symbol(n, real=True) for n in self.state_names)

    def assemble(self) -> VectorField:
        """The unrolled symbolic closed loop (every node and edge written out); for small N.

        It is built from the kernels by substitution, independently of the CasADi and C
        exports, so it serves as their reference."""
        t, g = self.template, self.graph
        n, e = t.node, t.edge
        X = self.states
        kn, ke = len(n.states), len(e.states)
        xn = [X[i * kn : (i + 1) * kn] for i in range(g.n_nodes)]
        off = g.n_nodes * kn
        xe = [X[off + j * ke : off + (j + 1) * ke] for j in range(g.n_edges)]
        ys = [n.output.xreplace(dict(zip(n.states, xn[i], strict=True))) for i in range(g.n_nodes)]
        acts = [sp.zeros(len(n.coupling), 1) for _ in range(g.n_nodes)]
        fields: list = [None] * (g.n_nodes + g.n_edges)
        for j, (h, tl) in enumerate(zip(g.head, g.tail, strict=True)):
            sub = dict(zip(e.states, xe[j], strict=True))
            sub |= dict(zip(e.head, ys[h], strict=True)) | dict(zip(e.tail, ys[tl], strict=True))
            fields[g.n_nodes + j] = e.field.xreplace(sub)
            acts[h] += e.to_head.xreplace(sub)
            acts[tl] += e.to_tail.xreplace(sub)
        for i in range(g.n_nodes):
            sub = dict(zip(n.states, xn[i], strict=True)) | dict(zip(n.coupling, acts[i], strict=True))
            fields[i] = n.field.xreplace(sub)
        H = sum(
            (n.hamiltonian.xreplace(dict(zip(n.states, xn[i], strict=True))) for i in range(g.n_nodes)),
            sp.Integer(0),
        ) + sum(
            (e.hamiltonian.xreplace(dict(zip(e.states, xe[j], strict=True))) for j in range(g.n_edges)),
            sp.Integer(0),
        )
        return VectorField(self.name, X, sp.Matrix.vstack(*fields), hamiltonian=H, params=t.params)

    def param_vector(self, params: Mapping | Sequence[float] | None) -> np.ndarray:
        """Parameter values in ``params`` order from a mapping (symbol or name) or a sequence."""
        ps = self.params
        if params is None:
            if ps:
                raise ExportError(f"params: no values given for {[s.name for s in ps]}")
            return np.zeros(0)
        if isinstance(params, Mapping):
            byname = {(k.name if isinstance(k, sp.Symbol) else str(k)): v for k, v in params.items()}
            unknown = sorted(set(byname) - {s.name for s in ps})
            missing = [s.name for s in ps if s.name not in byname]
            if unknown or missing:
                raise ExportError(f"params: unknown {unknown}, missing {missing}")
            vals = [float(byname[s.name]) for s in ps]
        else:
            vals = [float(v) for v in params]
            if len(vals) != len(ps):
                raise ExportError(f"params: expected {len(ps)} values, found {len(vals)}")
        v = np.asarray(vals, dtype=float)
        if not np.all(np.isfinite(v)):
            bad = [s.name for s, x in zip(ps, v, strict=True) if not np.isfinite(x)]
            raise ExportError(f"params: values of {bad} are not finite")
        check_assumptions(ps, list(v))
        return v


# ---------------------------------------------------------------------------- CasADi kernels


def _kernel_exprs(t: NetworkTemplate) -> dict[str, ca.SX]:
    """The kernels' SX inputs and outputs: node (x, a, p -> f, y, H), edge (xe, yh, yt, p ->
    f, w_head, w_tail, H)."""
    n, e = t.node, t.edge
    s = t.sizes
    X = {
        "x": ca.SX.sym("x", s["nx_node"]),
        "a": ca.SX.sym("a", s["n_coupling"]),
        "p": ca.SX.sym("p", len(t.params)),
        "xe": ca.SX.sym("xe", s["nx_edge"]),
        "yh": ca.SX.sym("yh", s["n_output"]),
        "yt": ca.SX.sym("yt", s["n_output"]),
    }

    def bind(syms, vec):
        return dict(zip(syms, ca.vertsplit(vec), strict=True)) if len(syms) else {}

    P = bind(t.params, X["p"])
    mp = bind(n.states, X["x"]) | bind(n.coupling, X["a"]) | P
    memo: dict = {}
    X["fn"] = ca.vertcat(*[_tr(v, mp, memo) for v in n.field])
    X["hn"] = ca.vertcat(*[_tr(v, mp, memo) for v in n.output])
    X["Hn"] = _tr(n.hamiltonian, mp, memo)
    me = bind(e.states, X["xe"]) | bind(e.head, X["yh"]) | bind(e.tail, X["yt"]) | P
    memo = {}
    X["fe"] = ca.vertcat(*[_tr(v, me, memo) for v in e.field])
    X["wh"] = ca.vertcat(*[_tr(v, me, memo) for v in e.to_head])
    X["wt"] = ca.vertcat(*[_tr(v, me, memo) for v in e.to_tail])
    X["He"] = _tr(e.hamiltonian, me, memo)
    return X


def _kernel_functions(t: NetworkTemplate, pre: str) -> dict[str, ca.Function]:
    """The per-node and per-edge CasADi kernels (and their dense Jacobian blocks)."""
    X = _kernel_exprs(t)
    xn, a, p, xe, yh, yt = (X[k] for k in ("x", "a", "p", "xe", "yh", "yt"))
    fn, hn, fe, wh, wt = (X[k] for k in ("fn", "hn", "fe", "wh", "wt"))
    d = ca.densify
    J = ca.jacobian
    return {
        "node_f": ca.Function(f"{pre}_node_f", [xn, a, p], [fn]),
        "node_y": ca.Function(f"{pre}_node_y", [xn, p], [hn]),
        "node_H": ca.Function(f"{pre}_node_H", [xn, p], [X["Hn"]]),
        "node_jac": ca.Function(f"{pre}_node_jac", [xn, a, p], [d(J(fn, xn)), d(J(fn, a)), d(J(hn, xn))]),
        "edge_f": ca.Function(f"{pre}_edge_f", [xe, yh, yt, p], [fe, wh, wt]),
        "edge_H": ca.Function(f"{pre}_edge_H", [xe, p], [X["He"]]),
        "edge_jac": ca.Function(
            f"{pre}_edge_jac",
            [xe, yh, yt, p],
            [d(J(v, w)) for v in (fe, wh, wt) for w in (xe, yh, yt)],
        ),
    }


def _structurally_nonzero(t: NetworkTemplate) -> dict[str, bool]:
    """Which Jacobian blocks of the kernels are structurally nonzero (zero blocks are skipped)."""
    X = _kernel_exprs(t)
    out = {"fn_a": ca.jacobian(X["fn"], X["a"]).nnz() > 0}
    for vn in ("fe", "wh", "wt"):
        for wn in ("xe", "yh", "yt"):
            out[f"{vn}_{wn}"] = ca.jacobian(X[vn], X[wn]).nnz() > 0 if X[wn].numel() else False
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
        return len(self.network.params)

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
    f, H, dHdt, k = _CASADI_EXPORTS.get_or_make((t.content_key, g, pre), lambda: _network_casadi(net, pre))
    return NetworkCasadi(net, f, H, dHdt, k)


_CASADI_EXPORTS = ContentLRU(8)
_KERNELS = ContentLRU(32)
"""The CasADi exports of :func:`network_casadi` by (template content, graph, prefix): a second
export of an equal network (a parameter sweep, a second ``simulate``) builds nothing."""


def _network_casadi(net: Network, pre: str) -> tuple[ca.Function, ca.Function, ca.Function, dict]:
    t, g = net.template, net.graph
    k = _KERNELS.get_or_make((t.content_key, pre), lambda: _kernel_functions(t, pre))
    s = t.sizes
    N, M = g.n_nodes, g.n_edges
    x = ca.MX.sym("x", net.n)
    u = ca.MX.sym("u", 0)
    p = ca.MX.sym("p", len(t.params))
    Xn = ca.reshape(x[: N * s["nx_node"]], s["nx_node"], N)
    Xe = ca.reshape(x[N * s["nx_node"] :], s["nx_edge"], M)
    Pn, Pe = ca.repmat(p, 1, N), ca.repmat(p, 1, M)
    Y = k["node_y"].map(N)(Xn, Pn)
    Sh = ca.DM(ca.Sparsity.triplet(N, M, list(g.head), list(range(M))), 1.0)
    St = ca.DM(ca.Sparsity.triplet(N, M, list(g.tail), list(range(M))), 1.0)
    Fe, Wh, Wt = k["edge_f"].map(M)(Xe, ca.mtimes(Y, Sh), ca.mtimes(Y, St), Pe)
    A = ca.mtimes(Wh, Sh.T) + ca.mtimes(Wt, St.T)
    Fn = k["node_f"].map(N)(Xn, A, Pn)
    xdot = ca.vertcat(ca.vec(Fn), ca.vec(Fe))
    H = ca.sum2(k["node_H"].map(N)(Xn, Pn)) + ca.sum2(k["edge_H"].map(M)(Xe, Pe))
    dHdt = ca.jtimes(H, x, xdot)
    return (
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
    subs = {
        "pre": pre,
        "PRE": pre.upper(),
        "name": c_comment(template.name),
        "max_steps": f"{MAX_STEPS}.0",
        "NXN": s["nx_node"],
        "NA": s["n_coupling"],
        "NY": s["n_output"],
        "NXE": s["nx_edge"],
        "NP": len(template.params),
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


_PLAN_FIELDS = ("dim", "soff", "doff", "nptr", "npos", "loff", "uoff", "uptr", "ua", "ub", "ut")


class _CPlan(ctypes.Structure):
    """The C ``<pre>_block_plan`` (field order as in ``network.h.in``)."""

    _fields_ = [
        ("nv", ctypes.c_long),
        *[(f, ctypes.POINTER(ctypes.c_long)) for f in _PLAN_FIELDS],
        ("nvals", ctypes.c_long),
        ("nnz", ctypes.c_long),
        ("dest", ctypes.POINTER(ctypes.c_long)),
    ]


_PLANS = ContentLRU(8)
"""Elimination plans by (template digest, graph): the symbolic factorisation is done once per
graph (its arrays are read-only, shared by every binding)."""


class CNetwork:
    """The compiled C of a :class:`NetworkTemplate` bound to a :class:`Graph` (ctypes)."""

    def __init__(self, gen: GeneratedNetworkC, library: Path, net: Network) -> None:
        self.gen, self.library, self.network = gen, library, net
        lib = ctypes.CDLL(str(library))
        pre = gen.prefix
        dp, lp, ip = (
            ctypes.POINTER(ctypes.c_double),
            ctypes.POINTER(ctypes.c_long),
            ctypes.POINTER(ctypes.c_int),
        )
        self._graph_t = ctypes.c_long * 2
        self._fn = {}
        for name, args, res in (
            ("work_size", [ctypes.c_long, ctypes.c_long], ctypes.c_ulong),
            ("rhs", [ctypes.c_long, ctypes.c_long, ip, ip, dp, dp, dp, ctypes.c_void_p], ctypes.c_int),
            ("hamiltonian", [ctypes.c_long, ctypes.c_long, ip, ip, dp, dp, ctypes.c_void_p], ctypes.c_double),
            ("jac_nnz", [ctypes.c_long, ctypes.c_long, ip, ip], ctypes.c_long),
            ("jac_pattern", [ctypes.c_long, ctypes.c_long, ip, ip, lp, lp], ctypes.c_int),
            ("jac_values", [ctypes.c_long, ctypes.c_long, ip, ip, dp, dp, dp, ctypes.c_void_p], ctypes.c_int),
            ("block_factor", [ctypes.c_void_p, dp, ctypes.c_double, dp, ip], ctypes.c_int),
            ("block_solve", [ctypes.c_void_p, dp, ip, dp], None),
            (
                "integrate_exact",
                [
                    ctypes.c_long,
                    ctypes.c_long,
                    ip,
                    ip,
                    ctypes.c_void_p,
                    *[ctypes.c_double] * 4,
                    ctypes.c_long,
                    dp,
                    dp,
                    dp,
                    ctypes.c_void_p,
                    dp,
                    dp,
                    ip,
                    lp,
                ],
                ctypes.c_int,
            ),
            (
                "integrate_bdf",
                [
                    ctypes.c_long,
                    ctypes.c_long,
                    ip,
                    ip,
                    ctypes.c_void_p,
                    dp,
                    ctypes.c_long,
                    ctypes.c_double,
                    ctypes.c_double,
                    dp,
                    dp,
                    dp,
                    ctypes.c_void_p,
                    dp,
                    dp,
                    dp,
                    ip,
                    lp,
                ],
                ctypes.c_int,
            ),
            (
                "integrate_adaptive",
                [
                    ctypes.c_long,
                    ctypes.c_long,
                    ip,
                    ip,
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
                    ctypes.c_long,
                    ctypes.c_long,
                    ip,
                    ip,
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
        self._work = ctypes.create_string_buffer(int(self._fn["work_size"](g.n_nodes, g.n_edges)))
        self._lib = lib

    def _g(self):
        ip = ctypes.POINTER(ctypes.c_int)
        g = self.network.graph
        return (g.n_nodes, g.n_edges, self._head.ctypes.data_as(ip), self._tail.ctypes.data_as(ip))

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
        self._fn["jac_pattern"](*self._g(), r.ctypes.data_as(lp), c.ctypes.data_as(lp))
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

    def vertex_layout(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Block size, state offset and kind (0 edge, 1 node) of every vertex of the block
        graph: the nodes ``0 .. N-1``, then the edges."""
        g, s = self.network.graph, self.network.template.sizes
        N, M = g.n_nodes, g.n_edges
        dims = np.concatenate([np.full(N, s["nx_node"]), np.full(M, s["nx_edge"])])
        offs = np.concatenate([np.arange(N) * s["nx_node"], N * s["nx_node"] + np.arange(M) * s["nx_edge"]])
        kinds = np.concatenate([np.ones(N, dtype=int), np.zeros(M, dtype=int)])
        return dims, offs, kinds

    @cached_property
    def block_plan(self) -> BlockPlan:
        """The elimination order and fill pattern of the exact Newton solve (once per graph)."""
        key = (self.network.template.content_key, self.network.graph)
        return _PLANS.get_or_make(key, lambda: block_plan(*self.vertex_layout(), *self.jacobian_pattern))

    @cached_property
    def _cplan(self) -> _CPlan:
        P = self.block_plan
        ptr = ctypes.POINTER(ctypes.c_long)
        return _CPlan(
            P.dim.size,
            *[getattr(P, f).ctypes.data_as(ptr) for f in _PLAN_FIELDS],
            P.nvals,
            P.dest.size,
            P.dest.ctypes.data_as(ptr),
        )

    def newton_solve(self, x, p, c: float, b) -> np.ndarray:
        """``(I - c df/dx(x)) v = b`` by the exact structured block LU (for tests and checks)."""
        r, _ = self.jacobian_pattern
        jac, xv, pv = np.zeros(r.size), self._x(x), self._pv(p)
        st = self._fn["jac_values"](*self._g(), self._p(xv), self._p(pv), self._p(jac), self._work)
        if st:
            raise ExportError(f"jacobian: {_NET_STATUS.get(st, st)}")
        lu, piv = np.zeros(max(1, self.block_plan.nvals)), np.zeros(self.network.n, dtype=np.intc)
        ip = ctypes.POINTER(ctypes.c_int)
        st = self._fn["block_factor"](
            ctypes.byref(self._cplan), self._p(jac), float(c), self._p(lu), piv.ctypes.data_as(ip)
        )
        if st:
            raise ExportError(f"block_factor: {_NET_STATUS.get(st, st)}")
        v = self._x(b).copy()
        self._fn["block_solve"](ctypes.byref(self._cplan), self._p(lu), piv.ctypes.data_as(ip), self._p(v))
        return v

    def integrate_exact(
        self, t, x0, p, rtol: float = 1e-6, atol: float = 1e-9, jac_reuse: int = 1, fixed: bool = False
    ):
        """Adaptive ROS34PW2 with the exact Jacobian and the structured block LU through the
        times ``t``; the Jacobian is kept for ``jac_reuse`` accepted steps and the factors
        while the step is unchanged. ``fixed=True``: no error control, one step per interval
        of the uniform grid ``t`` (for order tests). Returns (states at ``t``, status, stats
        dict: steps, rejected, rhs, jacobians, factorisations)."""
        tt = np.asarray(t, dtype=float).reshape(-1)
        if tt.size < 1 or np.any(np.diff(tt) <= 0) or not np.all(np.isfinite(tt)):
            raise ExportError("t: expected finite, strictly increasing times")
        h0 = 0.0
        if fixed:
            if tt.size > 1 and not np.allclose(np.diff(tt), tt[1] - tt[0], rtol=1e-12, atol=0.0):
                raise ExportError("t: fixed=True needs a uniform grid")
            rtol = atol = 1e300  # every step is accepted, and its size is the grid's
            h0 = float(tt[1] - tt[0]) if tt.size > 1 else 0.0
        if not isinstance(jac_reuse, (int, np.integer)) or isinstance(jac_reuse, bool) or jac_reuse < 1:
            raise ExportError(f"jac_reuse: expected a positive integer, found {jac_reuse!r}")
        x, pv = self._x(x0).copy(), self._pv(p)
        P = self.block_plan
        jac, lu = np.zeros(max(1, P.dest.size)), np.zeros(max(1, P.nvals))
        piv = np.zeros(self.network.n, dtype=np.intc)
        traj = np.zeros((tt.size, self.network.n))
        traj[0] = x
        h = ctypes.c_double(h0)
        stats = np.zeros(5, dtype=CLONG)
        lp, ip = ctypes.POINTER(ctypes.c_long), ctypes.POINTER(ctypes.c_int)
        st = 0
        for k in range(1, tt.size):
            st = self._fn["integrate_exact"](
                *self._g(),
                ctypes.byref(self._cplan),
                tt[k - 1],
                tt[k],
                float(rtol),
                float(atol),
                int(jac_reuse),
                self._p(x),
                self._p(pv),
                ctypes.byref(h),
                self._work,
                self._p(jac),
                self._p(lu),
                piv.ctypes.data_as(ip),
                stats.ctypes.data_as(lp),
            )
            if st:
                traj = traj[:k]
                break
            traj[k] = x
        names = ("steps", "rejected", "rhs", "jacobians", "factorisations")
        return traj, int(st), {n: int(v) for n, v in zip(names, stats, strict=True)}

    def integrate_bdf(self, t, x0, p, rtol: float = 1e-6, atol: float = 1e-9):
        """Variable-order (1-5), variable-step BDF with the exact Jacobian and the structured
        block LU, through the times ``t``. Returns (states at ``t``, status, stats dict:
        steps, rejected, rhs, jacobians, factorisations, newton_failures); on failure the
        states up to the last output time reached."""
        tt = np.ascontiguousarray(np.asarray(t, dtype=float).reshape(-1))
        if tt.size < 1 or np.any(np.diff(tt) <= 0) or not np.all(np.isfinite(tt)):
            raise ExportError("t: expected finite, strictly increasing times")
        x, pv = self._x(x0).copy(), self._pv(p)
        P, n = self.block_plan, self.network.n
        jac, lu = np.zeros(max(1, P.dest.size)), np.zeros(max(1, P.nvals))
        piv, bdf = np.zeros(n, dtype=np.intc), np.zeros(15 * n)
        traj = np.full((tt.size, n), np.nan)
        stats = np.zeros(6, dtype=CLONG)
        lp, ip = ctypes.POINTER(ctypes.c_long), ctypes.POINTER(ctypes.c_int)
        st = self._fn["integrate_bdf"](
            *self._g(),
            ctypes.byref(self._cplan),
            self._p(tt),
            tt.size,
            float(rtol),
            float(atol),
            self._p(x),
            self._p(pv),
            self._p(traj),
            self._work,
            self._p(bdf),
            self._p(jac),
            self._p(lu),
            piv.ctypes.data_as(ip),
            stats.ctypes.data_as(lp),
        )
        if st:
            reached = np.flatnonzero(np.all(np.isfinite(traj), axis=1))
            traj = traj[: (reached[-1] + 1 if reached.size else 1)]
        names = ("steps", "rejected", "rhs", "jacobians", "factorisations", "newton_failures")
        return traj, int(st), {n: int(v) for n, v in zip(names, stats, strict=True)}

    @staticmethod
    def status_message(code: int) -> str:
        return _NET_STATUS.get(code, f"status {code}")


_BUILDS = ContentLRU(32)
"""Generated and compiled network C by (template content, cache directory, flags, compiler);
the library itself lives in the content-addressed build cache (:mod:`phsym.build`)."""


def _build(template: NetworkTemplate, cache_dir, flags, compiler) -> tuple[GeneratedNetworkC, Path]:
    """Generate (into a temporary directory) and compile ``template``."""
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
        opts = (cache_dir, None if flags is None else tuple(flags), compiler)
        key = (net.template.content_key, *opts)
        gen, lib = _BUILDS.get_or_make(key, lambda: _build(net.template, *opts))
        if not is_verified(lib):  # the build cache was cleared or damaged meanwhile: build again
            _BUILDS.discard(key)
            gen, lib = _BUILDS.get_or_make(key, lambda: _build(net.template, *opts))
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
