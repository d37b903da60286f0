"""The models of Li, Borja, Scherpen, van der Schaft, Mahony, *Passivity-based trajectory
tracking and formation control of nonholonomic wheeled robots without velocity measurements*
(``shared/paper/passivity-formation-control.md``), with the conventions of
``shared/paper/CONVENTIONS.md``.

Two kinds of objects are built here and kept apart:

* **claims**: the pH closed loops the paper states ((15), (20)'s closed loop, (26)), built by
  phsym composition (robots on nodes, couplings on edges);
* **ground truth**: the plant (1) reduced by the constraint (3) (computed, not typed), plus each
  control law as an explicit function of what a robot measures, plus the controllers' own
  states, transformed to the closed-loop coordinates. Claims are checked against it with
  :func:`phsym.match`.

Every factory is a pure function of its options.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from functools import cache

import sympy as sp

import phsym as ph
from phsym.mechanics import Reduction, reduce_nonholonomic

__all__ = [
    "FEEDFORWARDS",
    "FRICTIONS",
    "POTENTIALS",
    "Loop",
    "check_formation_graph",
    "edge_coupling",
    "formation_claim",
    "formation_truth",
    "heading_velocity_claim",
    "heading_velocity_truth",
    "params",
    "rigid_body_robot",
    "robot_closed_loop_node",
    "wheeled_robot",
]

FRICTIONS = ("physical", "as_printed")
FEEDFORWARDS = ("compensate", "as_printed_12", "omitted_24")
POTENTIALS = ("logcosh", "quadratic")


def params() -> dict[str, sp.Symbol]:
    """The model and controller parameters (positive symbols; phi* and v_f* real).

    Per-axis formation gains are shared by all edges (as in Section IV).
    """
    pos = {
        n: sp.Symbol(n, positive=True)
        for n in (
            "m",
            "I_cm",
            "d_f",
            "d_phi",
            "d",
            "k_phi",
            "kf_x",
            "kf_y",
            "df_x",
            "df_y",
            "kc_x",
            "kc_y",
            "kd_x",
            "kd_y",
        )
    }
    pos["phi_star"] = sp.Symbol("phi_star", real=True)
    pos["v_star"] = sp.Symbol("v_star", real=True)
    return pos


def _check_option(value: str, allowed: Sequence[str], name: str) -> None:
    if value not in allowed:
        raise ph.ModelError(f"{name}={value!r}: expected one of {list(allowed)}")


def _sfx(index: int | None) -> str:
    return "" if index is None else f"_{index}"


# ---------------------------------------------------------------------------- robot (1)-(6)


def rigid_body_robot(friction: str = "physical", index: int | None = None) -> ph.PHSystem:
    """The rigid body (1)-(2): q = (q_x, q_y, phi), p^rb = (p_x, p_y, p_phi^rb), input (u_f, u_phi).

    ``friction="physical"``: D^rb = diag(d_f, d_f, d_phi); ``"as_printed"``: diag(d_f, d_phi, d_phi).
    """
    _check_option(friction, FRICTIONS, "friction")
    P = params()
    s = _sfx(index)
    qx, qy, phi = sp.symbols(f"q_x{s} q_y{s} phi{s}", real=True)
    px, py, pphi = sp.symbols(f"p_x{s} p_y{s} p_rb_phi{s}", real=True)
    m, I, df, dphi = P["m"], P["I_cm"], P["d_f"], P["d_phi"]
    p = sp.Matrix([px, py, pphi])
    H = (p.T * sp.diag(m, m, I).inv() * p)[0, 0] / 2
    D = sp.diag(df, df, dphi) if friction == "physical" else sp.diag(df, dphi, dphi)
    F = sp.Matrix([[sp.cos(phi), 0], [sp.sin(phi), 0], [0, 1]])
    J = sp.BlockMatrix([[sp.zeros(3), sp.eye(3)], [-sp.eye(3), sp.zeros(3)]]).as_explicit()
    u = sp.symbols(f"u_f{s} u_phi{s}", real=True)
    return ph.PHSystem(
        name=f"rigid_body{s}",
        states=(qx, qy, phi, px, py, pphi),
        hamiltonian=H,
        J=J,
        R=sp.diag(sp.zeros(3), D),
        ports=[ph.Port("u", sp.Matrix.vstack(sp.zeros(3, 2), F), u)],
        params=(m, I, df, dphi),
    )


@cache  # a pure function of hashable options returning frozen objects
def wheeled_robot(friction: str = "physical", index: int | None = None) -> Reduction:
    """The reduced robot (6), computed from (1) and the constraint (3) by
    :func:`phsym.mechanics.reduce_nonholonomic`. States (q_x, q_y, phi, p_f, p_phi)."""
    rb = rigid_body_robot(friction, index)
    qx, qy, phi = rb.states[:3]
    A = sp.Matrix([sp.sin(phi), -sp.cos(phi), 0])  # (3): qx' sin(phi) - qy' cos(phi) = 0
    s = _sfx(index)
    pr = sp.symbols(f"p_f{s} p_phi{s}", real=True)
    return reduce_nonholonomic(rb, rb.states[:3], rb.states[3:], A, pr, name=f"robot{s}")


def friction_matrix(friction: str, phi: sp.Expr) -> sp.Matrix:
    """D^r = S^T D^rb S for the two readings (depends on phi only for ``"as_printed"``)."""
    P = params()
    S = sp.Matrix([[sp.cos(phi), 0], [sp.sin(phi), 0], [0, 1]])
    D = (
        sp.diag(P["d_f"], P["d_f"], P["d_phi"])
        if friction == "physical"
        else sp.diag(P["d_f"], P["d_phi"], P["d_phi"])
    )
    return sp.simplify(S.T * D * S)


# ---------------------------------------------------------------------------- Proposition 1


def _error_symbols(index: int | None):
    s = _sfx(index)
    qb = sp.symbols(f"qbar_x{s} qbar_y{s} phibar{s}", real=True)
    pb = sp.symbols(f"pbar_f{s} pbar_phi{s}", real=True)
    return qb, pb


def potential(kind: str, qb: Sequence[sp.Symbol]) -> sp.Expr:
    """U of (9) (``"logcosh"``: 1/2 qbar_x^2 + 1/2 qbar_y^2 + k_phi ln cosh phibar) or the
    alternative heading spring (``"quadratic"``: ... + k_phi phibar^2 / 2)."""
    _check_option(kind, POTENTIALS, "potential")
    k = params()["k_phi"]
    head = k * sp.log(sp.cosh(qb[2])) if kind == "logcosh" else k * qb[2] ** 2 / 2
    return qb[0] ** 2 / 2 + qb[1] ** 2 / 2 + head


def robot_closed_loop_node(
    friction: str = "physical",
    potential_kind: str = "logcosh",
    index: int | None = None,
    front_ports: bool = False,
    damper_port: bool = True,
) -> ph.PHSystem:
    """The claimed closed loop (15) of one robot: states (qbar, pbar), H^hv = U + T (11),
    J = [[0, S(phibar + phi*)], [-S^T, 0]], R = blkdiag(0, D^r).

    With ``front_ports``, two ports with input map [[0], [G(phi)]] (G of (19)) are added,
    ``front`` (for the spring/extension coupling) and ``front_damper`` (for the virtual damper).
    """
    _check_option(friction, FRICTIONS, "friction")
    P = params()
    qb, pb = _error_symbols(index)
    phi = qb[2] + P["phi_star"]
    S = sp.Matrix([[sp.cos(phi), 0], [sp.sin(phi), 0], [0, 1]])
    M = sp.diag(P["m"], P["I_cm"])
    pv = sp.Matrix(pb)
    H = potential(potential_kind, qb) + (pv.T * M.inv() * pv)[0, 0] / 2
    J = sp.BlockMatrix([[sp.zeros(3), S], [-S.T, sp.zeros(2)]]).as_explicit()
    R = sp.diag(sp.zeros(3), friction_matrix(friction, phi))
    ports = {}
    used = [P["m"], P["I_cm"], P["d_f"], P["d_phi"], P["k_phi"], P["phi_star"]]
    if front_ports:
        G = front_map(phi)
        gp = sp.Matrix.vstack(sp.zeros(3, 2), G)
        ports = {"front": gp, "front_damper": gp} if damper_port else {"front": gp}
        used.append(P["d"])
    return ph.PHSystem(
        name=f"robot{_sfx(index)}",
        states=(*qb, *pb),
        hamiltonian=H,
        J=J,
        R=R,
        ports=ports,
        params=tuple(used),
    )


def heading_velocity_claim(friction: str = "physical", potential_kind: str = "logcosh") -> ph.PHSystem:
    """(15): the claimed pH form of one robot in closed loop with (12)."""
    return robot_closed_loop_node(friction, potential_kind)


def front_map(phi: sp.Expr) -> sp.Matrix:
    """G(phi) of (19): G^T is the Jacobian of the front end r = (q_x + d cos phi, q_y + d sin phi)."""
    d = params()["d"]
    return sp.Matrix([[sp.cos(phi), sp.sin(phi)], [-d * sp.sin(phi), d * sp.cos(phi)]])


@dataclass(frozen=True)
class Loop:
    """A true closed loop in the closed-loop coordinates.

    Attributes
    ----------
    states : tuple of Symbol
        The closed-loop coordinates (those of the matching claim).
    field : Matrix
        The vector field derived from the plant, the controllers' states and the laws.
    laws : dict robot index -> Matrix
        Each robot's control law as a function of its measured signals.
    signals : dict robot index -> set of Symbol
        The signals each robot may measure (its information pattern).
    velocity_signals : set of Symbol
        Measured signals that are velocities (not available to the velocity-free law).
    measurement_map : dict Symbol -> Expr
        Each measured signal in the closed-loop coordinates.
    controller_dynamics : dict Symbol -> Expr
        The rate of each controller state (reference point q*, edge state z^d of (23)) as a
        function of the measured signals; the closed loop's rows of these states are derived from it.
    """

    states: tuple[sp.Symbol, ...]
    field: sp.ImmutableMatrix
    laws: Mapping[int, sp.ImmutableMatrix]
    signals: Mapping[int, frozenset]
    velocity_signals: frozenset
    measurement_map: Mapping[sp.Symbol, sp.Expr]
    params: tuple[sp.Symbol, ...]
    controller_dynamics: Mapping[sp.Symbol, sp.Expr] = field(default_factory=dict)

    def field_in(self, states: Sequence[sp.Symbol]) -> sp.ImmutableMatrix:
        """The vector field with its rows in the order of ``states`` (a permutation of ours)."""
        if set(states) != set(self.states) or len(states) != len(self.states):
            raise ph.ModelError(f"states {tuple(states)} are not a permutation of {self.states}")
        pos = {s: k for k, s in enumerate(self.states)}
        return sp.ImmutableMatrix([self.field[pos[s]] for s in states])


def _feedforward(feedforward: str, Dr: sp.Matrix, vstar: sp.Matrix) -> sp.Matrix:
    _check_option(feedforward, FEEDFORWARDS, "feedforward")
    if feedforward == "compensate":
        return Dr * vstar
    if feedforward == "as_printed_12":
        return -Dr * vstar
    return sp.zeros(2, 1)


def heading_velocity_truth(
    friction: str = "physical", potential_kind: str = "logcosh", feedforward: str = "compensate"
) -> Loop:
    """One robot (6, computed) with the reference integrator q*' = (cos phi, sin phi) v_f* and law
    (12) written in the robot's measurements (own position, heading, reference state), in the
    coordinates (qbar, pbar) of (7)."""
    return _robots_truth(1, None, friction, potential_kind, feedforward, law="12")


@dataclass
class _Robot:
    """Working data of one robot while the true closed loop is assembled."""

    reduced: Reduction
    qb: tuple
    pb: tuple
    to_cl: dict
    u: sp.Matrix
    signals: set
    phi_meas: sp.Symbol


def _ends(B: sp.MatrixBase, j: int) -> tuple[int, int]:
    """(head, tail) node indices of edge j."""
    col = list(B[:, j])
    return col.index(1), col.index(-1)


def _robots_truth(N, B, friction, potential_kind, feedforward, law, relative_to="front_ends"):
    P = params()
    Mr = sp.diag(P["m"], P["I_cm"])
    vstar = sp.Matrix([P["v_star"], 0])
    cl_states: list[sp.Symbol] = []
    fields: list[sp.Expr] = []
    laws: dict[int, sp.ImmutableMatrix] = {}
    signals: dict[int, set] = {}
    meas: dict[sp.Symbol, sp.Expr] = {}
    velocity: set = set()
    idx = [None] if N == 1 else list(range(1, N + 1))
    robots = [wheeled_robot(friction, i) for i in idx]
    M = 0 if B is None else B.cols
    # edge signals: relative front-end position error zbar_j, its rate (for (20)), z^d_j
    zb = [sp.symbols(f"zbar_x_{j} zbar_y_{j}", real=True) for j in range(1, M + 1)]
    zd = [sp.symbols(f"zd_x_{j} zd_y_{j}", real=True) for j in range(1, M + 1)]
    zb_meas = [sp.symbols(f"meas_zbar_x_{j} meas_zbar_y_{j}", real=True) for j in range(1, M + 1)]
    zdot_meas = [sp.symbols(f"meas_zdot_x_{j} meas_zdot_y_{j}", real=True) for j in range(1, M + 1)]
    zd_meas = [sp.symbols(f"meas_zd_x_{j} meas_zd_y_{j}", real=True) for j in range(1, M + 1)]
    Kf = sp.diag(P["kf_x"], P["kf_y"])
    Df = sp.diag(P["df_x"], P["df_y"])
    Kc = sp.diag(P["kc_x"], P["kc_y"])
    Kd = sp.diag(P["kd_x"], P["kd_y"])
    zdot_cl: dict[int, sp.Matrix] = {}
    front_vel: list[sp.Matrix] = []
    nominal_vel: list[sp.Matrix] = []
    refs: list[tuple[sp.Symbol, sp.Symbol]] = []
    per_robot = []
    ctrl: dict[sp.Symbol, sp.Expr] = {}
    for r, i in zip(robots, idx, strict=True):
        qx, qy, phi, pf, pphi = r.system.states
        s = _sfx(i)
        qb, pb = _error_symbols(i)
        # measurements: own position, own heading, own reference state q* (a controller state)
        mqx, mqy, mphi = sp.symbols(f"meas_q_x{s} meas_q_y{s} meas_phi{s}", real=True)
        rx, ry = sp.symbols(f"ref_x{s} ref_y{s}", real=True)
        refs.append((rx, ry))
        ctrl[rx], ctrl[ry] = sp.cos(mphi) * P["v_star"], sp.sin(mphi) * P["v_star"]  # q*'
        # closed-loop coordinates: qbar = q - q*, phibar = phi - phi*, pbar = p - M v*
        to_cl = {
            phi: qb[2] + P["phi_star"],
            pf: pb[0] + P["m"] * P["v_star"],
            pphi: pb[1],
        }
        meas[mqx] = rx + qb[0]  # measured position = own reference + position error
        meas[mqy] = ry + qb[1]
        meas[mphi] = qb[2] + P["phi_star"]
        phim = mphi
        Sm = sp.Matrix([[sp.cos(phim), 0], [sp.sin(phim), 0], [0, 1]])
        qbm = sp.Matrix([mqx - rx, mqy - ry, phim - P["phi_star"]])
        # dU/dqbar evaluated at the measured errors
        t = sp.symbols("t0:3", real=True)
        Ut = potential(potential_kind, t)
        dU = sp.Matrix([sp.diff(Ut, ti) for ti in t]).xreplace(dict(zip(t, qbm, strict=True)))
        Dr_m = friction_matrix(friction, phim)
        u = -Sm.T * dU + _feedforward(feedforward, Dr_m, vstar)
        sig = {mqx, mqy, mphi, rx, ry}
        per_robot.append(_Robot(r, qb, pb, to_cl, u, sig, phim))
        Gp = front_map(qb[2] + P["phi_star"])
        v = Mr.inv() * (sp.Matrix(pb) + Mr * vstar)
        front_vel.append(Gp.T * v)
        nominal_vel.append(Gp.T * vstar)  # = q*' (the reference point's velocity)
    # edge terms of the laws
    for k, rob in enumerate(per_robot):
        u, sig = rob.u, rob.signals
        if B is not None:
            Gm = front_map(rob.phi_meas)
            for j in range(M):
                b = B[k, j]
                if b == 0:
                    continue
                zbm = sp.Matrix(zb_meas[j])
                # allowed: the relative front-end position over each incident edge and that
                # edge's controller state -- no velocities, nothing of non-neighbours
                sig |= set(zb_meas[j]) | set(zd_meas[j])
                if relative_to == "references":
                    # zbar measured relative to the robots' reference points q* (needs the
                    # neighbour's reference state, a controller state it does not measure)
                    head, tail = _ends(B, j)
                    rh, rt = refs[head], refs[tail]
                    zbm = zbm - (sp.Matrix(rh) - sp.Matrix(rt))
                    sig |= set(refs[k])
                if law in ("24", "24_corrected"):
                    u = u - b * Gm * (Kf * zbm + Df * Kc * (zbm - Kd * sp.Matrix(zd_meas[j])))
                elif law == "20":
                    u = u - b * Gm * (Kf * zbm + Df * sp.Matrix(zdot_meas[j]))
        laws[k + 1] = sp.ImmutableMatrix(u)
        signals[k + 1] = frozenset(sig)
        rob.u = u
    for j in range(M):
        meas[zb_meas[j][0]], meas[zb_meas[j][1]] = zb[j]
        meas[zd_meas[j][0]], meas[zd_meas[j][1]] = zd[j]
        rel = sp.zeros(2, 1)
        nom = sp.zeros(2, 1)
        for k in range(N):
            rel += B[k, j] * front_vel[k]
            nom += B[k, j] * nominal_vel[k]
        meas[zdot_meas[j][0]], meas[zdot_meas[j][1]] = rel
        velocity |= set(zdot_meas[j])
        if relative_to == "references":
            # the measured relative front-end position in closed-loop coordinates
            head, tail = _ends(B, j)
            off = sp.Matrix(refs[head]) - sp.Matrix(refs[tail])
            meas[zb_meas[j][0]], meas[zb_meas[j][1]] = sp.Matrix(zb[j]) + off
            zdot_cl[j] = rel - nom
        else:
            zdot_cl[j] = rel
    # assemble the closed-loop field: plant (6) with u, reference integrators, edge states
    for rob, (rx, ry) in zip(per_robot, refs, strict=True):
        qb, pb, to_cl = rob.qb, rob.pb, rob.to_cl
        sys = rob.reduced.system
        (port,) = sys.ports.values()
        f = sys.dynamics.xreplace(dict(zip(port.inputs, rob.u, strict=True)))
        f = sp.expand(f.xreplace(meas).xreplace(to_cl))
        # qbar' = q' - q*' with q*' = (cos phi, sin phi) v_f*; phibar' = phi'; pbar' = p'
        fq = sp.Matrix([f[0] - ctrl[rx].xreplace(meas), f[1] - ctrl[ry].xreplace(meas), f[2]])
        left = {x for x in f.free_symbols if x.name.startswith("ref_")}
        if left:
            raise ph.ModelError(f"the closed loop depends on the reference states {left} themselves")
        cl_states.extend([*qb, *pb])
        fields.extend([*fq, f[3], f[4]])
    if B is not None:
        for j in range(M):
            cl_states.extend(zb[j])
            fields.extend(zdot_cl[j])
        if law in ("24", "24_corrected"):
            for j in range(M):
                zbm = sp.Matrix(zb_meas[j])
                if relative_to == "references":
                    head, tail = _ends(B, j)
                    zbm = zbm - (sp.Matrix(refs[head]) - sp.Matrix(refs[tail]))
                rate = Kc * (zbm - Kd * sp.Matrix(zd_meas[j]))  # (23)
                ctrl.update(zip(zd_meas[j], rate, strict=True))
                cl_states.extend(zd[j])
                fields.extend(rate.xreplace(meas))
    field = sp.ImmutableMatrix([sp.expand(e) for e in fields])
    syms = set(field.free_symbols)
    for law_i in laws.values():
        syms |= law_i.free_symbols
    used = sorted(syms & set(P.values()), key=lambda s: s.name)
    return Loop(
        states=tuple(cl_states),
        field=field,
        laws=laws,
        signals=signals,
        velocity_signals=frozenset(velocity),
        measurement_map=dict(meas),
        params=tuple(used),
        controller_dynamics=ctrl,
    )


# ---------------------------------------------------------------------------- formation


def edge_coupling(law: str, index: int | None = None) -> ph.PHSystem:
    """The edge component of the claimed closed loops.

    ``law="20"``: the virtual spring, state zbar_j, H^f_j = 1/2 zbar^T K^f zbar, port ``rel``
    (input: relative front-end velocity; output: spring force).
    ``law="24"``: adds the dynamic extension (23) as state z^d_j with
    H = H^f + 1/2 (zbar - K^d z^d)^T K^c (zbar - K^d z^d) (25) and R = blkdiag(0, (K^d)^-1) (26).
    """
    P = params()
    s = _sfx(index)
    zb = sp.symbols(f"zbar_x{s} zbar_y{s}", real=True)
    Kf = sp.diag(P["kf_x"], P["kf_y"])
    z = sp.Matrix(zb)
    if law == "20":
        return ph.PHSystem(
            name=f"spring{s}",
            states=zb,
            hamiltonian=(z.T * Kf * z)[0, 0] / 2,
            J=sp.zeros(2),
            ports={"rel": sp.eye(2)},
            params=(P["kf_x"], P["kf_y"]),
        )
    if law not in ("24", "24_corrected"):
        raise ph.ModelError(f"law={law!r}: expected '20', '24' or '24_corrected'")
    zd = sp.symbols(f"zd_x{s} zd_y{s}", real=True)
    w = z - sp.diag(P["kd_x"], P["kd_y"]) * sp.Matrix(zd)
    Kc = sp.diag(P["kc_x"], P["kc_y"])
    gains: tuple[sp.Symbol, ...] = (P["kf_x"], P["kf_y"], P["kc_x"], P["kc_y"], P["kd_x"], P["kd_y"])
    if law == "24":
        H = (z.T * Kf * z)[0, 0] / 2 + (w.T * Kc * w)[0, 0] / 2
        R = sp.diag(0, 0, 1 / P["kd_x"], 1 / P["kd_y"])
    else:  # H' with D^f K^c, R' = (D^f K^d)^-1: what law (24) actually produces
        Df = sp.diag(P["df_x"], P["df_y"])
        H = (z.T * Kf * z)[0, 0] / 2 + (w.T * Df * Kc * w)[0, 0] / 2
        R = sp.diag(0, 0, 1 / (P["kd_x"] * P["df_x"]), 1 / (P["kd_y"] * P["df_y"]))
        gains = (*gains, P["df_x"], P["df_y"])
    return ph.PHSystem(
        name=f"extension{s}",
        states=(*zb, *zd),
        hamiltonian=H,
        J=sp.zeros(4),
        R=R,
        ports={"rel": sp.Matrix.vstack(sp.eye(2), sp.zeros(2))},
        params=gains,
    )


def check_formation_graph(incidence) -> str:
    """Classify the formation graph and warn where the paper's Theorem 1 does not apply.

    Returns ``"tree"``, ``"ring"``, ``"cyclic"`` (has a cycle, not a ring) or
    ``"disconnected"``. Warns (:class:`phsym.PHSymWarning`) for the last two: the objectives
    need a connected graph, and Theorem 1 covers acyclic graphs and rings only.
    """
    import warnings

    g = incidence if isinstance(incidence, ph.Graph) else ph.Graph.from_incidence(incidence)
    N, M = g.n_nodes, g.n_edges
    pairs = list(zip(g.tail, g.head, strict=True))
    from phsym import _sym

    if len(_sym.connected_components(N, pairs)) != 1:
        warnings.warn(
            f"formation graph ({N} nodes, {M} edges) is disconnected: the objectives need a connected graph",
            ph.PHSymWarning,
            stacklevel=2,
        )
        return "disconnected"
    if M == N - 1:
        return "tree"
    degree = [0] * N
    for t, h in pairs:
        degree[t] += 1
        degree[h] += 1
    if M == N and all(k == 2 for k in degree):
        return "ring"
    warnings.warn(
        f"formation graph ({N} nodes, {M} edges) has a cycle but is not a ring: the paper's Theorem 1 "
        "covers acyclic graphs and rings only",
        ph.PHSymWarning,
        stacklevel=2,
    )
    return "cyclic"


def formation_claim(
    incidence: sp.MatrixBase, law: str = "24", friction: str = "physical", potential_kind: str = "logcosh"
) -> ph.PHSystem:
    """The claimed closed loop, built by composition: robots (15) on the nodes with front-end
    ports, edge couplings on the edges, over the graph; plus the virtual damper
    G* D^f G*^T of (20)'s D-bar, which (26) keeps.

    ``law="20"``: the closed loop printed after (20); ``law="24"``: (26) with H of (25);
    ``law="24_corrected"``: the pH form that law (24) produces (H' with D^f K^c, R' with
    (D^f K^d)^-1, no virtual damper) -- exact for ``formation_truth(relative_to="references")``.
    """
    B = ph.incidence_matrix(incidence)
    check_formation_graph(B)
    N, M = B.shape
    P = params()
    damped = law != "24_corrected"
    nodes = [
        robot_closed_loop_node(friction, potential_kind, i, front_ports=True, damper_port=damped)
        for i in range(1, N + 1)
    ]
    edges = [edge_coupling(law, j) for j in range(1, M + 1)]
    net = ph.network(
        B,
        nodes=nodes,
        edges=edges,
        node_port="front",
        edge_port="rel",
        name=f"formation_{law}",
        unrolled=True,
    )
    if law == "24_corrected":
        return net
    ports = [net.port(f"{n.name}.front_damper") for n in nodes]
    BI = sp.kronecker_product(sp.Matrix(B), sp.eye(2))
    Df = sp.kronecker_product(sp.eye(M), sp.diag(P["df_x"], P["df_y"]))
    return ph.add_damper(net, ports, BI * Df * BI.T, params=(P["df_x"], P["df_y"]), name=f"claim_{law}")


def formation_truth(
    incidence: sp.MatrixBase,
    law: str = "24",
    friction: str = "physical",
    potential_kind: str = "logcosh",
    feedforward: str = "compensate",
    relative_to: str = "front_ends",
) -> Loop:
    """N robots (6, computed) with reference integrators, the edge controller states z^d (23)
    for law (24), and the laws (20) or (24) as functions of each robot's measurements, in the
    coordinates (qbar, pbar, zbar, z^d) with zbar_j = r_head - r_tail - z*_j (front ends).

    ``relative_to="references"`` measures zbar relative to the robots' reference points,
    zbar_j = (r_head - q*_head) - (r_tail - q*_tail) - z*_j: the variant for which a pH form
    is exact, at the price of the neighbours' reference states in the law."""
    B = ph.incidence_matrix(incidence)
    check_formation_graph(B)
    if law not in ("20", "24"):
        raise ph.ModelError(f"law={law!r}: expected '20' or '24'")
    _check_option(relative_to, ("front_ends", "references"), "relative_to")
    return _robots_truth(B.rows, B, friction, potential_kind, feedforward, law, relative_to)
