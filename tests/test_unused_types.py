"""A network is verified for the element types it has: a type of its template that no element
takes, and that is not passive, is no counterexample to the network (it is to the template).
The reference: the unrolled closed loop of the network (``Network.vector_field``), which has
only the network's own elements, verified by :func:`phsym.verify_dynamics`."""

from __future__ import annotations

import sympy as sp

import phsym as ph
from phsym.models.components import mass, spring

P, R = ph.Status.PROVED, ph.Status.REFUTED


def _pump() -> ph.PHSystem:
    """An energy source: R = diag(0, -1), so dH/dt = w^2 > 0 at w != 0."""
    p, w = sp.symbols("p w", real=True)
    return ph.PHSystem(
        "pump",
        (p, w),
        p**2 / 2 + w**2 / 2,
        J=[[0, -1], [1, 0]],
        R=[[0, 0], [0, -1]],
        ports={"force": [[1], [0]]},
    )


def _kernel_template() -> ph.NetworkTemplate:
    """Hand-written kernels: a damped node, an anti-damped node and a spring edge."""
    p, a, yh, yt, z = sp.symbols("p a yh yt z", real=True)
    d = sp.Symbol("d", positive=True)
    calm = ph.NodeKernel((p,), (a,), [a - d * p], [p], hamiltonian=p**2 / 2)
    wild = ph.NodeKernel((p,), (a,), [a + d * p], [p], hamiltonian=p**2 / 2)
    edge = ph.EdgeKernel((z,), (yh,), (yt,), [yh - yt], [-z], [z], hamiltonian=z**2 / 2)
    return ph.NetworkTemplate("calm_wild", {"calm": calm, "wild": wild}, edge, (d,))


def _unrolled(net: ph.Network) -> ph.Status:
    vf = net.vector_field()
    return ph.verify_dynamics(vf.field, vf.states, vf.hamiltonian, vf.params).status


def test_ph_types_an_unused_active_type_leaves_the_network_proved():
    tpl = ph.ph_template({"light": mass("light"), "pump": _pump()}, spring("s"), "force", "in")
    calm = tpl.on(ph.Graph.line(3), node_type=[0, 0, 0])
    res = ph.verify(calm)
    assert res.status is P, str(res)
    assert "node type 'pump' not here, not verified" in res.proof.detail
    assert _unrolled(calm) is P
    mixed = tpl.on(ph.Graph.line(3), node_type=[0, 1, 0])
    assert ph.verify(mixed).status is R and _unrolled(mixed) is R
    assert ph.verify(tpl).status is R  # the template has the pump


def test_kernels_an_unused_active_type_leaves_the_network_proved():
    tpl = _kernel_template()
    calm = tpl.on(ph.Graph.ring(4), node_type=lambda i: "calm")
    res = ph.verify(calm)
    assert res.status is P, str(res)
    assert "node type 'wild' not here, not verified" in res.proof.detail
    assert _unrolled(calm) is P
    wild = tpl.on(ph.Graph.ring(4), node_type=["calm", "wild", "calm", "calm"])
    r = ph.verify(wild)
    assert r.status is R and _unrolled(wild) is R
    # the counterexample is a state of the one-edge network of the network's own types
    assert r.checks[0].counterexample is not None
    assert ph.verify(tpl).status is R
