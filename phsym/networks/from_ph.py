"""Templated networks from pH parts: :func:`ph_template` (node and edge types from
:class:`~phsym.PHSystem` s), :func:`network` (the one entry point: a graph, its element types,
shared and per-element parameters) and the unrolled pH composition of such a network."""

from __future__ import annotations

import dataclasses
import warnings
import weakref
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass
from typing import Any, Literal, overload

import numpy as np
import sympy as sp

from .. import _sym
from .._memo import derived
from ..errors import GraphError, ModelError, PHSymError, PHSymTypeError, PHSymWarning, PortError
from ..system import PHSystem
from .elements import EdgeKernel, NetworkTemplate, NodeKernel
from .graph import Graph
from .network import Network

__all__ = ["network", "ph_template", "unrolled_ph"]


@dataclass(frozen=True, eq=False)
class _Source:
    nodes: tuple[tuple[str, PHSystem], ...]
    edges: tuple[tuple[str, PHSystem], ...]
    node_port: str
    edge_port: str


# template -> the pH types it was made from (held weakly, like compose's provenance)
_SOURCES: weakref.WeakKeyDictionary[NetworkTemplate, _Source] = weakref.WeakKeyDictionary()


def _fresh(base: str, k: int, taken: set[str]) -> tuple[sp.Symbol, ...]:
    out = []
    for r in range(k):
        name = f"{base}_{r}" if k > 1 else base
        while name in taken:
            name += "_"
        taken.add(name)
        out.append(sp.Symbol(name, real=True))
    return tuple(out)


def _pH_types(value: PHSystem | Mapping[str, PHSystem], kind: str) -> tuple[tuple[str, PHSystem], ...]:
    if isinstance(value, PHSystem):
        return ((value.name, value),)
    if isinstance(value, Mapping) and value:
        bad = [k for k, v in value.items() if not isinstance(k, str) or not k or not isinstance(v, PHSystem)]
        if bad:
            raise PHSymTypeError(f"ph_template: {kind} types {bad!r} must map non-empty names to PHSystems")
        return tuple(value.items())
    raise PHSymTypeError(
        f"ph_template: {kind} must be a PHSystem or a non-empty mapping of type names to PHSystems, "
        f"found {type(value).__name__}"
    )


