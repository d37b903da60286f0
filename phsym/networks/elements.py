"""Element types of a templated network: :class:`NodeKernel` (what one agent does),
:class:`EdgeKernel` (what one coupling does) and :class:`NetworkTemplate` (node and edge
types, their shared and per-element parameters)."""

from __future__ import annotations

import dataclasses
import hashlib
import re
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from types import MappingProxyType
from typing import TYPE_CHECKING, Any

import numpy as np
import sympy as sp

from .. import _sym
from .._memo import derived
from .._states import continuity_problems
from ..errors import GraphError, ModelError, PHSymTypeError
from .graph import Graph

if TYPE_CHECKING:
    from .network import Network

__all__ = ["EdgeKernel", "NetworkTemplate", "NodeKernel"]


def _syms(values: Any, label: str, problems: list[str]) -> tuple[sp.Symbol, ...]:
    out = tuple(values)
    bad = [s for s in out if not isinstance(s, sp.Symbol) or s.is_real is not True]
    if bad:
        problems.append(f"{label}: {bad} must be real sympy Symbols")
    return out


_REAL = sp.Symbol("real", real=True).assumptions0
# the assumption named (the first that holds; the others it implies are not listed)
_SHOWN = ("zero", "positive", "negative", "integer", "rational", "nonnegative", "nonpositive", "nonzero")


def _restriction(s: sp.Symbol) -> str:
    """What ``s`` is declared beyond real (``"positive=True"``; ``""`` for a plain real)."""
    extra = {k: v for k, v in s.assumptions0.items() if _REAL.get(k) != v}
    main = [k for k in _SHOWN if extra.get(k) is True][:1] or sorted(extra)
    return ", ".join(f"{k}={extra[k]}" for k in main)


def _states(values: Any, label: str, problems: list[str]) -> tuple[sp.Symbol, ...]:
    """State symbols: real, with at most a sign assumption (see :mod:`phsym._states`)."""
    out = _syms(values, label, problems)
    problems.extend(continuity_problems(out, label))
    return out


def _ports(values: Any, label: str, problems: list[str]) -> tuple[sp.Symbol, ...]:
    """Port symbols (a node's coupling input, an edge's head and tail outputs): real, with no
    other assumption. They stand for the values of the other side's output, which is any real
    (a kernel fact proved for ``yh > 0`` says nothing about a node output of either sign)."""
    out = _syms(values, label, problems)
    for s in out:
        if not isinstance(s, sp.Symbol) or s.is_real is not True:
            continue
        flags = _restriction(s)
        if flags:
            problems.append(
                f"{label}: {s.name} is declared {flags}; a port symbol stands for any value of the other "
                f"side's output, so the proofs take it as any real: declare it Symbol({s.name!r}, real=True)"
            )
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
    """What one node does: ``x' = field(x, coupling, u, p)``, ``y = output(x, p)``, energy ``H(x, p)``.

    ``inputs``: the node's external inputs ``u`` (a leader's reference, a disturbance), real
    symbols with no other assumption, none by default. The field and the output may depend
    on them (an output measured with an error: what the edges see), the energy may not; the
    proofs then need the output to be the conjugate one of the coupling, which depends on no
    input (else the verdict is inconclusive). A network of the template takes them per node
    (``<u>_<i>``, 1-based, for the nodes chosen by ``inputs=`` of :meth:`NetworkTemplate.on`;
    the other nodes' are held at zero)."""

    states: tuple[sp.Symbol, ...]
    coupling: tuple[sp.Symbol, ...]
    field: Any
    output: Any
    hamiltonian: Any = 0
    inputs: tuple[sp.Symbol, ...] = ()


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
    xs = _states(n.states, f"{label}.states", problems)
    a = _ports(n.coupling, f"{label}.coupling", problems)
    u = _ports(n.inputs, f"{label}.inputs", problems)
    fn = _column(n.field, f"{label}.field", len(xs), problems)
    hn = _column(n.output, f"{label}.output", None, problems)
    Hn = _sym.as_expr(n.hamiltonian, f"{label}.hamiltonian", problems)
    _check_free(fn, set(xs) | set(a) | set(u) | P, f"{label}.field", problems)
    # an external input may reach the output (a measured output), the coupling may not (a loop)
    _check_free(hn, set(xs) | set(u) | P, f"{label}.output (no feed-through from {label}.coupling)", problems)
    _check_free(Hn, set(xs) | P, f"{label}.hamiltonian", problems)
    return NodeKernel(xs, a, fn, hn, Hn if Hn is not None else sp.Integer(0), u)


