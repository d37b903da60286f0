"""Soundness of the proofs of templated networks (:func:`phsym.verify` on a :class:`~phsym.Network`).

Each test cites the reviewer's finding (``/tmp/findings/NN_*.py``) or the attack it comes from.
A PROVED must hold of the network phsym builds (:meth:`~phsym.Network.vector_field`,
:meth:`~phsym.Network.assemble`); a REFUTED must come with a point where that network's
``dH/dt`` is positive.
"""

from __future__ import annotations

import pytest
import sympy as sp

import phsym as ph
from phsym.errors import ModelError
from phsym.templated import EdgeKernel, Graph, NetworkTemplate, NodeKernel

ONE_EDGE = Graph(2, (1,), (0,))  # the graph the refutation searches: node 1 -> node 2


def _dHdt(vf) -> sp.Expr:
    return sp.expand(sum(sp.diff(vf.hamiltonian, s) * f for s, f in zip(vf.states, vf.field, strict=True)))


def _at(expr: sp.Expr, point: dict) -> sp.Expr:
    """``expr`` at a counterexample given by name (symbols the point leaves out do not occur)."""
    byname = {str(k): v for k, v in point.items()}
    sub = {s: sp.Float(byname[s.name], 30) for s in expr.free_symbols if s.name in byname}
    value = expr.xreplace(sub)
    assert not value.free_symbols, f"the counterexample does not fix {value.free_symbols}"
    return value


def _mass_node():
    q, p, a = sp.symbols("q p a", real=True)
    m = sp.Symbol("m", positive=True)
    return NodeKernel((q, p), (a,), [p / m, a], [p / m], hamiltonian=p**2 / (2 * m)), m


# ------------------------------------------- finding 01: assumptions on the port symbols


@pytest.mark.parametrize("where", ["head", "tail"])
def test_finding01_edge_port_symbol_with_assumption_is_refused(where):
    """Finding 01: yh declared positive let the edge fact be proved for yh > 0 only, though
    in the network yh is the node output p/m of either sign (PROVED, false)."""
    node, m = _mass_node()
    z = sp.Symbol("z", real=True)
    pos = sp.Symbol("y" + where[0], positive=True)
    real = sp.Symbol("yt" if where == "head" else "yh", real=True)
    yh, yt = (pos, real) if where == "head" else (real, pos)
    edge = EdgeKernel((z,), (yh,), (yt,), [yh - yt - yh * z], [-z], [z], hamiltonian=z**2 / 2)
    with pytest.raises(
        ModelError, match=rf"edge\.{where}: {pos.name} is declared positive=True; a port symbol"
    ):
        NetworkTemplate("t", node, edge, (m,))
    # with real port symbols the same template is refuted, at a point where the one-edge
    # network's dH/dt is positive
    yh, yt = sp.symbols("yh yt", real=True)
    edge = EdgeKernel((z,), (yh,), (yt,), [yh - yt - yh * z], [-z], [z], hamiltonian=z**2 / 2)
    tpl = NetworkTemplate("t", node, edge, (m,))
    res = ph.verify(tpl.on(Graph.line(3)))
    assert res.status is ph.Status.REFUTED
    (chk,) = res.checks
    assert _at(_dHdt(tpl.on(ONE_EDGE).vector_field()), chk.counterexample) > 0


def test_finding01_node_coupling_symbol_with_assumption_is_refused():
    q = sp.Symbol("q", real=True)
    a = sp.Symbol("a", nonnegative=True)
    yh, yt, z = sp.symbols("yh yt z", real=True)
    # with a >= 0, |a| is a at construction: the kernel "is" affine only for a >= 0
    node = NodeKernel((q,), (a,), [-q + sp.Abs(a)], [1], hamiltonian=q)
    edge = EdgeKernel((z,), (yh,), (yt,), [yh - yt], [-z], [z], hamiltonian=z**2 / 2)
    with pytest.raises(ModelError, match=r"node\.coupling: a is declared nonnegative=True"):
        NetworkTemplate("t", node, edge)
    # heterogeneous: the type is named
    real_a = sp.Symbol("a", real=True)
    other = NodeKernel((q,), (real_a,), [-q + real_a], [1], hamiltonian=q)
    with pytest.raises(ModelError, match=r"node type 'bad'\.coupling: a is declared nonnegative=True"):
        NetworkTemplate("t", {"ok": other, "bad": node}, edge)


# ------------------------------------------- finding 02: the network's states and their domain


def _cell_spring(x: sp.Symbol):
    z = sp.Symbol("z", real=True)
    node = ph.PHSystem("cell", (x,), x**2 / 2, J=[[0]], R=[[x]], ports={"c": [[1]]})
    edge = ph.PHSystem("spring", (z,), z**2 / 2, J=[[0]], ports={"in": [[1]]})
    return ph.ph_template(node, edge, "c", "in")


