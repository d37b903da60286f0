"""Sound sign facts and PSD factorisations that sympy's assumption system misses.

Three kinds of rules, each ending in an exact check or a chain of standard facts:

* **Sign signatures** of scalar factors. Every real factor ``g`` gets a signature
  ``(s, K)``, with ``K`` a set of real "atoms" ``A``, meaning: where ``g != 0``,
  ``sign(g) = s * prod_{A in K} sign(A)``. Odd increasing functions through 0 keep the
  sign of their argument (``tanh``, ``atan``, ``asinh``, ``sinh``, ``erf``, ``sign``,
  odd powers); ``f(u) - f(v)`` with ``f`` increasing has the sign of ``u - v`` (also
  ``exp``, ``log`` on positives, powers on nonnegatives, ``cosh`` and ``Abs`` through
  ``u^2 - v^2``); ``log(u)`` has the sign of ``u - 1``. A product is nonnegative when its
  atoms cancel in pairs and ``s = +1``: ``x tanh(2x/k)``, ``(a - b)(log a - log b)``.
* **Sums**: ``a |u| + b u >= 0`` when ``a - b >= 0`` and ``a + b >= 0``; Bregman
  (convexity) terms ``c (f(u) - f(v) - f'(v)(u - v)) >= 0`` for ``c f`` convex
  (``exp(x) - 1 - x``, ``x - 1 - log x``); groups of terms that share function atoms,
  factored separately.
* **PSD matrices** that LDL^T with positive pivots misses: a peeling ``M = sum_k c_k n_k
  n_k^T`` with ``c_k >= 0`` proved (rank one ``c n n^T``, pivots that vanish at points),
  and sums ``M = sum_k w_k M_k`` split by positive coefficients ``w_k``, each ``M_k``
  proved PSD. Both end with an exact check that the factorisation reproduces ``M``.

Floats are read as the exact rationals of their binary values (:func:`phsym._sym.exact`).
Nothing here is public API; :mod:`phsym.prove` and :mod:`phsym.verify` call it.
"""

from __future__ import annotations

import functools
from collections.abc import Callable, Sequence

import numpy as np
import sympy as sp

from . import _sym
from . import prove as _prove
from .results import Certificate

__all__ = ["REASON", "nonnegative", "prove_psd_forms", "prove_with_atoms"]

REASON = (
    "sign facts: sign-matched factors (u f(u), (u - v)(f(u) - f(v)) for increasing f), "
    "convexity (Bregman) terms, a|u| + b u with a >= |b|"
)

_MAX_DEPTH = 8
_MAX_OPS = 400  # skip factorisations of larger groups

Signature = tuple[int, frozenset]
_NONNEG: Signature = (1, frozenset())
_NONPOS: Signature = (-1, frozenset())

# increasing on the reals, sign(f(u)) = sign(u)
_ODD_INCREASING = (sp.tanh, sp.atan, sp.asinh, sp.sinh, sp.erf, sp.sign)


@functools.lru_cache(maxsize=4096)
def _zero(e: sp.Expr) -> bool:
    """``e`` is provably 0. A nonzero value at a sampled point (50 digits) answers False first:
    certain, and it spares the simplification battery, which is what made the rules slow on
    the many candidates that are not 0. Memoised (a pure function of ``e``): the rules ask
    the same question many times (``asinh(sinh(q)) - q`` 43 times in one proof)."""
    return _sym.is_zero(e, np.random.default_rng(0)) is True


def nonnegative(expr: sp.Expr) -> bool:
    """True only if ``expr >= 0`` wherever it is defined, by the rules of this module.

    Examples
    --------
    >>> import sympy as sp
    >>> x, y = sp.symbols("x y", real=True); k = sp.Symbol("k", positive=True)
    >>> nonnegative(x * sp.tanh(2 * x / k)), nonnegative((x - y) * (sp.atan(x) - sp.atan(y)))
    (True, True)
    >>> nonnegative(sp.exp(x) - 1 - x), nonnegative(sp.cosh(x) - 1), nonnegative(x * sp.sin(x))
    (True, True, False)
    """
    return _signature(_sym.exact(expr), 0) == _NONNEG


# ---------------------------------------------------------------------------
# signatures


def _combine(sigs: Sequence[Signature | None]) -> Signature | None:
    s: int = 1
    keys: frozenset = frozenset()
    for sig in sigs:
        if sig is None:
            return None
        s *= sig[0]
        keys = keys ^ sig[1]
    return (s, keys)


