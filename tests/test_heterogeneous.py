"""Heterogeneous templated networks (issue 13): several node types and several edge types on
the fast path, with one kernel per element *type* in every export. References: the unrolled
symbolic closed loop :meth:`phsym.Network.assemble` (built by substitution, independently of
the CasADi and C exports) and CVODES on it; the per-type pH proofs of :func:`phsym.verify`."""

from __future__ import annotations

import shutil

import numpy as np
import pytest
import sympy as sp

import phsym as ph
from phsym.models.components import mass, spring

needs_cc = pytest.mark.skipif(
    shutil.which("gcc") is None and shutil.which("cc") is None, reason="no C compiler on this machine"
)
P = ph.Status.PROVED

# a 6-node tree: 0 -> 1, 0 -> 2, 1 -> 3, 1 -> 4, 2 -> 5
TREE6 = ph.Graph(6, head=(1, 2, 3, 4, 5), tail=(0, 0, 1, 1, 2))


def _tug() -> ph.PHSystem:
    """A second kind of agent with two states: a mass p carrying a damped internal oscillator w
    (J = [[0, -1], [1, 0]], R = diag(0, r)), driven on p."""
    p, w = sp.symbols("p w", real=True)
    M, L, r = sp.symbols("M L r", positive=True)
    return ph.PHSystem(
        "tug",
        (p, w),
        p**2 / (2 * M) + w**2 / (2 * L),
        J=[[0, -1], [1, 0]],
        R=[[0, 0], [0, r]],
        ports={"force": [[1], [0]]},
        params=(M, L, r),
    )


def _team() -> ph.NetworkTemplate:
    """Robots of two masses (m_light, m_heavy), a two-state tug, two spring types (k, k2)."""
    m_l, m_h = sp.symbols("m_light m_heavy", positive=True)
    return ph.ph_template(
        {"light": mass("light", m_l), "heavy": mass("heavy", m_h), "tug": _tug()},
        {"soft": spring("soft"), "stiff": spring("stiff", sp.Symbol("k2", positive=True))},
        "force",
        "in",
        name="team",
    )


NODE_TYPES = ("heavy", "light", "tug", "light", "heavy", "tug")
EDGE_TYPES = ("soft", "stiff", "stiff", "soft", "stiff")
VALUES = {"m_light": 0.6, "m_heavy": 2.5, "M": 1.5, "L": 0.8, "r": 0.4, "k": 1.2, "k2": 6.0}


def _net() -> ph.Network:
    return _team().on(TREE6, node_type=NODE_TYPES, edge_type=EDGE_TYPES)


def _numeric(vf: ph.VectorField):
    args = [list(vf.states), list(vf.params)]
    return (
        sp.lambdify(args, vf.field, "numpy"),
        sp.lambdify(args, vf.field.jacobian(vf.states), "numpy"),
        sp.lambdify(args, vf.hamiltonian, "numpy"),
    )


def test_types_give_each_element_its_states():
    net = _net()
    # heavy, light: 1 state; tug: 2 states; springs: 1 state each
    assert net.n == 1 + 1 + 2 + 1 + 1 + 2 + 5
    assert net.state_names[:4] == ("p_1", "p_2", "p_3", "w_3")
    assert net.offsets[0].tolist() == [0, 1, 2, 4, 5, 6]
    # types by index, by a mapping and by a function give the same network
    by_index = _team().on(TREE6, node_type=[1, 0, 2, 0, 1, 2], edge_type=lambda j: (0, 1, 1, 0, 1)[j])
    assert by_index.node_type == net.node_type and by_index.edge_type == net.edge_type
    by_map = _team().on(TREE6, node_type=dict(enumerate(NODE_TYPES)), edge_type=EDGE_TYPES)
    assert by_map.state_names == net.state_names


