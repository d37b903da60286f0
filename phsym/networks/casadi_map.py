"""CasADi export of a templated network: one kernel per element type, ``map`` over the
elements of each type (:func:`network_casadi`). The kernels (per template) and the export (per
template, graph and element types) are kept in bounded LRU maps keyed on content
(:attr:`NetworkTemplate.content_key`), never on object identity."""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
from types import MappingProxyType

import casadi as ca
import numpy as np

from .._memo import ContentLRU
from ..casadi_export import ExportError, _tr, c_prefix
from .elements import EdgeKernel, NetworkTemplate, NodeKernel
from .network import Network

__all__ = ["NetworkCasadi", "network_casadi"]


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
    keyed ``<kind>_<what>`` with ``kind`` from :func:`_kernel_name`. A template with external
    inputs is exported as :attr:`NetworkTemplate.inputs_as_params` (the kernels take the inputs
    as per-node parameters)."""
    if t.input_symbols:
        raise ExportError(
            f"network template {t.name!r}: node inputs {[u.name for u in t.input_symbols]} are exported as "
            "per-node parameters: export template.inputs_as_params (network_casadi and phsym.simulate do)"
        )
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
    signatures of :class:`phsym.CasadiModel` (``u``: the network's external inputs,
    :attr:`Network.inputs`, empty without them): ``f(x, u, p) -> xdot``,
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
        return self.network.n_u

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
    >>> from phsym.models.formation import formation_template
    >>> from phsym.networks.graph import Graph
    >>> cas = network_casadi(formation_template().on(Graph.ring(3)))
    >>> cas.f.size1_out(0)
    27
    """
    t, g = net.template, net.graph
    pre = c_prefix(t.name, prefix)
    key = (t.content_key, g, net.node_type, net.edge_type, net.input_nodes, pre)

    def make() -> tuple[ca.Function, ca.Function, ca.Function, dict]:
        if t.input_symbols:
            return _with_inputs(net, network_casadi(net.with_inputs_as_params, prefix), pre)
        return _network_casadi(net, pre)

    f, H, dHdt, k = _CASADI_EXPORTS.get_or_make(key, make)
    return NetworkCasadi(net, f, H, dHdt, MappingProxyType(k))  # the cached kernels: read-only


def _with_inputs(
    net: Network, aug: NetworkCasadi, pre: str
) -> tuple[ca.Function, ca.Function, ca.Function, dict]:
    """``f(x, u, p)`` and ``dHdt(x, u, p)`` of a network with external inputs from the export of
    :attr:`Network.with_inputs_as_params` (whose parameter vector is :meth:`Network.run_vector`
    of ``p`` and ``u``: a constant selection matrix here)."""
    src, used = net._run_map
    S = ca.DM(ca.Sparsity.triplet(src.size, net.n_p + net.n_u, used.tolist(), src[used].tolist()), 1.0)
    x = ca.MX.sym("x", net.n)
    u = ca.MX.sym("u", net.n_u)
    p = ca.MX.sym("p", net.n_p)
    q = ca.mtimes(S, ca.vertcat(p, u))
    none = ca.MX(0, 1)
    xdot = aug.f(x, none, q)
    H = aug.H(x, ca.mtimes(S, ca.vertcat(p, ca.MX.zeros(net.n_u))))  # no input in H (NodeKernel refuses one)
    return (
        ca.Function(f"{pre}_f", [x, u, p], [xdot], ["x", "u", "p"], ["xdot"]),
        ca.Function(f"{pre}_H", [x, p], [H], ["x", "p"], ["H"]),
        ca.Function(f"{pre}_dHdt", [x, u, p], [ca.jtimes(H, x, xdot)], ["x", "u", "p"], ["dHdt"]),
        dict(aug.kernels),
    )


_CASADI_EXPORTS = ContentLRU(8)
"""The CasADi exports of :func:`network_casadi` by (template content, graph, element types,
prefix): a second export of an equal network (a parameter sweep, a second ``simulate``) builds
nothing."""
_KERNELS = ContentLRU(32)
"""The kernels of :func:`_kernel_functions` by (template content, prefix): shared by every graph."""


def _network_casadi(net: Network, pre: str) -> tuple[ca.Function, ca.Function, ca.Function, dict]:
    t, g = net.template, net.graph
    k = _KERNELS.get_or_make((t.content_key, pre), lambda: _kernel_functions(t, pre))
    het = t.heterogeneous
    N = g.n_nodes
    x = ca.MX.sym("x", net.n)
    u = ca.MX.sym("u", 0)
    p = ca.MX.sym("p", net.n_p)
    on, oe = net.offsets
    ns, npn = len(t.shared_params), len(t.per_node)

    def kernel_params(idx: np.ndarray, kind: str) -> ca.MX:
        """len(t.params) x len(idx): each element's kernel parameters, shared ones repeated"""
        if t.shared_params == t.params:
            return ca.repmat(p, 1, idx.size)
        group, base, count = (t.per_node, ns, N) if kind == "node" else (t.per_edge, ns + npn * N, g.n_edges)
        rows = []
        for s in t.params:
            if s in t.shared_params:
                rows.append(ca.repmat(p[t.shared_params.index(s)], 1, idx.size))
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
    for ti, ekern in enumerate(t.edge_kernels):
        idx = members(etype, ti)
        if not idx.size:
            continue
        ke, nx = _kernel_name("edge", ti, het), len(ekern.states)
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
    return (
        ca.Function(f"{pre}_f", [x, u, p], [xdot], ["x", "u", "p"], ["xdot"]),
        ca.Function(f"{pre}_H", [x, p], [H], ["x", "p"], ["H"]),
        ca.Function(f"{pre}_dHdt", [x, u, p], [dHdt], ["x", "u", "p"], ["dHdt"]),
        k,
    )