def _signature(g: sp.Expr, depth: int) -> Signature | None:
    """``(s, K)``: where ``g != 0``, ``sign(g) = s * prod(sign(A) for A in K)``; None if unknown
    (in particular if ``g`` is not provably real)."""
    if depth > _MAX_DEPTH:
        return None
    if g.is_real is not True:
        return None
    if g.is_nonnegative is True:
        return _NONNEG
    if g.is_nonpositive is True:
        return _NONPOS
    if g.is_number:
        return None
    if g.is_Mul:
        return _combine([_signature(f, depth + 1) for f in g.args])
    if g.is_Pow and g.exp.is_Integer and g.base.is_real is True:
        if g.exp % 2 == 0:
            return _NONNEG
        return _signature(g.base, depth + 1)
    if isinstance(g, _ODD_INCREASING):
        return _signature(g.args[0], depth + 1)
    if isinstance(g, sp.log) and g.args[0].is_positive is True:
        return _signature(sp.expand(g.args[0] - 1), depth + 1)
    if g.is_Add:
        sig = _add_signature(g, depth)
        if sig is not None:
            return sig
    return _atom(g, depth)


def _atom(g: sp.Expr, depth: int) -> Signature | None:
    """The signature of ``g`` as its own atom, normalised so that ``c*A`` and ``-A`` share it."""
    h = sp.factor_terms(sp.expand(g))
    if h.is_Mul and depth < _MAX_DEPTH:
        return _combine([_signature(f, depth + 1) if f.is_Add is False else _bare(f) for f in h.args])
    return _bare(h)


def _bare(h: sp.Expr) -> Signature | None:
    if h.is_real is not True:
        return None
    if h.is_nonnegative is True:
        return _NONNEG
    if h.is_nonpositive is True:
        return _NONPOS
    if h.could_extract_minus_sign():
        return (-1, frozenset({sp.expand(-h)}))
    return (1, frozenset({sp.expand(h)}))


def _add_signature(g: sp.Expr, depth: int) -> Signature | None:
    diff = _difference(g, depth)
    if diff is not None:
        return diff
    if _add_nonnegative(g, depth):
        return _NONNEG
    if _add_nonnegative(sp.expand(-g), depth):
        return _NONPOS
    return None


# ---------------------------------------------------------------------------
# monotone functions


class _Mono:
    """A monotone application ``f(u)``: ``family`` identifies ``f``; ``domain`` is where it is
    monotone ("real", "nonneg", "pos"); ``key(u, v)`` has the sign of ``f(u) - f(v)``."""

    def __init__(
        self,
        family: tuple,
        arg: sp.Expr,
        domain: str,
        key: Callable[[sp.Expr, sp.Expr], sp.Expr],
        rebuild: Callable[[sp.Expr], sp.Expr],
        inverse: Callable[[sp.Expr], sp.Expr] | None,
    ) -> None:
        self.family, self.arg, self.domain, self.key = family, arg, domain, key
        self.rebuild, self.inverse = rebuild, inverse


def _in_domain(u: sp.Expr, domain: str) -> bool:
    if u.is_real is not True:
        return False
    if domain == "pos":
        return u.is_positive is True
    if domain == "nonneg":
        return u.is_nonnegative is True
    return True


_INVERSES: dict[type, Callable[[sp.Expr], sp.Expr]] = {
    sp.tanh: sp.atanh,
    sp.atan: sp.tan,
    sp.asinh: sp.sinh,
    sp.sinh: sp.asinh,
    sp.erf: sp.erfinv,
    sp.exp: sp.log,
    sp.log: sp.exp,
}


