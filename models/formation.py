"""The paper's formation closed loops as graph templates: one robot kernel (plant (6) with
law (12) and the front-end coupling input) and one edge kernel (the spring of (20) or the
dynamic extension (23) of law (24)), for any graph and any N without symbolic work per robot.

The node kernel is derived from the computed single-robot closed loop
(:func:`models.paper.heading_velocity_truth`), the edge kernel from (19), (23) and (24); the
unrolled :meth:`phsym.Network.assemble` of this template equals
:func:`models.paper.formation_truth` (tested), which is built the other way: laws written in
each robot's measurements.
"""

from __future__ import annotations

from functools import cache

import sympy as sp

import phsym as ph
from models import paper

__all__ = ["LAWS", "formation_network", "formation_template"]

LAWS = ("20", "24")


@cache  # pure: the same frozen template for the same options
def formation_template(
    law: str = "24",
    friction: str = "physical",
    potential_kind: str = "logcosh",
    feedforward: str = "compensate",
    references: bool = False,
    noise: bool = False,
) -> ph.NetworkTemplate:
    """Robot + edge kernels of the true closed loop of law (24) (or (20), which uses velocities).

    Node i: states (qbar, pbar) of (7); coupling input a_i = sum_j B_ij w_j; the law adds
    -G(phi_i) a_i to (12); output: the front-end velocity G(phi_i)^T v_i.
    Edge j: states zbar_j (and z^d_j for (24)); zbar_j' = y_head - y_tail (19);
    z^d_j' = K^c (zbar_j - K^d z^d_j) (23); w_j = K^f zbar_j + D^f K^c (zbar_j - K^d z^d_j) (24)
    or K^f zbar_j + D^f zbar_j' (20). Energy: H of (15) per robot plus (25) per edge.

    ``references=True`` adds each robot's reference point q* (``ref_x, ref_y``,
    q*' = v_f* (cos phi, sin phi)) as monitored node states, so that absolute positions
    q = q* + qbar can be reported; nothing depends on them.

    ``noise=True`` adds position-measurement errors (``noise_x, noise_y``) as node states
    with zero dynamics -- a sample-and-hold input that the simulation driver resets every
    sampling period. The laws then see the measured own position qbar + n_i and the measured
    relative front-end position zbar_j + n_head - n_tail (the plant stays exact); z^d
    integrates the measured zbar (23).

    Examples
    --------
    >>> t = formation_template()
    >>> t.sizes
    {'nx_node': 5, 'n_coupling': 2, 'n_output': 2, 'nx_edge': 4}
    """
    if law not in LAWS:
        raise ph.ModelError(f"law={law!r}: expected one of {LAWS}")
    P = paper.params()
    robot = paper.heading_velocity_truth(friction, potential_kind, feedforward)
    claim = paper.heading_velocity_claim(friction, potential_kind)
    qb, pb = robot.states[:3], robot.states[3:]
    phi = qb[2] + P["phi_star"]
    a = sp.symbols("a_x a_y", real=True)
    G = paper.front_map(phi)
    base = paper.wheeled_robot(friction).system
    (port,) = base.ports.values()
    g = port.g.xreplace({base.states[2]: phi})
    node_field = robot.field + g * (-G * sp.Matrix(a))
    node_states = list(robot.states)
    extra_out: list = []
    if references:
        ref = sp.symbols("ref_x ref_y", real=True)
        node_states += ref
        node_field = node_field.col_join(sp.Matrix([sp.cos(phi), sp.sin(phi)]) * P["v_star"])
    if noise:
        nz = sp.symbols("noise_x noise_y", real=True)
        node_states += nz
        # the position term -S^T dU/dqbar of (12) at the measured qbar + n: the noise enters
        # as -(cos phi, sin phi) . n in u_f (U is quadratic in qbar_x, qbar_y)
        u_noise = sp.Matrix([-(sp.cos(phi) * nz[0] + sp.sin(phi) * nz[1]), 0])
        node_field = (node_field[:5, 0] + g * u_noise).col_join(node_field[5:, 0])
        node_field = node_field.col_join(sp.zeros(2, 1))
        extra_out = list(nz)
    Mr = sp.diag(P["m"], P["I_cm"])
    v = Mr.inv() * (sp.Matrix(pb) + Mr * sp.Matrix([P["v_star"], 0]))
    node = ph.NodeKernel(
        states=tuple(node_states),
        coupling=a,
        field=sp.ImmutableMatrix(node_field),
        output=sp.ImmutableMatrix(sp.Matrix([*(G.T * v), *extra_out])),
        hamiltonian=claim.hamiltonian,
    )
    ny = 4 if noise else 2
    yh = sp.symbols(" ".join(f"yh_{k}" for k in range(ny)), real=True)
    yt = sp.symbols(" ".join(f"yt_{k}" for k in range(ny)), real=True)
    rel = sp.Matrix(yh[:2]) - sp.Matrix(yt[:2])
    ext = paper.edge_coupling(law)
    Kf = sp.diag(P["kf_x"], P["kf_y"])
    Df = sp.diag(P["df_x"], P["df_y"])
    zb = sp.Matrix(ext.states[:2])
    zm = zb + (sp.Matrix(yh[2:]) - sp.Matrix(yt[2:]) if noise else sp.zeros(2, 1))  # measured
    if law == "24":
        zd = sp.Matrix(ext.states[2:])
        Kc, Kd = sp.diag(P["kc_x"], P["kc_y"]), sp.diag(P["kd_x"], P["kd_y"])
        w = Kf * zm + Df * Kc * (zm - Kd * zd)
        field = sp.Matrix.vstack(rel, Kc * (zm - Kd * zd))
    else:
        w = Kf * zm + Df * rel
        field = rel
    edge = ph.EdgeKernel(
        states=ext.states,
        head=yh,
        tail=yt,
        field=field,
        to_head=w,
        to_tail=-w,
        hamiltonian=ext.hamiltonian,
    )
    used = set(node_field.free_symbols) | set(node.output.free_symbols) | set(claim.hamiltonian.free_symbols)
    used |= set(field.free_symbols) | set(w.free_symbols) | set(ext.hamiltonian.free_symbols)
    params = tuple(sorted(used & set(P.values()), key=lambda s: s.name))
    name = f"formation_{law}" + ("_refs" if references else "") + ("_noise" if noise else "")
    return ph.NetworkTemplate(name, node, edge, params)


def formation_network(graph, **options) -> ph.Network:
    """``formation_template(**options)`` on ``graph`` (a :class:`phsym.Graph`, an incidence
    matrix or a networkx graph), with the paper's graph checks
    (:func:`models.paper.check_formation_graph`: warns for a disconnected graph and for a cyclic
    graph that is not a ring)."""
    g = graph if isinstance(graph, ph.Graph) else ph.Graph.from_incidence(graph)
    paper.check_formation_graph(g)
    return formation_template(**options).on(g)
