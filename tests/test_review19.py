"""Regression tests of review 19 (the controller C's constants)."""

import pytest
import sympy as sp

import phsym as ph
from phsym.controller import STATUS_CODES


def test_rational_and_float_constants_beyond_float_or_double_build(tmp_path):
    """Review 18 printed an Integer beyond ``int`` as its nearest double, but a Rational was still
    ``p.0/q.0`` and a Float its literal: ``10**40/3 q`` and ``1e300 q`` failed the float build
    ('floating constant exceeds range of float'), ``3/10**50 q`` too ('truncated to zero'), and
    ``q/10**400`` the double build."""
    q = sp.Symbol("q", real=True)
    big, small = sp.Rational(10**40, 3), sp.Rational(3, 10**50)
    law = sp.Matrix([big * q, small * q, q + q / sp.Integer(10) ** 400, sp.Float("1e300") * q])
    gen = ph.generate_controller_c(ph.Controller("c", (q,), law=law), tmp_path, {}, prefix="tr")
    lib = ph.CompiledController(gen)
    status, u = lib.step("c", lib.init("c"), [0.5], [], 0.1)
    assert status == 0
    assert u == [float(big / 2), float(small / 2), 0.5, 5e299]  # the nearest doubles, not p.0/q.0
    lf = ph.CompiledController(gen, real="float")  # 10**40 / 3 is no float: HUGE_VALF
    assert lf.step("c", lf.init("c"), [0.5], [], 0.1)[0] == STATUS_CODES["NOT_FINITE"]
    fine = ph.generate_controller_c(
        ph.Controller("c", (q,), law=sp.Matrix([small * q + q])), tmp_path / "f", {}, prefix="tf"
    )
    lf = ph.CompiledController(fine, real="float")  # 3e-50 is 0 in float
    assert lf.step("c", lf.init("c"), [0.5], [], 0.1) == (0, [0.5])
    with pytest.raises(ph.ModelError, match=r"the constant 10+/3 does not fit a C double"):
        ph.generate_controller_c(
            ph.Controller("c", (q,), law=sp.Matrix([sp.Rational(10**400, 3) * q])), tmp_path / "d", {}
        )
