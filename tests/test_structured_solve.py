"""Issue 14: the exact structured Newton solve of a network (minimum-degree block LU on the
graph's pattern) against a dense solve, and the integrators built on it: ROS34PW2 with the
exact Jacobian (order 3 under step halving) and the variable-order BDF (``c_bdf``), both on a
linear chain whose solution is ``expm(A t) x0``; and the same on heterogeneous networks (node
types of 3 and 1 states, edge types of 0, 1 and 2, per-element parameters) against dense
solves with the Jacobian of the unrolled symbolic loop and against CVODES on that loop."""

from __future__ import annotations

import shutil

import networkx as nx
import numpy as np
import pytest
import scipy.integrate
import scipy.linalg
import scipy.sparse.linalg
import sympy as sp

import phsym as ph
from phsym import ExportError
from phsym.models import section_iv
from phsym.models.formation import formation_template

pytestmark = pytest.mark.skipif(
    shutil.which("gcc") is None and shutil.which("cc") is None, reason="no C compiler on this machine"
)

GRAPHS = {
    "line": ph.Graph.line(8),
    "ring": ph.Graph.ring(9),
    "tree": ph.Graph.from_networkx(nx.random_labeled_tree(15, seed=4)),
    "star": ph.Graph.from_networkx(nx.star_graph(12)),
    "random": ph.Graph.from_networkx(nx.connected_watts_strogatz_graph(14, 4, 0.4, seed=5)),
}


@pytest.fixture(scope="module")
def cache(tmp_path_factory):
    return tmp_path_factory.mktemp("phsym-structured")


def _params(net) -> dict[str, float]:
    names = {s.name for s in net.params}
    return {s.name: float(v) for s, v in section_iv.table_values().items() if s.name in names}


@pytest.mark.parametrize("law", ["24", "20"])  # (20) adds node-node blocks (w depends on y)
@pytest.mark.parametrize("graph", list(GRAPHS), ids=list(GRAPHS))
def test_block_lu_solve_equals_dense_solve(law, graph, cache):
    """(I - c J(x)) v = b at random states x and right-hand sides b, c from 1e-3 to 10:
    the structured block LU against numpy's dense solve, to 1e-10 relative."""
    net = formation_template(law).on(GRAPHS[graph])
    lib = ph.load_network(net, cache_dir=cache)
    p = _params(net)
    rng = np.random.default_rng(11)
    for c in (1e-3, 0.1, 10.0):
        x, b = rng.normal(size=net.n) * 0.5, rng.normal(size=net.n)
        J = lib.jacobian(x, p).toarray()
        want = np.linalg.solve(np.eye(net.n) - c * J, b)
        got = lib.newton_solve(x, p, c, b)
        assert np.abs(got - want).max() <= 1e-10 * np.abs(want).max(), (graph, c)
    if graph in ("line", "tree", "star"):
        assert lib.block_plan.fill == 0  # leaves first: no fill on trees


def test_a_1000_leaf_star_has_no_fill_and_solves_exactly(cache):
    """The hub of a star is eliminated last: no fill, and the solve agrees with scipy's sparse
    LU at 1e-10 relative (CVODES' linear solver took ~500 s on a 1,000-star)."""
    net = formation_template().on(ph.Graph.from_networkx(nx.star_graph(1000)))
    lib = ph.load_network(net, cache_dir=cache)
    plan = lib.block_plan
    assert plan.fill == 0 and 0 in plan.order[-3:]  # the hub, node 0, among the last (ties at the end)
    p = _params(net)
    rng = np.random.default_rng(2)
    x, b = rng.normal(size=net.n) * 0.5, rng.normal(size=net.n)
    A = (scipy.sparse.identity(net.n) - 0.05 * lib.jacobian(x, p)).tocsc()
    want = scipy.sparse.linalg.spsolve(A, b)
    got = lib.newton_solve(x, p, 0.05, b)
    assert np.abs(got - want).max() <= 1e-10 * np.abs(want).max()


def test_ring_fill_is_linear_in_n(cache):
    for n in (10, 100, 1000):
        lib = ph.load_network(formation_template().on(ph.Graph.ring(n)), cache_dir=cache)
        assert lib.block_plan.fill <= 2 * n