def _check_edge(label: str, e: EdgeKernel, na: int | None, P: set, problems: list[str]) -> EdgeKernel:
    xe = _states(e.states, f"{label}.states", problems)
    yh = _ports(e.head, f"{label}.head", problems)
    yt = _ports(e.tail, f"{label}.tail", problems)
    fe = _column(e.field, f"{label}.field", len(xe), problems)
    wh = _column(e.to_head, f"{label}.to_head", na, problems)
    wt = _column(e.to_tail, f"{label}.to_tail", na, problems)
    He = _sym.as_expr(e.hamiltonian, f"{label}.hamiltonian", problems)
    ein = set(xe) | set(yh) | set(yt) | P
    for name, obj in (("field", fe), ("to_head", wh), ("to_tail", wt)):
        _check_free(obj, ein, f"{label}.{name}", problems)
    _check_free(He, set(xe) | P, f"{label}.hamiltonian", problems)
    return EdgeKernel(xe, yh, yt, fe, wh, wt, He if He is not None else sp.Integer(0))


def _name_clashes(params, shared, nodes, edges) -> list[str]:
    """Shared parameters named like a per-element symbol of a network of this template
    (``<state>_<i>``, ``<p>_<i>`` for a per-node parameter, ``<p>_e<j>`` for a per-edge one,
    ``<u>_<i>`` for an external input, 1-based): on a graph with that element the two would
    be one sympy symbol (and one name in the exports). Checked once for every graph.
    Per-element names cannot collide with each other: their bases are declared once (see the
    ``declared twice`` check) and the index is the part after the last ``_``."""
    if not shared:
        return []
    in_nodes = set().union(*(_kernel_symbols(k) for _, k in nodes))
    in_edges = set().union(*(_kernel_symbols(k) for _, k in edges))
    own = [p for p in params if p not in shared]
    patterns = []  # (regex, what it names)
    for kind, kernels in (("node", nodes), ("edge", edges)):
        for _, k in kernels:
            for x in k.states:
                patterns.append(
                    (re.escape(x.name) + r"_[1-9][0-9]*", f"{kind} state {x.name!r} of {kind} <i>")
                )
    for _, k in nodes:
        for u in k.inputs:  # a network input <u>_<i> (Network.inputs)
            patterns.append((re.escape(u.name) + r"_[1-9][0-9]*", f"external input {u.name!r} of node <i>"))
    for p in own:
        if p in in_nodes:
            patterns.append(
                (re.escape(p.name) + r"_[1-9][0-9]*", f"per-node parameter {p.name!r} of node <i>")
            )
        if p in in_edges:
            patterns.append(
                (re.escape(p.name) + r"_e[1-9][0-9]*", f"per-edge parameter {p.name!r} of edge <j>")
            )
    out = []
    for s in shared:
        for rx, what in dict.fromkeys(patterns):
            if re.fullmatch(rx, s.name):
                out.append(
                    f"shared parameter {s.name!r} has the name of the {what} in a network (the two would be "
                    "one symbol): rename one"
                )
    return out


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

    The port symbols (``NodeKernel.coupling``, ``EdgeKernel.head`` / ``tail``) stand for the
    other side's values (the summed edge actions, the end nodes' outputs), which can be any
    real: they must be declared with ``real=True`` and no other assumption. States may carry a
    sign assumption (e.g. ``positive=True``; not ``integer=True``): every copy keeps it, and the
    proofs hold there.

    ``shared``: the parameters with one value for the whole network (default: all of them).
    With ``shared`` given, every other parameter has one value per node (if node kernels use
    it) or per edge (if edge kernels use it), given as arrays at run time
    (:meth:`Network.param_vector`); nothing is regenerated or recompiled for new values.
    A shared parameter may not have the name of a copy (``<state>_<i>``, ``<p>_<i>`` of a
    per-node, ``<p>_e<j>`` of a per-edge parameter), which would make the two one symbol.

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
        # every node type's inputs: the exports take them as per-node parameters of every node
        # (NetworkTemplate.inputs_as_params), so another type's state may not be named like one
        inputs = tuple(dict.fromkeys(u for _, k in nodes for u in k.inputs))
        for tn, kn in nodes:
            for te, ke in edges:
                names = [
                    s.name
                    for s in (*params, *kn.states, *kn.coupling, *inputs, *ke.states, *ke.head, *ke.tail)
                ]
                dup = sorted({x for x in names if names.count(x) > 1})
                if dup:
                    both = (
                        ""
                        if single_n and single_e
                        else f" ({lab('node', tn, single_n)}, {lab('edge', te, single_e)})"
                    )
                    msg = f"symbols {dup} are declared twice{both}"
                    if msg not in problems:
                        problems.append(msg)
        shared = params if self.shared is None else self._shared(params, nodes, edges, problems)
        problems += _name_clashes(params, shared, nodes, edges)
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
        given = [byname.get(x, x) if isinstance(x, str) else x for x in self.shared_params]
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
    def shared_params(self) -> tuple[sp.Symbol, ...]:
        """The shared parameters as resolved by construction (``shared=None`` means all of ``params``)."""
        if self.shared is None:
            raise PHSymTypeError(f"NetworkTemplate {self.name!r}: shared parameters were not resolved")
        return self.shared

    @property
    def per_node(self) -> tuple[sp.Symbol, ...]:
        """Parameters with one value per node (not shared, used by node kernels)."""
        return derived(self, "_phsym_per_node", self._sources(), lambda: self._per_element(self.node_kernels))

    @property
    def per_edge(self) -> tuple[sp.Symbol, ...]:
        """Parameters with one value per edge (not shared, used by edge kernels)."""
        return derived(self, "_phsym_per_edge", self._sources(), lambda: self._per_element(self.edge_kernels))

    def _per_element(self, kernels) -> tuple[sp.Symbol, ...]:
        # the kernels' free symbols (a sympy walk: about 1 ms per kernel), once per content
        used = set().union(*(_kernel_symbols(k) for k in kernels))
        return tuple(p for p in self.params if p not in self.shared_params and p in used)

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

    def _sources(self) -> tuple:
        """Every object the template's derived values are made from: its fields, its kernels and
        every kernel's fields (the keys of :func:`phsym._memo.derived`, compared by identity)."""
        kernels: tuple[NodeKernel | EdgeKernel, ...] = (*self.node_kernels, *self.edge_kernels)
        return (
            self.name,
            self.node,
            self.edge,
            self.params,
            self.shared,
            *self.node_types,
            *self.edge_types,
            *kernels,
            *(getattr(k, f.name) for k in kernels for f in dataclasses.fields(k)),
        )

    @property
    def content_key(self) -> str:
        """A sha256 digest of everything the exports depend on (name; every node and edge type's
        name and kernel; the parameters with their assumptions, and which are shared): equal
        templates built twice share it, any change gives another. The build caches are keyed
        on it, never on the object's identity.

        It is kept for the very fields and kernel fields it was computed from: a template
        changed behind its frozen dataclass's back (a private ``object.__setattr__`` on it or
        on one of its kernels) gets the digest of what it now holds, so no cache serves the
        build, plan or export of its old content."""
        return derived(self, "_phsym_content_key", self._sources(), self._content_key_now)

    def _content_key_now(self) -> str:
        nodes = tuple(
            (t, k.states, k.coupling, k.field, k.output, k.hamiltonian, *((k.inputs,) if k.inputs else ()))
            for t, k in zip(self.node_types, self.node_kernels, strict=True)
        )
        edges = tuple(
            (t, k.states, k.head, k.tail, k.field, k.to_head, k.to_tail, k.hamiltonian)
            for t, k in zip(self.edge_types, self.edge_kernels, strict=True)
        )
        parts = (self.name, nodes, edges, self.params, self.shared)
        return hashlib.sha256(sp.srepr(parts).encode()).hexdigest()

    @property
    def input_symbols(self) -> tuple[sp.Symbol, ...]:
        """The node types' external inputs (:attr:`NodeKernel.inputs`), each once, in the
        order of the types and of their declaration."""
        return tuple(dict.fromkeys(u for k in self.node_kernels for u in k.inputs))

    @property
    def inputs_as_params(self) -> NetworkTemplate:
        """This template with the node types' external inputs as per-node parameters (after
        :attr:`params`; the kernels take them like any other per-node value): what the C
        and CasADi exports of a network with inputs are built from, so the generated C has
        no input argument and a zero-order-hold input is a parameter vector per segment.
        ``self`` when there are no inputs. Kept for the sources it was made from (as
        :attr:`content_key`)."""
        return derived(self, "_phsym_inputs_as_params", self._sources(), self._inputs_as_params_now)

    def _inputs_as_params_now(self) -> NetworkTemplate:
        if not self.input_symbols:
            return self

        def plain(k: NodeKernel) -> NodeKernel:
            return NodeKernel(k.states, k.coupling, k.field, k.output, k.hamiltonian)

        node: Any = (
            plain(self.node)
            if isinstance(self.node, NodeKernel)
            else {t: plain(k) for t, k in zip(self.node_types, self.node_kernels, strict=True)}
        )
        edge: Any = self.edge if isinstance(self.edge, EdgeKernel) else dict(self.edge)
        return NetworkTemplate(
            f"{self.name}_u", node, edge, (*self.params, *self.input_symbols), self.shared_params
        )

    def on(
        self, graph: Graph | Any, node_type: Any = None, edge_type: Any = None, inputs: Any = None
    ) -> Network:
        """This template on ``graph`` (a :class:`Graph`, an incidence matrix or a networkx graph).

        ``node_type`` / ``edge_type`` give each element's type (needed when there are several):
        a sequence (one entry per node / edge, in graph order), a mapping from the element's
        0-based index, or a function of that index; each entry a type name or index.

        ``inputs``: which nodes take the node types' external inputs (:attr:`NodeKernel.inputs`)
        as network inputs; see :class:`Network`."""
        from .network import Network  # at run time: network.py imports this module

        g = graph if isinstance(graph, Graph) else Graph.from_incidence(graph)
        return Network(self, g, node_type, edge_type, inputs)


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
