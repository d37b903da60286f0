"""Internal symbolic and numeric helpers shared by the declaration, proof and composition code.

Nothing here is public API. The rule everywhere: a helper may answer "unknown"
(``None``), but never a wrong ``True`` or ``False``.
"""

from __future__ import annotations

import functools
from collections.abc import Iterable, Mapping, Sequence
from typing import Any

import numpy as np
import sympy as sp
from sympy.core.function import AppliedUndef

from ._deadline import NO_DEADLINE, Deadline
from .errors import PHSymTypeError

HP_DIGITS = 50  # significant digits used to re-check numeric counterexamples
NONZERO_THRESHOLD = sp.Float("1e-30", HP_DIGITS)

#: The value tests of the assumptions a proof may use, the most specific of each group first
#: (sign, then integrality): numpy predicates, so they take a float or an array.
SIGN_TESTS: tuple[tuple[str, Any], ...] = (
    ("zero", lambda v: np.equal(v, 0.0)),
    ("positive", lambda v: np.greater(v, 0.0)),
    ("nonnegative", lambda v: np.greater_equal(v, 0.0)),
    ("negative", lambda v: np.less(v, 0.0)),
    ("nonpositive", lambda v: np.less_equal(v, 0.0)),
    ("nonzero", lambda v: np.not_equal(v, 0.0)),
)
WHOLE_TESTS: tuple[tuple[str, Any], ...] = (
    ("even", lambda v: np.mod(v, 2.0) == 0),
    # fmod is exact; mod is not for a negative v (-(1 - 2**-54) mod 2 rounds to 1: "odd")
    ("odd", lambda v: np.abs(np.fmod(v, 2.0)) == 1),
    ("integer", lambda v: np.mod(v, 1.0) == 0),
)


_EXOTIC_FACTS = ("prime", "composite", "rational", "irrational", "algebraic", "transcendental", "noninteger")
"""Assumptions the sign and integrality tables do not cover; a value is checked against them
by sympy's facts of its exact binary value (:func:`admits`): ``4`` is not ``prime``."""

_NEGATED_ONLY = ("even", "odd")
"""Parities whose declared negation (``even=False``: no even integer) the integrality table,
which tests what is declared true, does not cover; checked like :data:`_EXOTIC_FACTS`."""

#: The same tests for generated C (a condition on the double ``v`` that holds when the value
#: satisfies the assumption), in the order of :data:`SIGN_TESTS` and :data:`WHOLE_TESTS`.
_C_TESTS: Mapping[str, str] = {
    "zero": "v == 0.0",
    "positive": "v > 0.0",
    "nonnegative": "v >= 0.0",
    "negative": "v < 0.0",
    "nonpositive": "v <= 0.0",
    "nonzero": "v != 0.0",
    "even": "phsym_whole(v) && phsym_whole(v / 2.0)",  # 5e-324 / 2 rounds to 0, which is whole
    "odd": "phsym_whole(v) && !phsym_whole(v / 2.0)",
    "integer": "phsym_whole(v)",
}
#: Whether the exact binary value of the finite double ``v`` has each fact of
#: :data:`_EXOTIC_FACTS`, in C (sympy's facts of ``Rational(v)``, as :func:`_lacked_fact` asks:
#: every double is rational and algebraic, none is irrational or transcendental).
_C_HAS: Mapping[str, str] = {
    "prime": "phsym_prime(v)",
    "composite": "(phsym_whole(v) && v > 1.0 && !phsym_prime(v))",
    "rational": "1",
    "irrational": "0",
    "algebraic": "1",
    "transcendental": "0",
    "noninteger": "!phsym_whole(v)",
}
#: The C tests of the facts of :data:`_EXOTIC_FACTS` declared true (``"prime"``), then of those
#: declared false (``"not prime"``): the order of :func:`_lacked_fact`, so that the C names the
#: assumption Python names.
_C_FACT_TESTS: tuple[tuple[str, str], ...] = (
    *((f, _C_HAS[f]) for f in _EXOTIC_FACTS),
    *((f"not {f}", f"!{_C_HAS[f]}") for f in _EXOTIC_FACTS),
    *((f"not {f}", f"!({_C_TESTS[f]})") for f in _NEGATED_ONLY),
)
#: Each assumption's bit in the masks the generated C checks (:func:`assumption_bits`).
ASSUMPTION_BITS: tuple[tuple[str, int], ...] = tuple(
    (flag, 1 << i)
    for i, flag in enumerate((*(f for f, _ in (*SIGN_TESTS, *WHOLE_TESTS)), *(f for f, _ in _C_FACT_TESTS)))
)


