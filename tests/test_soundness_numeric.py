"""Soundness of the verifier's numbers: floats, real values, certified evaluation, removable
singularities (review findings 04, 06, 07 and 09).

Each test cites its finding; each fails on the code before the fix. The exact values are
recomputed here with rationals (``fractions``-style: ``sp.Rational`` of a float is its binary
value), never with the verifier's own arithmetic.
"""

import numpy as np
import sympy as sp

import phsym as ph
from phsym import _sym, prove
from phsym.models.components import mass_spring_damper

P_, R_, I_ = ph.Status.PROVED, ph.Status.REFUTED, ph.Status.INCONCLUSIVE

q, p = sp.symbols("q p", real=True)
J2 = [[0, 1], [-1, 0]]
H2 = (q**2 + p**2) / 2


def _exact_form(R: sp.MatrixBase, v) -> sp.Rational:
    """v^T R v with every float read as its exact binary value."""
    Rq = R.applyfunc(lambda e: sp.Rational(float(e)))
    vq = sp.Matrix([sp.Rational(float(x)) for x in v])
    return (vq.T * Rq * vq)[0, 0]


# ---------------------------------------------------------------------------
# finding 04: float entries, LDL^T in 53-bit arithmetic


def test_04_float_R_with_a_rounded_zero_row_is_refuted_by_an_exact_vector():
    b = 100000001.0
    c = float(b * b)  # det = c - b**2 = -1 exactly
    s = ph.PHSystem("f", (q, p), H2, J=J2, R=[[1.0, b], [b, c]])
    res = ph.verify(s, time_limit=20)
    psd = res.check("R >= 0")
    assert res.status is R_ and psd.status is R_
    v = psd.evidence["vector"]
    assert _exact_form(s.R, v) == psd.evidence["value"] < 0
    # the witness of the finding: v = (b, -1) up to sign and scale
    assert v[0] * -1 == v[1] * b and _exact_form(s.R, (b, -1)) == -1


def test_04_float_third_is_refuted():
    s = ph.PHSystem("g", (q, p), H2, J=J2, R=[[3, 1], [1, 1 / 3]])
    res = ph.verify(s, time_limit=20)
    psd = res.check("R >= 0")
    assert psd.status is R_ and res.status is R_
    assert _exact_form(s.R, psd.evidence["vector"]) < 0
    assert sp.Rational(3) * sp.Rational(1 / 3) - 1 == -sp.Rational(1, 2**54)  # the exact det


def test_04_exact_witness_decides_numeric_matrices():
    # seeded random symmetric integer matrices, many singular: a witness exactly when not PSD
    rng = np.random.default_rng(4)
    for _ in range(40):
        B = sp.Matrix(3, 2, [int(x) for x in rng.integers(-3, 4, 6)])
        M = B * B.T - sp.diag(*[int(x) for x in rng.integers(0, 2, 3)])
        wit = prove._exact_psd_witness(sp.ImmutableMatrix(M))
        assert (wit is None) is M.is_positive_semidefinite
        if wit is not None:
            v = sp.Matrix([sp.Rational(x) for x in wit.vector])
            assert (v.T * M * v)[0, 0] == wit.value < 0


def test_04_certificates_say_floats_are_exact_binary_values():
    s = ph.PHSystem("h", (q, p), H2, J=J2, R=[[0.5, 0.25], [0.25, 0.5]])
    res = ph.verify(s, time_limit=20)
    assert res.status is P_
    assert "exact binary values" in res.check("R >= 0").certificate.detail
    assert _sym.exact(sp.Float(0.1)) == sp.Rational(3602879701896397, 2**55)


# ---------------------------------------------------------------------------
# finding 06: H, J, R, g (and f) must be real-valued on the declared domain


def test_06_H_not_real_for_negative_q_is_refuted():
    c = sp.Symbol("c", positive=True)
    s = ph.PHSystem("a", (q, p), p**2 / 2 + sp.sqrt(q), J=J2, R=[[c, 0], [0, 0]], params=(c,))
    res = ph.verify(s, time_limit=20)
    real = res.check("H, J, R, g real")
    assert res.status is R_ and real.status is R_ and "H = " in real.reason
    assert res.check("dH/dt <= 0").status is not P_
    val = s.hamiltonian.subs({k: sp.Rational(v) for k, v in real.counterexample.items()})
    assert sp.im(sp.N(val, 30)) != 0


def test_06_R_with_sqrt_of_k_minus_1_is_refuted():
    k = sp.Symbol("k", positive=True)
    s = ph.PHSystem("b", (q, p), H2, J=J2, R=[[1, sp.sqrt(k - 1)], [sp.sqrt(k - 1), k]], params=(k,))
    res = ph.verify(s, time_limit=20)
    psd = res.check("R >= 0")
    assert res.status is R_ and psd.status is R_ and "R[0,1]" in psd.reason
    assert psd.counterexample[k] < 1  # where sqrt(k - 1) is imaginary