def _chain():
    """Masses, springs and dampers on a line of 5 (linear: x' = A x, A constant); one stiff
    damper rate (c / m = 200)."""
    q, p, a, yh, yt, z = sp.symbols("q p a yh yt z", real=True)
    m, k, c = sp.symbols("m k c", positive=True)
    node = ph.NodeKernel((q, p), (a,), [p / m, a - c * p / m], [p / m], hamiltonian=p**2 / (2 * m))
    edge = ph.EdgeKernel((z,), (yh,), (yt,), [yh - yt], [-k * z], [k * z], hamiltonian=k * z**2 / 2)
    net = ph.NetworkTemplate("lin_chain", node, edge, (m, k, c)).on(ph.Graph.line(5))
    x0 = np.array([0.3, 1.0, -0.2, 0.0, 0.1, -0.5, 0.0, 0.4, 0.2, 0.0, 0.1, -0.1, 0.05, 0.2])
    return net, x0, {"m": 0.5, "k": 3.0, "c": 100.0}


def _exact(lib, x0, p, t):
    A = lib.jacobian(x0, p).toarray()  # constant: the system is linear
    return scipy.linalg.expm(A * t) @ x0


def _chain_exact(t: np.ndarray, cache) -> tuple:
    """The linear chain of :func:`_chain` and its closed-form states expm(A t) x0 at ``t``."""
    net, x0, p = _chain()
    lib = ph.load_network(net, cache_dir=cache)
    return net, x0, p, np.array([_exact(lib, x0, p, tk) for tk in t])


def test_exact_rosenbrock_is_third_order(cache):
    """Fixed steps of ROS34PW2 with the exact Jacobian: log2(e(h) / e(h/2)) = 3 (+- 0.3)
    against the closed form expm(A t) x0 at t = 1 (the stiff damper rate 200 is resolved
    by L-stability, not by the step)."""
    net, x0, p = _chain()
    lib = ph.load_network(net, cache_dir=cache)
    want = _exact(lib, x0, p, 1.0)
    errs = []
    for n in (20, 40, 80):
        tr, st, stats = lib.integrate_exact(np.linspace(0.0, 1.0, n + 1), x0, p, fixed=True)
        assert st == 0 and stats["steps"] == n and stats["rejected"] == 0
        errs.append(np.abs(tr[-1] - want).max())
    orders = np.log2(np.array(errs[:-1]) / np.array(errs[1:]))
    assert np.all(np.abs(orders - 3.0) < 0.3), (errs, orders)


@pytest.mark.parametrize("integ", ["c_bdf", "c_rosenbrock_exact"])
def test_adaptive_exact_solvers_meet_their_tolerance(integ, cache):
    """Against expm(A t) x0 on the output grid: the error falls with rtol and stays below
    100 rtol (global error of a locally controlled method)."""
    t = np.linspace(0.0, 2.0, 5)
    net, x0, p, want = _chain_exact(t, cache)
    errs = []
    for rtol in (1e-5, 1e-8):
        res = ph.simulate(net, x0, t, params=p, integrator=ph.integrator(integ, rtol=rtol, atol=rtol * 1e-3))
        errs.append(np.abs(res.x - want).max())
        assert errs[-1] < 100 * rtol, errs
    assert errs[1] < errs[0] / 30, errs


@pytest.mark.parametrize("name", ["c_bdf"])
def test_adaptive_c_integrators_interpolate_a_fine_output_grid(name, cache):
    """Dense output: the steps end at the last output time only, the times they pass are
    interpolated by the step's BDF polynomial (the Rosenbrock methods step to each output
    time, see the next tests). 400 output times cost no extra step (stepped to each,
    c_bdf took 1,347 steps at rtol 1e-5 where two output times take about 100), the final
    state is that of the run with two output times to the bit, and every interpolated state is
    within the tolerance test's bound (100 rtol) of the closed form expm(A t) x0, falling with
    rtol."""
    fine = np.linspace(0.0, 2.0, 401)
    net, x0, p, want = _chain_exact(fine, cache)
    errs = []
    for rtol in (1e-5, 1e-8):
        integ = ph.integrator(name, rtol=rtol, atol=rtol * 1e-3, cache_dir=cache)
        two = ph.simulate(net, x0, [0.0, 2.0], params=p, integrator=integ)
        res = ph.simulate(net, x0, fine, params=p, integrator=integ)
        assert res.stats["steps"] == two.stats["steps"], (res.stats, two.stats)
        assert name != "c_bdf" or res.stats["steps"] < fine.size - 1, res.stats
        assert np.array_equal(res.x[-1], two.x[-1])
        errs.append(np.abs(res.x - want).max())
        assert errs[-1] < 100 * rtol, errs
    assert errs[1] < errs[0] / 30, errs