def assumption_bits(s: sp.Symbol) -> int:
    """The mask of the assumptions declared on ``s`` that values are checked against
    (:data:`ASSUMPTION_BITS`; 0 for a plain real), for the generated C's tables: the sign and
    integrality of the tables, and sympy's facts of :data:`_EXOTIC_FACTS` (``prime``, and
    ``not prime`` for a symbol declared ``prime=False``)."""
    facts = s.assumptions0
    have = {f for f, _ in (*SIGN_TESTS, *WHOLE_TESTS) if getattr(s, f"is_{f}", None) is True}
    have |= {f if facts[f] else f"not {f}" for f in _EXOTIC_FACTS if facts.get(f) is not None}
    have |= {f"not {f}" for f in _NEGATED_ONLY if facts.get(f) is False}
    return sum(bit for flag, bit in ASSUMPTION_BITS if flag in have)


def c_domain_check() -> str:
    """C99 of ``phsym_violated(v, a)``: the first assumption of the mask ``a``
    (:func:`assumption_bits`) that the value ``v`` violates, ``"finite"`` for a NaN or an
    infinity, or NULL: the tests of :func:`domain_violation`, in its order (the sign and
    integrality tables, then sympy's facts of the exact value, ``prime``, ``composite``, ..., in
    :func:`_lacked_fact`'s order). One text for every generated program that checks values (the
    example mains, the FMU)."""
    tests, table = "", {**_C_TESTS, **dict(_C_FACT_TESTS)}
    for flag, bit in ASSUMPTION_BITS:
        test = table[flag]
        if test in ("1", "!0"):  # every double has it
            continue
        if test in ("0", "!1"):  # no double has it (a value can only be refused)
            tests += f'    if (a & {bit}) return "{flag}";\n'
        else:
            tests += f'    if ((a & {bit}) && !({test})) return "{flag}";\n'

    return (
        "/* v is a whole number (v finite; every double of magnitude >= 2^52 is one) */\n"
        "static int phsym_whole(double v) {\n"
        "    return v >= 4503599627370496.0 || v <= -4503599627370496.0 || v == (double)(long long)v;\n"
        "}\n\n"
        "/* v is a prime number (every double of magnitude >= 2^53 is even; below, trial division) */\n"
        "static int phsym_prime(double v) {\n"
        "    unsigned long long n, d;\n"
        "    if (!phsym_whole(v) || v < 2.0 || v >= 9007199254740992.0) return 0;\n"
        "    n = (unsigned long long)v;\n"
        "    if (n % 2ULL == 0ULL) return n == 2ULL;\n"
        "    for (d = 3ULL; d <= n / d; d += 2ULL)\n"
        "        if (n % d == 0ULL) return 0;\n"
        "    return 1;\n"
        "}\n\n"
        "/* the first assumption of the mask a (bits of phsym._sym.ASSUMPTION_BITS) that v violates,\n"
        ' * "finite" for a NaN or an infinity, or NULL (the tests of phsym._sym.domain_violation) */\n'
        "static const char *phsym_violated(double v, int a) {\n"
        '    if (!(v - v == 0.0)) return "finite";\n'
        f"{tests}"
        "    return NULL;\n"
        "}\n"
    )


def domain_violations(s: sp.Symbol, values: np.ndarray, limit: int = 5) -> list[tuple[int, str]]:
    """The first ``limit`` indices of ``values`` (many values of one symbol: the copies of a
    network element's state or parameter) that violate an assumption declared on ``s``, with
    that assumption: the strongest declared sign (the order of :data:`SIGN_TESTS`) and the
    strongest integrality (:data:`WHOLE_TESTS`), vectorised."""
    out: list[tuple[int, str]] = []
    for flag, ok in _declared(s)[1]:
        out += [(int(i), flag) for i in np.flatnonzero(~np.asarray(ok(values), dtype=bool))[:limit]]
    if _exotic(s) and not out:  # prime, composite, ...: sympy's facts of each exact value
        for i, v in enumerate(np.asarray(values, dtype=float).reshape(-1)):
            fact = _fact_violated(s, float(v))
            if fact is not None:
                out.append((i, fact))
                if len(out) >= limit:
                    break
    return out