def ph_template(
    node: PHSystem | Mapping[str, PHSystem],
    edge: PHSystem | Mapping[str, PHSystem],
    node_port: str,
    edge_port: str,
    name: str | None = None,
    shared: Sequence[sp.Symbol | str] | None = None,
) -> NetworkTemplate:
    """A :class:`~phsym.NetworkTemplate` of pH agents on the nodes and pH couplings on the edges.

    Parameters
    ----------
    node, edge : PHSystem or mapping of type names to PHSystems
        The agent type(s) and the coupling type(s). Each has the port that connects it; all
        these ports have one dimension. A node type's other ports are its external inputs
        (:attr:`~phsym.NodeKernel.inputs`: the port's input symbols, in port order; the
        network takes them per node, see :func:`phsym.network`); an edge type may have no
        other port (damp or remove it first). Several types make a heterogeneous template
        (:meth:`~phsym.NetworkTemplate.on` then takes every element's type).
    node_port, edge_port : str
        The connecting ports (the same name in every node type, in every edge type).
    name : str, optional
        Template name (default ``"<node>_<edge>"``, the first types' names).
    shared : sequence of parameters (symbols or names), optional
        The parameters with one value for the whole network; every other one then has one
        value per node or per edge, given at run time (see :class:`~phsym.NetworkTemplate`).
        Default: all shared, as in :func:`phsym.network`.

    Returns
    -------
    NetworkTemplate
        With the nodes' states, the edges' states and the union of their parameters.

    Raises
    ------
    PortError
        A missing port, an edge port other than the connecting one, different port dimensions
        (the types are named).
    ModelError
        A node type and an edge type share state symbols.

    Examples
    --------
    >>> import phsym as ph
    >>> from phsym.models.components import mass, spring
    >>> tpl = ph.ph_template(mass("m"), spring("s"), "force", "in")
    >>> net = tpl.on(ph.Graph.line(3))
    >>> net.n, ph.verify(net).status
    (5, <Status.PROVED: 'proved'>)
    """
    nodes, edges = _pH_types(node, "node"), _pH_types(edge, "edge")
    problems: list[str] = []
    for label, types, pn in (("node", nodes, node_port), ("edge", edges, edge_port)):
        for _, s in types:
            if pn not in s.ports:
                known = ", ".join(repr(k) for k in s.ports) or "none"
                problems.append(f"{label} {s.name!r} has no port {pn!r}; its ports: {known}")
            others = [k for k in s.ports if k != pn]
            if others and label == "edge":
                problems.append(
                    f"edge {s.name!r}: ports {others} are not the connecting port {pn!r}; external inputs "
                    "are taken on node types only (terminate them with phsym.add_damper, or put the input "
                    "on a node)"
                )
    if problems:
        raise PortError(problems, context="ph_template")
    dims = [
        (label, s, pn, s.port(pn).dim)
        for label, types, pn in (("node", nodes, node_port), ("edge", edges, edge_port))
        for _, s in types
    ]
    if len({d for *_, d in dims}) > 1:
        if len(dims) == 2:
            (_, n0, _, d0), (_, e0, _, d1) = dims
            msg = (
                f"ph_template: node port {n0.name}.{node_port} has dimension {d0}, "
                f"edge port {e0.name}.{edge_port} has {d1}"
            )
        else:
            msg = "ph_template: the connecting ports must have one dimension; " + ", ".join(
                f"{label} {s.name}.{pn} has {d}" for label, s, pn, d in dims
            )
        raise PortError(msg)
    for _, ns in nodes:
        for _, es in edges:
            common = set(ns.states) & set(es.states)
            if common:
                problems.append(
                    f"node {ns.name!r} and edge {es.name!r} share the state symbols {_sym.names(common)} "
                    "(rename one with phsym.rename)"
                )
    problems += _param_clashes(nodes, edges)
    if problems:
        raise ModelError(problems, context="ph_template")
    nk, ek, params = _kernels(nodes, edges, node_port, edge_port, dims[0][3])
    tpl = NetworkTemplate(
        name or f"{nodes[0][1].name}_{edges[0][1].name}",
        nk[nodes[0][0]] if isinstance(node, PHSystem) else nk,
        ek[edges[0][0]] if isinstance(edge, PHSystem) else ek,
        params,
        None if shared is None else tuple(shared),
    )
    _SOURCES[tpl] = _Source(nodes, edges, node_port, edge_port)
    return tpl


def _domain_text(x: sp.Symbol) -> str:
    """``"M > 0"`` for a positive ``M``, ``"M real"`` for one with no narrower domain."""
    return ", ".join(_sym.declared_domain([x])) or f"{x.name} real"


def _param_clashes(nodes, edges) -> list[str]:
    """Parameters (and external inputs) of different types that share a name but are different
    symbols (their assumptions differ): the network names a parameter once, so one name may not
    stand for two symbols. One problem per name, listing each type's assumptions."""
    seen: dict[str, dict[sp.Symbol, list[str]]] = {}
    for label, types in (("node", nodes), ("edge", edges)):
        for _, s in types:
            for x in (*s.params, *s.inputs):
                seen.setdefault(x.name, {}).setdefault(x, []).append(f"{label} {s.name!r}")
    problems = []
    for name, syms in seen.items():
        if len(syms) > 1:
            which = "; ".join(
                f"{', '.join(dict.fromkeys(owners))}: {_domain_text(x)}" for x, owners in syms.items()
            )
            problems.append(
                f"parameter {name!r} is declared with different assumptions ({which}); the network "
                "names a parameter once: declare it with the same assumptions in every type, or "
                "rename one (phsym.rename)"
            )
    return problems


