"""Adversarial review 14: the matching verifier and composition certificates.

Each bug test fails at the commit before its fix; the truth is computed independently (mpmath
values at 50 digits), never with the verifier's own code.
"""

import mpmath as mp
import numpy as np
import pytest
import sympy as sp
from scipy.integrate import solve_ivp

import phsym as ph

P_ = ph.Status.PROVED

x = sp.Symbol("x", real=True)


def _decay() -> ph.PHSystem:
    """x' = -x as a pH system."""
    return ph.PHSystem(name="decay", states=(x,), hamiltonian=x**2 / 2, J=[[0]], R=[[1]])


# ---------------------------------------------------------------------------
# finding 1: a law with a hidden pole (tan, cot, sec, coth, log, gamma) matched "everywhere": the
# certificate did not say "where f is defined", though f has no value at the pole


@pytest.mark.parametrize(
    ("extra", "pole", "vanishing"),
    [
        (sp.tan(x) * sp.cos(x) - sp.sin(x), sp.pi / 2, sp.cos(x)),
        (sp.cot(x) * sp.sin(x) - sp.cos(x), sp.pi, sp.sin(x)),
        (x * sp.sec(x) * sp.cos(x) - x, sp.pi / 2, sp.cos(x)),
        (sp.coth(x) * sp.sinh(x) - sp.cosh(x), 0, sp.sinh(x)),
        (sp.log(x * sp.exp(x)) - x - sp.log(x), 0, x),
        (sp.gamma(x + 1) - x * sp.gamma(x), -2, 1 / sp.gamma(x)),
    ],
)
def test_01_a_hidden_pole_is_stated_like_a_denominator(extra, pole, vanishing):
    f = -x + extra
    # truth: f has no value at the pole (exact substitution: nan or complex infinity), and
    # equals -x at points near it (mpmath, 50 digits), so f = -x holds only where f is defined
    assert f.subs(x, pole).has(sp.nan, sp.zoo)
    fn = sp.lambdify(x, f + x, "mpmath")
    with mp.workdps(50):
        for t in (sp.Rational(1, 7), sp.Rational(-3, 5)):
            assert abs(fn(mp.mpf(str(sp.N(pole + t, 60))))) < mp.mpf(10) ** -40
    res = ph.verify_match([f], _decay())
    assert res.status is P_
    assert res.claim.endswith("where f is defined")
    cert = res.checks[0].certificate
    assert cert.method == "simplification where defined"
    assert vanishing in cert.data["denominators"]


def test_01_poles_off_the_real_line_and_plain_laws_stay_plainly_proved():
    # tanh and sech have no real pole (cosh > 0), a positive log argument never vanishes
    y = sp.Symbol("y", positive=True)
    sys_y = ph.PHSystem(name="decay_y", states=(y,), hamiltonian=y**2 / 2, J=[[0]], R=[[1]])
    for f, s in (
        ([-x + sp.tanh(x) * sp.cosh(x) - sp.sinh(x)], _decay()),
        ([-x * sp.sech(x) * sp.cosh(x)], _decay()),
        ([-y + sp.log(y * sp.exp(y)) - y - sp.log(y)], sys_y),
    ):
        res = ph.verify_match(f, s)
        assert res.status is P_ and res.claim == "f = (J - R) grad H + g u"
        assert {c.certificate.method for c in res.checks} == {"simplification"}


# ---------------------------------------------------------------------------
# finding 2: a counterexample taken from a simplified residual, at a point where the law is
# undefined: x' = -c x + x (c sign(c) - c)/c for a nonnegative c is -c x wherever it is
# defined (c > 0: sign(c) = 1), but was REFUTED at c = 0, where 0/0 leaves it undefined; the
# expanded residual x sign(c) - x has the value -x there


def test_02_no_counterexample_where_the_law_is_undefined():
    c = sp.Symbol("c", nonnegative=True)
    s = ph.PHSystem(name="damped", states=(x,), hamiltonian=x**2 / 2, J=[[0]], R=[[c]], params=(c,))
    for extra in (x * (c * sp.sign(c) - c) / c, (c * sp.Heaviside(c) - c) / c):
        f = -c * x + extra
        # truth: exact arithmetic; at c = 0 the law has no value, at c > 0 it equals -c x
        assert f.subs({c: 0, x: sp.Rational(1, 3)}) is sp.nan
        for cv in (sp.Rational(1, 100), sp.Rational(7, 2), sp.Integer(40)):
            for xv in (sp.Rational(-3, 7), sp.Rational(5, 2)):
                assert (f + c * x).subs({c: cv, x: xv}) == 0
        res = ph.verify_match([f], s)
        assert res.status is not ph.Status.REFUTED, res.checks[0].counterexample


