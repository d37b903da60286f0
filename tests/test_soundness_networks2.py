"""Adversarial review, second round: templated networks, verdicts on every input, caches.

Each test states the attack, the truth checked independently of the verifier (a value at a
concrete point, the unrolled network's energy rate), and the verdict required. Every one
failed before its fix (a raw exception, or PROVED where the claim is false).
"""

from __future__ import annotations

import pickle

import numpy as np
import pytest
import sympy as sp

import phsym as ph
from phsym.models.components import mass, mass_spring_damper, spring
from phsym.templated import EdgeKernel, Graph, NetworkTemplate, NodeKernel

q, p, a, a2, yh, yt, z = sp.symbols("q p a a2 yh yt z", real=True)
m, k = sp.symbols("m k", positive=True)
F = sp.Function("F")
SPRING = EdgeKernel((z,), (yh,), (yt,), [yh - yt], [-k * z], [k * z], hamiltonian=k * z**2 / 2)


def _rate_at(net, values: dict) -> sp.Expr:
    """dH/dt of the unrolled network, grad H . f, at exact values of its states and parameters."""
    vf = net.vector_field()
    rate = sum(sp.diff(vf.hamiltonian, s) * f for s, f in zip(vf.states, vf.field, strict=True))
    point = {s: sp.Rational(values.get(s.name, 1)) for s in (*vf.states, *vf.params)}
    return sp.nsimplify(rate.xreplace(point))


# ------------------------------------------------------------------ a verdict, never an exception


def test_undefined_function_gets_a_verdict_not_an_exception():
    # F(q) has no value: the numeric search raised NameError out of ph.verify
    node = NodeKernel((q, p), (a,), [p / m, a - F(q) * p], [p / m], hamiltonian=p**2 / (2 * m))
    net = NetworkTemplate("undef", node, SPRING, (m, k)).on(Graph.line(3))
    assert ph.verify(net).status is ph.Status.INCONCLUSIVE  # F may be anything (negative, complex)
    s = ph.PHSystem("s", (q, p), (p**2 + q**2) / 2, J=[[0, 1], [-1, 0]], R=[[0, 0], [0, F(q)]])
    assert ph.verify(s).status is ph.Status.INCONCLUSIVE
    assert ph.verify_dynamics([p, -q - F(q) * p], (q, p), (p**2 + q**2) / 2).status is ph.Status.INCONCLUSIVE


def test_expression_without_a_numpy_form_gets_a_verdict():
    # an unevaluated Integral: lambdify raised PrintMethodNotImplementedError
    s = ph.PHSystem(
        "s", (q, p), (p**2 + q**2) / 2, J=[[0, 1], [-1, 0]], R=[[0, 0], [0, sp.Integral(q, (q, 0, 1))]]
    )
    assert ph.verify(s).status in (ph.Status.PROVED, ph.Status.INCONCLUSIVE)


@pytest.mark.parametrize("coupling", [(a, a2), ()])
def test_node_port_with_more_inputs_than_outputs_is_refuted_on_one_edge(coupling):
    # coupling and output of different sizes: the proof raised ShapeError / TypeError. Both
    # templates create energy, shown here at a point of the one-edge network.
    if coupling:  # dH/dt = -k z (p_2 - p_1) / m on the one-edge network
        node = NodeKernel((q, p), coupling, [p / m, a + a2], [p / m], hamiltonian=p**2 / (2 * m))
        edge = EdgeKernel((z,), (yh,), (yt,), [yh - yt], [-k * z, -k * z], [k * z, k * z], k * z**2 / 2)
        want = -1
    else:  # nothing reaches the nodes: dH/dt = k z (p_2 - p_1) / m
        node = NodeKernel((q, p), (), [p / m, -q], [p / m], hamiltonian=p**2 / (2 * m) + q**2 / 2)
        edge = EdgeKernel((z,), (yh,), (yt,), [yh - yt], sp.zeros(0, 1), sp.zeros(0, 1), k * z**2 / 2)
        want = 1
    one = NetworkTemplate("t", node, edge, (m, k)).on(Graph(2, (1,), (0,)))
    # the energy grows at z_1 = want
    assert _rate_at(one, {"p_1": 0, "p_2": 1, "z_1": 1, "q_1": 0, "q_2": 0}) == want
    res = ph.verify(NetworkTemplate("t", node, edge, (m, k)).on(Graph.line(4)))
    assert res.status is ph.Status.REFUTED
    assert "a power port" in res.checks[0].reason


def test_kernels_without_coupling_are_proved_or_refuted_by_their_edges():
    node = NodeKernel((q, p), (), [p / m, -q], sp.zeros(0, 1), hamiltonian=p**2 / (2 * m) + q**2 / 2)
    for sign, want in ((-1, ph.Status.PROVED), (1, ph.Status.REFUTED)):  # z' = -z decays, z' = z grows
        edge = EdgeKernel((z,), (), (), [sign * z], sp.zeros(0, 1), sp.zeros(0, 1), hamiltonian=k * z**2 / 2)
        assert ph.verify(NetworkTemplate("t", node, edge, (m, k)).on(Graph.line(3))).status is want