def _scaled_error(run, t, x0, p, want, rtol: float, atol: float) -> float:
    """The largest error of ``run(t, x0, p, rtol, atol)`` against ``want`` in units of
    atol + rtol |x| (the run must succeed)."""
    tr, st, _ = run(t, x0, p, rtol, atol)
    assert st == 0
    return float((np.abs(tr - want) / (atol + rtol * np.abs(want))).max())


def test_c_rosenbrock_meets_its_tolerance_between_steps_on_a_stiff_damper(cache):
    """The chain of :func:`_chain` with c / m = 2e4, 201 output times: every state within
    atol + rtol |x| of the closed form expm(A t) x0 (stepping to each output time: 1.5e-4 of
    it at most at rtol 1e-8). The cubic Hermite interpolant between steps of 0.86 took the end
    slopes f(x), whose stiff rows carry the end states' errors (4.5e-12 in p) times the rate
    2e4, more than the true slope (2.9e-8): interpolated p off by 1.1e-8, 1,080 times atol +
    rtol |x| (review 17)."""
    net, x0, p = _chain()
    p = {**p, "c": 1e4}
    lib = ph.load_network(net, cache_dir=cache)
    t = np.linspace(0.0, 2.0, 201)
    want = np.array([_exact(lib, x0, p, tk) for tk in t])
    scaled = _scaled_error(lib.integrate_adaptive, t, x0, p, want, 1e-8, 1e-11)
    assert scaled < 1.0, scaled


def test_c_rosenbrock_exact_meets_its_tolerance_between_steps_on_a_stiff_nonlinear_ring(cache):
    """Masses with a cubic restoring force and a damper (c / m = 2e3) and hardening springs on
    a ring of 6, 601 output times, against Radau at rtol 1e-12: stepping to each output time,
    c_rosenbrock_exact at rtol 1e-5 stays within 10 (atol + rtol |x|) (1.6 measured). The
    cubic Hermite interpolant over steps of 1.3 reached 308 there (its step ends 16, review 17)."""
    q, p_, a, yh, yt, z = sp.symbols("q p a yh yt z", real=True)
    m, k, c, k3 = sp.symbols("m k c k3", positive=True)
    node = ph.NodeKernel(
        (q, p_), (a,), [p_ / m, a - c * p_ / m - q**3], [p_ / m], hamiltonian=p_**2 / (2 * m) + q**4 / 4
    )
    edge = ph.EdgeKernel(
        (z,), (yh,), (yt,), [yh - yt], [-k * z - k3 * z**3], [k * z + k3 * z**3],
        hamiltonian=k * z**2 / 2 + k3 * z**4 / 4,
    )  # fmt: skip
    net = ph.NetworkTemplate("nl_chain", node, edge, (m, k, c, k3)).on(ph.Graph.ring(6))
    lib = ph.load_network(net, cache_dir=cache)
    x0 = np.random.default_rng(3).normal(size=net.n)
    pv = {"m": 0.5, "k": 3.0, "c": 1e3, "k3": 2.0}
    t = np.linspace(0.0, 3.0, 601)
    ref = scipy.integrate.solve_ivp(
        lambda _, x: lib.rhs(x, pv), (0.0, 3.0), x0, method="Radau", t_eval=t, rtol=1e-12, atol=1e-14,
        jac=lambda _, x: lib.jacobian(x, pv).toarray(),
    ).y.T  # fmt: skip
    scaled = _scaled_error(lib.integrate_exact, t, x0, pv, ref, 1e-5, 1e-8)
    assert scaled < 10.0, scaled


def test_c_bdf_on_the_triangle_matches_cvodes(cache):
    """Section IV triangle, 20 s (law (24)): c_bdf against CVODES at rtol 1e-12."""
    sc = section_iv.scenario("triangle")
    net = formation_template().on(ph.Graph.ring(3))
    names = [s.name for s in sc.system.states]
    x0 = np.array(sc.x0)[[names.index(n) for n in net.state_names]]
    p = _params(net)
    ref = ph.simulate(net, x0, [0.0, 20.0], params=p, integrator=ph.Cvodes(rtol=1e-12, atol=1e-14)).x[-1]
    res = ph.simulate(net, x0, [0.0, 10.0, 20.0], params=p, integrator=ph.CBDF(1e-7, 1e-10, cache))
    assert np.abs(res.x[-1] - ref).max() < 50 * 1e-7
    assert res.stats["jacobians"] >= 1 and res.stats["factorisations"] < res.stats["steps"]


