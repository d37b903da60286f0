"""Adversarial review 5: new user-declared systems against ``verify``, the matching verifier,
the Gram-matrix and LDL^T provers and networks.

Each bug test fails at the commit before its fix; the truth is computed independently (scipy
on the smooth flow, mpmath values, exact sympy arithmetic), never with the verifier's own code.
"""

import mpmath as mp
import numpy as np
import pytest
import sympy as sp
from scipy.integrate import solve_ivp

import phsym as ph
from phsym.errors import ModelError

P_, R_, I_ = ph.Status.PROVED, ph.Status.REFUTED, ph.Status.INCONCLUSIVE

q, p = sp.symbols("q p", real=True)
J2 = [[0, 1], [-1, 0]]
H2 = (q**2 + p**2) / 2


# ---------------------------------------------------------------------------
# finding 1: an H that jumps (Heaviside, sign, floor, a branch cut of acot/atan2) was PROVED
# dH/dt <= 0; review 3 had closed this for Piecewise only


def _rise(field, H, x0, t_end):
    """H(x(t_end)) - H(x0) on the smooth flow (scipy, rtol 1e-11), H evaluated by mpmath."""
    sol = solve_ivp(lambda t, x: field(*x), (0.0, t_end), x0, rtol=1e-11, atol=1e-12)
    return H(*sol.y[:, -1]) - H(*sol.y[:, 0])


@pytest.mark.parametrize(
    "jump",
    [5 * sp.Heaviside(q - 1), 3 * sp.sign(q - 1), 3 * sp.floor(q), 3 * sp.ceiling(q)],
    ids=["Heaviside", "sign", "floor", "ceiling"],
)
def test_ph_system_whose_energy_steps_is_not_proved(jump):
    # x' = (J - R) grad H with R = I/10 on both sides of q = 1: H gains the step where q crosses 1
    c = sp.Rational(1, 10)
    field = lambda q_, p_: [p_ - 0.1 * q_, -q_ - 0.1 * p_]  # noqa: E731
    Hn = sp.lambdify((q, p), H2 + jump, "mpmath")
    assert _rise(field, lambda a, b: float(Hn(mp.mpf(a), mp.mpf(b))), [0.5, 1.0], 1.0) > 2.0
    res = ph.verify(ph.PHSystem("step", (q, p), H2 + jump, J=J2, R=[[c, 0], [0, c]]))
    assert res.check("dH/dt <= 0").status is I_ and res.status is I_, str(res)
    assert "may jump" in res.check("dH/dt <= 0").reason


def test_energy_with_the_branch_cut_of_acot_is_not_proved():
    # sympy's acot(q) = atan(1/q) jumps from -pi/2 to pi/2 at q = 0, its derivative is smooth
    H = H2 + 3 * sp.acot(q)
    field = lambda q_, p_: [p_, -q_ + 3 / (1 + q_**2)]  # noqa: E731  (J grad H, R = 0)
    Hn = lambda a, b: (a * a + b * b) / 2 + 3 * float(mp.acot(a))  # noqa: E731
    assert _rise(field, Hn, [-0.1, 1.0], 0.2) > 9.0  # 3 pi
    s = ph.PHSystem("cut", (q, p), H, J=J2)
    assert sp.simplify(s.dynamics - sp.Matrix([p, -q + 3 / (1 + q**2)])) == sp.zeros(2, 1)
    assert ph.verify(s).status is not P_
    assert ph.verify_dynamics(s.dynamics, (q, p), H).status is not P_


def test_energy_with_atan2_is_not_proved():
    # the angle atan2(p, q) falls by 1 per unit time and jumps up by 2 pi once per turn
    H = H2 + sp.atan2(p, q)
    s = ph.PHSystem("angle", (q, p), H, J=J2)
    assert ph.verify(s).status is not P_
    assert ph.verify_dynamics(s.dynamics, (q, p), H).status is not P_