def test_network_on_a_graph_without_edges():
    # ph.network raised StopIteration (no edge gave a type); three nodes and no edges are not
    # connected, which ph.network says
    with pytest.warns(ph.PHSymWarning, match="the graph is not connected"):
        net = ph.network(
            ph.Graph(3, (), ()), nodes=mass("a"), edges=spring("s"), node_port="force", edge_port="in"
        )
    assert ph.verify(net).status is ph.Status.PROVED
    run = ph.simulate(net, [1.0, 2.0, 3.0], [0.0, 1.0], params={"m": [1.0, 2.0, 3.0], "k": 1.0})
    assert np.allclose(run.x[-1], [1.0, 2.0, 3.0])  # free masses keep their momenta
    with (
        pytest.raises(ph.GraphError, match="the graph has no edges, so a mapping"),
        pytest.warns(ph.PHSymWarning),
    ):
        ph.network(ph.Graph(3, (), ()), mass("a"), lambda e: spring("s"), "force", "in")


def test_unrolled_network_takes_a_phsym_graph():
    # documented (graph : phsym.Graph, ...), but unrolled=True refused it ("expected a matrix")
    un = ph.network(ph.Graph.line(3), mass("m"), spring("s"), "force", "in", unrolled=True)
    assert [x.name for x in un.states] == ["p_1", "p_2", "p_3", "z_1", "z_2"]
    assert ph.verify(un).status is ph.Status.PROVED


# ------------------------------------------------------------------ real values in the kernel proof


@pytest.mark.parametrize(
    "node",
    [
        NodeKernel((q, p), (a,), [-q + sp.I * p, a - p - sp.I * q], [p], hamiltonian=(q**2 + p**2) / 2),
        NodeKernel((q, p), (a,), [0, a], [p], hamiltonian=p**2 / 2 + sp.I * q),
    ],
    ids=["complex field", "complex energy"],
)
def test_kernel_with_complex_values_is_not_proved(node):
    # every kernel fact held symbolically (the drift -q^2 - p^2, or 0), and the network was
    # PROVED, though the field or the energy is not real at any point with p != 0 or q != 0
    values = [sp.sympify(v) for v in (*node.field, node.hamiltonian)]
    assert any(sp.im(v.xreplace({q: 1, p: 1})) != 0 for v in values)
    res = ph.verify(NetworkTemplate("c", node, SPRING, (k,)).on(Graph.line(3)))
    assert res.status is ph.Status.REFUTED
    bad = res.check("kernel fields, outputs, actions and energies real")
    point = {s: sp.Rational(v) for s, v in bad.counterexample.items()}
    assert any(sp.im(sp.sympify(v).xreplace(point).evalf(30)) != 0 for v in values)


def test_real_kernels_carry_the_realness_proof():
    node = NodeKernel((q, p), (a,), [p / m, a], [p / m], hamiltonian=p**2 / (2 * m))
    res = ph.verify(NetworkTemplate("chain", node, SPRING, (m, k)).on(Graph.line(3)))
    assert res.status is ph.Status.PROVED
    assert any(c.claim == "kernel fields, outputs, actions and energies real" for c in res.certificate.parts)


# ------------------------------------------------------------------ caches bound to what they are about


def test_privately_replaced_R_is_not_proved_from_the_cache():
    s = mass_spring_damper()
    assert ph.verify(s).status is ph.Status.PROVED
    c = next(x for x in s.params if x.name == "c")
    object.__setattr__(s, "R", sp.ImmutableMatrix([[0, 0], [0, -c]]))  # a negative damper
    qq, pp = s.states
    rate = -(s.grad_H.T * s.R * s.grad_H)[0, 0]
    assert rate.xreplace({pp: 1, c: 1, next(x for x in s.params if x.name == "m"): 1}) == 1  # > 0
    assert ph.verify(s).status is ph.Status.REFUTED


def test_privately_replaced_port_and_energy_are_read_afresh():
    s = mass_spring_damper()
    ph.verify(s)
    qq, pp = s.states
    object.__setattr__(s, "hamiltonian", -(pp**2))
    assert s.grad_H == sp.ImmutableMatrix([0, -2 * pp])
    object.__setattr__(s.port("force"), "g", sp.ImmutableMatrix([[1], [0]]))
    u = s.inputs[0]
    assert s.dynamics[0] - (-2 * pp * 1 + u) == 0  # J grad H + g u: q' = -2p + u, no longer p / m
    assert sp.expand(ph.verify(s).dHdt - (-4 * next(x for x in s.params if x.name == "c") * pp**2)) == 0