def domain_violation(s: sp.Symbol, v: float) -> str | None:
    """The first assumption declared on ``s`` that the value ``v`` violates, or None."""
    for flag, ok in _declared(s)[0]:
        if not bool(ok(v)):
            return flag
    return _fact_violated(s, v) if _exotic(s) else None


_SIGN_TEXT: Mapping[str, str] = {
    "zero": "= 0",
    "positive": "> 0",
    "nonnegative": ">= 0",
    "negative": "< 0",
    "nonpositive": "<= 0",
    "nonzero": "!= 0",
}


def declared_domain(symbols: Iterable[sp.Symbol]) -> tuple[str, ...]:
    """The domain the symbols' assumptions declare, one entry per symbol that narrows the reals
    (sorted by name): its strongest sign and integrality and the facts of
    :data:`_EXOTIC_FACTS` declared on it, as ``"m > 0"``, ``"n >= 0, integer"``,
    ``"k prime"``. Proofs use these assumptions, so a claim holds on this domain only.

    Examples
    --------
    >>> import sympy as sp
    >>> declared_domain([sp.Symbol("q", real=True), sp.Symbol("m", positive=True),
    ...                  sp.Symbol("n", integer=True, nonnegative=True)])
    ('m > 0', 'n >= 0, integer')
    """
    out = []
    for s in sort_symbols(set(symbols)):
        strongest = dict(_declared(s)[1])
        sign = next((_SIGN_TEXT[f] for f in _SIGN_TEXT if f in strongest), None)
        kinds = [f for f, _ in WHOLE_TESTS if f in strongest]
        declared = getattr(s, "_assumptions_orig", s.assumptions0)  # as declared, not what follows
        kinds += [f if declared[f] else f"not {f}" for f in _EXOTIC_FACTS if declared.get(f) is not None]
        kinds += _unshown_facts(s, strongest, kinds)
        if sign is None and not kinds:
            continue
        if sign is None:
            out.append(f"{s.name} {', '.join(kinds)}")
        else:
            out.append(", ".join([f"{s.name} {sign}", *kinds]))
    return tuple(out)


def _unshown_facts(s: sp.Symbol, strongest: Mapping[str, Any], kinds: Sequence[str]) -> list[str]:
    """The facts of ``s`` that its entry (the strongest sign and integrality ``strongest``, the
    facts ``kinds``) does not imply, as ``"noninteger"`` or ``"not even"``: what sympy derives
    from a declaration that names none of them (``integer=False`` is ``noninteger``, which
    ``_assumptions_orig`` does not hold; ``even=False`` is no sign or integrality)."""
    shown = {f: True for f in strongest} | {
        (f[4:] if f.startswith("not ") else f): not f.startswith("not ") for f in kinds
    }
    out: list[str] = []
    for f in ("noninteger", "even", "odd", *_EXOTIC_FACTS):
        want = s.assumptions0.get(f)
        if want is not None and sp.Symbol(s.name, real=True, **shown).assumptions0.get(f) != want:
            shown[f] = want
            out.append(f if want else f"not {f}")
    return out


@functools.lru_cache(maxsize=4096)
def _exotic(s: sp.Symbol) -> bool:
    """Some of :data:`_EXOTIC_FACTS` is declared on ``s``, or the negation of one of
    :data:`_NEGATED_ONLY` (cached, as :func:`_declared`)."""
    facts = s.assumptions0
    return any(facts.get(f) is not None for f in _EXOTIC_FACTS) or any(
        facts.get(f) is False for f in _NEGATED_ONLY
    )


def _lacked_fact(s: sp.Symbol, v: float, facts: Iterable[str]) -> str | None:
    """The first of ``facts`` declared on ``s`` (those declared true first) that sympy's facts
    of the exact binary value of ``v`` contradict, as ``"prime"`` or ``"not prime"``; ``"finite"``
    for a value with no exact rational (NaN, infinity)."""
    try:
        x = sp.Rational(float(v))
    except (TypeError, ValueError, OverflowError):
        return "finite"
    declared = [(f, s.assumptions0[f]) for f in facts if s.assumptions0.get(f) is not None]
    for fact, want in sorted(declared, key=lambda fw: not fw[1]):
        have = getattr(x, f"is_{fact}", None)
        if have is not None and bool(have) != bool(want):
            return fact if want else f"not {fact}"
    return None