def _agree(net: ph.Network) -> ph.Status:
    """verify(net) and verify_dynamics of its unrolled field have one verdict."""
    vf = net.vector_field()
    assert vf.states == net.states
    whole = ph.verify(net).status
    unrolled = ph.verify_dynamics(vf.field, vf.states, vf.hamiltonian, vf.params).status
    assert whole is unrolled
    return whole


def test_finding02_network_states_keep_the_kernel_states_assumptions():
    """Finding 02: R = [[x]] with x > 0 was PROVED for the network while Network.states were
    plain reals, so the network phsym assembles had dH/dt = +1 at x_1 = -1."""
    x = sp.Symbol("x", positive=True)
    net = _cell_spring(x).on(Graph.line(3))
    assert [s.is_positive for s in net.states] == [True, True, True, None, None]
    assert net.states[0] == sp.Symbol("x_1", positive=True)
    loop = net.assemble()
    assert loop.states == net.states
    assert _agree(net) is ph.Status.PROVED
    # on R, R = [[x]] is not PSD: both refute
    assert _agree(_cell_spring(sp.Symbol("x", real=True)).on(Graph.line(2))) is ph.Status.REFUTED


def test_finding02_certificate_names_the_domain_and_that_invariance_is_not_proved():
    x = sp.Symbol("x", positive=True)
    res = ph.verify(_cell_spring(x).on(Graph.line(2)))
    assert res.status is ph.Status.PROVED
    detail = res.checks[0].certificate.detail
    assert "on the states' declared domain (x positive=True" in detail
    assert "that the flow keeps the states in it is not proved" in detail
    # no such note on R^n
    x = sp.Symbol("x", real=True)
    z = sp.Symbol("z", real=True)
    node = ph.PHSystem("cell", (x,), x**2 / 2, J=[[0]], R=[[x**2]], ports={"c": [[1]]})
    edge = ph.PHSystem("spring", (z,), z**2 / 2, J=[[0]], ports={"in": [[1]]})
    plain = ph.verify(ph.ph_template(node, edge, "c", "in").on(Graph.line(2)))
    assert plain.status is ph.Status.PROVED and "domain" not in plain.checks[0].certificate.detail


def test_finding02_hand_written_kernel_on_a_restricted_domain():
    """The kernel facts are proved on the kernel states' domain; the network lives there too."""
    x, a, z, yh, yt = sp.Symbol("x", positive=True), *sp.symbols("a z yh yt", real=True)
    node = NodeKernel((x,), (a,), [-(x**2) + a], [x], hamiltonian=x**2 / 2)
    edge = EdgeKernel((z,), (yh,), (yt,), [yh - yt], [-z], [z], hamiltonian=z**2 / 2)
    net = NetworkTemplate("t", node, edge).on(Graph.line(2))
    assert net.states[0].is_positive
    assert _agree(net) is ph.Status.PROVED
    detail = ph.verify(net).checks[0].certificate.detail
    assert "x positive=True" in detail and "not proved" in detail


# ------------------------------------------- finding 03: per-element names and shared parameters


def _spring_edge(k):
    z, yh, yt = sp.symbols("z yh yt", real=True)
    return EdgeKernel((z,), (yh,), (yt,), [yh - yt], [-k * z], [k * z], hamiltonian=k * z**2 / 2)


def test_finding03_shared_parameter_named_like_a_node_state_copy_is_refused():
    """Finding 03: a parameter c_1 became node 1's copy of state c (one sympy symbol), and the
    one-edge search reported a 'counterexample' of a network that does not exist."""
    c, a, z, yh, yt = sp.symbols("c a z yh yt", real=True)
    k1 = sp.Symbol("c_1", real=True)
    node = NodeKernel((c,), (a,), [-(c**4 - c**2 + 1) * c + a], [c], hamiltonian=c**2 / 2)
    edge = EdgeKernel(
        (z,), (yh,), (yt,), [yh - yt], [-(k1**2) * z], [k1**2 * z], hamiltonian=k1**2 * z**2 / 2
    )
    with pytest.raises(
        ModelError, match=r"shared parameter 'c_1' has the name of the node state 'c' of node"
    ):
        NetworkTemplate("t", node, edge, (k1,))


def test_finding03_shared_parameter_named_like_an_edge_state_copy_is_refused():
    node, m = _mass_node()
    zz = sp.Symbol("z_12", positive=True)  # edge 12's copy of z
    with pytest.raises(ModelError, match=r"shared parameter 'z_12' has the name of the edge state 'z'"):
        NetworkTemplate("t", node, _spring_edge(zz), (m, zz))


