"""Soundness of reused certificates (issue 12, part 1): no PROVED for matrices that were
not themselves proved -- through a coordinate change that leaves the base's domain, a
copy made with :func:`dataclasses.replace`, or a hand-made ``derivation=``.

Every REFUTED here is checked against its witness at 50 digits by the verifier; the
tests also re-evaluate the witnesses they name.
"""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
import sympy as sp
from hypothesis import given, settings
from hypothesis import strategies as st

import phsym as ph
from phsym.models.components import mass, mass_spring_damper, spring

P, R_, I_ = ph.Status.PROVED, ph.Status.REFUTED, ph.Status.INCONCLUSIVE


def _heat():
    T = sp.Symbol("T", positive=True)
    C, c, T0 = sp.symbols("C c T0", positive=True)
    base = ph.PHSystem("heat", (T,), C * T**2 / 2, J=[[0]], R=[[c * T]], ports={}, params=(C, c, T0))
    return base, (T, C, c, T0)


# ---------------------------------------------------------------------------
# 1a: change_coordinates must respect the old states' assumptions


def test_shift_out_of_a_positive_domain_is_refuted():
    base, (T, C, c, T0) = _heat()
    th = sp.Symbol("theta", real=True)
    shifted = ph.change_coordinates(base, (th,), {T: th + T0})  # R' = c (theta + T0)
    res = ph.verify(shifted)
    assert res.status is R_
    ce = res.check("R >= 0").counterexample
    # the witness is genuine: theta < -T0 there
    assert ce[th] + ce[T0] < 0
    assert "congruence" not in str(res.certificate or "")


def test_map_into_the_positive_domain_is_still_proved():
    base, (T, C, c, T0) = _heat()
    s = sp.Symbol("s", real=True)
    res = ph.verify(ph.change_coordinates(base, (s,), {T: sp.exp(s)}))
    assert res.status is P
    assert "congruence" in res.certificate.methods()


def test_positive_new_state_keeps_the_congruence_proof():
    base, (T, C, c, T0) = _heat()
    th = sp.Symbol("theta", positive=True)
    res = ph.verify(ph.change_coordinates(base, (th,), {T: th + T0}))
    assert res.status is P
    assert "congruence" in res.certificate.methods()


def test_squeeze_film_damper_shifted_gap_is_refuted():
    # R = diag(0, c/g^3) on a positive gap g; g = z + g0 with z real leaves the domain
    g = sp.Symbol("g", positive=True)
    p = sp.Symbol("p", real=True)
    m, k, c, g0 = sp.symbols("m k c g0", positive=True)
    base = ph.PHSystem(
        "squeeze",
        (p, g),
        p**2 / (2 * m) + k * g**2 / 2,
        J=[[0, -1], [1, 0]],
        R=[[c / g**3, 0], [0, 0]],
        params=(m, k, c, g0),
    )
    assert ph.verify(base).status is P
    z = sp.Symbol("z", real=True)
    shifted = ph.change_coordinates(base, (p, z), {p: p, g: z + g0})
    res = ph.verify(shifted)
    assert res.status is R_
    ce = res.check("R >= 0").counterexample
    assert ce[z] + ce[g0] < 0


def test_verify_dynamics_with_a_shifted_form_is_not_proved():
    base, (T, C, c, T0) = _heat()
    th = sp.Symbol("theta", real=True)
    shifted = ph.change_coordinates(base, (th,), {T: th + T0})
    res = ph.verify_dynamics(shifted.dynamics, (th,), shifted.hamiltonian, shifted.params, form=shifted)
    assert res.status is R_
    (ce,) = [c_.counterexample for c_ in res.checks]
    value = sp.N((-c * (th + T0) * (C * (th + T0)) ** 2).subs({k: sp.Rational(v) for k, v in ce.items()}), 30)
    assert value > 0  # dH/dt > 0 at the witness


# ---------------------------------------------------------------------------
# 1b: a copy with a changed field never inherits the parts' proofs


def _derived_systems():
    msd = mass_spring_damper()
    m, k, c = msd.params
    q, p = msd.states
    Q, Pm = sp.symbols("Q P", real=True)
    d = sp.Symbol("d", positive=True)
    s1 = spring("s1")
    return {
        "substitute": ph.substitute(msd, {m: 2}),
        "damper": ph.add_damper(msd, msd.port("force"), [[d]], params=(d,)),
        "coordinates": ph.change_coordinates(msd, (Q, Pm), {q: Q, p: Pm}),
        "interconnect": _msd_with_mass(),
        "rename": ph.rename(msd, "r"),
        "network": ph.network(
            ph.line_incidence(3), nodes=mass("m"), edges=s1, node_port="force", edge_port="in", unrolled=True
        ),
        "damped network": _damped_network(),
    }


def _msd_with_mass():
    a, m1 = ph.rename(mass_spring_damper(), "a"), mass("m1")
    return ph.interconnect(a, m1, connections=[(m1.port("force"), a.port("force"))])