def _fact_violated(s: sp.Symbol, v: float) -> str | None:
    """The first of :data:`_EXOTIC_FACTS` declared on ``s`` that the exact value of ``v`` lacks,
    then ``"not even"`` / ``"not odd"`` for an even / odd value of a symbol declared
    ``even=False`` / ``odd=False`` (review 19: 2 was taken for ``even=False``)."""
    lacked = _lacked_fact(s, v, _EXOTIC_FACTS)
    if lacked is not None:
        return lacked
    negated = [f for f in _NEGATED_ONLY if s.assumptions0.get(f) is False]
    return _lacked_fact(s, v, negated) if negated else None


@functools.lru_cache(maxsize=4096)
def _declared(s: sp.Symbol) -> tuple[tuple[tuple[str, Any], ...], tuple[tuple[str, Any], ...]]:
    """The tests of the assumptions declared on ``s``: all of them in the order of
    :data:`SIGN_TESTS` then :data:`WHOLE_TESTS`, and the strongest of each group. Symbols are
    immutable and compare by name and assumptions, so this is a cache of sympy's queries (the
    checks of every simulation's parameters and start state ask them)."""
    every = tuple(
        (flag, ok) for flag, ok in (*SIGN_TESTS, *WHOLE_TESTS) if getattr(s, f"is_{flag}", None) is True
    )
    strongest = tuple(
        next(((flag, ok) for flag, ok in table if getattr(s, f"is_{flag}", None) is True), None)
        for table in (SIGN_TESTS, WHOLE_TESTS)
    )
    return every, tuple(t for t in strongest if t is not None)


def as_matrix(value: object, name: str, problems: list[str]) -> sp.ImmutableMatrix | None:
    """Coerce ``value`` to an immutable sympy matrix, or record why it cannot be.

    Accepted: sympy matrices, numpy arrays, nested lists/tuples of numbers or sympy
    expressions. Strings are rejected (no parsing), as are non-finite entries.
    """
    if isinstance(value, str):
        problems.append(f"{name}: expected a matrix, found the string {value!r} (strings are not parsed)")
        return None
    try:
        if isinstance(value, sp.MatrixBase):
            mat = sp.ImmutableMatrix(value)
        elif isinstance(value, np.ndarray):
            if value.ndim != 2:
                problems.append(f"{name}: expected a 2-D array, found {value.ndim}-D")
                return None
            mat = sp.ImmutableMatrix(value.tolist())
        elif isinstance(value, (list, tuple)):
            rows = list(value)
            if rows and not all(isinstance(r, (list, tuple, np.ndarray)) for r in rows):
                problems.append(f"{name}: expected a nested list (rows of entries), found a flat sequence")
                return None
            lengths = {len(r) for r in rows}
            if len(lengths) > 1:
                problems.append(f"{name}: rows have different lengths {sorted(lengths)}")
                return None
            ncols = lengths.pop() if lengths else 0
            mat = sp.ImmutableMatrix(len(rows), ncols, [_entry(e, name) for r in rows for e in r])
        else:
            problems.append(f"{name}: expected a matrix, found {type(value).__name__}")
            return None
    except PHSymTypeError as exc:
        problems.extend(exc.problems)
        return None
    except (TypeError, ValueError, sp.SympifyError) as exc:
        problems.append(f"{name}: cannot be read as a matrix ({exc})")
        return None
    for i, j, e in nonzero_items(mat):
        if e.has(sp.nan, sp.oo, -sp.oo, sp.zoo):
            problems.append(f"{name}[{i},{j}] = {e} is not finite")
    return mat


def _entry(e: object, name: str) -> sp.Expr:
    if isinstance(e, str):
        raise PHSymTypeError(f"{name}: entry {e!r} is a string; give a sympy expression or a number")
    if isinstance(e, (sp.Basic, int, float, np.number)):
        return sp.sympify(e)
    raise PHSymTypeError(
        f"{name}: entry {e!r} of type {type(e).__name__} is not a number or sympy expression"
    )


def as_expr(value: object, name: str, problems: list[str]) -> sp.Expr | None:
    """Coerce a scalar to a sympy expression, rejecting strings and non-finite values."""
    if isinstance(value, str):
        problems.append(f"{name}: expected a sympy expression, found the string {value!r}")
        return None
    if isinstance(value, sp.MatrixBase):
        if value.shape == (1, 1):
            value = value[0, 0]
        else:
            problems.append(f"{name}: expected a scalar, found a matrix of shape {value.shape}")
            return None
    if not isinstance(value, (sp.Basic, int, float, np.number)):
        problems.append(f"{name}: expected a sympy expression, found {type(value).__name__}")
        return None
    expr = sp.sympify(value)
    if expr.has(sp.nan, sp.oo, -sp.oo, sp.zoo):
        problems.append(f"{name} = {expr} is not finite")
    return expr


