"""Issue 14 item 3: a second ``ph.simulate`` call with the same network and options does no
code generation, compilation or CasADi construction, and the content-keyed caches never hand
back a build made for another model, parameter layout, option or output grid."""

from __future__ import annotations

import shutil
from collections import Counter

import casadi as ca
import numpy as np
import pytest
import sympy as sp

import phsym as ph
import phsym.networks.binding as binding
import phsym.networks.casadi_map as casadi_map

needs_cc = pytest.mark.skipif(
    shutil.which("gcc") is None and shutil.which("cc") is None, reason="no C compiler on this machine"
)


def _chain(name: str, swap: bool = False, c: float = 1.0) -> ph.NetworkTemplate:
    """Masses on the nodes, damped springs on the edges; ``swap`` reverses the parameter
    layout, ``c`` scales the edge force (another model)."""
    q, p, a, yh, yt, z = sp.symbols("q p a yh yt z", real=True)
    m, k = sp.symbols("m k", positive=True)
    node = ph.NodeKernel((q, p), (a,), [p / m, a - p / m], [p / m], hamiltonian=p**2 / (2 * m))
    edge = ph.EdgeKernel((z,), (yh,), (yt,), [yh - yt], [-c * k * z], [c * k * z], hamiltonian=k * z**2 / 2)
    return ph.NetworkTemplate(name, node, edge, (k, m) if swap else (m, k))


@pytest.fixture
def counts(monkeypatch):
    """Calls of the build functions: C generation, compilation, the kernels' CasADi
    construction and ``casadi.integrator``."""
    n: Counter = Counter()

    def counting(module, name):
        fn = getattr(module, name)

        def wrapper(*args, **kwargs):
            n[name] += 1
            return fn(*args, **kwargs)

        monkeypatch.setattr(module, name, wrapper)

    counting(binding, "generate_network_c")
    counting(binding, "compile_c")
    counting(casadi_map, "_kernel_functions")
    counting(ca, "integrator")
    return n


X0 = [0.3, 0.0, -0.2, 0.1, 0.0, 0.4, 0.05, -0.1]
PARAMS = {"m": 1.5, "k": 2.0}
T = [0.0, 0.5, 1.0]


def test_second_cvodes_call_builds_nothing_and_changes_rebuild(counts):
    tag = "cache_cvodes"
    first = ph.simulate(_chain(tag).on(ph.Graph.line(3)), X0, T, params=PARAMS)
    assert counts["integrator"] == 1 and counts["_kernel_functions"] == 1
    # a new, equal template on an equal graph: the same content, nothing is built
    again = ph.simulate(_chain(tag).on(ph.Graph.line(3)), X0, T, params=PARAMS)
    assert counts["integrator"] == 1 and counts["_kernel_functions"] == 1
    assert np.array_equal(again.x, first.x)
    # options, grid, graph, parameter layout and model each give a new build
    ph.simulate(_chain(tag).on(ph.Graph.line(3)), X0, T, params=PARAMS, integrator=ph.Cvodes(rtol=1e-9))
    assert counts["integrator"] == 2
    longer = ph.simulate(_chain(tag).on(ph.Graph.line(3)), X0, [0.0, 0.5, 2.0], params=PARAMS)
    assert counts["integrator"] == 3 and not np.array_equal(longer.x[-1], first.x[-1])
    ring = ph.simulate(_chain(tag).on(ph.Graph.ring(3)), [*X0, 0.0], T, params=PARAMS)
    assert counts["integrator"] == 4 and counts["_kernel_functions"] == 1  # same template, new graph
    assert ring.x.shape == (3, 9)
    swapped = ph.simulate(_chain(tag, swap=True).on(ph.Graph.line(3)), X0, T, params=PARAMS)
    assert counts["integrator"] == 5 and counts["_kernel_functions"] == 2
    assert np.allclose(swapped.x, first.x, rtol=1e-6, atol=1e-9)  # params by name: the same motion
    stiffer = ph.simulate(_chain(tag, c=3.0).on(ph.Graph.line(3)), X0, T, params=PARAMS)
    assert counts["integrator"] == 6 and not np.allclose(stiffer.x[-1], first.x[-1])


