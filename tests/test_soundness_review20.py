"""Adversarial review 20 (session 15): kinks of Max / Min where sympy's gradient is not the rate
of H, and a state domain of two half-lines that the flow crosses.

Each bug test fails at the commit before its fix; the truth is computed independently (the
exact solution written out by hand and H evaluated along it), never with the verifier's own
code.
"""

import warnings

import networkx as nx
import pytest
import sympy as sp

import phsym as ph

q1, q2, q3, p, z = sp.symbols("q1 q2 q3 p z", real=True)
k = sp.Symbol("k", positive=True)
# p drives q1, q2, q3 alike, so a solution can stay on the tie q1 = q2 = q3
J_TIE = [[0, 0, 0, 1], [0, 0, 0, 1], [0, 0, 0, 1], [-1, -1, -1, 0]]


def _max3(fn=sp.Max) -> ph.PHSystem:
    H = fn(q1, q2, q3) - (q1 + q2 + q3) / 2 + p**2 / 2
    return ph.PHSystem("max3", (q1, q2, q3, p), H, J=J_TIE)


def test_the_tie_of_three_is_a_solution_along_which_H_rises():
    """The independent truth: x(t) = (-t, -t, -t, -1) solves x' = f(x) (sympy's gradient at the
    tie weighs each q by Heaviside(0) = 1/2, so p' = -(3/2 - 3/2) = 0), and along it
    H = Max(-t, -t, -t) + 3 t / 2 + 1/2 = 1/2 + t/2 rises: so dH/dt <= 0 is false."""
    s = _max3()
    f = sp.Matrix(s.dynamics)
    for t in (0.5, 1.0, 3.0):
        pt = {q1: -t, q2: -t, q3: -t, p: -1}
        assert [float(v) for v in f.subs(pt)] == [-1.0, -1.0, -1.0, 0.0]
        assert float(s.hamiltonian.subs(pt)) == pytest.approx(0.5 + t / 2)


@pytest.mark.parametrize("fn", [sp.Max, sp.Min])
def test_max_or_min_of_three_states_is_not_proved(fn):
    """Was PROVED dH/dt <= 0 (from the structure: (J - R) grad H with R = 0)."""
    res = ph.verify(_max3(fn))
    assert res.status is not ph.Status.PROVED
    dH = next(c for c in res.checks if c.claim.startswith("dH/dt"))
    assert dH.status is ph.Status.INCONCLUSIVE
    assert f"{fn.__name__} of three or more functions of the states" in dH.reason


def test_max_of_three_with_a_port_is_not_proved_passive():
    """H = Max(q1, q2, q3), x' = g u with g = (1, 1, 1): from 0 with u = -1, x = (-t, -t, -t),
    H(2) - H(0) = -2 while the supply y u integrates to -3 (y = g^T grad H = 3/2)."""
    s = ph.PHSystem("max3port", (q1, q2, q3), sp.Max(q1, q2, q3), J=sp.zeros(3), ports={"u": [[1], [1], [1]]})
    y = (s.ports["u"].g.T * sp.Matrix(s.grad_H)).subs({q1: -1, q2: -1, q3: -1})
    assert y[0] == sp.Rational(3, 2)
    assert ph.verify(s).status is not ph.Status.PROVED


def test_a_network_of_max3_agents_is_not_proved_on_every_graph():
    agent = ph.PHSystem(
        "agent",
        (q1, q2, q3, p),
        sp.Max(q1, q2, q3) - (q1 + q2 + q3) / 2 + p**2 / 2,
        J=J_TIE,
        ports={"f": [[0], [0], [0], [1]]},
    )
    spring = ph.PHSystem("spring", (z,), k * z**2 / 2, J=[[0]], ports={"in": [[1]]}, params=(k,))
    net = ph.network(nx.path_graph(3), nodes=agent, edges=spring, node_port="f", edge_port="in")
    assert ph.verify(net).status is not ph.Status.PROVED