def test_template_whose_node_energy_has_a_branch_cut_is_not_proved():
    x, a, yh, yt, z = sp.symbols("x a yh yt z", real=True)
    Hn = x**2 / 2 + sp.acot(x)
    gH = sp.diff(Hn, x)  # x - 1/(x**2 + 1): smooth, the jump of acot at 0 is not in it
    node = ph.NodeKernel((x,), (a,), [-gH + a], [gH], hamiltonian=Hn)
    edge = ph.EdgeKernel((z,), (yh,), (yt,), [yh - yt], [-z], [z], hamiltonian=z**2 / 2)
    tpl = ph.NetworkTemplate("cut", node, edge)
    assert ph.verify(tpl).status is not P_
    assert ph.verify(tpl.on(ph.Graph.ring(3))).status is not P_


def test_network_of_ph_types_whose_node_energy_has_a_branch_cut_is_not_proved():
    x, pm = sp.symbols("x pm", real=True)
    agent = ph.PHSystem("agent", (x, pm), x**2 / 2 + pm**2 / 2 + sp.acot(x), J=J2, ports={"f": [[0], [1]]})
    z = sp.Symbol("z", real=True)
    spring = ph.PHSystem("spring", (z,), z**2 / 2, J=[[0]], ports={"in": [[1]]})
    net = ph.network([(0, 1), (1, 2)], agent, spring, "f", "in")
    assert ph.verify(net).status is not P_


def test_a_continuous_energy_with_abs_max_and_min_is_still_proved():
    c = sp.Symbol("c", positive=True)
    H = H2 + sp.Abs(q) + sp.Max(p, 0) ** 2 + sp.Min(q, 0) ** 2
    res = ph.verify(ph.PHSystem("kinks", (q, p), H, J=J2, R=[[c, 0], [0, 0]], params=(c,)))
    assert res.status is P_, str(res)


# the blacklist above still let through an H that jumps at a zero of a denominator
# (5 Abs(q - 1)/(q - 1): a zero gradient on both sides of q = 1, a jump of 10 there) and
# functions of unknown continuity (KroneckerDelta, im(log(.)), tan): H is now INCONCLUSIVE
# unless every function is one known to be continuous where real and every denominator that
# depends on the states is shown nonzero under their assumptions


def test_an_energy_that_jumps_at_a_zero_of_a_denominator_is_not_proved():
    jump = 5 * sp.Abs(q - 1) / (q - 1)  # -5 below q = 1, +5 above, gradient 0 on both sides
    field = lambda q_, p_: [p_ - 0.1 * q_, -q_ - 0.1 * p_]  # noqa: E731  ((J - R) grad H, R = I/10)
    Hn = lambda a, b: (a * a + b * b) / 2 + (5.0 if a > 1 else -5.0)  # noqa: E731
    assert _rise(field, Hn, [0.5, 1.0], 1.0) > 8.0  # crosses q = 1 upwards: H gains 10
    c = sp.Rational(1, 10)
    res = ph.verify(ph.PHSystem("jump", (q, p), H2 + jump, J=J2, R=[[c, 0], [0, c]]))
    assert res.check("dH/dt <= 0").status is I_ and res.status is I_, str(res)
    assert "denominator q - 1" in res.check("dH/dt <= 0").reason