def test_c_bdf_takes_a_fresh_jacobian_with_each_factorisation(cache):
    """The CBDF policy: every factorisation (none after a Newton failure here) takes the
    Jacobian at the step's prediction, so the Newton iteration converges in about one
    iteration a step on the Section IV triangle (with one Jacobian for the whole run it took
    about 1.2 on the ring); the RHS count includes the initial step's two."""
    sc = section_iv.scenario("triangle")
    net = formation_template().on(ph.Graph.ring(3))
    names = [s.name for s in sc.system.states]
    x0 = np.array(sc.x0)[[names.index(n) for n in net.state_names]]
    st = ph.simulate(net, x0, [0.0, 20.0], params=_params(net), integrator=ph.CBDF(1e-6, 1e-9, cache)).stats
    assert st["newton_failures"] == 0
    assert st["jacobians"] == st["factorisations"] > 5
    assert st["rhs"] - 2 < 1.1 * st["steps"], st


def test_strategy_errors_name_the_offender():
    with pytest.raises(ph.IntegratorError, match="c_bdf: available for graph-templated networks"):
        sc = section_iv.scenario("line")
        ph.simulate(sc.system, sc.x0, [0, 1], params=sc.params, integrator="c_bdf")
    with pytest.raises(ph.IntegratorError, match=r"c_rosenbrock: jacobian='dense', expected"):
        ph.CRosenbrock(jacobian="dense")
    with pytest.raises(ph.IntegratorError, match=r"c_rosenbrock: jac_reuse=0, expected a positive integer"):
        ph.CRosenbrock(jac_reuse=0)
    net, x0, p = _chain()
    with pytest.raises(ph.IntegratorError, match=r"c_bdf: rtol and atol must be positive"):
        ph.simulate(net, x0, [0, 1], params=p, integrator=ph.CBDF(rtol=0.0))


def test_block_plan_errors_name_the_offender():
    from phsym._blockplan import block_plan

    one = np.array([0])
    with pytest.raises(ValueError, match=r"vertices \[1\] have \[65\] states; .* at most 64"):
        block_plan(np.array([2, 65]), np.array([0, 2]), np.array([1, 0]), one, one)
    with pytest.raises(ValueError, match=r"block_plan: pattern entries outside the 3 states"):
        block_plan(np.array([1, 2]), np.array([0, 1]), np.array([1, 0]), np.array([3]), np.array([0]))
    with pytest.raises(ValueError, match=r"block_plan: pattern entries in states that no vertex owns"):
        block_plan(np.array([1, 1]), np.array([0, 2]), np.array([1, 0]), np.array([1]), np.array([0]))


# ---------------------------------------------------------------------- heterogeneous networks


def _mixed_template() -> ph.NetworkTemplate:
    """Two node types with different state counts -- a three-state cart (position, momentum, a
    lagging internal state; nonlinear restoring force) and a one-state light node -- and three
    edge types: a stateless damper (node-node Jacobian blocks), a one-state hardening spring
    and a two-state spring-damper link. Masses per node, stiffnesses per edge."""
    q, p, s, r, a, yh, yt, z, v = sp.symbols("q p s r a yh yt z v", real=True)
    m, c, k = sp.symbols("m c k", positive=True)
    d, k3, b = sp.symbols("d k3 b", positive=True)
    cart = ph.NodeKernel(
        (q, p, s),
        (a,),
        [p / m, a - sp.sin(q) - d * p / m + s, p / m - s - s**3],
        [p / m],
        hamiltonian=p**2 / (2 * m) + 1 - sp.cos(q) + s**2 / 2,
    )
    light = ph.NodeKernel((r,), (a,), [a - d * r / c], [r / c], hamiltonian=r**2 / (2 * c))
    damper = ph.EdgeKernel((), (yh,), (yt,), [], [-b * (yh - yt)], [b * (yh - yt)])
    spring = ph.EdgeKernel(
        (z,),
        (yh,),
        (yt,),
        [yh - yt],
        [-k * z - k3 * z**3],
        [k * z + k3 * z**3],
        hamiltonian=k * z**2 / 2 + k3 * z**4 / 4,
    )
    link = ph.EdgeKernel(
        (z, v),
        (yh,),
        (yt,),
        [yh - yt - v, k * z - b * v],
        [-k * z],
        [k * z],
        hamiltonian=k * z**2 / 2 + v**2 / 2,
    )
    return ph.NetworkTemplate(
        "mixed_solve",
        {"cart": cart, "light": light},
        {"damper": damper, "spring": spring, "link": link},
        (m, c, k, d, k3, b),
        shared=(d, k3, b),
    )


