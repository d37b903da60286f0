"""Adversarial review leftovers: caches of templated networks bound to their content, domains
checked by the generated mains and the FMU, a verdict from verify on a template or a vector field.

Each test states the attack, the truth checked independently of the code under test (the
kernel evaluated by sympy, the value against its declared assumption), and the answer
required. Every one failed before its fix.
"""

from __future__ import annotations

import numpy as np
import pytest
import sympy as sp

import phsym as ph
from phsym.templated import EdgeKernel, Graph, NetworkTemplate, NodeKernel, load_network, network_casadi

q, p, a, yh, yt, z = sp.symbols("q p a yh yt z", real=True)
m, k = sp.symbols("m k", positive=True)


def _chain() -> NetworkTemplate:
    """Masses on the nodes, springs on the edges: power-conserving (a fresh object per test)."""
    node = NodeKernel((q, p), (a,), [p / m, a], [p / m], hamiltonian=p**2 / (2 * m))
    edge = EdgeKernel((z,), (yh,), (yt,), [yh - yt], [-k * z], [k * z], hamiltonian=k * z**2 / 2)
    return NetworkTemplate("leftover_chain", node, edge, (m, k))


def _field_at(net, x: np.ndarray, values: dict) -> np.ndarray:
    """The unrolled field of what the network holds now, by sympy (the reference)."""
    vf = net.vector_field()
    point = dict(zip(vf.states, x, strict=True)) | {s: values[s.name] for s in vf.params}
    return np.array([float(e.xreplace(point)) for e in vf.field])


# ------------------------------------------------------------------ 1. caches follow the content


def test_template_changed_in_place_is_not_served_from_the_caches():
    t = _chain()
    net = t.on(Graph.line(3))
    params = {"m": 2.0, "k": 3.0}
    x = np.linspace(0.1, 0.8, net.n)
    assert ph.verify(net).status is ph.Status.PROVED
    key = t.content_key
    c = load_network(net)
    assert np.allclose(c.rhs(x, params), _field_at(net, x, params))
    f0 = np.array(network_casadi(net).f(x, [], [2.0, 3.0])).reshape(-1)
    # an anti-damper put into the node kernel behind the frozen dataclass: p' = a + p creates energy
    object.__setattr__(t.node, "field", sp.ImmutableMatrix([p / m, a + p]))
    want = _field_at(net, x, params)
    assert not np.allclose(want, f0)  # the content did change
    assert t.content_key != key
    assert ph.verify(net).status is ph.Status.REFUTED
    again = load_network(net)
    assert again.library != c.library
    assert np.allclose(again.rhs(x, params), want)
    assert np.allclose(np.array(network_casadi(net).f(x, [], [2.0, 3.0])).reshape(-1), want)


def test_network_layout_follows_a_template_changed_in_place():
    t = _chain()
    net = t.on(Graph.line(3))
    assert (net.n, net.state_names[:2]) == (8, ("q_1", "p_1"))
    assert [o.tolist() for o in net.offsets] == [[0, 2, 4], [6, 7]]
    c = load_network(net)
    light = NodeKernel((p,), (a,), [a], [p / m], hamiltonian=p**2 / (2 * m))  # one state per node
    object.__setattr__(t, "node", NetworkTemplate("light", light, t.edge, (m, k)).node)  # validated
    assert net.n == 5 and net.state_names[:2] == ("p_1", "p_2")
    assert [o.tolist() for o in net.offsets] == [[0, 1, 2], [3, 4]]
    # the library bound before keeps the sizes it was built for (no buffer sized by the new layout)
    assert c.rhs(np.zeros(8), {"m": 1.0, "k": 1.0}).shape == (8,)
    with pytest.raises(ph.ExportError, match="expected 8 values, found 5"):
        c.rhs(np.zeros(5), {"m": 1.0, "k": 1.0})


def test_vector_field_energy_gradient_follows_a_privately_replaced_energy():
    x, v = sp.symbols("x v", real=True)
    vf = ph.VectorField("osc", (x, v), [v, -x], (x**2 + v**2) / 2)
    assert vf.grad_H == sp.ImmutableMatrix([x, v])
    object.__setattr__(vf, "hamiltonian", x**4)
    assert vf.grad_H == sp.ImmutableMatrix([4 * x**3, 0])
