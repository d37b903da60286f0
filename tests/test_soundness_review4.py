"""Review 4 of c485b71..HEAD: findings, each against an independent reference.

verify(network) is about the element types the network has (bf1ccaf). A network without
edges has no edge type, yet a kernel fact left unproved sent the counterexample search to the
one-edge network of edge type 0, a type the network does not have: an anti-damped edge type
that no element takes then refuted a network whose unrolled loop is passive (a wrong REFUTED,
with a "counterexample" naming a state the network does not have). References: the unrolled
loop :meth:`phsym.Network.vector_field` verified by :func:`phsym.verify_dynamics`, and CVODES
on it from the claimed counterexample's node states.
"""

from __future__ import annotations

import numpy as np
import sympy as sp

import phsym as ph

P, R, I = ph.Status.PROVED, ph.Status.REFUTED, ph.Status.INCONCLUSIVE


def _edgeless_template(edge: str) -> ph.NetworkTemplate:
    """A node whose drift -p (p^3 - p^2 + p) = -p^2 (p^2 - p + 1) <= 0 is true but beyond the
    prover (INCONCLUSIVE), and one edge type: a spring or an anti-damped spring."""
    p, a, yh, yt, z = sp.symbols("p a yh yt z", real=True)
    node = ph.NodeKernel((p,), (a,), [a - (p**3 - p**2 + p)], [p], hamiltonian=p**2 / 2)
    rate = {"spring": 0, "wild": z}[edge]
    e = ph.EdgeKernel((z,), (yh,), (yt,), [rate + yh - yt], [-z], [z], hamiltonian=z**2 / 2)
    return ph.NetworkTemplate(f"edgeless_{edge}", node, e, ())


def _unrolled(net: ph.Network) -> ph.Status:
    vf = net.vector_field()
    return ph.verify_dynamics(vf.field, vf.states, vf.hamiltonian, vf.params).status


def test_an_edgeless_network_is_not_refuted_by_an_edge_type_it_does_not_have():
    nets = {e: _edgeless_template(e).on(ph.Graph(2, (), ())) for e in ("spring", "wild")}
    for e, net in nets.items():
        assert net.edge_type == () and net.n == 2
        # the reference: the unrolled loop has the two nodes only, and is passive (the prover
        # cannot show -p^2 (p^2 - p + 1) <= 0 either, but finds no counterexample; dH/dt on a
        # grid and a CVODES run confirm it)
        assert _unrolled(net) is not R, e
        vf = net.vector_field()
        dH = sp.lambdify([vf.states], (sp.Matrix([vf.hamiltonian]).jacobian(vf.states) * vf.field)[0, 0])
        grid = np.linspace(-4.0, 4.0, 41)
        assert max(dH([u, v]) for u in grid for v in grid) <= 0.0, e
        x0 = np.array([1.5, -0.7])
        sim = ph.simulate(vf, x0, np.linspace(0.0, 2.0, 21), integrator=ph.Cvodes(rtol=1e-10, atol=1e-12))
        assert np.all(np.diff(sim.H) <= 1e-12), e
    # the edge type is no element of either network: the verdicts agree, and neither refutes
    res = {e: ph.verify(net) for e, net in nets.items()}
    assert res["wild"].status is res["spring"].status, {e: str(r) for e, r in res.items()}
    assert res["wild"].status is not R, str(res["wild"])
    # the template has the anti-damped edge: it is refuted, on the one-edge network
    assert ph.verify(_edgeless_template("wild")).status is R


def test_an_edgeless_network_refuted_carries_a_state_of_its_own_nodes():
    """A node that is not passive (drift +p^2 - ... shows on one node): the network without
    edges is refuted with a counterexample over node states only, confirmed on the unrolled
    loop of the network (dH/dt > 0 there)."""
    p, a, yh, yt, z = sp.symbols("p a yh yt z", real=True)
    # not affine in a (INCONCLUSIVE fact), and dH/dt = p^2 > 0 at a = 0
    node = ph.NodeKernel((p,), (a,), [a**3 + p], [p], hamiltonian=p**2 / 2)
    e = ph.EdgeKernel((z,), (yh,), (yt,), [yh - yt], [-z], [z], hamiltonian=z**2 / 2)
    net = ph.NetworkTemplate("edgeless_bad", node, e, ()).on(ph.Graph(2, (), ()))
    res = ph.verify(net)
    assert res.status is R, str(res)
    cx = res.checks[0].counterexample
    assert cx is not None
    names = {getattr(k, "name", str(k)) for k in cx}
    assert not any(n.startswith("z") for n in names), names  # no edge state: the network has none
    assert _unrolled(net) is R


def test_the_docs_build_writes_nothing_into_the_checkout(tmp_path):
    """pytest-xdist (``-n auto``) may run the four tests of tests/test_docs.py on two workers,
    each building the docs; autosummary writes its ~200 stub pages into the Sphinx source
    directory, which was the checkout's docs/api/generated: two builds writing and reading the
    same files (and every test run writing into the repository). The build now runs on a copy
    under the test's temporary directory. The reference: the checkout's file listing before
    and after the build."""
    import importlib
    import sys
    from pathlib import Path

    import pytest

    pytest.importorskip("sphinx")
    tests = Path(__file__).parent
    sys.path.insert(0, str(tests))
    try:
        docs = importlib.import_module("test_docs")
    finally:
        sys.path.remove(str(tests))
    root = tests.parent / "docs" / "api"
    before = sorted(p.relative_to(root) for p in root.rglob("*"))
    html = docs.build_html(tmp_path)
    assert (html / "generated" / "phsym.CBDF.html").is_file()
    assert (tmp_path / "src" / "generated" / "phsym.CBDF.rst").is_file()  # the stubs, in the copy
    assert sorted(p.relative_to(root) for p in root.rglob("*")) == before