@pytest.mark.parametrize(
    "extra",
    [
        5 * (q - 1) / sp.Abs(q - 1),
        5 * sp.sqrt((q - 1) ** 2) / (q - 1),
        5 * sp.Max(q - 1, 0) / (q - 1),  # Max is a lattice operation, not a sympy Function
        sp.root(q**2, 3) / q,
        1 / (q - 1),
        5 * sp.KroneckerDelta(q, 1),
        sp.im(sp.log(q - 1)),
        5 * sp.Pow(0, q**2, evaluate=False),  # 5 at q = 0, 0 elsewhere
    ],
    ids=[
        "u/Abs(u)",
        "sqrt(u**2)/u",
        "Max(u,0)/u",
        "cbrt(q**2)/q",
        "1/u",
        "KroneckerDelta",
        "im(log)",
        "0**(q**2)",
    ],
)
def test_energies_that_may_jump_or_be_singular_are_not_proved(extra):
    c = sp.Rational(1, 10)
    res = ph.verify(ph.PHSystem("doubt", (q, p), H2 + extra, J=J2, R=[[c, 0], [0, c]]))
    assert res.check("dH/dt <= 0").status is I_, str(res)
    tpl_x, a, yh, yt, z = sp.symbols("x a yh yt z", real=True)
    Hn = tpl_x**2 / 2 + extra.subs(q, tpl_x)
    gH = sp.diff(Hn, tpl_x)
    node = ph.NodeKernel((tpl_x,), (a,), [-gH + a], [gH], hamiltonian=Hn)
    edge = ph.EdgeKernel((z,), (yh,), (yt,), [yh - yt], [-z], [z], hamiltonian=z**2 / 2)
    if gH.has(sp.nan):  # d/dx 0**(x**2) = 0**(x**2) log(0): the template refuses the kernel
        with pytest.raises(ModelError, match="is not finite"):
            ph.NetworkTemplate("doubt", node, edge)
        return
    assert ph.verify(ph.NetworkTemplate("doubt", node, edge).on(ph.Graph.ring(3))).status is not P_


def test_energies_with_denominators_not_shown_nonzero_are_not_proved():
    """A pole of H (1/(q - 1), tan q) is refused like a jump: with a vector field bounded at the
    pole (x' = 1 against H = 1/(x - 1)) a solution passes it and H(x(t)) goes from -oo to +oo.
    A denominator that is never zero but not shown so by sympy's facts or the sign rules (a
    mass exp(q) - q >= 1, which needs exp(q) >= 1 + q) leaves the claim INCONCLUSIVE too, with
    the reason."""
    c = sp.Rational(1, 10)
    for H in (p**2 / (2 * (sp.exp(q) - q)) + q**2 / 2, H2 + sp.tan(q)):
        res = ph.verify(ph.PHSystem("pole", (q, p), H, J=J2, R=[[c, 0], [0, c]]))
        assert res.check("dH/dt <= 0").status is I_, str(res)
    res = ph.verify(ph.PHSystem("mass", (q, p), p**2 / (2 * (sp.exp(q) - q)), J=J2, R=[[c, 0], [0, c]]))
    assert "is not shown nonzero" in res.check("dH/dt <= 0").reason


def test_denominators_shown_nonzero_and_continuous_functions_are_still_proved():
    x = sp.Symbol("x", positive=True)
    m = sp.Symbol("m", positive=True)
    c = sp.Rational(1, 10)
    H = p**2 / (2 * m * (1 + q**2)) + q**2 / 2 + sp.log(1 + q**2) + sp.tanh(q) ** 2 + x + 1 / x
    J3 = [[0, 1, 0], [-1, 0, 0], [0, 0, 0]]
    res = ph.verify(ph.PHSystem("smooth", (q, p, x), H, J=J3, R=sp.eye(3) * c, params=(m,)))
    assert res.check("dH/dt <= 0").status is P_, str(res)


# ---------------------------------------------------------------------------
# finding 2: a parameter declared prime or composite was sampled at values it excludes (the
# sampler knew only sign, integrality and parity), a wrong REFUTED


def _in(decl, v) -> bool:
    """v has the declared property (sympy's facts of the integer v)."""
    (fact,) = decl
    return float(v).is_integer() and getattr(sp.Integer(int(v)), f"is_{fact}") is True


@pytest.mark.parametrize(
    ("decl", "shift"), [({"prime": True}, 2), ({"composite": True}, 2), ({"composite": True}, 4)]
)
def test_prime_and_composite_parameters_are_not_refuted_outside_their_domain(decl, shift):
    k = sp.Symbol("k", **decl)
    # every prime is >= 2, every composite >= 4: k - shift >= 0 on the declared domain
    assert min(v for v in range(1, 50) if _in(decl, v)) >= shift
    s = ph.PHSystem("kp", (q, p), H2, J=J2, R=[[k - shift, 0], [0, 1]], params=(k,))
    res = ph.verify(s, time_limit=20)
    assert res.status is not R_, str(res)