def _mixed(graph: ph.Graph) -> tuple[ph.Network, dict]:
    """The mixed template on ``graph``: carts except on nodes 1, 4, 7, ... (light), edges
    damper, spring, link in turn; one mass per node, one stiffness per edge."""
    net = _mixed_template().on(
        graph, node_type=lambda i: "light" if i % 3 == 1 else "cart", edge_type=lambda j: j % 3
    )
    N, M = graph.n_nodes, graph.n_edges
    vals = {
        "m": np.linspace(0.5, 2.0, N),
        "c": np.linspace(0.3, 1.2, N),
        "k": np.linspace(1.0, 6.0, M),
        "d": 0.7,
        "k3": 0.4,
        "b": 2.5,
    }
    return net, vals


MIXED_GRAPHS = {
    "line": ph.Graph.line(7),
    "ring": ph.Graph.ring(8),
    "tree": ph.Graph.from_networkx(nx.random_labeled_tree(11, seed=3)),
    "star": ph.Graph.from_networkx(nx.star_graph(9)),
    "random": ph.Graph.from_networkx(nx.connected_watts_strogatz_graph(10, 4, 0.4, seed=7)),
}


def test_heterogeneous_vertex_layout_follows_the_element_types(cache):
    """Each node and edge is one block of its type's state count at its offset in x; the
    stateless dampers take no part in the plan."""
    net, _ = _mixed(ph.Graph.line(4))
    lib = ph.load_network(net, cache_dir=cache)
    dims, offs, kinds = lib.vertex_layout()
    sizes_n = [(3, 1)[t] for t in net.node_type]
    sizes_e = [(0, 1, 2)[t] for t in net.edge_type]
    assert dims.tolist() == sizes_n + sizes_e
    on, oe = net.offsets
    assert offs.tolist() == [*on.tolist(), *oe.tolist()]
    assert kinds.tolist() == [1] * 4 + [0] * 3
    plan = lib.block_plan
    assert sorted(plan.order.tolist()) == [v for v in range(7) if dims[v] > 0]
    assert int(plan.dim.sum()) == net.n and sorted(set(plan.dim.tolist())) == [1, 2, 3]


@pytest.mark.parametrize("graph", list(MIXED_GRAPHS), ids=list(MIXED_GRAPHS))
def test_heterogeneous_block_lu_solve_equals_dense_solve(graph, cache):
    """Two node types (3 and 1 states), three edge types (0, 1 and 2 states), parameters per
    node and per edge: (I - c J(x)) v = b by the structured block LU against numpy's dense
    solve with J from the unrolled symbolic loop (built by substitution, independently of
    the C), to 1e-10 relative, for c from 1e-3 to 10."""
    net, vals = _mixed(MIXED_GRAPHS[graph])
    assert len(set(net.node_type)) == 2 and len(set(net.edge_type)) == 3
    lib = ph.load_network(net, cache_dir=cache)
    vf = net.vector_field()
    jac = sp.lambdify([list(vf.states), list(vf.params)], vf.field.jacobian(vf.states), "numpy")
    pv = net.param_vector(vals)
    rng = np.random.default_rng(17)
    for c in (1e-3, 0.1, 10.0):
        x, b = rng.normal(size=net.n) * 0.5, rng.normal(size=net.n)
        J = np.asarray(jac(x, pv), dtype=float)
        assert np.abs(lib.jacobian(x, pv).toarray() - J).max() <= 1e-12 * np.abs(J).max()
        want = np.linalg.solve(np.eye(net.n) - c * J, b)
        got = lib.newton_solve(x, pv, c, b)
        assert np.abs(got - want).max() <= 1e-10 * np.abs(want).max(), (graph, c)
    if graph in ("line", "tree", "star"):
        assert lib.block_plan.fill == 0


