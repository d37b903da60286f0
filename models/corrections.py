"""Candidate corrections of the formation law (24) (issue 18), each checked by phsym.

The audit (``docs/audit.md``, T5) shows that the set where dH/dt = 0 of law (24) contains
equilibria with an along-track formation error balanced by the qbar spring of (9). Three
candidates, built from the objects of :mod:`phsym.models.paper` and within the paper's information
pattern (no velocities; own position and heading; neighbours' relative front-end positions; the
controller's own states):

* ``corrected_a``: law (24) unchanged, but each robot's reference point q*(0) is chosen so that
  the references are themselves in formation, B^T q*(0) = z* (needs the formation offsets and a
  common agreement on where the formation starts);
* ``corrected_b``: no qbar spring: law (24) without the position part of (12) (the heading
  spring, the feed-forward and the formation terms stay);
* ``corrected_c``: leader-follower: robot 1 keeps the qbar spring (it tracks its reference),
  the others only the heading, the feed-forward and the formation terms.

Each law is written in the robot's measurements (:func:`corrected_truth`, derived from
:func:`phsym.models.paper.formation_truth` by removing the qbar-spring force where the candidate has
none), its claimed pH form is built by phsym composition (:func:`corrected_claim`), and
:func:`corrected_template` gives the graph-templated closed loop that the scenarios simulate.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import sympy as sp

import phsym as ph
from phsym.models import paper
from phsym.models.formation import formation_template

__all__ = [
    "CANDIDATES",
    "LAWS",
    "Candidate",
    "consistent_references",
    "corrected_claim",
    "corrected_template",
    "corrected_truth",
    "front_claim",
    "front_law",
    "front_node",
    "front_template",
    "front_truth",
    "front_velocity",
    "initial_overrides",
    "is_corrected",
    "spring_weights",
]


@dataclass(frozen=True)
class Candidate:
    """One candidate correction.

    Attributes
    ----------
    law : str
        The scenario key (``law = "corrected_a"``).
    title : str
        One line naming the change.
    springs : str
        Which robots keep the qbar spring of (9): ``"all"``, ``"none"`` or ``"leader"`` (robot 1).
    references : str
        ``"initial"`` (q*(0) = q(0), as in (7)) or ``"consistent"`` (B^T q*(0) = z*).
    cost : str
        What the robots need beyond the paper's law (24).
    """

    law: str
    title: str
    springs: str
    references: str
    cost: str


CANDIDATES: dict[str, Candidate] = {
    c.law: c
    for c in (
        Candidate(
            "corrected_a",
            "(a) formation-consistent reference points: law (24), q*(0) with B^T q*(0) = z*",
            "all",
            "consistent",
            "the initial reference points q*(0) with B^T q*(0) = z* must be fixed before the start from all "
            "robots' initial positions (here: least squares, computed centrally) or agreed in advance: a "
            "one-time global agreement",
        ),
        Candidate(
            "corrected_b",
            "(b) no qbar spring: law (24) without the position part of (12)",
            "none",
            "initial",
            "none (less than (24): no own absolute position, no reference integrator)",
        ),
        Candidate(
            "corrected_c",
            "(c) leader-follower: robot 1 keeps the qbar spring, the others do not",
            "leader",
            "initial",
            "one robot is designated leader (a role assignment); followers need no absolute position",
        ),
    )
}
LAWS = tuple(CANDIDATES)


def _candidate(law: str) -> Candidate:
    if law not in CANDIDATES:
        raise ph.ModelError(f"law={law!r}: expected one of {list(CANDIDATES)}")
    return CANDIDATES[law]


def spring_weights(law: str, n: int) -> tuple[int, ...]:
    """1 for each robot that keeps the qbar spring of (9), 0 otherwise.

    Examples
    --------
    >>> spring_weights("corrected_c", 3)
    (1, 0, 0)
    """
    springs = _candidate(law).springs  # (d) keeps none
    if springs == "all":
        return (1,) * n
    if springs == "none":
        return (0,) * n
    return (1,) + (0,) * (n - 1)


def consistent_references(incidence, q0: np.ndarray, zstar: np.ndarray) -> np.ndarray:
    """Reference points q*(0) closest to q(0) (least squares) with B^T q*(0) = z*.

    ``q0`` is (N, 2) (axle centres), ``zstar`` is (M, 2). For a ring, z* must sum to zero.

    Examples
    --------
    >>> B = ph.line_incidence(2)
    >>> consistent_references(B, np.array([[0.0, 0.0], [0.5, 0.0]]), np.array([[0.4, 0.0]])).round(3)
    array([[0.05, 0.  ],
           [0.45, 0.  ]])
    """
    Bt = np.array(sp.Matrix(ph.incidence_matrix(incidence)), dtype=float).T
    q0 = np.asarray(q0, dtype=float)
    zs = np.asarray(zstar, dtype=float)
    out = q0 - np.linalg.pinv(Bt) @ (Bt @ q0 - zs)
    if not np.allclose(Bt @ out, zs, atol=1e-12):
        raise ph.ModelError("z* is not a formation of this graph (for a ring, z* must sum to zero)")
    return out


# ---------------------------------------------------------------------------- symbolic loops


def _spring_force(qbar_x: sp.Expr, qbar_y: sp.Expr, phi: sp.Expr) -> sp.Matrix:
    """-S^T d(qbar_x^2/2 + qbar_y^2/2)/dqbar: the (u_f, u_phi) of the qbar spring of (9)."""
    return sp.Matrix([-(qbar_x * sp.cos(phi) + qbar_y * sp.sin(phi)), 0])


def corrected_truth(
    incidence,
    law: str,
    friction: str = "physical",
    potential_kind: str = "logcosh",
    feedforward: str = "compensate",
) -> paper.Loop:
    """The true closed loop of candidate ``law``: plant (6, computed), reference integrators,
    extension (23) and the candidate law in each robot's measurements, in the coordinates
    (qbar, pbar, zbar, z^d) of :func:`phsym.models.paper.formation_truth`.

    Derived from the loop of law (24): robots without the qbar spring get the spring's force
    (at their measured position error) removed from their law; the field changes by the
    plant's input map times that change. Candidate (a) has the law and field of (24) (its
    change is the initial reference points only).
    """
    B = ph.incidence_matrix(incidence)
    base = paper.formation_truth(B, "24", friction, potential_kind, feedforward)
    P = paper.params()
    weights = spring_weights(law, B.rows)
    laws = dict(base.laws)
    field = sp.Matrix(base.field)
    pos = {s: k for k, s in enumerate(base.states)}
    for i, w in enumerate(weights, start=1):
        if w == 1:
            continue
        mqx, mqy, mphi = sp.symbols(f"meas_q_x_{i} meas_q_y_{i} meas_phi_{i}", real=True)
        rx, ry = sp.symbols(f"ref_x_{i} ref_y_{i}", real=True)
        du = -_spring_force(mqx - rx, mqy - ry, mphi)  # remove the spring force from the law
        laws[i] = sp.ImmutableMatrix(sp.Matrix(laws[i]) + du)
        du_cl = sp.expand(du.xreplace(base.measurement_map))
        if du_cl.free_symbols & {rx, ry}:
            raise ph.ModelError(f"robot {i}: the law change depends on its reference state itself")
        red = paper.wheeled_robot(friction, i).system
        (port,) = red.ports.values()
        phibar = sp.Symbol(f"phibar_{i}", real=True)
        g = port.g.xreplace({red.states[2]: phibar + P["phi_star"]})
        rows = [f"qbar_x_{i}", f"qbar_y_{i}", f"phibar_{i}", f"pbar_f_{i}", f"pbar_phi_{i}"]
        delta = g * du_cl
        for r, name in enumerate(rows):
            k = pos[sp.Symbol(name, real=True)]
            field[k] = sp.expand(field[k] + delta[r])
    return paper.Loop(
        states=base.states,
        field=sp.ImmutableMatrix(field),
        laws=laws,
        signals=base.signals,
        velocity_signals=base.velocity_signals,
        measurement_map=base.measurement_map,
        params=base.params,
    )


def corrected_claim(
    incidence, law: str, friction: str = "physical", potential_kind: str = "logcosh"
) -> ph.PHSystem:
    """The candidate's pH form, by composition: robots (15) with front-end ports on the nodes,
    the qbar spring of (9) kept only where the candidate keeps it, and the extension of law
    (24) as it acts (``edge_coupling("24_corrected")``: H' with D^f K^c, R' = (D^f K^d)^-1,
    no virtual damper) on the edges."""
    B = ph.incidence_matrix(incidence)
    paper.check_formation_graph(B)
    N, M = B.shape
    nodes = []
    for i, w in enumerate(spring_weights(law, N), start=1):
        node = paper.robot_closed_loop_node(friction, potential_kind, i, front_ports=True, damper_port=False)
        if w == 0:
            qx, qy = node.states[:2]
            node = ph.PHSystem(
                name=node.name,
                states=node.states,
                hamiltonian=node.hamiltonian - (qx**2 + qy**2) / 2,
                J=node.J,
                R=node.R,
                ports={"front": node.ports["front"].g},
                params=node.params,
            )
        nodes.append(node)
    edges = [paper.edge_coupling("24_corrected", j) for j in range(1, M + 1)]
    return ph.network(
        B, nodes=nodes, edges=edges, node_port="front", edge_port="rel", name=f"claim_{law}", unrolled=True
    )


# ---------------------------------------------------------------------------- simulation


def corrected_template(
    law: str,
    friction: str = "physical",
    potential_kind: str = "logcosh",
    feedforward: str = "compensate",
    references: bool = True,
    noise: bool = False,
) -> ph.NetworkTemplate:
    """The graph-templated true closed loop of candidate ``law``.

    The kernels of law (24) (:func:`phsym.models.formation.formation_template`) with one more node
    state, ``spring`` (constant: 1 where the robot keeps the qbar spring of (9), 0 where it
    does not; set by :func:`initial_overrides`): the node's law gets ``(1 - spring)`` times
    minus the spring force at its measured position error (qbar + noise) added, which removes
    the spring where ``spring = 0``. The monitored H drops the spring energy likewise.

    Examples
    --------
    >>> corrected_template("corrected_b").node.states[-1]
    spring
    """
    if _candidate(law) is FRONT:
        return front_template(friction, noise)
    base = formation_template("24", friction, potential_kind, feedforward, references, noise)
    P = paper.params()
    node = base.node
    if not isinstance(node, ph.NodeKernel):
        raise TypeError(f"formation_template: expected one node kernel, found {type(node).__name__}")
    names = {s.name: s for s in node.states}
    qx, qy, phib = names["qbar_x"], names["qbar_y"], names["phibar"]
    phi = phib + P["phi_star"]
    nx, ny = node.inputs if noise else (0, 0)  # the measurement errors (noise_x, noise_y)
    spring = sp.Symbol("spring", real=True)
    red = paper.wheeled_robot(friction).system
    (port,) = red.ports.values()
    g = port.g.xreplace({red.states[2]: phi})
    du = -(1 - spring) * _spring_force(qx + nx, qy + ny, phi)
    field = sp.Matrix(node.field)
    field[:5, 0] = field[:5, 0] + g * du
    field = field.col_join(sp.zeros(1, 1))
    H = node.hamiltonian - (1 - spring) * (qx**2 + qy**2) / 2
    new = ph.NodeKernel(
        states=(*node.states, spring),
        coupling=node.coupling,
        field=sp.ImmutableMatrix(field),
        output=node.output,
        hamiltonian=H,
        inputs=node.inputs,
    )
    return ph.NetworkTemplate(base.name.replace("formation_24", law), new, base.edge, base.params)


def initial_overrides(sc, net: ph.Network) -> dict[str, float]:
    """Initial values of the candidate's own states for scenario ``sc`` on ``net``: ``spring_i``
    (:func:`spring_weights`), and for (a) the formation-consistent reference points with
    qbar(0) = q(0) - q*(0)."""
    cand = _candidate(sc.law)
    if cand is FRONT:
        return {}
    n = net.graph.n_nodes
    out = {f"spring_{i + 1}": float(w) for i, w in enumerate(spring_weights(sc.law, n))}
    if cand.references == "consistent":
        g = net.graph
        B = sp.zeros(n, g.n_edges)
        for j, (h, t) in enumerate(zip(g.head, g.tail, strict=True)):
            B[h, j], B[t, j] = 1, -1
        q0 = np.stack([np.array(sc.q_x), np.array(sc.q_y)], 1)
        ref = consistent_references(B, q0, np.array(sc.zstar))
        for i in range(n):
            out |= {f"ref_x_{i + 1}": ref[i, 0], f"ref_y_{i + 1}": ref[i, 1]}
            out |= {f"qbar_x_{i + 1}": q0[i, 0] - ref[i, 0], f"qbar_y_{i + 1}": q0[i, 1] - ref[i, 1]}
    return out


def is_corrected(law: str) -> bool:
    """Whether ``law`` names a candidate of this module."""
    return law in CANDIDATES


# ---------------------------------------------------------------------------- (d) front-end reference


FRONT = Candidate(
    "corrected_d",
    "(d) front-end velocity reference: track v*(phi) = G(phi)^-T (cos, sin)(phi*) v_f*, heading spring "
    "k_phi (1 - cos phibar), no qbar spring, no reference point",
    "none",
    "none",
    "none (less than (24): no own absolute position, no reference integrator); needs v_f* > 0 and enough "
    "rotational friction, d_phi >= I_cm v_f*/d + m^2 v_f*^2 / (4 d_f)",
)
CANDIDATES[FRONT.law] = FRONT
LAWS = tuple(CANDIDATES)


def front_velocity(phibar: sp.Expr, v: sp.Expr) -> sp.Matrix:
    """v*(phi) = G(phi)^-T (cos phi*, sin phi*) v: the body velocity (v_f, v_phi) that moves the
    front end with the common velocity (cos phi*, sin phi*) v, i.e. G(phi)^T v*(phi) = (cos, sin)(phi*) v.

    Examples
    --------
    >>> th, v = sp.symbols("theta v", real=True)
    >>> front_velocity(th, v).T
    Matrix([[v*cos(theta), -v*sin(theta)/d]])
    """
    d = paper.params()["d"]
    return sp.Matrix([v * sp.cos(phibar), -v * sp.sin(phibar) / d])


def front_law(
    phi: sp.Expr, coupling: sp.Matrix, friction: str = "physical", v: sp.Expr | None = None
) -> sp.Matrix:
    """The (d) law of one robot from its measured heading ``phi`` and its formation force
    ``coupling`` = sum_j B_ij w_j: u = D^r v*(phi) + M^r (dv*/dphi) v*_phi(phi)
    - (0, k_phi sin phibar) - G(phi) coupling (no velocity: v*(phi) is a function of the heading)."""
    P = paper.params()
    v = P["v_star"] if v is None else v
    t = sp.Dummy("t", real=True)
    th = phi - P["phi_star"]
    vs = front_velocity(th, v)
    M = sp.diag(P["m"], P["I_cm"])
    dvs = sp.diff(front_velocity(t, v), t).xreplace({t: th})
    ff = paper.friction_matrix(friction, phi) * vs + M * dvs * vs[1]
    return ff - sp.Matrix([0, P["k_phi"] * sp.sin(th)]) - paper.front_map(phi) * coupling


def _margin_symbols():
    P = paper.params()
    vp = sp.Symbol("v_star", positive=True)
    delta = sp.Symbol("delta_phi", positive=True)
    dphi = P["I_cm"] * vp / P["d"] + P["m"] ** 2 * vp**2 / (4 * P["d_f"]) + delta
    return vp, delta, dphi


def front_truth(incidence, friction: str = "physical", margin: bool = False) -> paper.Loop:
    """The true closed loop of (d): plant (6, computed) with :func:`front_law` written in each
    robot's measurements (own heading, relative front-end positions, edge states), extension
    (23), in the coordinates (phibar, pbar = p - M^r v*(phi), zbar, z^d); v_f* > 0. The front
    ends' velocities come from the plant's kinematics (the Jacobian of r(q) times q').

    ``margin=True`` writes d_phi = I_cm v_f*/d + m^2 v_f*^2/(4 d_f) + delta_phi (delta_phi > 0)."""
    B = ph.incidence_matrix(incidence)
    paper.check_formation_graph(B)
    if friction != "physical":
        raise ph.ModelError("candidate (d) is built for friction='physical' (D^r constant)")
    P = paper.params()
    vp, _, dphi = _margin_symbols()
    N, M = B.shape
    Mr = sp.diag(P["m"], P["I_cm"])
    Kf, Df = sp.diag(P["kf_x"], P["kf_y"]), sp.diag(P["df_x"], P["df_y"])
    Kc, Kd = sp.diag(P["kc_x"], P["kc_y"]), sp.diag(P["kd_x"], P["kd_y"])
    zb = [sp.Matrix(sp.symbols(f"zbar_x_{j} zbar_y_{j}", real=True)) for j in range(1, M + 1)]
    zd = [sp.Matrix(sp.symbols(f"zd_x_{j} zd_y_{j}", real=True)) for j in range(1, M + 1)]
    zbm = [sp.Matrix(sp.symbols(f"meas_zbar_x_{j} meas_zbar_y_{j}", real=True)) for j in range(1, M + 1)]
    zdm = [sp.Matrix(sp.symbols(f"meas_zd_x_{j} meas_zd_y_{j}", real=True)) for j in range(1, M + 1)]
    meas: dict = {}
    for j in range(M):
        meas |= dict(zip(zbm[j], zb[j], strict=True)) | dict(zip(zdm[j], zd[j], strict=True))
    states, fields, laws, signals, front_vel = [], [], {}, {}, []
    for i in range(1, N + 1):
        red = paper.wheeled_robot(friction, i).system
        qx, qy, phi, pf, pphi = red.states
        (port,) = red.ports.values()
        phib, pbf, pbp = sp.symbols(f"phibar_{i} pbar_f_{i} pbar_phi_{i}", real=True)
        mphi = sp.Symbol(f"meas_phi_{i}", real=True)
        meas[mphi] = phib + P["phi_star"]
        a = sp.zeros(2, 1)
        sig = {mphi}
        for j in range(M):
            if B[i - 1, j] != 0:
                a += B[i - 1, j] * (Kf * zbm[j] + Df * Kc * (zbm[j] - Kd * zdm[j]))
                sig |= set(zbm[j]) | set(zdm[j])
        u = front_law(mphi, a, friction, vp)
        laws[i] = sp.ImmutableMatrix(u)
        signals[i] = frozenset(sig)
        vs = front_velocity(phib, vp)
        p_cl = sp.Matrix([pbf, pbp]) + Mr * vs
        to_cl = {phi: phib + P["phi_star"], pf: p_cl[0], pphi: p_cl[1]}
        f = red.dynamics.xreplace(dict(zip(port.inputs, u, strict=True))).xreplace(meas).xreplace(to_cl)
        # phibar' = phi'; pbar' = p' - M^r (dv*/dphibar) phi'
        dp = sp.Matrix(f[3:5]) - Mr * sp.diff(vs, phib) * f[2]
        states += [phib, pbf, pbp]
        fields += [f[2], dp[0], dp[1]]
        r = sp.Matrix([qx + P["d"] * sp.cos(phi), qy + P["d"] * sp.sin(phi)])
        front_vel.append((r.jacobian([qx, qy, phi]) * sp.Matrix(f[:3])).xreplace(to_cl))
    for j in range(M):
        states += list(zb[j])
        fields += list(sum((B[k, j] * front_vel[k] for k in range(N)), sp.zeros(2, 1)))
    for j in range(M):
        states += list(zd[j])
        fields += list(Kc * (zb[j] - Kd * zd[j]))
    field = sp.Matrix([sp.expand(e) for e in fields])
    if margin:
        field = field.xreplace({P["d_phi"]: dphi})
    syms = set(field.free_symbols).union(*(law.free_symbols for law in laws.values()))
    params = tuple(sorted(syms - set(states) - set(meas), key=lambda s: s.name))
    return paper.Loop(
        states=tuple(states),
        field=sp.ImmutableMatrix(field),
        laws=laws,
        signals=signals,
        velocity_signals=frozenset(),
        measurement_map=meas,
        params=params,
    )


def front_node(index: int, margin: bool = False) -> ph.PHSystem:
    """The claimed pH form of one robot under (d): states (phibar, pbar), H = k_phi (1 - cos phibar)
    + pbar^T (M^r)^-1 pbar / 2, J = [[0, e_2^T], [-e_2, -(C - C^T)/2]],
    R = blkdiag(v_f*/(d k_phi), D^r + (C + C^T)/2) with C = M^r (dv*/dphibar) e_2^T, and a front
    port g = [0; G(phi)]. ``margin=True``: R with d_phi of :func:`front_truth`, written so that
    its Schur complement is visibly nonnegative."""
    P = paper.params()
    vp, delta, _ = _margin_symbols()
    phib, pf, pp = sp.symbols(f"phibar_{index} pbar_f_{index} pbar_phi_{index}", real=True)
    M = sp.diag(P["m"], P["I_cm"])
    C = M * sp.diff(front_velocity(phib, vp), phib) * sp.Matrix([[0, 1]])
    J = sp.zeros(3)
    J[0, 2], J[2, 0] = 1, -1
    J[1:, 1:] = -(C - C.T) / 2
    R = sp.zeros(3)
    R[0, 0] = vp / (P["d"] * P["k_phi"])
    R[1:, 1:] = sp.diag(P["d_f"], P["d_phi"]) + (C + C.T) / 2
    if margin:  # d_phi - I v cos/d = 2 I v sin^2(phibar/2)/d + m^2 v^2 (sin^2 + cos^2)/(4 d_f) + delta
        R[2, 2] = (
            2 * P["I_cm"] * vp * sp.sin(phib / 2) ** 2 / P["d"]
            + P["m"] ** 2 * vp**2 * (sp.sin(phib) ** 2 + sp.cos(phib) ** 2) / (4 * P["d_f"])
            + delta
        )
    pv = sp.Matrix([pf, pp])
    H = P["k_phi"] * (1 - sp.cos(phib)) + (pv.T * M.inv() * pv)[0, 0] / 2
    g = sp.Matrix.vstack(sp.zeros(1, 2), paper.front_map(phib + P["phi_star"]))
    used = (R.free_symbols | J.free_symbols | H.free_symbols | g.free_symbols) - {phib, pf, pp}
    return ph.PHSystem(
        name=f"robot_{index}",
        states=(phib, pf, pp),
        hamiltonian=H,
        J=J,
        R=R,
        ports={"front": g},
        params=tuple(sorted(used, key=lambda s: s.name)),
    )


def front_claim(incidence, margin: bool = False) -> ph.PHSystem:
    """The claimed pH form of (d) on a graph: :func:`front_node` on the nodes, the extension of
    law (24) as it acts (``edge_coupling("24_corrected")``) on the edges."""
    B = ph.incidence_matrix(incidence)
    paper.check_formation_graph(B)
    N, M = B.shape
    nodes = [front_node(i, margin) for i in range(1, N + 1)]
    edges = [paper.edge_coupling("24_corrected", j) for j in range(1, M + 1)]
    return ph.network(
        B,
        nodes=nodes,
        edges=edges,
        node_port="front",
        edge_port="rel",
        name="claim_corrected_d",
        unrolled=True,
    )


def front_template(friction: str = "physical", noise: bool = False) -> ph.NetworkTemplate:
    """The graph-templated true loop of (d) for the scenarios, in the scenarios' coordinates
    (qbar, pbar = p - M^r (v_f*, 0), monitored reference q* of (7) so that q = q* + qbar can be
    reported; nothing depends on qbar or q*). The law sees only its heading and the coupling;
    the edges are those of law (24) (measured zbar with noise, extension (23))."""
    base = formation_template("24", friction, "logcosh", "compensate", True, noise)
    P = paper.params()
    bnode = base.node
    if not isinstance(bnode, ph.NodeKernel):
        raise TypeError(f"formation_template: expected one node kernel, found {type(bnode).__name__}")
    names = {s.name: s for s in bnode.states}
    phib, pbf, pbp = names["phibar"], names["pbar_f"], names["pbar_phi"]
    phi = phib + P["phi_star"]
    red = paper.wheeled_robot(friction).system
    qx, qy, phis, pf, pphi = red.states
    (port,) = red.ports.values()
    u = front_law(phi, sp.Matrix(bnode.coupling), friction)
    to_cl = {phis: phi, pf: pbf + P["m"] * P["v_star"], pphi: pbp}
    f = red.dynamics.xreplace(dict(zip(port.inputs, u, strict=True))).xreplace(to_cl)
    ref = P["v_star"] * sp.Matrix([sp.cos(phi), sp.sin(phi)])
    rows = [f[0] - ref[0], f[1] - ref[1], f[2], f[3], f[4], ref[0], ref[1]]
    M = sp.diag(P["m"], P["I_cm"])
    pfront = sp.Matrix([pbf, pbp]) + M * sp.Matrix([P["v_star"], 0]) - M * front_velocity(phib, P["v_star"])
    H = P["k_phi"] * (1 - sp.cos(phib)) + (pfront.T * M.inv() * pfront)[0, 0] / 2
    node = ph.NodeKernel(
        states=bnode.states,
        coupling=bnode.coupling,
        field=sp.ImmutableMatrix([sp.expand(r) for r in rows]),
        output=bnode.output,
        hamiltonian=H,
        inputs=bnode.inputs,  # the measurement errors: they reach the edges through the output
    )
    return ph.NetworkTemplate(base.name.replace("formation_24", FRONT.law), node, base.edge, base.params)
