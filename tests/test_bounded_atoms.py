"""Positivity through the ranges of bounded functions (``phsym.prove._prove_bounded_atoms``).

A configuration-dependent mass or damping such as ``2 + sin q`` or ``b + d + b cos q`` is never
zero, but the sign rules alone do not show it. The rule replaces each bounded atom by a value
that covers its range, ``t = (lo + hi v)/(1 + v)`` with ``v >= 0`` plus the attained upper end,
and proves every case by the sign rules. Every claim below is checked against the function's
true minimum on a grid that contains its critical points (``q = k pi/2``), and the fuzz checks
that no false claim is proved.
"""

import mpmath as mp
import numpy as np
import pytest
import sympy as sp
from scipy.integrate import solve_ivp

import phsym as ph
from phsym import Status
from phsym.prove import (
    _prove_bounded_atoms,
    _univariate_sign,
    check_nonnegative,
    check_real,
    prove_nonnegative,
    prove_positive,
    prove_psd,
    prove_real,
)

P_, I_ = ph.Status.PROVED, ph.Status.INCONCLUSIVE
q, q2, x = sp.symbols("q q2 x", real=True)
b, d = sp.symbols("b d", positive=True)

# q = k pi/2 (the extremes of sin and cos) and a grid between them; x on [-10, 10] with 0
_CRIT = np.arange(-2, 3) * np.pi / 2


def _axis(s: sp.Symbol, n: int) -> np.ndarray:
    if s == x:
        return np.concatenate([np.linspace(-10, 10, n), [0.0]])
    return np.unique(np.concatenate([np.linspace(-np.pi, np.pi, n), _CRIT]))


def _grid_min(expr: sp.Expr) -> float:
    """The minimum of ``expr`` over a grid of its real symbols (q, q2 on [-pi, pi] with their
    critical points k pi/2, x on [-10, 10] with 0), with b = d = 1 if they occur."""
    expr = expr.subs({b: 1, d: 1})
    syms = sorted(expr.free_symbols, key=str)
    n = 4001 if len(syms) == 1 else 401
    f = sp.lambdify(syms, expr, "numpy")
    return float(np.min(f(*np.meshgrid(*[_axis(s, n) for s in syms], indexing="ij"))))


@pytest.mark.parametrize(
    "expr",
    [
        2 + sp.sin(q),
        3 + 2 * sp.cos(q),
        b + d + b * sp.cos(q),  # an inertia I0 + m e r cos q with I0 = m e r + d
        2 + sp.sin(q) * sp.cos(q2),
        1 + sp.tanh(x),
        sp.pi / 2 + sp.atan(x),
        sp.sin(q) ** 2 - sp.sin(q) + 1,  # minimum 3/4
        2 - sp.sin(q) - sp.sin(q) ** 3 / 2,  # minimum 1/2
        1 / (2 + sp.cos(q)),
    ],
)
def test_positive_through_ranges_is_proved_and_true(expr):
    cert = prove_positive(expr)
    assert cert is not None and cert.method == "bounded atoms", cert
    assert _grid_min(expr) > 0


@pytest.mark.parametrize(
    "expr",
    [1 + sp.sin(q), 1 - sp.cos(q), 1 - sp.sech(x), 1 + sp.sin(q) * sp.cos(q2), (2 + sp.sin(q)) * x**2],
)
def test_zero_at_a_point_is_nonnegative_not_positive(expr):
    # each reaches 0 (sin q = -1, cos q = 1, x = 0, sin q cos q2 = -1)
    assert prove_nonnegative(expr) is not None
    assert prove_positive(expr) is None
    assert _grid_min(expr) == pytest.approx(0, abs=1e-12)