def test_a_prime_parameter_is_refuted_at_a_prime():
    k = sp.Symbol("k", prime=True)
    res = ph.verify(ph.PHSystem("kp", (q, p), H2, J=J2, R=[[k - 4, 0], [0, 1]], params=(k,)), time_limit=20)
    psd = res.check("R >= 0")
    assert psd.status is R_ and _in({"prime": True}, psd.counterexample[k]) and psd.counterexample[k] < 4


def test_the_sampler_admits_only_values_of_the_declared_domain():
    from phsym import _sym

    syms = [
        sp.Symbol("a", prime=True),
        sp.Symbol("b", composite=True),
        sp.Symbol("c", odd=True, negative=True),
    ]
    sampler = _sym.Sampler(syms)
    rng = np.random.default_rng(0)
    for _ in range(200):
        a, b, c = sampler.sample(rng)
        assert _in({"prime": True}, a) and _in({"composite": True}, b) and c < 0 and c % 2 == 1
    assert not _sym.admits(sp.Symbol("r", irrational=True), 0.5)  # no float is irrational


# ---------------------------------------------------------------------------
# finding 3: the states a counterexample does not depend on were filled with 0.0, outside the
# domain of a positive (or negative) state


def test_counterexample_states_lie_in_their_declared_domains():
    x, z = sp.Symbol("x", positive=True), sp.Symbol("z", negative=True)
    s = ph.PHSystem(
        "dom", (x, p, z), (x**2 + p**2 + z**2) / 2, J=[[0, 1, 0], [-1, 0, 0], [0, 0, 0]], R=sp.diag(0, -1, 0)
    )
    res = ph.verify(s, time_limit=20)
    assert res.status is R_
    for c in res.checks:
        if c.status is R_:
            assert c.counterexample[x] > 0 and c.counterexample[z] < 0, c


# ---------------------------------------------------------------------------
# attacks that held: near-miss dissipation matrices are refuted by genuine counterexamples


def _negative_at(R, res):
    """v^T R v < 0 at the counterexample (exact rationals, mpmath at 30 digits), in the domain."""
    psd = res.check("R >= 0")
    assert psd.status is R_, str(res)
    point = {s: sp.Rational(v) for s, v in psd.counterexample.items()}
    for s, v in point.items():
        assert not (s.is_positive and v <= 0) and not (s.is_negative and v >= 0)
    v = sp.Matrix([sp.Rational(x) for x in psd.evidence["vector"]])
    return sp.N((v.T * sp.Matrix(R).xreplace(point) * v)[0, 0], 30) < 0


@pytest.mark.parametrize(
    "R",
    [
        [[1, 1], [1, 1 - sp.Symbol("eps", positive=True)]],
        [[1, sp.Rational(10001, 10000) * sp.sin(q)], [sp.Rational(10001, 10000) * sp.sin(q), 1]],
        [[1, sp.tanh(q)], [sp.tanh(q), sp.tanh(q) ** 2 - sp.Symbol("eps", positive=True) * sp.tanh(q) ** 4]],
        [[sp.Abs(q), q], [q, sp.Abs(q) - sp.Symbol("eps", positive=True) * q**2 / (1 + q**2)]],
    ],
    ids=["eps", "sin", "tanh", "abs"],
)
def test_near_miss_dissipation_is_refuted_by_a_genuine_counterexample(R):
    params = tuple(sp.Matrix(R).free_symbols - {q, p})
    res = ph.verify(ph.PHSystem("near", (q, p), H2, J=J2, R=R, params=params), time_limit=20)
    assert res.status is R_ and _negative_at(R, res)


def test_the_exact_boundary_cases_are_proved():
    # the same matrices at the boundary of PSD: PROVED, and PSD on a grid (numpy)
    for R in ([[1, sp.tanh(q)], [sp.tanh(q), sp.tanh(q) ** 2]], [[1, sp.sin(q)], [sp.sin(q), 1]]):
        res = ph.verify(ph.PHSystem("edge", (q, p), H2, J=J2, R=R), time_limit=20)
        assert res.status is P_, str(res)
        f = sp.lambdify(q, sp.Matrix(R), "numpy")
        assert (
            min(np.linalg.eigvalsh(np.array(f(v), dtype=float))[0] for v in np.linspace(-20, 20, 401))
            > -1e-12
        )