def _damped_network():
    d = sp.Symbol("d", positive=True)
    p_ = sp.Symbol("p", real=True)
    m = sp.Symbol("m", positive=True)
    node = ph.PHSystem("node", (p_,), p_**2 / (2 * m), [[0]], ports={"f": [[1]], "drag": [[1]]}, params=(m,))
    net = ph.network(
        ph.ring_incidence(3), nodes=node, edges=spring("s"), node_port="f", edge_port="in", unrolled=True
    )
    ports = [net.port(f"node_{i}.drag") for i in (1, 2, 3)]
    return ph.add_damper(net, ports, sp.eye(3) * d, params=(d,))


def _negate_R(sys):
    R = sp.Matrix(sys.R)
    i = next(i for i in range(sys.n) if R[i, i] != 0) if any(R[i, i] != 0 for i in range(sys.n)) else 0
    R[i, i] = -1 - sp.Abs(R[i, i])  # strictly negative, whatever R was
    return R


@pytest.mark.parametrize("kind", list(_derived_systems()))
def test_replaced_R_is_refuted(kind):
    sys = _derived_systems()[kind]
    assert ph.verify(sys).status is P
    bad = dataclasses.replace(sys, R=_negate_R(sys))
    res = ph.verify(bad)
    assert res.status is R_, str(res)
    assert res.check("R >= 0").status is R_


@pytest.mark.parametrize("kind", list(_derived_systems()))
def test_replaced_J_entry_is_refuted(kind):
    sys = _derived_systems()[kind]
    if sys.n < 2:
        pytest.skip("needs two states")  # pragma: no cover - every case has two or more
    J = sp.Matrix(sys.J)
    J[0, 1] = J[0, 1] + 2
    bad = dataclasses.replace(sys, J=J)
    res = ph.verify(bad)
    assert res.status is R_, str(res)
    assert res.check("J + J^T = 0").status is R_


@pytest.mark.parametrize("kind", list(_derived_systems()))
def test_unchanged_copy_still_cites_the_parts(kind):
    sys = _derived_systems()[kind]
    copy = dataclasses.replace(sys, name="copy")
    assert copy.derivation.reproduces(copy)
    assert ph.verify(copy).status is P


def test_replaced_hamiltonian_is_proved_from_the_new_matrices():
    # H changed: J, R unchanged, so the structure still holds; but H >= 0 must be re-proved
    sub = ph.substitute(mass_spring_damper(), {mass_spring_damper().params[0]: 2})
    q, p = sub.states
    bad = dataclasses.replace(sub, hamiltonian=p**2 / 4 - q**2)
    assert not bad.derivation.reproduces(bad)
    res = ph.verify(bad, require_lower_bound=True)
    assert res.check("H >= 0").status is R_


def test_hand_made_derivation_is_not_trusted():
    msd = mass_spring_damper()
    q, p = msd.states
    m, k, c = msd.params
    forged = ph.PHSystem(
        "forged",
        msd.states,
        msd.hamiltonian,
        J=[[0, 1], [-1, 0]],
        R=[[0, 0], [0, -c]],
        ports={"force": [[0], [1]]},
        params=msd.params,
        derivation=ph.Substitution((msd,), {}),
    )
    res = ph.verify(forged)
    assert res.status is R_
    # the bare base class and foreign objects are not recipes either
    for d in (ph.Derivation((msd,)), object()):
        f2 = dataclasses.replace(forged, derivation=d)
        assert ph.verify(f2).status is R_


def test_stale_derivation_is_reported_in_the_certificate():
    sub = ph.substitute(mass_spring_damper(), {mass_spring_damper().params[0]: 2})
    c = sub.params[-1]
    other = dataclasses.replace(sub, R=[[0, 0], [0, 2 * c]])
    res = ph.verify(other)
    assert res.status is P
    assert "does not reproduce" in str(res.certificate)


# ---------------------------------------------------------------------------
# assumptions of substituted values


def test_substitution_needs_every_assumption_of_the_parameter():
    # a nonzero (not positive) parameter: the value 0 breaks "nonzero", so no carry-over
    a = sp.Symbol("a", real=True, nonzero=True)
    x = sp.Symbol("x", real=True)
    base = ph.PHSystem("nz", (x,), x**2 / 2, J=[[0]], R=[[a**2]], params=(a,))
    sub0 = ph.substitute(base, {a: 0})
    res = ph.verify(sub0)
    assert res.status is P
    assert "instance" not in str(res.certificate)
    sub2 = ph.substitute(base, {a: -3})
    assert "instance" in str(ph.verify(sub2).certificate)


# ---------------------------------------------------------------------------
# 1c: property: perturb one entry of any derived system; never PROVED when a witness exists


def _witness_exists(sys) -> bool:
    """Numerically: is R indefinite or J not skew somewhere (random points, 50 digits)?"""
    rng = np.random.default_rng(0)
    syms = sorted(sys.R.free_symbols | sys.J.free_symbols, key=lambda s: s.name)
    for _ in range(200):
        vals = {
            s: sp.Rational(float(rng.uniform(0.01, 10) if s.is_positive else rng.normal() * 5)) for s in syms
        }
        A = np.array(sys.R.subs(vals).evalf(30), dtype=float)
        if np.linalg.eigvalsh((A + A.T) / 2)[0] < -1e-9:
            return True
        S = sys.J + sys.J.T
        if any(abs(float(e.subs(vals).evalf(30))) > 1e-9 for e in S):
            return True
    return False