@pytest.mark.parametrize(
    "expr",
    [
        1 + 2 * sp.sin(q),
        1 + sp.Rational(10001, 10000) * sp.sin(q),
        b + d * sp.cos(q),  # needs b >= d, which the assumptions do not give
        sp.sin(q) + sp.cos(q2) + sp.Rational(19, 10),  # -2 < -1.9
        2 + sp.sin(sp.Symbol("z")),  # a complex argument: sin is unbounded
    ],
)
def test_not_positive_is_not_proved(expr):
    assert prove_positive(expr) is None and prove_nonnegative(expr) is None


def test_fuzz_no_false_claim_is_proved():
    """Random polynomials of degree <= 3 in sin q and cos q (dependent atoms, treated as
    independent by the rule) or sin q and cos q2, small integer coefficients: every proof is
    checked against the grid minimum, which contains the critical points of the linear cases."""
    rng = np.random.default_rng(2026)
    proved = 0
    for k in range(120):
        s, c = sp.sin(q), (sp.cos(q) if k % 2 else sp.cos(q2))
        monos = [s, c, s**2, s * c, c**2, s**3, c**3][: rng.integers(1, 8)]
        expr = sp.Integer(int(rng.integers(0, 6))) + sum(int(rng.integers(-2, 3)) * m for m in monos)
        if not expr.free_symbols:
            continue
        low = _grid_min(expr)
        # the rule itself (the whole provers add slow rewrites that fail on most of these)
        if _prove_bounded_atoms(expr, strict=True) is not None:
            proved += 1
            assert low > 0, expr
        if _prove_bounded_atoms(expr, strict=False) is not None:
            assert low > -1e-12, expr
    assert proved >= 10  # the fuzz reaches the rule


def test_state_dependent_damping_is_proved_psd():
    assert prove_psd(sp.Matrix([[2 + sp.cos(q), 0], [0, b]])) is not None
    # pivot 1, then 2 + sin q - 1 = 1 + sin q >= 0
    assert prove_psd(sp.Matrix([[2 + sp.sin(q), 1], [1, 1]])) is not None
    assert prove_psd(sp.Matrix([[1 + 2 * sp.sin(q), 0], [0, 1]])) is None


def test_configuration_dependent_mass_is_proved_and_energy_falls():
    """H = p^2 / (2 (2 + sin q)) + q^2/2 with damping 1/10 on p: the denominator of H is shown
    nonzero, so the continuity guard passes and dH/dt <= 0 is PROVED. Checked on the flow
    (scipy, rtol 1e-10): H never rises by more than 1e-9."""
    p = sp.Symbol("p", real=True)
    H = p**2 / (2 * (2 + sp.sin(q))) + q**2 / 2
    c = sp.Rational(1, 10)
    res = ph.verify(ph.PHSystem("mass", (q, p), H, J=[[0, 1], [-1, 0]], R=[[0, 0], [0, c]]))
    assert res.check("dH/dt <= 0").status is P_, str(res)
    dH = sp.lambdify((q, p), [sp.diff(H, q), sp.diff(H, p)])
    Hf = sp.lambdify((q, p), H)

    def f(_t, y):
        hq, hp = dH(*y)
        return [hp, -hq - float(c) * hp]

    sol = solve_ivp(f, (0, 30), [1.5, 2.0], rtol=1e-10, atol=1e-12, dense_output=True)
    energy = [Hf(*sol.sol(t)) for t in np.linspace(0, 30, 3001)]
    assert max(np.diff(energy)) < 1e-9 and energy[-1] < energy[0] - 0.5


def test_a_network_of_agents_with_such_a_mass_is_proved():
    p = sp.Symbol("p", real=True)
    H = p**2 / (2 * (b + d + b * sp.cos(q))) + (1 - sp.cos(q))
    agent = ph.PHSystem(
        "wobbly", (q, p), H, J=[[0, 1], [-1, 0]], R=[[0, 0], [0, d]], ports={"f": [[0], [1]]}, params=(b, d)
    )
    z = sp.Symbol("z", real=True)
    spring = ph.PHSystem("spring", (z,), z**2 / 2, J=[[0]], ports={"in": [[1]]})
    net = ph.network([(0, 1), (1, 2), (2, 0)], agent, spring, "f", "in")
    assert ph.verify(net).status is P_


