"""Soundness of trusted derivations and of declarations (review findings 05, 08 and 10).

- Finding 05: a sealed composite was trusted by identity while its derivation's mappings were
  plain dicts, so editing ``derivation.values`` (or ``phi``) after construction turned a
  REFUTED system into a PROVED one. Derivations are now immutable, and a sealed system is
  trusted only while it, its derivation and its parts hold the objects they were sealed with.
  Every tampering route below must end in a verdict from the system's own matrices (or an
  error), never in the parts' cited PROVED.
- Finding 08: a Controller accepted a law using a velocity when the velocity was also listed as
  a parameter; a velocity declared in any other role is now refused, by name.
- Finding 10: a state declared ``integer=True`` got a PROVED that held only on the integer
  lattice (``binomial(n, 2) >= 0``), though the flow leaves the integers at once. States with
  discrete assumptions are refused wherever states are declared; parameters may be integer.
"""

from __future__ import annotations

import pickle

import pytest
import sympy as sp

import phsym as ph
from phsym.models.components import mass, mass_spring_damper, spring

P, R_ = ph.Status.PROVED, ph.Status.REFUTED


# ---------------------------------------------------------------------------
# finding 05: derivations cannot be edited after their system was sealed


def _negative_damper() -> tuple[ph.PHSystem, sp.Symbol]:
    """substitute(msd, {c: -1}): R = [[0, 0], [0, -1]], refuted from its own matrices."""
    msd = mass_spring_damper()
    c = msd.params[2]
    return ph.substitute(msd, {c: -1}), c


def _outside_coordinates() -> tuple[ph.PHSystem, sp.Symbol, sp.Symbol]:
    """R = [[x]] on x > 0, changed to a real X with x = X: R' = [[X]], refuted at X < 0."""
    x = sp.Symbol("x", positive=True)
    X = sp.Symbol("X", real=True)
    base = ph.PHSystem("b", (x,), x**2 / 2, J=[[0]], R=[[x]])
    return ph.change_coordinates(base, (X,), {x: X}), x, X


def test_substitution_values_are_read_only():
    bad, c = _negative_damper()
    with pytest.raises(TypeError):
        bad.derivation.values[c] = 1
    assert bad.derivation.values[c] == -1
    assert ph.verify(bad).status is R_


def test_coordinate_change_phi_is_read_only():
    cb, x, X = _outside_coordinates()
    with pytest.raises(TypeError):
        cb.derivation.phi[x] = X**2 + 1
    res = ph.verify(cb)
    assert res.status is R_ and cb.R == sp.Matrix([[X]])


def test_interconnection_offsets_and_renaming_mapping_are_read_only():
    m1, s = mass("m1"), spring("s")
    net = ph.interconnect(m1, s, connections=[(m1.port("force"), s.port("in"))])
    with pytest.raises(TypeError):
        net.derivation.offsets["s"] = 0
    copy = ph.rename(m1, "2")
    with pytest.raises(TypeError):
        copy.derivation.mapping[copy.states[0]] = m1.states[0]


def test_a_derivation_copies_the_mapping_it_is_given():
    msd = mass_spring_damper()
    c = msd.params[2]
    given = {c: -1}
    d = ph.Substitution((msd,), given)
    given[c] = 1  # the caller's dict is not the derivation's
    assert d.values == {c: -1}


def test_swapped_derivation_field_is_not_trusted():
    """object.__setattr__ gets past a frozen dataclass; the seal notices the new object."""
    bad, c = _negative_damper()
    object.__setattr__(bad.derivation, "values", {c: 1})
    assert not bad.derivation.reproduces(bad)
    assert ph.verify(bad).status is R_

    cb, x, X = _outside_coordinates()
    object.__setattr__(cb.derivation, "phi", {x: X**2 + 1})
    assert ph.verify(cb).status is R_


