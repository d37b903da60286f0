"""Issue 14: ``c_bdf`` with its block LU kept in float (``factors="single"``). The factors are
computed in double and rounded to float; the solve sums in double; the Newton iteration's
residual is in double, so the rounding only slows its convergence, as an old Jacobian does.
The run goes on in double when a factor value is beyond float's range or Newton fails with a
fresh Jacobian. These tests check that the float path is taken and converges on
well-conditioned networks (no fallback, the result within the tolerance of the double run),
that it gives the same bits on one or two threads and without ``PHSYM_THREADS``, that both
fallbacks are taken where float cannot do, and where it still fails (a limit the docstring of
``phsym.CBDF`` states)."""

from __future__ import annotations

import shutil

import numpy as np
import pytest
import sympy as sp
from test_bdf_threads import GRAPHS, _x0
from test_structured_solve import _mixed, _params

import phsym as ph
from phsym import IntegratorError
from phsym.models.formation import formation_template
from phsym.templated import EdgeKernel, Graph, NetworkTemplate, NodeKernel

pytestmark = pytest.mark.skipif(
    shutil.which("gcc") is None and shutil.which("cc") is None, reason="no C compiler on this machine"
)


@pytest.fixture(scope="module")
def cache(tmp_path_factory):
    return tmp_path_factory.mktemp("phsym-single")


def _run(lib, net, factors, threads=1, t=None, rtol=1e-7, atol=1e-10):
    p = net.run_vector(net.param_vector(_params(net)), np.zeros(0))
    t = np.linspace(0.0, 3.0, 31) if t is None else t
    traj, st, stats = lib.integrate_bdf(t, _x0(net), p, rtol, atol, threads=threads, factors=factors)
    assert st == 0, (factors, threads, st)
    return traj, stats


@pytest.mark.parametrize("graph", list(GRAPHS), ids=list(GRAPHS))
def test_single_factors_converge_without_fallback_and_match_double(graph, cache):
    """The formation law (24) on five graphs (split plans): the float path runs to the end
    (no fallback to double, which a wrong float solve would force through Newton failures),
    with at most a few more Newton iterations than double, and its trajectory is within a
    small fraction of the tolerance of the double run's (the Newton iteration converges to
    the same double residual's root)."""
    net = formation_template("24").on(GRAPHS[graph])
    lib = ph.load_network(net, cache_dir=cache)
    xd, sd = _run(lib, net, "double")
    xs, ss = _run(lib, net, "single")
    assert ss["fallbacks_to_double"] == 0 and sd["fallbacks_to_double"] == 0
    assert ss["newton_failures"] == 0 and ss["steps"] > 20
    assert ss["rhs"] <= sd["rhs"] * 1.05 + 2, (ss, sd)
    scale = np.abs(xd).max()
    assert np.abs(xs - xd).max() <= 1e-8 * scale, np.abs(xs - xd).max()
    assert not np.array_equal(xs, xd)  # the float path was taken: it rounds differently


def test_single_factors_give_the_same_bits_on_one_or_two_threads_and_without_threads(cache):
    """A heterogeneous network (two node types, three edge types, one without states) on a
    ring: factors="single" gives the same trajectory to the bit with threads=1, threads=2 and a
    library built without PHSYM_THREADS, as the double path does
    (test_bdf_threads.test_heterogeneous_network_on_two_threads_through_simulate)."""
    net, vals = _mixed(ph.Graph.ring(24))
    x0 = _x0(net, 5)
    t = np.linspace(0.0, 2.0, 21)
    runs = [
        ph.simulate(net, x0, t, params=vals, integrator=ph.CBDF(1e-7, 1e-10, cache, th, "single"))
        for th in (1, 2)
    ]
    assert np.array_equal(runs[0].x, runs[1].x)
    counters = ("steps", "rejected", "rhs", "jacobians", "factorisations", "newton_failures")
    assert [runs[0].stats[k] for k in counters] == [runs[1].stats[k] for k in counters]
    assert runs[0].stats["fallbacks_to_double"] == 0
    plain = ph.load_network(net, cache_dir=cache, flags=ph.SIMULATION_FLAGS)
    p = net.run_vector(net.param_vector(vals), np.zeros(0))
    traj, st, _ = plain.integrate_bdf(t, x0, p, 1e-7, 1e-10, threads=2, factors="single")
    assert st == 0 and np.array_equal(traj, runs[0].x)
    double = ph.simulate(net, x0, t, params=vals, integrator=ph.CBDF(1e-7, 1e-10, cache, 1, "double"))
    assert not np.array_equal(double.x, runs[0].x)
    assert np.abs(double.x - runs[0].x).max() <= 1e-8 * np.abs(double.x).max()