def _kernels(nodes, edges, node_port: str, edge_port: str, k: int):
    """The node and edge kernels (by type name) and the parameters of the pH types, wired as
    :func:`phsym.network` wires them (see :func:`ph_template`)."""
    taken = {x.name for _, s in (*nodes, *edges) for x in (*s.states, *s.params, *s.inputs)}
    a = _fresh("a", k, taken)
    yh = _fresh("yh", k, taken)
    yt = _fresh("yt", k, taken)
    rel = [h - t for h, t in zip(yh, yt, strict=True)]
    nk, ek = {}, {}
    params: list[sp.Symbol] = []
    for tname, s in nodes:
        fn = s.dynamics.xreplace(dict(zip(s.port(node_port).inputs, a, strict=True)))
        ext = tuple(u for name, port in s.ports.items() if name != node_port for u in port.inputs)
        nk[tname] = NodeKernel(s.states, a, fn, s.output(node_port), s.hamiltonian, ext)
        params += [x for x in s.params if x not in params]
    for tname, s in edges:
        fe = s.dynamics.xreplace(dict(zip(s.port(edge_port).inputs, rel, strict=True)))
        ye = s.output(edge_port)
        ek[tname] = EdgeKernel(s.states, yh, yt, fe, -ye, ye, s.hamiltonian)
        params += [x for x in s.params if x not in params]
    return nk, ek, tuple(params)


def _fields(k: NodeKernel | EdgeKernel) -> tuple:
    return tuple(
        sp.ImmutableMatrix(v) if isinstance(v, sp.MatrixBase) else (tuple(v) if isinstance(v, tuple) else v)
        for v in (getattr(k, f.name) for f in dataclasses.fields(k))
    )


def _source_of(t: NetworkTemplate) -> _Source | None:
    """The pH types ``t`` was made from by :func:`ph_template`, if it is still exactly what
    they make now (its kernels and parameters rebuilt from them and compared, like a
    derivation); else None (then ``t`` is proved from its kernels)."""
    src = _SOURCES.get(t)
    if src is None:
        return None
    try:
        k = src.nodes[0][1].port(src.node_port).dim
        nk, ek, params = _kernels(src.nodes, src.edges, src.node_port, src.edge_port, k)
    except (PHSymError, KeyError, ValueError, TypeError):  # a type changed: no longer makes kernels
        return None

    def names(made: dict, kernel: Any, types: tuple[str, ...]) -> bool:
        one = isinstance(kernel, (NodeKernel, EdgeKernel))
        return len(made) == 1 if one else tuple(made) == types

    same = (
        names(nk, t.node, t.node_types)
        and names(ek, t.edge, t.edge_types)
        and params == t.params
        and all(_fields(x) == _fields(y) for x, y in zip(nk.values(), t.node_kernels, strict=True))
        and all(_fields(x) == _fields(y) for x, y in zip(ek.values(), t.edge_kernels, strict=True))
    )
    return src if same else None


def unrolled_ph(net: Network) -> PHSystem | None:
    """The unrolled pH composition of a network of pH types (None for hand-written kernels):
    each element a copy of its type with states suffixed by its 1-based index and its own
    parameters substituted (``m`` -> ``m_3``, ``k`` -> ``k_e7``), composed by
    :func:`phsym.compose.network` on the graph's incidence matrix."""
    from ..compose import network as compose_network
    from ..compose import rename, substitute

    src = _source_of(net.template)
    if src is None:
        return None
    t, g = net.template, net.graph
    run = net.run_params
    ns, npn = len(t.shared_params), len(t.per_node)

    def copy(s: PHSystem, suffix: str, values: dict) -> PHSystem:
        own = {k: v for k, v in values.items() if k in s.params}
        return rename(substitute(s, own) if own else s, suffix)

    nodes = [
        copy(
            src.nodes[ti][1],
            str(i + 1),
            {x: run[ns + k * g.n_nodes + i] for k, x in enumerate(t.per_node)},
        )
        for i, ti in enumerate(net.node_type)
    ]
    edges = [
        copy(
            src.edges[tj][1],
            str(j + 1),
            {x: run[ns + npn * g.n_nodes + k * g.n_edges + j] for k, x in enumerate(t.per_edge)},
        )
        for j, tj in enumerate(net.edge_type)
    ]
    return compose_network(g.incidence(), nodes, edges, src.node_port, src.edge_port, name=net.name)


