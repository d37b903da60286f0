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

__all__ = ["LAWS", "formation_template"]

LAWS = ("20", "24")


@cache  # pure: the same frozen template for the same options
def formation_template(
    law: str = "24",
    friction: str = "physical",
    potential_kind: str = "logcosh",
    feedforward: str = "compensate",
) -> ph.NetworkTemplate:
    """Robot + edge kernels of the true closed loop of law (24) (or (20), which uses velocities).

    Node i: states (qbar, pbar) of (7); coupling input a_i = sum_j B_ij w_j; the law adds
    -G(phi_i) a_i to (12); output: the front-end velocity G(phi_i)^T v_i.
    Edge j: states zbar_j (and z^d_j for (24)); zbar_j' = y_head - y_tail (19);
    z^d_j' = K^c (zbar_j - K^d z^d_j) (23); w_j = K^f zbar_j + D^f K^c (zbar_j - K^d z^d_j) (24)
    or K^f zbar_j + D^f zbar_j' (20). Energy: H of (15) per robot plus (25) per edge.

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
    (port,) = paper.wheeled_robot(friction).system.ports.values()
    g = port.g.xreplace({paper.wheeled_robot(friction).system.states[2]: phi})
    node_field = sp.ImmutableMatrix(robot.field + g * (-G * sp.Matrix(a)))
    Mr = sp.diag(P["m"], P["I_cm"])
    v = Mr.inv() * (sp.Matrix(pb) + Mr * sp.Matrix([P["v_star"], 0]))
    node = ph.NodeKernel(
        states=robot.states,
        coupling=a,
        field=node_field,
        output=sp.ImmutableMatrix(G.T * v),
        hamiltonian=claim.hamiltonian,
    )
    yh = sp.symbols("yh_x yh_y", real=True)
    yt = sp.symbols("yt_x yt_y", real=True)
    rel = sp.Matrix(yh) - sp.Matrix(yt)
    ext = paper.edge_coupling(law)
    Kf = sp.diag(P["kf_x"], P["kf_y"])
    Df = sp.diag(P["df_x"], P["df_y"])
    zb = sp.Matrix(ext.states[:2])
    if law == "24":
        zd = sp.Matrix(ext.states[2:])
        Kc, Kd = sp.diag(P["kc_x"], P["kc_y"]), sp.diag(P["kd_x"], P["kd_y"])
        w = Kf * zb + Df * Kc * (zb - Kd * zd)
        field = sp.Matrix.vstack(rel, Kc * (zb - Kd * zd))
    else:
        w = Kf * zb + Df * rel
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
    return ph.NetworkTemplate(f"formation_{law}", node, edge, params)
