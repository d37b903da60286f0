"""External inputs on templated networks: a node type's other ports (a leader's reference, a
disturbance) as network inputs ``<u>_<i>``, simulated through CVODES and the generated C
integrators with constant and zero-order-hold inputs, and verified as passivity with respect
to them (``dH/dt <= y^T u``), never as ``dH/dt <= 0``."""

from __future__ import annotations

import shutil

import numpy as np
import pytest
import sympy as sp

import phsym as ph
from phsym.models.components import spring
from phsym.network_proof import CLAIM, CLAIM_INPUTS

needs_cc = pytest.mark.skipif(
    shutil.which("gcc") is None and shutil.which("cc") is None, reason="no C compiler on this machine"
)


def pushed_mass(name: str = "pushed", ports: tuple[str, ...] = ("push",)) -> ph.PHSystem:
    """A damped point mass (momentum p, H = p^2 / (2 m), R = c) with the coupling port
    ``force`` and the external ports ``ports`` (each a force on the mass)."""
    p = sp.Symbol("p", real=True)
    m, c = sp.symbols("m c", positive=True)
    return ph.PHSystem(
        name,
        (p,),
        p**2 / (2 * m),
        [[0]],
        R=[[c]],
        ports={"force": [[1]], **{k: [[1]] for k in ports}},
        params=(m, c),
    )


VALUES = {"m": 1.5, "c": 0.4, "k": 2.0}
T = np.linspace(0.0, 3.0, 31)
PUSH = ph.Samples([0.0, 0.5, 1.2, 2.0, 3.0], [1.0, -0.5, 0.8, 0.0, 0.0])  # zero-order hold


def line(**kw) -> ph.Network:
    return ph.network([(0, 1), (1, 2)], pushed_mass(), spring("s"), "force", "in", shared=True, **kw)


def test_inputs_are_named_per_node_and_chosen_by_port():
    every = line()
    assert [u.name for u in every.inputs] == ["u_push_1", "u_push_2", "u_push_3"]
    leader = line(inputs={"push": [0]})
    assert leader.inputs == (sp.Symbol("u_push_1", real=True),) and leader.n_u == 1
    assert leader.input_nodes == ((0,),)
    assert line(inputs={}).n_u == 0  # every push held at zero
    assert line(inputs={"u_push": "all"}).input_nodes == ((0, 1, 2),)  # by its input symbol too


def test_leader_input_matches_the_unrolled_system():
    """A force on node 0 only of a line of three damped masses: the templated network (CasADi
    map, CVODES) against the unrolled pH composition (every part written out) with the same
    zero-order-hold input on its first push port and zero on the others."""
    net = line(inputs={"push": [0]})
    x0 = [0.2, -0.1, 0.0, 0.05, 0.0]
    res = ph.simulate(net, x0, T, params=VALUES, inputs=PUSH)
    flat = ph.network(net.graph.incidence(), pushed_mass(), spring("s"), "force", "in", unrolled=True)
    assert [u.name for u in flat.inputs] == ["u_push_1", "u_push_2", "u_push_3"]
    zeros = np.zeros((len(PUSH.t), 2))
    ref = ph.simulate(
        flat,
        dict(zip(flat.states, x0, strict=True)),
        T,
        params=VALUES,
        inputs=ph.Samples(PUSH.t, np.column_stack([PUSH.values, zeros])),
    )
    order = [flat.states.index(sp.Symbol(n, real=True)) for n in net.state_names]
    assert np.abs(res.x - ref.x[:, order]).max() < 1e-7
    assert abs(res.x[-1, 0]) > 1e-2  # the push moved the leader
    # Network.assemble() (per-node parameters m_i, c_i) is the same system
    per_node = ph.network(
        [(0, 1), (1, 2)], pushed_mass(), spring("s"), "force", "in", shared=("k",), inputs={"push": [0]}
    )
    asm = per_node.assemble()
    vals = {"k": 2.0} | {f"{s}_{i}": VALUES[s] for s in "mc" for i in (1, 2, 3)}
    res2 = ph.simulate(per_node, x0, T, params={"k": 2.0, "m": VALUES["m"], "c": VALUES["c"]}, inputs=PUSH)
    ref2 = ph.simulate(
        asm,
        dict(zip(asm.states, x0, strict=True)),
        T,
        params=vals,
        inputs=ph.Samples(PUSH.t, np.column_stack([PUSH.values, zeros])),
    )
    order2 = [asm.states.index(sp.Symbol(n, real=True)) for n in per_node.state_names]
    assert np.abs(res2.x - ref2.x[:, order2]).max() < 1e-7