def _mono(F: sp.Expr) -> _Mono | None:
    """Recognise ``F`` as an application of a monotone function."""
    up = lambda u, v: u - v  # noqa: E731
    if isinstance(F, (*_ODD_INCREASING, sp.exp)):
        f = type(F)
        inv = _INVERSES.get(f)
        return _Mono((f,), F.args[0], "real", up, f, inv)
    if isinstance(F, sp.log):
        return _Mono((sp.log,), F.args[0], "pos", up, sp.log, sp.exp)
    if isinstance(F, (sp.cosh, sp.Abs)):
        f = type(F)
        inv = sp.acosh if f is sp.cosh else (lambda y: y)
        return _Mono((f,), F.args[0], "real", lambda u, v: u**2 - v**2, f, inv)
    if F.is_Pow and F.exp.is_Rational and F.exp != 0:
        b, e = F.base, F.exp
        rebuild = lambda u: u**e  # noqa: E731
        if e.is_Integer and e > 0 and e % 2 == 1:
            return _Mono(("pow", e), b, "real", up, rebuild, None)
        if e > 0:
            return _Mono(("pow", e), b, "nonneg", up, rebuild, lambda y: y ** (1 / e))
        return _Mono(("pow", e), b, "pos", lambda u, v: v - u, rebuild, lambda y: y ** (1 / e))
    return None


def _split(t: sp.Expr) -> list[tuple[sp.Expr, _Mono]]:
    """All ways to write the term ``t`` as ``c * F`` with ``F`` a monotone application."""
    out = []
    for F in sp.Mul.make_args(t):
        m = _mono(F)
        if m is not None:
            out.append((sp.cancel(t / F), m))
    return out


def _difference(g: sp.Expr, depth: int) -> Signature | None:
    """``g = c (f(u) - f(v))`` (two terms, or one term and the constant ``-c f(v)``) for a
    monotone ``f``: the signature of ``c`` times that of ``key(u, v)``."""
    if len(g.args) != 2:
        return None
    t1, t2 = g.args
    for a, b in ((t1, t2), (t2, t1)):
        for c, m in _split(a):
            if not _in_domain(m.arg, m.domain):
                continue
            v = None
            for c2, m2 in _split(b):
                if m2.family == m.family and sp.expand(c + c2) == 0 and _in_domain(m2.arg, m2.domain):
                    v = m2.arg
                    break
            # the constant case needs c != 0 everywhere: g = b where c = 0
            if (
                v is None
                and m.inverse is not None
                and c.is_zero is False
                and not (b.free_symbols & m.arg.free_symbols)
            ):
                val = sp.cancel(-b / c)
                try:
                    z = m.inverse(val)
                except (ValueError, TypeError, ZeroDivisionError):
                    z = None
                if (
                    z is not None
                    and not z.has(sp.nan, sp.zoo, sp.oo, -sp.oo)
                    and _in_domain(z, m.domain)
                    and _zero(m.rebuild(z) - val)
                ):
                    v = z
            if v is None:
                continue
            sig = _combine([_signature(c, depth + 1), _signature(sp.expand(m.key(m.arg, v)), depth + 1)])
            if sig is not None:
                return sig
    return None


# ---------------------------------------------------------------------------
# sums


def _add_nonnegative(g: sp.Expr, depth: int) -> bool:
    if depth > _MAX_DEPTH or not g.is_Add:
        return False
    terms = g.args
    if all(_signature(t, depth + 1) == _NONNEG for t in terms):
        return True
    return _abs_rule(g, depth) or _bregman(g, depth) or _groups(g, depth)


def _abs_rule(g: sp.Expr, depth: int) -> bool:
    """``g = a |u| + b u + rest`` with ``a - b >= 0``, ``a + b >= 0`` and ``rest >= 0``."""
    for A in sorted(g.atoms(sp.Abs), key=sp.default_sort_key):
        u = A.args[0]
        a = sp.expand(g).coeff(A)
        if a == 0 or a.has(A):
            continue
        rest = sp.expand(g - a * A)
        for b in (sp.cancel(rest / u), rest.coeff(u) if u.is_Symbol else None):
            if b is None or b.has(A) or b.is_real is not True:
                continue
            tail = sp.expand(rest - b * u)
            if all(_signature(sp.expand(e), depth + 1) == _NONNEG for e in (a - b, a + b)) and (
                tail == 0 or _signature(tail, depth + 1) == _NONNEG
            ):
                return True
    return False


def _convex_pieces(t: sp.Expr) -> list[tuple[sp.Expr, _Mono]]:
    """Ways to write ``t = c f(u)`` with ``c f`` convex on the domain: exp, cosh, even powers
    with ``c >= 0``; log and powers in (0, 1) with ``c <= 0``."""
    out = []
    for c, m in _split(t):
        f = m.family[0]
        if f in (sp.exp, sp.cosh) or (f == "pow" and (m.family[1] > 1 or m.family[1] < 0)):
            sign = 1
        elif f is sp.log or (f == "pow" and 0 < m.family[1] < 1):
            sign = -1
        else:
            continue
        if (sign * c).is_nonnegative is True or _signature(sp.expand(sign * c), _MAX_DEPTH - 1) == _NONNEG:
            if f == "pow" and m.family[1] > 1 and not (m.family[1].is_Integer and m.family[1] % 2 == 0):
                if m.domain != "nonneg":
                    continue
            out.append((c, m))
    return out