@pytest.mark.parametrize("chunk_values", [4000, 7 * 8, 8])  # 1 chunk; 6, the last padded; 41
def test_cvodes_reports_a_networks_energy_by_closed_form_and_builds_it_once(chunk_values, monkeypatch):
    """H and dH/dt along a cvodes trajectory of a network come from the expanded network
    functions mapped over chunks of output times, built once per model content: against the
    closed forms of the damped chain, H = sum p^2 / (2 m) + sum k z^2 / 2 and
    dH/dt = -sum (p / m)^2 (the node damping; the springs exchange power without loss)."""
    import sys

    from phsym.simulate import _NETWORK_ENERGY

    monkeypatch.setattr(sys.modules["phsym.simulate"], "_ENERGY_CHUNK_VALUES", chunk_values)
    net = _chain(f"cache_energy_{chunk_values}").on(ph.Graph.line(3))
    t = np.linspace(0.0, 2.0, 41)
    builds = _NETWORK_ENERGY.builds
    res = ph.simulate(net, X0, t, params=PARAMS)
    assert _NETWORK_ENERGY.builds == builds + 1
    m, k = PARAMS["m"], PARAMS["k"]
    names = list(net.state_names)
    P = res.x[:, [i for i, s in enumerate(names) if s.startswith("p")]]
    Z = res.x[:, [i for i, s in enumerate(names) if s.startswith("z")]]
    assert P.shape[1] == 3 and Z.shape[1] == 2, names
    assert np.allclose(res.H, (P**2).sum(axis=1) / (2 * m) + k * (Z**2).sum(axis=1) / 2, rtol=1e-12, atol=0)
    assert np.allclose(res.dHdt, -((P / m) ** 2).sum(axis=1), rtol=1e-10, atol=1e-14)
    ph.simulate(_chain(f"cache_energy_{chunk_values}").on(ph.Graph.line(3)), X0, t, params=PARAMS)
    assert _NETWORK_ENERGY.builds == builds + 1


def test_a_plain_system_reuses_its_integrator(counts):
    from phsym.models.components import mass_spring_damper

    msd = {"m": 1, "k": 1, "c": 0.5}
    a = ph.simulate(mass_spring_damper(), [1.0, 0.0], [0.0, 1.0, 2.0], params=msd)
    built = counts["integrator"]
    b = ph.simulate(mass_spring_damper(), [1.0, 0.0], [0.0, 1.0, 2.0], params=msd)
    assert counts["integrator"] == built and np.array_equal(a.x, b.x)
    c = ph.simulate(mass_spring_damper(), [1.0, 0.0], [0.0, 1.0, 3.0], params=msd)
    assert counts["integrator"] == built + 1 and c.x[-1, 0] != a.x[-1, 0]


@needs_cc
def test_second_c_call_generates_and_compiles_nothing(counts, tmp_path):
    tag = "cache_c"
    integ = ph.CRosenbrock(1e-8, 1e-10, cache_dir=tmp_path)
    first = ph.simulate(_chain(tag).on(ph.Graph.line(3)), X0, T, params=PARAMS, integrator=integ)
    assert counts["generate_network_c"] == 1 and counts["compile_c"] == 1
    again = ph.simulate(_chain(tag).on(ph.Graph.line(3)), X0, T, params=PARAMS, integrator=integ)
    assert counts["generate_network_c"] == 1 and counts["compile_c"] == 1
    assert np.array_equal(again.x, first.x)
    ph.simulate(_chain(tag, c=3.0).on(ph.Graph.line(3)), X0, T, params=PARAMS, integrator=integ)
    assert counts["generate_network_c"] == 2 and counts["compile_c"] == 2
    tight = ph.Cvodes(1e-11, 1e-13)
    ref = ph.simulate(_chain(tag).on(ph.Graph.line(3)), X0, T, params=PARAMS, integrator=tight)
    assert np.abs(first.x - ref.x).max() < 1e-6


