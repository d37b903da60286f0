"""Adversarial review leftovers: caches of templated networks bound to their content, domains
checked by the generated mains and the FMU, a verdict from verify on a template or a vector field.

Each test states the attack, the truth checked independently of the code under test (the
kernel evaluated by sympy, the value against its declared assumption), and the answer
required. Every one failed before its fix.
"""

from __future__ import annotations

import shutil
import subprocess

import numpy as np
import pytest
import sympy as sp

import phsym as ph
from phsym import _sym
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


# ------------------------------------------------------------------ 2. the generated mains check domains

needs_cc = pytest.mark.skipif(
    shutil.which("gcc") is None and shutil.which("cc") is None, reason="no C compiler"
)


def _tank(state_flags: dict, param_flags: dict) -> ph.PHSystem:
    """A tank (volume v, declared as asked) drained through a valve of conductance r."""
    v = sp.Symbol("v", real=True, **state_flags)
    c, r = sp.Symbol("c", positive=True), sp.Symbol("r", real=True, **param_flags)
    return ph.PHSystem("tank", (v,), v**2 / (2 * c), [[0]], R=[[r]], ports={"inflow": [[1]]}, params=(c, r))


@needs_cc
@pytest.mark.parametrize(
    ("state_flags", "param_flags", "params", "x0", "refused", "array", "value", "message"),
    [
        # generate_c's placeholder parameter value is 1, outside a parameter declared negative
        (
            {},
            {"negative": True},
            None,
            [1.0],
            r"the default value 1\.0 of the example main violates the assumptions of \['r'\]",
            "P0",
            "1.0, 1.0",
            "params: r = 1 violates its assumption negative",
        ),
        # an initial state of 0, outside a state declared positive
        (
            {"positive": True},
            {"nonnegative": True},
            [1.0, 0.5],
            [0.0],
            r"x0: v = 0\.0 violates its assumption positive",
            "X0",
            "0.0",
            "x0: v = 0 violates its assumption positive",
        ),
    ],
    ids=["parameter", "state"],
)
def test_system_main_refuses_values_outside_their_domain(
    tmp_path, state_flags, param_flags, params, x0, refused, array, value, message
):
    """Defaults outside the declared domains: generate_c refuses to write them, and the main
    refuses them at run time too (checked here on a main whose default array was edited after
    generation, as a user editing the defaults would)."""
    s = _tank(state_flags, param_flags)
    with pytest.raises(ph.ExportError, match=refused):
        ph.generate_c(s, tmp_path / "src", params=params, x0=x0, t_final=0.01, dt=0.005)
    good_p = [1.0, -0.5 if "negative" in param_flags else 0.5]
    gen = ph.generate_c(s, tmp_path / "src", params=good_p, x0=[2.0], t_final=0.01, dt=0.005)
    text = gen.main.read_text()
    decl = next(line for line in text.splitlines() if line.startswith(f"static const double {array}["))
    edited = decl[: decl.index("{") + 1] + value + "};"
    gen.main.write_text(text.replace(decl, edited))
    exe = ph.compile_c([gen.main, *gen.sources], "tank_main", shared=False, cache_dir=tmp_path / "c")
    out = subprocess.run([str(exe)], capture_output=True, text=True, timeout=60)
    assert out.returncode == 1 and out.stdout == ""
    assert message in out.stderr
    sym = next(x for x in (*s.params, *s.states) if x.name == message.split()[1])
    assert _sym.domain_violation(sym, float(message.split()[3])) == message.split()[-1]  # the truth
    good = ph.generate_c(s, tmp_path / "ok", params=good_p, x0=[2.0])
    exe = ph.compile_c([good.main, *good.sources], "tank_ok", shared=False, cache_dir=tmp_path / "c")
    assert subprocess.run([str(exe)], capture_output=True, text=True, timeout=60).returncode == 0


@pytest.fixture(scope="module")
def network_main(tmp_path_factory):
    """The example main of a chain whose masses are per-node parameters and whose node momenta are
    declared nonnegative (the domain is what is tested, not the physics)."""
    if shutil.which("gcc") is None and shutil.which("cc") is None:
        pytest.skip("no C compiler")
    d = tmp_path_factory.mktemp("net_main")
    pp = sp.Symbol("p", real=True, nonnegative=True)
    node = NodeKernel((q, pp), (a,), [pp / m, a], [pp / m], hamiltonian=pp**2 / (2 * m))
    edge = EdgeKernel((z,), (yh,), (yt,), [yh - yt], [-k * z], [k * z], hamiltonian=k * z**2 / 2)
    t = NetworkTemplate("leftover_main", node, edge, (m, k), shared=(k,))
    gen = ph.generate_network_c(t, d / "src")
    return ph.compile_c([gen.main, *gen.sources], "leftover_main", shared=False, cache_dir=d / "c"), t