def test_kinks_whose_gradient_is_a_subgradient_stay_proved():
    """Abs and Max / Min of two (sign(0) = 0; 1/2, 1/2) and a Max of three of which only two
    depend on the states: where a solution stays on the kink the tied functions have the same
    rate, and the gradient gives it (a tie with a constant has rate 0)."""
    H = sp.Abs(q1) + sp.Max(q2, q3) + sp.Min(q1, q2, 0) + p**2 / 2 + q1**2 + q2**2 + q3**2
    s = ph.PHSystem("kinks", (q1, q2, q3, p), H, J=J_TIE, R=sp.diag(0, 0, 0, 1))
    assert ph.verify(s).status is ph.Status.PROVED


def test_a_nonzero_state_that_crosses_zero_is_reported_by_simulate():
    """A state declared nonzero lives on two half-lines: the claim dH/dt <= 0 holds there (the
    result names the domain), but q' = p = 1 carries q from -1 through 0, where
    H = p^2/2 + 5 Abs(q)/q jumps by 10 (independently: H(q = -0.5) = -4.5, H(q = 0.5) = 5.5).
    The simulation warned of nothing before."""
    qn = sp.Symbol("q", real=True, nonzero=True)
    H = p**2 / 2 + 5 * sp.Abs(qn) / qn
    assert float(H.subs({qn: -0.5, p: 1})) == -4.5 and float(H.subs({qn: 0.5, p: 1})) == 5.5
    s = ph.PHSystem("nz", (qn, p), H, J=[[0, 1], [-1, 0]])
    res = ph.verify(s)
    assert res.domain == ("q != 0",) and "on the declared domain: q != 0" in str(res)
    with pytest.warns(ph.PHSymWarning, match=r"q changes sign between t = .* passes through 0"):
        ph.simulate(s, [-1.0, 1.0], [0.0, 0.5, 1.5, 2.0])
    # an output at q ~ -1e-15, within the integrator's error of 0, between the two signs
    with pytest.warns(ph.PHSymWarning, match=r"q changes sign between t = 0 and t = 2"):
        ph.simulate(s, [-1.0, 1.0], [0.0, 1.0, 2.0])


def test_a_nonzero_state_that_stays_on_its_side_is_not_reported():
    qn = sp.Symbol("q", real=True, nonzero=True)
    s = ph.PHSystem("nz", (qn, p), p**2 / 2 + qn**2 / 2, J=[[0, 1], [-1, 0]], R=sp.diag(0, 1))
    with warnings.catch_warnings():
        warnings.simplefilter("error", ph.PHSymWarning)
        ph.simulate(s, [1.0, 0.1], [0.0, 0.5, 1.0])


# ---------------------------------------------------------------------------
# a user's heterogeneous network: names in the unrolled composition and in a refutation

m, c = sp.symbols("m c", positive=True)
qa, pa = sp.symbols("q p", real=True)


def _agent(damping=c) -> ph.PHSystem:
    return ph.PHSystem(
        "agent",
        (qa, pa),
        pa**2 / (2 * m) + qa**2 / 2,
        J=[[0, 1], [-1, 0]],
        R=sp.diag(0, damping),
        ports={"f": [[0], [1]]},
        params=(m, c),
    )


def _maxwell() -> ph.PHSystem:
    return ph.PHSystem("spring", (z,), k * z**2 / 2, J=[[0]], ports={"in": [[1]]}, params=(k,))


