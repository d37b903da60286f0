"""The paper's models and the audit findings (each a regression test).

Equation numbers refer to shared/paper/passivity-formation-control.md; conventions to
shared/paper/CONVENTIONS.md.
"""

from __future__ import annotations

from pathlib import Path

import pytest
import sympy as sp

import phsym as ph
from phsym.mechanics import reduce_nonholonomic
from phsym.models import paper

ROOT = Path(__file__).resolve().parents[1]
Pp = paper.params()


def zero(M) -> bool:
    return sp.simplify(sp.Matrix(M)) == sp.zeros(*sp.Matrix(M).shape)


# ------------------------------------------------------------------ reduction (1)-(6)


@pytest.mark.parametrize("friction", paper.FRICTIONS)
def test_reduction_gives_printed_6(friction):
    red = paper.wheeled_robot(friction)
    sys = red.system
    qx, qy, phi, pf, pphi = sys.states
    S = sp.Matrix([[sp.cos(phi), 0], [sp.sin(phi), 0], [0, 1]])
    assert zero(red.S - S)
    assert red.reduced_mass == sp.diag(Pp["m"], Pp["I_cm"])
    assert red.bracket == sp.zeros(2)
    assert zero(sys.J - sp.BlockMatrix([[sp.zeros(3), S], [-S.T, sp.zeros(2)]]).as_explicit())
    Dr = sp.Matrix(sys.R)[3:, 3:]
    if friction == "physical":  # conventions: D^rb = diag(d_f, d_f, d_phi) gives D^r = diag(d_f, d_phi)
        assert Dr == sp.diag(Pp["d_f"], Pp["d_phi"])
    else:  # printed D^rb = diag(d_f, d_phi, d_phi): D^r depends on phi
        assert zero(Dr - sp.diag(Pp["d_f"] * sp.cos(phi) ** 2 + Pp["d_phi"] * sp.sin(phi) ** 2, Pp["d_phi"]))
    assert sys.ports["u"].g == sp.Matrix.vstack(sp.zeros(3, 2), sp.eye(2))
    assert ph.verify(sys).status is ph.Status.PROVED


def projected_full_dynamics(rb, red, A):
    """d/dt (S^T p) along the full constrained dynamics (with the constraint force), on the
    constraint manifold -- independent of the bracket formula of the reduction."""
    k = len(red.S.rows * [0])
    q, p = rb.states[:k], rb.states[k:]
    Minv = sp.Matrix(k, k, lambda i, j: sp.diff(rb.hamiltonian, p[i], p[j]))
    pv = sp.Matrix(p)
    qdot = Minv * pv
    G = A.T * Minv
    dG = sum((sp.diff(G, s) * qd for s, qd in zip(q, qdot, strict=True)), sp.zeros(*G.shape))
    force = -sp.Matrix([sp.diff(rb.hamiltonian, s) for s in q]) - sp.Matrix(rb.R)[k:, k:] * qdot
    for port in rb.ports.values():
        force += port.g[k:, :] * sp.Matrix(port.inputs)
    lam = -(G * A).inv() * (dG * pv + G * force)
    pdot = force + A * lam
    Sdot = sum((sp.diff(red.S, s) * qd for s, qd in zip(q, qdot, strict=True)), sp.zeros(*red.S.shape))
    ptil_dot = Sdot.T * pv + red.S.T * pdot
    return sp.simplify(ptil_dot.xreplace(dict(zip(p, red.momenta_on_manifold, strict=True))))


def test_robot_reduction_equals_projected_constrained_dynamics():
    rb = paper.rigid_body_robot()
    red = paper.wheeled_robot()
    A = sp.Matrix([sp.sin(rb.states[2]), -sp.cos(rb.states[2]), 0])
    reduced_pdot = red.system.dynamics[3:, 0]
    assert zero(projected_full_dynamics(rb, red, A) - reduced_pdot)
    # the dropped force is the lateral centripetal force m v_f v_phi
    phi, pf, pphi = red.system.states[2:]
    lateral = sp.Matrix([-sp.sin(phi), sp.cos(phi), 0]) * pf * pphi / Pp["I_cm"]
    assert zero(red.constraint_force - lateral)


def chaplygin_sleigh():
    """Contact point (x, y), heading th; centre of mass a ahead of the contact point."""
    x, y, th = sp.symbols("x y theta", real=True)
    px, py, pth = sp.symbols("p_x p_y p_theta", real=True)
    m, I, a = sp.symbols("m I a", positive=True)
    # T = m/2 |d/dt (x + a cos th, y + a sin th)|^2 + I/2 th'^2
    M = sp.Matrix(
        [
            [m, 0, -m * a * sp.sin(th)],
            [0, m, m * a * sp.cos(th)],
            [-m * a * sp.sin(th), m * a * sp.cos(th), I + m * a**2],
        ]
    )
    pv = sp.Matrix([px, py, pth])
    H = sp.simplify((pv.T * M.inv() * pv)[0, 0] / 2)
    J = sp.BlockMatrix([[sp.zeros(3), sp.eye(3)], [-sp.eye(3), sp.zeros(3)]]).as_explicit()
    sys = ph.PHSystem("sleigh", (x, y, th, px, py, pth), H, J, params=(m, I, a))
    A = sp.Matrix([-sp.sin(th), sp.cos(th), 0])  # no sideways slip of the contact point
    return sys, A, (m, I, a)