def external_outputs(net: Network, X: np.ndarray, pv: np.ndarray) -> dict[str, np.ndarray] | None:
    """The outputs conjugate to a network's external inputs along a trajectory: for every
    network input ``<u>_<i>`` (:attr:`Network.inputs`), the output ``y = g^T grad H`` of node
    ``i``'s port component that ``u`` drives, evaluated on the rows of ``X`` (output times x
    states) with ``pv`` (the values of :attr:`Network.params`). None for hand-written kernels
    (no port declares what an input's conjugate output is). So ``sum_u y_u u`` is the supply
    of the balance ``dH/dt = supply - dissipation`` of a network of pH types."""
    src = _source_of(net.template)
    if src is None:
        return None
    t, g = net.template, net.graph
    ns, shared, per_node = len(t.shared_params), t.shared_params, t.per_node
    node_off = net.offsets[0]
    X = np.atleast_2d(np.asarray(X, dtype=float))

    def make() -> dict[tuple[int, sp.Symbol], Any]:  # numpy functions, once per template
        fns = {}
        for ti, (_, system) in enumerate(src.nodes):
            for port in system.ports.values():
                for j, u in enumerate(port.inputs):
                    y = system.output(port)[j]
                    fns[ti, u] = _sym.lambdify([*system.states, *shared, *per_node], y)
        return fns

    made = derived(t, "_phsym_port_output_fns", t._sources(), make)
    out: dict[str, np.ndarray] = {}
    names = iter(net.inputs)
    for u, nodes in zip(t.input_symbols, net.input_nodes, strict=True):
        for i in nodes:
            ti = net.node_type[i]
            system = src.nodes[ti][1]
            vals = [pv[k] for k in range(ns)] + [pv[ns + k * g.n_nodes + i] for k in range(len(per_node))]
            cols = X[:, node_off[i] : node_off[i] + len(system.states)]
            args = [cols[:, c] for c in range(cols.shape[1])] + [np.full(X.shape[0], v) for v in vals]
            out[next(names).name] = np.broadcast_to(
                np.asarray(made[ti, u](*args), dtype=float), X.shape[:1]
            ).copy()
    return out


# ---------------------------------------------------------------------------- the entry point


def _graph_of(graph: Any) -> tuple[Graph, list, list]:
    """(Graph, node keys, edge keys): a :class:`Graph` (keys: indices), a networkx graph (its
    node labels and edge tuples), an edge list of ``(tail, head)`` pairs (labels in order of
    first appearance, or ``0..N-1`` when they are all integers, each in an edge) or an incidence matrix (keys:
    indices). Built in O(N + M) except for a dense incidence matrix, which is read once."""
    if isinstance(graph, Graph):
        return graph, list(range(graph.n_nodes)), list(range(graph.n_edges))
    if hasattr(graph, "nodes") and hasattr(graph, "edges") and not isinstance(graph, sp.MatrixBase):
        g = Graph.from_networkx(graph)
        return g, list(graph.nodes), [(e[0], e[1]) for e in graph.edges]
    if isinstance(graph, (sp.MatrixBase, np.ndarray)) or hasattr(graph, "tocoo"):
        g = _from_incidence(graph)
        return g, list(range(g.n_nodes)), list(range(g.n_edges))
    if isinstance(graph, Sequence) and not isinstance(graph, str):
        pairs = list(graph)
        bad = [i for i, e in enumerate(pairs) if not (isinstance(e, Sequence) and len(e) == 2)]
        if bad or not pairs:
            raise GraphError(
                "graph: an edge list must be a non-empty sequence of (tail, head) pairs"
                + (f"; entries {bad[:5]} are not pairs" if bad else "")
            )
        ends = [v for e in pairs for v in e]
        integers = all(isinstance(v, (int, np.integer)) and not isinstance(v, bool) for v in ends)
        if integers:
            if min(ends) < 0:
                raise GraphError(f"graph: node indices must be >= 0, found {min(ends)}")
            labels = list(range(int(max(ends)) + 1))
        else:
            labels = list(dict.fromkeys(ends))
        pos = {v: i for i, v in enumerate(labels)}
        g = Graph(len(labels), tuple(pos[e[1]] for e in pairs), tuple(pos[e[0]] for e in pairs))
        missing = sorted(set(range(len(labels))) - {int(v) for v in ends}) if integers else []
        if missing:
            # read as indices, robot ids 101..105 made 101 phantom nodes (fresh-user check of
            # session 16); a gap is more likely labels than isolated nodes
            raise GraphError(
                f"graph: an edge list of integers is read as node indices 0..{labels[-1]}, and nodes "
                f"{missing[:10]}{' ...' if len(missing) > 10 else ''} "
                f"({len(missing)} of {len(labels)}) are in no edge: for labels that are not 0..N-1 "
                "pass a networkx graph (networkx.Graph(edges) or DiGraph(edges)), whose labels name "
                "the nodes; for isolated nodes by index, a phsym.Graph"
            )
        return g, labels, [(e[0], e[1]) for e in pairs]
    raise PHSymTypeError(
        "network: graph must be a phsym.Graph, a networkx graph, an edge list of (tail, head) pairs or an "
        f"incidence matrix, found {type(graph).__name__}"
    )