def test_swapped_matrix_of_a_sealed_system_is_not_trusted():
    msd = mass_spring_damper()
    c = msd.params[2]
    good = ph.substitute(msd, {c: 1})
    object.__setattr__(good, "R", sp.ImmutableMatrix([[0, 0], [0, -1]]))
    assert not good.derivation.reproduces(good)
    assert ph.verify(good).status is R_


def test_swapped_matrix_of_a_part_is_not_trusted():
    """The composite was built from a part with R = [[-1]]; making the part look passive
    afterwards must not let the composite cite the part's new proof."""
    x = sp.Symbol("x", real=True)
    part = ph.PHSystem("a", (x,), x**2 / 2, J=[[0]], R=[[-1]])
    copy = ph.rename(part, "2")
    object.__setattr__(part, "R", sp.ImmutableMatrix([[1]]))
    assert copy.R == sp.Matrix([[-1]])
    assert not copy.derivation.reproduces(copy)
    assert ph.verify(copy).status is R_


def test_a_recipe_must_reproduce_the_fields_verify_reads():
    """Fields the operation derives itself (offsets here) must match the rebuilt recipe's."""
    m1, s = mass("m1"), spring("s")
    net = ph.interconnect(m1, s, connections=[(m1.port("force"), s.port("in"))])
    assert net.derivation.reproduces(net)
    object.__setattr__(net.derivation, "offsets", {"m1": 1, "s": 0})
    assert not net.derivation.reproduces(net)


def test_unpickled_derivation_is_read_only_and_still_trusted():
    msd = mass_spring_damper()
    m, k, c = msd.params
    heavy = ph.substitute(msd, {m: 2})
    again = pickle.loads(pickle.dumps(heavy))
    with pytest.raises(TypeError):
        again.derivation.values[m] = -2
    assert again.derivation.values == {m: 2}
    assert again.derivation.reproduces(again)
    assert ph.verify(again).status is P
    bad = pickle.loads(pickle.dumps(_negative_damper()[0]))
    assert ph.verify(bad).status is R_


# ---------------------------------------------------------------------------
# finding 08: a velocity listed as a parameter (or measurement, or state) launders it past
# the information-pattern check


@pytest.mark.parametrize("role", ["parameter", "measurement", "state"])
def test_velocity_declared_in_another_role_is_refused(role):
    q, v, k = sp.symbols("q v k", real=True)
    law = sp.Matrix([-k * q - v])
    kwargs = {"params": (k,), "velocities": {v}, "law": law}
    if role == "parameter":
        kwargs["params"] = (k, v)
    elif role == "measurement":
        kwargs["measurements"] = (q, v)
    else:
        kwargs.update(states=(v,), dynamics={v: 0})
    kwargs.setdefault("measurements", (q,))
    with pytest.raises(ph.ModelError, match=rf"v is declared a velocity and a {role}") as err:
        ph.Controller("pd", **kwargs)
    assert any("cannot also be a" in p for p in err.value.problems)


def test_information_pattern_never_allows_a_velocity():
    q, v, k = sp.symbols("q v k", real=True)
    law = {1: sp.Matrix([-k * q - v])}
    for signals, params in (({1: {q}}, {k, v}), ({1: {q, v}}, {k})):
        viol = ph.information_violations(law, signals, params, velocities={v})
        assert viol == ["law of agent 1 uses v (a velocity), which it does not measure"]
        with pytest.raises(ph.ModelError, match=r"uses v \(a velocity\)"):
            ph.check_information_pattern(law, signals, params, velocities={v})


def test_controller_rates_and_initial_values_are_read_only():
    """The law and rates were checked at construction; a rate edited afterwards (to use a
    velocity) would reach the generated C unchecked."""
    q, xc, v, a, k = sp.symbols("q x_c v a k", real=True)
    c = ph.Controller(
        "pd", (q,), states=(xc,), law=sp.Matrix([-k * xc]), dynamics={xc: -a * (xc + q)}, params=(a, k),
        initial={xc: q}, velocities={v},
    )  # fmt: skip
    with pytest.raises(TypeError):
        c.dynamics[xc] = v
    with pytest.raises(TypeError):
        c.initial[xc] = v
    back = pickle.loads(pickle.dumps(c))
    assert back.dynamics == {xc: -a * (xc + q)} and back.initial == {xc: q}
    assert back.rate_matrix() == c.rate_matrix()


