"""Pickling of systems and results (process pools, Dask): content survives, trust does not."""

from __future__ import annotations

import pickle

import numpy as np
import pytest
import sympy as sp

import phsym as ph
from phsym.compose import _PROVENANCE
from phsym.models.components import mass, mass_spring_damper, spring

P = ph.Status.PROVED


def _composed() -> ph.PHSystem:
    d = sp.Symbol("d", positive=True)
    p_ = sp.Symbol("p", real=True)
    m = sp.Symbol("m", positive=True)
    node = ph.PHSystem("node", (p_,), p_**2 / (2 * m), [[0]], ports={"f": [[1]], "drag": [[1]]}, params=(m,))
    net = ph.network(
        ph.ring_incidence(3), nodes=node, edges=spring("s"), node_port="f", edge_port="in", unrolled=True
    )
    ports = [net.port(f"node_{i}.drag") for i in (1, 2, 3)]
    return ph.add_damper(net, ports, sp.eye(3) * d, params=(d,))


def _content(s: ph.PHSystem) -> tuple:
    ports = [(p.name, p.owner, p.g, p.inputs) for p in s.ports.values()]
    return (s.name, s.states, s.hamiltonian, s.J, s.R, ports, s.params)


@pytest.mark.parametrize("factory", [mass_spring_damper, _composed])
def test_round_trip_keeps_content_and_status(factory):
    sys = factory()
    before = ph.verify(sys)
    assert "_phsym_structure" in sys.__dict__  # a cached proof that must not travel
    back = pickle.loads(pickle.dumps(sys))
    assert _content(back) == _content(sys)
    assert [s.assumptions0 for s in back.states + back.params] == [
        s.assumptions0 for s in sys.states + sys.params
    ]
    assert not any(k.startswith("_phsym_") for k in back.__dict__)
    assert "grad_H" not in back.__dict__ and "dynamics" not in back.__dict__
    assert back not in _PROVENANCE  # an unpickled system is re-checked, never trusted as built
    after = ph.verify(back)
    assert after.status is before.status is P
    assert [c.status for c in after.checks] == [c.status for c in before.checks]


def test_ports_stay_read_only_after_unpickling():
    back = pickle.loads(pickle.dumps(mass_spring_damper()))
    with pytest.raises(TypeError):
        back.ports["x"] = back.port("force")  # type: ignore[index]


def test_state_excludes_caches():
    sys = mass_spring_damper()
    _ = sys.dynamics, ph.verify(sys)
    assert set(sys.__getstate__()) == {
        "name", "states", "hamiltonian", "J", "R", "ports", "params", "derivation",
    }  # fmt: skip


def test_tampered_pickle_is_not_proved():
    sys = _composed()
    assert ph.verify(sys).status is P
    fn, (state,) = sys.__reduce__()
    R = sp.Matrix(state["R"])
    R[0, 0] = -1  # an energy source where the recipe puts none
    state["R"] = sp.ImmutableMatrix(R)

    class Tampered:
        def __reduce__(self):
            return fn, (state,)

    bad = pickle.loads(pickle.dumps(Tampered()))
    assert isinstance(bad, ph.PHSystem) and bad.derivation is not None
    res = ph.verify(bad)
    assert res.status is not P, str(res)
    assert res.check("R >= 0").status is ph.Status.REFUTED


def test_tampered_leaf_is_rejected_by_the_constructor():
    fn, (state,) = mass_spring_damper().__reduce__()
    state["J"] = sp.ImmutableMatrix([[0, 1], [1, 0]])
    with pytest.raises(ph.ModelError, match=r"J\[0,1\] \+ J\[1,0\]"):
        fn(state)


def test_results_pickle():
    a, m1 = ph.rename(mass_spring_damper(), "a"), mass("m1")
    sys = ph.interconnect(a, m1, connections=[(m1.port("force"), a.port("force"))])
    ver = ph.verify(sys)
    ver2 = pickle.loads(pickle.dumps(ver))
    assert ver2.status is ver.status and [c.claim for c in ver2.checks] == [c.claim for c in ver.checks]
    assert str(ver2.certificate) == str(ver.certificate)
    vals = {"m": 1, "k": 1, "c": 0.5}
    res = ph.simulate(mass_spring_damper(), [1.0, 0.0], np.linspace(0, 1, 5), params=vals)
    res2 = pickle.loads(pickle.dumps(res))
    np.testing.assert_array_equal(res2.x, res.x)
    np.testing.assert_array_equal(res2.H, res.H)
    assert res2.outputs.keys() == res.outputs.keys()
    assert _content(res2.system) == _content(res.system)


def _verify_status(system: ph.PHSystem) -> tuple[str, str]:
    return system.name, ph.verify(system).status.value


def test_systems_cross_a_process_pool():
    from concurrent.futures import ProcessPoolExecutor

    with ProcessPoolExecutor(max_workers=1) as pool:
        assert pool.submit(_verify_status, _composed()).result(timeout=300) == ("network+damper", "proved")


def test_network_results_pickle():
    q, p, a, yh, yt, z = sp.symbols("q p a yh yt z", real=True)
    m, k = sp.symbols("m k", positive=True)
    node = ph.NodeKernel((q, p), (a,), [p / m, a], [p / m], hamiltonian=p**2 / (2 * m))
    edge = ph.EdgeKernel((z,), (yh,), (yt,), [yh - yt], [-k * z], [k * z], hamiltonian=k * z**2 / 2)
    net = ph.NetworkTemplate("chain", node, edge, (m, k)).on(ph.Graph.line(3))
    res = ph.simulate(net, np.linspace(0.1, 0.8, net.n), [0.0, 0.5, 1.0], params={"m": 1.0, "k": 2.0})
    back = pickle.loads(pickle.dumps(res))
    np.testing.assert_array_equal(back.x, res.x)
    assert back.system.state_names == net.state_names
