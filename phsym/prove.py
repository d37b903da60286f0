"""Sound proofs of nonnegativity and positive semi-definiteness, and numeric refutation.

Every ``prove_*`` function returns a :class:`~phsym.Certificate` or ``None`` (no proof
found); it never returns a certificate for a false claim, as long as sympy's sign rules
(``is_nonnegative``/``is_positive`` under the symbols' assumptions) are right.
Every ``refute_*`` function returns a point that was re-checked at 50 significant digits,
or ``None``.

Every function takes a ``deadline`` (:class:`phsym._deadline.Deadline`, default: none). Each
rewriting, simplification and evaluation step is bounded by it; at the deadline
``prove_*``/``refute_*`` raise :class:`phsym._deadline.TimeLimitError` (a ``TimeoutError``)
and ``check_*`` return INCONCLUSIVE with the reason "time limit reached in <step>" -- never
PROVED or REFUTED because of the limit. A counterexample re-checked before the deadline stands.

Exact numbers: every function reads a sympy ``Float`` (a Python float in a model) as the
exact rational of its binary value (:func:`phsym._sym.exact`) before any proof step, so
that no elimination or zero test rounds: ``1/3`` as a float is 6004799503160661/2**54, and
``[[3, 1], [1, 1/3]]`` is refuted (its determinant is -2**-54). Certificates of claims
about floats say so.

Real values: a claim ``e >= 0`` or ``M >= 0`` is about real numbers. A proof is given only
for expressions proved real wherever they are defined (:func:`prove_real`); one that is
not real at a point (re-checked at 50 digits) is refuted there.
"""

from __future__ import annotations

import contextlib
import functools
import warnings
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass

import numpy as np
import sympy as sp
from scipy.optimize import minimize

from . import _sym, facts
from ._deadline import NO_DEADLINE, Deadline, TimeLimitError
from ._deadline import _alarms_available as _deadline_alarms
from ._deadline import _cheap as _deadline_cheap
from .results import Certificate, CheckResult, Status

__all__ = [
    "check_nonnegative",
    "check_psd",
    "check_real",
    "prove_nonnegative",
    "prove_positive",
    "prove_psd",
    "prove_real",
    "refute_nonnegative",
    "refute_psd",
]

DEFAULT_SAMPLES = 400


# ---------------------------------------------------------------------------
# scalars


def _sign_rewrites(expr: sp.Expr, deadline: Deadline = NO_DEADLINE) -> Iterable[sp.Expr]:
    """Equal forms of ``expr`` in which sympy's sign rules have a better chance.

    Each rewrite is bounded by ``deadline``; where a single call cannot be interrupted (off
    the main thread) the expensive ones are skipped for expressions that
    :meth:`~phsym._deadline.Deadline.affordable` rejects."""
    yield expr
    with deadline.bounded("expand"):
        ex = sp.expand(expr)
    yield ex
    if not deadline.affordable(expr):
        return
    with deadline.bounded("factor"):
        form = sp.factor(sp.cancel(sp.together(expr)))
    yield form
    for f, g, sign in ((sp.cos, sp.sin, -1), (sp.sin, sp.cos, -1), (sp.cosh, sp.sinh, +1)):
        with deadline.bounded(f"{f.__name__}^2 rewrite"):
            form = _pythagoras(ex, f, g, sign)
        yield form
    with deadline.bounded("trigsimp"):
        form = sp.trigsimp(ex)
    yield form


