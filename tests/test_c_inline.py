"""The fused network kernels' printer (phsym.networks.c_inline): CasADi SX functions printed as
static inline C, compiled with warnings as errors and compared with CasADi's own evaluation."""

from __future__ import annotations

import ctypes
import shutil

import casadi as ca
import numpy as np
import pytest

import phsym as ph
from phsym.networks.c_inline import inline_c

needs_cc = pytest.mark.skipif(
    shutil.which("gcc") is None and shutil.which("cc") is None, reason="no C compiler"
)


def every_operation() -> ca.Function:
    """One SX function that uses every elementwise operation C99 has (and constants, a
    structural zero, an unused input, an output entry copied from an input and an output
    without entries, as an edge type without states has)."""
    x, p, unused = ca.SX.sym("x", 3), ca.SX.sym("p", 2), ca.SX.sym("u", 1)
    a, b, c = x[0], x[1], x[2]
    s = 0.5 + 0.25 * ca.sin(a) ** 2  # in (0.5, 0.75): inside every domain below
    terms = [
        a + b,
        a - b,
        a * b,
        a / (2.0 + b**2),
        -a,
        ca.exp(s),
        ca.log(s),
        s ** p[0],
        s**2.5,
        ca.sqrt(s),
        a**2,
        2 * a,
        ca.sin(a),
        ca.cos(a),
        ca.tan(s),
        ca.asin(s),
        ca.acos(s),
        ca.atan(a),
        a < b,
        a <= b,
        a == b,
        a != b,
        ca.logic_not(a < b),
        ca.logic_and(a < b, b < c),
        ca.logic_or(a < b, b < c),
        ca.floor(a * 3.7),
        ca.ceil(a * 3.7),
        ca.fmod(a * 7.0, 1.3),
        ca.fabs(a),
        ca.sign(a),
        ca.sign(a - a),
        ca.copysign(s, b),
        ca.if_else(a < b, c, 0),
        ca.erf(a),
        ca.fmin(a, b),
        ca.fmax(a, b),
        1 / (1 + s),
        ca.sinh(a),
        ca.cosh(a),
        ca.tanh(a),
        ca.asinh(a),
        ca.acosh(1 + s),
        ca.atanh(s - 0.5),
        ca.atan2(a, b),
        ca.log1p(s),
        ca.expm1(s),
        ca.hypot(a, b),
        ca.remainder(a * 7.0, 1.3),
        -1.5e-300 * p[1],
        ca.inf * (1 + s),
    ]
    out = ca.vertcat(*terms)
    return ca.Function("every", [x, p, unused], [out, ca.vertcat(ca.SX(1, 1), x[2]), ca.SX(0, 1)])


@needs_cc
def test_printed_kernel_agrees_with_casadi(tmp_path):
    f = every_operation()
    n0 = f.size1_out(0)
    src = tmp_path / "every.c"
    src.write_text(
        "#include <math.h>\n#include <stddef.h>\n"
        + inline_c(f, "every", ["x", "p", "u"], ["o0", "o1", "o2"])
        + "\nvoid call(const double *x, const double *p, const double *u, double *o0, double *o1) "
        "{ every(x, p, u, o0, o1, NULL); }\n"
    )
    lib = ctypes.CDLL(str(ph.compile_c([src], "every", cache_dir=tmp_path)))
    dp = ctypes.POINTER(ctypes.c_double)
    rng = np.random.default_rng(3)
    for _ in range(20):
        x, p, u = rng.normal(size=3), rng.uniform(0.5, 2.0, size=2), rng.normal(size=1)
        o0, o1 = np.full(n0, np.nan), np.full(2, np.nan)
        lib.call(*(v.ctypes.data_as(dp) for v in (x, p, u, o0, o1)))
        want0, want1, _ = (np.array(v).ravel() for v in f(x, p, u))
        np.testing.assert_allclose(o0, want0, rtol=1e-14, atol=0)
        assert o1.tolist() == [0.0, x[2]]


def test_refuses_what_c99_lacks_and_what_is_not_sx():
    x = ca.SX.sym("x")
    with pytest.raises(ph.ExportError, match="'erfinv' has no C99 form"):
        inline_c(ca.Function("f", [x], [ca.erfinv(x)]), "k", ["x"], ["o"])
    mx = ca.MX.sym("x")
    with pytest.raises(ph.ExportError, match="only SX functions can be inlined"):
        inline_c(ca.Function("g", [mx], [2 * mx]), "k", ["x"], ["o"])
    with pytest.raises(ph.ExportError, match="1 inputs and 1 outputs, not the names given"):
        inline_c(ca.Function("h", [x], [x]), "k", ["x", "y"], ["o"])
    m = ca.SX.sym("m", 2, 2)
    with pytest.raises(ph.ExportError, match="input 0 is not a dense column vector"):
        inline_c(ca.Function("q", [m], [m[0]]), "k", ["m"], ["o"])
    with pytest.raises(ph.ExportError, match="output 0 is not a column vector"):
        inline_c(ca.Function("r", [x], [ca.repmat(x, 2, 2)]), "k", ["x"], ["o"])
