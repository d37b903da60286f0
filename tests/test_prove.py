"""The PSD and nonnegativity provers: each rule, its certificate, and its refusals."""

from __future__ import annotations

import numpy as np
import pytest
import sympy as sp

import phsym as ph
from phsym.prove import check_nonnegative, check_psd, prove_nonnegative, prove_positive, prove_psd

a, b, c, e = sp.symbols("a b c e", positive=True)
x, y = sp.symbols("x y", real=True)


def ldl_reproduces(M: sp.Matrix, cert: ph.Certificate) -> bool:
    order = list(cert.data["order"])
    L, D = cert.data["L"], cert.data["D"]
    P = sp.Matrix(M).extract(order, order)
    return sp.simplify(P - L * D * L.T) == sp.zeros(*P.shape)


def test_diagonal_rule():
    cert = prove_psd(sp.diag(a, 0, b * sp.cos(x) ** 2))
    assert cert is not None and cert.method == "diagonal"


def test_block_diagonal_rule_and_ldl_certificate():
    M = sp.Matrix([[a + b, 0, b], [0, c, 0], [b, 0, b]])
    cert = prove_psd(M)
    assert cert.method == "block-diagonal"
    ldl = next(p for p in cert.parts if p.method == "LDL^T")
    assert ldl_reproduces(sp.Matrix([[a + b, b], [b, b]]), ldl)


def test_ldl_with_zero_pivot_and_zero_row():
    # rank-one c [[1, -1], [-1, 1]]: second pivot is 0 with a vanishing row
    M = sp.Matrix([[c, -c], [-c, c]])
    cert = prove_psd(M)
    assert cert.method == "LDL^T"
    assert cert.data["D"][1, 1] == 0
    assert ldl_reproduces(M, cert)


def test_indefinite_constant_matrix_refuted():
    r = check_psd(sp.Matrix([[1, 2], [2, 1]]))
    assert r.status is ph.Status.REFUTED
    v = sp.Matrix(r.evidence["vector"])
    assert (v.T * sp.Matrix([[1, 2], [2, 1]]) * v)[0, 0] < 0


def test_zero_diagonal_with_coupling_is_refuted():
    # [[0, b], [b, a]] is indefinite for every b != 0
    r = check_psd(sp.Matrix([[0, b], [b, a]]))
    assert r.status is ph.Status.REFUTED


def state_dependent_R():
    """R(x) = [[a, b cos x], [b cos x, a]]: PSD for all x iff a >= b."""
    return sp.Matrix([[a, b * sp.cos(x)], [b * sp.cos(x), a]])


def test_partial_parameter_range_not_proved_without_assumption():
    r = check_psd(state_dependent_R())
    assert r.status is ph.Status.REFUTED
    pt = r.counterexample
    assert pt[b] > pt[a] * abs(np.cos(pt[x])) * 0.999  # the point really violates a >= |b cos x|


def test_partial_parameter_range_proved_with_matching_assumption():
    # the assumption a >= b expressed as a = b + e, e > 0 (positive symbol)
    M = state_dependent_R().subs(a, b + e)
    cert = prove_psd(M)
    assert cert is not None and cert.method == "LDL^T"
    assert ldl_reproduces(M, cert)


def test_partial_parameter_range_through_a_system():
    xs = sp.Symbol("x", real=True)
    ys = sp.Symbol("y", real=True)
    sys = ph.PHSystem(
        "partial",
        (xs, ys),
        (xs**2 + ys**2) / 2,
        [[0, 1], [-1, 0]],
        R=[[a, b * sp.cos(xs)], [b * sp.cos(xs), a]],
        params=(a, b),
    )
    assert ph.verify(sys).status is ph.Status.REFUTED
    fixed = ph.substitute(sys, {a: b + e})
    assert fixed.params == (b, e)
    assert ph.verify(fixed).status is ph.Status.PROVED
    # a value that does not provably satisfy a's assumption is re-proved, not trusted
    dubious = ph.substitute(sys, {a: b - e})
    assert ph.verify(dubious).status is ph.Status.REFUTED


def test_pythagoras_rewrite_proves_nonnegativity():
    assert prove_nonnegative(b**2 - b**2 * sp.cos(x) ** 2) is not None
    assert prove_nonnegative(sp.cosh(x) ** 2 - 1) is not None
    assert prove_nonnegative(x) is None
    assert prove_positive(a * sp.cos(x) ** 2) is None  # only nonnegative


def test_quadratic_form_rule():
    # x^2 + xy + y^2 is no rewriting's obvious sum of squares; its Gram matrix
    # [[1, 1/2], [1/2, 1]] is PSD (LDL^T pivots 1 and 3/4)
    expr = a * (x**2 + x * y + y**2)
    assert prove_nonnegative(expr) is None
    cert = prove_nonnegative(expr, variables=(x, y))
    assert cert is not None and cert.method == "quadratic form"
    # an indefinite form is not proved and is refuted
    r = check_nonnegative(x * y, "xy >= 0", variables=(x, y))
    assert r.status is ph.Status.REFUTED
    assert r.counterexample[x] * r.counterexample[y] < 0