def test_constant_force_closed_form():
    """Two damped masses pushed by the same constant force F from rest, joined by a spring:
    by symmetry the spring stays slack and each momentum solves p' = F - (c/m) p, so
    v = p/m = (F/c)(1 - exp(-c t/m)) -> F/c (the first-order step response, e.g. Ogata,
    Modern Control Engineering, 5th ed., Sec. 5-2)."""
    net = ph.network([(0, 1)], pushed_mass(), spring("s"), "force", "in", shared=True, inputs={"push": "all"})
    F, m, c = 0.7, VALUES["m"], VALUES["c"]
    t = np.linspace(0.0, 10.0, 11)
    v = F / c * (1 - np.exp(-c * t / m))
    for integ, tol in (("cvodes", 1e-7), ("c_rk4", 1e-8), ("c_bdf", 1e-4)):
        if integ.startswith("c_") and shutil.which("gcc") is None and shutil.which("cc") is None:
            continue
        res = ph.simulate(net, [0.0, 0.0, 0.0], t, params=VALUES, inputs=[F, F], integrator=integ)
        assert np.abs(res.x[:, 0] / m - v).max() < tol, integ
        assert np.abs(res.x[:, 1] / m - v).max() < tol, integ
        assert np.abs(res.x[:, 2]).max() < tol, integ  # the spring stays slack


@needs_cc
@pytest.mark.parametrize(
    ("integ", "tol"),
    [
        (ph.CFixedStep("rk4", dt=1e-3), 1e-7),
        (ph.CFixedStep("implicit", dt=1e-3), 1e-6),
        (ph.CFixedStep("rosenbrock", dt=1e-3), 1e-6),
        ("c_rosenbrock", 1e-5),
        ("c_rosenbrock_exact", 1e-5),
        ("c_bdf", 1e-4),
    ],
)
def test_zero_order_hold_in_c_matches_cvodes(integ, tol):
    """A zero-order-hold push on nodes 0 and 2 (two input columns), through the generated C
    network integrators (the segment's input as per-node parameters) and CVODES (rtol 1e-8).
    Tolerances: the fixed-step methods' error at dt = 1 ms on this slow chain (order 3-4; the
    hold is exact), the adaptive ones' rtol 1e-6."""
    net = line(inputs={"push": [0, 2]})
    S = ph.Samples(PUSH.t, np.column_stack([PUSH.values, -PUSH.values]))
    x0 = [0.2, -0.1, 0.0, 0.05, 0.0]
    ref = ph.simulate(net, x0, T, params=VALUES, inputs=S)
    res = ph.simulate(net, x0, T, params=VALUES, inputs=S, integrator=integ)
    assert res.stats["segments"] == len(T) - 1
    err = np.abs(res.x - ref.x).max()
    assert err < tol
    assert np.abs(ref.x[-1] - ph.simulate(net, x0, T, params=VALUES).x[-1]).max() > 1e-2  # the input acts


