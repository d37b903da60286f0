"""Adversarial review 3 (2026-12-20) of the template / vector-field verdicts, the block solve's
nonzero boxes, the restructured c_bdf and the domain checks: each test is a bug found, with an
independent reference (numpy's dense solve, CVODES on the unrolled symbolic loop)."""

from __future__ import annotations

import shutil

import networkx as nx
import numpy as np
import pytest
import sympy as sp

import phsym as ph

needs_cc = pytest.mark.skipif(
    shutil.which("gcc") is None and shutil.which("cc") is None, reason="no C compiler on this machine"
)


@pytest.fixture(scope="module")
def cache(tmp_path_factory):
    return tmp_path_factory.mktemp("phsym-review3")


def _wide_template(nx_node: int, nx_edge: int, used: int) -> ph.NetworkTemplate:
    """Nodes of ``nx_node`` states whose output reads the first ``used`` of them, edges of
    ``nx_edge`` states whose node actions read the first ``used`` of theirs (when they have
    more than one): the Jacobian blocks between a node and an edge have nonzero boxes of
    width ``used``, narrower than the block."""
    xs = sp.symbols(f"x0:{nx_node}", real=True)
    zs = sp.symbols(f"z0:{nx_edge}", real=True)
    a, yh, yt = sp.symbols("a yh yt", real=True)
    fn = [a - xs[0]] + [xs[i - 1] - 2 * xs[i] for i in range(1, nx_node)]
    out = sum(xs[: min(used, nx_node)])
    fe = [yh - yt - zs[0]] + [zs[i - 1] - 2 * zs[i] for i in range(1, nx_edge)]
    w = sum(zs[: min(used, nx_edge)])
    node = ph.NodeKernel(xs, (a,), fn, [out], hamiltonian=sum(x**2 for x in xs) / 2)
    edge = ph.EdgeKernel(zs, (yh,), (yt,), fe, [-w], [w], hamiltonian=sum(z**2 for z in zs) / 2)
    return ph.NetworkTemplate(f"wide_{nx_node}_{nx_edge}_{used}", node, edge, ())


@needs_cc
@pytest.mark.parametrize(
    ("nx_node", "nx_edge", "used"),
    [(10, 1, 9), (13, 1, 12), (1, 10, 9), (3, 12, 11), (64, 2, 40)],
    ids=["node10-box9", "node13-box12", "edge10-box9", "edge12-box11", "node64-box40"],
)
def test_block_solve_with_boxes_wider_than_eight_equals_dense_solve(nx_node, nx_edge, used, cache):
    """gemv_sub_box dispatched the unrolled box sizes on nr * 8 + nc, which is one-to-one
    only for nc < 8: a 1 x 9 box (an edge reading 9 of a node's 10 states) ran as 2 x 1,
    writing a row past its one-row block (and out of b at the last block). The structured
    solve against numpy's dense solve of (I - c J) v = b on line, ring, star and tree."""
    graphs = {
        "line": ph.Graph.line(3),
        "ring": ph.Graph.ring(4),
        "star": ph.Graph.from_networkx(nx.star_graph(3)),
        "tree": ph.Graph.from_networkx(nx.random_labeled_tree(5, seed=2)),
    }
    rng = np.random.default_rng(7)
    for gname, g in graphs.items():
        net = _wide_template(nx_node, nx_edge, used).on(g)
        lib = ph.load_network(net)
        x, b = rng.normal(size=net.n), rng.normal(size=net.n)
        J = lib.jacobian(x, {}).toarray()
        for c in (0.1, 1.0):
            want = np.linalg.solve(np.eye(net.n) - c * J, b)
            got = lib.newton_solve(x, {}, c, b)
            assert np.abs(got - want).max() <= 1e-10 * np.abs(want).max(), (gname, c)


@needs_cc
@pytest.mark.parametrize("integ", ["c_bdf", "c_rosenbrock_exact"])
def test_exact_solvers_with_wide_boxes_match_cvodes(integ):
    """The same wide blocks in c_bdf and c_rosenbrock_exact: the trajectory against CVODES at
    rtol 1e-12 on the unrolled symbolic loop (a wrong Newton direction had the exact
    solvers converge slowly or to a wrong step)."""
    net = _wide_template(10, 1, 9).on(ph.Graph.ring(4))
    x0 = np.random.default_rng(3).normal(size=net.n) * 0.5
    t = np.linspace(0.0, 2.0, 5)
    ref = ph.simulate(net.vector_field(), x0, t, integrator=ph.Cvodes(rtol=1e-12, atol=1e-14))
    run = ph.simulate(net, x0, t, integrator=ph.integrator(integ, rtol=1e-8, atol=1e-10))
    assert np.abs(run.x - ref.x).max() < 100 * 1e-8, np.abs(run.x - ref.x).max()