def _pythagoras(expr: sp.Expr, f, g, sign: int) -> sp.Expr:
    """Replace even powers f(a)**(2k) by (1 + sign*g(a)**2)**k, with 1 = cos^2 + sin^2 or
    cosh^2 = 1 + sinh^2, then expand."""

    def is_even_power(e: sp.Basic) -> bool:
        return e.is_Pow and isinstance(e.base, f) and e.exp.is_Integer and e.exp > 0 and e.exp % 2 == 0

    def repl(e: sp.Pow) -> sp.Expr:
        a = e.base.args[0]
        if sign < 0:
            return (1 - g(a) ** 2) ** (e.exp // 2)
        return (1 + g(a) ** 2) ** (e.exp // 2)

    return sp.expand(expr.replace(is_even_power, repl))


def _term_nonnegative(t: sp.Expr, depth: int = 0) -> bool:
    """Sign rules, plus: a product of nonnegative factors; log(a) with a - 1 >= 0
    (cosh u - 1 = 2 sinh(u/2)^2 >= 0 included)."""
    if t.is_nonnegative is True:
        return True
    if depth > 3:
        return False
    if t.is_Mul:
        return all(_term_nonnegative(f, depth + 1) for f in t.args) or _facts_nonnegative(t)
    if isinstance(t, sp.log):
        a = t.args[0] - 1
        a2 = a.replace(lambda e: isinstance(e, sp.cosh), lambda e: 1 + 2 * sp.sinh(e.args[0] / 2) ** 2)
        return any(_term_nonnegative(sp.expand(f), depth + 1) for f in (a, a2)) or (
            sp.expand(a2).is_Add and all(_term_nonnegative(x, depth + 1) for x in sp.expand(a2).args)
        )
    return _facts_nonnegative(t)


def _facts_nonnegative(expr: sp.Expr) -> bool:
    """:func:`phsym.facts.nonnegative`, skipped for expensive expressions where no alarm can
    interrupt it (off the main thread; the callers' guards bound it elsewhere)."""
    if not _deadline_alarms() and not _deadline_cheap(expr):
        return False
    return facts.nonnegative(expr)


def _by_sign_rules(expr: sp.Expr, strict: bool) -> str | None:
    test = (lambda e: e.is_positive) if strict else (lambda e: e.is_nonnegative)
    if test(expr) is True:
        return "under the symbols' assumptions"
    if not strict and _facts_nonnegative(expr):
        return facts.REASON
    if not strict and _term_nonnegative(expr):
        return "product of nonnegative factors (log a >= 0 where a >= 1)"
    if expr.is_Add:
        terms = expr.args
        if all(_term_nonnegative(t) for t in terms) and (
            not strict or any(t.is_positive is True for t in terms)
        ):
            return f"sum of {len(terms)} terms, each nonnegative by sign rules"
    num, den = sp.fraction(sp.together(expr))
    if den != 1 and den.is_positive is True and test(num) is True:
        return "nonnegative numerator over positive denominator"
    return None


def _negative_somewhere(
    expr: sp.Expr, strict: bool, samples: int = 3, deadline: Deadline = NO_DEADLINE
) -> bool:
    """A cheap screen: True if ``expr`` is < 0 (or, with ``strict``, <= 0) at a sampled point,
    confirmed at 50 digits. Then no proof of ``expr >= 0`` (``> 0``) can exist."""
    syms = _sym.sort_symbols(expr.free_symbols)
    sampler = _sym.Sampler(syms)
    rng = np.random.default_rng(11)
    for _ in range(samples):
        point = sampler.point(sampler.sample(rng))
        if not _sym.admitted(point):
            continue
        with deadline.bounded("evalf"):
            val = _sym.eval_hp(expr, point)
        if val is not None and (
            val < -_sym.NONZERO_THRESHOLD or (strict and abs(val) <= _sym.NONZERO_THRESHOLD)
        ):
            return True
    return False


def prove_nonnegative(
    expr: sp.Expr, variables: Sequence[sp.Symbol] = (), *, deadline: Deadline = NO_DEADLINE
) -> Certificate | None:
    """Prove ``expr >= 0`` for all values of its symbols allowed by their assumptions.

    Tries sign rules on several equal forms (expanded, factored, with cos^2 = 1 - sin^2
    and the like), then, if ``variables`` are given, a quadratic-form (Gram matrix)
    argument in monomials of the variables whose coefficient matrix is proved PSD.

    Examples
    --------
    >>> import sympy as sp
    >>> from phsym.prove import prove_nonnegative
    >>> c, m = sp.symbols("c m", positive=True); p = sp.Symbol("p", real=True)
    >>> prove_nonnegative(c * p**2 / m**2).method
    'sign rules'
    >>> prove_nonnegative(p) is None
    True
    """
    expr = _sym.exact(expr)
    if _not_real_part(expr, deadline) is not None:
        return None
    if _negative_somewhere(expr, strict=False, deadline=deadline):
        return None
    for form in _sign_rewrites(expr, deadline):
        with deadline.bounded("sign rules"):
            why = _by_sign_rules(form, strict=False)
        if why is not None:
            return Certificate(f"{_short(expr)} >= 0", "sign rules", why, data={"form": form})
    cert = _prove_univariate(expr, strict=False, deadline=deadline) or _prove_bounded_atoms(
        expr, strict=False, deadline=deadline
    )
    if cert is not None:
        return cert
    if variables:
        return _prove_quadratic_form(expr, variables, deadline)
    return None


def prove_positive(expr: sp.Expr, *, deadline: Deadline = NO_DEADLINE) -> Certificate | None:
    """Prove ``expr > 0`` by sign rules on equal forms of it (see :func:`prove_nonnegative`)."""
    expr = _sym.exact(expr)
    if _not_real_part(expr, deadline) is not None:
        return None
    with deadline.bounded("sign rules"):
        positive = expr.is_positive is True
    if positive:
        return Certificate(f"{_short(expr)} > 0", "sign rules", "under the symbols' assumptions")
    if _negative_somewhere(expr, strict=True, deadline=deadline):
        return None
    for form in _sign_rewrites(expr, deadline):
        with deadline.bounded("sign rules"):
            why = _by_sign_rules(form, strict=True)
        if why is not None:
            return Certificate(f"{_short(expr)} > 0", "sign rules", why, data={"form": form})
    return _prove_univariate(expr, strict=True, deadline=deadline) or _prove_bounded_atoms(
        expr, strict=True, deadline=deadline
    )


def _univariate_sign(expr: sp.Expr, strict: bool, deadline: Deadline = NO_DEADLINE) -> str | None:
    """Decide ``expr >= 0`` (``> 0``) exactly for a polynomial with rational coefficients in
    one real symbol, on the symbol's domain (the reals, ``[0, oo)`` or ``(0, oo)``; a negative
    symbol is mirrored). Sturm's theorem (sympy's ``count_roots``, distinct roots): ``P > 0``
    on an interval iff ``P`` has no root in it and is positive at one point of it; ``P >= 0``
    iff its odd-multiplicity part ``c O`` (``P = c O S^2``, from the square-free
    factorisation) has no root inside it and is positive at one point. None: not decided
    (not such a polynomial, or the claim is false, or, where ``deadline`` cannot interrupt a
    call, too large to count roots in time: :meth:`~phsym._deadline.Deadline.affordable_sturm`)."""
    syms = expr.free_symbols
    if len(syms) != 1:
        return None
    (x,) = syms
    if x.is_real is not True:
        return None
    if x.is_negative is True or x.is_nonpositive is True:
        # x = -u with u > 0 (x negative) or u >= 0 (x nonpositive)
        u = sp.Dummy("u", positive=True) if x.is_negative is True else sp.Dummy("u", nonnegative=True)
        return _univariate_sign(expr.xreplace({x: -u}), strict, deadline)
    if not deadline.affordable_sturm(_degree_bound(expr, x)):
        return None  # before expanding: ((x**60 + 1)**3 + 1)**3 is a few nodes
    try:
        P = sp.Poly(expr, x, domain=sp.QQ)
    except (sp.PolynomialError, sp.polys.polyerrors.BasePolynomialError, TypeError, ValueError):
        return None
    bits = max((max(abs(c.numerator), c.denominator).bit_length() for c in P.rep.to_list()), default=0)
    if not deadline.affordable_sturm(P.degree(), bits):
        return None
    half = x.is_nonnegative is True  # [0, oo), or (0, oo) if x is positive
    point = 1 if half else 0

    def roots(F: sp.Poly, interior: bool) -> int:
        if not half:
            return F.count_roots()
        n = F.count_roots(0, None)
        at0 = F.eval(0) == 0
        return n - (1 if at0 and (interior or x.is_positive is True) else 0)

    if P.degree() < 1:
        c = P.LC() if not P.is_zero else sp.Integer(0)
        return "a constant" if (c > 0 or (not strict and c == 0)) else None
    if strict:
        if roots(P, interior=False) == 0 and P.eval(point) > 0:
            return "a polynomial in one variable with no root in its domain (Sturm), positive at a point"
        return None
    c, factors = P.sqf_list()
    odd = sp.Poly(c, x, domain=sp.QQ)
    for f, k in factors:
        if k % 2:
            odd = odd * f
    if odd.degree() < 1:
        return "c S^2 with c > 0 (square-free factorisation)" if odd.LC() > 0 else None
    if roots(odd, interior=True) == 0 and odd.eval(point) > 0:
        return (
            "its odd-multiplicity factors have no root inside its domain (Sturm) and are positive at a point"
        )
    return None


def _degree_bound(expr: sp.Expr, x: sp.Symbol) -> float:
    """An upper bound on the degree in ``x`` of ``expr`` as a polynomial, without expanding it
    (``inf`` where it is not visibly one)."""
    if expr == x:
        return 1
    if not expr.has(x):
        return 0
    if expr.is_Add:
        return max(_degree_bound(a, x) for a in expr.args)
    if expr.is_Mul:
        return sum(_degree_bound(a, x) for a in expr.args)
    if expr.is_Pow and expr.exp.is_Integer and expr.exp >= 0:
        return _degree_bound(expr.base, x) * int(expr.exp)
    return float("inf")


def _prove_univariate(expr: sp.Expr, strict: bool, deadline: Deadline = NO_DEADLINE) -> Certificate | None:
    """:func:`_univariate_sign` on ``expr``, or on the numerator of ``expr`` over a
    denominator it proves positive: exact root counting, no sampling."""
    if len(expr.free_symbols) != 1 or not deadline.affordable(expr):
        return None
    with deadline.bounded("Sturm"):
        why = _univariate_sign(expr, strict, deadline)
        if why is None:
            num, den = sp.fraction(sp.together(expr))
            if den != 1 and (
                den.is_positive is True or _univariate_sign(den, strict=True, deadline=deadline) is not None
            ):
                if num.is_number:  # sympy's own sign of a number (``num > 0`` can raise TypeError)
                    ok = num.is_positive is True or (not strict and num.is_zero is True)
                    why = "a constant" if ok else None
                else:
                    why = _univariate_sign(num, strict, deadline)
                why = None if why is None else f"numerator: {why}; denominator positive"
    if why is None:
        return None
    rel = ">" if strict else ">="
    return Certificate(f"{_short(expr)} {rel} 0", "Sturm", why)


# bounded functions of a real argument: (function, lower, lower attained, upper, upper attained)
_BOUNDED = (
    (sp.sin, sp.Integer(-1), True, sp.Integer(1), True),
    (sp.cos, sp.Integer(-1), True, sp.Integer(1), True),
    (sp.tanh, sp.Integer(-1), False, sp.Integer(1), False),
    (sp.erf, sp.Integer(-1), False, sp.Integer(1), False),
    (sp.atan, -sp.pi / 2, False, sp.pi / 2, False),
    (sp.sech, sp.Integer(0), False, sp.Integer(1), True),
)
_MAX_BOUNDED_ATOMS = 4


def _prove_bounded_atoms(expr: sp.Expr, strict: bool, deadline: Deadline = NO_DEADLINE) -> Certificate | None:
    """Prove ``expr >= 0`` (``> 0`` with ``strict``) through the ranges of bounded functions.

    Every atom ``t = f(a)`` of a bounded function of a real argument (``sin``, ``cos`` in
    [-1, 1]; ``tanh``, ``erf`` in (-1, 1); ``atan`` in (-pi/2, pi/2); ``sech`` in (0, 1]) is
    replaced by a value that covers its range: ``t = (lo + hi v)/(1 + v)`` with a fresh
    ``v >= 0`` (``v > 0`` where ``lo`` is not attained) covers ``[lo, hi)``, and ``t = hi``
    where ``hi`` is attained. The atoms are treated as independent (``sin q`` and ``cos q``
    alike), which only enlarges the set of values, so a proof for every combination of cases
    is a proof for ``expr``. Each case is proved by the sign rules on the numerator over the
    positive denominator ``(1 + v)^k``: ``2 + sin q`` becomes ``(3 v + 1)/(v + 1)`` and
    ``3``; ``1 + sin q`` becomes ``2 v/(v + 1)``, which is only nonnegative. An argument not
    shown finite wherever defined (an ``extended_real`` symbol, ``oo*q``) reaches the open
    ends (``tanh(oo) = 1``, ``atan(oo) = pi/2``), which are then attained.

    The classic change of variable of interval root isolation (Descartes' rule on
    ``[lo, hi]``); exact algebra, no sampling."""
    atoms = []
    for f, lo, lo_in, hi, hi_in in _BOUNDED:
        for a in sorted(expr.atoms(f), key=sp.default_sort_key):
            if a.free_symbols and _extended_arg(a.args[0], deadline):
                # an argument that may be +-oo (an extended real symbol, oo * q) reaches the
                # open ends: tanh(oo) = 1, atan(oo) = pi/2, sech(oo) = 0
                finite = _finite_where_defined(a.args[0])
                atoms.append((a, lo, lo_in or not finite, hi, hi_in or not finite))
    if not atoms or len(atoms) > _MAX_BOUNDED_ATOMS or not deadline.affordable(expr):
        return None
    cases: list[list[tuple[sp.Expr, sp.Expr]]] = [[]]
    for a, lo, lo_in, hi, hi_in in atoms:
        v = sp.Dummy("v", nonnegative=True) if lo_in else sp.Dummy("v", positive=True)
        options = [(lo + hi * v) / (1 + v)] + ([hi] if hi_in else [])
        cases = [[*case, (a, t)] for case in cases for t in options]
    forms = []
    for case in cases:
        with deadline.bounded("bounded atoms"):
            sub = expr.xreplace(dict(case))
            if any(sub.has(a) for a, *_ in atoms):
                return None  # an atom inside another one's argument: not a clean substitution
            if _infinite_number(sub) is not None:
                return None  # +-oo outside the atoms: the sign rules would take its limits
            why, form = _case_sign(sub, strict, deadline)
        if why is None:
            return None
        forms.append(form)
    names = ", ".join(str(a) for a, *_ in atoms)
    rel = ">" if strict else ">="
    return Certificate(
        f"{_short(expr)} {rel} 0",
        "bounded atoms",
        f"{names} replaced by values covering their ranges, (lo + hi v)/(1 + v) with v >= 0 and the "
        f"attained upper ends; {len(cases)} cases, each {rel} 0 by sign rules (or, for one atom, root "
        "counting)",
        data={"atoms": tuple(a for a, *_ in atoms), "forms": tuple(forms)},
    )


def _finite_where_defined(e: sp.Expr) -> bool:
    """``e`` is finite wherever it is defined: built from finite numbers and symbols declared
    finite (real, integer, positive, ... imply it; ``extended_real`` does not) by sums,
    products, powers and the functions of ``_REAL_FUNCTIONS``, ``log``, ``re``, ``im`` and
    ``Piecewise`` branches, which are finite at finite arguments except at poles (``zoo``, not a
    value). ``False`` when not shown: ``oo * q`` is ``oo`` at ``q = 1``."""
    if e.is_finite is True:
        return True
    if e.is_Atom:
        return False  # oo, -oo, zoo, nan, or a symbol not declared finite
    if isinstance(e, sp.Piecewise):
        return all(_finite_where_defined(b) for b, _ in e.args)
    if e.is_Add or e.is_Mul or e.is_Pow or isinstance(e, (sp.log, sp.re, sp.im, *_REAL_FUNCTIONS)):
        return all(_finite_where_defined(a) for a in e.args)
    return False


def _case_sign(sub: sp.Expr, strict: bool, deadline: Deadline = NO_DEADLINE) -> tuple[str | None, sp.Expr]:
    """Sign rules on one case of :func:`_prove_bounded_atoms`: sympy's assumptions on the
    numerator (expanded, then factored) over a denominator they show positive. Only sympy's
    own rules (not :mod:`phsym.facts`): the cases are polynomials in the ``v``'s, where those
    decide by the signs of the coefficients, and the fuller rules were slow on the many
    cases that fail."""
    num, den = sp.fraction(sp.together(sub))
    if not (den == 1 or den.is_positive is True):
        return None, sub
    for form in (sp.expand(num), sp.factor(num)):
        ok = form.is_positive if strict else form.is_nonnegative
        if ok is True:
            return "under the symbols' assumptions", form / den
    why = _univariate_sign(sp.expand(num), strict, deadline)  # one atom, numeric coefficients: exact
    if why is not None:
        return why, num / den
    return None, sub


def _short(expr: sp.Expr, limit: int = 60) -> str:
    s = str(expr)
    return s if len(s) <= limit else s[: limit - 3] + "..."


def _prove_quadratic_form(
    expr: sp.Expr, variables: Sequence[sp.Symbol], deadline: Deadline = NO_DEADLINE
) -> Certificate | None:
    """``expr = w^T Q w`` with w = (1, W) or W for generators W in the variables, Q >= 0."""
    with deadline.bounded("expand"):
        ex = sp.expand(expr)
    if ex == 0:
        return Certificate("0 >= 0", "zero")
    vars_ = set(variables)
    try:
        with deadline.bounded("Poly"):
            gens = [g for g in sp.Poly(ex).gens if g.free_symbols & vars_]
    except sp.PolynomialError:
        return None
    if not gens:
        return None
    # W: generators that enter every term with degree <= 2; plain symbols first
    for pick in (lambda g: g.is_Symbol, lambda g: True):
        W = [g for g in gens if pick(g)]
        try:
            with deadline.bounded("Poly"):
                poly = sp.Poly(ex, *W)
        except sp.PolynomialError:
            continue
        if not W or poly.total_degree() > 2:
            continue
        homogeneous = all(sum(mon) == 2 for mon in poly.monoms())
        basis = list(W) if homogeneous else [sp.Integer(1), *W]
        k = len(basis)
        Q = sp.zeros(k, k)
        off = 0 if homogeneous else 1
        for mon, coeff in poly.terms():
            idx = [i for i, d in enumerate(mon) for _ in range(d)]
            if len(idx) == 2:
                a, b = idx[0] + off, idx[1] + off
            elif len(idx) == 1:
                a, b = 0, idx[0] + off
            else:
                a, b = 0, 0
            if a == b:
                Q[a, a] += coeff
            else:
                Q[a, b] += coeff / 2
                Q[b, a] += coeff / 2
        cert = prove_psd(sp.ImmutableMatrix(Q), label="Q", deadline=deadline)
        if cert is not None:
            return Certificate(
                f"{_short(expr)} >= 0",
                "quadratic form",
                f"w^T Q w with w = {tuple(basis)}, Q >= 0",
                data={"basis": tuple(basis), "Q": sp.ImmutableMatrix(Q)},
                parts=(cert,),
            )
    return None


# ---------------------------------------------------------------------------
# real values

# real at every real point of their (real) arguments where they are defined
_REAL_FUNCTIONS = (
    sp.exp, sp.sin, sp.cos, sp.tan, sp.cot, sp.sec, sp.csc, sp.sinh, sp.cosh, sp.tanh, sp.coth,
    sp.sech, sp.csch, sp.atan, sp.acot, sp.asinh, sp.erf, sp.erfc, sp.Abs, sp.sign, sp.Heaviside,
    sp.Max, sp.Min, sp.floor, sp.ceiling, sp.atan2,
)  # fmt: skip


def _infinite_number(expr: sp.Expr) -> sp.Expr | None:
    """An infinite number in ``expr`` (``oo``, ``-oo``, ``zoo``, ``nan``), else None."""
    return next(
        (a for a in sorted(expr.atoms(), key=sp.default_sort_key) if a.is_number and a.is_finite is not True),
        None,
    )


def _extended_arg(e: sp.Expr, deadline: Deadline = NO_DEADLINE) -> bool:
    """``e`` is real wherever defined but for ``+-oo`` in it (``oo * (1 - q**2)`` for a real
    ``q``): an argument of a bounded function that reaches its open ends (see
    :func:`_prove_bounded_atoms`)."""
    big = sp.Dummy("oo", positive=True)
    return _not_real_part(e.xreplace({sp.S.Infinity: big, sp.S.NegativeInfinity: -big}), deadline) is None


def _not_real_part(expr: sp.Expr, deadline: Deadline = NO_DEADLINE) -> sp.Expr | None:
    """``None`` if ``expr`` is proved real wherever it is defined, else a subexpression of it
    that is not proved real (the one to fix, e.g. ``sqrt(q)`` for a real ``q``).

    Rules: sympy's ``is_extended_real`` under the symbols' assumptions; sums and products
    of reals; integer powers of reals; any real power of a base proved nonnegative
    (:func:`prove_nonnegative`); ``log`` of a nonnegative argument; the real functions
    above (``exp``, ``sin``, ``tanh``, ``atan``, ``Abs``, ...) of real arguments;
    ``re``/``im``; ``Piecewise`` of real branches. "Where defined": poles (``1/q`` at
    ``q = 0``, ``log 0``) are not values, so they do not count against realness. A symbol not
    known finite (``extended_real``: it may be +-oo) is not real: the sign rules would take
    limits there (sympy 1.14 has ``sech(q) > 0`` and ``exp(-q) > 0`` for an extended-real /
    extended-positive ``q``, 0 at ``q = oo``)."""
    infinite = _sym.sort_symbols(s for s in expr.free_symbols if s.is_finite is not True)
    if infinite:
        return infinite[0]
    # so is an infinite number: sympy has sech(oo q) > 0 and oo q real for a real q
    # (0 and oo at q = 1); the bounded-atom rule takes such arguments itself (_extended_arg)
    inf = _infinite_number(expr)
    if inf is not None:
        return inf
    return _real_rules(expr, deadline)


def _real_rules(expr: sp.Expr, deadline: Deadline) -> sp.Expr | None:
    """The rules of :func:`_not_real_part` on ``expr``, whose symbols and numbers it has found
    finite (so are those of every part: the recursion does not look again)."""
    with deadline.bounded("assumptions"):
        known = expr.is_extended_real
    if known is True:
        return None
    if known is False or expr.is_Atom:
        return expr
    if isinstance(expr, (sp.re, sp.im)):
        return None
    if expr.is_Add or expr.is_Mul:
        return next((b for b in (_real_rules(a, deadline) for a in expr.args) if b is not None), None)
    if isinstance(expr, sp.Piecewise):
        return next((b for b in (_real_rules(e, deadline) for e, _ in expr.args) if b is not None), None)
    if expr.is_Pow:
        base, ex = expr.args
        bad = _real_rules(base, deadline) or _real_rules(ex, deadline)
        if bad is not None:
            return bad
        if ex.is_integer is True or base.is_nonnegative is True:
            return None
        return None if prove_nonnegative(base, deadline=deadline) is not None else expr
    if isinstance(expr, sp.log):
        (a,) = expr.args
        bad = _real_rules(a, deadline)
        if bad is not None:
            return bad
        return None if a.is_nonnegative is True or prove_nonnegative(a, deadline=deadline) else expr
    if isinstance(expr, _REAL_FUNCTIONS):
        return next((b for b in (_real_rules(a, deadline) for a in expr.args) if b is not None), None)
    return expr


def prove_real(expr: sp.Expr, *, deadline: Deadline = NO_DEADLINE) -> Certificate | None:
    """Prove ``expr`` real-valued wherever it is defined, for all values of its symbols
    allowed by their assumptions (see :func:`_not_real_part` for the rules).

    Examples
    --------
    >>> import sympy as sp
    >>> from phsym.prove import prove_real
    >>> q = sp.Symbol("q", real=True); k = sp.Symbol("k", positive=True)
    >>> prove_real(sp.sqrt(k) * sp.tanh(q) / (q - 1)).method
    'real rules'
    >>> prove_real(sp.sqrt(q)) is None, prove_real(sp.sqrt(k - 1)) is None
    (True, True)
    """
    expr = _sym.exact(expr)
    if _not_real_part(expr, deadline) is not None:
        return None
    return Certificate(f"{_short(expr)} real", "real rules", "real wherever defined")


def refute_real(
    expr: sp.Expr, rng: np.random.Generator, samples: int = 40, *, deadline: Deadline = NO_DEADLINE
) -> tuple[dict, sp.Expr] | None:
    """A point (in the symbols' domains) where ``expr`` is certainly not real, and the value
    there (certified, see :func:`phsym._sym.nonreal_value`), if sampling finds one."""
    expr = _sym.exact(expr)
    sampler = _sym.Sampler(_sym.sort_symbols(expr.free_symbols))
    for k in range(samples):
        point = sampler.point(sampler.sample(rng)) if sampler.symbols or k == 0 else None
        if point is None:
            break
        if not _sym.admitted(point):
            continue
        with deadline.bounded("evalf"):
            val = _sym.nonreal_value(expr, point)
        if val is not None:
            return point, val
    return None


def check_real(
    entries: Sequence[tuple[str, sp.Expr]],
    claim: str,
    rng: np.random.Generator | None = None,
    deadline: Deadline = NO_DEADLINE,
) -> CheckResult:
    """Three-outcome check that every ``(label, expr)`` is real-valued wherever defined.

    PROVED by :func:`prove_real`; REFUTED at a point where an entry is not real (certified
    value), naming the entry; INCONCLUSIVE naming the first entry not proved real, its
    subexpression that is not, and the symbols whose assumptions would decide it."""
    rng = np.random.default_rng(7) if rng is None else rng
    unknown: list[str] = []
    try:
        for label, e in entries:
            e = _sym.exact(e)
            bad = _not_real_part(e, deadline)
            if bad is None:
                continue
            found = refute_real(e, rng, deadline=deadline)
            if found is not None:
                point, val = found
                return CheckResult(
                    claim,
                    Status.REFUTED,
                    counterexample=point,
                    reason=f"{label} = {_short(e)} is not real there: {sp.N(val, 6)}",
                    evidence={"entry": label, "value": val},
                )
            syms = _sym.names(bad.free_symbols) or "its symbols"
            if bad.is_Symbol and bad.is_extended_real is True:
                unknown.append(
                    f"{label} = {_short(e)}: {bad} may be +-oo (declared extended-real, not finite): "
                    f"the proofs are about finite values; declare {bad} with real=True (or positive=True)"
                )
                continue
            if bad.is_number and bad.is_finite is not True:
                unknown.append(
                    f"{label} = {_short(e)}: it holds {bad}, not a finite number: the proofs are about "
                    "finite values"
                )
                continue
            unknown.append(
                f"{label} = {_short(e)}: {_short(bad)} not proved real (declare {syms} with "
                "assumptions that make it real, e.g. positive=True or nonnegative=True)"
            )
    except TimeLimitError as exc:
        return time_limit_result(claim, exc)
    if unknown:
        more = f" (and {len(unknown) - 1} more)" if len(unknown) > 1 else ""
        return CheckResult(claim, Status.INCONCLUSIVE, reason=unknown[0] + more)
    return CheckResult(
        claim,
        Status.PROVED,
        certificate=Certificate(
            claim,
            "real rules",
            f"{len(entries)} expressions real wherever defined (sympy's assumptions; sums, products, "
            "integer powers of reals; powers and log of nonnegatives; real functions of reals)",
        ),
    )


# ---------------------------------------------------------------------------
# matrices


def _blocks(M: sp.MatrixBase, deadline: Deadline = NO_DEADLINE) -> list[list[int]]:
    """Index sets of the diagonal blocks of a symmetric matrix (connected components of its
    structural nonzero pattern after expansion)."""
    n = M.rows
    with deadline.bounded("expand"):
        pairs = [
            (i, j) for i in range(n) for j in range(i + 1, n) if M[i, j] != 0 and sp.expand(M[i, j]) != 0
        ]
    return _sym.connected_components(n, pairs)


def prove_psd(M: sp.MatrixBase, label: str = "R", *, deadline: Deadline = NO_DEADLINE) -> Certificate | None:
    """Prove the symmetric matrix ``M`` positive semi-definite for all symbol values.

    Rules, in order: zero matrix; block-diagonal split (connected components of the
    sparsity pattern), each block by a nonnegative scalar or by a symbolic LDL^T with
    diagonal pivoting in which every pivot is proved positive or is provably zero with a
    provably zero row.

    Examples
    --------
    >>> import sympy as sp
    >>> from phsym.prove import prove_psd
    >>> a, b = sp.symbols("a b", positive=True)
    >>> prove_psd(sp.Matrix([[a + b, b], [b, b]])).method
    'LDL^T'
    >>> prove_psd(sp.Matrix([[a, b], [b, a]])) is None   # needs a >= b
    True
    """
    M = _sym.exact(sp.ImmutableMatrix(M))
    n = M.rows
    if M.shape != (n, n):
        raise ValueError(f"{label}: expected a square matrix, found {M.shape}")
    if any(_not_real_part(e, deadline) is not None for _, _, e in _sym.nonzero_items(M)):
        return None  # LDL^T and the sign rules are about real numbers
    with deadline.bounded("expand"):
        zero = all(e == 0 or sp.expand(e) == 0 for e in M)
    if zero:
        return Certificate(f"{label} >= 0", "zero", f"{label} is the zero matrix")
    blocks = _blocks(M, deadline)
    if len(blocks) == 1:
        return _prove_block(M, blocks[0], label, deadline)
    parts = []
    for idx in blocks:
        sub = M.extract(idx, idx)
        if all(e == 0 or sp.expand(e) == 0 for e in sub):
            continue
        cert = _prove_block(M, idx, f"{label}[{_fmt_idx(idx)}]", deadline)
        if cert is None:
            return None
        parts.append(cert)
    method = "diagonal" if all(len(b) == 1 for b in blocks) else "block-diagonal"
    return Certificate(
        f"{label} >= 0",
        method,
        (
            f"{len(parts)} nonzero diagonal entries, each >= 0"
            if method == "diagonal"
            else f"{len(parts)} nonzero blocks among blocks of sizes {[len(b) for b in blocks]}"
        ),
        data={"blocks": tuple(tuple(b) for b in blocks)},
        parts=tuple(parts),
    )


def _fmt_idx(idx: Sequence[int]) -> str:
    return ",".join(str(i) for i in idx)


def _prove_block(
    M: sp.MatrixBase, idx: list[int], label: str, deadline: Deadline = NO_DEADLINE
) -> Certificate | None:
    if len(idx) == 1:
        e = M[idx[0], idx[0]]
        cert = prove_nonnegative(e, deadline=deadline)
        if cert is None:
            return None
        return Certificate(f"{label} >= 0", "nonnegative entry", f"{_short(e)} >= 0", parts=(cert,))
    sub = M.extract(idx, idx)
    cert = _ldl(sub, label, deadline)
    if cert is not None:
        return cert
    if not all(deadline.affordable(e) for e in sub):
        return None  # off the main thread nothing interrupts the factorisations: skip them
    with deadline.bounded("rank-one/Gram forms"):
        return facts.prove_psd_forms(sub, label)


def _ldl(A0: sp.MatrixBase, label: str, deadline: Deadline = NO_DEADLINE) -> Certificate | None:
    """Symbolic LDL^T with diagonal pivoting: A[order, order] = L D L^T, D >= 0."""
    k = A0.rows
    A = sp.Matrix(A0)
    remaining = list(range(k))
    order: list[int] = []
    pivots: list[sp.Expr] = []
    cols: dict[int, dict[int, sp.Expr]] = {}
    pivot_certs: list[Certificate] = []
    while remaining:
        chosen = None
        for r in remaining:
            cert = prove_positive(A[r, r], deadline=deadline)
            if cert is not None:
                chosen = (r, cert)
                break
        if chosen is None:
            zero_row = None
            for r in remaining:
                if _sym.provably_zero(A[r, r], deadline) and all(
                    _sym.provably_zero(A[r, c], deadline) for c in remaining if c != r
                ):
                    zero_row = r
                    break
            if zero_row is None:
                return None
            remaining.remove(zero_row)
            order.append(zero_row)
            pivots.append(sp.Integer(0))
            cols[zero_row] = {}
            pivot_certs.append(Certificate(f"pivot {len(order)} = 0", "zero row", "row and column vanish"))
            continue
        r, cert = chosen
        d = A[r, r]
        remaining.remove(r)
        order.append(r)
        pivots.append(d)
        pivot_certs.append(cert)
        with deadline.bounded("cancel"):
            cols[r] = {i: sp.cancel(A[i, r] / d) for i in remaining}
        for i in remaining:
            for j in remaining:
                if j < i:
                    continue
                if A[i, r] == 0 or A[r, j] == 0:
                    continue
                with deadline.bounded("cancel"):
                    A[i, j] = sp.cancel(sp.together(A[i, j] - A[i, r] * A[r, j] / d))
                A[j, i] = A[i, j]
    pos = {r: t for t, r in enumerate(order)}
    L = sp.eye(k)
    for r, col in cols.items():
        for i, v in col.items():
            L[pos[i], pos[r]] = v
    D = sp.diag(*pivots)
    return Certificate(
        f"{label} >= 0",
        "LDL^T",
        f"{label}[order, order] = L D L^T with D = diag({', '.join(_short(p, 30) for p in pivots)})",
        data={"order": tuple(order), "L": sp.ImmutableMatrix(L), "D": sp.ImmutableMatrix(D)},
        parts=tuple(pivot_certs),
    )


# ---------------------------------------------------------------------------
# numeric refutation


@dataclass(frozen=True)
class _Witness:
    point: dict[sp.Symbol, float]
    value: sp.Float
    vector: tuple[float, ...] | None = None


@contextlib.contextmanager
def _quiet():
    """Overflow and invalid values are expected while sampling wide ranges: silence them."""
    with np.errstate(all="ignore"), warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)
        yield


def _search(
    fun_of_values,
    symbols: Sequence[sp.Symbol],
    rng: np.random.Generator,
    samples: int,
    polish: int = 4,
    deadline: Deadline = NO_DEADLINE,
) -> list[np.ndarray]:
    """Sample points, keep the lowest objective values and polish them with Nelder-Mead.

    Returns candidate points (values in the symbols' domains), most negative first. Sampling
    and polishing stop at ``deadline`` (with the points found so far).
    """
    sampler = _sym.Sampler(symbols)
    if not symbols:
        return [np.empty(0)]

    def stop(xk: np.ndarray) -> None:
        if deadline.expired():
            raise StopIteration  # Nelder-Mead returns its best point so far

    pts: list[np.ndarray] = []
    with _quiet():
        vals_: list[float] = []
        for _ in range(samples):
            if deadline.expired():
                break
            pts.append(sampler.sample(rng))
            vals_.append(_safe(fun_of_values, pts[-1]))
        vals = np.array(vals_)
        best = np.argsort(vals)[:polish]
        out = []
        for b in best:
            if deadline.expired():
                out.append((vals[b], pts[b]))
                continue
            t0 = sampler.to_unconstrained(pts[b])
            res = minimize(
                lambda t: _safe(fun_of_values, sampler.from_unconstrained(t)),
                t0,
                method="Nelder-Mead",
                callback=stop,
                options={"maxiter": 200 * max(1, len(t0)), "xatol": 1e-10, "fatol": 1e-14},
            )
            cand = sampler.from_unconstrained(res.x)
            out.append((min(res.fun, vals[b]), cand if res.fun <= vals[b] else pts[b]))
    out.sort(key=lambda fv: fv[0])
    return [p for _, p in out]


def _safe(fun, values) -> float:
    try:
        v = float(fun(values))
    except (ValueError, ZeroDivisionError, OverflowError, TypeError, np.linalg.LinAlgError):
        return np.inf
    return v if np.isfinite(v) else np.inf


def refute_psd(
    M: sp.MatrixBase,
    rng: np.random.Generator,
    samples: int = DEFAULT_SAMPLES,
    *,
    deadline: Deadline = NO_DEADLINE,
) -> _Witness | None:
    """Find a point and a vector v with v^T M v < 0, re-checked at 50 digits.

    Raises :class:`~phsym._deadline.TimeLimitError` if ``deadline`` passes before a
    counterexample is confirmed."""
    M = _sym.exact(sp.ImmutableMatrix(M))
    symbols = _sym.sort_symbols(M.free_symbols)
    with deadline.bounded("lambdify"):
        f = _sym.lambdify(symbols, M)

    def mat(values):
        A = np.array(f(*values), dtype=float)
        return (A + A.T) / 2

    def objective(values):
        A = mat(values)
        w = np.linalg.eigvalsh(A)
        return w[0] / max(1.0, np.max(np.abs(w)))

    sampler = _sym.Sampler(symbols)
    with _quiet():
        cands = [
            c
            for c in _search(objective, symbols, rng, samples, deadline=deadline)
            if _safe(objective, c) < -1e-12
        ]
    for cand in cands:
        A = mat(cand)
        _, V = np.linalg.eigh(A)
        v = V[:, 0]
        point = sampler.point(cand)
        if not _sym.admitted(point):
            continue  # outside the declared domain (e.g. a prime parameter at 4): no counterexample
        vr = sp.Matrix([sp.Rational(float(x)) for x in v])
        with deadline.bounded("counterexample re-check"):
            val = _sym.eval_hp((vr.T * M * vr)[0, 0], point)
        if val is not None and val < -_sym.NONZERO_THRESHOLD:
            return _Witness(point, val, tuple(float(x) for x in v))
    deadline.check("counterexample search")
    return None


def _outside_domain(point: Mapping[sp.Symbol, float]) -> list[str]:
    """``"q = -1.0 (declared positive)"`` for every value that its symbol's declared
    assumptions exclude."""
    out = [
        f"{s} = {v!r} (declared {flag})"
        for s, v in point.items()
        if (flag := _sym.domain_violation(s, v)) is not None
    ]
    return out or [
        f"{s} = {v!r} (not admitted by {s}'s assumptions)" for s, v in point.items() if not _sym.admits(s, v)
    ]


def refute_nonnegative(
    expr: sp.Expr,
    rng: np.random.Generator,
    samples: int = DEFAULT_SAMPLES,
    candidates: Sequence[Mapping] = (),
    *,
    deadline: Deadline = NO_DEADLINE,
) -> _Witness | None:
    """Find a point where ``expr < 0``, re-checked at 50 digits.

    ``candidates`` (symbol -> value; symbols left out are sampled) are tried first: a
    user's guess is checked exactly like a sampled point. Raises
    :class:`~phsym._deadline.TimeLimitError` if ``deadline`` passes before a
    counterexample is confirmed."""
    expr = _sym.exact(expr)
    for cand in candidates:
        point = {s: float(v) for s, v in cand.items() if s in expr.free_symbols}
        missing = expr.free_symbols - set(point)
        if missing:
            raise ValueError(f"candidate point lacks values for {_sym.names(missing)}")
        outside = _outside_domain(point)
        if outside:  # a counterexample there would refute a claim made only inside the domain
            raise ValueError(f"candidate point outside the declared domain: {', '.join(outside)}")
        with deadline.bounded("counterexample re-check"):
            val = _sym.eval_hp(expr, point)
        if val is not None and val < -_sym.NONZERO_THRESHOLD:
            return _Witness(point, val)
    symbols = _sym.sort_symbols(expr.free_symbols)
    with deadline.bounded("lambdify"):
        f = _sym.lambdify(symbols, expr)

    def objective(values):
        v = float(f(*values))
        return v / max(1.0, abs(v)) if v < 0 else v

    sampler = _sym.Sampler(symbols)
    with _quiet():
        cands = [
            c
            for c in _search(objective, symbols, rng, samples, deadline=deadline)
            if _safe(objective, c) < -1e-12
        ]
    for values in cands:
        point = sampler.point(values)
        if not _sym.admitted(point):
            continue  # outside the declared domain (e.g. a prime parameter at 4): no counterexample
        with deadline.bounded("counterexample re-check"):
            val = _sym.eval_hp(expr, point)
        if val is not None and val < -_sym.NONZERO_THRESHOLD:
            return _Witness(point, val)
    deadline.check("counterexample search")
    return None


# ---------------------------------------------------------------------------
# three-outcome checks


def time_limit_result(claim: str, exc: TimeLimitError) -> CheckResult:
    """The INCONCLUSIVE result of a check stopped at its deadline."""
    reason = f"time limit reached in {exc.step}"
    return CheckResult(claim, Status.INCONCLUSIVE, reason=reason, evidence={"time_limit": exc.step})


def _exact_psd_witness(M: sp.MatrixBase) -> _Witness | None:
    """For a matrix of rational numbers that is not PSD: an integer vector ``v`` with
    ``v^T M v < 0``, computed exactly (no rounding can hide it); else ``None``.

    Schur complements ``S`` of a positive definite leading block ``P`` (exact rationals):
    a negative diagonal entry ``S[i,i]`` gives ``v = (-P^-1 M[P,i], e_i)`` with
    ``v^T M v = S[i,i]``; a zero diagonal with ``S[i,j] != 0`` gives ``w = e_j - e_i/(2 S[i,j])``
    with ``w^T S w = -1``."""
    n = M.rows
    if n > 40 or not all(e.is_Rational for e in M):
        return None
    A = (sp.Matrix(M) + sp.Matrix(M).T) / 2  # v^T M v = v^T sym(M) v
    P: list[int] = []
    while True:
        rest = [i for i in range(n) if i not in P]
        if not rest:
            return None
        if P:
            X = A.extract(P, P).LUsolve(A.extract(P, rest))
            S = A.extract(rest, rest) - A.extract(P, rest).T * X
        else:
            X = sp.zeros(0, len(rest))
            S = A.extract(rest, rest)
        k = len(rest)
        w = sp.zeros(k, 1)
        neg = [a for a in range(k) if S[a, a] < 0]
        pos = [a for a in range(k) if S[a, a] > 0]
        if neg:
            w[neg[0]] = 1
        elif pos:
            P.append(rest[pos[0]])
            continue
        else:
            off = [(a, b) for a in range(k) for b in range(k) if a != b and S[a, b] != 0]
            if not off:
                return None  # S = 0: M is PSD
            a, b = off[0]
            w[b] = 1
            w[a] = -1 / (2 * S[a, b])
        v = sp.zeros(n, 1)
        vP = -X * w
        for t, i in enumerate(rest):
            v[i] = w[t]
        for t, i in enumerate(P):
            v[i] = vP[t]
        v = v * functools.reduce(sp.ilcm, [x.q for x in v], 1)
        v = v / functools.reduce(sp.igcd, [x.p for x in v], 0)
        val = (v.T * A * v)[0, 0]
        vec = tuple(float(x) for x in v)
        if not val < 0 or any(sp.Rational(f) != x for f, x in zip(vec, v, strict=True)):
            return None  # (entries beyond 2**53 are not floats exactly)
        return _Witness({}, val, vec)


_FLOATS = "floats read as their exact binary values"


def _floats_noted(cert: Certificate, claim: str, floats: bool) -> Certificate:
    detail = f"{cert.detail}; {_FLOATS}" if floats and cert.detail else (_FLOATS if floats else cert.detail)
    return Certificate(claim, cert.method, detail, cert.data, cert.parts)


def _not_real_result(claim: str, real: CheckResult) -> CheckResult:
    """``claim`` (about real numbers) refuted or left open by the realness check ``real``."""
    if real.status is Status.REFUTED:
        return CheckResult(
            claim,
            Status.REFUTED,
            counterexample=real.counterexample,
            reason=f"{real.reason} (the claim is about real values)",
            evidence=dict(real.evidence),
        )
    return CheckResult(claim, Status.INCONCLUSIVE, reason=f"needs real values: {real.reason}")


def check_psd(
    M: sp.MatrixBase,
    label: str = "R",
    rng: np.random.Generator | None = None,
    samples: int = DEFAULT_SAMPLES,
    deadline: Deadline = NO_DEADLINE,
) -> CheckResult:
    """PROVED (certificate), REFUTED (point and vector, 50-digit re-check) or INCONCLUSIVE.

    Floats are read as their exact binary values (see the module docstring); a matrix of
    numbers that is not PSD is refuted by an exact vector even where rounding hides it.
    An entry not real at a point refutes the claim; one not proved real leaves it open.
    At ``deadline`` the result is INCONCLUSIVE with "time limit reached in <step>" (unless a
    counterexample was confirmed before it).

    Examples
    --------
    >>> import sympy as sp
    >>> from phsym.prove import check_psd
    >>> a, b = sp.symbols("a b", positive=True)
    >>> check_psd(sp.Matrix([[a, b], [b, a]])).status
    <Status.REFUTED: 'refuted'>
    >>> r = check_psd(sp.Matrix([[3, 1], [1, 1 / 3]]))   # det = -2**-54 exactly
    >>> r.status, r.evidence["vector"], r.evidence["value"]
    (<Status.REFUTED: 'refuted'>, (-1.0, 3.0), -3/18014398509481984)
    """
    rng = np.random.default_rng(0) if rng is None else rng
    claim = f"{label} >= 0"
    M = sp.ImmutableMatrix(M)
    floats = M.has(sp.Float)
    M = _sym.exact(M)
    entries = [(f"{label}[{i},{j}]", e) for i, j, e in _sym.nonzero_items(M)]
    real = check_real(entries, f"{label} real", deadline=deadline)
    if real.status is Status.REFUTED:
        return _not_real_result(claim, real)
    # a counterexample first: it is certain (50 digits) and spares hopeless proof attempts
    try:
        wit = refute_psd(M, rng, samples, deadline=deadline)
        if wit is None and not M.free_symbols:
            wit = _exact_psd_witness(M)
        if wit is None and real.status is Status.PROVED:
            cert = prove_psd(M, label, deadline=deadline)
            if cert is not None:
                return CheckResult(claim, Status.PROVED, certificate=_floats_noted(cert, claim, floats))
    except TimeLimitError as exc:
        return time_limit_result(claim, exc)
    if wit is not None:
        return CheckResult(
            claim,
            Status.REFUTED,
            counterexample=wit.point,
            reason=(
                f"v^T {label} v = {sp.N(wit.value, 6)} < 0 for v = {np.round(wit.vector or (), 6).tolist()}"
            ),
            evidence={"vector": wit.vector, "value": wit.value},
        )
    if real.status is not Status.PROVED:
        return _not_real_result(claim, real)
    return CheckResult(
        claim,
        Status.INCONCLUSIVE,
        reason=f"no proof (diagonal, block-diagonal, LDL^T); no counterexample in {samples} samples",
    )


def check_nonnegative(
    expr: sp.Expr,
    claim: str,
    variables: Sequence[sp.Symbol] = (),
    rng: np.random.Generator | None = None,
    samples: int = DEFAULT_SAMPLES,
    candidates: Sequence[Mapping] = (),
    deadline: Deadline = NO_DEADLINE,
) -> CheckResult:
    """Three-outcome check of ``expr >= 0`` (see :func:`prove_nonnegative`); ``candidates``
    are points to try first in the search for a counterexample. Floats are read as their
    exact binary values; a value not real at a point refutes the claim, one not proved
    real leaves it open. At ``deadline`` the result is INCONCLUSIVE with "time limit
    reached in <step>" (see :func:`check_psd`)."""
    rng = np.random.default_rng(0) if rng is None else rng
    expr = sp.sympify(expr)
    floats = expr.has(sp.Float)
    expr = _sym.exact(expr)
    real = check_real([("the expression", expr)], "real", deadline=deadline)
    if real.status is Status.REFUTED:
        return _not_real_result(claim, real)
    try:
        # first: certain, spares hopeless proofs
        wit = refute_nonnegative(expr, rng, samples, candidates, deadline=deadline)
        if wit is None and real.status is Status.PROVED:
            cert = prove_nonnegative(expr, variables, deadline=deadline)
            if cert is not None:
                return CheckResult(claim, Status.PROVED, certificate=_floats_noted(cert, claim, floats))
    except TimeLimitError as exc:
        return time_limit_result(claim, exc)
    if wit is not None:
        return CheckResult(
            claim,
            Status.REFUTED,
            counterexample=wit.point,
            reason=f"value {sp.N(wit.value, 6)} at the counterexample",
            evidence={"value": wit.value},
        )
    if real.status is not Status.PROVED:
        return _not_real_result(claim, real)
    return CheckResult(
        claim,
        Status.INCONCLUSIVE,
        reason=(
            "no proof (sign rules, sums of nonnegative terms, PSD quadratic forms); "
            f"no counterexample in {samples} samples"
        ),
    )