def test_log_cosh_rule():
    # log a >= 0 where a >= 1; cosh u = 1 + 2 sinh(u/2)^2 (the heading potential of (9))
    assert prove_nonnegative(a * sp.log(sp.cosh(x)) + x**2 / 2) is not None
    assert prove_nonnegative(sp.log(sp.cosh(x)) * (1 + sp.sin(x) ** 2)) is not None
    assert prove_nonnegative(sp.log(sp.cos(x) + 1)) is None  # log(cos x + 1) < 0 for cos x < 0
    assert check_nonnegative(sp.log(sp.cos(x) + 1), "l >= 0").status is ph.Status.REFUTED


def test_inconclusive_when_no_proof_and_no_counterexample():
    # x^4 - x^2 y^2 ... : nonnegative (Motzkin's polynomial) but not a sum of squares
    motzkin = x**4 * y**2 + x**2 * y**4 - 3 * x**2 * y**2 + 1
    r = check_nonnegative(motzkin, "Motzkin >= 0", variables=(x, y))
    assert r.status is ph.Status.INCONCLUSIVE
    assert "no counterexample in" in r.reason


class TestVerifyDynamics:
    q, p = sp.symbols("q p", real=True)
    m, k = sp.symbols("m k", positive=True)
    H = p**2 / (2 * m) + k * q**2 / 2

    def test_damped_oscillator_proved(self):
        res = ph.verify_dynamics(
            [self.p / self.m, -self.k * self.q - c * self.p / self.m],
            (self.q, self.p),
            self.H,
            (self.m, self.k, c),
        )
        assert res.status is ph.Status.PROVED
        assert sp.simplify(res.dHdt + c * self.p**2 / self.m**2) == 0

    def test_anti_damped_oscillator_refuted(self):
        res = ph.verify_dynamics(
            [self.p / self.m, -self.k * self.q + c * self.p / self.m],
            (self.q, self.p),
            self.H,
            (self.m, self.k, c),
        )
        assert res.status is ph.Status.REFUTED
        pt = res.counterexample
        assert float(res.dHdt.subs(pt)) > 0

    def test_cross_coupled_field_needs_quadratic_form(self):
        # dH/dt = -(v - q)^2 with v = p/m... written expanded: needs the Gram argument
        v = self.p / self.m
        f = [v, -self.k * self.q - self.m * (v - self.q) + self.q * self.m * 0]
        H = self.H
        res = ph.verify_dynamics(f, (self.q, self.p), H, (self.m, self.k))
        # dH/dt = -v m (v - q) = -m v^2 + m q v: indefinite -> refuted
        assert res.status is ph.Status.REFUTED

    def test_match_to_verified_form(self):
        from phsym.models.components import mass_spring_damper

        msd = mass_spring_damper()
        qq, pp = msd.states
        mm, kk, cc = msd.params
        closed = ph.PHSystem("closed", msd.states, msd.hamiltonian, msd.J, msd.R, params=msd.params)
        res = ph.verify_dynamics(
            [pp / mm, -kk * qq - cc * pp / mm], msd.states, msd.hamiltonian, msd.params, form=closed
        )
        assert res.status is ph.Status.PROVED
        assert res.certificate.method == "match to verified pH form"

    def test_free_symbol_in_field_named(self):
        w = sp.Symbol("w", real=True)
        with pytest.raises(ph.ModelError, match=r"f: symbols w are free"):
            ph.verify_dynamics([self.p, w], (self.q, self.p), self.H, (self.m, self.k))

    def test_field_shape_named(self):
        with pytest.raises(ph.ModelError, match=r"f: expected \(2, 1\), found \(3, 1\)"):
            ph.verify_dynamics([self.p, self.q, self.q], (self.q, self.p), self.H, (self.m, self.k))


def test_match_and_verify_match():
    from phsym.models.components import mass_spring_damper

    msd = mass_spring_damper()
    q, p = msd.states
    m, k, cc = msd.params
    (u,) = msd.inputs
    assert ph.match([p / m, -k * q - cc * p / m + u], msd) == sp.zeros(2, 1)
    # trig identity in the residual must still simplify to 0
    f = [p / m * (sp.sin(q) ** 2 + sp.cos(q) ** 2), -k * q - cc * p / m + u]
    assert ph.match(f, msd) == sp.zeros(2, 1)
    assert ph.verify_match(f, msd).status is ph.Status.PROVED
    wrong = [p / m, -k * q + u]
    res = ph.verify_match(wrong, msd)
    assert res.status is ph.Status.REFUTED
    assert ph.match(wrong, msd)[1] == cc * p / m
    with pytest.raises(ph.ModelError, match=r"symbols z are free"):
        ph.match([p / m, sp.Symbol("z", real=True)], msd)