def _from_incidence(B: Any) -> Graph:
    """An N x M incidence matrix (sympy, numpy or scipy sparse) from its nonzeros: each column
    one +1 (head) and one -1 (tail)."""
    if hasattr(B, "tocoo"):
        c = B.tocoo()
        shape, rows, cols, vals = c.shape, c.row, c.col, c.data
    elif isinstance(B, np.ndarray):
        if B.ndim != 2:
            raise GraphError(f"incidence matrix: expected 2 dimensions, found {B.ndim}")
        rows, cols = np.nonzero(B)
        shape, vals = B.shape, B[rows, cols]
    else:
        items = list(_sym.nonzero_items(B))
        shape = B.shape
        rows = np.array([i for i, _, _ in items], dtype=np.int64)
        cols = np.array([j for _, j, _ in items], dtype=np.int64)
        vals = [v for _, _, v in items]
    N, M = int(shape[0]), int(shape[1])
    head, tail = [-1] * M, [-1] * M
    problems: list[str] = []
    for i, j, v in zip(rows.tolist(), cols.tolist(), vals, strict=True):
        if v == 1 and head[j] < 0:
            head[j] = i
        elif v == -1 and tail[j] < 0:
            tail[j] = i
        else:
            problems.append(f"column {j + 1}: entry ({i + 1}, {j + 1}) = {v} (expected one +1 and one -1)")
    problems += [
        f"column {j + 1}: expected one +1 and one -1" for j in range(M) if head[j] < 0 or tail[j] < 0
    ]
    if problems:
        raise GraphError(problems[:10], context="incidence matrix")
    return Graph(N, tuple(head), tuple(tail))


def _element_types(spec: Any, keys: list, kind: str) -> tuple[dict[str, PHSystem], list[int]]:
    """({type name: PHSystem}, type index of each element) from one PHSystem, a mapping key ->
    PHSystem, a sequence (one per element) or a function of the key. Types are the distinct
    PHSystem objects (by identity)."""
    if isinstance(spec, PHSystem):
        systems = [spec] * len(keys)
    elif isinstance(spec, Mapping):
        missing = [k for k in keys if k not in spec]
        if missing:
            raise GraphError(f"{kind}s: no PHSystem for {kind}s {missing[:10]!r}")
        systems = [spec[k] for k in keys]
    elif isinstance(spec, Sequence) and not isinstance(spec, str):
        systems = list(spec)
        if len(systems) != len(keys):
            raise GraphError(f"{kind}s: the graph has {len(keys)} {kind}s, found {len(systems)} systems")
    elif callable(spec):
        systems = [spec(k) for k in keys]
    else:
        raise PHSymTypeError(
            f"{kind}s: expected a PHSystem, a mapping {kind} -> PHSystem, a sequence of them or a function "
            f"of the {kind}, found {type(spec).__name__}"
        )
    bad = sorted({type(s).__name__ for s in systems if not isinstance(s, PHSystem)})
    if bad:
        raise PHSymTypeError(f"{kind}s: expected PHSystem objects, found {bad}")
    if not systems:  # a graph without edges: the template still needs an edge type
        if not isinstance(spec, PHSystem):
            raise GraphError(
                f"{kind}s: the graph has no {kind}s, so a mapping, sequence or function gives no {kind} "
                "type; give one PHSystem"
            )
        return {spec.name: spec}, []
    index: dict[int, int] = {}
    types: dict[str, PHSystem] = {}
    out = []
    for s in systems:
        if id(s) not in index:
            tname = s.name
            while tname in types:
                tname += "_"
            index[id(s)] = len(types)
            types[tname] = s
        out.append(index[id(s)])
    if len(types) > 16:
        warnings.warn(
            f"{kind}s: {len(types)} distinct PHSystem objects, each a type with its own kernel (the code "
            "grows with them); return the same object for the elements of one type",
            PHSymWarning,
            stacklevel=3,
        )
    return types, out


