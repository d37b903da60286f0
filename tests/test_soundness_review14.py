"""Adversarial review 14: the matching verifier and composition certificates.

Each bug test fails at the commit before its fix; the truth is computed independently (mpmath
values at 50 digits), never with the verifier's own code.
"""

import mpmath as mp
import pytest
import sympy as sp

import phsym as ph

P_ = ph.Status.PROVED

x = sp.Symbol("x", real=True)


def _decay() -> ph.PHSystem:
    """x' = -x as a pH system."""
    return ph.PHSystem(name="decay", states=(x,), hamiltonian=x**2 / 2, J=[[0]], R=[[1]])


# ---------------------------------------------------------------------------
# finding 1: a law with a hidden pole (tan, cot, sec, coth, log) matched "everywhere": the
# certificate did not say "where f is defined", though f has no value at the pole


@pytest.mark.parametrize(
    ("extra", "pole", "vanishing"),
    [
        (sp.tan(x) * sp.cos(x) - sp.sin(x), sp.pi / 2, sp.cos(x)),
        (sp.cot(x) * sp.sin(x) - sp.cos(x), sp.pi, sp.sin(x)),
        (x * sp.sec(x) * sp.cos(x) - x, sp.pi / 2, sp.cos(x)),
        (sp.coth(x) * sp.sinh(x) - sp.cosh(x), 0, sp.sinh(x)),
        (sp.log(x * sp.exp(x)) - x - sp.log(x), 0, x),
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
