"""Graph-templated export (issue 4 item 2): one kernel per node and edge type, topology at
run time. References: the unrolled true closed loop of phsym.models.paper.formation_truth on graphs of
several edges (laws written in each robot's measurements). The formation template takes its
per-robot and per-edge formulas from formation_truth on two robots and one edge, so the equality
checks the templating (graph, signs, sums over incident edges), not an independent law."""

from __future__ import annotations

import shutil

import numpy as np
import pytest
import sympy as sp

import phsym as ph
from phsym.models import paper, section_iv
from phsym.models.formation import formation_template

needs_cc = pytest.mark.skipif(
    shutil.which("gcc") is None and shutil.which("cc") is None, reason="no C compiler on this machine"
)

# a cyclic graph that is neither a tree nor a ring: a star with one chord
STAR_CHORD = ph.Graph(4, head=(1, 2, 3, 3), tail=(0, 0, 0, 2))


def _params(rng=None, net=None) -> dict[str, float]:
    """Section IV values (randomly scaled with ``rng``), restricted to ``net``'s parameters."""
    vals = {s.name: float(v) for s, v in section_iv.table_values().items()}
    if net is not None:
        vals = {k: v for k, v in vals.items() if k in {s.name for s in net.params}}
    if rng is not None:
        vals = {k: v * rng.uniform(0.7, 1.4) for k, v in vals.items()}
    return vals


@pytest.fixture(scope="module")
def cache(tmp_path_factory):
    return tmp_path_factory.mktemp("phsym-net-cache")


def _random_state(net: ph.Network, rng) -> np.ndarray:
    return rng.normal(size=net.n) * 0.5


@pytest.mark.parametrize("law", ["24", "20"])
@pytest.mark.parametrize(
    "graph", [ph.Graph.line(3), ph.Graph.ring(3), STAR_CHORD], ids=["line", "ring", "star"]
)
def test_assembled_template_equals_formation_truth(law, graph):
    """The unrolled template is the closed loop of (12) + (19) + (23)/(24) computed from the
    measurements (paper eqs. (20), (24)): equal at 40 random states to 1e-12 relative."""
    net = formation_template(law).on(graph)
    vf = net.assemble()
    if graph is STAR_CHORD:
        with pytest.warns(ph.PHSymWarning, match="has a cycle but is not a ring"):
            truth = paper.formation_truth(graph.incidence(), law)
    else:
        truth = paper.formation_truth(graph.incidence(), law)
    syms = {s.name: s for s in truth.states}
    ref_field = truth.field_in([syms[n] for n in net.state_names])
    pnames = [s.name for s in net.params]
    tparams = {s.name: s for s in truth.params}
    assert set(tparams) <= set(pnames)
    f_t = sp.lambdify([list(vf.states), list(vf.params)], vf.field, "numpy")
    tp = [sp.Symbol(n, real=True) for n in pnames]
    f_r = sp.lambdify(
        [[syms[n] for n in net.state_names], [tparams.get(n, t) for n, t in zip(pnames, tp, strict=True)]],
        ref_field,
        "numpy",
    )
    rng = np.random.default_rng(7)
    for _ in range(40):
        x = _random_state(net, rng)
        p = net.param_vector(_params(rng, net))
        a = np.asarray(f_t(x, p), dtype=float).ravel()
        b = np.asarray(f_r(x, p), dtype=float).ravel()
        assert np.abs(a - b).max() <= 1e-12 * max(1.0, np.abs(b).max())


