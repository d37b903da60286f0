"""Adversarial review 15: networks of a user's own pH agents and couplings.

Each bug test fails at the commit before its fix; the truth is computed independently (the
unrolled balance written out by hand, mpmath values), never with the verifier's own code.
"""

import warnings

import mpmath as mp
import networkx as nx
import numpy as np
import pytest
import sympy as sp

import phsym as ph

q, p, z = sp.symbols("q p z", real=True)
# the Motzkin polynomial: >= 0 everywhere (AM-GM on x^4 y^2, x^2 y^4, 1), not a sum of squares
MOTZKIN = q**4 * p**2 + q**2 * p**4 - 3 * q**2 * p**2 + 1


def _spring() -> ph.PHSystem:
    return ph.PHSystem("spring", (z,), z**2 / 2, J=[[0]], ports={"in": [[1]]})


def _indefinite_agent() -> ph.PHSystem:
    """R = diag(M + p^2, -1) is indefinite everywhere, but grad H = (1, p) never points where
    it is negative: grad H^T R grad H = M + p^2 - p^2 = M >= 0."""
    return ph.PHSystem(
        "agent",
        (q, p),
        q + p**2 / 2,
        J=sp.zeros(2),
        R=[[MOTZKIN + p**2, 0], [0, -1]],
        ports={"f": [[0], [1]]},
    )


# ---------------------------------------------------------------------------
# finding 1: a type whose R >= 0 is refuted and whose dissipation inequality is undecided made
# the network REFUTED ("R >= 0 (node type 'agent')"), though the network's dH/dt <= 0 holds


def test_01_a_refuted_structure_is_no_counterexample_to_the_network():
    # truth, by hand: two agents (tail 0, head 1) and one spring. y_i = p_i, z' = p_1 - p_0,
    # u_0 = z, u_1 = -z; each agent (q, p)' = -R grad H + g u = (-(M + p^2), p + u)
    q0, p0, q1, p1, zz = sp.symbols("q0 p0 q1 p1 zz", real=True)
    M = sp.Lambda((q, p), MOTZKIN)
    f = [-(M(q0, p0) + p0**2), p0 + zz, -(M(q1, p1) + p1**2), p1 - zz, p1 - p0]
    grad = [1, p0, 1, p1, zz]
    dHdt = sp.expand(sum(g * e for g, e in zip(grad, f, strict=True)))
    assert sp.expand(dHdt + M(q0, p0) + M(q1, p1)) == 0  # dH/dt = -M(q0, p0) - M(q1, p1)
    # M >= 0: AM-GM, and no sample below 0 (50 digits)
    rng = np.random.default_rng(15)
    with mp.workdps(50):
        m = sp.lambdify((q, p), MOTZKIN, "mpmath")
        assert min(m(mp.mpf(a), mp.mpf(b)) for a, b in rng.normal(scale=2, size=(2000, 2))) >= 0
        assert m(1, 1) == 0  # the minimum: the inequality is tight, not a strict margin
    agent = _indefinite_agent()
    assert ph.verify(agent).check("R >= 0").status is ph.Status.REFUTED  # the structure is refuted
    for graph in (nx.path_graph(2), nx.star_graph(4)):
        res = ph.verify(ph.network(graph, agent, _spring(), "f", "in"))
        assert res.status is ph.Status.INCONCLUSIVE, res
        assert "R >= 0 refuted" in res.checks[0].reason
        assert res.checks[0].counterexample is None


def test_01_genuine_refutations_of_a_type_still_refute_the_network():
    # the check named is the one that refutes the network (the parent named R >= 0 here).
    # R = diag(0, -1): grad H^T R grad H = -p^2 < 0 at p != 0, a point where the network's
    # dH/dt > 0 (every copy there, the springs at rest); sqrt(z) is not real for z < 0
    bad = ph.PHSystem(
        "bad", (q, p), q**2 / 2 + p**2 / 2, J=[[0, 1], [-1, 0]], R=[[0, 0], [0, -1]], ports={"f": [[0], [1]]}
    )
    res = ph.verify(ph.network(nx.path_graph(3), bad, _spring(), "f", "in"))
    assert res.status is ph.Status.REFUTED
    assert res.checks[0].claim == "dH/dt <= y^T u (node type 'bad')"
    good = ph.PHSystem(
        "good", (q, p), q**2 / 2 + p**2 / 2, J=[[0, 1], [-1, 0]], R=[[0, 0], [0, 1]], ports={"f": [[0], [1]]}
    )
    root = ph.PHSystem("root", (z,), sp.sqrt(z), J=[[0]], ports={"in": [[1]]})
    res = ph.verify(ph.network(nx.path_graph(3), good, root, "f", "in"))
    assert res.status is ph.Status.REFUTED
    assert res.checks[0].claim == "H, J, R, g real (edge type 'root')"