def test_certificate_names_the_atoms_and_cases():
    cert = prove_positive(2 + sp.sin(q) * sp.cos(q2))
    assert set(cert.data["atoms"]) == {sp.sin(q), sp.cos(q2)}
    forms = cert.data["forms"]
    assert len(forms) == 4  # (interval, upper end) for each of the two atoms
    rng = np.random.default_rng(3)
    for form in forms:
        for _ in range(20):
            vals = {
                v: sp.Rational(int(rng.integers(0, 1000)), int(rng.integers(1, 100)))
                for v in form.free_symbols
            }
            assert form.xreplace(vals) > 0


_QE = sp.Symbol("qe", extended_real=True)  # may be +-oo


@pytest.mark.parametrize(
    ("expr", "zero_at"),
    [
        (1 - sp.tanh(_QE), {_QE: sp.oo}),  # tanh(oo) = 1
        (sp.pi / 2 - sp.atan(_QE), {_QE: sp.oo}),  # atan(oo) = pi/2
        (1 + sp.erf(_QE), {_QE: -sp.oo}),  # erf(-oo) = -1
        (1 - sp.tanh(sp.oo * (sp.Rational(1, 10**6) - q**2)), {q: 0}),  # tanh(oo) = 1 for |q| < 1/1000
    ],
)
def test_an_argument_that_may_be_infinite_reaches_the_open_ends(expr, zero_at):
    # adversarial review 9: each was PROVED > 0 by the rule (the first three by prove_positive;
    # in the last, the screen's three samples happen to miss |q| < 1/1000)
    assert expr.subs(zero_at) == 0
    assert _prove_bounded_atoms(expr, strict=True) is None
    assert prove_positive(expr) is None
    if all(s.is_finite for s in expr.free_symbols):
        assert _prove_bounded_atoms(expr, strict=False) is not None  # >= 0 on the closed range
    else:  # an extended-real symbol is not real (below): no proof of either kind
        assert _prove_bounded_atoms(expr, strict=False) is None


_QP = sp.Symbol("qp", extended_positive=True)  # may be +oo


@pytest.mark.parametrize(
    ("expr", "zero_at"),
    [
        (sp.sech(_QE), {_QE: sp.oo}),
        (1 / sp.cosh(_QE), {_QE: sp.oo}),
        (sp.exp(-_QP), {_QP: sp.oo}),
    ],
)
def test_a_symbol_that_may_be_infinite_is_not_real(expr, zero_at):
    # sympy 1.14 itself says expr.is_positive (review 9's leftover): its sign rules take limits
    # at +-oo, where each is 0. The proofs are about finite values: such a symbol is refused,
    # named, with what to declare instead.
    assert expr.subs(zero_at) == 0 and expr.is_positive is True
    assert prove_positive(expr) is None and prove_nonnegative(expr) is None
    r = check_nonnegative(expr, "e >= 0")
    assert r.status is Status.INCONCLUSIVE
    (sym,) = zero_at
    assert f"{sym} may be +-oo" in r.reason and "real=True" in r.reason


@pytest.mark.parametrize(
    ("expr", "at", "value"),
    [
        (sp.sech(sp.oo * q), {q: 1}, 0),  # sympy 1.14: sech(oo*q).is_positive for a real q
        (1 / sp.cosh(sp.oo * q), {q: 1}, 0),
    ],
)
def test_an_infinite_number_is_not_real(expr, at, value):
    # review 13: the finite-symbol guard let an infinite *number* through, and sympy's sign
    # rules take its limits: prove_positive(sech(oo*q)) was PROVED, though sech(oo*1) = 0
    assert expr.subs(at) == value and expr.is_positive is True
    assert prove_positive(expr) is None
    # and oo*q was "real wherever defined" (check_real PROVED), though it is oo at q = 1
    assert (sp.oo * q).subs(q, 1) == sp.oo
    assert prove_real(sp.oo * q) is None
    r = check_real([("H", sp.oo * q)], "H real")
    assert r.status is Status.INCONCLUSIVE and "oo, not a finite number" in r.reason


