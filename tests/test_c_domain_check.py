"""The generated C's run-time check of a value against its symbol's declared assumptions is
Python's (:func:`phsym._sym.domain_violation`), including sympy's facts of the exact value
(``prime``, ``composite``, ...). Before, the C checked only the sign and integrality tables: an
FMU or a standalone main took 4 for a parameter declared prime, which ``ph.simulate`` refuses
(the leftover of the parameter-facts change)."""

from __future__ import annotations

import ctypes
import math

import pytest
import sympy as sp

from phsym import _sym
from phsym.build import STRICT_FLAGS, compile_c

DECLS = [
    {"real": True},
    {"positive": True},
    {"integer": True, "nonnegative": True},
    {"odd": True},
    {"even": True},
    {"odd": True, "negative": True},
    {"prime": True},
    {"composite": True},
    {"real": True, "prime": False},
    {"real": True, "composite": False},
    {"integer": True, "prime": False},
    {"real": True, "noninteger": True},
    {"rational": True},
    {"irrational": True},
    {"real": True, "rational": False},
    {"algebraic": True, "real": True},
    {"transcendental": True, "real": True},
    {"real": True, "even": False},  # review 19: 2 was taken
    {"real": True, "odd": False},
]
VALUES = [
    -7.0, -4.0, -2.0, -1.0, -0.5, 0.0, 0.5, 1.0, 2.0, 3.0, 4.0, 9.0, 25.0, 97.0, 1e6 + 3,
    2147483647.0, 4294967291.0, 4294967297.0, 2.0**52 + 1, 2.0**53, 1e300, float("nan"), float("inf"),
    5e-324, -5e-324, -0.0, -(1 - 2.0**-54), -(1 - 2.0**-53), -(2.0**53 - 1), 2.0**53 - 1, 2.0**53 + 2,
]  # fmt: skip
"""1e6 + 3 is prime; 2^31 - 1 and 4294967291 are prime; 2^32 + 1 = 641 * 6700417;
2^52 + 1 = 17 * 264961 * ...; every double >= 2^53 is even. The smallest subnormal halves to 0
(the C took it for even, then named "integer"); -(1 - 2^-54) mod 2 rounds to 1 (Python took it
for odd, then named "integer")."""


@pytest.fixture(scope="module")
def violated(tmp_path_factory):
    d = tmp_path_factory.mktemp("domain")
    src = d / "check.c"
    src.write_text(
        "#include <stddef.h>\n"
        + _sym.c_domain_check()
        + "const char *check(double v, int a);\n"
        + "const char *check(double v, int a) { return phsym_violated(v, a); }\n"
    )
    lib = ctypes.CDLL(str(compile_c([src], "libcheck.so", flags=(*STRICT_FLAGS, "-fPIC"), cache_dir=d / "c")))
    lib.check.restype = ctypes.c_char_p
    lib.check.argtypes = (ctypes.c_double, ctypes.c_int)

    def fn(v: float, a: int) -> str | None:
        out = lib.check(v, a)
        return None if out is None else out.decode()

    return fn


@pytest.mark.parametrize("decl", DECLS, ids=lambda d: ",".join(f"{k}={v}" for k, v in d.items()))
def test_the_c_names_the_assumption_python_names(violated, decl):
    s = sp.Symbol("s", **decl)
    bits = _sym.assumption_bits(s)
    for v in VALUES:
        if math.isfinite(v):
            assert violated(v, bits) == _sym.domain_violation(s, v), (decl, v)
        else:  # the C says so first (Python's callers check finiteness before the domain)
            assert violated(v, bits) == "finite"


def test_a_prime_parameter_at_four_is_refused_by_the_c():
    # the case the C used to take: 4 for a parameter declared prime (sympy: Integer(4).is_prime False)
    n = sp.Symbol("n", prime=True)
    assert _sym.domain_violation(n, 4.0) == "prime"
    assert _sym.assumption_bits(n) & dict(_sym.ASSUMPTION_BITS)["prime"]


def test_a_declared_negated_parity_is_checked():
    # review 19's leftover: k declared real and not even took 2 (Python and the C)
    k = sp.Symbol("k", real=True, even=False)
    assert _sym.domain_violation(k, 2.0) == "not even" and _sym.domain_violation(k, 3.0) is None
    j = sp.Symbol("j", real=True, odd=False)
    assert _sym.domain_violation(j, -3.0) == "not odd" and _sym.domain_violation(j, 2.5) is None