@needs_cc
@pytest.mark.parametrize("law", ["24", "20"])
def test_c_casadi_map_and_sympy_agree(law, cache):
    """RHS, H and the sparse Jacobian of the generated C (loops over the run-time edge list)
    against the CasADi map export and the unrolled sympy model, 1e-12 relative."""
    net = formation_template(law).on(STAR_CHORD)
    vf = net.assemble()
    ref = ph.to_casadi(vf)
    cas = ph.network_casadi(net)
    lib = ph.load_network(net, cache_dir=cache)
    f_np = sp.lambdify([list(vf.states), list(vf.params)], vf.field, "numpy")
    rng = np.random.default_rng(11)
    for _ in range(30):
        x = _random_state(net, rng)
        pd = _params(rng, net)
        p = net.param_vector(pd)
        want = np.asarray(f_np(x, p), dtype=float).ravel()
        sc = max(1.0, np.abs(want).max())
        assert np.abs(lib.rhs(x, pd) - want).max() <= 1e-12 * sc
        assert np.abs(np.array(cas.f(x, [], p)).ravel() - want).max() <= 1e-12 * sc
        J = np.array(ref.jac_f(x, [], p))
        assert np.abs(lib.jacobian(x, pd).toarray() - J).max() <= 1e-12 * max(1.0, np.abs(J).max())
        h = float(ref.H(x, p))
        assert abs(lib.hamiltonian(x, pd) - h) <= 1e-12 * max(1.0, abs(h))
        assert abs(float(cas.H(x, p)) - h) <= 1e-12 * max(1.0, abs(h))


@needs_cc
def test_same_kernels_for_3_and_300_robots(cache, tmp_path):
    """A ring of 300 whose states repeat those of a ring of 3 with period 3 sees, robot by
    robot and edge by edge, exactly the neighbourhood of the ring of 3: identical results
    (bit for bit) from one compiled library, and the generated files do not depend on N."""
    t = formation_template()
    small, big = t.on(ph.Graph.ring(3)), t.on(ph.Graph.ring(300))
    a, b = ph.load_network(small, cache_dir=cache), ph.load_network(big, cache_dir=cache)
    assert a.library == b.library
    rng = np.random.default_rng(3)
    x3 = _random_state(small, rng)
    nodes, edges = x3[:15].reshape(3, 5), x3[15:].reshape(3, 4)
    x300 = np.concatenate([np.tile(nodes, (100, 1)).ravel(), np.tile(edges, (100, 1)).ravel()])
    p = _params()
    f3, f300 = a.rhs(x3, p), b.rhs(x300, p)
    want = np.concatenate(
        [np.tile(f3[:15].reshape(3, 5), (100, 1)).ravel(), np.tile(f3[15:].reshape(3, 4), (100, 1)).ravel()]
    )
    assert np.array_equal(f300, want)
    assert b.hamiltonian(x300, p) == pytest.approx(100 * a.hamiltonian(x3, p), rel=1e-13)
    tr3, st3, _, it3 = a.simulate("implicit", 1e-3, 200, 200, x3, p)
    tr300, st300, _, it300 = b.simulate("implicit", 1e-3, 200, 200, x300, p)
    assert st3 == st300 == 0 and it3 == it300
    end = tr3[-1]
    tiled = np.concatenate(
        [np.tile(end[:15].reshape(3, 5), (100, 1)).ravel(), np.tile(end[15:].reshape(3, 4), (100, 1)).ravel()]
    )
    assert np.array_equal(tr300[-1], tiled)
    g1 = ph.generate_network_c(t, tmp_path / "one")
    g2 = ph.generate_network_c(t, tmp_path / "two")
    for f1, f2 in zip(g1.sources, g2.sources, strict=True):
        assert f1.read_bytes() == f2.read_bytes()


def _triangle_start():
    sc = section_iv.scenario("triangle")
    net = formation_template().on(ph.Graph.ring(3))
    names = [s.name for s in sc.system.states]
    x0 = np.array(sc.x0)[[names.index(n) for n in net.state_names]]
    return net, x0, _params()