def test_finding03_shared_parameter_named_like_a_per_element_parameter_is_refused():
    node, m = _mass_node()
    k = sp.Symbol("k", positive=True)
    for clash, what in (
        (sp.Symbol("m_2", positive=True), "per-node parameter 'm'"),
        (sp.Symbol("k_e3", positive=True), "per-edge parameter 'k'"),
    ):
        q, p, a = node.states[0], node.states[1], node.coupling[0]
        heavy = NodeKernel((q, p), (a,), [p / m, a - clash * p], [p / m], hamiltonian=p**2 / (2 * m))
        with pytest.raises(ModelError, match=rf"shared parameter '{clash.name}' has the name of the {what}"):
            NetworkTemplate("t", heavy, _spring_edge(k), (m, k, clash), shared=(clash,))
    # no false alarms: q1, q_0, q_01, k_1e are no copy's names; nor is m_2 when m is shared too
    for name in ("q1", "q_0", "q_01", "k_1e"):
        other = sp.Symbol(name, positive=True)
        q, p, a = node.states[0], node.states[1], node.coupling[0]
        kern = NodeKernel((q, p), (a,), [p / m, a - other * p], [p / m], hamiltonian=p**2 / (2 * m))
        NetworkTemplate("t", kern, _spring_edge(k), (m, k, other), shared=(other,)).on(Graph.line(3))
    m2 = sp.Symbol("m_2", positive=True)  # every parameter shared: no per-node copies of m
    q, p, a = node.states[0], node.states[1], node.coupling[0]
    kern = NodeKernel((q, p), (a,), [p / m, a - m2 * p], [p / m], hamiltonian=p**2 / (2 * m))
    NetworkTemplate("t", kern, _spring_edge(k), (m, k, m2)).on(Graph.line(3))


def test_finding03_refutation_with_per_element_parameters_is_genuine():
    """The one-edge search is made on the one-edge network's own parameters (m_1, m_2, k_e1):
    it used the template's (m, k), and verify raised instead of refuting."""
    node, m = _mass_node()
    z, yh, yt = sp.symbols("z yh yt", real=True)
    k, c = sp.symbols("k c", positive=True)
    # negative damping across the edge: dH/dt = c (y_head - y_tail)^2
    edge = EdgeKernel(
        (z,),
        (yh,),
        (yt,),
        [yh - yt],
        [-k * z + c * (yh - yt)],
        [k * z - c * (yh - yt)],
        hamiltonian=k * z**2 / 2,
    )
    tpl = NetworkTemplate("t", node, edge, (m, k, c), shared=(c,))
    res = ph.verify(tpl.on(Graph.line(4)))
    assert res.status is ph.Status.REFUTED
    (chk,) = res.checks
    one = tpl.on(ONE_EDGE).vector_field()
    assert {"m_1", "m_2"} <= {str(s) for s in chk.counterexample}
    assert _at(_dHdt(one), chk.counterexample) > 0


# ------------------------------------------- attacks beyond the findings


def test_attack_node_output_not_real_is_not_proved():
    """The edge fact holds for real y_h, y_t; an output q log q is not real for q < 0, and there
    the unrolled loop (whose field is real: q' = -q - q log(q)^2) has dH/dt = pi^2 - 1 > 0 at
    q_2 = -1. It was PROVED."""
    a, yh, yt = sp.symbols("a yh yt", real=True)
    edge = EdgeKernel((), (yh,), (yt,), sp.zeros(0, 1), [-yh], [0], hamiltonian=0)

    def template(q):
        node = NodeKernel((q,), (a,), [-q + sp.log(q) * a], [q * sp.log(q)], hamiltonian=q**2 / 2)
        return NetworkTemplate("t", node, edge)

    net = template(sp.Symbol("q", real=True)).on(Graph.line(2))
    vf = net.vector_field()
    at = {vf.states[0]: 0, vf.states[1]: -1}
    assert all(v.is_real for v in vf.field.xreplace(at)) and _dHdt(vf).xreplace(at).evalf() > 0
    res = ph.verify(net)
    assert res.status is not ph.Status.PROVED
    if res.status is ph.Status.INCONCLUSIVE:
        assert (
            "node kernel: output real: output entries [0] (0-based) are not shown real"
            in res.checks[0].reason
        )
    else:
        # refuted on the one-edge network (the verifier's realness check of the field): the
        # witness is genuine: there the field is not real, or dH/dt > 0
        point = {s: sp.Float(v, 30) for s, v in res.counterexample.items() if s in set(vf.states)}
        assert set(point) == set(vf.states)
        field = [sp.N(e.xreplace(point), 30) for e in vf.field]
        assert any(abs(sp.im(e)) > 1e-20 for e in field) or sp.N(_dHdt(vf).xreplace(point)) > 0
        assert "one-edge network" in res.checks[0].reason
    # on q > 0 the output is real and the proof stands
    assert ph.verify(template(sp.Symbol("q", positive=True)).on(Graph.line(2))).status is ph.Status.PROVED