def _items(mat: sp.MatrixBase) -> Iterable[tuple[tuple[int, int], sp.Expr]]:
    rows, cols = mat.shape
    for i in range(rows):
        for j in range(cols):
            yield (i, j), mat[i, j]


def nonzero_items(mat: sp.MatrixBase) -> list[tuple[int, int, sp.Expr]]:
    """Structurally nonzero entries (entries that are not literally 0), row by row.

    Read from the matrix's sparse (dict-of-keys) form: the cost follows the number of
    nonzeros, not the size."""
    return [(i, j, e) for (i, j), e in sorted(mat.todok().items()) if e != 0]


def mirror_pairs(mat: sp.MatrixBase) -> list[tuple[int, int]]:
    """The pairs ``(i, j)``, ``i <= j``, with a structurally nonzero entry at ``(i, j)`` or
    ``(j, i)``: the only pairs a symmetry or skew-symmetry check can find failing (an entry
    below the diagonal whose mirror is 0 fails as much as one above it)."""
    return sorted({(min(i, j), max(i, j)) for i, j, _ in nonzero_items(mat)})


def free_symbols(items: Iterable[sp.Basic]) -> set[sp.Symbol]:
    out: set[sp.Symbol] = set()
    for it in items:
        out |= it.free_symbols
    return out


def sort_symbols(symbols: Iterable[sp.Symbol]) -> list[sp.Symbol]:
    return sorted(symbols, key=lambda s: s.name)


def names(symbols: Iterable[sp.Symbol]) -> str:
    return ", ".join(s.name for s in sort_symbols(symbols))


def connected_components(n: int, pairs: Iterable[tuple[int, int]]) -> list[list[int]]:
    """Connected components of the graph on 0..n-1 with the given edges (sorted lists)."""
    parent = list(range(n))

    def find(i: int) -> int:
        while parent[i] != i:
            parent[i] = parent[parent[i]]
            i = parent[i]
        return i

    for i, j in pairs:
        parent[find(i)] = find(j)
    groups: dict[int, list[int]] = {}
    for i in range(n):
        groups.setdefault(find(i), []).append(i)
    return sorted(groups.values())


# ---------------------------------------------------------------------------
# zero tests


def simplify_candidates(expr: sp.Expr, deadline: Deadline = NO_DEADLINE) -> Iterable[sp.Expr]:
    """Cheap-to-expensive rewritings of ``expr`` (all mathematically equal to it).

    Each rewriting is bounded by ``deadline`` (:class:`~phsym._deadline.TimeLimitError` is
    raised at it); where single calls cannot be interrupted, the expensive ones are skipped
    for expressions that :meth:`~phsym._deadline.Deadline.affordable` rejects."""
    yield expr
    with deadline.bounded("expand"):
        ex = sp.expand(expr)
    yield ex
    if not deadline.affordable(expr):
        return
    rewrites = (
        ("cancel", lambda: sp.cancel(sp.together(expr))),
        ("expand_trig", lambda: sp.expand(sp.expand_trig(expr))),
        ("trigsimp", lambda: sp.trigsimp(ex)),
        ("simplify", lambda: sp.simplify(expr)),
    )
    for step, rewrite in rewrites:
        try:
            with deadline.bounded(step):
                c = rewrite()
        except RecursionError:
            continue  # e.g. expand_trig(cosh(1000*q)) recurses 1000 deep: no such form
        yield c


def provably_zero(expr: sp.Expr, deadline: Deadline = NO_DEADLINE) -> bool:
    """True if a rewriting of ``expr`` is literally 0 (sound; may miss).

    Raises :class:`~phsym._deadline.TimeLimitError` at ``deadline``."""
    expr = exact(expr)
    if expr == 0:
        return True
    with deadline.bounded("assumptions"):
        if expr.is_zero is True:
            return True
    return any(c == 0 for c in simplify_candidates(expr, deadline))