@needs_cc
@pytest.mark.parametrize(
    ("method", "order", "dts", "tol"),
    [
        ("rk4", 4, (5e-4, 2.5e-4), 0.6),
        ("implicit", 3, (0.01, 0.005), 0.2),
        ("rosenbrock", 3, (0.005, 0.0025), 0.35),
    ],
)
def test_network_integrators_converge_at_their_order(method, order, dts, tol, cache):
    """Observed order log2(e(dt) / e(dt/2)) against CVODES at rtol 1e-13 over 1 s (Section IV
    triangle). The stiff rotation mode (~ -2064 1/s) keeps RK4 (stable to dt ~ 1.3e-3)
    pre-asymptotic, hence its wider band (measured 4.55; SDIRK3 3.02). ROS34PW2 uses the block
    lower-triangular W, not the exact Jacobian (measured 2.76)."""
    net, x0, p = _triangle_start()
    lib = ph.load_network(net, cache_dir=cache)
    ref = ph.simulate(net, x0, [0.0, 1.0], params=p, integrator=ph.Cvodes(rtol=1e-13, atol=1e-15)).x[-1]
    errs = []
    for dt in dts:
        tr, st, done, _ = lib.simulate(method, dt, round(1.0 / dt), round(1.0 / dt), x0, p)
        assert st == 0
        errs.append(np.abs(tr[-1] - ref).max())
    assert abs(np.log2(errs[0] / errs[1]) - order) < tol, errs


@needs_cc
def test_network_simulation_matches_unrolled_scenario(cache):
    """60 s of the Section IV triangle: the templated network (CVODES on the CasADi map
    export, and the C SDIRK3 at dt = 1e-3) against the unrolled scenario under CVODES."""
    net, x0, p = _triangle_start()
    t = np.linspace(0, 60, 7)
    ref = section_iv.simulate("triangle", t_final=60.0, dt_out=10.0)
    names = [s.name for s in ref.system.states]
    want = ref.x[-1][[names.index(n) for n in net.state_names]]
    for integ in (ph.Cvodes(rtol=1e-10, atol=1e-12), ph.CFixedStep("implicit", 1e-3, cache_dir=cache)):
        res = ph.simulate(net, x0, t, params=p, integrator=integ)
        assert np.abs(res.x[-1] - want).max() < 1e-6, integ
        assert res.state("zbar_y_1")[-1] == pytest.approx(-0.0347, abs=1e-4)
        assert np.all(np.isfinite(res.H))


def test_template_errors_name_the_offender():
    q, p, a, yh, yt, z = sp.symbols("q p a yh yt z", real=True)
    m, k = sp.symbols("m k", positive=True)
    node = ph.NodeKernel((q, p), (a,), [p / m, a], [p / m])
    edge = ph.EdgeKernel((z,), (yh,), (yt,), [yh - yt], [-k * z], [k * z])
    ph.NetworkTemplate("ok", node, edge, (m, k))
    with pytest.raises(ph.ModelError, match=r"node.output \(no feed-through from node.coupling\)"):
        ph.NetworkTemplate("ft", ph.NodeKernel((q, p), (a,), [p / m, a], [p / m + a]), edge, (m, k))
    with pytest.raises(ph.ModelError, match=r"edge.field: symbols k are not allowed"):
        ph.NetworkTemplate("free", node, ph.EdgeKernel((z,), (yh,), (yt,), [k * yh], [z], [z]), (m,))
    with pytest.raises(ph.ModelError, match=r"edge.to_head: expected \(1, 1\)"):
        ph.NetworkTemplate("dim", node, ph.EdgeKernel((z,), (yh,), (yt,), [yh], [z, z], [z]), (m, k))
    with pytest.raises(ph.ModelError, match=r"node.output has 1 entries but edge.head has 2"):
        ph.NetworkTemplate("ports", node, ph.EdgeKernel((z,), (yh, q), (yt,), [yh], [z], [z]), (m, k))
    with pytest.raises(ph.ModelError, match=r"symbols \['q'\] are declared twice"):
        ph.NetworkTemplate("dup", node, ph.EdgeKernel((q,), (yh,), (yt,), [yh], [q], [q]), (m, k))
    with pytest.raises(ph.GraphError, match=r"edge 2 \(tail 1, head 1\): is a self-loop"):
        ph.Graph(3, head=(1, 1), tail=(0, 1))
    with pytest.raises(ph.GraphError, match=r"edge 1 \(tail 0, head 5\): node indices must lie in 0..2"):
        ph.Graph(3, head=(5,), tail=(0,))
    net = ph.NetworkTemplate("ok", node, edge, (m, k)).on(ph.Graph.line(3))
    with pytest.raises(ph.ExportError, match=r"params: unknown \['c'\], missing \['k'\]"):
        net.param_vector({"m": 1, "c": 2})
    with pytest.raises(ph.ExportError, match=r"params: values of \['k'\] are not finite"):
        net.param_vector({"m": 1, "k": float("nan")})