def test_06_R_with_an_imaginary_unit_is_refuted():
    s = ph.PHSystem("c", (q, p), H2, J=J2, R=[[1, sp.I], [sp.I, 1]])
    res = ph.verify(s, time_limit=20)
    assert res.status is R_ and res.check("R >= 0").status is R_
    assert prove.prove_psd(s.R) is None


def test_06_not_proved_real_is_inconclusive_naming_the_entry():
    # acos(tanh(q)/2) is real (|tanh q / 2| < 1) but no rule shows it: open, not proved
    s = ph.PHSystem("d", (q, p), H2 + sp.acos(sp.tanh(q) / 2), J=J2)
    res = ph.verify(s, time_limit=20)
    real = res.check("H, J, R, g real")
    assert res.status is I_ and real.status is I_
    assert "acos(tanh(q)/2) not proved real" in real.reason and "declare q" in real.reason
    assert res.check("dH/dt <= 0").status is I_


def test_06_non_real_vector_field_is_refuted():
    # dH/dt = q(-q + i p) + p(-p - i q) = -(q^2 + p^2) is real, but f is not
    res = ph.verify_dynamics([-q + sp.I * p, -p - sp.I * q], (q, p), H2, time_limit=20)
    assert res.status is R_
    assert "f[0,0]" in res.check("f, H, supply real").reason


def test_06_real_models_stay_proved_and_carry_the_realness_proof():
    res = ph.verify(mass_spring_damper(), time_limit=20)
    assert res.status is P_
    assert "real rules" in res.check("dH/dt <= y^T u").certificate.methods()


# ---------------------------------------------------------------------------
# finding 07: a value is used only when its digits are certain

ZERO = sp.cosh(q) ** 2 - sp.sinh(q) ** 2 - 1  # identically 0; evalf at q = 200 has no correct digit


def test_07_uncertified_value_is_no_value():
    assert _sym.eval_hp(ZERO, {q: 200.0}) is None
    assert _sym.eval_hp(q**2 - 2 * q, {q: 2.0}).is_zero  # exact rational value
    assert _sym.eval_hp(sp.exp(q), {q: 1.0}) == sp.Float(sp.E.evalf(60), 50)


def test_07_candidate_point_gives_no_fake_counterexample():
    res = ph.verify_dynamics([-q], (q,), q**2 / 2, supply=ZERO, candidates=[{q: 200.0}], time_limit=4)
    assert res.status is not R_


def test_07_R_with_an_identically_constant_entry_is_not_refuted():
    r11 = sp.cosh(100 * q) ** 2 - sp.sinh(100 * q) ** 2 - sp.Rational(999, 1000)  # = 1/1000
    s = ph.PHSystem("s", (q, p), H2, J=J2, R=[[r11, 0], [0, 0]])
    res = ph.verify(s, time_limit=4)
    assert res.check("R >= 0").status is not R_ and res.status is not R_


def test_07_verify_match_of_an_exact_law_is_not_refuted():
    msd = mass_spring_damper()
    qq, pp = msd.states
    m, k, c = msd.params
    (u,) = msd.inputs
    z = sp.cosh(100 * qq) ** 2 - sp.sinh(100 * qq) ** 2 - 1
    res = ph.verify_match([pp / m, -k * qq - c * pp / m + u + z], msd, time_limit=20)
    assert res.status is P_


def test_07_construction_does_not_refute_an_exactly_skew_J_or_symmetric_R():
    z = sp.cosh(1000 * q) ** 2 - sp.sinh(1000 * q) ** 2 - 1  # 0; e^2000 terms at sampled q
    assert ph.PHSystem("j", (q, p), H2, J=[[0, 1 + z], [-1, 0]]).n == 2
    assert ph.PHSystem("r", (q, p), H2, J=J2, R=[[1, z], [0, 1]]).n == 2
    a, b = ph.Port("a", [[1]]), ph.Port("b", [[1]])
    assert ph.Coupling((a, b), [[0, 1 + z.subs(q, p)], [-1, 0]]).certificate is not None


# ---------------------------------------------------------------------------
# finding 09: equality that cancels a denominator holds where the law is defined


def _msd():
    msd = mass_spring_damper()
    q_, p_ = msd.states
    m, k, c = msd.params
    (u,) = msd.inputs
    return msd, q_, p_, m, k, c, u


def test_09_removable_singularity_is_stated_in_the_certificate():
    msd, q_, p_, m, k, c, u = _msd()
    f = [p_ / m, -k * q_ - c * p_ / m + u * (q_**2 - 1) / (q_ - 1) - q_ * u]
    res = ph.verify_match(f, msd)
    assert res.status is P_ and res.claim.endswith("where f is defined")
    cert = res.check("residual[p]").certificate
    assert cert.method == "simplification where defined"
    assert cert.data["denominators"] == (q_ - 1,) and "q - 1 != 0" in cert.detail
    # denominators that never vanish (m > 0) are not listed: the plain law stays plainly proved
    res = ph.verify_match([p_ / m, -k * q_ - c * p_ / m + u], msd)
    assert res.status is P_ and res.claim == "f = (J - R) grad H + g u"
    assert {ch.certificate.method for ch in res.checks} == {"simplification"}
