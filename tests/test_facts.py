"""Sign facts and PSD factorisations of :mod:`phsym.facts`: each rule, its refusals, and a
property test that every PROVED claim holds at random points (50 digits)."""

from __future__ import annotations

import mpmath
import pytest
import sympy as sp
from hypothesis import given, settings
from hypothesis import strategies as st

import phsym as ph
from phsym import facts
from phsym._deadline import Deadline, TimeLimitError
from phsym.prove import prove_nonnegative, prove_psd

x, y, q, p, phi = sp.symbols("x y q p phi", real=True)
a, b, c, k = sp.symbols("a b c k", positive=True)

TRUE = {
    "x tanh x": x * sp.tanh(x),
    "x atan x": x * sp.atan(x),
    "x asinh x": x * sp.asinh(x),
    "x sinh x": x * sp.sinh(x),
    "x erf x": x * sp.erf(x),
    "x sign x": x * sp.sign(x),
    "x tanh(2x/k)": x * sp.tanh(2 * x / k),
    "cosh x - 1": sp.cosh(x) - 1,
    "exp x - 1 - x": sp.exp(x) - 1 - x,
    "sqrt(x^2+1) - 1": sp.sqrt(x**2 + 1) - 1,
    "(a - b)(log a - log b)": (a - b) * (sp.log(a) - sp.log(b)),
    "(x - y)(tanh x - tanh y)": (x - y) * (sp.tanh(x) - sp.tanh(y)),
    "(x - y)(x^3 - y^3)": (x - y) * (x**3 - y**3),
    "c (x - y)(exp x - exp y)": c * (x - y) * (sp.exp(x) - sp.exp(y)),
    "(x - y)(asinh x - asinh y)": (x - y) * (sp.asinh(x) - sp.asinh(y)),
    "(a - b)(sqrt a - sqrt b)": (a - b) * (sp.sqrt(a) - sp.sqrt(b)),
    "c (|q| - q)": c * (sp.Abs(q) - q),
    "|q| + q": sp.Abs(q) + q,
    "a - b - b log(a/b)": a - b - b * sp.log(a / b),
    "log a (a - 1)": sp.log(a) * (a - 1),
    "expanded (x-y)(tanh x - tanh y) + c p^2": sp.expand((x - y) * (sp.tanh(x) - sp.tanh(y))) + c * p**2,
    "sum": x * sp.tanh(x) + c * (sp.cosh(y) - 1) + (x - y) * (sp.atan(x) - sp.atan(y)),
}

FALSE = {
    "x sin x": x * sp.sin(x),
    "x tanh y": x * sp.tanh(y),
    "(x - y)(tanh x + tanh y)": (x - y) * (sp.tanh(x) + sp.tanh(y)),
    "exp x - 1 - 2x": sp.exp(x) - 1 - 2 * x,
    "|q| - 2q": sp.Abs(q) - 2 * q,
    "(x - y)(cos x - cos y)": (x - y) * (sp.cos(x) - sp.cos(y)),
    "cosh x - 2": sp.cosh(x) - 2,
    "(a - b)(1/a - 1/b)": (a - b) * (1 / a - 1 / b),
    "x log(x^2 + 1)": x * sp.log(x**2 + 1),
    "x (exp x - 2)": x * (sp.exp(x) - 2),
}


@pytest.mark.parametrize("name", TRUE)
def test_sign_fact_proved(name):
    cert = prove_nonnegative(TRUE[name])
    assert cert is not None and cert.method == "sign rules"


@pytest.mark.parametrize("name", FALSE)
def test_sign_fact_refused(name):
    assert not facts.nonnegative(FALSE[name])
    assert prove_nonnegative(FALSE[name]) is None


def test_complex_arguments_refused():
    z = sp.Symbol("z")  # no assumptions: may be complex
    assert not facts.nonnegative(z * sp.tanh(z))
    assert not facts.nonnegative((x - y) * (sp.log(x) - sp.log(y)))  # log of possibly negative reals
    assert not facts.nonnegative(x * sp.atan(sp.I * x))


def test_constant_with_vanishing_coefficient_refused():
    # k exp(x) - 1 = k (exp x - exp(log(1/k))) needs k != 0: with k real it can be -1
    kr = sp.Symbol("kr", real=True)
    assert not facts.nonnegative(x * (kr * sp.exp(x) - 1))


def test_rank_one_psd():
    n = sp.Matrix([sp.cos(phi), sp.sin(phi)])
    cert = prove_psd(c * n * n.T)
    assert cert.method == "rank-one"
    assert sp.simplify(cert.data["c"] * cert.data["n"] * cert.data["n"].T - c * n * n.T) == sp.zeros(2)
    v = sp.Matrix([q, p])
    assert prove_psd(c * v * v.T).method == "rank-one"
    assert prove_psd(-c * n * n.T) is None