def test_a_plan_of_other_element_types_is_refused(cache):
    """The C checks that the plan fits the network's element types (its Jacobian entries and
    blocks): a plan made for another typing of the same graph gives a bad-argument status,
    not a wrong solve."""
    g = ph.Graph.ring(6)
    t = _mixed_template()
    a = ph.load_network(t.on(g, node_type=[0, 1, 0, 1, 0, 1], edge_type=[1] * 6), cache_dir=cache)
    b = ph.load_network(t.on(g, node_type=[1, 0, 1, 0, 1, 0], edge_type=[1] * 6), cache_dir=cache)
    assert a.library == b.library and a.block_plan.dest.size == b.block_plan.dest.size
    assert a.block_plan.soff.tolist() != b.block_plan.soff.tolist() or a.block_plan.dim.tolist() != (
        b.block_plan.dim.tolist()
    )
    _, vals = _mixed(g)
    x0 = np.full(b.network.n, 0.1)
    assert b.integrate_bdf([0.0, 0.1], x0, vals)[1] == 0
    b.__dict__["block_plan"], b.__dict__["_cplan"] = a.block_plan, a._cplan  # a's plan on b
    traj, st, _ = b.integrate_bdf([0.0, 0.1], x0, vals)
    assert st == 4 and "bad argument" in b.status_message(st)
    assert b.integrate_exact([0.0, 0.1], x0, vals)[1] == 4


@pytest.mark.parametrize("integ", ["c_bdf", "c_rosenbrock_exact"])
def test_heterogeneous_exact_solvers_match_cvodes(integ, cache):
    """The mixed network on a ring with chords (per-element masses and stiffnesses): c_bdf
    and c_rosenbrock_exact against CVODES at rtol 1e-12 on the unrolled symbolic loop."""
    g = ph.Graph.from_networkx(nx.connected_watts_strogatz_graph(12, 4, 0.3, seed=2))
    net, vals = _mixed(g)
    x0 = np.random.default_rng(4).normal(size=net.n) * 0.4
    t = np.linspace(0.0, 4.0, 5)
    vf = net.vector_field()
    pv = net.param_vector(vals)
    ref = ph.simulate(vf, x0, t, params=list(pv), integrator=ph.Cvodes(rtol=1e-12, atol=1e-14))
    run = ph.simulate(net, x0, t, params=vals, integrator=ph.integrator(integ, rtol=1e-8, atol=1e-10))
    assert np.abs(run.x - ref.x).max() < 100 * 1e-8, np.abs(run.x - ref.x).max()
    assert run.stats["jacobians"] >= 1 and run.stats["factorisations"] < run.stats["rhs"]


def test_structured_solve_is_clean_under_ubsan(tmp_path):
    """The block factor/solve, c_bdf and c_rosenbrock_exact of the heterogeneous network built
    with -fsanitize=undefined (no recovery: a finding aborts), in a subprocess, agree with the
    unsanitised build to 1e-12. (AddressSanitizer cannot be preloaded under CasADi's
    RTLD_DEEPBIND.)"""
    import subprocess
    import sys
    import textwrap
    from pathlib import Path

    if shutil.which("gcc") is None:
        pytest.skip("gcc is needed for the sanitizer")
    script = textwrap.dedent(
        f"""
        import sys
        sys.path.insert(0, {str(Path(__file__).parent)!r})
        import networkx as nx
        import numpy as np
        import phsym as ph
        from phsym.build import STRICT_FLAGS
        from test_structured_solve import _mixed

        net, vals = _mixed(ph.Graph.from_networkx(nx.connected_watts_strogatz_graph(12, 4, 0.3, seed=2)))
        san = (*STRICT_FLAGS, "-O1", "-g", "-fsanitize=undefined", "-fno-sanitize-recover=all")
        x = np.random.default_rng(1).normal(size=net.n) * 0.4
        out = []
        for flags in (san, None):
            lib = ph.load_network(net, flags=flags, cache_dir={str(tmp_path)!r})
            v = lib.newton_solve(x, vals, 0.1, np.ones(net.n))
            bdf, st1, _ = lib.integrate_bdf([0.0, 1.0, 2.0], x, vals, 1e-8, 1e-10)
            ros, st2, _ = lib.integrate_exact([0.0, 1.0], x, vals, 1e-8, 1e-10, 3)
            assert st1 == 0 and st2 == 0, (st1, st2)
            out.append(np.concatenate([v, bdf[-1], ros[-1]]))
        assert np.abs(out[0] - out[1]).max() <= 1e-12 * np.abs(out[1]).max()
        print("clean")
        """
    )
    proc = subprocess.run([sys.executable, "-c", script], capture_output=True, text=True, timeout=600)
    assert proc.returncode == 0 and "runtime error" not in proc.stderr, proc.stderr[-3000:]
    assert proc.stdout.strip().endswith("clean")


def test_a_plan_is_shared_read_only(cache):
    """Equal networks share one plan (the cache); its arrays cannot be written."""
    net, _ = _mixed(ph.Graph.ring(5))
    a = ph.load_network(net, cache_dir=cache).block_plan
    b = ph.load_network(_mixed(ph.Graph.ring(5))[0], cache_dir=cache).block_plan
    assert a is b
    with pytest.raises(ValueError, match="read-only"):
        a.dest[0] = 0


