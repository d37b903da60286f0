"""A template on a graph (:class:`Network`): element types, state and parameter layout, the
unrolled forms and the run-time parameter vector."""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
import sympy as sp

from .. import _sym
from .._memo import derived
from ..casadi_export import ExportError, check_assumptions
from ..errors import ModelError, PHSymTypeError
from ..vector_field import VectorField
from .elements import EdgeKernel, NetworkTemplate, NodeKernel, _type_index
from .graph import Graph

__all__ = ["Network"]


@dataclass(frozen=True, eq=False)
class Network:
    """A :class:`NetworkTemplate` on a :class:`Graph`, with the type of every node and edge
    (``node_type`` / ``edge_type``: 0-based type indices after construction; see
    :meth:`NetworkTemplate.on` for what they accept).

    ``input_nodes``: the nodes that take the node types' external inputs
    (:attr:`NodeKernel.inputs`) as network inputs. ``None`` (the default): every node whose
    type declares an input takes it. A mapping from input (symbol or name) to the 0-based
    nodes that take it (a sequence, or ``"all"``: every node whose type declares it):
    inputs not named are network inputs nowhere, and every input a node does not take is held
    at zero there (so a leader's reference on node 0 is ``{"r": [0]}``, with no zero columns
    for the others). After construction a tuple, per :attr:`NetworkTemplate.input_symbols`,
    of the sorted node indices. The network's inputs (:attr:`inputs`) are ``<u>_<i>``
    (1-based, like the per-node parameters), ordered by input, then by node.

    Examples
    --------
    A chain of masses whose first mass is pushed by an external force ``d``:

    >>> import sympy as sp
    >>> p, a, d, yh, yt, z = sp.symbols("p a d yh yt z", real=True)
    >>> m, k = sp.symbols("m k", positive=True)
    >>> node = NodeKernel((p,), (a,), [a + d], [p / m], hamiltonian=p**2 / (2 * m), inputs=(d,))
    >>> edge = EdgeKernel((z,), (yh,), (yt,), [yh - yt], [-k * z], [k * z], hamiltonian=k * z**2 / 2)
    >>> chain = NetworkTemplate("chain", node, edge, (m, k)).on(Graph.line(3), inputs={"d": [0]})
    >>> chain.inputs, chain.n_u
    ((d_1,), 1)
    """

    template: NetworkTemplate
    graph: Graph
    node_type: tuple[int, ...] | Any = None
    edge_type: tuple[int, ...] | Any = None
    input_nodes: tuple[tuple[int, ...], ...] | Any = None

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
        object.__setattr__(self, "input_nodes", self._input_nodes(self.input_nodes))

    def _input_nodes(self, spec: Any) -> tuple[tuple[int, ...], ...]:
        """The resolved :attr:`input_nodes` (see the class docstring); every problem named at once."""
        t, g = self.template, self.graph
        syms = t.input_symbols
        kernels = t.node_kernels
        has = [[i for i in range(g.n_nodes) if u in kernels[self.node_type[i]].inputs] for u in syms]
        if spec is None:
            return tuple(tuple(h) for h in has)
        if isinstance(spec, tuple) and len(spec) == len(syms) and all(isinstance(v, tuple) for v in spec):
            spec = dict(zip(syms, spec, strict=True))  # the resolved form (a copy, a pickle)
        if not isinstance(spec, Mapping):
            raise PHSymTypeError(
                "inputs: expected a mapping from an input (symbol or name) to its nodes (0-based, or 'all'), "
                f"found {type(spec).__name__}"
            )
        byname = {u.name: k for k, u in enumerate(syms)}
        chosen: list[list[int]] = [[] for _ in syms]
        problems: list[str] = []
        for key, nodes in spec.items():
            name = key.name if isinstance(key, sp.Symbol) else key
            if not isinstance(name, str) or name not in byname:
                problems.append(
                    f"inputs: {key!r} is not an input of the node types (they have "
                    f"{[u.name for u in syms] or 'none'})"
                )
                continue
            k = byname[name]
            if isinstance(nodes, str) and nodes == "all":
                chosen[k] = has[k]
                continue
            try:
                many = isinstance(nodes, (Sequence, np.ndarray, range)) and not isinstance(nodes, str)
                idx = [int(i) for i in (nodes if many else [nodes])]
            except (TypeError, ValueError):
                problems.append(f"inputs: {name}: expected node indices (0-based) or 'all', found {nodes!r}")
                continue
            bad = [i for i in idx if not 0 <= i < g.n_nodes]
            if bad:
                problems.append(f"inputs: {name}: nodes {bad[:10]} are not in the graph (0..{g.n_nodes - 1})")
                continue
            lacking = [i for i in idx if i not in has[k]]
            if lacking:
                problems.append(
                    f"inputs: {name}: nodes {lacking[:10]} (0-based) are of types without the input {name!r}"
                )
                continue
            chosen[k] = sorted(set(idx))
        if problems:
            raise ModelError(problems, context=f"network {self.name!r}")
        return tuple(tuple(c) for c in chosen)

    @property
    def name(self) -> str:
        return f"{self.template.name}_{self.graph.n_nodes}"

    def _sources(self) -> tuple:
        """What the layout (:attr:`offsets`, :attr:`n`, :attr:`states`, ...) is made from: the
        fields and the template's digest, which follows its kernels (the keys of
        :func:`phsym._memo.derived`, compared by identity): a network or template changed
        behind its frozen dataclass's back gets the layout of what it now holds."""
        t, g = self.template, self.graph
        return (
            t,
            g,
            g.n_nodes,
            g.head,
            g.tail,
            self.node_type,
            self.edge_type,
            self.input_nodes,
            t.content_key,
        )

    @property
    def offsets(self) -> tuple[np.ndarray, np.ndarray]:
        """Start of every node's and every edge's states in the state vector (node states first,
        then edge states)."""
        return derived(self, "_phsym_offsets", self._sources(), self._offsets_now)

    def _offsets_now(self) -> tuple[np.ndarray, np.ndarray]:
        t = self.template
        nxn = np.array([len(k.states) for k in t.node_kernels], dtype=np.int64)[list(self.node_type)]
        nxe = np.array([len(k.states) for k in t.edge_kernels], dtype=np.int64)[list(self.edge_type)]
        on = np.concatenate(([0], np.cumsum(nxn)))
        oe = on[-1] + np.concatenate(([0], np.cumsum(nxe)))
        out = on[:-1], oe[:-1]
        for a in out:
            a.flags.writeable = False  # kept and shared: read-only
        return out

    @property
    def n(self) -> int:
        """The number of states."""
        return derived(self, "_phsym_n", self._sources(), self._n_now)

    def _n_now(self) -> int:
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
        return len(t.shared_params) + g.n_nodes * len(t.per_node) + g.n_edges * len(t.per_edge)

    @property
    def run_params(self) -> tuple[sp.Symbol, ...]:
        """The symbols of the run-time parameter vector (its order): shared parameters as
        declared, then ``<p>_<i>`` for node ``i`` and ``<p>_e<j>`` for edge ``j`` (1-based),
        with the assumptions of ``p``."""
        return derived(self, "_phsym_run_params", self._sources(), self._run_params_now)

    def _run_params_now(self) -> tuple[sp.Symbol, ...]:
        t, g = self.template, self.graph

        def copy(s: sp.Symbol, name: str) -> sp.Symbol:
            return sp.Symbol(name, **s.assumptions0)

        out = list(t.shared_params)
        out += [copy(s, f"{s.name}_{i}") for s in t.per_node for i in range(1, g.n_nodes + 1)]
        out += [copy(s, f"{s.name}_e{j}") for s in t.per_edge for j in range(1, g.n_edges + 1)]
        return tuple(out)

    @property
    def inputs(self) -> tuple[sp.Symbol, ...]:
        """The network's external inputs: ``<u>_<i>`` for every input ``u`` of the node types
        (:attr:`NetworkTemplate.input_symbols` order) and every node ``i`` (1-based) that takes
        it (:attr:`input_nodes`); real, like the kernels' inputs."""
        return derived(self, "_phsym_inputs", self._sources(), self._inputs_now)

    def _inputs_now(self) -> tuple[sp.Symbol, ...]:
        syms = self.template.input_symbols
        return tuple(
            sp.Symbol(f"{u.name}_{i + 1}", **u.assumptions0)
            for u, nodes in zip(syms, self.input_nodes, strict=True)
            for i in nodes
        )

    @property
    def n_u(self) -> int:
        """The number of external inputs (:attr:`inputs`)."""
        return len(self.inputs)

    @property
    def with_inputs_as_params(self) -> Network:
        """This network on :attr:`NetworkTemplate.inputs_as_params`: the external inputs of every
        node as per-node parameters (zero where a node does not take one); its parameter
        vector is :meth:`run_vector`. ``self`` when the template has no inputs."""
        return derived(self, "_phsym_with_inputs_as_params", self._sources(), self._with_inputs_as_params_now)

    def _with_inputs_as_params_now(self) -> Network:
        t = self.template
        if not t.input_symbols:
            return self
        return Network(t.inputs_as_params, self.graph, self.node_type, self.edge_type)

    @property
    def _run_map(self) -> tuple[np.ndarray, np.ndarray]:
        """For each entry of :meth:`with_inputs_as_params`' parameter vector: its index in this
        network's parameter vector, else (offset by ``n_p``) in the input vector, else -1 (an
        input a node does not take: zero)."""
        return derived(self, "_phsym_run_map", self._sources(), self._run_map_now)

    def _run_map_now(self) -> tuple[np.ndarray, np.ndarray]:
        aug = self.with_inputs_as_params
        own = {s.name: k for k, s in enumerate(self.run_params)}
        own |= {u.name: self.n_p + k for k, u in enumerate(self.inputs)}
        src = np.array([own.get(s.name, -1) for s in aug.run_params], dtype=np.int64)
        return src, np.flatnonzero(src >= 0)

    def run_vector(self, p: np.ndarray, u: np.ndarray) -> np.ndarray:
        """The parameter vector of :attr:`with_inputs_as_params` from this network's parameter
        vector ``p`` (:meth:`param_vector`) and input vector ``u`` (:attr:`inputs` order)."""
        pu = np.concatenate([np.asarray(p, dtype=float).reshape(-1), np.asarray(u, dtype=float).reshape(-1)])
        if pu.size != self.n_p + self.n_u:
            raise ExportError(
                f"network {self.name!r}: expected {self.n_p} parameters and {self.n_u} inputs, "
                f"found {pu.size} values"
            )
        src, used = self._run_map
        out = np.zeros(src.size)
        out[used] = pu[src[used]]
        return out

    def node_kernel(self, i: int) -> NodeKernel:
        """The kernel of node ``i`` (0-based)."""
        return self.template.node_kernels[self.node_type[i]]

    def edge_kernel(self, j: int) -> EdgeKernel:
        """The kernel of edge ``j`` (0-based)."""
        return self.template.edge_kernels[self.edge_type[j]]

    @property
    def state_names(self) -> tuple[str, ...]:
        """``<node state>_<i>`` then ``<edge state>_<j>`` (1-based)."""
        return derived(self, "_phsym_state_names", self._sources(), self._state_names_now)

    def _state_names_now(self) -> tuple[str, ...]:
        t = self.template
        nk, ek = t.node_kernels, t.edge_kernels
        out = [f"{s.name}_{i + 1}" for i, ti in enumerate(self.node_type) for s in nk[ti].states]
        out += [f"{s.name}_{j + 1}" for j, tj in enumerate(self.edge_type) for s in ek[tj].states]
        return tuple(out)

    @property
    def states(self) -> tuple[sp.Symbol, ...]:
        """The state symbols (:attr:`state_names`), each with the assumptions of its kernel's
        state: a type's state declared ``positive=True`` is positive in every copy, so the
        unrolled forms (:meth:`assemble`, :meth:`vector_field`) live on the domain the proofs
        (:func:`phsym.verify`) are about. That the flow keeps the states in that domain is not
        proved."""
        return derived(self, "_phsym_states", self._sources(), self._states_now)

    def _states_now(self) -> tuple[sp.Symbol, ...]:
        t = self.template
        nk, ek = t.node_kernels, t.edge_kernels
        kernel = [s for ti in self.node_type for s in nk[ti].states]
        kernel += [s for tj in self.edge_type for s in ek[tj].states]
        return tuple(sp.Symbol(n, **s.assumptions0) for n, s in zip(self.state_names, kernel, strict=True))

    def assemble(self) -> Any:
        """The unrolled form (every node and edge written out); for small N.

        A network of pH types (:func:`phsym.network`, :func:`phsym.ph_template`) gives the
        unrolled :class:`~phsym.PHSystem` (every element's states suffixed ``_<i>``, its own
        parameters ``<p>_<i>`` / ``<p>_e<j>``, shared ones kept once; its proof cites the
        types'), any other template the :meth:`vector_field`."""
        from .from_ph import unrolled_ph

        ph_form = unrolled_ph(self)
        return self.vector_field() if ph_form is None else ph_form

    def vector_field(self) -> VectorField:
        """The unrolled symbolic closed loop as a :class:`~phsym.VectorField`; for small N.
        Its parameters are :attr:`run_params`, then the external :attr:`inputs` (a
        :class:`~phsym.VectorField` has no inputs; the inputs a node does not take are zero).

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
        ns, pn, pe = len(t.shared_params), t.per_node, t.per_edge
        N, M = g.n_nodes, g.n_edges

        def node_p(i: int) -> dict:
            return {s: run[ns + k * N + i] for k, s in enumerate(pn)}

        def edge_p(j: int) -> dict:
            return {s: run[ns + len(pn) * N + k * M + j] for k, s in enumerate(pe)}

        names = [*self.state_names, *(s.name for s in run), *(u.name for u in self.inputs)]
        if len(set(names)) != len(names):  # excluded by NetworkTemplate; one symbol must not mean two things
            clash = sorted({x for x in names if names.count(x) > 1})
            raise ModelError(f"states and parameters {clash} share names: rename one")
        taken = {(u, i) for u, nodes in zip(t.input_symbols, self.input_nodes, strict=True) for i in nodes}

        def node_u(i: int) -> dict:
            """node i's external inputs: its network inputs, or zero where it takes none"""
            return {
                u: sp.Symbol(f"{u.name}_{i + 1}", **u.assumptions0) if (u, i) in taken else sp.Integer(0)
                for u in nk[i].inputs
            }

        ys = [
            nk[i].output.xreplace(dict(zip(nk[i].states, xn[i], strict=True)) | node_p(i) | node_u(i))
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
            sub |= node_u(i)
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
        F = sp.Matrix.vstack(*fields)
        return VectorField(self.name, X, F, hamiltonian=H, params=(*run, *self.inputs))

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
            groups = (
                (t.shared_params, None, ""),
                (t.per_node, g.n_nodes, "node"),
                (t.per_edge, g.n_edges, "edge"),
            )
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
        bad = np.flatnonzero(~np.isfinite(v))
        if bad.size:
            raise ExportError(f"params: values of {[self._run_name(i) for i in bad[:10]]} are not finite")
        self._check_assumptions(v)
        return v

    def _run_name(self, i: int) -> str:
        """The name of entry ``i`` of the run-time parameter vector (see :attr:`run_params`)."""
        t, g = self.template, self.graph
        ns, N, M = len(t.shared_params), g.n_nodes, g.n_edges
        if i < ns:
            return t.shared_params[i].name
        i -= ns
        if i < len(t.per_node) * N:
            return f"{t.per_node[i // N].name}_{i % N + 1}"
        i -= len(t.per_node) * N
        return f"{t.per_edge[i // M].name}_e{i % M + 1}"

    def check_states(self, x: np.ndarray, label: str = "x0") -> None:
        """Each state value satisfies the assumptions of its kernel's state (a type's state
        declared ``positive=True`` is positive in every copy), vectorised over the copies of
        each element state, as :func:`phsym.casadi_export.check_assumptions` does one by one.

        Raises
        ------
        ExportError
            Naming the first offending states (``q_2``) of each element state.
        """
        t = self.template
        x = np.asarray(x, dtype=float).reshape(-1)
        names = self.state_names
        problems = []
        groups: tuple[tuple[np.ndarray, np.ndarray, tuple[NodeKernel | EdgeKernel, ...]], ...] = (
            (self.offsets[0], np.asarray(self.node_type), t.node_kernels),
            (self.offsets[1], np.asarray(self.edge_type), t.edge_kernels),
        )
        for offs, types, kernels in groups:
            for ti, kern in enumerate(kernels):
                where = offs[types == ti]
                for k, s in enumerate(kern.states):
                    idx = where + k
                    problems += [
                        f"{label}: {names[idx[i]]} = {float(x[idx[i]])!r} violates its assumption {flag} "
                        "(proofs use it)"
                        for i, flag in _sym.domain_violations(s, x[idx])
                    ]
        if problems:
            raise ExportError(problems)

    def _check_assumptions(self, v: np.ndarray) -> None:
        """Each value satisfies its parameter's assumptions (vectorised per parameter; the
        first offending elements are named, as :func:`phsym.casadi_export.check_assumptions`)."""
        t, g = self.template, self.graph
        ns, N, M = len(t.shared_params), g.n_nodes, g.n_edges
        check_assumptions(t.shared_params, list(v[:ns]))
        problems = []
        blocks = [(s, ns + k * N, N) for k, s in enumerate(t.per_node)]
        blocks += [(s, ns + len(t.per_node) * N + k * M, M) for k, s in enumerate(t.per_edge)]
        for s, start, count in blocks:
            vals = v[start : start + count]
            problems += [
                f"params: {self._run_name(start + i)} = {float(vals[i])!r} violates its assumption {flag} "
                "(proofs use it)"
                for i, flag in _sym.domain_violations(s, vals)
            ]
        if problems:
            raise ExportError(problems)