def _bregman(g: sp.Expr, depth: int) -> bool:
    """``g = c (f(u) - f(v) - f'(v)(u - v)) + rest`` with ``c f`` convex and ``rest >= 0``."""
    y = sp.Dummy("y", real=True)
    for t in g.args:
        for c, m in _convex_pieces(t):
            u = m.arg
            if not _in_domain(u, m.domain):
                continue
            fy = m.rebuild(y)
            dfy = sp.diff(fy, y)
            rest = sp.expand(g - t)
            cands: list[sp.Expr] = [sp.Integer(0), sp.Integer(1)]
            if u.is_Symbol:
                lin = rest.coeff(u)
                target = sp.cancel(-lin / c)
                cands += [s for s in _solve_derivative(m, target)]
            for v in cands:
                if not _in_domain(v, m.domain):
                    continue
                fv, dfv = fy.subs(y, v), dfy.subs(y, v)
                if fv.has(sp.nan, sp.zoo, sp.oo, -sp.oo) or dfv.has(sp.nan, sp.zoo, sp.oo, -sp.oo):
                    continue
                remainder = sp.expand(g - c * (m.rebuild(u) - fv - dfv * (u - v)), log=False)
                if remainder == 0 or _zero(remainder):
                    return True
                if not remainder.has(*[a for a in sp.Mul.make_args(t) if _mono(a) is not None]) and (
                    _signature(remainder, depth + 1) == _NONNEG
                ):
                    return True
    return False


def _solve_derivative(m: _Mono, target: sp.Expr) -> list[sp.Expr]:
    """Points ``v`` with ``f'(v) = target`` for the common families (others: none)."""
    f = m.family[0]
    try:
        if f is sp.exp:
            return [sp.log(target)] if target.is_positive else []
        if f is sp.log:
            return [1 / target] if target.is_positive else []
        if f is sp.cosh:
            return [sp.asinh(target)]
    except (ValueError, TypeError, ZeroDivisionError):
        return []
    return []


def _function_atoms(t: sp.Expr) -> set[sp.Expr]:
    return {
        a
        for a in sp.preorder_traversal(t)
        if isinstance(a, sp.Function) or (a.is_Pow and not a.exp.is_Integer)
    }


def _groups(g: sp.Expr, depth: int) -> bool:
    """The whole sum factored; or its terms split into groups (sharing function atoms, or
    sharing real symbols), every group nonnegative (after factoring when needed)."""
    terms = list(sp.Add.make_args(sp.expand(g)))
    if len(terms) < 2 or sp.count_ops(g) > _MAX_OPS:
        return False
    fac = sp.factor(g)
    if fac.is_Mul and _signature(fac, depth + 1) == _NONNEG:
        return True
    atoms = [_function_atoms(t) for t in terms]
    syms = [{s for s in t.free_symbols if s.is_positive is not True} for t in terms]
    for links in (atoms, syms):
        pairs = [(i, j) for i in range(len(terms)) for j in range(i + 1, len(terms)) if links[i] & links[j]]
        comps = _sym.connected_components(len(terms), pairs)
        if len(comps) > 1 and all(_group_nonnegative(sp.Add(*[terms[i] for i in c]), depth) for c in comps):
            return True
    return False


def _group_nonnegative(part: sp.Expr, depth: int) -> bool:
    if _signature(part, depth + 1) == _NONNEG:
        return True
    if part.is_Add and sp.count_ops(part) <= _MAX_OPS:
        fac = sp.factor(part)
        return fac.is_Mul and _signature(fac, depth + 1) == _NONNEG
    return False


# ---------------------------------------------------------------------------
# PSD matrices


def _defined_everywhere(e: sp.Expr) -> bool:
    """The denominator of ``e`` is provably positive (``e`` has no poles); functions with
    poles or restricted domains (tan, log, ...) are refused."""
    if e.has(sp.tan, sp.cot, sp.sec, sp.csc, sp.coth, sp.log):
        return False
    _, den = sp.fraction(sp.cancel(sp.together(e)))
    return den.is_positive is True or _prove.prove_positive(den) is not None