def is_zero(
    expr: sp.Expr, rng: np.random.Generator, samples: int = 4, deadline: Deadline = NO_DEADLINE
) -> bool | None:
    """Three-valued zero test: True (proved), False (nonzero at a point, at 50 digits), None.

    Raises :class:`~phsym._deadline.TimeLimitError` at ``deadline``."""
    expr = exact(expr)
    if expr == 0:
        return True
    with deadline.bounded("expand"):
        if sp.expand(expr) == 0:
            return True
    # a nonzero value first: cheap and certain, and it spares the simplification battery
    if nonzero_point(expr, rng, samples, deadline) is not None:
        return False
    if provably_zero(expr, deadline):
        return True
    return None


def nonzero_point(
    expr: sp.Expr, rng: np.random.Generator, samples: int = 4, deadline: Deadline = NO_DEADLINE
) -> dict | None:
    """A point (symbol -> float) where ``expr`` is nonzero at 50 significant digits, if found.

    Raises :class:`~phsym._deadline.TimeLimitError` at ``deadline``."""
    expr = exact(expr)
    syms = sort_symbols(expr.free_symbols)
    sampler = Sampler(syms)
    for _ in range(samples):
        point = sampler.point(sampler.sample(rng))
        if not admitted(point):
            continue
        with deadline.bounded("evalf"):
            val = eval_hp(expr, point)
        if val is not None and abs(val) > NONZERO_THRESHOLD:
            return point
    return None


# ---------------------------------------------------------------------------
# numeric evaluation


def exact(obj):
    """``obj`` with every sympy ``Float`` replaced by the exact rational of its binary value.

    Every proof and every re-check works on exact numbers: a Python float such as ``1/3``
    in a model is read as the binary number it stores (6004799503160661/2**54), not as the
    decimal it prints as, and never rounded again. Unchanged (the same object) when there
    are no Floats. Accepts expressions and matrices.

    Examples
    --------
    >>> import sympy as sp
    >>> exact(sp.Float(0.5) * sp.Symbol("x"))
    x/2
    >>> exact(sp.sympify(1 / 3)) == sp.Rational(1, 3)
    False
    """
    if not isinstance(obj, sp.MatrixBase):
        obj = sp.sympify(obj)
    if not obj.has(sp.Float):
        return obj
    return obj.xreplace({f: sp.Rational(f) for f in obj.atoms(sp.Float)})


def _exact_point(point: Mapping[sp.Symbol, float]) -> dict[sp.Symbol, sp.Rational]:
    return {s: sp.Rational(float(v)) for s, v in point.items()}


def eval_certified(expr: sp.Expr, point: Mapping[sp.Symbol, float], digits: int = HP_DIGITS):
    """The value of ``expr`` at the exact binary values of ``point``, only when it is certain.

    The point's values (and any Floats of ``expr``) are substituted as exact rationals;
    an exactly rational result is returned as it is. Otherwise sympy's ``evalf`` is run
    with ``strict=True``: it raises ``PrecisionExhausted`` unless its error estimate (which
    tracks cancellation, raising the working precision up to its default ``maxn``) shows
    every returned digit correct; first at ``digits`` significant digits, then at 15
    (enough for a sign).
    Returns ``None`` ("no value": the point is skipped) when the value is not finite, not
    a number, or cannot be certified -- e.g. ``cosh(200)**2 - sinh(200)**2 - 1``, whose
    plain ``evalf`` is ``-0.e+14``, a number with no correct digit.
    """
    try:
        val = exact(expr).xreplace(_exact_point(point))
    except (TypeError, ValueError, ZeroDivisionError):
        return None
    if not val.is_number or val.has(sp.nan, sp.zoo, sp.oo, -sp.oo):
        return None
    if val.is_Rational:
        return val
    for n in (digits, 15):
        try:
            out = val.evalf(n, strict=True)
        except sp.core.evalf.PrecisionExhausted:
            continue
        except (TypeError, ValueError, ZeroDivisionError):
            return None
        if not out.is_number or out.has(sp.nan, sp.zoo, sp.oo, -sp.oo):
            return None
        return out
    return None


def eval_hp(expr: sp.Expr, point: Mapping[sp.Symbol, float]) -> sp.Float | None:
    """Evaluate ``expr`` at the exact binary values of ``point`` with 50 significant digits.

    Returns ``None`` if the value is not a finite real number there, or if its digits are
    not certain (see :func:`eval_certified`): a value is used only when it is right.
    """
    val = eval_certified(expr, point)
    if val is None:
        return None
    if val.is_Rational:
        return sp.Float(val, HP_DIGITS)
    if not isinstance(val, sp.Float):
        return None  # complex, or real only up to an uncertified imaginary part
    return sp.Float(val, HP_DIGITS)