def _run_main(exe, p: list, x: list) -> subprocess.CompletedProcess:
    text = "3 2\n1 0\n2 1\n" + " ".join(map(repr, p)) + "\n" + " ".join(map(repr, x)) + "\n"
    return subprocess.run([str(exe), "rk4", "0.01", "0.02", "1"], input=text, capture_output=True, text=True)


@pytest.mark.parametrize(
    ("p", "x", "message"),
    [
        # k (shared), then m_1, m_2, m_3; states q_1, p_1, ..., z_1, z_2
        ([0.0, 1.0, 1.0, 1.0], [0.0] * 8, "params: k = 0 violates its assumption positive"),
        ([1.0, 1.0, -2.0, 1.0], [0.0] * 8, "params: m_2 = -2 violates its assumption positive"),
        ([1.0, 1.0, 1.0, float("nan")], [0.0] * 8, "params: m_3 = nan violates its assumption finite"),
        ([1.0] * 4, [0, 0, 0, 0, 0, -1.5, 0, 0], "x0: p_3 = -1.5 violates its assumption nonnegative"),
    ],
    ids=["shared", "per-node", "not finite", "state"],
)
def test_network_main_refuses_values_outside_their_domain(network_main, p, x, message):
    exe, t = network_main
    net = t.on(Graph.line(3))
    with pytest.raises(ph.ExportError):  # the Python side refuses the same values
        if message.startswith("x0"):
            ph.simulate(net, x, [0.0, 0.01], params=dict(zip(("k", "m"), (p[0], p[1:]), strict=True)))
        else:
            net.param_vector(p)
    out = _run_main(exe, p, x)
    assert out.returncode == 2 and out.stdout == ""
    assert message in out.stderr


def test_network_main_runs_values_inside_their_domain(network_main):
    exe, _ = network_main
    out = _run_main(exe, [1.0, 1.0, 2.0, 3.0], [0.0, 0.5, 0.0, 0.0, 0.0, 0.0, 0.1, 0.0])
    assert out.returncode == 0, out.stderr
    assert out.stdout.splitlines()[0] == "t,q_1,p_1,q_2,p_2,q_3,p_3,z_1,z_2"


# ------------------------------------------------------------------ 3. the FMU checks the states' domains


def test_export_fmu_refuses_a_state_start_value_outside_its_domain(tmp_path):
    s = _tank({"positive": True}, {"nonnegative": True})
    assert _sym.domain_violation(s.states[0], -1.0) == "positive"
    with pytest.raises(ph.ExportError, match=r"x0: v = -1.0 violates its assumption positive"):
        ph.export_fmu(s, tmp_path / "bad.fmu", params=[1.0, 0.5], x0=[-1.0], binary=False)


@needs_cc
def test_fmu_refuses_a_state_start_value_outside_its_domain_at_initialisation(tmp_path):
    fmpy = pytest.importorskip("fmpy")
    s = _tank({"positive": True}, {"nonnegative": True})
    fmu = ph.export_fmu(s, tmp_path / "tank.fmu", params=[1.0, 0.5], x0=[2.0], cache_dir=tmp_path / "c")
    assert fmpy.simulate_fmu(str(fmu.path), stop_time=0.01) is not None
    for value, what in ((-1.0, "positive"), (0.0, "positive")):
        msgs: list = []
        with pytest.raises(Exception, match="fmi2ExitInitializationMode failed"):
            fmpy.simulate_fmu(
                str(fmu.path),
                stop_time=0.01,
                start_values={"v": value},
                logger=lambda *a, msgs=msgs: msgs.append(a[-1]),
            )
        assert f"start value of state 'v' = {value:g}: expected a {what} value".encode() in b"".join(msgs)


# ------------------------------------------------------------------ 4. verify on a template or a vector field


def test_verify_proves_or_refutes_a_template_for_every_graph():
    # the template's verdict is the one its networks get (the proof is about the kernels)
    t = _chain()
    res = ph.verify(t)
    assert res.status is ph.Status.PROVED and res.claim == "dH/dt <= 0 on every graph"
    assert "for any graph" in res.certificate.detail and res.subject == "leftover_chain"
    assert ph.verify(t.on(Graph.ring(5))).status is ph.Status.PROVED
    # an anti-damped mass: dH/dt = p^2 / m > 0 at the counterexample of the one-edge network
    node = NodeKernel((q, p), (a,), [p / m, a + p], [p / m], hamiltonian=p**2 / (2 * m))
    bad = NetworkTemplate("anti", node, t.edge, (m, k))
    res = ph.verify(bad)
    assert res.status is ph.Status.REFUTED
    one = bad.on(Graph(2, (1,), (0,))).vector_field()
    rate = sum(sp.diff(one.hamiltonian, s) * f for s, f in zip(one.states, one.field, strict=True))
    point = {s: sp.Rational(v) for s, v in res.checks[0].counterexample.items()}
    assert rate.xreplace(point) > 0


