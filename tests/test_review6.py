"""Review 6 of the per-call overhead commits (the declared-assumption cache, the remembered
library hashes, the kept bindings of ph.simulate's C network integrators, <pre>_plan_check)."""

from __future__ import annotations

import json
import mmap
import os
import shutil

import numpy as np
import pytest
import sympy as sp

import phsym as ph
from phsym.build import MANIFEST, is_verified
from phsym.models.components import mass_spring_damper

pytestmark = pytest.mark.skipif(
    shutil.which("gcc") is None and shutil.which("cc") is None, reason="no C compiler on this machine"
)


@pytest.fixture(scope="module")
def cache(tmp_path_factory):
    return tmp_path_factory.mktemp("review6")


def _signed_zero_chain(n: int = 3) -> ph.Network:
    """A damped chain whose force atan2(c, -1) is +pi for c = 0.0 and -pi for c = -0.0."""
    q, p, a, yh, yt, z, c = sp.symbols("q p a yh yt z c", real=True)
    m, k = sp.symbols("m k", positive=True)
    node = ph.NodeKernel(
        (q, p), (a,), [p / m, a - p / m + sp.atan2(c, -1)], [p / m], hamiltonian=p**2 / (2 * m)
    )
    edge = ph.EdgeKernel((z,), (yh,), (yt,), [yh - yt], [-k * z], [k * z], hamiltonian=k * z**2 / 2)
    return ph.NetworkTemplate("signed_zero", node, edge, (m, k, c), shared=(m, k, c)).on(ph.Graph.line(n))


def test_a_negative_zero_parameter_is_not_served_the_positive_zero_vector(cache):
    """_pv reuses the last vector "bit for bit": -0.0 and 0.0 compare equal but are other bits,
    and the kernels see the difference (atan2(+-0, -1) = +-pi)."""
    net = _signed_zero_chain()
    lib = ph.load_network(net, cache_dir=cache)
    x = np.zeros(net.n)
    pos = net.param_vector({"m": 1.0, "k": 1.0, "c": 0.0})
    neg = net.param_vector({"m": 1.0, "k": 1.0, "c": -0.0})
    fresh = ph.load_network(net, cache_dir=cache).rhs(x, neg)
    assert fresh.min() == pytest.approx(-np.pi)  # the kernels tell the zeros apart
    assert lib.rhs(x, pos).max() == pytest.approx(np.pi)
    assert np.array_equal(lib.rhs(x, neg), fresh)


def _touch_through_a_mapping(lib) -> mmap.mmap:
    fd = os.open(lib, os.O_RDWR)
    try:
        m = mmap.mmap(fd, os.path.getsize(lib))
    finally:
        os.close(fd)
    for i in range(0, len(m), mmap.PAGESIZE):
        m[i] = m[i]  # the same bytes: every page is dirty now, the change time set once
    return m


def test_a_library_changed_through_a_writable_mapping_is_not_verified(tmp_path):
    """A write through a shared mapping to a page that is already dirty sets no file time
    (the kernel updates them at the page's first write fault only): a hash remembered by the
    file's inode and times missed it (review 6), so is_verified hashes the file at every call."""
    from phsym import build

    gen = ph.generate_c(mass_spring_damper(), tmp_path / "src")
    lib = ph.compile_c(gen.sources, gen.prefix, cache_dir=tmp_path / "cache")
    m = _touch_through_a_mapping(lib)
    try:
        assert is_verified(lib)  # content intact
        m[len(m) // 2] ^= 0xFF  # damage, through the mapping
        assert not is_verified(lib)
        again = ph.compile_c(gen.sources, gen.prefix, cache_dir=tmp_path / "cache")  # rebuilt
        assert build._sha256(again) == json.loads((again.parents[1] / MANIFEST).read_text())["sha256"]
    finally:
        m.close()


def test_simulate_with_a_negative_zero_parameter_after_a_positive_zero(cache):
    """The same through ph.simulate's kept binding: each call the result of a binding of its own."""
    net = _signed_zero_chain()
    x0, t = np.zeros(net.n), [0.0, 0.5]
    integ = ph.CFixedStep("rk4", 0.01, cache)
    runs = [
        ph.simulate(net, x0, t, params={"m": 1.0, "k": 1.0, "c": c}, integrator=integ).x for c in (0.0, -0.0)
    ]
    assert runs[0][-1, 1] > 0.1 and runs[1][-1, 1] < -0.1


@pytest.mark.parametrize("bad", [np.nan, np.inf, -np.inf, -1.0])
def test_bad_parameters_are_refused_every_time_on_a_binding_that_checked_good_ones(bad, cache):
    """The vector last checked is reused only when equal; a non-finite or out-of-domain value
    in the same array, changed in place, is refused at every call (NaN != NaN: never equal)."""
    net = _signed_zero_chain()
    lib = ph.load_network(net, cache_dir=cache)
    x = np.zeros(net.n)
    p = net.param_vector({"m": 1.0, "k": 1.0, "c": 0.0})
    lib.rhs(x, p)
    p[0] = bad  # m, declared positive
    for _ in range(3):
        with pytest.raises(ph.ExportError):
            lib.rhs(x, p)


def test_newton_solve_refuses_a_plan_of_other_element_types(cache):
    """<pre>_plan_check in newton_solve refuses what the integrators refuse: a valid plan, but
    of another typing of the same graph (test_a_plan_of_other_element_types_is_refused)."""
    from test_structured_solve import _mixed, _mixed_template

    g = ph.Graph.ring(6)
    t = _mixed_template()
    a = ph.load_network(t.on(g, node_type=[0, 1, 0, 1, 0, 1], edge_type=[1] * 6), cache_dir=cache)
    b = ph.load_network(t.on(g, node_type=[1, 0, 1, 0, 1, 0], edge_type=[1] * 6), cache_dir=cache)
    _, vals = _mixed(g)
    x = np.full(b.network.n, 0.1)
    b.newton_solve(x, vals, 0.1, np.ones(b.network.n))
    b.__dict__["block_plan"], b.__dict__["_cplan"] = a.block_plan, a._cplan  # a's plan on b
    with pytest.raises(ph.ExportError, match="block plan does not fit"):
        b.newton_solve(x, vals, 0.1, np.ones(b.network.n))


@pytest.mark.parametrize("seed", range(3))
def test_newton_solve_accepts_the_plans_of_random_graphs_with_stateless_edges(seed, cache):
    """Valid plans pass <pre>_plan_check: random graphs, two node types, edges of every type
    (many stateless dampers), against numpy's dense solve."""
    import networkx as nx
    from test_structured_solve import _mixed_template

    rng = np.random.default_rng(seed)
    G = nx.gnm_random_graph(9, 14, seed=seed)
    g = ph.Graph.from_networkx(G)
    types = rng.integers(0, 3, g.n_edges)
    types[: g.n_edges // 2] = 0  # dampers: no states
    net = _mixed_template().on(g, node_type=list(rng.integers(0, 2, 9)), edge_type=list(types))
    vals = {"m": 1.5, "c": 0.8, "k": np.linspace(1.0, 3.0, g.n_edges), "d": 0.7, "k3": 0.4, "b": 2.5}
    lib = ph.load_network(net, cache_dir=cache)
    x, b = rng.normal(size=net.n) * 0.5, rng.normal(size=net.n)
    J = lib.jacobian(x, vals).toarray()
    want = np.linalg.solve(np.eye(net.n) - 0.3 * J, b)
    assert np.abs(lib.newton_solve(x, vals, 0.3, b) - want).max() <= 1e-10 * np.abs(want).max()