# ---------------------------------------------------------------------------
# polynomials in one variable: exact root counting (Sturm), phsym.prove._univariate_sign


def _true_min(coeffs: list[int], domain: str) -> mp.mpf:
    """The minimum of the polynomial (coefficients highest first) over its domain ("real",
    "nonnegative", "positive"), at 50 digits: over the real critical points (mpmath's roots of
    P'), the end 0 of a half-line and two far points. A double root gives a value ~1e-50. On
    (0, oo) the end 0 is not in the domain: there the value just right of 0 has the sign of
    the lowest nonzero coefficient, and a 0 at the end with that sign positive counts as
    positive (returned as +1e-10, above the test's thresholds)."""
    mp.mp.dps = 50
    deg = len(coeffs) - 1
    dcoeffs = [c * (deg - i) for i, c in enumerate(coeffs[:-1])]
    while dcoeffs and dcoeffs[0] == 0:
        dcoeffs = dcoeffs[1:]
    pts = [mp.mpf(-1e6), mp.mpf(1e6)]
    if len(dcoeffs) > 1:
        pts += [r.real for r in mp.polyroots(dcoeffs, maxsteps=200, extraprec=200) if abs(r.imag) < 1e-30]
    if domain == "real":
        return min(mp.polyval(coeffs, t) for t in [*pts, mp.mpf(0)])
    if domain == "nonnegative":
        return min(mp.polyval(coeffs, t) for t in [*pts, mp.mpf(0)] if t >= 0)
    inner = [mp.polyval(coeffs, t) for t in pts if t > mp.mpf("1e-40")]
    lowest = next(c for c in reversed(coeffs) if c != 0)
    edge = mp.mpf(coeffs[-1]) if coeffs[-1] != 0 else (mp.mpf("1e-10") if lowest > 0 else mp.mpf(-1))
    return min([*inner, edge])


def test_univariate_polynomials_are_decided_by_root_counting():
    q = sp.Symbol("q", real=True)
    assert prove_positive(q**2 - q + 1).method == "Sturm"  # minimum 3/4: no sign rule sees it
    assert prove_positive(1 / (q**2 - q + 1)).method == "Sturm"
    assert prove_positive(q**2 - 2 * q + 1) is None  # (q - 1)^2: 0 at q = 1
    assert prove_nonnegative((q - 1) ** 2 * (q + 2)) is None  # negative below -2
    y = sp.Symbol("y", positive=True)
    assert prove_positive(y**3 - y + 1) is not None  # minimum 1 - 2/(3 sqrt 3) at y = 1/sqrt 3
    assert prove_positive(y**2 - y + sp.Rational(1, 4)) is None  # (y - 1/2)^2
    # negative and nonpositive variables are mirrored (x = -u); a nonpositive one recursed
    # without end before (u was declared "not positive and nonnegative", i.e. nonpositive)
    n, m = sp.Symbol("n", negative=True), sp.Symbol("m", nonpositive=True)
    assert _univariate_sign(n**2 + n + 1, strict=True) is not None
    assert _univariate_sign(-(n**3), strict=True) is not None and _univariate_sign(n, strict=False) is None
    assert _univariate_sign(m**2 - m, strict=False) is not None  # m (m - 1) >= 0 for m <= 0
    assert _univariate_sign(m**2 - m, strict=True) is None  # 0 at m = 0
    assert _univariate_sign(-m + m**3, strict=False) is None  # m (m^2 - 1) < 0 on (-1, 0)


