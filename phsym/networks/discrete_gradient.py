"""The effort-form kernels of a network of pH element types, for the Gonzalez discrete gradient
in the generated C (:func:`dg_kernel_functions`).

For a network of pH types the energy ``H = sum_e H_e(x_e)`` is separable over the elements'
disjoint state blocks, so the per-element Gonzalez discrete gradients ``dgH_e(x_e, x_e')``
together are a discrete gradient of ``H``. The step solves ``(x' - x) / dt = F(xm, e)``, the
network vector field in *effort form*: every element ``x_e' = (J_e - R_e)(xm_e) e_e + g_e(xm_e)
u_e`` with ``e_e = dgH_e``, ``xm`` the midpoint, and the interconnection inputs ``u`` built from
the neighbours' outputs ``y = g^T e`` at the same efforts, so that the interconnection power
cancels exactly and ``H(x') - H(x) = -dt sum_e e_e^T R_e e_e`` up to round-off and the Newton
residual.

Kernels per node type (``<kind>`` as in :func:`phsym.networks.casadi_map._kernel_name`):

- ``<node>_grad_H(x, p) -> grad H``;
- ``<node>_dg_y(xm, e, p) -> y = g(xm)^T e``;
- ``<node>_dg_f(xm, e, a, p) -> ((J - R)(xm) e + g(xm) a, e^T R(xm) e)``;

per edge type ``<edge>_grad_H(x, p)`` and ``<edge>_dg_f(xm, e, yh, yt, p) -> ((J - R)(xm) e +
g(xm) (yh - yt), w_head = -g^T e, w_tail = g^T e, e^T R(xm) e)``, wired as
:func:`phsym.ph_template` wires the types.
"""

from __future__ import annotations

import hashlib
from typing import TYPE_CHECKING

import casadi as ca
import numpy as np
import sympy as sp

from ..casadi_export import _tr
from ..system import PHSystem
from .casadi_map import _bind, _kernel_name
from .elements import NetworkTemplate
from .from_ph import _source_of

if TYPE_CHECKING:
    from .network import Network

__all__ = ["dg_kernel_functions", "element_decay_rate", "is_ph_template", "ph_structure_key"]


def is_ph_template(template: NetworkTemplate) -> bool:
    """Whether ``template`` is exactly what :func:`phsym.ph_template` makes of its pH types (so
    its elements' ``J``, ``R``, ``g`` and ``H`` are known); hand-written kernels are not."""
    return _source_of(template) is not None


def ph_structure_key(template: NetworkTemplate) -> str | None:
    """A sha256 digest of what the discrete gradient's kernels depend on beyond
    :attr:`NetworkTemplate.content_key` (every type's ``J``, ``R`` and port ``g``: two pH types
    can make the same kernels ``f``, ``y``, ``H`` with other matrices), or None for a template
    that is not of pH types. The build cache is keyed on both."""
    src = _source_of(template)
    if src is None:
        return None
    parts = tuple(
        (s.J, s.R, s.port(port).g)
        for types, port in ((src.nodes, src.node_port), (src.edges, src.edge_port))
        for _, s in types
    )
    return hashlib.sha256(sp.srepr(parts).encode()).hexdigest()


def _effort_exprs(t: NetworkTemplate, s: PHSystem, port: str) -> dict[str, ca.SX]:
    """SX of one pH type in effort form: the midpoint ``xm``, the efforts ``e``, the port input
    ``u``, the parameters ``p``; ``f = (J - R)(xm) e + g(xm) u``, ``y = g(xm)^T e``,
    ``d = e^T R(xm) e``, and ``grad H`` at ``x``."""
    k = s.port(port).dim
    X = {
        "x": ca.SX.sym("x", s.n),
        "xm": ca.SX.sym("xm", s.n),
        "e": ca.SX.sym("e", s.n),
        "u": ca.SX.sym("u", k),
        "p": ca.SX.sym("p", len(t.params)),
    }
    par = _bind(t.params, X["p"])
    at_x = _bind(s.states, X["x"]) | par
    at_m = _bind(s.states, X["xm"]) | par
    mx: dict = {}
    mm: dict = {}

    def mat(M: sp.MatrixBase) -> ca.SX:
        rows, cols = M.shape
        out = ca.SX(rows, cols)
        for i in range(rows):
            for j in range(cols):
                if M[i, j] != 0:
                    out[i, j] = _tr(M[i, j], at_m, mm)
        return out

    JR, R, g = mat(s.J - s.R), mat(s.R), mat(s.port(port).g)
    e, u = X["e"], X["u"]
    X["f"] = ca.mtimes(JR, e) + ca.mtimes(g, u)
    X["y"] = ca.mtimes(g.T, e)
    X["d"] = ca.dot(e, ca.mtimes(R, e))
    X["grad_H"] = ca.vertcat(*[_tr(v, at_x, mx) for v in s.grad_H])
    return X