@overload
def network(
    graph: Any,
    nodes: Any,
    edges: Any,
    node_port: str,
    edge_port: str,
    name: str = ...,
    *,
    shared: Sequence[sp.Symbol | str] | Literal[True] = ...,
    inputs: Mapping[Any, Any] | None = ...,
    unrolled: Literal[False] = ...,
) -> Network: ...


@overload
def network(
    graph: Any,
    nodes: Any,
    edges: Any,
    node_port: str,
    edge_port: str,
    name: str = ...,
    *,
    shared: Sequence[sp.Symbol | str] | Literal[True] = ...,
    inputs: Mapping[Any, Any] | None = ...,
    unrolled: Literal[True],
) -> PHSystem: ...


@overload
def network(
    graph: Any,
    nodes: Any,
    edges: Any,
    node_port: str,
    edge_port: str,
    name: str = ...,
    *,
    shared: Sequence[sp.Symbol | str] | Literal[True] = ...,
    inputs: Mapping[Any, Any] | None = ...,
    unrolled: bool = ...,
) -> Network | PHSystem: ...


def network(
    graph: Any,
    nodes: Any,
    edges: Any,
    node_port: str,
    edge_port: str,
    name: str = "network",
    *,
    shared: Sequence[sp.Symbol | str] | Literal[True] = (),
    inputs: Mapping[Any, Any] | None = None,
    unrolled: bool = False,
) -> Network | PHSystem:
    r"""pH agents on the nodes of a graph, pH couplings on its edges: one network, proved once
    per element type, exported with one kernel per type whatever N.

    Edge inputs are relative node outputs, ``u_E = (B^T \otimes I_k) y_N``, node inputs
    ``u_N = -(B \otimes I_k) y_E`` (a skew coupling: power-conserving for every graph).

    Parameters
    ----------
    graph : phsym.Graph, networkx graph, edge list or incidence matrix
        A networkx ``DiGraph`` orients edges tail -> head (an undirected graph as listed); an
        edge list is a sequence of ``(tail, head)`` pairs, whose nodes are numbered in order of
        first appearance, or, when all are integers, are the indices ``0..N-1`` (each in some
        edge: a gap is refused, pass ``networkx.Graph(edges)`` for integer labels such as robot
        ids); an incidence matrix (sympy, numpy or scipy sparse) has +1 at each edge's head
        and -1 at its tail. Per-node and per-edge arrays (parameters, ``x0``'s blocks, the
        result's columns) follow this order: a networkx graph's ``list(G.nodes)`` and
        ``list(G.edges)``, an edge list's order.
    nodes, edges : PHSystem, mapping, sequence or function
        One system for every element; a mapping from element (networkx node label or edge
        tuple, an edge list's node label or ``(tail, head)`` pair, else the 0-based index) to
        its system; a sequence (one per element); or a function of the element. Each distinct
        PHSystem object is one *type*.
    node_port, edge_port : str
        The connecting ports. An edge type has only that port; a node type's other ports are
        external inputs of the network (a leader's reference, a disturbance), see ``inputs``.
    name : str
    shared : parameters (symbols or names), or True
        Parameters with one value for the whole network; every other parameter has one value
        per element (``m`` of node 3 is ``m_3`` in :meth:`~phsym.Network.assemble`, ``k`` of
        edge 7 is ``k_e7``), given as arrays at run time. ``True``: all shared. A per-node
        parameter has a value for every node (nodes of types that do not use it ignore
        theirs), a per-edge one for every edge.
    inputs : mapping, optional
        Which nodes take the node types' other ports as network inputs: a mapping from a port
        name (or one of its input symbols, or its name) to the nodes that take it (node keys
        as for ``nodes``, or ``"all"``). Ports not named are held at zero on every node; a
        node not listed for a port has that input held at zero. Default: every node takes
        every port of its type. The network's inputs (:attr:`~phsym.Network.inputs`) are the
        port's input symbols suffixed with the 1-based node index (``u_d_3``, as in the
        unrolled composition), ordered by input, then node; :func:`phsym.simulate` takes them
        as ``inputs=`` (constant, :class:`~phsym.Samples` or a callable), and
        :func:`phsym.verify` proves ``dH/dt <= y^T u`` for them (``y`` the ports' conjugate
        outputs), from each node type's own passivity proof.
    unrolled : bool
        Return the unrolled composition (a :class:`~phsym.PHSystem` with every element written
        out, :func:`phsym.compose.network`) instead: for small N, and for parts with ports
        other than the connecting one (they become ports of the network). Every parameter is
        then shared, as the parts declare it. ``nodes`` and ``edges`` are taken as above; a
        part used more than once, or whose states share a name with another part's, has its
        states and port inputs suffixed with its 1-based index (``q_4`` for node 4), as the
        templated network's.

    Returns
    -------
    Network
        The templated network (``unrolled=False``).

    Examples
    --------
    >>> import networkx as nx
    >>> import phsym as ph
    >>> from phsym.models.components import mass, spring
    >>> team = ph.network(nx.star_graph(999), nodes=mass("m"), edges=spring("s"),
    ...                   node_port="force", edge_port="in", shared=("k",))
    >>> team.n, team.n_p, ph.verify(team).status
    (1999, 1001, <Status.PROVED: 'proved'>)

    A second port ``push`` on the masses, an external force on the first mass only:

    >>> pushed = ph.PHSystem("pushed", mass().states, mass().hamiltonian, [[0]],
    ...                      ports={"force": [[1]], "push": [[1]]}, params=mass().params)
    >>> line = ph.network([(0, 1), (1, 2)], pushed, spring("s"), "force", "in", inputs={"push": [0]})
    >>> line.inputs, ph.verify(line).claim
    ((u_push_1,), 'dH/dt <= y^T u (the external inputs) on every graph')
    >>> ph.network([(0, 1), (1, 2)], mass("m"), spring("s"), "force", "in").run_params
    (m_1, m_2, m_3, k_e1, k_e2)
    """
    if unrolled:
        if shared is not True and not (isinstance(shared, (tuple, list)) and len(shared) == 0):
            raise PHSymTypeError("network: unrolled=True shares every parameter; leave shared out")
        if inputs is not None:
            raise PHSymTypeError(
                "network: unrolled=True keeps every other port of every part as a port; leave inputs out"
            )
        from ..compose import network as unrolled_network

        def keyed(spec: Any) -> bool:
            return isinstance(spec, Mapping) or (callable(spec) and not isinstance(spec, PHSystem))

        if keyed(nodes) or keyed(edges):
            # a mapping or a function of the element, as for the templated network (a user's
            # function of the node was refused): resolved on the graph's own order of nodes and
            # edges, then composed as a sequence
            from ..compose import _instances

            g, nkeys, ekeys = _graph_of(graph)
            per: list[Any] = []
            for spec, keys, kind in ((nodes, nkeys, "node"), (edges, ekeys, "edge")):
                if keyed(spec):
                    types, idx = _element_types(spec, keys, kind)
                    systems = list(types.values())
                    # (a function may build a fresh system per element: each is suffixed)
                    spec = _instances([systems[t] for t in idx], every_shared=True)
                per.append(spec)
            return unrolled_network(g.incidence(), per[0], per[1], node_port, edge_port, name)
        if isinstance(graph, Graph):  # as documented above; the composition takes its incidence matrix
            graph = graph.incidence()
        elif _nested_sequence(graph):
            graph = _incidence_or_edge_list(graph)
        return unrolled_network(graph, nodes, edges, node_port, edge_port, name)
    for label, port in (("node_port", node_port), ("edge_port", edge_port)):
        if not isinstance(port, str):
            raise PHSymTypeError(f"network: {label} must be a port name (str), found {type(port).__name__}")
    if shared is not True and (isinstance(shared, (bool, str)) or not isinstance(shared, Iterable)):
        raise PHSymTypeError(
            f"network: shared must be True (every parameter shared) or a sequence of parameters (symbols "
            f"or names; () for none), found {shared!r}"
        )
    g, nkeys, ekeys = _graph_of(graph)
    if g.n_nodes > 1 and len(_sym.connected_components(g.n_nodes, zip(g.head, g.tail, strict=True))) > 1:
        # as the unrolled network warns (a user's random geometric graph fell apart silently)
        warnings.warn(
            f"network {name!r}: the graph is not connected; consensus/formation objectives need a "
            "connected graph",
            PHSymWarning,
            stacklevel=2,
        )
    ntypes, nidx = _element_types(nodes, nkeys, "node")
    etypes, eidx = _element_types(edges, ekeys, "edge")
    tpl = ph_template(
        ntypes if len(ntypes) > 1 else next(iter(ntypes.values())),
        etypes if len(etypes) > 1 else next(iter(etypes.values())),
        node_port,
        edge_port,
        name=name,
        shared=None if shared is True else tuple(shared),
    )
    return tpl.on(g, node_type=nidx, edge_type=eidx, inputs=_input_nodes(inputs, ntypes, node_port, nkeys))