def test_assembled_form_is_the_pH_wiring_written_out():
    # reference: the (B kron I) wiring of phsym.network written by hand for a 3-node line
    # light -(soft)- tug -(stiff)- heavy: u_edge = y_head - y_tail, a_tail = +y_edge, a_head = -y_edge,
    # the tug's own J = [[0, -1], [1, 0]], R = diag(0, r)
    vf = (
        _team()
        .on(ph.Graph.line(3), node_type=("light", "tug", "heavy"), edge_type=("soft", "stiff"))
        .vector_field()
    )
    p1, p2, w2, p3, z1, z2 = (sp.Symbol(n, real=True) for n in ("p_1", "p_2", "w_2", "p_3", "z_1", "z_2"))
    m_l, m_h, M, L, r, k, k2 = (
        sp.Symbol(n, positive=True) for n in ("m_light", "m_heavy", "M", "L", "r", "k", "k2")
    )
    expected = sp.Matrix(
        [
            k * z1,
            -w2 / L - k * z1 + k2 * z2,
            p2 / M - r * w2 / L,
            -k2 * z2,
            p2 / M - p1 / m_l,
            p3 / m_h - p2 / M,
        ]
    )
    assert vf.states == (p1, p2, w2, p3, z1, z2)
    assert sp.simplify(vf.field - expected) == sp.zeros(6, 1)
    H = p1**2 / (2 * m_l) + p2**2 / (2 * M) + w2**2 / (2 * L) + p3**2 / (2 * m_h)
    assert sp.simplify(vf.hamiltonian - H - k * z1**2 / 2 - k2 * z2**2 / 2) == 0


def test_casadi_export_equals_the_assembled_form():
    net = _net()
    f, _, H = _numeric(net.vector_field())
    cas = ph.network_casadi(net)
    pv = net.param_vector(VALUES)
    rng = np.random.default_rng(3)
    for _ in range(10):
        x = rng.normal(size=net.n)
        ref = np.asarray(f(x, pv), dtype=float).ravel()
        got = np.asarray(cas.f(x, [], pv)).ravel()
        assert np.abs(got - ref).max() <= 1e-12 * max(1.0, np.abs(ref).max())
        assert abs(float(cas.H(x, pv)) - float(H(x, pv))) <= 1e-12 * max(1.0, abs(float(H(x, pv))))
    # one mapped kernel per type, whatever N
    assert sorted(cas.kernels) == sorted(
        f"{kind}{i}_{w}"
        for kind, count, whats in (("node", 3, ("f", "y", "H", "jac")), ("edge", 2, ("f", "H", "jac")))
        for i in range(count)
        for w in whats
    )


def test_proved_once_per_type_for_every_graph():
    res = ph.verify(_net(), require_lower_bound=True)
    assert res.status is P, str(res)
    text = str(res.certificate)
    for name in ("light", "heavy", "tug", "soft", "stiff"):
        assert text.count(f"type {name!r}") == 1, name
    assert "any assignment of the types" in text


def test_a_non_passive_type_is_refuted_by_name():
    p, w = sp.symbols("p w", real=True)
    pump = ph.PHSystem(
        "pump",
        (p, w),
        p**2 / 2 + w**2 / 2,
        J=[[0, -1], [1, 0]],
        R=[[0, 0], [0, -1]],
        ports={"force": [[1], [0]]},
    )
    tpl = ph.ph_template({"light": mass("light"), "pump": pump}, spring("s"), "force", "in")
    res = ph.verify(tpl.on(TREE6, node_type=[0, 0, 1, 0, 0, 0]))
    assert res.status is ph.Status.REFUTED
    assert "node type 'pump'" in res.checks[0].reason


def test_hand_written_heterogeneous_kernels_are_proved_per_kernel():
    q, p, a, yh, yt, z = sp.symbols("q p a yh yt z", real=True)
    m, k, c, d = sp.symbols("m k c d", positive=True)
    heavy = ph.NodeKernel((q, p), (a,), [p / m, a - d * p / m], [p / m], hamiltonian=p**2 / (2 * m))
    light = ph.NodeKernel((q,), (a,), [a], [q / c], hamiltonian=q**2 / (2 * c))
    spr = ph.EdgeKernel((z,), (yh,), (yt,), [yh - yt], [-k * z], [k * z], hamiltonian=k * z**2 / 2)
    damper = ph.EdgeKernel((), (yh,), (yt,), [], [-d * (yh - yt)], [d * (yh - yt)])
    tpl = ph.NetworkTemplate(
        "mixed", {"heavy": heavy, "light": light}, {"spring": spr, "damper": damper}, (m, k, c, d)
    )
    res = ph.verify(tpl.on(TREE6, node_type=lambda i: i % 2, edge_type=lambda j: j % 2))
    assert res.status is P, str(res)
    # a light node whose output is not the conjugate one (q instead of q / c) is not proved
    bad = ph.NodeKernel((q,), (a,), [a], [q], hamiltonian=q**2 / (2 * c))
    tpl = ph.NetworkTemplate(
        "mixed", {"heavy": heavy, "light": bad}, {"spring": spr, "damper": damper}, (m, k, c, d)
    )
    res = ph.verify(tpl.on(TREE6, node_type=lambda i: i % 2, edge_type=lambda j: j % 2))
    assert res.status is not P
    assert "node kernel (type 'light')" in res.checks[0].reason


