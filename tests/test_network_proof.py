"""Templated networks from pH parts (issue 13, the symbolic-to-fast path) and their proofs for
every graph (issue 12, part 4). References: :func:`phsym.network` (the unrolled composition,
[vdSM13] p' = -B dH/dz, z' = B^T dH/dp) for the kernels' wiring; the kernel energy balance of
:mod:`phsym.network_proof` for hand-written templates."""

from __future__ import annotations

import dataclasses
import shutil
import time

import networkx as nx
import numpy as np
import pytest
import sympy as sp

import phsym as ph
from phsym.models.components import mass, spring
from phsym.models.formation import formation_template

needs_cc = pytest.mark.skipif(
    shutil.which("gcc") is None and shutil.which("cc") is None, reason="no C compiler on this machine"
)
P, R_, I_ = ph.Status.PROVED, ph.Status.REFUTED, ph.Status.INCONCLUSIVE


def _drag_agent():
    """A user's new agent: a planar point mass with linear drag (momenta px, py)."""
    px, py = sp.symbols("px py", real=True)
    m, c = sp.symbols("m c", positive=True)
    return ph.PHSystem(
        "puck",
        (px, py),
        (px**2 + py**2) / (2 * m),
        J=sp.zeros(2),
        R=sp.diag(c, c),
        ports={"f": sp.eye(2)},
        params=(m, c),
    )


def _stiffening_spring():
    """A user's new coupling: a stiffening planar spring, H = k |z|^2 / 2 + kappa |z|^4 / 4."""
    zx, zy = sp.symbols("zx zy", real=True)
    k, kap = sp.symbols("k kappa", positive=True)
    r2 = zx**2 + zy**2
    return ph.PHSystem(
        "spring4",
        (zx, zy),
        k * r2 / 2 + kap * r2**2 / 4,
        J=sp.zeros(2),
        ports={"in": sp.eye(2)},
        params=(k, kap),
    )


def test_kernels_wired_as_the_unrolled_network():
    # the template on a line equals ph.network's unrolled composition, entry by entry
    tpl = ph.ph_template(mass("m"), spring("s"), "force", "in")
    vf = tpl.on(ph.Graph.line(4)).vector_field()
    ref = ph.network(
        ph.line_incidence(4),
        nodes=mass("m"),
        edges=spring("s"),
        node_port="force",
        edge_port="in",
        unrolled=True,
    )
    assert tuple(s.name for s in vf.states) == tuple(s.name for s in ref.states)
    sub = dict(zip(ref.states, vf.states, strict=True))
    assert sp.simplify(vf.field - ref.dynamics.xreplace(sub)) == sp.zeros(ref.n, 1)
    assert sp.simplify(vf.hamiltonian - ref.hamiltonian.xreplace(sub)) == 0


def test_user_agent_and_coupling_proved_once_for_every_graph():
    tpl = ph.ph_template(_drag_agent(), _stiffening_spring(), "f", "in")
    small = ph.verify(tpl.on(ph.Graph.from_networkx(nx.star_graph(4))), require_lower_bound=True)
    big = ph.verify(tpl.on(ph.Graph.from_networkx(nx.star_graph(999))), require_lower_bound=True)
    assert small.status is P and big.status is P
    # the same proof, whatever N: only the counts in the first line differ
    s, b = str(small.certificate).splitlines(), str(big.certificate).splitlines()
    assert len(s) == len(b)
    assert "proof of node type 'puck'" in str(big.certificate)
    assert "skew for every incidence matrix B" in str(big.certificate)


def test_non_passive_type_is_refuted_with_the_type_named():
    bad = dataclasses.replace(_drag_agent(), R=sp.diag(-sp.Symbol("c", positive=True), 0))
    tpl = ph.ph_template(bad, _stiffening_spring(), "f", "in")
    res = ph.verify(tpl.on(ph.Graph.ring(5)))
    assert res.status is R_
    assert "node type 'puck'" in res.checks[0].reason


def _chain_kernels(w_tail_sign=1, antidamp=0):
    q, p, a, yh, yt, z = sp.symbols("q p a yh yt z", real=True)
    m, k = sp.symbols("m k", positive=True)
    node = ph.NodeKernel((q, p), (a,), [p / m, a + antidamp * p / m], [p / m], hamiltonian=p**2 / (2 * m))
    edge = ph.EdgeKernel(
        (z,), (yh,), (yt,), [yh - yt], [-k * z], [w_tail_sign * k * z], hamiltonian=k * z**2 / 2
    )
    return ph.NetworkTemplate("chain", node, edge, (m, k))


def test_hand_written_power_conserving_template_is_proved_by_its_kernels():
    res = ph.verify(_chain_kernels().on(ph.Graph.line(3)))
    assert res.status is P, str(res)
    assert "kernel energy balance" in res.certificate.methods()