# ----------------------------------------------------------- an energy with a jump (Piecewise)


def _jump_energy(s: sp.Symbol) -> sp.Expr:
    """``s**2 / 2`` below 1, ``s**2 / 2 - 5`` above: its derivative is ``s`` on both sides
    (sympy differentiates each branch), but crossing ``s = 1`` downwards it rises by 5."""
    return sp.Piecewise((s**2 / 2, s < 1), (s**2 / 2 - 5, True))


def _energy_rise(H, states, field, params, x0, t_end) -> float:
    """H(x(t_end)) - H(x0) along the solution (CVODES at rtol 1e-10): the independent truth."""
    vf = ph.VectorField("truth", tuple(states), field, hamiltonian=H, params=tuple(params))
    run = ph.simulate(vf, x0, [0.0, t_end], integrator=ph.Cvodes(rtol=1e-10, atol=1e-12))
    Hf = sp.lambdify([list(states)], H, "numpy")
    return float(Hf(run.x[-1]) - Hf(np.asarray(x0, dtype=float)))


def test_vector_field_whose_energy_jumps_is_not_proved():
    """verify(VectorField) gave PROVED dH/dt <= 0 for x' = -x with a Piecewise H that jumps
    up by 5 at x = 1 (sympy's dH/dt = -x**2 ignores the jump): from x = 2, H rises by 5."""
    x = sp.Symbol("x", real=True)
    H = _jump_energy(x)
    assert _energy_rise(H, (x,), [-x], (), [2.0], 1.0) > 3.0  # the truth: H is not non-increasing
    res = ph.verify(ph.VectorField("jump", (x,), [-x], hamiltonian=H))
    assert res.status is not ph.Status.PROVED, str(res)
    assert "piecewise" in res.checks[0].reason
    # a refutation where H is differentiable stays a genuine one
    bad = ph.verify(ph.VectorField("jump_up", (x,), [x], hamiltonian=H))
    assert bad.status is ph.Status.REFUTED


def test_ph_system_whose_energy_jumps_is_not_proved():
    """The same energy in a PHSystem (J = 0, R = 1: x' = -grad H = -x on both sides): the pH
    structure proves dH/dt = -|grad H|^2 only where H is differentiable."""
    x = sp.Symbol("x", real=True)
    H = _jump_energy(x)
    assert _energy_rise(H, (x,), [-x], (), [2.0], 1.0) > 3.0
    res = ph.verify(ph.PHSystem("jump_ph", (x,), H, J=[[0]], R=[[1]]))
    assert res.status is not ph.Status.PROVED, str(res)


def test_template_whose_node_energy_jumps_is_not_proved():
    """verify(NetworkTemplate): the kernel energy balance holds branch by branch, but a node
    crossing q = 1 gains 5 (simulated on the one-edge network from q_1 = q_2 = 2)."""
    q, a, yh, yt, z = sp.symbols("q a yh yt z", real=True)
    node = ph.NodeKernel((q,), (a,), [-q + a], [q], hamiltonian=_jump_energy(q))
    edge = ph.EdgeKernel((z,), (yh,), (yt,), [yh - yt], [-z], [z], hamiltonian=z**2 / 2)
    tpl = ph.NetworkTemplate("jumpy", node, edge)
    vf = tpl.on(ph.Graph.line(2)).vector_field()
    assert _energy_rise(vf.hamiltonian, vf.states, vf.field, (), [2.0, 2.0, 0.0], 2.0) > 4.0
    for subject in (tpl, tpl.on(ph.Graph.ring(3))):
        res = ph.verify(subject)
        assert res.status is not ph.Status.PROVED, str(res)


@needs_cc
def test_a_block_of_more_than_64_states_is_refused_with_a_typed_error():
    """The structured solve takes blocks of at most 64 states: a 65-state node type gets an
    ExportError naming the network and the limit from ph.simulate's c_bdf (it was a raw
    ValueError from the plan)."""
    net = _wide_template(65, 1, 2).on(ph.Graph.line(2))
    with pytest.raises(
        ph.ExportError,
        match=r"network 'wide_65_1_2_2': block_plan: vertices \[0, 1\] have \[65, 65\] states; .* at most 64",
    ):
        ph.simulate(net, np.zeros(net.n), [0.0, 1.0], integrator="c_bdf")