@needs_cc
@pytest.mark.parametrize("integ", ["c_rosenbrock", "c_rosenbrock_exact", "c_bdf"])
def test_a_fine_output_grid_under_a_hold_costs_the_adaptive_c_methods_no_restart(integ):
    """Under a zero-order hold the adaptive C methods run from one change of the held value to
    the next, through the output times between (c_bdf interpolates them; the Rosenbrock methods
    step to each): for c_bdf 301 output times take the same steps as 31, and end in the same
    state to 1e-12 (the restarts are at the hold's changes in both, up to the rounding of the
    grids' times: linspace's 0.5 of one grid may be an ulp off the other's); each within 1e-4
    of CVODES at rtol 1e-10."""
    net = line(inputs={"push": [0, 2]})
    S = ph.Samples(PUSH.t, np.column_stack([PUSH.values, -PUSH.values]))
    x0 = [0.2, -0.1, 0.0, 0.05, 0.0]
    fine = np.linspace(0.0, 3.0, 301)
    coarse = ph.simulate(net, x0, T, params=VALUES, inputs=S, integrator=integ)
    res = ph.simulate(net, x0, fine, params=VALUES, inputs=S, integrator=integ)
    if integ == "c_bdf":
        assert res.stats["steps"] == coarse.stats["steps"], (res.stats, coarse.stats)
        assert np.allclose(res.x[-1], coarse.x[-1], rtol=1e-12, atol=1e-14)
    ref = ph.simulate(net, x0, fine, params=VALUES, inputs=S, integrator=ph.Cvodes(1e-10, 1e-12))
    assert np.abs(res.x - ref.x).max() < 1e-4


def test_heterogeneous_leader_reference_on_one_node():
    """A leader type with a reference port and follower types without: only the leader takes
    an input (no zero columns for the followers), named after its node."""
    leader, follower = pushed_mass("leader", ("ref",)), pushed_mass("follower", ())
    net = ph.network([(0, 1), (1, 2)], [leader, follower, follower], spring("s"), "force", "in", shared=True)
    assert [u.name for u in net.inputs] == ["u_ref_1"]
    res = ph.simulate(net, [0.0] * 5, T, params=VALUES, inputs=lambda t: [np.sin(t)])
    assert res.x.shape == (len(T), 5) and abs(res.x[-1, 0]) > 1e-2
    with pytest.raises(ph.ModelError, match=r"inputs: u_ref: nodes \[1\] \(0-based\) are of types without"):
        ph.network(
            [(0, 1), (1, 2)], [leader, follower, follower], spring("s"), "force", "in", inputs={"ref": [0, 1]}
        )


def test_input_errors_name_the_input_and_the_shape():
    with pytest.raises(
        ph.GraphError, match=r"inputs: 'nope' is not a port of the node types other than 'force'"
    ):
        line(inputs={"nope": [0]})
    with pytest.raises(ph.GraphError, match=r"inputs: push: \[7\] are not nodes of the graph"):
        line(inputs={"push": [7]})
    with pytest.raises(ph.PHSymTypeError, match="unrolled=True keeps every other port"):
        ph.network([(0, 1)], pushed_mass(), spring("s"), "force", "in", unrolled=True, inputs={"push": [0]})
    net = line(inputs={"push": [0]})
    with pytest.raises(ph.InputError, match=r"inputs: expected 1 values \(\['u_push_1'\]\)"):
        ph.simulate(net, [0.0] * 5, T, params=VALUES, inputs=[1.0, 2.0])
    with pytest.raises(
        ph.InputError, match=r"the samples have 2 columns, the system has 1 input \(\['u_push_1'\]\)"
    ):
        ph.simulate(net, [0.0] * 5, T, params=VALUES, inputs=ph.Samples([0.0, 3.0], [[1.0, 2.0], [0.0, 0.0]]))
    with pytest.raises(ph.ExportError, match="exported as per-node parameters"):
        ph.generate_network_c(net.template, "unused")
    with pytest.raises(
        ph.ExportError, match=r"has external node inputs \['u_push'\]; an FMU of a network takes none"
    ):
        ph.export_fmu(net, "unused.fmu", params=VALUES)


@needs_cc
def test_c_networks_refuse_a_linear_hold_by_name():
    ramp = ph.Samples([0.0, 3.0], [0.0, 1.0], hold="linear")
    net = line(inputs={"push": [0]})
    for integ in ("c_rk4", "c_bdf", "c_rosenbrock"):
        with pytest.raises(
            ph.IntegratorError, match=f"{integ}: a network's time-varying inputs take the zero-order"
        ):
            ph.simulate(net, [0.0] * 5, T, params=VALUES, inputs=ramp, integrator=integ)