def _nested_sequence(graph: Any) -> bool:
    """A plain sequence (a list of rows or of pairs), not a matrix, graph or string."""
    return (
        isinstance(graph, Sequence)
        and not isinstance(graph, (str, bytes, sp.MatrixBase))
        and not (hasattr(graph, "nodes") and hasattr(graph, "edges"))
    )


def _incidence_or_edge_list(graph: Sequence) -> sp.ImmutableMatrix:
    """A nested sequence for ``unrolled=True``: an incidence matrix (rows; as
    :func:`phsym.compose.network` reads it) or an edge list of ``(tail, head)`` pairs (as the
    templated network reads it). The two never overlap: a valid incidence matrix has an entry
    -1 in every column, and an edge list takes no negative node index; so at most one reading
    succeeds. Neither: both readings' problems are named."""
    from ..graphs import incidence_matrix

    try:
        return incidence_matrix(graph)
    except GraphError as as_matrix:
        try:
            return _graph_of(graph)[0].incidence()
        except (GraphError, PHSymTypeError) as as_edges:
            raise GraphError(
                [f"as an incidence matrix: {as_matrix}", f"as an edge list of pairs: {as_edges}"],
                context="network: graph is neither",
            ) from None


def _input_nodes(spec: Any, ntypes: dict[str, PHSystem], node_port: str, nkeys: list) -> Any:
    """``inputs=`` of :func:`network` as :attr:`Network.input_nodes` takes it: ports (or input
    symbols) to their input symbols' names, node keys to 0-based indices."""
    if spec is None:
        return None
    if not isinstance(spec, Mapping):
        raise PHSymTypeError(
            f"network: inputs must be a mapping from a port name to its nodes, found {type(spec).__name__}"
        )
    ports: dict[str, list[str]] = {}
    for s in ntypes.values():
        for pname, port in s.ports.items():
            if pname != node_port:
                for u in port.inputs:
                    ports.setdefault(pname, [])
                    if u.name not in ports[pname]:
                        ports[pname].append(u.name)
    inputs = {u for names in ports.values() for u in names}
    pos = {k: i for i, k in enumerate(nkeys)}
    out: dict[str, Any] = {}
    problems: list[str] = []
    for key, nodes in spec.items():
        name = key.name if isinstance(key, sp.Symbol) else key
        if name in ports:
            names = ports[name]
        elif name in inputs:
            names = [name]
        else:
            known = ", ".join(repr(p) for p in ports) or "none"
            problems.append(
                f"inputs: {key!r} is not a port of the node types other than {node_port!r} ({known})"
            )
            continue
        if isinstance(nodes, str) and nodes == "all":
            idx: Any = "all"
        else:
            many = isinstance(nodes, (Sequence, np.ndarray, range, set, frozenset))
            many = many and not isinstance(nodes, str)
            keys = list(nodes) if many else [nodes]
            missing = [k for k in keys if k not in pos]
            if missing:
                problems.append(f"inputs: {name}: {missing[:10]!r} are not nodes of the graph")
                continue
            idx = [pos[k] for k in keys]
        for u in names:
            out[u] = idx
    if problems:
        raise GraphError(problems, context="network")
    return out