def test_02_a_law_that_differs_is_still_refuted_where_it_is_defined():
    c = sp.Symbol("c", nonnegative=True)
    s = ph.PHSystem(name="damped", states=(x,), hamiltonian=x**2 / 2, J=[[0]], R=[[c]], params=(c,))
    res = ph.verify_match([-c * x + x * (c * sp.sign(c) - c) / c + x**3], s)
    assert res.status is ph.Status.REFUTED
    point = res.checks[0].counterexample
    assert point[c] != 0 and point[x] != 0


# ---------------------------------------------------------------------------
# finding 3: add_damper on a port with a complex input map: G = [[0], [i]] turns G D G^T into
# -D, so R = c - d, yet R >= 0 and dH/dt <= 0 were PROVED by the sum rule (base R >= 0, D >= 0)
# for all positive c, d; the damped port is gone, so the composite's realness check missed g


def test_03_a_damper_on_a_complex_port_is_not_proved_by_congruence():
    qq, pp = sp.symbols("q p", real=True)
    m, k, c, d = sp.symbols("m k c d", positive=True)
    base = ph.PHSystem(
        name="osc",
        states=(qq, pp),
        hamiltonian=pp**2 / (2 * m) + k * qq**2 / 2,
        J=[[0, 1], [-1, 0]],
        R=[[0, 0], [0, c]],
        ports={"f": [[0], [sp.I]]},
        params=(m, k, c),
    )
    damped = ph.add_damper(base, base.port("f"), [[d]], params=(d,))
    assert damped.R == sp.ImmutableMatrix([[0, 0], [0, c - d]])
    # truth: scipy on x' = (J - R) grad H at m = k = 1, c = 1, d = 2: H(t) = H(0) e^{t} on average
    # (dH/dt = (d - c) p^2 > 0 whenever p != 0), so H grows along the solution
    vals = {m: 1, k: 1, c: 1, d: 2}
    field = sp.lambdify((qq, pp), damped.dynamics.xreplace(vals), "numpy")
    Hn = sp.lambdify((qq, pp), damped.hamiltonian.xreplace(vals), "numpy")
    sol = solve_ivp(lambda _t, y: np.ravel(field(*y)), (0, 5), [1.0, 0.0], rtol=1e-10, atol=1e-12)
    assert Hn(*sol.y[:, -1]) > 20 * Hn(1.0, 0.0)
    res = ph.verify(damped)
    assert res.status is ph.Status.REFUTED
    assert res.check("R >= 0").status is ph.Status.REFUTED
    assert res.check("dH/dt <= 0").status is ph.Status.REFUTED


def test_03_a_damper_on_real_ports_is_still_proved_from_its_parts():
    from phsym.models.components import mass_spring_damper

    msd = mass_spring_damper()
    d = sp.Symbol("d", positive=True)
    res = ph.verify(ph.add_damper(msd, msd.port("force"), [[d]], params=(d,)))
    assert res.status is P_
    cert = res.check("R >= 0").certificate
    assert cert.method == "sum"


def test_a_dynamics_claim_from_a_match_where_f_is_defined_says_so():
    # review 14's leftover: f = (J - R) grad H holds only where f is defined (tan(q) has a pole
    # at q = pi/2, where f has no value), so "dH/dt <= 0" from that match holds there too
    q, p = sp.symbols("q p", real=True)
    form = ph.PHSystem("osc", [q, p], (q**2 + p**2) / 2, J=[[0, 1], [-1, 0]], R=[[0, 0], [0, 1]])
    f = [p, -q - p + sp.tan(q) * sp.cos(q) - sp.sin(q)]
    assert sp.tan(q).subs(q, sp.pi / 2) is sp.zoo
    r = ph.verify_dynamics(f, [q, p], (q**2 + p**2) / 2, form=form)
    assert r.status is ph.Status.PROVED and r.claim == "dH/dt <= 0 where f is defined"
    assert r.checks[0].certificate.claim == r.claim
    plain = ph.verify_dynamics([p, -q - p], [q, p], (q**2 + p**2) / 2, form=form)
    assert plain.status is ph.Status.PROVED and plain.claim == "dH/dt <= 0"