# ---------------------------------------------------------------------------
# finding 2: a deployed controller's first step that failed (NOT_FINITE) still initialised the
# state from that step's measurement and marked it started, against the contract "on any
# error the state is kept": every later step ran from the failed sample's q*


def _tracker() -> ph.Controller:
    """u = -k (x - q) + exp(q), x' = q - x, x(0) = q: exp(q) overflows for q = 1000."""
    x, k = sp.symbols("x k", real=True)
    return ph.Controller(
        "tracker",
        (q,),
        states=(x,),
        law=sp.Matrix([-k * (x - q) + sp.exp(q)]),
        dynamics={x: q - x},
        params=(k,),
        initial={x: q},
    )


def test_02_a_failed_first_step_keeps_the_state(tmp_path):
    from phsym.controller import STATUS_CODES

    lib = ph.CompiledController(
        ph.generate_controller_c(_tracker(), tmp_path, {sp.Symbol("k", real=True): 2.0})
    )
    s = lib.init("tracker")
    status, _ = lib.step("tracker", s, [1000.0], [], 0.1)
    assert status == STATUS_CODES["NOT_FINITE"]
    assert lib.state_values("tracker", s) == [0.0] and s.started == 0  # kept as init left it
    # truth: the next step is the first one, x = q = 0.5 there, u = -2 (0.5 - 0.5) + exp(0.5);
    # then implicit Euler x_1 = (x_0 + dt q) / (1 + dt) = 0.5
    status, (u,) = lib.step("tracker", s, [0.5], [], 0.1)
    assert status == 0
    assert abs(u - float(mp.exp(mp.mpf("0.5")))) < 1e-14
    assert lib.state_values("tracker", s) == [0.5] and s.started == 1


def test_02_a_controller_without_measurements_takes_its_initial_values(tmp_path):
    # x(0) = x0 (a parameter), x' = -x, u = x: the first output is x0
    x, x0 = sp.symbols("x x0", real=True)
    c = ph.Controller(
        "free", (), states=(x,), law=sp.Matrix([x]), dynamics={x: -x}, params=(x0,), initial={x: x0}
    )
    lib = ph.CompiledController(ph.generate_controller_c(c, tmp_path, {x0: 3.0}))
    s = lib.init("free")
    assert lib.step("free", s, [], [], 0.5) == (0, [3.0])
    assert lib.state_values("free", s) == [2.0]  # implicit Euler: 3 / (1 + 0.5)


# ---------------------------------------------------------------------------
# finding 3: a network refuted by a type's dissipation inequality said its counterexample held
# "(every copy, other states arbitrary)"; with a stiff damper on the edges it does not


def test_03_a_type_refutation_does_not_claim_arbitrary_other_states():
    bad = ph.PHSystem(
        "bad", (q, p), q**2 / 2 + p**2 / 2, J=[[0, 1], [-1, 0]], R=[[0, 0], [0, -1]], ports={"f": [[0], [1]]}
    )
    damped = ph.PHSystem("damped", (z,), z**2 / 2, J=[[0]], R=[[1000]], ports={"in": [[1]]})
    res = ph.verify(ph.network(nx.path_graph(3), bad, damped, "f", "in"))
    assert res.status is ph.Status.REFUTED  # right: copies of 'bad' alone gain energy
    cx = res.checks[0].counterexample
    # truth, by hand: dH/dt = sum_i p_i^2 - 1000 (z_1^2 + z_2^2) (the coupling's power cancels)
    p0 = float(cx[p])
    assert 3 * p0**2 - 1000 * 2 < 0  # at the counterexample with z = +-1 the network loses energy
    assert 3 * p0**2 > 0  # and with z = 0 (or no edges) it gains
    reason = res.checks[0].reason
    assert "other states arbitrary" not in reason
    assert "not at every state of the other elements" in reason


# ---------------------------------------------------------------------------
# finding 4: c_discrete_gradient on a network with external inputs under a linear hold advised
# "for a linear hold use c_implicit or c_rk4", which refuse a network's linear hold too