def nonreal_value(expr: sp.Expr, point: Mapping[sp.Symbol, float]) -> sp.Expr | None:
    """The value of ``expr`` at ``point`` if it is certainly not real, else ``None``.

    Certain: the certified value (see :func:`eval_certified`) has an imaginary part larger
    than 1e-40 times its modulus, far above its relative error."""
    val = eval_certified(expr, point)
    if val is None or val.is_Rational or isinstance(val, sp.Float):
        return None
    re, im = val.as_real_imag()
    if not (im.is_number and re.is_number):
        return None
    mod = sp.sqrt(re**2 + im**2).evalf(15)
    if abs(im) > mod * sp.Float("1e-40") and abs(im) > NONZERO_THRESHOLD:
        return val
    return None


def declaration_problems(states: Sequence[sp.Symbol], params: Sequence[sp.Symbol]) -> list[str]:
    """What is wrong with declared states and parameters as sets of symbols: a symbol twice,
    two symbols of one name (their assumptions differ: sympy tells them apart, results and
    output do not), or a symbol or a name that is both a state and a parameter."""
    problems: list[str] = []
    for label, symbols in (("states", states), ("params", params)):
        seen: set[sp.Symbol] = set()
        dup: set[sp.Symbol] = set()
        for s in symbols:
            (dup if s in seen else seen).add(s)
        if dup:
            problems.append(f"{label}: duplicate symbols {names(dup)}")
        nms = [s.name for s in set(symbols)]
        same = {nm for nm in nms if nms.count(nm) > 1}
        if same:
            problems.append(f"{label}: different symbols share the names {sorted(same)} (assumptions differ)")
    both = set(states) & set(params)
    if both:
        problems.append(f"symbols {names(both)} are both states and params")
    alike = sorted({s.name for s in states} & {s.name for s in params if s not in both})
    if alike:
        # q real and q positive are two sympy symbols, shown alike in results and output
        problems.append(f"a state and a parameter share the names {alike} (assumptions differ)")
    return problems


def admits(s: sp.Symbol, v: float) -> bool:
    """The exact binary value of ``v`` has every property that the assumptions of ``s`` declare
    (sympy's own facts of the number: ``4`` is not ``prime``, ``1`` not ``composite``, no float
    is ``irrational``). A point that a symbol does not admit is outside the declared domain, so
    it is no counterexample (adversarial review 5: a ``prime`` parameter was sampled at 1)."""
    return _lacked_fact(s, v, tuple(s.assumptions0)) is None


def admitted(point: Mapping[sp.Symbol, float]) -> bool:
    """Every value of ``point`` admitted by its symbol (:func:`admits`)."""
    return all(admits(s, v) for s, v in point.items())