def dg_kernel_functions(t: NetworkTemplate, pre: str) -> dict[str, ca.Function] | None:
    """The effort-form kernels of the discrete gradient (see the module docstring), keyed
    ``<kind>_<what>``; None if ``t`` is not a template of pH types (:func:`is_ph_template`)."""
    src = _source_of(t)
    if src is None:
        return None
    het = t.heterogeneous
    out: dict[str, ca.Function] = {}
    for i, (_, s) in enumerate(src.nodes):
        X = _effort_exprs(t, s, src.node_port)
        kn = _kernel_name("node", i, het)
        out[f"{kn}_grad_H"] = ca.Function(f"{pre}_{kn}_grad_H", [X["x"], X["p"]], [X["grad_H"]])
        out[f"{kn}_dg_y"] = ca.Function(f"{pre}_{kn}_dg_y", [X["xm"], X["e"], X["p"]], [X["y"]])
        out[f"{kn}_dg_f"] = ca.Function(
            f"{pre}_{kn}_dg_f", [X["xm"], X["e"], X["u"], X["p"]], [X["f"], X["d"]]
        )
    for j, (_, s) in enumerate(src.edges):
        X = _effort_exprs(t, s, src.edge_port)
        ke = _kernel_name("edge", j, het)
        yh, yt = ca.SX.sym("yh", X["u"].numel()), ca.SX.sym("yt", X["u"].numel())
        f = ca.substitute(X["f"], X["u"], yh - yt)
        out[f"{ke}_grad_H"] = ca.Function(f"{pre}_{ke}_grad_H", [X["x"], X["p"]], [X["grad_H"]])
        out[f"{ke}_dg_f"] = ca.Function(
            f"{pre}_{ke}_dg_f", [X["xm"], X["e"], yh, yt, X["p"]], [f, -X["y"], X["y"], X["d"]]
        )
    return out


def _element_params(net: Network, pv: np.ndarray, kind: str, idx: np.ndarray) -> np.ndarray:
    """len(template.params) x len(idx): the kernel parameters of the elements ``idx`` of
    ``kind`` (``"node"`` or ``"edge"``) from the run-time vector ``pv`` (as the C's
    ``kparams``: shared values repeated, a per-element parameter of the other kind 0)."""
    t, g = net.template, net.graph
    ns, npn, N, M = len(t.shared_params), len(t.per_node), g.n_nodes, g.n_edges
    group, base, count = (t.per_node, ns, N) if kind == "node" else (t.per_edge, ns + npn * N, M)
    out = np.zeros((len(t.params), idx.size))
    for r, s in enumerate(t.params):
        if s in t.shared_params:
            out[r] = pv[t.shared_params.index(s)]
        elif s in group:
            out[r] = pv[base + group.index(s) * count + idx]
    return out


def element_decay_rate(net: Network, x: np.ndarray, pv: np.ndarray) -> float | None:
    """The largest decay rate of any element's own dissipation at ``x``: the largest
    eigenvalue of ``R_e(x_e) Hess H_e(x_e)`` over the nodes and edges (None if ``net`` is not of
    pH types, or a value is not finite). For a separable ``H`` with a positive definite Hessian
    and a lossless interconnection it bounds every decay rate ``-Re lambda`` of the
    linearisation ``(J - R) Hess H`` (the symmetric part of ``Q^(1/2) (J - R) Q^(1/2)`` is
    ``-Q^(1/2) R Q^(1/2)``), and it costs O(N) small eigenproblems instead of a dense one."""
    src = _source_of(net.template)
    if src is None:
        return None
    on, oe = net.offsets
    rate = 0.0
    groups = (
        ("node", src.nodes, np.asarray(net.node_type), on),
        ("edge", src.edges, np.asarray(net.edge_type), oe),
    )
    for kind, types, of_type, offs in groups:
        for ti, (_, s) in enumerate(types):
            idx = np.flatnonzero(of_type == ti)
            if not idx.size:
                continue
            xs = ca.SX.sym("x", s.n)
            ps = ca.SX.sym("p", len(net.template.params))
            mp = _bind(s.states, xs) | _bind(net.template.params, ps)
            memo: dict = {}
            H = _tr(s.hamiltonian, mp, memo)
            R = ca.SX(s.n, s.n)
            for i in range(s.n):
                for j in range(s.n):
                    if s.R[i, j] != 0:
                        R[i, j] = _tr(s.R[i, j], mp, memo)
            RQ = ca.Function("RQ", [xs, ps], [ca.densify(ca.mtimes(R, ca.hessian(H, xs)[0]))])
            X = x[(offs[idx][None, :] + np.arange(s.n)[:, None])]
            vals = np.array(RQ.map(idx.size)(X, _element_params(net, pv, kind, idx)))
            blocks = vals.reshape(s.n, idx.size, s.n).transpose(1, 0, 2)  # (elements, n, n)
            if not np.all(np.isfinite(blocks)):
                return None
            rate = max(rate, float(np.max(np.linalg.eigvals(blocks).real)))
    return rate