def test_04_the_network_discrete_gradient_names_what_it_refuses():
    pushed = ph.PHSystem(
        "pushed", (p,), p**2 / 2, [[0]], R=[[1]], ports={"force": [[1]], "push": [[1]]}
    )  # fmt: skip
    net = ph.network([(0, 1)], pushed, _spring(), "force", "in", inputs={"push": [0]})
    ramp = ph.Samples([0.0, 1.0], [0.0, 1.0], hold="linear")
    t, x0 = np.linspace(0.0, 1.0, 11), np.zeros(net.n)
    with pytest.raises(ph.IntegratorError, match="zero-order hold only"):
        ph.simulate(net, x0, t, inputs=ramp, integrator=ph.CFixedStep("implicit", 0.01))
    with pytest.raises(
        ph.IntegratorError, match=r"without external inputs.*cvodes or idas for a linear hold"
    ):
        ph.simulate(net, x0, t, inputs=ramp, integrator=ph.CFixedStep("discrete_gradient", 0.01))


# ---------------------------------------------------------------------------
# finding 5: a network PROVED "dH/dt <= 0 on every graph" on its states' declared domain (q > 0),
# simulated from x0 in that domain, left it without a word, and its H grew from 2.5 to 57


def _leaky_pair() -> ph.Network:
    qp = sp.Symbol("q", positive=True)
    agent = ph.PHSystem("leaky", (qp,), qp**2 / 2, J=[[0]], R=[[qp / (1 + qp**2)]], ports={"f": [[1]]})
    stiff = ph.PHSystem("stiff", (z,), 5 * z**2 / 2, J=[[0]], ports={"in": [[1]]})
    return ph.network(nx.path_graph(2), agent, stiff, "f", "in")


def test_05_a_trajectory_that_leaves_the_declared_domain_is_reported():
    from scipy.integrate import solve_ivp

    net = _leaky_pair()
    assert ph.verify(net).status is ph.Status.PROVED  # on q > 0 (the certificate says so)

    # truth, by hand (tail 0, head 1): q0' = -q0^2/(1 + q0^2) + 5 z, q1' = -q1^2/(1 + q1^2) - 5 z,
    # z' = q1 - q0; for q < 0, R = q / (1 + q^2) < 0 and H = (q0^2 + q1^2 + 5 z^2) / 2 grows
    def f(_t, x):
        q0, q1, zz = x
        return [-(q0**2) / (1 + q0**2) + 5 * zz, -(q1**2) / (1 + q1**2) - 5 * zz, q1 - q0]

    t = np.linspace(0.0, 10.0, 101)
    x0 = [0.1, 0.1, 1.0]
    ref = solve_ivp(f, (0, 10), x0, t_eval=t, method="Radau", rtol=1e-10, atol=1e-12).y.T
    H = (ref[:, 0] ** 2 + ref[:, 1] ** 2 + 5 * ref[:, 2] ** 2) / 2
    assert ref[:, :2].min() < -1 and H.max() > 10 * H[0]
    for integrator in ("cvodes", "c_bdf"):
        with pytest.warns(ph.PHSymWarning, match=r"leaves the states' declared domain: q_2 = .* positive"):
            res = ph.simulate(net, x0, t, integrator=integrator)
        assert np.abs(res.x - ref).max() < 1e-3  # the same formulas, outside the model
    # a trajectory that stays in the domain: no warning
    with warnings.catch_warnings():
        warnings.simplefilter("error", ph.PHSymWarning)
        ph.simulate(net, [1.0, 1.0, 0.0], t, integrator="c_bdf")


def test_05_an_undershoot_within_the_tolerance_is_no_exit():
    # q decays to 0 from above in exact arithmetic (q(t) > 0 for all t); the
    # adaptive methods undershoot by about their atol (-5e-11 measured): not a domain exit
    qp = sp.Symbol("q", positive=True)
    agent = ph.PHSystem("decaying", (qp,), qp**2 / 2, J=[[0]], R=[[5]], ports={"f": [[1]]})
    damper = ph.PHSystem("damper", (z,), z**2 / 2, J=[[0]], R=[[5]], ports={"in": [[1]]})
    net = ph.network(nx.path_graph(3), agent, damper, "f", "in")
    t = np.linspace(0.0, 30.0, 301)
    with warnings.catch_warnings():
        warnings.simplefilter("error", ph.PHSymWarning)
        for integrator in ("cvodes", "c_bdf"):
            res = ph.simulate(net, [1.0, 1.0, 1.0, 0.0, 0.0], t, integrator=integrator)
            assert res.x[:, :3].min() > -1e-9  # the undershoot is within the tolerance
        ph.simulate(agent, [1.0], t)