def _rank_one_candidates(A: sp.Matrix, r: int, rem: list[int]):
    """Pairs ``(c, n)`` (n indexed by ``rem``) with, hopefully, column r of A = c n_r n."""
    col = [A[i, r] for i in rem]
    p = A[r, r]
    yield p, [sp.cancel(e / p) for e in col]
    try:
        nums = [sp.together(e) for e in col]
        g = sp.gcd_list(nums)
    except (sp.PolynomialError, TypeError, ValueError, NotImplementedError):
        return
    if g == 0:
        return
    n = [sp.cancel(e / g) for e in nums]
    nr = n[rem.index(r)]
    if nr == 0:
        return
    yield sp.cancel(g / nr), n


def _peel(A0: sp.MatrixBase) -> tuple[list[tuple[sp.Expr, list[sp.Expr]]], list[Certificate]] | None:
    """``A0 = sum_k c_k n_k n_k^T`` with every ``c_k >= 0`` proved and ``c_k``, ``n_k`` without
    poles; each step removes one row and column that the rank-one term clears exactly."""
    k = A0.rows
    A = sp.Matrix(A0)
    rem = list(range(k))
    terms: list[tuple[sp.Expr, list[sp.Expr]]] = []
    certs: list[Certificate] = []
    while rem:
        zero = next((r for r in rem if all(_zero(A[r, j]) for j in rem)), None)
        if zero is not None:
            rem.remove(zero)
            continue
        step = None
        for r in rem:
            if _zero(A[r, r]):
                continue
            for c, n in _rank_one_candidates(A, r, rem):
                if not all(_defined_everywhere(e) for e in (c, *n)):
                    continue
                S = {
                    (i, j): sp.cancel(A[i, j] - c * n[a] * n[b])
                    for a, i in enumerate(rem)
                    for b, j in enumerate(rem)
                }
                if not all(_zero(S[r, j]) for j in rem):
                    continue
                cert = _prove.prove_nonnegative(c)
                if cert is None:
                    continue
                step = (r, c, n, S, cert)
                break
            if step is not None:
                break
        if step is None:
            return None
        r, c, n, S, cert = step
        full = [sp.Integer(0)] * k
        for a, i in enumerate(rem):
            full[i] = n[a]
        terms.append((c, full))
        certs.append(cert)
        for (i, j), v in S.items():
            A[i, j] = v
        rem.remove(r)
    return terms, certs


def _reproduces(M: sp.MatrixBase, parts: Sequence[sp.MatrixBase]) -> bool:
    total = sp.zeros(M.rows, M.cols)
    for P in parts:
        total += P
    return all(_zero(e) for e in (sp.Matrix(M) - total))


def prove_psd_forms(M: sp.MatrixBase, label: str = "R") -> Certificate | None:
    """Prove ``M >= 0`` by a rank-one/Gram peeling or a split into PSD summands.

    Examples
    --------
    >>> import sympy as sp
    >>> phi = sp.Symbol("phi", real=True); c = sp.Symbol("c", positive=True)
    >>> n = sp.Matrix([sp.cos(phi), sp.sin(phi)])
    >>> prove_psd_forms(c * n * n.T).method
    'rank-one'
    """
    M = _sym.exact(sp.ImmutableMatrix(M))
    peeled = _peel(M)
    if peeled is not None:
        terms, certs = peeled
        parts = [c * sp.Matrix(n) * sp.Matrix(n).T for c, n in terms]
        if terms and _reproduces(M, parts):
            N = sp.ImmutableMatrix(sp.Matrix.hstack(*[sp.Matrix(n) for _, n in terms]))
            C = sp.ImmutableMatrix(sp.diag(*[c for c, _ in terms]))
            if len(terms) == 1:
                ((c, n),) = terms
                return Certificate(
                    f"{label} >= 0",
                    "rank-one",
                    f"{label} = c n n^T with c = {_prove._short(c, 30)} >= 0",
                    data={"c": c, "n": sp.ImmutableMatrix(n)},
                    parts=tuple(certs),
                )
            return Certificate(
                f"{label} >= 0",
                "Gram",
                f"{label} = N C N^T with C = diag({', '.join(_prove._short(c, 30) for c, _ in terms)}) >= 0",
                data={"N": N, "C": C},
                parts=tuple(certs),
            )
    return _sum_split(M, label)