# ---------------------------------------------------------------------------
# review 7: an H that jumps where a complex argument crosses a branch cut of sqrt/log, or where
# two logarithms cancel their -oo at a common zero, was still PROVED (no function outside the
# whitelist, no denominator)


@pytest.mark.parametrize(
    ("extra", "Gm", "x0", "gain"),
    [
        (sp.Abs(sp.sqrt(sp.I * q - 1) + sp.I), lambda a: abs(mp.sqrt(mp.mpc(-1, a)) + 1j), [-0.3, 1.0], 2),
        (
            sp.Abs(sp.log(q) - sp.log(-q) + sp.I * sp.pi),
            lambda a: abs(mp.log(mp.mpc(a)) - mp.log(mp.mpc(-a)) + 1j * mp.pi),
            [0.3, -1.0],
            2 * np.pi,
        ),
        (
            sp.log(sp.Max(q, 0) + 2 * sp.Max(-q, 0)) - sp.log(sp.Abs(q)),
            lambda a: mp.log(max(a, 0) + 2 * max(-a, 0)) - mp.log(abs(a)),
            [0.3, -1.0],
            np.log(2),
        ),
    ],
    ids=["sqrt-cut", "log-cut", "log-cancel"],
)
def test_energies_with_branch_cuts_off_the_real_line_or_cancelling_logs_are_not_proved(extra, Gm, x0, gain):
    Hm = lambda a, b: (a * a + b * b) / 2 + float(Gm(mp.mpf(a)))  # noqa: E731
    field = lambda q_, p_: [p_, -(q_ + float(mp.diff(Gm, mp.mpf(q_))))]  # noqa: E731  (J grad H)
    assert abs(_rise(field, Hm, x0, 0.6) - gain) < 1e-6  # energy is conserved but for the jump
    res = ph.verify(ph.PHSystem("cut", (q, p), H2 + extra, J=J2))
    assert res.check("dH/dt <= 0").status is I_, str(res)


def test_real_arguments_and_positive_logs_are_still_proved():
    x = sp.Symbol("x", positive=True)
    H = H2 + sp.sqrt(1 + q**2) + sp.log(x) + x
    J3 = [[0, 1, 0], [-1, 0, 0], [0, 0, 0]]
    res = ph.verify(ph.PHSystem("smooth", (q, p, x), H, J=J3, R=sp.eye(3) / 10))
    assert res.check("dH/dt <= 0").status is P_, str(res)


@pytest.mark.parametrize(
    ("values", "bad"),
    [
        ({"n": 4.0, "c": 4.0}, "n = 4.0 violates its assumption prime"),
        ({"n": 3.0, "c": 5.0}, "c = 5.0 violates its assumption composite"),
        ({"n": 3.0, "c": 1.0}, "c = 1.0 violates its assumption composite"),
    ],
)
def test_prime_and_composite_parameter_values_are_checked_at_simulate(values, bad):
    # a proof may stand on n being prime (n >= 2) or c composite (c >= 4): a value outside the
    # declared domain was run silently (4 for a prime parameter); now refused like a negative mass
    q, p = sp.symbols("q p", real=True)
    n, c = sp.Symbol("n", prime=True), sp.Symbol("c", composite=True)
    s = ph.PHSystem(
        "pc", [q, p], n * c * (q**2 + p**2) / 2, J=[[0, 1], [-1, 0]], R=[[0, 0], [0, 1]], params=(n, c)
    )
    with pytest.raises(ph.ExportError, match=bad):
        ph.simulate(s, [1.0, 0.0], [0.0, 1.0], params=values)
    ok = ph.simulate(s, [1.0, 0.0], [0.0, 1.0], params={"n": 3.0, "c": 4.0})
    assert np.all(np.isfinite(ok.x))