def _node_net(fast):
    """A ring of 6 nodes (a, b) coupled by springs through b: with ``fast(mu, a, b)`` the
    rate of a and the extra rate of b."""
    a, b, u, yh, yt, z = sp.symbols("a b u yh yt z", real=True)
    mu, k = sp.symbols("mu k", positive=True)
    fa, fb = fast(mu, a, b)
    node = NodeKernel((a, b), (u,), [fa, fb - b + u], [b])
    edge = EdgeKernel((z,), (yh,), (yt,), [yh - yt], [-k * z], [k * z])
    return NetworkTemplate("stiff", node, edge, (mu, k)).on(Graph.ring(6))


def _both(net, mu, cache):
    x0 = np.random.default_rng(0).normal(size=net.n)
    return [
        ph.simulate(
            net, x0, [0.0, 5.0], params={"mu": mu, "k": 3.0}, integrator=ph.CBDF(1e-8, 1e-10, cache, 1, f)
        )
        for f in ("double", "single")
    ]


def _exchange(mu, a, b):
    return mu * (b - a), mu * (a - b)


def test_newton_failure_with_single_factors_falls_back_to_double(cache):
    """a' = mu (b - a), b' = mu (a - b) - b + u with mu = 1e10: I - c J has a fast mode
    (-2 mu) beside a slow one, and the float rounding of its inverse (relative 6e-8 of
    entries of size c mu, cancelling to a result of size 1) stops Newton converging with a
    fresh Jacobian. The run goes on in double (counted once) and agrees with the double run
    within the tolerance; with mu = 1e6 the float path needs no fallback."""
    net = _node_net(_exchange)
    d, s = _both(net, 1e10, cache)
    assert d.stats["fallbacks_to_double"] == 0
    assert s.stats["fallbacks_to_double"] == 1
    assert np.abs(s.x - d.x).max() <= 1e-7 * np.abs(d.x).max()
    d, s = _both(net, 1e6, cache)
    assert s.stats["fallbacks_to_double"] == 0
    assert np.abs(s.x - d.x).max() <= 1e-7 * np.abs(d.x).max()


def test_single_factors_can_fail_where_double_does_not(cache):
    """The limit that the docstring of phsym.CBDF states: with mu = 1e12 the float run falls
    back to double, but only after steps whose Newton iteration stopped on a rate measured
    before the rounding showed; from that history it fails (the step size collapses), where
    the run in double from the start succeeds. (A fix of this makes the test fail: then
    update the docstring.)"""
    net = _node_net(_exchange)
    lib = ph.load_network(net, cache_dir=cache)
    p = net.run_vector(net.param_vector({"mu": 1e12, "k": 3.0}), np.zeros(0))
    x0 = np.random.default_rng(0).normal(size=net.n)
    t = np.linspace(0.0, 5.0, 51)
    _, st_d, s_d = lib.integrate_bdf(t, x0, p, 1e-8, 1e-10, factors="double")
    _, st_s, s_s = lib.integrate_bdf(t, x0, p, 1e-8, 1e-10, factors="single")
    assert st_d == 0 and s_d["fallbacks_to_double"] == 0
    assert st_s == 1 and s_s["fallbacks_to_double"] == 1  # NEWTON_FAILED (network.h.in)


def test_a_factor_value_beyond_float_range_falls_back_to_double_at_once(cache):
    """a' = mu b with mu = 1e100: the first factorisation already has values beyond float's
    range (3.4e38), so it is done again in double, and the run is the double run to the bit
    (one fallback counted)."""
    net = _node_net(lambda mu, a, b: (mu * b, 0))
    d, s = _both(net, 1e100, cache)
    assert s.stats["fallbacks_to_double"] == 1
    assert np.array_equal(s.x, d.x)


def test_factors_must_be_double_or_single(cache):
    net = formation_template("24").on(ph.Graph.ring(5))
    lib = ph.load_network(net, cache_dir=cache)
    p = net.run_vector(net.param_vector(_params(net)), np.zeros(0))
    for bad in ("float", "Single", "auto", 1, None):
        with pytest.raises(ValueError, match="factors must be one of"):
            lib.integrate_bdf([0.0, 1.0], _x0(net), p, factors=bad)
        with pytest.raises(IntegratorError, match="factors must be 'double' or 'single'"):
            ph.CBDF(factors=bad)


def test_the_c_refuses_a_single_flag_other_than_zero_or_one(cache):
    """The C's own check (a caller of the generated library without Python)."""
    net = formation_template("24").on(ph.Graph.ring(5))
    lib = ph.load_network(net, cache_dir=cache)
    p = net.run_vector(net.param_vector(_params(net)), np.zeros(0))
    fn = lib._fn["integrate_bdf"]
    calls = []

    def spy(*args):
        calls.append(args[-1])
        return fn(*args[:-1], 2)

    lib._fn["integrate_bdf"] = spy
    try:
        _, st, _ = lib.integrate_bdf([0.0, 1.0], _x0(net), p, factors="single")
    finally:
        lib._fn["integrate_bdf"] = fn
    assert calls == [1]
    assert st == 4  # BAD_ARGUMENT (network.h.in)
