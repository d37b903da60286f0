"""Soundness of network verdicts, adversarial review 12 (networks of a user's pH agents and
couplings: :func:`phsym.network`).

A PROVED must hold of the network phsym builds (:meth:`~phsym.Network.vector_field`), a REFUTED
must come with a point where that network's ``dH/dt`` is positive.
"""

from __future__ import annotations

import sympy as sp

import phsym as ph


def _dHdt(vf) -> sp.Expr:
    return sp.expand(sum(sp.diff(vf.hamiltonian, s) * f for s, f in zip(vf.states, vf.field, strict=True)))


def test_type_with_indefinite_R_where_grad_H_never_points_is_no_counterexample():
    """A node type with R = diag(1, -1) and H = q1^2/2: grad H = (q1, 0) never points along the
    negative direction of R, so its dissipation inequality holds (verify proves it from
    grad H^T R grad H = q1^2) while its R >= 0 is refuted. The network of it on a line was
    REFUTED ("dH/dt <= 0 on every graph", counterexample q1 = q2 = 0 of the type), though the
    network's dH/dt is -(q1_1^2 + q1_2^2 + q1_3^2) <= 0 at every state."""
    q1, q2, z = sp.symbols("q1 q2 z", real=True)
    k = sp.Symbol("k", positive=True)
    odd = ph.PHSystem("odd", (q1, q2), q1**2 / 2, J=sp.zeros(2), R=sp.diag(1, -1), ports={"f": [[1], [0]]})
    spring = ph.PHSystem("spring", (z,), k * z**2 / 2, J=[[0]], ports={"in": [[1]]}, params=(k,))
    alone = ph.verify(odd)
    assert {c.claim: c.status for c in alone.checks}["R >= 0"] is ph.Status.REFUTED
    assert {c.claim: c.status for c in alone.checks}["dH/dt <= y^T u"] is ph.Status.PROVED
    net = ph.network([(0, 1), (1, 2)], odd, spring, "f", "in")
    vf = net.vector_field()
    q11, q12, q13 = (next(s for s in vf.states if s.name == f"q1_{i}") for i in (1, 2, 3))
    assert _dHdt(vf) == -(q11**2) - q12**2 - q13**2  # the truth: never positive
    res = ph.verify(net)
    assert res.status is ph.Status.PROVED
    assert ph.verify_dynamics(vf.field, vf.states, vf.hamiltonian, vf.params).status is ph.Status.PROVED
    (cited,) = [c for c in res.certificate.parts if "'odd'" in c.detail]
    assert "dissipation inequality" in cited.detail and "R >= 0 refuted" in cited.detail


def _input_node_and_edge():
    from phsym.templated import EdgeKernel, NodeKernel

    p, a, d, yh, yt, z = sp.symbols("p a d yh yt z", real=True)
    m, k = sp.symbols("m k", positive=True)
    node = NodeKernel((p,), (a,), [a + d], [p / m], hamiltonian=p**2 / (2 * m), inputs=(d,))
    edge = EdgeKernel((z,), (yh,), (yt,), [yh - yt], [-k * z], [k * z], hamiltonian=k * z**2 / 2)
    return node, edge, (a, d, m, k)


def test_shared_parameter_named_like_a_network_input_is_refused_when_declared():
    """A shared gain named d_1 beside an input d: the template was accepted and proved, and
    the network's input d_1 and the gain d_1 were one name (vector_field and every simulate
    then failed: "shared parameter 'd_1' has the name of the per-node parameter 'd'" of the
    exported template). Refused when declared, like a state's or a parameter's copy."""
    import pytest

    from phsym.errors import ModelError
    from phsym.templated import NetworkTemplate

    node, edge, (a, d, m, k) = _input_node_and_edge()
    g = sp.Symbol("d_1", positive=True)
    from phsym.templated import NodeKernel

    damped = NodeKernel(node.states, (a,), [a + d - g * node.states[0]], node.output, node.hamiltonian, (d,))
    with pytest.raises(ModelError, match=r"shared parameter 'd_1' has the name of the external input 'd'"):
        NetworkTemplate("chain", damped, edge, (m, k, g))


def test_state_of_one_node_type_named_like_another_types_input_is_refused():
    """Node type A takes an input d, node type B has a state d: the exports take d as a
    per-node parameter of every node (inputs_as_params), so d_2 was B's state and A's input
    slot of node 2 at once, and every simulate failed late ("symbols ['d'] are declared
    twice" of the exported template). Refused when the template is declared."""
    import pytest

    from phsym.errors import ModelError
    from phsym.templated import NetworkTemplate, NodeKernel

    node, edge, (a, d, m, k) = _input_node_and_edge()
    other = NodeKernel((d,), (a,), [a - d], [d], hamiltonian=d**2 / 2)
    with pytest.raises(ModelError, match=r"symbols \['d'\] are declared twice \(node type 'B'"):
        NetworkTemplate("t", {"A": node, "B": other}, edge, (m, k))