@settings(max_examples=40, deadline=None)
@given(
    kind=st.sampled_from(sorted(_derived_systems())),
    which=st.sampled_from(["J", "R"]),
    i=st.integers(0, 5),
    j=st.integers(0, 5),
    delta=st.sampled_from([-3, -1, 1, 2, sp.Rational(1, 2)]),
)
def test_perturbed_derived_systems_are_never_wrongly_proved(kind, which, i, j, delta):
    sys = _derived_systems()[kind]
    n = sys.n
    i, j = i % n, j % n
    M = sp.Matrix(getattr(sys, which))
    M[i, j] = M[i, j] + delta
    if which == "R" and i != j:
        M[j, i] = M[j, i] + delta  # keep R symmetric so construction accepts it
    try:
        bad = dataclasses.replace(sys, **{which: M})
    except ph.ModelError:
        return  # rejected at construction: fine
    res = ph.verify(bad)
    if res.status is P:
        assert not _witness_exists(bad), f"{kind}: PROVED although a witness exists\n{res}"


# ---------------------------------------------------------------------------
# 4: networks are proved per type of part, not per copy


def _agent():
    px, py = sp.symbols("px py", real=True)
    m, c = sp.symbols("m c", positive=True)
    return ph.PHSystem(
        "drone",
        (px, py),
        (px**2 + py**2) / (2 * m),
        [[0, 0], [0, 0]],
        R=[[c, 0], [0, c]],
        ports={"f": sp.eye(2)},
        params=(m, c),
    )


def _coupling(name, k):
    zx, zy = sp.symbols("zx zy", real=True)
    kk = sp.Symbol(k, positive=True)
    H = kk * (zx**2 + zy**2) / 2 + kk * zx**4 / 4
    return ph.PHSystem(name, (zx, zy), H, [[0, 0], [0, 0]], ports={"in": sp.eye(2)}, params=(kk,))


def _star(n_agents: int):
    import networkx as nx

    G = nx.star_graph(n_agents - 1)
    # two coupling types, each declared afresh per edge (as a user's factory would)
    edges = [
        ph.rename(_coupling("soft", "ka") if i % 2 else _coupling("stiff", "kb"), f"e{i}")
        for i in range(n_agents - 1)
    ]
    return ph.network(G, nodes=_agent(), edges=edges, node_port="f", edge_port="in", unrolled=True)


def test_network_certificate_and_work_do_not_grow_with_n(monkeypatch):
    import importlib

    v = importlib.import_module("phsym.verify")

    calls = {"psd": 0, "nonneg": 0}
    real_psd, real_nonneg = v.check_psd, v.check_nonnegative

    def count_psd(*a, **k):
        calls["psd"] += 1
        return real_psd(*a, **k)

    def count_nonneg(*a, **k):
        calls["nonneg"] += 1
        return real_nonneg(*a, **k)

    monkeypatch.setattr(v, "check_psd", count_psd)
    monkeypatch.setattr(v, "check_nonnegative", count_nonneg)
    out = {}
    for n in (5, 120):
        v._matrix_structure.cache_clear()
        v._hamiltonian_bound.cache_clear()
        calls.update(psd=0, nonneg=0)
        res = ph.verify(_star(n), require_lower_bound=True)
        assert res.status is P, str(res)
        out[n] = (len(str(res.certificate).splitlines()), dict(calls), res.certificate)
    assert out[5][0] == out[120][0]  # the same certificate size
    assert out[5][1] == out[120][1]  # the same number of leaf proofs: one per type
    text = str(out[120][2])
    assert "120 renamed copies of 'drone'" in text
    assert "60 renamed copies of 'stiff'" in text and "59 renamed copies of 'soft'" in text
    # H >= 0 follows from the parts (a sum of parts' Hamiltonians, one proof per type)
    assert "H = sum of 239 parts' Hamiltonians" in text


def test_network_with_one_non_passive_type_is_refuted():
    px, py = sp.symbols("px py", real=True)
    m, c = sp.symbols("m c", positive=True)
    bad = ph.PHSystem(
        "pump",
        (px, py),
        (px**2 + py**2) / (2 * m),
        [[0, 0], [0, 0]],
        R=[[-c, 0], [0, c]],
        ports={"f": sp.eye(2)},
        params=(m, c),
    )
    nodes = [_agent() if i else bad for i in range(6)]
    nodes = [ph.rename(s, str(i)) for i, s in enumerate(nodes)]
    net = ph.network(
        ph.line_incidence(6),
        nodes=nodes,
        edges=_coupling("soft", "ka"),
        node_port="f",
        edge_port="in",
        unrolled=True,
    )
    res = ph.verify(net)
    assert res.status is R_
    assert "pump" in res.check("R >= 0").reason