def test_mismatched_port_dimensions_name_the_types():
    px, py = sp.symbols("px py", real=True)
    planar = ph.PHSystem("planar", (px, py), (px**2 + py**2) / 2, J=sp.zeros(2), ports={"force": sp.eye(2)})
    with pytest.raises(
        ph.PortError, match=r"node light\.force has 1, node planar\.force has 2, edge s\.in has 1"
    ):
        ph.ph_template({"light": mass("light"), "planar": planar}, spring("s"), "force", "in")
    q, a, a2, yh, yt, z = sp.symbols("q a a2 yh yt z", real=True)
    one = ph.NodeKernel((q,), (a,), [a], [q])
    two = ph.NodeKernel((q,), (a, a2), [a + a2], [q])
    edge = ph.EdgeKernel((z,), (yh,), (yt,), [yh - yt], [-z], [z])
    with pytest.raises(
        ph.ModelError, match=r"node types must share one port: coupling inputs 'one': 1, 'two': 2"
    ):
        ph.NetworkTemplate("bad", {"one": one, "two": two}, edge)


def test_a_parameter_name_with_two_assumptions_names_the_types():
    """Two node types whose parameter ``M`` is declared positive in one and only real in the
    other: the network names a parameter once, so this is refused naming both types and both
    assumptions (it used to report ``symbols ['M'] are declared twice`` against an edge type
    ``'edge'`` that the user never declared)."""
    p = sp.Symbol("p", real=True)
    loose = ph.PHSystem(
        "loose", (p,), p**2 / 2, [[0]], R=[[sp.Symbol("M", real=True)]], ports={"force": [[1]]},
        params=(sp.Symbol("M", real=True),),
    )  # fmt: skip
    tug = _tug()
    with pytest.raises(
        ph.ModelError,
        match=r"parameter 'M' is declared with different assumptions \(node 'tug': M > 0; "
        r"node 'loose': M real\)",
    ):
        ph.network(TREE6, lambda i: loose if i % 2 else tug, spring("s"), "force", "in")


def test_element_types_are_checked():
    team = _team()
    with pytest.raises(ph.GraphError, match=r"the template has 3 node types \['light', 'heavy', 'tug'\]"):
        team.on(TREE6, edge_type=EDGE_TYPES)
    with pytest.raises(ph.GraphError, match="node_type: expected 6 entries"):
        team.on(TREE6, node_type=NODE_TYPES[:5], edge_type=EDGE_TYPES)
    with pytest.raises(ph.GraphError, match=r"edge 1: 'rigid' is not one of the types \['soft', 'stiff'\]"):
        team.on(TREE6, node_type=NODE_TYPES, edge_type=("soft", "rigid", "soft", "soft", "soft"))
    with pytest.raises(ph.GraphError, match=r"no type for nodes \[5\]"):
        team.on(TREE6, node_type={i: "light" for i in range(5)}, edge_type=EDGE_TYPES)


