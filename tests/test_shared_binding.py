"""What :func:`phsym.simulate` keeps between calls of a network's C integrators (issue 14's
overhead per call): one binding per library, network and thread (``_shared_binding``), and
in it the parameter vector it last checked, reused only for the same values bit for bit. A
kept binding must never give a stale answer: other values are checked and used, other
threads get their own binding, and users of :func:`phsym.load_network` their own."""

from __future__ import annotations

import shutil
import threading

import numpy as np
import pytest
import sympy as sp

import phsym as ph
from phsym import ExportError
from phsym.networks import binding

pytestmark = pytest.mark.skipif(
    shutil.which("gcc") is None and shutil.which("cc") is None, reason="no C compiler on this machine"
)


def _chain(n: int = 5) -> ph.Network:
    """Damped masses (a per-node mass m > 0) joined by springs (a shared k > 0) on a line."""
    q, p, a, yh, yt, z = sp.symbols("q p a yh yt z", real=True)
    m, k, d = sp.symbols("m k d", positive=True)
    node = ph.NodeKernel((q, p), (a,), [p / m, a - d * p / m], [p / m], hamiltonian=p**2 / (2 * m))
    edge = ph.EdgeKernel((z,), (yh,), (yt,), [yh - yt], [-k * z], [k * z], hamiltonian=k * z**2 / 2)
    return ph.NetworkTemplate("shared_chain", node, edge, (m, k, d), shared=(k, d)).on(ph.Graph.line(n))


@pytest.fixture
def net_and_cache(tmp_path):
    return _chain(), tmp_path / "cache"


def _x0(net: ph.Network) -> np.ndarray:
    return np.linspace(-0.5, 0.5, net.n)


def test_other_values_in_the_same_array_are_checked_again(net_and_cache):
    """The binding reuses the vector it checked only for equal values: the caller's array
    changed in place to a mass of -1 is refused, as on a fresh binding."""
    net, cache = net_and_cache
    lib = ph.load_network(net, cache_dir=cache)
    p = net.param_vector({"m": 1.0, "k": 2.0, "d": 0.5})
    traj, st, _ = lib.integrate_bdf([0.0, 1.0], _x0(net), p)
    assert st == 0
    p[[s.name for s in net.run_params].index("m_3")] = -1.0  # one node's mass, in the same array
    with pytest.raises(ExportError, match=r"m_3 = -1\.0 violates its assumption positive"):
        lib.integrate_bdf([0.0, 1.0], _x0(net), p)
    with pytest.raises(ExportError, match=r"m_3 = -1\.0 violates its assumption positive"):
        lib.energy(traj, p)


def test_simulate_with_other_parameters_uses_them(net_and_cache):
    """Two ph.simulate calls through the kept binding with other gains give each the result
    of a binding of its own (load_network, bit for bit), not the first call's."""
    net, cache = net_and_cache
    x0 = _x0(net)
    out = []
    for k in (2.0, 7.0, 2.0):
        params = {"m": np.linspace(1.0, 2.0, 5), "k": k, "d": 0.5}
        res = ph.simulate(net, x0, [0.0, 0.5, 1.0], params=params, integrator=ph.CBDF(1e-8, 1e-10, cache))
        own, st, _ = ph.load_network(net, cache_dir=cache).integrate_bdf(
            [0.0, 0.5, 1.0], x0, net.param_vector(params), 1e-8, 1e-10
        )
        assert st == 0 and np.array_equal(res.x, own)
        out.append(res.x[-1])
    assert np.abs(out[0] - out[1]).max() > 1e-3  # the gain matters
    assert np.array_equal(out[0], out[2])


def test_one_binding_per_thread_and_none_for_users(net_and_cache, monkeypatch):
    net, cache = net_and_cache
    a = binding._shared_binding(net, cache)
    assert binding._shared_binding(net, cache) is a
    assert binding._shared_binding(_chain(), cache) is a  # an equal network: the same binding
    assert binding._shared_binding(_chain(4), cache) is not a  # another graph
    other = []
    th = threading.Thread(target=lambda: other.append(binding._shared_binding(net, cache)))
    th.start()
    th.join()
    assert other[0] is not a  # the C writes the binding's scratch memory without the GIL
    assert ph.load_network(net, cache_dir=cache) is not ph.load_network(net, cache_dir=cache)
    monkeypatch.setattr(binding, "_SHARED_MAX_STATES", net.n - 1)
    assert binding._shared_binding(net, cache) is not binding._shared_binding(net, cache)  # too large