def test_network_type_changed_behind_its_template_is_not_proved_from_the_new_type():
    # the template was made from an anti-damped mass (its kernels create energy); then the type's
    # R was replaced in place by a damper. The cached s.dynamics still matched the old kernels,
    # so the network was proved from the new (passive) type: PROVED for kernels that create energy.
    pp, mm, cc = sp.Symbol("p", real=True), sp.Symbol("m", positive=True), sp.Symbol("c", positive=True)
    anti = ph.PHSystem(
        "anti", (pp,), pp**2 / (2 * mm), J=[[0]], R=[[-cc]], ports={"force": [[1]]}, params=(mm, cc)
    )
    net = ph.network(ph.Graph.line(2), nodes=anti, edges=spring("s"), node_port="force", edge_port="in")
    object.__setattr__(anti, "R", sp.ImmutableMatrix([[cc]]))
    assert _rate_at(net, {"p_1": 1, "p_2": 0, "z_1": 0}) > 0  # what the network runs creates energy
    assert ph.verify(net).status is ph.Status.REFUTED


# ------------------------------------------------------------------ certificates are read-only


def test_certificate_data_and_evidence_are_read_only_and_pickle():
    res = ph.verify(mass_spring_damper())

    def walk(c):
        yield c
        for x in c.parts:
            yield from walk(x)

    certs = [x for c in res.checks if c.certificate for x in walk(c.certificate) if x.data]
    assert certs
    with pytest.raises(TypeError):
        certs[0].data["forged"] = 1  # type: ignore[index]
    given = {"form": q**2}
    cert = ph.Certificate("q^2 >= 0", "sign rules", data=given)
    given["form"] = -(q**2)
    assert cert.data["form"] == q**2  # a copy: editing the mapping it came from changes nothing
    msd = mass_spring_damper()
    bad = ph.verify(ph.substitute(msd, {next(x for x in msd.params if x.name == "c"): -1}))
    refuted = next(c for c in bad.checks if c.status is ph.Status.REFUTED)
    with pytest.raises(TypeError):
        refuted.evidence["value"] = 1  # type: ignore[index]
    again = pickle.loads(pickle.dumps(res))
    assert again.status is ph.Status.PROVED and str(again.certificate) == str(res.certificate)
    with pytest.raises(TypeError):
        next(x for c in again.checks if c.certificate for x in walk(c.certificate) if x.data).data["x"] = 1


# ------------------------------------------------------------------ FMU model description


@pytest.mark.parametrize("name", ["a\x01b", "a\x00b", "a\ud800b", "a\ufffeb"])
def test_fmu_model_description_is_well_formed_for_any_model_name(name, tmp_path):
    # ElementTree escapes markup but wrote control characters as they are (not well-formed XML,
    # an FMU no importer reads) and raised UnicodeEncodeError on a lone surrogate
    import zipfile
    from xml.etree import ElementTree as ET

    s = ph.PHSystem(name, (q, p), (q**2 + p**2) / 2, J=[[0, 1], [-1, 0]], R=[[0, 0], [0, 1]])
    fmu = ph.export_fmu(s, tmp_path / "m.fmu", binary=False)
    root = ET.fromstring(zipfile.ZipFile(fmu.path).read("modelDescription.xml"))
    assert root.get("modelName") == name.encode("unicode_escape").decode()  # the character, escaped


# ------------------------------------------------------------------ counterexamples in the declared domain


@pytest.mark.parametrize(
    ("n", "entry"),
    [
        (sp.Symbol("n", odd=True), lambda n: -sp.Mod(n**2 - 1, 8)),  # n^2 - 1 = 0 mod 8 for odd n
        (sp.Symbol("n", integer=True, negative=True), lambda n: -n - 1),  # >= 0 for n <= -1
        (sp.Symbol("n", zero=True), lambda n: -n),  # n = 0
    ],
    ids=["odd", "negative integer", "zero"],
)
def test_parameter_is_sampled_in_its_declared_domain(n, entry):
    # R = diag(0, entry(n)) is 0 or PSD for every admissible n; the sampler drew integers in
    # -10..10 whatever their sign or parity (and 0 for a declared-zero n as an integer there),
    # and "refuted" R >= 0 at n = 0 (odd), n = 3 (negative), n = 3 (zero)
    admissible = [v for v in range(-41, 42) if _admits(n, v)]
    assert admissible and all(entry(n).subs(n, v) >= 0 for v in admissible)
    s = ph.PHSystem(
        "o", (q, p), (p**2 + q**2) / 2, J=[[0, 1], [-1, 0]], R=[[0, 0], [0, entry(n)]], params=(n,)
    )
    res = ph.verify(s)
    assert res.status is not ph.Status.REFUTED
    assert all(c.counterexample is None for c in res.checks)


def _admits(s: sp.Symbol, v: int) -> bool:
    """v satisfies the assumptions of s (sign, parity, zero), read from sympy's own facts."""
    t = sp.Integer(v)
    facts = ("positive", "negative", "nonnegative", "nonpositive", "zero", "even", "odd", "integer")
    return all(getattr(t, f"is_{f}") for f in facts if getattr(s, f"is_{f}") is True)