# ---------------------------------------------------------------------------- soundness


def test_ph_types_prove_passivity_not_losslessness():
    """With external inputs the network claim is dH/dt <= y^T u, cited from the node type's own
    proof; it is never reported as dH/dt <= 0 (a push pumps energy in). Checked numerically:
    along a pushed run dH/dt - y^T u <= 0 (y = the pushed mass's velocity)."""
    net = line(inputs={"push": [0]})
    r = ph.verify(net)
    assert r.status is ph.Status.PROVED and r.claim == CLAIM_INPUTS != CLAIM
    assert "cited" in str(r.checks[0].certificate.parts[0].method)
    res = ph.simulate(net, [0.0] * 5, T, params=VALUES, inputs=[1.0])
    assert res.H[-1] > res.H[0] + 0.1  # energy grows: dH/dt <= 0 would be false
    supply = 1.0 * res.x[:, 0] / VALUES["m"]
    assert np.all(res.dHdt - supply <= 1e-9)


def _kernel_template(field, output=None) -> ph.NetworkTemplate:
    p, a, d, yh, yt, z = sp.symbols("p a d yh yt z", real=True)
    m, k, c = sp.symbols("m k c", positive=True)
    f = sp.sympify(field).subs({"p": p, "a": a, "d": d, "m": m, "c": c})
    y = sp.sympify(output or "p/m").subs({"p": p, "d": d, "m": m})
    node = ph.NodeKernel((p,), (a,), [f], [y], hamiltonian=p**2 / (2 * m), inputs=(d,))
    edge = ph.EdgeKernel((z,), (yh,), (yt,), [yh - yt], [-k * z], [k * z], hamiltonian=k * z**2 / 2)
    return ph.NetworkTemplate("kern", node, edge, (m, k, c))


def test_hand_written_kernel_with_an_affine_input_is_proved_passive():
    r = ph.verify(_kernel_template("a + d - c*p/m").on(ph.Graph.line(3), inputs={"d": [0]}))
    assert r.status is ph.Status.PROVED and r.claim == CLAIM_INPUTS
    assert "affine in the external inputs" in r.checks[0].certificate.detail


@pytest.mark.parametrize(
    "field, output",
    [
        ("a + d**2 - c*p/m", None),  # the input's supply is not y^T d for any conjugate y
        ("a*(1 + d) - c*p/m", None),  # the input scales the coupling: at d = -2 it injects energy
        ("a + d - c*p/m", "p/m + d"),  # an output the input reaches: not the coupling's conjugate
    ],
)
def test_a_non_passive_external_input_is_never_proved(field, output):
    """External input maps that break passivity: the verdict must not be PROVED (inconclusive
    or refuted), for any choice of the nodes that take the input."""
    t = _kernel_template(field, output)
    for inputs in (None, {"d": [0]}, {}):
        r = ph.verify(t.on(ph.Graph.line(3), inputs=inputs))
        assert r.status is not ph.Status.PROVED, (field, inputs, r)


def test_scaled_coupling_input_really_injects_energy():
    """The second map above is genuinely non-passive: held at d = -2 on both nodes of one edge,
    the coupling acts with the wrong sign, and on an undamped pair released from a small
    stretch dH/dt exceeds y^T u (y = p/m, the only conjugate output the claim could use)."""
    t = _kernel_template("a*(1 + d)")
    net = t.on(ph.Graph.line(2))
    res = ph.simulate(
        net,
        [0.0, 0.0, 0.1],
        np.linspace(0.0, 2.0, 5),
        params={"m": 1.0, "k": 1.0, "c": 1.0},
        inputs=[-2.0, -2.0],
    )
    y_u = -2.0 * (res.x[:, 0] + res.x[:, 1])  # y^T u with y = p/m
    assert np.any(res.dHdt - y_u > 1e-3)  # dH/dt <= y^T u fails: no proof may claim it