def test_second_nonholonomic_system_chaplygin_sleigh():
    # Bloch, Nonholonomic Mechanics and Control (2003), Sec. 1.7: with v the forward speed of
    # the contact point and w = th': v' = a w^2, w' = -m a v w / (I + m a^2)
    sys, A, (m, I, a) = chaplygin_sleigh()
    pf, pw = sp.symbols("p_v p_w", real=True)
    red = reduce_nonholonomic(sys, sys.states[:3], sys.states[3:], A, (pf, pw))
    assert red.bracket != sp.zeros(2)  # a genuinely gyroscopic reduced J
    assert ph.verify(red.system).status is ph.Status.PROVED
    Mr_inv = red.reduced_mass.inv()
    v, w = sp.symbols("v w", real=True)
    ptil = red.reduced_mass * sp.Matrix([v, w])
    vel_dot = Mr_inv * red.system.dynamics[3:, 0].xreplace(dict(zip((pf, pw), ptil, strict=True)))
    assert zero(vel_dot - sp.Matrix([a * w**2, -m * a * v * w / (I + m * a**2)]))
    assert zero(projected_full_dynamics(sys, red, A) - red.system.dynamics[3:, 0])


def test_reduction_errors():
    rb = paper.rigid_body_robot()
    A = sp.Matrix([sp.sin(rb.states[2]), -sp.cos(rb.states[2]), 0])
    with pytest.raises(ph.ModelError, match=r"constraint A: expected 3 rows"):
        reduce_nonholonomic(rb, rb.states[:3], rb.states[3:], A[:2, :], sp.symbols("a b", real=True))
    with pytest.raises(ph.ModelError, match=r"S: A\^T S is not zero"):
        reduce_nonholonomic(
            rb, rb.states[:3], rb.states[3:], A, sp.symbols("a b", real=True), S=sp.eye(3)[:, :2]
        )
    with pytest.raises(ph.ModelError, match=r"reduced_momenta: expected 2 symbols"):
        reduce_nonholonomic(rb, rb.states[:3], rb.states[3:], A, sp.symbols("a b c", real=True))
    from phsym.models.components import mass_spring_damper

    msd = mass_spring_damper()
    with pytest.raises(ph.ModelError, match=r"R must vanish outside the momentum block"):
        reduce_nonholonomic(
            ph.PHSystem("x", msd.states, msd.hamiltonian, msd.J, R=[[1, 0], [0, 0]], params=msd.params),
            msd.states[:1],
            msd.states[1:],
            sp.Matrix([[1]]),
            (),
        )


# ------------------------------------------------------------------ Proposition 1


@pytest.mark.parametrize(
    ("feedforward", "expected"),
    [
        ("compensate", 0),
        ("as_printed_12", -2 * Pp["d_f"] * Pp["v_star"]),
        ("omitted_24", -Pp["d_f"] * Pp["v_star"]),
    ],
)
def test_15_matches_only_with_the_compensating_feedforward(feedforward, expected):
    claim = paper.heading_velocity_claim()
    truth = paper.heading_velocity_truth(feedforward=feedforward)
    res = ph.match(truth.field, claim, truth.params)
    assert list(res) == [0, 0, 0, expected, 0]


@pytest.mark.parametrize("friction", paper.FRICTIONS)
def test_17_proved_for_the_true_loop_and_refuted_with_the_printed_sign(friction):
    claim = paper.heading_velocity_claim(friction)
    ok = paper.heading_velocity_truth(friction)
    res = ph.verify_dynamics(ok.field, ok.states, claim.hamiltonian, ok.params)
    assert res.status is ph.Status.PROVED
    bad = paper.heading_velocity_truth(friction, feedforward="as_printed_12")
    res = ph.verify_dynamics(bad.field, bad.states, claim.hamiltonian, bad.params)
    assert res.status is ph.Status.REFUTED
    assert float(res.dHdt.xreplace(res.counterexample)) > 0


def test_potential_alternative_is_also_passive():
    claim = paper.heading_velocity_claim(potential_kind="quadratic")
    truth = paper.heading_velocity_truth(potential_kind="quadratic")
    assert ph.verify_match(truth.field, claim, extra_params=truth.params).status is ph.Status.PROVED
    with pytest.raises(ph.ModelError, match=r"potential='cubic': expected one of"):
        paper.heading_velocity_claim(potential_kind="cubic")


# ------------------------------------------------------------------ formation, N = 3


@pytest.fixture(scope="module", params=["line", "ring"])
def graph(request):
    return ph.line_incidence(3) if request.param == "line" else ph.ring_incidence(3)