def test_graph_constructors_match_incidence_conventions():
    for n in (3, 5):
        assert ph.Graph.ring(n).incidence() == ph.ring_incidence(n)
        assert ph.Graph.line(n).incidence() == ph.line_incidence(n)
        assert ph.Graph.from_incidence(ph.ring_incidence(n)) == ph.Graph.ring(n)


@needs_cc
def test_adaptive_rosenbrock_meets_its_tolerance(cache):
    """c_rosenbrock (adaptive ROS34PW2) on the Section IV triangle over 20 s: the final error
    against CVODES at rtol 1e-12 falls with the tolerance and stays below 50 rtol."""
    net, x0, p = _triangle_start()
    ref = ph.simulate(net, x0, [0.0, 20.0], params=p, integrator=ph.Cvodes(rtol=1e-12, atol=1e-14)).x[-1]
    errs = []
    for rtol in (1e-5, 1e-7):
        res = ph.simulate(
            net, x0, [0.0, 10.0, 20.0], params=p, integrator=ph.CRosenbrock(rtol, rtol * 1e-3, cache)
        )
        errs.append(np.abs(res.x[-1] - ref).max())
        assert errs[-1] < 50 * rtol
        assert res.stats["steps"] > 0 and res.stats["rejected"] < res.stats["steps"]
    assert errs[1] < errs[0] / 10
    with pytest.raises(ph.IntegratorError, match="c_rosenbrock: available for graph-templated networks"):
        ph.simulate(
            section_iv.scenario("line").system,
            section_iv.scenario("line").x0,
            [0, 1],
            params=section_iv.scenario("line").params,
            integrator="c_rosenbrock",
        )


def test_formation_graph_checks():
    """Theorem 1 covers acyclic graphs and rings: a cyclic graph that is not a ring warns, as
    does a disconnected one; trees and rings do not."""
    import warnings

    from phsym.models.formation import formation_network

    with warnings.catch_warnings():
        warnings.simplefilter("error")
        assert paper.check_formation_graph(ph.Graph.line(4)) == "tree"
        assert paper.check_formation_graph(ph.Graph(4, head=(1, 2, 3), tail=(0, 0, 0))) == "tree"
        assert paper.check_formation_graph(ph.Graph.ring(5)) == "ring"
        formation_network(ph.Graph.ring(4))
    with pytest.warns(ph.PHSymWarning, match=r"\(4 nodes, 4 edges\) has a cycle but is not a ring"):
        assert paper.check_formation_graph(STAR_CHORD) == "cyclic"
    with pytest.warns(ph.PHSymWarning, match="has a cycle but is not a ring"):
        formation_network(STAR_CHORD)
    with pytest.warns(ph.PHSymWarning, match="is disconnected"):
        assert paper.check_formation_graph(ph.Graph(4, head=(1, 3), tail=(0, 2))) == "disconnected"


def test_parameter_values_must_satisfy_their_assumptions():
    """A mass declared positive cannot be simulated at m = 0 or m < 0 (the proofs assume m > 0)."""
    net = formation_template().on(ph.Graph.ring(3))
    bad = _params(None, net) | {"m": 0.0, "kf_x": -2.0}
    with pytest.raises(ph.ExportError, match=r"m = 0.0 violates its assumption positive") as err:
        net.param_vector(bad)
    assert "kf_x = -2.0 violates its assumption positive" in str(err.value)
    sc = section_iv.scenario("line")
    vals = {s.name: v for s, v in sc.params.items()} | {"I_cm": -1e-4}
    with pytest.raises(ph.ExportError, match=r"I_cm = -0.0001 violates its assumption positive"):
        ph.simulate(sc.system, sc.x0, [0, 1], params=vals)
