"""A match through a function with no value at some real argument holds "where f is defined"
(review 14's leftover: ``zeta``, ``Ei``, ``erfinv`` were not among the functions whose gaps are
stated, so a law through them was matched "everywhere")."""

from __future__ import annotations

import pytest
import sympy as sp

import phsym as ph

x = sp.Symbol("x", real=True)
P_ = ph.Status.PROVED


def _decay() -> ph.PHSystem:
    """x' = -x as a pH system."""
    return ph.PHSystem(name="decay", states=(x,), hamiltonian=x**2 / 2, J=[[0]], R=[[1]])


def _zero_through(a: sp.Expr) -> sp.Expr:
    """(a + 1)^2 - a^2 - 2 a - 1: zero wherever a has a value, and no value where a has none."""
    return (a + 1) ** 2 - a**2 - 2 * a - 1


@pytest.mark.parametrize(
    ("a", "gap"),
    [
        (sp.zeta(x), 1),  # the pole of zeta
        (sp.Ei(x), 0),  # Ei(0) = -oo
        (sp.erfinv(x), 1),  # erfinv(1) = oo
        (sp.Piecewise((x, x > 0)), -1),  # no branch for x <= 0
        (sp.atan2(x, x**2), 0),  # atan2(0, 0) has no value
        (sp.atan(x + sp.I), 0),  # atan(i) is a pole
    ],
)
def test_a_function_with_a_gap_makes_the_match_hold_where_f_is_defined(a, gap):
    f = -x + _zero_through(a)
    # truth: f has no value at the gap (exact substitution), and sympy simplifies the extra
    # term to 0, so f = -x holds only where f is defined
    assert f.subs(x, gap).has(sp.nan, sp.zoo, sp.oo, -sp.oo)
    assert sp.simplify(_zero_through(a)) == 0
    res = ph.verify_match([f], _decay())
    cert = res.checks[0].certificate
    assert (res.status, res.claim) == (P_, "f = (J - R) grad H + g u where f is defined")
    assert cert.method == "simplification where defined" and a in cert.data["partial_functions"]
    assert str(a) in cert.detail


@pytest.mark.parametrize(
    "a",
    [sp.sin(x), sp.exp(x), sp.Abs(x), sp.atan(x), sp.Piecewise((x, x > 0), (0, True)), sp.Function("V")(x)],
)
def test_functions_defined_at_every_real_argument_stay_plainly_proved(a):
    res = ph.verify_match([-x + _zero_through(a)], _decay())
    assert res.status is P_
    assert res.claim == "f = (J - R) grad H + g u"
    assert res.checks[0].certificate.method == "simplification"


def test_an_unevaluated_integral_of_the_states_makes_the_match_hold_where_f_is_defined():
    """Integral(1/s, (s, x, 1)) is -log(x): no value at x = 0 (nor a real one below). It is no
    sympy Function, and the match through it was PROVED 'everywhere' (review 17)."""
    s = sp.Symbol("s", positive=True)
    a = sp.Integral(1 / s, (s, x, 1))
    assert a.doit() == -sp.log(x) and sp.simplify(_zero_through(a)) == 0  # truth: the gap at 0
    res = ph.verify_match([-x + _zero_through(a)], _decay())
    cert = res.checks[0].certificate
    assert (res.status, res.claim) == (P_, "f = (J - R) grad H + g u where f is defined")
    assert cert.method == "simplification where defined" and a in cert.data["partial_functions"]


def test_heaviside_of_an_argument_not_shown_real_makes_the_match_hold_where_f_is_defined():
    """Heaviside has no value at a complex argument (sympy: 'defined only for Real Values'), so
    Heaviside(sqrt(x)) has none at x = -1; it was matched 'everywhere' (review 17)."""
    a = sp.Heaviside(sp.sqrt(x))
    with pytest.raises(ValueError, match="only for Real Values"):
        a.subs(x, -1)  # truth: no value at x = -1
    res = ph.verify_match([-x + _zero_through(a)], _decay())
    assert (res.status, res.claim) == (P_, "f = (J - R) grad H + g u where f is defined")
    assert a in res.checks[0].certificate.data["partial_functions"]
    # at a real argument it stays defined
    plain = ph.verify_match([-x + _zero_through(sp.Heaviside(x))], _decay())
    assert plain.claim == "f = (J - R) grad H + g u"


def test_max_and_min_of_an_argument_not_shown_real_make_the_match_hold_where_f_is_defined():
    """Max(0, sqrt(x)) has no value at x = -1 (sympy: 'not comparable'); Max and Min are no
    sympy Functions and the match through them was 'everywhere' (review 17)."""
    for a in (sp.Max(0, sp.sqrt(x)), sp.Min(1, sp.sqrt(x))):
        with pytest.raises(ValueError, match="not comparable"):
            a.subs(x, -1)  # truth: no value at x = -1
        res = ph.verify_match([-x + _zero_through(a)], _decay())
        assert res.claim == "f = (J - R) grad H + g u where f is defined", a
        assert a in res.checks[0].certificate.data["partial_functions"]
    plain = ph.verify_match([-x + _zero_through(sp.Max(x, 0))], _decay())
    assert plain.claim == "f = (J - R) grad H + g u"