def test_information_pattern(graph):
    t20 = paper.formation_truth(graph, "20")
    viol = ph.information_violations(t20.laws, t20.signals, t20.params, t20.velocity_signals)
    assert viol and all("(a velocity)" in v for v in viol)
    with pytest.raises(ph.ModelError, match=r"law of agent 1 uses meas_zdot_x_1 \(a velocity\)"):
        ph.check_information_pattern(t20.laws, t20.signals, t20.params, t20.velocity_signals)
    t24 = paper.formation_truth(graph, "24")
    ph.check_information_pattern(t24.laws, t24.signals, t24.params, t24.velocity_signals)
    # a law that reads a non-neighbour's relative position is rejected, naming the symbol
    if graph.cols == 2:  # line: robot 1 is not on edge 2
        bad = dict(t24.laws)
        bad[1] = bad[1] + sp.Matrix([sp.Symbol("meas_zbar_x_2", real=True), 0])
        with pytest.raises(
            ph.ModelError, match=r"law of agent 1 uses meas_zbar_x_2, which it does not measure"
        ):
            ph.check_information_pattern(bad, t24.signals, t24.params, t24.velocity_signals)


def test_26_is_ph_but_not_the_closed_loop_of_24(graph):
    claim = paper.formation_claim(graph, "24")
    truth = paper.formation_truth(graph, "24")
    assert ph.verify(claim).status is ph.Status.PROVED
    res = ph.match(truth.field_in(claim.states), claim, truth.params)
    bad = {s.name for s, e in zip(claim.states, res, strict=True) if e != 0}
    N, M = graph.shape
    assert {f"zbar_{a}_{j}" for a in "xy" for j in range(1, M + 1)} <= bad  # nominal front-end drift
    assert {f"pbar_f_{i}" for i in range(1, N + 1)} <= bad  # virtual damper and D^f K^c
    # the z-rows' residual is exactly the drift v* (cos, sin)(phi_head) - (cos, sin)(phi_tail)
    zx1 = res[claim.states.index(sp.Symbol("zbar_x_1", real=True))]
    h, t = paper._ends(sp.Matrix(graph), 0)
    phis = [sp.Symbol(f"phibar_{i}", real=True) + Pp["phi_star"] for i in (h + 1, t + 1)]
    # residual = truth - claim = + v* (cos phi_head - cos phi_tail)
    assert sp.simplify(zx1 - Pp["v_star"] * (sp.cos(phis[0]) - sp.cos(phis[1]))) == 0


def test_corrected_form_exact_only_with_reference_relative_errors(graph):
    corr = paper.formation_claim(graph, "24_corrected")
    assert ph.verify(corr).status is ph.Status.PROVED
    tref = paper.formation_truth(graph, "24", relative_to="references")
    assert ph.match(tref.field_in(corr.states), corr, tref.params) == sp.zeros(corr.n, 1)
    viol = ph.information_violations(tref.laws, tref.signals, tref.params, tref.velocity_signals)
    assert viol and all("ref_" in v for v in viol)
    t = paper.formation_truth(graph, "24")
    res = ph.match(t.field_in(corr.states), corr, t.params)
    assert {s.name for s, e in zip(corr.states, res, strict=True) if e != 0} == {
        s.name for s in corr.states if s.name.startswith("zbar")
    }


def test_theorem_1_equilibrium_with_formation_error(graph):
    from phsym.models.audit import _equilibrium_with_formation_error

    claim = paper.formation_claim(graph, "24")
    truth = paper.formation_truth(graph, "24")
    pt = _equilibrium_with_formation_error(graph, claim)
    sub = {**pt, Pp["phi_star"]: sp.pi / 2}
    assert zero(truth.field_in(claim.states).xreplace(sub))  # identically in the free a_j
    assert zero(claim.dynamics.xreplace(sub))
    along = [v for s, v in pt.items() if s.name.startswith("zbar_y")]
    assert all(v.free_symbols for v in along)  # a whole family, not a point


def test_tree_network():
    # a star (centre 1, leaves 2-4): any graph works for the claims and the ground truth
    B = ph.incidence_matrix([[-1, -1, -1], [1, 0, 0], [0, 1, 0], [0, 0, 1]])
    claim = paper.formation_claim(B, "24")
    assert ph.verify(claim).status is ph.Status.PROVED
    truth = paper.formation_truth(B, "24")
    ph.check_information_pattern(truth.laws, truth.signals, truth.params, truth.velocity_signals)
    corr = paper.formation_claim(B, "24_corrected")
    tref = paper.formation_truth(B, "24", relative_to="references")
    assert ph.match(tref.field_in(corr.states), corr, tref.params) == sp.zeros(corr.n, 1)


def test_audit_report_is_up_to_date():
    from phsym.models.audit import render, run_audit

    assert (ROOT / "docs" / "audit.md").read_text() == render(run_audit()), "run: phsym audit"


def test_law_20_closed_loop_has_the_same_equilibrium_family(graph):
    from phsym.models.audit import _equilibrium_with_formation_error

    claim = paper.formation_claim(graph, "20")
    truth = paper.formation_truth(graph, "20")
    pt = _equilibrium_with_formation_error(graph, claim)
    sub = {**pt, Pp["phi_star"]: sp.pi / 2}
    assert zero(truth.field_in(claim.states).xreplace(sub))
    assert zero(claim.dynamics.xreplace(sub).xreplace({u: 0 for u in claim.inputs}))