def _sum_split(M: sp.ImmutableMatrix, label: str) -> Certificate | None:
    """``M = sum_w w M_w`` grouped by the positive symbols ``w`` multiplying each term."""
    groups: dict[sp.Expr, sp.Matrix] = {}
    for i in range(M.rows):
        for j in range(M.cols):
            for t in sp.Add.make_args(sp.expand(M[i, j])):
                if t == 0:
                    continue
                w = sp.Mul(*[f for f in sp.Mul.make_args(t) if not f.is_number and f.is_positive is True])
                groups.setdefault(w, sp.zeros(M.rows, M.cols))[i, j] += sp.cancel(t / w)
    if len(groups) < 2:
        return None
    parts, certs = [], []
    for w, Mw in sorted(groups.items(), key=lambda kv: sp.default_sort_key(kv[0])):
        cert = _prove.prove_psd(sp.ImmutableMatrix(Mw), label=f"{label}_({_prove._short(w, 20)})")
        if cert is None:
            return None
        parts.append(w * Mw)
        certs.append(cert)
    if not _reproduces(M, parts):
        return None
    return Certificate(
        f"{label} >= 0",
        "sum of PSD",
        f"{label} = sum of {len(parts)} PSD matrices, each with a positive factor",
        data={"weights": tuple(w for w in sorted(groups, key=sp.default_sort_key))},
        parts=tuple(certs),
    )


# ---------------------------------------------------------------------------
# quadratic forms with function atoms


def prove_with_atoms(expr: sp.Expr, variables: Sequence[sp.Symbol]) -> Certificate | None:
    """Prove ``expr >= 0`` as ``rest + w^T Q w``: ``rest`` the terms nonnegative by sign facts,
    ``w`` generators among the variables and real function atoms of them (``tanh(q)``,
    ``sin(q)``, treated as independent reals), ``Q`` proved PSD.

    Examples
    --------
    >>> import sympy as sp
    >>> q, p = sp.symbols("q p", real=True)
    >>> e = sp.tanh(q)**2 - sp.tanh(q)*p + p**2 + q*sp.atan(q)
    >>> prove_with_atoms(e, (q, p)).method
    'quadratic form'
    """
    ex = sp.expand(_sym.exact(expr))
    terms = sp.Add.make_args(ex)
    by_facts = tuple(t for t in terms if nonnegative(t))
    # squares stay in the form (they may carry its diagonal); then all sign-fact terms out
    beyond_sympy = tuple(t for t in by_facts if t.is_nonnegative is not True)
    for signed in ((), beyond_sympy, by_facts):
        cert = _atoms_quadratic(ex, signed, variables)
        if cert is not None:
            return cert
    return None


def _atoms_quadratic(ex: sp.Expr, signed: tuple, variables: Sequence[sp.Symbol]) -> Certificate | None:
    vars_ = set(variables)
    rest = sp.Add(*[t for t in sp.Add.make_args(ex) if t not in signed])
    subs: dict[sp.Expr, sp.Symbol] = {}
    for a in sorted(_function_atoms(rest), key=sp.count_ops, reverse=True):
        if a.free_symbols & vars_ and a.is_real is True and not any(a in b.args for b in subs):
            subs[a] = sp.Dummy(f"w{len(subs)}", real=True)
    poly_rest = rest.xreplace(subs)
    if any(a.free_symbols & vars_ for a in _function_atoms(poly_rest)):
        return None
    cert = _prove._prove_quadratic_form(poly_rest, (*variables, *subs.values()))
    if cert is None or cert.method != "quadratic form":
        return None
    back = {v: k for k, v in subs.items()}
    basis = tuple(sp.sympify(b).xreplace(back) for b in cert.data["basis"])
    Q = cert.data["Q"].xreplace(back)
    # exact check: the identity holds with the atoms put back
    w = sp.Matrix(basis)
    if not _zero(ex - sp.Add(*signed) - (w.T * Q * w)[0, 0]):
        return None
    return Certificate(
        cert.claim,
        "quadratic form",
        f"{len(signed)} terms by sign facts plus w^T Q w with w = {basis}, Q >= 0 "
        "(function atoms as independent reals)",
        data={"basis": basis, "Q": Q, "signed": tuple(signed)},
        parts=cert.parts,
    )