def test_attack_integer_state_is_refused():
    """A state declared integer let the drift fact use binomial(n, 2) >= 0 (PROVED), though
    the flow leaves the integers at once and at n = 1/2 the drift is +1/32."""
    n = sp.Symbol("n", integer=True)
    a, z, yh, yt = sp.symbols("a z yh yt", real=True)
    node = NodeKernel((n,), (a,), [-sp.binomial(n, 2) * n + a], [n], hamiltonian=n**2 / 2)
    edge = EdgeKernel((z,), (yh,), (yt,), [yh - yt], [-z], [z], hamiltonian=z**2 / 2)
    with pytest.raises(
        ModelError, match=r"node\.states: n is declared integer, but a state moves continuously"
    ):
        NetworkTemplate("t", node, edge)
    w = sp.Symbol("w", even=True)
    edge = EdgeKernel((w,), (yh,), (yt,), [yh - yt], [-w], [w], hamiltonian=w**2 / 2)
    x = sp.Symbol("x", real=True)
    node = NodeKernel((x,), (a,), [-x + a], [x], hamiltonian=x**2 / 2)
    with pytest.raises(ModelError, match=r"edge\.states: w is declared"):
        NetworkTemplate("t", node, edge)


@pytest.mark.parametrize("shared", [None, ()])
def test_attack_integer_parameter_values_are_checked(shared):
    """A parameter declared integer is proved with integrality (binomial(n, 2) >= 0); the
    run-time values 0.5 (where the drift is +q^2/8) were accepted."""
    n = sp.Symbol("n", integer=True)
    q, a, z, yh, yt = sp.symbols("q a z yh yt", real=True)
    node = NodeKernel((q,), (a,), [-sp.binomial(n, 2) * q + a], [q], hamiltonian=q**2 / 2)
    edge = EdgeKernel((z,), (yh,), (yt,), [yh - yt], [-z], [z], hamiltonian=z**2 / 2)
    net = NetworkTemplate("t", node, edge, (n,), shared=shared).on(Graph.line(2))
    assert ph.verify(net).status is ph.Status.PROVED
    who = "n" if shared is None else "n_1"
    with pytest.raises(ph.ExportError, match=rf"params: {who} = 0.5 violates its assumption integer"):
        net.param_vector({"n": 0.5})
    assert net.param_vector({"n": 3.0}).tolist() == [3.0] * (1 if shared is None else 2)


def test_attack_template_changed_after_ph_template_is_not_proved_from_the_types():
    """verify cited the pH types' proofs for any template ph_template had registered, even one
    whose kernel was swapped afterwards (the unrolled loop, x' = a + p, is refuted). The
    template is now rebuilt from the types and compared, like a derivation; assemble() too
    returns the types' composition only while it matches."""
    import dataclasses

    from phsym.models.components import mass, spring

    tpl = ph.ph_template(mass("m"), spring("s"), "force", "in")
    assert ph.verify(tpl.on(Graph.line(2))).status is ph.Status.PROVED
    k = tpl.node
    object.__setattr__(
        tpl, "node", dataclasses.replace(k, field=sp.ImmutableMatrix([k.field[0] + k.states[0]]))
    )
    net = tpl.on(Graph.line(2))
    assert _agree(net) is ph.Status.REFUTED
    assert isinstance(net.assemble(), ph.VectorField)


def test_attack_node_field_with_a_jump_in_the_coupling_is_not_affine():
    """Piecewise((a + 1, a > 0), (a, True)) has df/da = 1 and d2f/da2 = 0, so it passed as
    affine with G = 1, f0 = 0: PROVED, though at a > 0 the node gains q and the unrolled loop
    is refuted. The field must now equal f0 + G a exactly."""
    q, a, z, yh, yt = sp.symbols("q a z yh yt", real=True)
    field = -q + sp.Piecewise((a + 1, a > 0), (a, True))
    node = NodeKernel((q,), (a,), [field], [q], hamiltonian=q**2 / 2)
    edge = EdgeKernel((z,), (yh,), (yt,), [-yh + yt - z], [z], [-z], hamiltonian=z**2 / 2)
    tpl = NetworkTemplate("t", node, edge)
    net = tpl.on(Graph.line(2))
    assert _agree(net) is ph.Status.REFUTED
    (chk,) = ph.verify(net).checks
    assert "field affine in its coupling input" in chk.reason
    assert _at(_dHdt(tpl.on(ONE_EDGE).vector_field()), chk.counterexample) > 0
