"""A start state outside its declared domain is refused by ``ph.simulate``, naming the state:
the proofs were made under the states' assumptions (a state declared positive, for an energy
with log q, is proved about q > 0 only)."""

from __future__ import annotations

import numpy as np
import pytest
import sympy as sp

import phsym as ph

q = sp.Symbol("q", positive=True)
p = sp.Symbol("p", real=True)
k, m = sp.symbols("k m", positive=True)
VALUES = {"k": 1.0, "m": 1.0}


def log_spring() -> ph.PHSystem:
    """An oscillator with the convex energy k (q - log q) on q > 0 (its minimum at q = 1)."""
    return ph.PHSystem(
        "logspring", (q, p), p**2 / (2 * m) + k * (q - sp.log(q)), [[0, 1], [-1, 0]], params=(k, m)
    )


def log_agent() -> ph.PHSystem:
    """The log-spring with a force port "f" on its momentum, for networks."""
    return ph.PHSystem(
        "a",
        (q, p),
        p**2 / (2 * m) + k * (q - sp.log(q)),
        [[0, 1], [-1, 0]],
        ports={"f": [[0], [1]]},
        params=(k, m),
    )


def test_a_negative_start_of_a_positive_state_is_refused():
    sys = log_spring()
    assert ph.verify(sys).status is ph.Status.PROVED  # about q > 0
    for bad in (-1.0, 0.0):
        with pytest.raises(ph.ExportError, match=rf"x0: q = {bad!r} violates its assumption positive"):
            ph.simulate(sys, [bad, 0.0], [0.0, 1.0], params=VALUES)
    with pytest.raises(ph.ExportError, match=r"x0: q = -2\.0 violates"):
        ph.simulate(sys, {q: -2.0, p: 0.0}, [0.0, 1.0], params=VALUES)
    run = ph.simulate(sys, [0.5, 0.0], np.linspace(0.0, 1.0, 3), params=VALUES)
    assert np.all(run.x[:, 0] > 0)  # inside the domain it runs (a conservative oscillator)
    assert np.abs(run.H - run.H[0]).max() < 1e-6 * run.H[0]


def test_a_network_state_outside_its_domain_is_refused_by_element():
    z = sp.Symbol("z", real=True)
    spring = ph.PHSystem("s", (z,), z**2 / 2, [[0]], ports={"in": [[1]]})
    agent = log_agent()
    net = ph.network([(0, 1), (1, 2)], agent, spring, "f", "in", shared=True)
    x0 = np.ones(net.n)
    x0[net.state_names.index("q_2")] = -0.5
    with pytest.raises(ph.ExportError, match=r"x0: q_2 = -0.5 violates its assumption positive"):
        ph.simulate(net, x0, [0.0, 1.0], params=VALUES)


def test_a_candidate_point_outside_the_domain_is_refused_not_used_to_refute():
    """verify_dynamics tries the user's candidate points first; a point outside the states'
    declared domain must not refute a claim made on the domain (it did: REFUTED at q = -1)."""
    # q' = -q on q > 0 with H = q: dH/dt = -q <= 0 holds on the domain
    with pytest.raises(ValueError, match=r"outside the declared domain: q = -1\.0 \(declared positive\)"):
        ph.verify_dynamics([-q], (q,), q, candidates=[{q: -1.0}])
    assert ph.verify_dynamics([-q], (q,), q, candidates=[{q: 2.0}]).status is ph.Status.PROVED
    # a real counterexample inside the domain still refutes: q' = +q grows H = q
    r = ph.verify_dynamics([q], (q,), q, candidates=[{q: 2.0}])
    assert r.status is ph.Status.REFUTED


def test_the_vectorised_network_check_says_what_the_one_by_one_check_says():
    """Network.check_states (one numpy test per element state, used by ph.simulate) refuses
    exactly the start states that check_assumptions over the unrolled state symbols refuses,
    with the same messages, on random starts of a network with a positive, a real and a
    nonnegative element state."""
    from phsym.casadi_export import check_assumptions

    z = sp.Symbol("z", nonnegative=True)
    spring = ph.PHSystem("s", (z,), z**2 / 2, [[0]], ports={"in": [[1]]})
    agent = log_agent()
    net = ph.network([(0, 1), (1, 2), (2, 3), (3, 0)], agent, spring, "f", "in", shared=True)
    rng = np.random.default_rng(0)
    refused = 0
    for _ in range(40):
        x = rng.choice([-1.0, 0.0, 0.5, 2.0], size=net.n)

        def msg(check):
            try:
                check()
            except ph.ExportError as e:
                return str(e)
            return None

        one = msg(lambda: check_assumptions(net.states, x.tolist(), label="x0"))  # noqa: B023
        vec = msg(lambda: net.check_states(x))  # noqa: B023
        assert (one is None) == (vec is None)
        if one is not None:
            refused += 1
            assert sorted(one.splitlines()) == sorted(vec.splitlines()), (one, vec)
    assert refused > 30
