"""Composition: results equal the hand-derived systems, and proofs cite the parts."""

from __future__ import annotations

import networkx as nx
import sympy as sp

import phsym as ph
from phsym.models.components import dc_motor, mass, mass_spring_damper, spring


def test_coordinate_change_transforms_dynamics_exactly():
    # xi' = Phi^-1 f(phi(xi)) must equal the transformed pH form (J', R', g', H')
    msd = mass_spring_damper()
    q, p = msd.states
    m, k, c = msd.params
    Q, P = sp.symbols("Q P", real=True)
    phi = {q: Q + P, p: 2 * P - Q}  # an invertible linear map
    new = ph.change_coordinates(msd, (Q, P), phi)
    Phi = sp.Matrix([[1, 1], [-1, 2]])
    (u,) = msd.inputs
    expected = Phi.inv() * msd.dynamics.xreplace(phi)
    assert sp.simplify(new.dynamics - expected) == sp.zeros(2, 1)
    # outputs are unchanged
    assert sp.simplify(new.output("force") - msd.output("force").xreplace(phi)) == sp.zeros(1, 1)
    res = ph.verify(new)
    assert res.status is ph.Status.PROVED
    assert "congruence" in res.certificate.methods()


def test_nonlinear_coordinate_change():
    # q = sinh(s): Phi = cosh(s) > 0
    msd = mass_spring_damper()
    q, p = msd.states
    s, P = sp.symbols("s P", real=True)
    new = ph.change_coordinates(msd, (s, P), {q: sp.sinh(s), p: P})
    expected = sp.Matrix([msd.dynamics[0] / sp.cosh(s), msd.dynamics[1]]).xreplace({q: sp.sinh(s), p: P})
    assert sp.simplify(new.dynamics - expected) == sp.zeros(2, 1)
    assert ph.verify(new).status is ph.Status.PROVED


def test_substitution_carries_proofs_when_values_are_admissible():
    mot = dc_motor()
    L, I, K, ra, b = mot.params
    num = ph.substitute(mot, {L: sp.Rational(1, 10), I: 2, K: sp.Float("0.5")})
    assert num.params == (ra, b)
    res = ph.verify(num)
    assert res.status is ph.Status.PROVED
    assert "instance (values satisfy the parameters' assumptions)" in str(res.certificate)


def test_heterogeneous_network_from_networkx():
    # a star: centre 'c' with three leaves; node systems differ (masses and a damped mass)
    G = nx.DiGraph([("c", "l1"), ("c", "l2"), ("c", "l3")])
    nodes = [
        mass("centre"),
        ph.rename(mass("l1"), "l1"),
        ph.rename(mass("l2"), "l2"),
        ph.rename(mass("l3"), "l3"),
    ]
    cdamp = sp.Symbol("d", positive=True)
    nodes[1] = ph.PHSystem(
        "l1d",
        nodes[1].states,
        nodes[1].hamiltonian,
        [[0]],
        R=[[cdamp]],
        ports={"force": [[1]]},
        params=(*nodes[1].params, cdamp),
    )
    net = ph.network(
        G, nodes=nodes, edges=spring("s"), node_port="force", edge_port="in", name="star", unrolled=True
    )
    B = ph.incidence_matrix(G)
    assert B == sp.Matrix([[-1, -1, -1], [1, 0, 0], [0, 1, 0], [0, 0, 1]])
    assert net.n == 7
    assert ph.verify(net).status is ph.Status.PROVED
    # node 2's damper shows up in R, nowhere else
    assert net.R[1, 1] == cdamp and sum(1 for e in net.R if e != 0) == 1


def test_network_with_external_ports_left_open():
    drive = [
        ph.PHSystem(
            "n1",
            (sp.Symbol("p_a", real=True),),
            sp.Symbol("p_a", real=True) ** 2 / 2,
            [[0]],
            ports={"force": [[1]], "push": [[1]]},
        )
    ]
    rest = [ph.rename(mass("n"), str(i)) for i in (2, 3)]
    net = ph.network(
        ph.line_incidence(3),
        nodes=drive + rest,
        edges=spring("s"),
        node_port="force",
        edge_port="in",
        unrolled=True,
    )
    assert list(net.ports) == ["n1.push"]
    res = ph.verify(net)
    assert res.status is ph.Status.PROVED and res.claim == "dH/dt <= y^T u"


def test_ring_network_skew_by_construction():
    ring = ph.network(
        ph.ring_incidence(4),
        nodes=mass("m"),
        edges=spring("s"),
        node_port="force",
        edge_port="in",
        unrolled=True,
    )
    assert ring.J + ring.J.T == sp.zeros(8)
    res = ph.verify(ring)
    assert res.status is ph.Status.PROVED
    assert sp.simplify(res.dHdt) == 0


def test_state_dependent_coupling():
    # u = Gamma(x) y with Gamma = [[0, -a(x)], [a(x), 0]] skew for any a(x)
    x1, x2 = sp.symbols("x1 x2", real=True)
    A = ph.PHSystem("A", (x1,), x1**2 / 2, [[0]], ports={"p": [[1]]})
    Bs = ph.PHSystem("B", (x2,), x2**2 / 2, [[0]], ports={"p": [[1]]})
    gam = ph.Coupling((A.port("p"), Bs.port("p")), [[0, -sp.cos(x1)], [sp.cos(x1), 0]])
    sys = ph.interconnect(A, Bs, connections=[gam])
    assert sys.J == sp.Matrix([[0, -sp.cos(x1)], [sp.cos(x1), 0]])
    assert ph.verify(sys).status is ph.Status.PROVED


def test_latex_and_summary():
    msd = mass_spring_damper()
    tex = msd.latex()
    assert r"\begin{aligned}" in tex and r"g_{\mathrm{force}}" in tex and r"\frac{p^{2}}{2 m}" in tex
    assert msd._repr_latex_().startswith("$$")
    res = ph.verify(msd)
    s = str(res)
    assert s.splitlines()[0] == "mass_spring_damper: dH/dt <= y^T u -- PROVED"
    assert s.splitlines()[1] == "  on the declared domain: c > 0; k > 0; m > 0 (the symbols' assumptions)"
    assert len(s.splitlines()) == 6  # the headline, the domain, four checks
    assert repr(msd) == "PHSystem('mass_spring_damper', n=2, ports=[force:1], params=3)"


def test_composite_verification_reuses_part_proofs():
    # verifying the template once is enough for any number of copies
    tmpl = mass("m")
    ph.verify(tmpl)
    proofs_before = tmpl.__dict__["_phsym_structure"]
    net = ph.network(
        ph.line_incidence(5), nodes=tmpl, edges=spring("s"), node_port="force", edge_port="in", unrolled=True
    )
    ph.verify(net)
    assert tmpl.__dict__["_phsym_structure"] is proofs_before