def test_content_key_follows_the_content():
    a, b = _chain("k"), _chain("k")
    assert a is not b and a.content_key == b.content_key
    assert _chain("k", swap=True).content_key != a.content_key
    assert _chain("k", c=2.0).content_key != a.content_key
    assert _chain("other").content_key != a.content_key


def _two_types(name: str) -> ph.NetworkTemplate:
    """Heavy nodes of two states and light nodes of one; a mass per node."""
    q, p, r, a, yh, yt, z = sp.symbols("q p r a yh yt z", real=True)
    m, c, k = sp.symbols("m c k", positive=True)
    heavy = ph.NodeKernel((q, p), (a,), [p / m, a - p / m], [p / m], hamiltonian=p**2 / (2 * m))
    light = ph.NodeKernel((r,), (a,), [a - r / c], [r / c], hamiltonian=r**2 / (2 * c))
    edge = ph.EdgeKernel((z,), (yh,), (yt,), [yh - yt], [-k * z], [k * z], hamiltonian=k * z**2 / 2)
    return ph.NetworkTemplate(name, {"heavy": heavy, "light": light}, edge, (m, c, k), shared=(c, k))


@needs_cc
def test_heterogeneous_network_second_call_builds_nothing(counts, tmp_path):
    """c_bdf on two node types: a second call on an equal network builds nothing (no C, no
    kernels, no new elimination plan); another typing of the same graph reuses the library
    and the kernels but gets its own plan and export; the content key follows the types."""
    from phsym.networks import binding

    tag = "cache_mixed"
    types = ["heavy", "light", "heavy", "light"]
    vals = {"m": [1.0, 1.5, 2.0, 2.5], "c": 0.8, "k": 3.0}
    integ = ph.CBDF(1e-8, 1e-10, cache_dir=tmp_path)
    x0 = [0.2, 0.1, -0.3, 0.4, 0.0, 0.1, 0.2, -0.1, 0.05]
    first = ph.simulate(
        _two_types(tag).on(ph.Graph.line(4), node_type=types), x0, T, params=vals, integrator=integ
    )
    plans = binding._PLANS.builds
    built = dict(counts)
    again = ph.simulate(
        _two_types(tag).on(ph.Graph.line(4), node_type=types), x0, T, params=vals, integrator=integ
    )
    assert dict(counts) == built and binding._PLANS.builds == plans
    assert np.array_equal(again.x, first.x)
    other = _two_types(tag).on(ph.Graph.line(4), node_type=types[::-1])
    ph.simulate(other, x0, T, params=vals, integrator=integ)
    assert (
        counts["generate_network_c"] == built["generate_network_c"]
        and counts["compile_c"] == built["compile_c"]
    )
    assert binding._PLANS.builds == plans + 1
    ref = ph.simulate(
        _two_types(tag).on(ph.Graph.line(4), node_type=types).vector_field(),
        x0,
        T,
        params={"c": 0.8, "k": 3.0, **{f"m_{i + 1}": v for i, v in enumerate(vals["m"])}},
        integrator=ph.Cvodes(1e-12, 1e-14),
    )
    assert np.abs(first.x - ref.x).max() < 1e-6
    # the types are part of the content
    q, a, yh, yt, z = sp.symbols("q a yh yt z", real=True)
    one = ph.NodeKernel((q,), (a,), [a], [q])
    edge = ph.EdgeKernel((z,), (yh,), (yt,), [yh - yt], [-z], [z])
    key = ph.NetworkTemplate("k", {"x": one, "y": one}, edge).content_key
    assert ph.NetworkTemplate("k", {"x": one, "z": one}, edge).content_key != key
    assert ph.NetworkTemplate("k", {"x": one, "y": one}, edge).content_key == key
    assert ph.NetworkTemplate("k", one, edge).content_key != key
