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
"""

from __future__ import annotations

import contextlib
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
    "prove_nonnegative",
    "prove_positive",
    "prove_psd",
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
        with deadline.bounded("evalf"):
            val = _sym.eval_hp(expr, sampler.point(sampler.sample(rng)))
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
    expr = sp.sympify(expr)
    if _negative_somewhere(expr, strict=False, deadline=deadline):
        return None
    for form in _sign_rewrites(expr, deadline):
        with deadline.bounded("sign rules"):
            why = _by_sign_rules(form, strict=False)
        if why is not None:
            return Certificate(f"{_short(expr)} >= 0", "sign rules", why, data={"form": form})
    if variables:
        return _prove_quadratic_form(expr, variables, deadline)
    return None


def prove_positive(expr: sp.Expr, *, deadline: Deadline = NO_DEADLINE) -> Certificate | None:
    """Prove ``expr > 0`` by sign rules on equal forms of it (see :func:`prove_nonnegative`)."""
    expr = sp.sympify(expr)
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
    return None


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
    M = sp.ImmutableMatrix(M)
    n = M.rows
    if M.shape != (n, n):
        raise ValueError(f"{label}: expected a square matrix, found {M.shape}")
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
    M = sp.ImmutableMatrix(M)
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
        vr = sp.Matrix([sp.Rational(float(x)) for x in v])
        with deadline.bounded("counterexample re-check"):
            val = _sym.eval_hp((vr.T * M * vr)[0, 0], point)
        if val is not None and val < -_sym.NONZERO_THRESHOLD:
            return _Witness(point, val, tuple(float(x) for x in v))
    deadline.check("counterexample search")
    return None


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
    expr = sp.sympify(expr)
    for cand in candidates:
        point = {s: float(v) for s, v in cand.items() if s in expr.free_symbols}
        missing = expr.free_symbols - set(point)
        if missing:
            raise ValueError(f"candidate point lacks values for {_sym.names(missing)}")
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


def check_psd(
    M: sp.MatrixBase,
    label: str = "R",
    rng: np.random.Generator | None = None,
    samples: int = DEFAULT_SAMPLES,
    deadline: Deadline = NO_DEADLINE,
) -> CheckResult:
    """PROVED (certificate), REFUTED (point and vector, 50-digit re-check) or INCONCLUSIVE.

    At ``deadline`` the result is INCONCLUSIVE with "time limit reached in <step>" (unless a
    counterexample was confirmed before it).

    Examples
    --------
    >>> import sympy as sp
    >>> from phsym.prove import check_psd
    >>> a, b = sp.symbols("a b", positive=True)
    >>> check_psd(sp.Matrix([[a, b], [b, a]])).status
    <Status.REFUTED: 'refuted'>
    """
    rng = np.random.default_rng(0) if rng is None else rng
    claim = f"{label} >= 0"
    # a counterexample first: it is certain (50 digits) and spares hopeless proof attempts
    try:
        wit = refute_psd(M, rng, samples, deadline=deadline)
        if wit is None:
            cert = prove_psd(M, label, deadline=deadline)
            if cert is not None:
                return CheckResult(claim, Status.PROVED, certificate=cert)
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
    are points to try first in the search for a counterexample. At ``deadline`` the result
    is INCONCLUSIVE with "time limit reached in <step>" (see :func:`check_psd`)."""
    rng = np.random.default_rng(0) if rng is None else rng
    try:
        # first: certain, spares hopeless proofs
        wit = refute_nonnegative(expr, rng, samples, candidates, deadline=deadline)
        if wit is None:
            cert = prove_nonnegative(expr, variables, deadline=deadline)
            if cert is not None:
                return CheckResult(
                    claim,
                    Status.PROVED,
                    certificate=Certificate(claim, cert.method, cert.detail, cert.data, cert.parts),
                )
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
    return CheckResult(
        claim,
        Status.INCONCLUSIVE,
        reason=(
            "no proof (sign rules, sums of nonnegative terms, PSD quadratic forms); "
            f"no counterexample in {samples} samples"
        ),
    )