@pytest.mark.parametrize("domain", ["real", "nonnegative", "positive", "negative", "nonpositive"])
def test_fuzz_univariate_no_false_claim_is_proved(domain):
    """Random polynomials of degree <= 4 with coefficients in [-3, 3], as squares times factors
    too (double roots, roots at 0): every claim the rule proves is checked against the true
    minimum at 50 digits (critical points from mpmath)."""
    x = sp.Symbol("x", **{domain: True})
    rng = np.random.default_rng(
        {"real": 1, "nonnegative": 2, "positive": 3, "negative": 4, "nonpositive": 5}[domain]
    )
    proved = refused = 0
    for k in range(150):
        if k % 3 == 0:  # a square times a linear or constant factor: double roots
            a, b2, c = (int(rng.integers(-3, 4)) for _ in range(3))
            expr = sp.expand((x - a) ** 2 * (b2 * x + c) if k % 2 else (a * x - b2) ** 2 + c)
        else:
            expr = sum(int(rng.integers(-3, 4)) * x**j for j in range(int(rng.integers(1, 5)) + 1))
        if not sp.sympify(expr).free_symbols:
            continue
        coeffs = [int(c) for c in sp.Poly(expr, x).all_coeffs()]
        if domain in ("negative", "nonpositive"):  # P(x) on x < 0 is P(-u) on u > 0
            deg = len(coeffs) - 1
            coeffs = [c * (-1) ** (deg - i) for i, c in enumerate(coeffs)]
        low = _true_min(coeffs, {"negative": "positive", "nonpositive": "nonnegative"}.get(domain, domain))
        strict = _univariate_sign(sp.sympify(expr), strict=True)
        weak = _univariate_sign(sp.sympify(expr), strict=False)
        if strict is not None:
            proved += 1
            assert low > mp.mpf("1e-20"), (expr, low)
        if weak is not None:
            assert low > -mp.mpf("1e-20"), (expr, low)
        else:
            refused += 1
        if low > mp.mpf("1e-20"):  # the rule is exact: a true claim is proved
            assert strict is not None, (expr, low)
        if low >= 0 or abs(low) < mp.mpf("1e-40"):
            assert weak is not None, (expr, low)
    assert proved >= 15 and refused >= 15


def test_univariate_constant_numerator_of_undecidable_sign_is_not_a_crash():
    """A numerator that is a number sympy cannot compare with 0 (here exactly 0, written as a
    sum of cosines) over a positive denominator: ``num > 0`` raised TypeError (review 10)."""
    q = sp.Symbol("q", real=True)
    zero = sp.cos(2 * sp.pi / 7) + sp.cos(4 * sp.pi / 7) + sp.cos(6 * sp.pi / 7) + sp.Rational(1, 2)
    assert prove_positive(zero / (q**2 + 1)) is None
    assert prove_nonnegative(zero / (q**2 - q + 1)) is None  # true, but not decided: no crash
    assert prove_positive((zero + 1) / (q**2 - q + 1)).method == "Sturm"


def test_univariate_root_counting_keeps_a_deadline_off_the_main_thread():
    """Off the main thread no alarm interrupts a call: a polynomial of degree 302 in a few
    nodes (which ``Deadline.affordable`` admits) counted its roots for minutes past a 3 s
    limit (review 10). There the rule is refused above a small degree or long coefficients."""
    import threading

    from phsym._deadline import Deadline
    from phsym.prove import _prove_univariate

    q = sp.Symbol("q", real=True)
    big = (q**60 - q**7 + 2) ** 3 * (q**61 + q + 5) ** 2 + 3
    wide = sp.Mul(*[q**8 + (2**100 + k) * q**k - 3**70 for k in range(1, 5)]) + 1
    out: dict[str, object] = {}

    def run() -> None:
        out["big"] = _prove_univariate(big, strict=True, deadline=Deadline.after(3))
        out["wide"] = _prove_univariate(wide, strict=False, deadline=Deadline.after(3))
        out["small"] = _prove_univariate(q**2 - q + 1, strict=True, deadline=Deadline.after(3))

    th = threading.Thread(target=run, daemon=True)
    th.start()
    th.join(30)
    assert not th.is_alive()
    assert out["big"] is None and out["wide"] is None and out["small"] is not None