@needs_cc
def test_team_in_c_against_cvodes_on_the_unrolled_loop(tmp_path):
    """The 6-node team: C RHS, Jacobian and H equal the assembled form; the C SDIRK3 and the
    adaptive Rosenbrock agree with CVODES on the unrolled system to 1e-6."""
    net = _net()
    vf = net.vector_field()
    f, J, H = _numeric(vf)
    pv = net.param_vector(VALUES)
    lib = ph.load_network(net, cache_dir=tmp_path)
    rng = np.random.default_rng(11)
    for _ in range(5):
        x = rng.normal(size=net.n)
        ref = np.asarray(f(x, pv), dtype=float).ravel()
        assert np.abs(lib.rhs(x, pv) - ref).max() <= 1e-12 * max(1.0, np.abs(ref).max())
        Jref = np.asarray(J(x, pv), dtype=float)
        assert np.abs(lib.jacobian(x, pv).toarray() - Jref).max() <= 1e-12 * max(1.0, np.abs(Jref).max())
        assert abs(lib.hamiltonian(x, pv) - float(H(x, pv))) <= 1e-12 * max(1.0, abs(float(H(x, pv))))
    x0 = rng.normal(size=net.n) * 0.5
    t = np.linspace(0.0, 3.0, 7)
    ref = ph.simulate(vf, x0, t, params=VALUES, integrator=ph.Cvodes(rtol=1e-11, atol=1e-13))
    sdirk = ph.simulate(
        net, x0, t, params=VALUES, integrator=ph.CFixedStep("implicit", 1e-3, cache_dir=tmp_path)
    )
    ros = ph.simulate(net, x0, t, params=VALUES, integrator=ph.CRosenbrock(1e-9, 1e-11, cache_dir=tmp_path))
    assert np.abs(sdirk.x - ref.x).max() < 1e-6
    assert np.abs(ros.x - ref.x).max() < 1e-6
    # dissipative (the tug's r): the energy never increases along the CVODES run
    assert np.all(np.diff(ref.H) <= 1e-9 * ref.H[0])


