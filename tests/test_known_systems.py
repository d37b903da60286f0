"""Reference systems with closed forms from the literature.

[vdSJ14] A. van der Schaft, D. Jeltsema, Port-Hamiltonian Systems Theory: An Introductory
         Overview, Found. Trends Syst. Control 1(2-3), 2014.
[vdSM13] A. van der Schaft, B. Maschke, Port-Hamiltonian systems on graphs, SIAM J. Control
         Optim. 51(2), 2013 (mass-spring networks: p' = -B dH/dz, z' = B^T dH/dp).
"""

from __future__ import annotations

import pytest
import sympy as sp

import phsym as ph
from phsym.models.components import dc_motor, mass, mass_spring_damper, series_rlc, spring


def zero(e) -> bool:
    return sp.simplify(e) == 0


def test_mass_spring_damper_dHdt_closed_form():
    # [vdSJ14] Ex. 2.1: dH/dt = -c v^2 + v F with v = p/m
    msd = mass_spring_damper()
    q, p = msd.states
    m, k, c = msd.params
    (u,) = msd.inputs
    res = ph.verify(msd)
    assert res.status is ph.Status.PROVED
    assert zero(res.dHdt - (-c * (p / m) ** 2 + (p / m) * u))
    assert res.certificate is not None and "pH structure" in res.certificate.method
    assert res.counterexample is None and res.reason is None
    # the literal dH/dt along the vector field agrees with the certificate's form
    assert zero((msd.grad_H.T * msd.dynamics)[0, 0] - res.dHdt)
    assert msd.output("force") == sp.Matrix([p / m])


def test_series_rlc():
    # [vdSJ14] Sec. 2.2: current i = phi/L; dH/dt = -r i^2 + i V
    rlc = series_rlc()
    Q, phi = rlc.states
    C, L, r = rlc.params
    (V,) = rlc.inputs
    res = ph.verify(rlc)
    assert res.status is ph.Status.PROVED
    assert zero(res.dHdt - (-r * (phi / L) ** 2 + phi / L * V))
    assert sp.simplify(rlc.dynamics - sp.Matrix([phi / L, -Q / C - r * phi / L + V])) == sp.zeros(2, 1)


def test_dc_motor():
    # [vdSJ14] Ex. 2.4: L di/dt = -r_a i - K w + V, I dw/dt = K i - b w - tau
    mot = dc_motor()
    phi, p = mot.states
    L, I, K, ra, b = mot.params
    V, tau = mot.inputs
    i, w = phi / L, p / I
    res = ph.verify(mot)
    assert res.status is ph.Status.PROVED
    assert sp.simplify(mot.dynamics - sp.Matrix([-ra * i - K * w + V, K * i - b * w - tau])) == sp.zeros(2, 1)
    assert zero(res.dHdt - (-ra * i**2 - b * w**2 + i * V - w * tau))


def two_masses_spring_damper():
    """Two masses coupled by a spring (interconnect) and a relative damper (add_damper)."""
    c = sp.Symbol("c", positive=True)
    m1, m2 = sp.symbols("m1 m2", positive=True)
    p1, p2 = sp.symbols("p1 p2", real=True)
    a = ph.PHSystem(
        "a", (p1,), p1**2 / (2 * m1), [[0]], ports={"spring": [[1]], "damper": [[1]]}, params=(m1,)
    )
    b = ph.PHSystem(
        "b", (p2,), p2**2 / (2 * m2), [[0]], ports={"spring": [[1]], "damper": [[1]]}, params=(m2,)
    )
    s = spring("s")
    # u_a = y_s, u_b = -y_s, u_s = y_b - y_a  (elongation z = q_b - q_a)
    gamma = ph.Coupling(
        (a.port("spring"), b.port("spring"), s.port("in")), [[0, 0, 1], [0, 0, -1], [-1, 1, 0]]
    )
    sys = ph.interconnect(a, s, b, connections=[gamma])
    damped = ph.add_damper(sys, [sys.port("a.damper"), sys.port("b.damper")], [[c, -c], [-c, c]], params=(c,))
    return damped, (p1, p2, s.states[0]), (m1, m2, s.params[0], c)