class Sampler:
    """Draw values for symbols according to their sympy assumptions.

    Positive symbols are drawn log-uniformly in [1e-2, 1e2], nonnegative ones the same or
    exactly 0, real ones from a scaled normal distribution; integers from small ranges.
    :meth:`to_unconstrained`/:meth:`from_unconstrained` map to R^k for local optimisation.
    """

    def __init__(self, symbols: Sequence[sp.Symbol]) -> None:
        self.symbols = tuple(symbols)
        self.kinds = tuple(_kind(s) for s in self.symbols)
        # integers: (lowest, highest, parity) of the declared domain (None: unbounded, any parity)
        self.ints = tuple(
            _integer_domain(s) if k in ("pos_integer", "integer") else None
            for s, k in zip(self.symbols, self.kinds, strict=True)
        )

    def _fit(self, k: int, v: float) -> float:
        """The integer nearest ``v`` in the declared domain of integer symbol ``k`` (its sign,
        parity, and any other assumption such as ``prime`` or ``composite``, see
        :func:`admits`): a point outside it is no counterexample."""
        lo, hi, parity = self.ints[k]  # type: ignore[misc]
        v = float(np.round(v))
        v = v if lo is None else max(v, lo)
        v = v if hi is None else min(v, hi)
        if parity is not None and v % 2 != parity:
            v = v + 1 if hi is None or v + 1 <= hi else v - 1
        s = self.symbols[k]
        if admits(s, v):
            return v
        step = 2.0 if parity is not None else 1.0
        for d in range(1, 64):  # the nearest admitted value, upwards first (primes, composites)
            for w in (v + d * step, v - d * step):
                if (lo is None or w >= lo) and (hi is None or w <= hi) and admits(s, w):
                    return w
        return v  # none near: the point is not admitted, and no counterexample (see admits)

    def sample(self, rng: np.random.Generator) -> np.ndarray:
        out = np.empty(len(self.symbols))
        for k, kind in enumerate(self.kinds):
            mag = 10.0 ** rng.uniform(-2.0, 2.0)
            if kind == "positive":
                out[k] = mag
            elif kind == "nonnegative":
                out[k] = 0.0 if rng.random() < 0.1 else mag
            elif kind == "negative":
                out[k] = -mag
            elif kind == "nonpositive":
                out[k] = 0.0 if rng.random() < 0.1 else -mag
            elif kind == "zero":
                out[k] = 0.0
            elif kind == "pos_integer":
                out[k] = self._fit(k, float(rng.integers(1, 11)))
            elif kind == "integer":
                lo, hi, _ = self.ints[k]  # type: ignore[misc]
                out[k] = self._fit(
                    k, float(rng.integers(-10 if lo is None else lo, 11 if hi is None else hi + 1))
                )
            else:
                out[k] = rng.normal() * 10.0 ** rng.uniform(-1.0, 1.0)
        return out

    def to_unconstrained(self, values: np.ndarray) -> np.ndarray:
        t = np.array(values, dtype=float)
        for k, kind in enumerate(self.kinds):
            if kind == "positive":
                t[k] = np.log(max(values[k], 1e-300))
            elif kind == "negative":
                t[k] = np.log(max(-values[k], 1e-300))
            elif kind in ("nonnegative", "nonpositive"):
                t[k] = np.sqrt(abs(values[k]))
        return t

    def from_unconstrained(self, t: np.ndarray) -> np.ndarray:
        v = np.array(t, dtype=float)
        for k, kind in enumerate(self.kinds):
            if kind == "positive":
                v[k] = np.exp(np.clip(t[k], -690.0, 690.0))
            elif kind == "negative":
                v[k] = -np.exp(np.clip(t[k], -690.0, 690.0))
            elif kind == "nonnegative":
                v[k] = t[k] ** 2
            elif kind == "nonpositive":
                v[k] = -(t[k] ** 2)
            elif kind in ("pos_integer", "integer"):
                v[k] = self._fit(k, float(t[k]))
            elif kind == "zero":
                v[k] = 0.0
        return v

    def point(self, values: np.ndarray) -> dict[sp.Symbol, float]:
        return {s: float(v) for s, v in zip(self.symbols, values, strict=True)}


def _integer_domain(s: sp.Symbol) -> tuple[int | None, int | None, int | None]:
    """(lowest, highest, parity: 0 even, 1 odd, None) of an integer symbol's declared values."""
    lo = 1 if s.is_positive else 0 if s.is_nonnegative else None
    hi = -1 if s.is_negative else 0 if s.is_nonpositive else None
    parity = 0 if s.is_even else 1 if s.is_odd else None
    return lo, hi, parity


def _kind(s: sp.Symbol) -> str:
    if s.is_zero:
        return "zero"  # declared 0 (sampling it elsewhere "refutes" at points outside the domain)
    if s.is_integer:
        return "pos_integer" if s.is_positive else "integer"
    if s.is_positive:
        return "positive"
    if s.is_negative:
        return "negative"
    if s.is_nonnegative:
        return "nonnegative"
    if s.is_nonpositive:
        return "nonpositive"
    return "real"


def _no_value(*_values: object) -> float:
    raise ValueError("no numeric form")


def lambdify(symbols: Sequence[sp.Symbol], expr: sp.Basic):
    """numpy function of the symbols' values (positional), warnings silenced by the caller.

    An expression with no numpy form -- an undefined function ``F(q)`` (it has no value), an
    unevaluated ``Integral``, a function numpy's printer does not know -- gives a function that
    raises ``ValueError`` (the callers' "no value at this point"): a numeric search then finds
    nothing, and the check stays with the symbolic proof or INCONCLUSIVE, never an exception."""
    if expr.atoms(AppliedUndef):
        return _no_value
    try:
        f = sp.lambdify(list(symbols), expr, modules="numpy", cse=True)
    except (NotImplementedError, TypeError, ValueError, SyntaxError, NameError, KeyError):
        return _no_value

    def values(*args: object) -> Any:
        try:
            return f(*args)
        except (NameError, AttributeError) as exc:  # a name the printer left to a namespace without it
            raise ValueError(f"no numeric form ({exc})") from None

    return values