@needs_cc
def test_one_build_whatever_n(tmp_path):
    # the generated C depends on the template only: N = 10 and N = 1000 share the build
    team = _team()

    def tree(n: int) -> ph.Network:
        g = ph.Graph(n, head=tuple(range(1, n)), tail=tuple((i - 1) // 2 for i in range(1, n)))
        return team.on(g, node_type=lambda i: NODE_TYPES[i % 6], edge_type=lambda j: EDGE_TYPES[j % 5])

    small, big = (
        ph.load_network(tree(10), cache_dir=tmp_path),
        ph.load_network(tree(1000), cache_dir=tmp_path),
    )
    assert small.library == big.library
    x = np.random.default_rng(0).normal(size=big.network.n)
    pv = big.network.param_vector(VALUES)
    assert np.all(np.isfinite(big.rhs(x, pv)))


# ---------------------------------------------------------------------------- per-element parameters


def _team_per_robot() -> ph.NetworkTemplate:
    """The team with one mass per robot (m_light, m_heavy, M per node) and one stiffness per
    spring (k, k2 per edge); L and r shared."""
    m_l, m_h = sp.symbols("m_light m_heavy", positive=True)
    return ph.ph_template(
        {"light": mass("light", m_l), "heavy": mass("heavy", m_h), "tug": _tug()},
        {"soft": spring("soft"), "stiff": spring("stiff", sp.Symbol("k2", positive=True))},
        "force",
        "in",
        name="team_per_robot",
        shared=("L", "r"),
    )


def _per_robot_values(net: ph.Network) -> dict:
    n, m = net.graph.n_nodes, net.graph.n_edges
    return {
        "m_light": np.linspace(0.4, 0.9, n),
        "m_heavy": np.linspace(2.0, 3.0, n),
        "M": 1.5,  # a scalar broadcasts to every node
        "L": 0.8,
        "r": 0.4,
        "k": np.linspace(1.0, 2.0, m),
        "k2": np.linspace(5.0, 7.0, m),
    }


def test_per_element_parameters_layout_and_errors():
    t = _team_per_robot()
    assert [s.name for s in t.shared] == ["L", "r"]
    assert [s.name for s in t.per_node] == ["m_light", "m_heavy", "M"]
    assert [s.name for s in t.per_edge] == ["k", "k2"]
    net = t.on(TREE6, node_type=NODE_TYPES, edge_type=EDGE_TYPES)
    assert net.n_p == 2 + 3 * 6 + 2 * 5
    names = [s.name for s in net.run_params]
    assert names[:4] == ["L", "r", "m_light_1", "m_light_2"] and names[-1] == "k2_e5"
    v = net.param_vector(_per_robot_values(net))
    assert v.size == net.n_p and v[2 + 2 * 6] == 1.5 and v[-1] == 7.0
    bad = _per_robot_values(net) | {"m_heavy": np.ones(5)}
    with pytest.raises(
        ph.ExportError, match=r"m_heavy has one value per node: expected a scalar or 6 values"
    ):
        net.param_vector(bad)
    with pytest.raises(ph.ExportError, match=r"k has one value per edge: expected a scalar or 5 values"):
        net.param_vector(_per_robot_values(net) | {"k": np.ones(6)})
    with pytest.raises(ph.ExportError, match=r"L is shared: expected one value, found shape \(6,\)"):
        net.param_vector(_per_robot_values(net) | {"L": np.ones(6)})
    with pytest.raises(ph.ExportError, match=r"m_light_3 = -1.0 violates its assumption positive"):
        net.param_vector(_per_robot_values(net) | {"m_light": [1, 1, -1, 1, 1, 1]})
    with pytest.raises(ph.ModelError, match=r"shared: \['nope'\] are not parameters"):
        ph.ph_template(mass("m"), spring("s"), "force", "in", shared=("nope",))


def test_a_parameter_of_nodes_and_edges_must_be_shared():
    q, p, a, yh, yt, z = sp.symbols("q p a yh yt z", real=True)
    m = sp.Symbol("m", positive=True)
    node = ph.NodeKernel((p,), (a,), [a], [p / m], hamiltonian=p**2 / (2 * m))
    edge = ph.EdgeKernel((z,), (yh,), (yt,), [yh - yt], [-m * z], [m * z], hamiltonian=m * z**2 / 2)
    with pytest.raises(ph.ModelError, match=r"parameters \['m'\] are used by node and by edge kernels"):
        ph.NetworkTemplate("t", node, edge, (m,), shared=())
    assert ph.NetworkTemplate("t", node, edge, (m,), shared=(m,)).shared == (m,)


def test_per_element_parameters_in_casadi_equal_the_assembled_form():
    net = _team_per_robot().on(TREE6, node_type=NODE_TYPES, edge_type=EDGE_TYPES)
    vf = net.vector_field()
    assert tuple(vf.params) == net.run_params
    f, _, H = _numeric(vf)
    pv = net.param_vector(_per_robot_values(net))
    cas = ph.network_casadi(net)
    x = np.random.default_rng(5).normal(size=net.n)
    ref = np.asarray(f(x, pv), dtype=float).ravel()
    assert np.abs(np.asarray(cas.f(x, [], pv)).ravel() - ref).max() <= 1e-12 * np.abs(ref).max()
    assert abs(float(cas.H(x, pv)) - float(H(x, pv))) <= 1e-12 * abs(float(H(x, pv)))
    # proved once per type: the per-element values do not enter the proof
    assert ph.verify(net).status is P


@needs_cc
def test_per_element_parameters_at_run_time_in_c_against_cvodes(tmp_path):
    """Masses per robot given as arrays at run time: one build for every set of values and
    every N; the C SDIRK3 agrees with CVODES on the unrolled loop to 1e-6."""
    net = _team_per_robot().on(TREE6, node_type=NODE_TYPES, edge_type=EDGE_TYPES)
    vf = net.vector_field()
    f, J, _ = _numeric(vf)
    lib = ph.load_network(net, cache_dir=tmp_path)
    x0 = np.random.default_rng(2).normal(size=net.n) * 0.5
    t = np.linspace(0.0, 2.0, 5)
    for scale in (1.0, 3.0):  # new values: the same library, nothing rebuilt
        vals = _per_robot_values(net)
        vals["m_light"] = vals["m_light"] * scale
        pv = net.param_vector(vals)
        ref_f = np.asarray(f(x0, pv), dtype=float).ravel()
        assert np.abs(lib.rhs(x0, pv) - ref_f).max() <= 1e-12 * np.abs(ref_f).max()
        Jref = np.asarray(J(x0, pv), dtype=float)
        assert np.abs(lib.jacobian(x0, pv).toarray() - Jref).max() <= 1e-12 * np.abs(Jref).max()
        # the reference: CVODES on the unrolled pH composition (phsym.compose.network of
        # per-element copies, built without the kernels)
        loop = net.assemble()
        assert isinstance(loop, ph.PHSystem) and [s.name for s in loop.states] == list(net.state_names)
        byname = dict(zip((s.name for s in net.run_params), pv, strict=True))
        unrolled = {s.name: byname[s.name] for s in loop.params}
        ref = ph.simulate(loop, x0, t, params=unrolled, integrator=ph.Cvodes(rtol=1e-11, atol=1e-13))
        run = ph.simulate(
            net, x0, t, params=vals, integrator=ph.CFixedStep("implicit", 1e-3, cache_dir=tmp_path)
        )
        assert np.abs(run.x - ref.x).max() < 1e-6
    assert ph.load_network(net, cache_dir=tmp_path).library == lib.library


@needs_cc
def test_generated_main_reads_types_and_per_element_parameters(tmp_path):
    """The example main of a heterogeneous template with per-element parameters (graph, element
    types, parameters and x0 from stdin) against the same C through ctypes: to 1e-12."""
    import subprocess

    net = _team_per_robot().on(TREE6, node_type=NODE_TYPES, edge_type=EDGE_TYPES)
    gen = ph.generate_network_c(net.template, tmp_path / "src")
    header = gen.header.read_text()
    assert "node type 2: tug (2 states: p, w)" in header
    assert "L, r, m_light[N], m_heavy[N], M[N], k[M], k2[M]" in header
    exe = ph.compile_c([gen.main, *gen.sources], f"{gen.prefix}_main", shared=False, cache_dir=tmp_path)
    pv = net.param_vector(_per_robot_values(net))
    x0 = np.random.default_rng(8).normal(size=net.n) * 0.3
    g = net.graph
    text = f"{g.n_nodes} {g.n_edges}\n" + "".join(f"{h} {t}\n" for h, t in zip(g.head, g.tail, strict=True))
    text += " ".join(map(str, net.node_type)) + "\n" + " ".join(map(str, net.edge_type)) + "\n"
    text += " ".join(repr(float(v)) for v in pv) + "\n" + " ".join(repr(float(v)) for v in x0) + "\n"
    out = subprocess.run(
        [str(exe), "implicit", "0.001", "1", "250"], input=text, capture_output=True, text=True, check=True
    )
    rows = out.stdout.strip().splitlines()
    assert len(rows) == 1 + 5 and rows[0] == "t," + ",".join(net.state_names)
    last = np.array([float(v) for v in rows[-1].split(",")])
    lib = ph.load_network(net, cache_dir=tmp_path)
    traj, st, done, _ = lib.simulate("implicit", 1e-3, 1000, 1000, x0, pv)
    assert st == 0 and done == 1000
    assert np.abs(last[1:] - traj[-1]).max() <= 1e-12 * max(1.0, np.abs(traj[-1]).max())
    # a type out of range is refused with exit status 2
    bad = text.replace("\n" + " ".join(map(str, net.node_type)) + "\n", "\n1 0 7 0 1 2\n", 1)
    res = subprocess.run([str(exe), "implicit", "0.001", "1", "1"], input=bad, capture_output=True, text=True)
    assert res.returncode == 2 and "a node type is not in 0..2" in res.stderr


def test_per_node_parameters_only_in_casadi_equal_the_assembled_form():
    """Per-node masses with only shared edge parameters (no per-edge group): the edge kernels
    get the shared values and zeros for the node parameters they do not use."""
    q, p, r, a, yh, yt, z = sp.symbols("q p r a yh yt z", real=True)
    m, c, k = sp.symbols("m c k", positive=True)
    heavy = ph.NodeKernel((q, p), (a,), [p / m, a - p / m], [p / m], hamiltonian=p**2 / (2 * m))
    light = ph.NodeKernel((r,), (a,), [a - r / c], [r / c], hamiltonian=r**2 / (2 * c))
    edge = ph.EdgeKernel((z,), (yh,), (yt,), [yh - yt], [-k * z], [k * z], hamiltonian=k * z**2 / 2)
    t = ph.NetworkTemplate("per_node_only", {"heavy": heavy, "light": light}, edge, (m, c, k), shared=(c, k))
    assert [s.name for s in t.per_node] == ["m"] and t.per_edge == ()
    net = t.on(TREE6, node_type=lambda i: i % 2)
    f, _, H = _numeric(net.vector_field())
    pv = net.param_vector({"m": np.linspace(1.0, 2.0, 6), "c": 0.8, "k": 3.0})
    x = np.random.default_rng(9).normal(size=net.n)
    cas = ph.network_casadi(net)
    ref = np.asarray(f(x, pv), dtype=float).ravel()
    assert np.abs(np.asarray(cas.f(x, [], pv)).ravel() - ref).max() <= 1e-12 * np.abs(ref).max()
    assert abs(float(cas.H(x, pv)) - float(H(x, pv))) <= 1e-12 * abs(float(H(x, pv)))