def test_verify_proves_a_template_of_ph_types_from_the_types():
    from phsym.models.components import mass, spring

    t = ph.ph_template(mass("a"), spring("s"), "force", "in")
    res = ph.verify(t, require_lower_bound=True)
    assert res.status is ph.Status.PROVED
    assert "(the template: the proof holds for any graph" in res.checks[0].certificate.detail


def test_verify_gives_a_vector_field_a_verdict():
    x, v = sp.symbols("x v", real=True)
    c = sp.Symbol("c", positive=True)
    H = (x**2 + v**2) / 2
    assert ph.verify(ph.VectorField("damped", (x, v), [v, -x - c * v], H, (c,))).status is ph.Status.PROVED
    res = ph.verify(ph.VectorField("pumped", (x, v), [v, -x + c * v], H, (c,)), require_lower_bound=True)
    assert res.status is ph.Status.REFUTED and res.claim == "dH/dt <= 0 and H >= 0"
    point = {s: sp.Rational(val) for s, val in res.checks[0].counterexample.items()}
    assert (c * v**2).xreplace(point) > 0  # dH/dt = c v^2 there
    with pytest.raises(ph.ModelError, match=r"VectorField 'bare' has no hamiltonian.*ph.verify_dynamics"):
        ph.verify(ph.VectorField("bare", (x, v), [v, -x]))
    with pytest.raises(ph.PHSymTypeError, match=r"a NetworkTemplate or a templated Network, found Graph"):
        ph.verify(Graph.line(3))


def test_per_element_parameters_follow_a_kernel_changed_in_place():
    """NetworkTemplate.per_node is cached per content (its sympy walk cost 2 ms per
    ph.simulate call): a node kernel whose field is replaced in place so that it no longer uses
    a per-node parameter drops that parameter from per_node (and from the network's n_p)."""
    import sympy as sp

    import phsym as ph

    q, p = sp.symbols("q p", real=True)
    k, m = sp.symbols("k m", positive=True)
    z = sp.Symbol("z", real=True)
    spring = ph.PHSystem("s", (z,), z**2 / 2, [[0]], ports={"in": [[1]]})
    agent = ph.PHSystem(
        "a", (q, p), p**2 / (2 * m) + k * q**2 / 2, [[0, 1], [-1, 0]], ports={"f": [[0], [1]]}, params=(k, m)
    )
    with pytest.raises(ph.PHSymTypeError, match=r"shared must be True .* found False"):
        ph.network([(0, 1), (1, 2)], agent, spring, "f", "in", shared=False)  # not silently "none"
    net = ph.network([(0, 1), (1, 2)], agent, spring, "f", "in", shared=())
    t = net.template
    assert {s.name for s in t.per_node} == {"k", "m"}
    before = net.n_p
    kern = t.node_kernels[0]
    object.__setattr__(kern, "field", kern.field.subs(k, 1))  # the field no longer reads k
    object.__setattr__(kern, "hamiltonian", sp.sympify(kern.hamiltonian).subs(k, 1))
    assert {s.name for s in t.per_node} == {"m"}
    assert net.n_p == before - net.graph.n_nodes


def test_unrolled_network_refuses_a_shared_argument_that_is_not_true():
    """network(unrolled=True) shares every parameter: shared=1 (which equals True in a
    membership test) is refused with the message, as any other value but True or ()."""
    import sympy as sp

    import phsym as ph

    q, p = sp.symbols("q p", real=True)
    z = sp.Symbol("z", real=True)
    spring = ph.PHSystem("s", (z,), z**2 / 2, [[0]], ports={"in": [[1]]})
    agent = ph.PHSystem("a", (q, p), (p**2 + q**2) / 2, [[0, 1], [-1, 0]], ports={"f": [[0], [1]]})
    for bad in (1, 0, False, ("k",)):
        with pytest.raises(ph.PHSymTypeError, match="unrolled=True shares every parameter"):
            ph.network(ph.Graph.line(2), agent, spring, "f", "in", unrolled=True, shared=bad)
    assert ph.network(ph.Graph.line(2), agent, spring, "f", "in", unrolled=True, shared=True).n == 5