def test_simulation_flags_give_the_bits_of_strict_flags(cache):
    """The network libraries are built with ph.SIMULATION_FLAGS (-O3); C99 without fast-math
    keeps IEEE semantics, so c_bdf and the block solve give the same bits as at -O2
    (ph.STRICT_FLAGS) on the paper's ring."""
    net = formation_template().on(ph.Graph.ring(12))
    p = _params(net)
    x = np.random.default_rng(3).normal(size=net.n) * 0.3
    out = []
    for flags in (ph.STRICT_FLAGS, None):
        lib = ph.load_network(net, flags=flags, cache_dir=cache)
        v = lib.newton_solve(x, p, 0.05, np.ones(net.n))
        traj, st, _ = lib.integrate_bdf([0.0, 0.5, 1.0], x, p, 1e-7, 1e-10)
        assert st == 0
        out.append(np.concatenate([v, traj.ravel()]))
    assert np.array_equal(out[0], out[1])
    assert ph.SIMULATION_FLAGS == tuple(f if f != "-O2" else "-O3" for f in ph.STRICT_FLAGS)


def test_the_solve_multiplies_by_the_nonzero_boxes_only(cache):
    """block_factor records, per off-diagonal block, the bounding box of its nonzeros (4 bytes
    after the factor values) and packs the factor values in the solve's order: per position
    its inverse diagonal block, then per later neighbour the box of (neighbour, k) and the box
    of X(k, neighbour) = inv(D_k) A(k, neighbour). On the formation ring most boxes are smaller
    than their blocks (the q rows of the velocity-free law do not depend on the coupling).
    Unpacked, with zeros outside the boxes, the block factors multiply back to I - c J in the
    elimination order: a box that left out a nonzero would show here (and in
    test_block_lu_solve_equals_dense_solve). The ring's plan is split in two parts and a
    separator, each packed from the start of its own region (the boxes follow the side
    region and the deferred offsets)."""
    import ctypes

    net = formation_template().on(ph.Graph.ring(9))
    lib = ph.load_network(net, cache_dir=cache)
    p = _params(net)
    P = lib.block_plan
    x = np.random.default_rng(5).normal(size=net.n) * 0.5
    r, cols = lib.jacobian_pattern
    jac = np.zeros(r.size)
    assert (
        lib._fn["jac_values"](*lib._g(), lib._p(lib._x(x)), lib._p(lib._pv(p)), lib._p(jac), lib._work) == 0
    )
    c = 0.1
    lu, piv = np.zeros(P.nvals), np.zeros(net.n, dtype=np.intc)
    ip = ctypes.POINTER(ctypes.c_int)
    assert (
        lib._fn["block_factor"](ctypes.byref(lib._cplan), lib._p(jac), c, lib._p(lu), piv.ctypes.data_as(ip))
        == 0
    )
    nv = P.dim.size
    assert 0 < P.p1 < P.p2 < nv and P.nside > 0 and P.dq.size > 0  # the split is exercised
    box = lu[P.nfac + P.nside + P.dq.size :].view(np.uint8)
    start = np.concatenate(([0], np.cumsum(P.dim)))  # the states of position k, in order
    Lt = np.zeros((net.n, net.n))  # block lower: D_k on the diagonal, (j, k) below
    Ut = np.eye(net.n)  # unit block upper: X(k, j)
    at, smaller = 0, 0

    def unpack(m, n, bx):
        nonlocal at
        r0, nr, c0, nc = (int(b) for b in bx)
        A = np.zeros((m, n))
        A[r0 : r0 + nr, c0 : c0 + nc] = lu[at : at + nr * nc].reshape(nc, nr).T
        at += nr * nc
        if nr:  # the box is tight: its border rows and columns hold a nonzero
            sub = A[r0 : r0 + nr, c0 : c0 + nc]
            assert sub[0].any() and sub[-1].any() and sub[:, 0].any() and sub[:, -1].any()
        return A, nr * nc < m * n

    for k in range(nv):
        if k in (P.p1, P.p2):  # a part packs from the start of its region
            assert at <= P.doff[k]
            at = int(P.doff[k])
        d = int(P.dim[k])
        sk = slice(start[k], start[k] + d)
        Lt[sk, sk] = np.linalg.inv(lu[at : at + d * d].reshape(d, d).T)
        at += d * d
        for q in range(int(P.nptr[k]), int(P.nptr[k + 1])):
            j = int(P.npos[q])
            dj = int(P.dim[j])
            sj = slice(start[j], start[j] + dj)
            Lt[sj, sk], s1 = unpack(dj, d, box[4 * (nv + 2 * q) : 4 * (nv + 2 * q) + 4])
            Ut[sk, sj], s2 = unpack(d, dj, box[4 * (nv + 2 * q + 1) : 4 * (nv + 2 * q + 2)])
            smaller += s1 + s2
    assert at <= P.nfac
    assert smaller >= nv  # most of the ring's off-diagonal blocks have a smaller box
    perm = np.concatenate([np.arange(P.soff[k], P.soff[k] + P.dim[k]) for k in range(nv)])
    Jd = np.zeros((net.n, net.n))
    np.add.at(Jd, (r, cols), jac)
    M = (np.eye(net.n) - c * Jd)[np.ix_(perm, perm)]
    assert np.abs(Lt @ Ut - M).max() <= 1e-12 * max(1.0, np.abs(M).max())