def test_two_masses_coupled_by_spring_and_damper():
    # hand-written: x = (p1, z, p2), H = p1^2/2m1 + k z^2/2 + p2^2/2m2
    sys, (p1, p2, z), (m1, m2, k, c) = two_masses_spring_damper()
    assert sys.states == (p1, z, p2)
    J = sp.Matrix([[0, 1, 0], [-1, 0, 1], [0, -1, 0]])
    R = sp.Matrix([[c, 0, -c], [0, 0, 0], [-c, 0, c]])
    assert sys.J == J
    assert sys.R == R
    assert zero(sys.hamiltonian - (p1**2 / (2 * m1) + k * z**2 / 2 + p2**2 / (2 * m2)))
    assert list(sys.ports) == []
    res = ph.verify(sys)
    assert res.status is ph.Status.PROVED
    # the damper's PSD proof is a congruence of D, cited, not a direct proof of R
    assert {"sum", "congruence", "cited"} <= res.certificate.methods()
    v1, v2 = p1 / m1, p2 / m2
    assert zero(res.dHdt + c * (v2 - v1) ** 2)


def test_chain_of_three_masses_matches_hand_written_matrices():
    # [vdSM13]: p' = -B dH/dz, z' = B^T dH/dp for the path 1 -> 2 -> 3
    chain = ph.network(
        ph.line_incidence(3),
        nodes=mass("m"),
        edges=spring("s"),
        node_port="force",
        edge_port="in",
        unrolled=True,
    )
    B = sp.Matrix([[-1, 0], [1, -1], [0, 1]])
    J = sp.BlockMatrix([[sp.zeros(3), -B], [B.T, sp.zeros(2)]]).as_explicit()
    assert chain.J == J
    assert chain.R == sp.zeros(5)
    p = sp.symbols("p_1:4", real=True)
    z = sp.symbols("z_1:3", real=True)
    m, k = sp.Symbol("m", positive=True), sp.Symbol("k", positive=True)
    assert chain.states == (*p, *z)
    assert zero(chain.hamiltonian - (sum(pi**2 for pi in p) / (2 * m) + k * sum(zi**2 for zi in z) / 2))
    res = ph.verify(chain)
    assert res.status is ph.Status.PROVED
    assert zero(res.dHdt)  # lossless network
    # the node template is proved once and cited by every copy
    assert "3 renamed copies of 'm'" in str(res.certificate)
    assert "2 renamed copies of 's'" in str(res.certificate)


def test_negative_resistor_refuted_with_point():
    rlc = series_rlc()
    C, L, r = rlc.params
    bad = ph.substitute(rlc, {r: -r})
    res = ph.verify(bad)
    assert res.status is ph.Status.REFUTED
    psd = res.check("R >= 0")
    assert psd.status is ph.Status.REFUTED
    # re-check the counterexample independently: v^T R v < 0 at the point
    point = psd.counterexample
    v = sp.Matrix(psd.evidence["vector"])
    assert float((v.T * bad.R * v)[0, 0].subs(point)) < 0
    pas = res.check("dH/dt")
    Q, phi = bad.states
    assert pas.status is ph.Status.REFUTED
    val = (-bad.grad_H.T * bad.R * bad.grad_H)[0, 0].subs(pas.counterexample)
    assert float(val) > 0  # dH/dt - y^T u > 0 there
    assert "REFUTED" in str(res)


def test_non_skew_J_rejected_with_entry():
    q, p = sp.symbols("q p", real=True)
    k, c = sp.symbols("k c", positive=True)
    with pytest.raises(
        ph.ModelError, match=r"J\[0,1\] \+ J\[1,0\] = -c \+ k, not 0: J must be skew-symmetric"
    ):
        ph.PHSystem("bad", (q, p), q**2 + p**2, [[0, k], [-c, 0]], params=(k, c))
