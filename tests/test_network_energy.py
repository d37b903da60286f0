"""H and dH/dt of a network in its own C (``<pre>_energy``, :meth:`CNetwork.energy`), which
:func:`phsym.simulate` reports along the trajectory of every C integrator of a network.
References: the unrolled symbolic closed loop :meth:`phsym.Network.vector_field` (built by
substitution, without the kernels): ``H`` and ``dH/dt = grad H . f`` by sympy, and the
CasADi functions of :func:`phsym.network_casadi` that simulate used before."""

from __future__ import annotations

import shutil

import numpy as np
import pytest
import sympy as sp

import phsym as ph
from phsym import ExportError
from phsym.models.components import mass, spring
from phsym.networks.casadi_map import network_casadi
from phsym.networks.discrete_gradient import is_ph_template

pytestmark = pytest.mark.skipif(
    shutil.which("gcc") is None and shutil.which("cc") is None, reason="no C compiler on this machine"
)

TREE6 = ph.Graph(6, head=(1, 2, 3, 4, 5), tail=(0, 0, 1, 1, 2))


def _ph_team() -> tuple[ph.Network, dict]:
    """pH element types (their gradients come from the discrete gradient's symbolic ones): two
    masses and two springs, masses per node at run time, on a tree."""
    m = sp.Symbol("m", positive=True)
    t = ph.ph_template(
        {"light": mass("light", m), "heavy": mass("heavy", sp.Symbol("mh", positive=True))},
        {"soft": spring("soft"), "stiff": spring("stiff", sp.Symbol("k2", positive=True))},
        "force",
        "in",
        name="energy_team",
        shared=("mh", "k", "k2"),
    )
    net = t.on(TREE6, node_type=lambda i: i % 2, edge_type=lambda j: j % 2)
    return net, {"m": np.linspace(0.5, 2.0, 6), "mh": 2.5, "k": 1.2, "k2": 6.0}


def _vf_mixed() -> tuple[ph.Network, dict]:
    """Vector-field kernels (gradients by CasADi's AD of the energy kernels): a nonlinear
    three-state cart and a one-state node, a stateless damper edge and a hardening spring, on a
    ring."""
    q, p, s, r, a, yh, yt, z = sp.symbols("q p s r a yh yt z", real=True)
    m, k, d, k3, b = sp.symbols("m k d k3 b", positive=True)
    cart = ph.NodeKernel(
        (q, p, s),
        (a,),
        [p / m, a - sp.sin(q) - d * p / m + s, p / m - s - s**3],
        [p / m],
        hamiltonian=p**2 / (2 * m) + 1 - sp.cos(q) + s**2 / 2 + s**4 / 4,
    )
    light = ph.NodeKernel((r,), (a,), [a - d * r], [r], hamiltonian=r**2 / 2)
    damper = ph.EdgeKernel((), (yh,), (yt,), [], [-b * (yh - yt)], [b * (yh - yt)])
    spr = ph.EdgeKernel(
        (z,),
        (yh,),
        (yt,),
        [yh - yt],
        [-k * z - k3 * z**3],
        [k * z + k3 * z**3],
        hamiltonian=k * z**2 / 2 + k3 * z**4 / 4,
    )
    t = ph.NetworkTemplate(
        "energy_mixed",
        {"cart": cart, "light": light},
        {"damper": damper, "spring": spr},
        (m, k, d, k3, b),
        shared=(d, k3, b),
    )
    net = t.on(
        ph.Graph.ring(7), node_type=lambda i: "light" if i % 3 == 1 else "cart", edge_type=lambda j: j % 2
    )
    return net, {"m": np.linspace(0.5, 2.0, 7), "k": np.linspace(1.0, 6.0, 7), "d": 0.7, "k3": 0.4, "b": 2.5}


CASES = {"ph_types": _ph_team, "vector_field_kernels": _vf_mixed}


@pytest.mark.parametrize("case", sorted(CASES))
def test_energy_in_c_equals_the_unrolled_loop(case, tmp_path):
    """H and grad H . f of the C equal those of the unrolled symbolic loop at random states, to
    1e-12 relative; one call evaluates every row."""
    net, vals = CASES[case]()
    assert is_ph_template(net.template) == (case == "ph_types")
    vf = net.vector_field()
    x = list(vf.states)
    args = [x, list(vf.params)]
    H = sp.lambdify(args, vf.hamiltonian, "numpy")
    dH = sp.lambdify(args, (sp.Matrix([vf.hamiltonian]).jacobian(x) * vf.field)[0, 0], "numpy")
    pv = net.param_vector(vals)
    lib = ph.load_network(net, cache_dir=tmp_path)
    X = np.random.default_rng(3).normal(size=(5, net.n))
    Hc, dHc = lib.energy(X, pv)
    for k in range(5):
        h, d = float(H(X[k], pv)), float(dH(X[k], pv))
        assert abs(Hc[k] - h) <= 1e-12 * max(1.0, abs(h)), (case, k)
        assert abs(dHc[k] - d) <= 1e-12 * max(1.0, abs(d)), (case, k)
        assert Hc[k] == pytest.approx(lib.hamiltonian(X[k], pv), rel=1e-14, abs=1e-14)


@pytest.mark.parametrize(
    "integrator",
    [ph.CBDF(1e-8, 1e-10), ph.CFixedStep("implicit", 1e-3), ph.CRosenbrock(1e-8, 1e-10)],
    ids=lambda s: s.name,
)
def test_simulate_reports_the_energy_the_casadi_functions_give(integrator, tmp_path):
    """Along a C trajectory, ph.simulate's H and dH/dt (from the C) equal the CasADi network
    functions at the same states, as before the C evaluated them; the run dissipates."""
    import dataclasses

    net, vals = _vf_mixed()
    strategy = dataclasses.replace(integrator, cache_dir=tmp_path)
    x0 = np.random.default_rng(4).normal(size=net.n) * 0.5
    t = np.linspace(0.0, 2.0, 9)
    res = ph.simulate(net, x0, t, params=vals, integrator=strategy)
    m = network_casadi(net)
    P = np.tile(net.param_vector(vals).reshape(-1, 1), (1, t.size))
    Href = np.array(m.H.map(t.size)(res.x.T, P)).reshape(-1)
    dref = np.array(m.dHdt.map(t.size)(res.x.T, np.zeros((m.nu, t.size)), P)).reshape(-1)
    assert np.abs(res.H - Href).max() <= 1e-12 * np.abs(Href).max()
    assert np.abs(res.dHdt - dref).max() <= 1e-12 * max(1.0, np.abs(dref).max())
    assert res.dissipation is None and res.supply is None
    assert "energy" not in res.stats
    assert np.all(res.dHdt <= 1e-9)  # damped: the energy never rises


def test_energy_refuses_rows_of_the_wrong_length(tmp_path):
    net, vals = _ph_team()
    lib = ph.load_network(net, cache_dir=tmp_path)
    with pytest.raises(ExportError, match=rf"X: expected rows of {net.n} states, found shape \(2, 3\)"):
        lib.energy(np.zeros((2, 3)), net.param_vector(vals))
    H, dH = lib.energy(np.zeros((0, net.n)), net.param_vector(vals))
    assert H.shape == (0,) and dH.shape == (0,)
