"""The paper's formation closed loops as graph templates: one robot kernel (plant (6) with
law (12) and the front-end coupling input) and one edge kernel (the spring of (20) or the
dynamic extension (23) of law (24)), for any graph and any N without symbolic work per robot.

The node kernel is derived from the computed single-robot closed loop
(:func:`phsym.models.paper.heading_velocity_truth`), the edge kernel from the laws, controller
dynamics and measurements of :func:`phsym.models.paper.formation_truth` on two robots and one edge:
no formula of the paper is written a second time here. The unrolled
:meth:`phsym.Network.assemble` of this template equals :func:`phsym.models.paper.formation_truth` on
every graph (tested).
"""

from __future__ import annotations

from collections.abc import Sequence
from functools import cache

import sympy as sp

import phsym as ph
from phsym.models import paper

__all__ = ["LAWS", "formation_network", "formation_template"]

LAWS = ("20", "24")


def _own_part(expr: sp.Expr, symbols: set) -> sp.Expr:
    """The terms of the sum ``expr`` that involve ``symbols`` (one robot's part of an edge signal)."""
    return sp.Add(*(t for t in sp.Add.make_args(expr) if t.free_symbols & symbols))


def _edge_force(pair: paper.Loop, edge_meas: Sequence[sp.Symbol]) -> sp.Matrix:
    """The force w_1 of the edge of the two-robot loop as its laws apply it: each robot's law is its
    law (12) plus -B_i1 G(phi_i) w_1 (G of (19) at the measured heading), with w_1 a function of
    the edge's measured signals only. Derived from both laws and checked to be the same w_1."""
    zero = dict.fromkeys(edge_meas, 0)
    forces = []
    for i, b in ((2, 1), (1, -1)):  # robot 2 is the head of the edge, robot 1 its tail
        law = pair.laws[i]
        term = law - law.xreplace(zero)
        G = paper.front_map(sp.Symbol(f"meas_phi_{i}", real=True))
        forces.append((-b * G).LUsolve(term).applyfunc(sp.simplify))
    w = forces[0]
    other = w.free_symbols - set(edge_meas) - set(paper.params().values())
    if (forces[1] - w).applyfunc(sp.simplify) != sp.zeros(2, 1) or other:
        raise ph.ModelError(
            "the laws' edge terms are not -B_ij G(phi_i) w_j with one w_j per edge in the edge's "
            f"measurements (w uses {sorted(map(str, other))})"
        )
    return w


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

    Every formula is taken from the objects of :mod:`phsym.models.paper`, none is written here: the
    robot's field from :func:`phsym.models.paper.heading_velocity_truth` (plant (6) with law (12)), its
    input map from :func:`phsym.models.paper.wheeled_robot`, the edge force w, the edge's controller
    dynamics (23), the reference integrator q*' and the front-end velocity from the laws,
    controller dynamics and measurement map of :func:`phsym.models.paper.formation_truth` on two
    robots and one edge, the energies from :func:`phsym.models.paper.heading_velocity_claim` and
    :func:`phsym.models.paper.edge_coupling`.

    ``references=True`` adds each robot's reference point q* (``ref_x, ref_y``,
    q*' = v_f* (cos phi, sin phi)) as monitored node states, so that absolute positions
    q = q* + qbar can be reported; nothing depends on them.

    ``noise=True`` adds position-measurement errors (``noise_x, noise_y``) as external node
    inputs (:attr:`phsym.NodeKernel.inputs`; a network takes them as ``noise_x_<i>``,
    ``noise_y_<i>``, and the scenario driver gives them as a zero-order-hold
    :class:`phsym.Samples`). The laws then see the measured own position qbar + n_i and the
    measured relative front-end position zbar_j + n_head - n_tail (the node's output carries
    n_i to its edges; the plant stays exact); z^d integrates the measured zbar (23).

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
    pair = paper.formation_truth(sp.Matrix([[-1], [1]]), law, friction, potential_kind, feedforward)
    qb = robot.states[:3]
    phi = qb[2] + P["phi_star"]
    meas = robot.measurement_map  # the robot's measurements in its closed-loop coordinates
    mqx, mqy, mphi = (sp.Symbol(n, real=True) for n in ("meas_q_x", "meas_q_y", "meas_phi"))
    a = sp.symbols("a_x a_y", real=True)
    base = paper.wheeled_robot(friction).system
    (port,) = base.ports.values()
    g = port.g.xreplace({base.states[2]: phi})
    node_field = robot.field + g * (-paper.front_map(phi) * sp.Matrix(a))
    node_states = list(robot.states)
    extra_out: list = []
    inputs: tuple[sp.Symbol, ...] = ()
    if references:
        ref = sp.symbols("ref_x ref_y", real=True)
        node_states += ref
        rate = sp.Matrix([robot.controller_dynamics[r] for r in ref]).xreplace(meas)  # q*'
        node_field = node_field.col_join(rate)
    if noise:
        nz = sp.symbols("noise_x noise_y", real=True)
        inputs = tuple(nz)
        # law (12) at the measured position q + n, less law (12) at q: what the errors add to u
        law12 = robot.laws[1]
        u_noise = (law12.xreplace({mqx: mqx + nz[0], mqy: mqy + nz[1]}) - law12).xreplace(meas)
        u_noise = u_noise.applyfunc(sp.expand)
        node_field = (node_field[:5, 0] + g * u_noise).col_join(node_field[5:, 0])
        extra_out = list(nz)
    # the front-end velocity of a robot: its part of the edge's relative velocity (19)
    zdot = [sp.Symbol(f"meas_zdot_{ax}_1", real=True) for ax in "xy"]
    head = {sp.Symbol(f"{s.name}_2", real=True): s for s in robot.states}
    front = [_own_part(pair.measurement_map[z], set(head)).xreplace(head) for z in zdot]
    node = ph.NodeKernel(
        states=tuple(node_states),
        coupling=a,
        field=sp.ImmutableMatrix(node_field),
        output=sp.ImmutableMatrix(sp.Matrix([*front, *extra_out])),
        hamiltonian=claim.hamiltonian,
        inputs=inputs,
    )
    ny = 4 if noise else 2
    yh = sp.symbols(" ".join(f"yh_{k}" for k in range(ny)), real=True)
    yt = sp.symbols(" ".join(f"yt_{k}" for k in range(ny)), real=True)
    rel = sp.Matrix(yh[:2]) - sp.Matrix(yt[:2])
    ext = paper.edge_coupling(law)
    zb = sp.Matrix(ext.states[:2])
    zm = zb + (sp.Matrix(yh[2:]) - sp.Matrix(yt[2:]) if noise else sp.zeros(2, 1))  # measured
    on_edge = {sp.Symbol(f"meas_zbar_{ax}_1", real=True): zm[k] for k, ax in enumerate("xy")}
    on_edge |= dict(zip(zdot, rel, strict=True))  # (20): the measured relative velocity
    field = rel
    if law == "24":
        zd_meas = [sp.Symbol(f"meas_zd_{ax}_1", real=True) for ax in "xy"]
        on_edge |= dict(zip(zd_meas, ext.states[2:], strict=True))
        rate = sp.Matrix([pair.controller_dynamics[z] for z in zd_meas])  # (23)
        field = sp.Matrix.vstack(rel, rate.xreplace(on_edge))
    edge_meas = [s for s in pair.measurement_map if s in on_edge]
    w = _edge_force(pair, edge_meas).xreplace(on_edge)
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
    (:func:`phsym.models.paper.check_formation_graph`: warns for a disconnected graph and for a cyclic
    graph that is not a ring)."""
    g = graph if isinstance(graph, ph.Graph) else ph.Graph.from_incidence(graph)
    paper.check_formation_graph(g)
    return formation_template(**options).on(g)