def test_hand_written_template_that_creates_energy_is_refuted_with_the_kernel_named():
    # w_tail = -k z instead of +k z: the edge pushes both nodes the same way
    res = ph.verify(_chain_kernels(w_tail_sign=-1).on(ph.Graph.ring(4)))
    assert res.status is R_, str(res)
    (c,) = res.checks
    assert "edge kernel" in c.reason and "one-edge network" in c.reason
    # an anti-damped node: the node kernel's drift is named
    res = ph.verify(_chain_kernels(antidamp=sp.Rational(1, 2)).on(ph.Graph.line(3)))
    assert res.status is R_ and "node kernel" in res.checks[0].reason


def test_modified_template_loses_its_pH_provenance():
    tpl = ph.ph_template(mass("m"), spring("s"), "force", "in")
    q = tpl.node.states[0]
    bad = dataclasses.replace(
        tpl, node=dataclasses.replace(tpl.node, field=sp.Matrix([tpl.node.field[0] + q]))
    )
    res = ph.verify(bad.on(ph.Graph.line(3)))
    assert res.status is not P, str(res)


@pytest.mark.parametrize("law", ["24", "20"])
def test_paper_templates_get_a_verdict(law):
    # the paper's true closed loops are not pH: a verdict (no exception), never a wrong PROVED
    res = ph.verify(formation_template(law).on(ph.Graph.line(3)), time_limit=20)
    assert res.status in (R_, I_)
    assert res.checks[0].reason


def test_verify_rejects_other_objects_by_name():
    with pytest.raises(ph.PHSymTypeError, match="a NetworkTemplate or a templated Network, found dict"):
        ph.verify({})


def test_template_errors_name_ports_and_states():
    with pytest.raises(ph.PortError, match="no port 'nope'"):
        ph.ph_template(mass("m"), spring("s"), "nope", "in")
    two = ph.PHSystem(
        "two",
        (sp.Symbol("p", real=True),),
        sp.Symbol("p", real=True) ** 2,
        [[0]],
        ports={"a": [[1]], "b": [[1]]},
    )
    # a node type's other port is an external input; an edge type's is refused, by name
    assert ph.ph_template(two, spring("s"), "a", "in").input_symbols == (sp.Symbol("u_b", real=True),)
    with pytest.raises(ph.PortError, match=r"edge 'two_e': ports \['b'\] are not the connecting port 'a'"):
        ph.ph_template(mass("m"), ph.rename(two, "e"), "force", "a")
    with pytest.raises(ph.PortError, match="has dimension 2"):
        ph.ph_template(_drag_agent(), spring("s"), "f", "in")
    with pytest.raises(ph.ModelError, match="share the state symbols p"):
        ph.ph_template(mass("m"), mass("m2"), "force", "force")


def test_networkx_graph_in_linear_time():
    G = nx.path_graph(20000)
    t0 = time.perf_counter()
    g = ph.Graph.from_networkx(G)
    assert g.n_nodes == 20000 and g.n_edges == 19999
    assert g.tail[:3] == (0, 1, 2) and g.head[:3] == (1, 2, 3)
    assert time.perf_counter() - t0 < 30  # generous: the dense incidence route takes minutes here
    # the same orientation as the incidence-matrix route
    small = nx.DiGraph([("a", "b"), ("c", "b"), ("a", "c")])
    assert ph.Graph.from_networkx(small) == ph.Graph.from_incidence(ph.incidence_matrix(small))


@needs_cc
def test_user_network_at_1000_nodes_runs_generated_c_and_matches_cvodes_at_100(tmp_path):
    tpl = ph.ph_template(_drag_agent(), _stiffening_spring(), "f", "in")
    params = {"m": 1.0, "c": 0.3, "k": 2.0, "kappa": 0.5}
    t = np.linspace(0.0, 2.0, 5)
    sdirk = ph.CFixedStep("implicit", 2.5e-4, cache_dir=tmp_path)
    # 1,000 nodes: proved, generated, compiled, run; passive, so H never increases
    big = tpl.on(ph.Graph.from_networkx(nx.star_graph(999)))
    assert ph.verify(big).status is P
    x0 = np.random.default_rng(0).normal(size=big.n) * 0.3
    run = ph.simulate(big, x0, t, params=params, integrator=sdirk)
    assert np.all(np.isfinite(run.x)) and np.all(np.diff(run.H) <= 1e-9 * run.H[0])
    # 100 nodes (the same compiled kernels): the C SDIRK3 against CVODES
    small = tpl.on(ph.Graph.from_networkx(nx.star_graph(99)))
    x0 = np.random.default_rng(1).normal(size=small.n) * 0.3
    ref = ph.simulate(small, x0, t, params=params, integrator=ph.Cvodes(rtol=1e-10, atol=1e-12))
    res = ph.simulate(small, x0, t, params=params, integrator=sdirk)
    assert np.abs(res.x[-1] - ref.x[-1]).max() < 1e-6
    assert np.all(np.diff(ref.H) <= 1e-9 * ref.H[0])