def test_unrolled_names_a_part_used_once_by_its_index_when_its_states_clash():
    """Three copies of one agent and one other agent of the same symbols were q_1, ..., q_3
    and q: the counterexamples mixed p with p_1."""
    a, leaky = _agent(), ph.PHSystem("leaky", (qa, pa), pa**2 / 2 + qa**2 / 2, J=[[0, 1], [-1, 0]],
                                       R=sp.diag(1, 1), ports={"f": [[0], [1]]})  # fmt: skip
    net = ph.network(nx.path_graph(4), nodes=[a, a, a, leaky], edges=_maxwell(), node_port="f",
                     edge_port="in", unrolled=True)  # fmt: skip
    names = [s.name for s in net.states]
    assert names[:8] == ["q_1", "p_1", "q_2", "p_2", "q_3", "p_3", "q_4", "p_4"]
    # a function of the node, as the docstring allows (was refused with unrolled=True)
    f = ph.network(nx.path_graph(4), nodes=lambda i: leaky if i == 3 else a, edges=_maxwell(),
                   node_port="f", edge_port="in", unrolled=True)  # fmt: skip
    assert [s.name for s in f.states] == names
    # a function that builds a fresh system for every node (the templated network takes it)
    fresh = ph.network(nx.path_graph(3), nodes=lambda i: _agent(), edges=_maxwell(), node_port="f",
                       edge_port="in", unrolled=True)  # fmt: skip
    assert [s.name for s in fresh.states][:6] == ["q_1", "p_1", "q_2", "p_2", "q_3", "p_3"]


def test_a_refuted_type_is_named_as_the_template_names_it_with_its_nodes():
    """ph.substitute keeps the name 'agent': the template calls the negative-damping copy
    'agent_', and the refutation named 'agent', the good type, with no node."""
    good = _agent()
    bad = ph.substitute(good, {c: -c})
    assert bad.name == good.name
    nodes = [bad if i == 6 else good for i in range(10)]
    net = ph.network(nx.path_graph(10), nodes=nodes, edges=_maxwell(), node_port="f", edge_port="in")
    res = ph.verify(net)
    assert res.status is ph.Status.REFUTED
    bad_check = next(ch for ch in res.checks if ch.status is ph.Status.REFUTED)
    assert "node type 'agent_' (node 7)" in bad_check.reason, bad_check.reason
    assert bad_check.claim.endswith("(node type 'agent_')")


# ---------------------------------------------------------------------------
# a kink of H with dynamics that jump there: Filippov sliding (review of session 15)


def test_a_kink_of_H_where_J_jumps_is_not_proved():
    """H = Max(q1, q2), J = [[0, s], [-s, 0]] with s = -sign(q1 - q2): on either side the
    solution runs into the tie q1 = q2, then slides along it (Filippov's solution, which the
    integrators follow) with velocity (1/2, 1/2), the combination of the sides' fields that keeps
    q1 = q2, so H = q1 rises as t/2. Was PROVED dH/dt <= 0 (J skew on each side)."""
    s_ = -sp.sign(q1 - q2)
    sys_ = ph.PHSystem("slide", (q1, q2), sp.Max(q1, q2), J=[[0, s_], [-s_, 0]])
    # the independent truth: the field just above the tie (q1 > q2) is (0, 1), just below (1, 0):
    # both point into it, so the solution slides along it with (1/2, 1/2), and H = q1 rises at 1/2
    f = sp.Matrix(sys_.dynamics)
    assert list(f.subs({q1: 1.001, q2: 1})) == [0, 1] and list(f.subs({q1: 1, q2: 1.001})) == [1, 0]
    res = ph.verify(sys_)
    assert res.status is not ph.Status.PROVED
    dH = next(c for c in res.checks if c.claim.startswith("dH/dt"))
    assert "H has a kink (Max) and J may jump" in dH.reason


def test_a_jump_of_J_with_a_smooth_H_stays_proved():
    """With a smooth H the rate on either side and on any combination is -grad H^T R grad H."""
    s_ = sp.sign(q1 - q2)
    sys_ = ph.PHSystem("switch", (q1, q2), (q1**2 + q2**2) / 2, J=[[0, s_], [-s_, 0]], R=sp.diag(1, 1))
    assert ph.verify(sys_).status is ph.Status.PROVED