def test_gram_psd():
    L = sp.Matrix([[q, 0], [p, 1]])
    cert = prove_psd(L * L.T)
    assert cert.method == "Gram"
    N, C = cert.data["N"], cert.data["C"]
    assert sp.expand(N * C * N.T - L * L.T) == sp.zeros(2)


def test_sum_of_psd():
    n = sp.Matrix([sp.cos(phi), sp.sin(phi)])
    t = sp.Matrix([-sp.sin(phi), sp.cos(phi)])
    cert = prove_psd(a * n * n.T + b * t * t.T)
    assert cert.method == "sum of PSD"
    assert prove_psd(a * n * n.T - b * t * t.T) is None


def test_congruence_psd():
    T = sp.Matrix([[1, q], [0, 1]])
    D = sp.diag(0, c * (1 + p**2))
    assert prove_psd(T * D * T.T) is not None


def test_quadratic_form_with_atoms():
    e = sp.sinh(q) ** 2 + p**2 - p * sp.sinh(q) + q * sp.tanh(q)
    cert = facts.prove_with_atoms(e, (q, p))
    assert cert is not None and sp.sinh(q) in cert.data["basis"]
    assert facts.prove_with_atoms(sp.sinh(q) ** 2 + p**2 - 3 * p * sp.sinh(q), (q, p)) is None
    r = ph.verify_dynamics([-sp.sinh(q), -p + sp.sinh(q)], (q, p), p**2 / 2 + sp.cosh(q))
    assert r.status is ph.Status.PROVED and r.certificate.method == "quadratic form"


# ---------------------------------------------------------------------------
# soundness: PROVED implies >= 0 at random points, 50 digits

_U = [x, y, 2 * x / k, x - y, x + 2 * y, k * x - y]
_ODD = [sp.tanh, sp.atan, sp.asinh, sp.sinh, sp.erf, lambda u: u**3]
_INC = [sp.tanh, sp.atan, sp.asinh, sp.sinh, sp.exp, lambda u: u**3]


@st.composite
def _terms(draw):
    kind = draw(st.integers(0, 5))
    u = draw(st.sampled_from(_U))
    v = draw(st.sampled_from(_U))
    if kind == 0:
        t = u * draw(st.sampled_from(_ODD))(u)
    elif kind == 1:
        f = draw(st.sampled_from(_INC))
        t = (u - v) * (f(u) - f(v))
    elif kind == 2:
        t = sp.cosh(u) - 1
    elif kind == 3:
        t = sp.exp(u) - 1 - u
    elif kind == 4:
        t = sp.Abs(u) - draw(st.sampled_from([1, sp.Rational(1, 2), -1])) * u
    else:
        t = (a - b) * (sp.log(a) - sp.log(b))
    # a random perturbation that can break the fact
    flip = draw(st.sampled_from(["none", "neg", "swap", "shift"]))
    if flip == "neg":
        t = -t
    elif flip == "swap":
        t = t.subs(x, -y, simultaneous=True) * draw(st.sampled_from([1, x, y]))
    elif flip == "shift":
        t = t - draw(st.sampled_from([sp.Rational(1, 10), x**2, sp.tanh(x)]))
    return draw(st.sampled_from([1, c, k])) * t


@settings(max_examples=15, deadline=None)
@given(st.lists(_terms(), min_size=1, max_size=2), st.randoms(use_true_random=False))
def test_proved_implies_nonnegative(terms, rnd):
    e = sp.Add(*terms)
    try:  # the rules run under the callers' deadlines in phsym; here under one of 10 s
        with Deadline.after(10.0).bounded("facts"):
            proved = facts.nonnegative(e)
    except TimeLimitError:
        return  # no proof in time: nothing to check
    if not proved:
        return
    f = sp.lambdify(sorted(e.free_symbols, key=str), e, modules="mpmath")
    syms = sorted(e.free_symbols, key=str)
    with mpmath.workdps(50):
        for _ in range(60):
            vals = []
            for s in syms:
                mag = mpmath.mpf(10) ** rnd.uniform(-2, 2)
                vals.append(
                    mag
                    if s.is_positive
                    else mpmath.mpf(rnd.gauss(0, 1)) * mpmath.mpf(10) ** rnd.uniform(-1, 1)
                )
            val = f(*vals)
            assert mpmath.im(val) == 0 and mpmath.re(val) >= -(mpmath.mpf(10) ** -40), (
                e,
                dict(zip(syms, vals, strict=True)),
            )