@needs_cc
def test_heterogeneous_inputs_in_c_match_cvodes():
    """Only the leader's type has the input: in the C (inputs as per-node parameters) the
    followers' entries are zero; c_implicit (dt = 1 ms) and c_bdf (rtol 1e-6) against CVODES."""
    leader, follower = pushed_mass("leader", ("ref",)), pushed_mass("follower", ())
    net = ph.network([(0, 1), (1, 2)], [leader, follower, follower], spring("s"), "force", "in", shared=True)
    S = ph.Samples([0.0, 1.0, 2.0, 3.0], [1.0, -1.0, 0.5, 0.0])
    ref = ph.simulate(net, [0.0] * 5, T, params=VALUES, inputs=S)
    for integ, tol in (("c_implicit", 1e-6), ("c_bdf", 1e-4)):
        res = ph.simulate(net, [0.0] * 5, T, params=VALUES, inputs=S, integrator=integ)
        assert np.abs(res.x - ref.x).max() < tol, integ


@needs_cc
def test_the_network_discrete_gradient_refuses_external_inputs(tmp_path):
    """The network discrete gradient's kernels carry the coupling port only: a network with
    external inputs is refused (constant or held), never integrated without its inputs."""
    net = line(inputs={"push": [0]})
    x0 = [0.2, -0.1, 0.0, 0.05, 0.0]
    dg = ph.CFixedStep("discrete_gradient", 0.01, cache_dir=tmp_path)
    for u in (np.array([1.0]), PUSH):
        with pytest.raises(ph.IntegratorError, match=r"(without|with) external inputs"):
            ph.simulate(net, x0, T, params=VALUES, inputs=u, integrator=dg)
    with pytest.raises(ph.IntegratorError, match="external inputs"):  # ports no node takes too
        ph.simulate(line(inputs={}), x0, T, params=VALUES, integrator=dg)
    # the same mass without the push port runs and keeps its energy balance
    free = ph.network([(0, 1), (1, 2)], pushed_mass(ports=()), spring("s"), "force", "in", shared=True)
    res = ph.simulate(free, x0, T, params=VALUES, integrator=dg)
    assert np.all(np.diff(res.H) <= 1e-12 * res.H[0])


@needs_cc
@pytest.mark.parametrize("integrator", ["cvodes", "c_bdf"])
def test_supply_and_dissipation_of_a_network_of_ph_types(integrator):
    # the fresh-user review: a network with external inputs reported H and dH/dt but no supply,
    # dissipation or outputs, so dH/dt <= y^T u could not be checked on the result. Closed forms:
    # y of the push on node i is p_i / m_i, the supply y u, the dissipation sum c_i p_i^2 / m_i^2
    # (every node's damper; springs store only); per-node masses and dampers check the indexing
    net = ph.network(
        [(0, 1), (1, 2)], pushed_mass(), spring("s"), "force", "in", inputs={"push": [0, 2]}, shared=("k",)
    )
    m, c = np.array([1.5, 0.7, 2.0]), np.array([0.4, 0.9, 0.2])
    x0 = np.array([0.3, -0.2, 0.5, 0.1, -0.4])  # p_1..p_3, then the springs
    res = ph.simulate(
        net, x0, T, params={"m": m, "c": c, "k": 2.0}, inputs=[1.0, -0.5], integrator=integrator
    )
    p = res.x[:, :3]
    assert list(res.outputs) == ["u_push_1", "u_push_3"]
    np.testing.assert_allclose(res.outputs["u_push_1"][:, 0], p[:, 0] / m[0], rtol=1e-12, atol=1e-14)
    np.testing.assert_allclose(res.outputs["u_push_3"][:, 0], p[:, 2] / m[2], rtol=1e-12, atol=1e-14)
    np.testing.assert_allclose(
        res.supply, p[:, 0] / m[0] * 1.0 + p[:, 2] / m[2] * (-0.5), rtol=1e-12, atol=1e-14
    )
    # dH/dt (the library's or CasADi's) = supply - dissipation, so the dissipation is its closed form
    np.testing.assert_allclose(res.dissipation, (c * p**2 / m**2).sum(axis=1), rtol=1e-9, atol=1e-12)
    assert np.all(res.dHdt <= res.supply + 1e-12)  # the passivity the network's proof claims