def test_the_plan_does_not_assume_the_pattern_comes_block_by_block(cache):
    """block_plan finds the block pair of each entry from runs of equal pairs (the C pattern
    comes block by block); entries in any order give the same plan, each entry's place moved
    with it."""
    from phsym._blockplan import block_plan

    lib = ph.load_network(formation_template().on(ph.Graph.ring(7)), cache_dir=cache)
    dims, offs, kinds = lib.vertex_layout()
    r, c = lib.jacobian_pattern
    p1 = block_plan(dims, offs, kinds, r, c)
    perm = np.random.default_rng(0).permutation(r.size)
    p2 = block_plan(dims, offs, kinds, r[perm], c[perm])
    assert np.array_equal(p2.dest, p1.dest[perm])
    assert (p1.nvals, p1.nfac, p1.fill) == (p2.nvals, p2.nfac, p2.fill)
    assert np.array_equal(p1.order, p2.order) and np.array_equal(p1.ut, p2.ut)


@pytest.mark.parametrize(
    "tamper",
    ["nfac-1", "dest", "loff", "uoff", "ut", "npos", "doff", "swapped"],
)
def test_a_plan_whose_blocks_leave_the_factor_values_is_refused(tamper, cache):
    """plan_fits, at the start of every integrator of the structured solve, checks that every
    block the factorisation and the solve touch lies inside the factor values, that neighbours
    come later and that updates name neighbours of their pivot: an inconsistent plan (made by
    hand or changed in place) is refused with BAD_ARGUMENT before any write, not followed out
    of the buffers; newton_solve, which calls block_factor and block_solve itself, checks it
    with <pre>_plan_check first."""
    import dataclasses

    net = formation_template().on(ph.Graph.ring(5))
    lib = ph.load_network(net, cache_dir=cache)
    p, P = _params(net), lib.block_plan
    x = np.random.default_rng(2).normal(size=net.n) * 0.3
    traj, st, _ = lib.integrate_bdf([0.0, 0.1], x, p)
    assert st == 0

    def bumped(name, amount):
        a = np.array(getattr(P, name))
        a[-1] += amount
        return a

    change = {
        "nfac-1": {"nfac": P.nfac - 1},
        "dest": {"dest": bumped("dest", P.nfac)},
        "loff": {"loff": bumped("loff", P.nfac)},
        "uoff": {"uoff": bumped("uoff", P.nfac)},
        "ut": {"ut": bumped("ut", P.nfac)},
        "npos": {"npos": bumped("npos", -P.npos[-1])},  # a neighbour at position 0: not later
        "doff": {"doff": bumped("doff", P.nfac)},
        # inside the factor values, but two blocks swapped: the packing in place needs them end
        # to end in the solve's order
        "swapped": {"loff": np.array(P.uoff), "uoff": np.array(P.loff)},
    }[tamper]
    bad = dataclasses.replace(P, **change)
    lib.__dict__["block_plan"] = bad  # the cached plan replaced behind the binding's back
    lib.__dict__.pop("_cplan", None)
    traj, st, _ = lib.integrate_bdf([0.0, 0.1], x, p)
    assert st == 4, tamper  # BAD_ARGUMENT
    _, st2, _ = lib.integrate_exact([0.0, 0.1], x, p)
    assert st2 == 4, tamper
    # block_factor and block_solve trust their plan: newton_solve checks it first (<pre>_plan_check)
    with pytest.raises(ExportError, match="block plan does not fit"):
        lib.newton_solve(x, p, 0.05, np.ones(net.n))