# ---------------------------------------------------------------------------
# finding 10: states move continuously; discrete assumptions on a state are refused


def _discrete_states():
    return [
        (sp.Symbol("n", integer=True), "integer"),
        (sp.Symbol("n", rational=True), "rational"),
        (sp.Symbol("n", prime=True), "prime"),
        (sp.Symbol("n", even=True), "even"),
        (sp.Symbol("n", odd=True), "odd"),
        (sp.Symbol("n", positive=True, integer=False), "integer=False"),
        (sp.Symbol("n", nonnegative=True, nonpositive=True), "zero"),
    ]


@pytest.mark.parametrize("n,what", _discrete_states(), ids=[w for _, w in _discrete_states()])
def test_phsystem_refuses_a_discrete_state(n, what):
    p = sp.Symbol("p", real=True)
    with pytest.raises(ph.ModelError, match=rf"states: n is declared {what}, but a state moves continuously"):
        ph.PHSystem("s", (n, p), (n**2 + p**2) / 2, J=[[0, 1], [-1, 0]], R=[[sp.binomial(n, 2), 0], [0, 0]])


def test_the_reproducer_of_finding_10_is_refused_and_its_real_version_refuted():
    n = sp.Symbol("n", integer=True)
    x, p = sp.symbols("x p", real=True)
    R = [[sp.binomial(n, 2), 0], [0, 0]]
    with pytest.raises(ph.ModelError, match=r"declare it real \(optionally positive"):
        ph.PHSystem("s", (n, p), (n**2 + p**2) / 2, J=[[0, 1], [-1, 0]], R=R)
    # on the real line the flow actually moves on, R[0,0] = binomial(1/2, 2) = -1/8 < 0
    real = ph.PHSystem("s", (x, p), (x**2 + p**2) / 2, J=[[0, 1], [-1, 0]], R=sp.Matrix(R).xreplace({n: x}))
    assert ph.verify(real, time_limit=30).status is R_


def test_only_states_must_be_continuous():
    """Sign assumptions on states and integer parameters stay allowed."""
    x = sp.Symbol("x", positive=True)
    y = sp.Symbol("y", nonnegative=True)
    z = sp.Symbol("z", real=True, nonzero=True)
    k = sp.Symbol("k", integer=True, positive=True)
    n = sp.Symbol("n", integer=True)
    s = ph.PHSystem("s", (x, y, z), k * (x**2 + y**2 + z**2) / 2, J=sp.zeros(3), params=(k,))
    assert s.n == 3
    with pytest.raises(ph.ModelError, match=r"states: n is declared integer") as err:
        ph.PHSystem("s", (x, n), k * (x**2 + n**2) / 2, J=sp.zeros(2), params=(k,))
    assert len(err.value.problems) == 1  # k is not named


def test_vector_field_and_kernels_refuse_a_discrete_state():
    n = sp.Symbol("n", integer=True)
    q, p, a, yh, yt = sp.symbols("q p a yh yt", real=True)
    with pytest.raises(ph.ModelError, match=r"states: n is declared integer"):
        ph.VectorField("f", (n,), [-n])
    node = ph.NodeKernel((q, p), (a,), [p, a], [p])
    edge = ph.EdgeKernel((q,), (yh,), (yt,), [yh - yt], [-q], [q])
    with pytest.raises(ph.ModelError, match=r"node.states: n is declared integer"):
        ph.NetworkTemplate("t", ph.NodeKernel((n, p), (a,), [p, a], [p]), edge)
    with pytest.raises(ph.ModelError, match=r"edge.states: n is declared integer"):
        ph.NetworkTemplate("t", node, ph.EdgeKernel((n,), (yh,), (yt,), [yh - yt], [-n], [n]))
