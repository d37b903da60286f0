"""Verification: structure (J skew, R symmetric PSD), passivity, dissipativity of an explicit
vector field, and matching of a claimed pH form against an explicit vector field."""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
import sympy as sp

from . import _sym
from .errors import ModelError
from .prove import DEFAULT_SAMPLES, check_nonnegative, check_psd, prove_nonnegative, prove_positive
from .results import Certificate, CheckResult, Status, VerificationResult
from .system import PHSystem

__all__ = ["match", "verify", "verify_dynamics", "verify_match"]

SKEW = "J + J^T = 0"
SYM = "R = R^T"
PSD = "R >= 0"


@dataclass(frozen=True)
class _Structure:
    skew: CheckResult
    sym: CheckResult
    psd: CheckResult

    def all(self) -> tuple[CheckResult, ...]:
        return (self.skew, self.sym, self.psd)


_CACHE_ATTR = "_phsym_structure"


def structure(system: PHSystem, samples: int = DEFAULT_SAMPLES) -> _Structure:
    """Structure checks of a system, computed once per system object.

    A composite is proved from its parts' (cached) proofs and its coupling, never by
    simplifying its own matrices -- unless a part's proof fails and a direct attempt is
    the only way left (the certificate then says so).
    """
    cached = system.__dict__.get(_CACHE_ATTR)
    if cached is not None:
        return cached
    d = system.derivation
    if d is None:
        out = _leaf_structure(system, samples)
    else:
        out = _DERIVED[d.kind](system, samples)
    system.__dict__[_CACHE_ATTR] = out  # memo of a pure function on an immutable object
    return out


def _entrywise(M: sp.MatrixBase, label: str, sign: int, claim: str) -> CheckResult:
    rng = np.random.default_rng(1)
    n = M.rows
    op = "+" if sign > 0 else "-"
    unknown = []
    for i in range(n):
        for j in range(i, n):
            if sign < 0 and i == j:
                continue
            e = M[i, j] + sign * M[j, i]
            if e == 0:
                continue
            z = _sym.is_zero(e, rng)
            if z is False:
                point = _sym.nonzero_point(e, rng)
                return CheckResult(
                    claim,
                    Status.REFUTED,
                    counterexample=point or {},
                    reason=f"{label}[{i},{j}] {op} {label}[{j},{i}] = {e} is nonzero there",
                )
            if z is None:
                unknown.append(f"{label}[{i},{j}] {op} {label}[{j},{i}] = {e}")
    if unknown:
        return CheckResult(
            claim, Status.INCONCLUSIVE, reason=f"cannot simplify to 0 (nonzero nowhere sampled): {unknown[0]}"
        )
    return CheckResult(
        claim,
        Status.PROVED,
        certificate=Certificate(claim, "entrywise", f"every entry of {label} {op} {label}^T simplifies to 0"),
    )


def _leaf_structure(system: PHSystem, samples: int) -> _Structure:
    rng = np.random.default_rng(2)
    skew = _entrywise(system.J, "J", +1, SKEW)
    sym = _entrywise(system.R, "R", -1, SYM)
    psd = check_psd(system.R, "R", rng=rng, samples=samples)
    return _Structure(skew, sym, psd)


def _cite(result: CheckResult, system: PHSystem, how: str) -> Certificate | None:
    if result.certificate is None:
        return None
    return Certificate(result.claim, "cited", f"{how} {system.name!r}", parts=(result.certificate,))


def _combine_parts(
    claim: str,
    parts: Sequence[tuple[PHSystem, CheckResult]],
    method: str,
    detail: str,
    extra: Sequence[Certificate] = (),
    lift: Mapping[str, int] | None = None,
    n: int = 0,
) -> CheckResult:
    """Conjunction of the parts' results. ``lift`` (part name -> state offset in a
    composite with ``n`` states) maps a part's refuting vector into the composite."""
    statuses = [r.status for _, r in parts]
    status = Status.combine(statuses)
    if status is Status.PROVED:
        certs = tuple(_cite(r, s, "proof of") for s, r in parts)
        return CheckResult(
            claim, status, certificate=Certificate(claim, method, detail, parts=(*certs, *extra))
        )
    bad = next((s, r) for s, r in parts if r.status is status)
    s, r = bad
    if status is Status.REFUTED:
        evidence = dict(r.evidence)
        if lift is not None and "vector" in evidence:
            full = [0.0] * n
            for i, v in enumerate(evidence["vector"]):
                full[lift[s.name] + i] = v
            evidence["vector"] = tuple(full)
        return CheckResult(
            claim,
            status,
            counterexample=r.counterexample,
            reason=f"part {s.name!r}: {r.reason} (other states arbitrary)",
            evidence=evidence,
        )
    return CheckResult(claim, status, reason=f"part {s.name!r}: {r.reason}")


def _interconnect_structure(system: PHSystem, samples: int) -> _Structure:
    d = system.derivation
    parts = [(p, structure(p, samples)) for p in d.parts]
    couplings = d.data["couplings"]
    # (only unique part objects matter: copies share the template's cached proof)
    gamma = tuple(c.certificate for c in couplings)
    skew = _combine_parts(
        SKEW,
        [(p, st.skew) for p, st in parts],
        "composition",
        f"blkdiag of {len(parts)} skew J's plus G Gamma G^T with {len(couplings)} skew Gamma",
        extra=gamma,
    )
    sym = _combine_parts(
        SYM, [(p, st.sym) for p, st in parts], "block-diagonal", f"{len(parts)} symmetric blocks"
    )
    psd = _combine_parts(
        PSD,
        [(p, st.psd) for p, st in parts],
        "block-diagonal",
        f"{len(parts)} PSD blocks",
        lift=d.data["offsets"],
        n=system.n,
    )
    return _Structure(skew, sym, psd)


def _damper_structure(system: PHSystem, samples: int) -> _Structure:
    d = system.derivation
    (base,) = d.parts
    st = structure(base, samples)
    D = d.data["D"]
    dsym = _entrywise(D, "D", -1, "D = D^T")
    dpsd = check_psd(D, "D", rng=np.random.default_rng(3), samples=samples)
    skew = _carry(st.skew, base, "J unchanged by a damper; proof of")
    sym = _combine_parts(SYM, [(base, st.sym), (base, dsym)], "sum", "R + G D G^T with R, D symmetric")
    if st.psd.status is Status.PROVED and dpsd.status is Status.PROVED:
        cong = Certificate(
            "G D G^T >= 0", "congruence", "of D >= 0 by the ports' input maps G", parts=(dpsd.certificate,)
        )
        psd = CheckResult(
            PSD,
            Status.PROVED,
            certificate=Certificate(
                PSD, "sum", "R_base + G D G^T", parts=(_cite(st.psd, base, "proof of"), cong)
            ),
        )
    else:
        psd = _direct_psd(
            system, samples, f"sum rule failed (base: {st.psd.status.value}, D: {dpsd.status.value})"
        )
    return _Structure(skew, sym, psd)


def _direct_psd(system: PHSystem, samples: int, why: str) -> CheckResult:
    r = check_psd(system.R, "R", rng=np.random.default_rng(4), samples=samples)
    if r.status is Status.PROVED:
        return CheckResult(PSD, r.status, certificate=Certificate(PSD, "direct", why, parts=(r.certificate,)))
    if r.status is Status.REFUTED:
        return r
    return CheckResult(PSD, r.status, reason=f"{why}; direct attempt: {r.reason}")


def _carry(result: CheckResult, base: PHSystem, how: str, mapping: Mapping | None = None) -> CheckResult:
    if result.status is Status.PROVED:
        return CheckResult(result.claim, result.status, certificate=_cite(result, base, how))
    ce = result.counterexample
    if ce is not None and mapping:
        ce = {mapping.get(k, k): v for k, v in ce.items()}
    return CheckResult(
        result.claim, result.status, counterexample=ce, reason=result.reason, evidence=dict(result.evidence)
    )


def _rename_structure(system: PHSystem, samples: int) -> _Structure:
    d = system.derivation
    (base,) = d.parts
    st = structure(base, samples)
    how = "renamed copy of"
    m = d.data["mapping"]
    return _Structure(*(_carry(r, base, how, m) for r in st.all()))


def _coordinates_structure(system: PHSystem, samples: int) -> _Structure:
    d = system.derivation
    (base,) = d.parts
    st = structure(base, samples)
    out = []
    for r, label in ((st.skew, "J"), (st.sym, "R"), (st.psd, "R")):
        if r.status is Status.PROVED:
            cert = Certificate(
                r.claim,
                "congruence",
                f"{label}' = Phi^-1 {label}(phi(xi)) Phi^-T preserves the property",
                data={"Phi_inv": d.data["Phi_inv"]},
                parts=(_cite(r, base, "proof of"),),
            )
            out.append(CheckResult(r.claim, Status.PROVED, certificate=cert))
        else:
            out.append(None)
    skew = out[0] or _entrywise(system.J, "J", +1, SKEW)
    sym = out[1] or _entrywise(system.R, "R", -1, SYM)
    psd = out[2] or _direct_psd(system, samples, f"base {base.name!r}: {st.psd.status.value}")
    return _Structure(skew, sym, psd)


def _admissible(value: sp.Expr, param: sp.Symbol) -> bool:
    """Does ``value`` provably satisfy the sign assumptions of ``param``?"""
    if value.is_real is not True:
        return False
    if param.is_positive and prove_positive(value) is None:
        return False
    if param.is_nonnegative and not param.is_positive and prove_nonnegative(value) is None:
        return False
    if param.is_negative and prove_positive(-value) is None:
        return False
    if param.is_nonpositive and not param.is_negative and prove_nonnegative(-value) is None:
        return False
    if param.is_integer and value.is_integer is not True:
        return False
    return True


def _substitute_structure(system: PHSystem, samples: int) -> _Structure:
    d = system.derivation
    (base,) = d.parts
    values = d.data["values"]
    bad = [k for k, v in values.items() if not _admissible(v, k)]
    if not bad:
        st = structure(base, samples)
        if all(r.status is Status.PROVED for r in st.all()):
            how = "instance (values satisfy the parameters' assumptions) of"
            return _Structure(*(_carry(r, base, how) for r in st.all()))
    return _leaf_structure(system, samples)


_DERIVED = {
    "interconnect": _interconnect_structure,
    "damper": _damper_structure,
    "rename": _rename_structure,
    "coordinates": _coordinates_structure,
    "substitute": _substitute_structure,
}


# ---------------------------------------------------------------------------
# public entry points


def _fill(point: Mapping[sp.Symbol, float] | None, symbols: Sequence[sp.Symbol]) -> dict | None:
    if point is None:
        return None
    out = {s: 0.0 for s in symbols}
    out.update(point)
    return out


def verify(
    system: PHSystem,
    *,
    require_lower_bound: bool = False,
    samples: int = DEFAULT_SAMPLES,
) -> VerificationResult:
    r"""Verify the pH structure of a system and its passivity with respect to all its ports.

    Checks ``J + J^T = 0``, ``R = R^T``, ``R >= 0`` and the dissipation inequality
    ``dH/dt <= sum_p y_p^T u_p`` (for a system without ports: ``dH/dt <= 0``). With
    ``require_lower_bound=True`` also ``H >= 0`` (passivity proper rather than
    cyclo-passivity).

    Parameters
    ----------
    system : PHSystem
    require_lower_bound : bool
        Also prove ``H >= 0``.
    samples : int
        Number of random points for refutation searches.

    Returns
    -------
    VerificationResult
        ``status`` is the conjunction of the checks; ``dHdt`` is
        ``-grad H^T R grad H + sum_p y_p^T u_p``, which equals ``grad H^T f`` exactly when
        ``J`` is skew.

    Examples
    --------
    >>> from models.components import mass_spring_damper
    >>> res = verify(mass_spring_damper())
    >>> res.status
    <Status.PROVED: 'proved'>
    >>> res.dHdt
    -c*p**2/m**2 + p*u_force/m
    """
    st = structure(system, samples)
    gH = system.grad_H
    dissip = (gH.T * system.R * gH)[0, 0]
    supply = sp.Add(*[(system.output(p).T * sp.Matrix(p.inputs))[0, 0] for p in system.ports.values()])
    dHdt = -dissip + supply
    if system.derivation is None:
        dHdt = sp.expand(dHdt)
    claim = "dH/dt <= y^T u" if system.ports else "dH/dt <= 0"
    pieces = st.all()
    struct_status = Status.combine([r.status for r in pieces])
    if struct_status is Status.PROVED:
        passivity = CheckResult(
            claim,
            Status.PROVED,
            certificate=Certificate(
                claim,
                "pH structure",
                "dH/dt - y^T u = grad H^T J grad H - grad H^T R grad H = -grad H^T R grad H <= 0",
                parts=tuple(r.certificate for r in pieces),
            ),
        )
    else:
        # R may be indefinite where grad H never points: test the inequality itself.
        r = check_nonnegative(
            dissip, f"{claim} (grad H^T R grad H >= 0)", variables=system.states, samples=samples
        )
        if r.status is Status.PROVED and st.skew.status is Status.PROVED:
            passivity = CheckResult(
                claim,
                Status.PROVED,
                certificate=Certificate(
                    claim,
                    "dissipation",
                    "J skew and grad H^T R grad H >= 0",
                    parts=(st.skew.certificate, r.certificate),
                ),
            )
        elif r.status is Status.REFUTED and st.skew.status is Status.PROVED:
            passivity = CheckResult(
                claim,
                Status.REFUTED,
                counterexample=_fill(r.counterexample, system.states),
                reason=f"dH/dt - y^T u = -grad H^T R grad H = {sp.N(-r.evidence['value'], 6)} > 0 there",
                evidence=dict(r.evidence),
            )
        else:
            reason = r.reason if r.status is Status.INCONCLUSIVE else f"J skew not proved: {st.skew.reason}"
            passivity = CheckResult(claim, Status.INCONCLUSIVE, reason=reason)
    checks = [*pieces, passivity]
    if require_lower_bound:
        checks.append(
            check_nonnegative(system.hamiltonian, "H >= 0", variables=system.states, samples=samples)
        )
    checks = [
        CheckResult(
            c.claim, c.status, c.certificate, _fill(c.counterexample, system.states), c.reason, c.evidence
        )
        if c.status is Status.REFUTED
        else c
        for c in checks
    ]
    return VerificationResult(
        subject=system.name,
        claim=claim + (" and H >= 0" if require_lower_bound else ""),
        status=Status.combine([c.status for c in checks]),
        checks=tuple(checks),
        dHdt=dHdt,
    )


def _as_field(f: Any, n: int, problems: list[str]) -> sp.ImmutableMatrix | None:
    if isinstance(f, (list, tuple)) and f and not isinstance(f[0], (list, tuple)):
        f = [[e] for e in f]
    F = _sym.as_matrix(f, "f", problems)
    if F is not None and F.shape != (n, 1):
        problems.append(f"f: expected ({n}, 1), found {F.shape}")
        return None
    return F


def verify_dynamics(
    f: Any,
    states: Sequence[sp.Symbol],
    hamiltonian: sp.Expr,
    params: Sequence[sp.Symbol] = (),
    *,
    inputs: Sequence[sp.Symbol] = (),
    supply: sp.Expr | int = 0,
    form: PHSystem | None = None,
    samples: int = DEFAULT_SAMPLES,
    candidates: Sequence[Mapping[sp.Symbol, float]] = (),
) -> VerificationResult:
    r"""Verify ``dH/dt = grad H . f <= supply`` for an explicit vector field ``f``.

    ``candidates`` are points (symbol -> value) tried first in the search for a
    counterexample; like every other point they are re-checked at 50 digits.

    Sound proofs only: an exact match of ``f`` to a verified pH ``form`` with the same
    ``H`` (then ``dH/dt = -grad H^T R grad H``); or ``supply - dH/dt`` shown nonnegative
    (sign rules on equal forms, or a quadratic form ``w^T Q w`` in monomials of the
    states/inputs with ``Q`` proved PSD). Otherwise a 50-digit-checked counterexample, or
    INCONCLUSIVE with the reason.

    Examples
    --------
    >>> import sympy as sp
    >>> q, p = sp.symbols("q p", real=True)
    >>> m, k, c = sp.symbols("m k c", positive=True)
    >>> H = p**2/(2*m) + k*q**2/2
    >>> verify_dynamics([p/m, -k*q - c*p/m], (q, p), H, (m, k, c)).status
    <Status.PROVED: 'proved'>
    >>> verify_dynamics([p/m, -k*q + c*p/m], (q, p), H, (m, k, c)).status
    <Status.REFUTED: 'refuted'>
    """
    problems: list[str] = []
    states = tuple(states)
    params = tuple(params)
    inputs = tuple(inputs)
    F = _as_field(f, len(states), problems)
    H = _sym.as_expr(hamiltonian, "hamiltonian", problems)
    S = _sym.as_expr(supply, "supply", problems)
    allowed = set(states) | set(params) | set(inputs)
    for label, obj in (("f", F), ("hamiltonian", H), ("supply", S)):
        if obj is not None:
            free = obj.free_symbols - allowed
            if free:
                problems.append(
                    f"{label}: symbols {_sym.names(free)} are free (declare them as states, params or inputs)"
                )
    notreal = [s for s in allowed if s.is_real is not True]
    if notreal:
        problems.append(f"symbols {_sym.names(notreal)} are not declared real")
    if problems:
        raise ModelError(problems, context="verify_dynamics")
    gH = sp.Matrix([sp.diff(H, s) for s in states])
    dHdt = sp.expand((gH.T * F)[0, 0])
    claim = "dH/dt <= 0" if S == 0 else f"dH/dt <= {S}"
    checks: list[CheckResult] = []
    if form is not None:
        m = verify_match(F, form, samples=samples)
        v = verify(form, samples=samples)
        same_H = _sym.provably_zero(form.hamiltonian - H) and tuple(form.states) == states
        if m.status is Status.PROVED and v.status is Status.PROVED and same_H and not form.ports and S == 0:
            cert = Certificate(
                claim,
                "match to verified pH form",
                f"f = (J - R) grad H of {form.name!r}, which is verified",
                parts=(m.certificate, v.certificate),
            )
            return VerificationResult(
                "vector field",
                claim,
                Status.PROVED,
                (CheckResult(claim, Status.PROVED, certificate=cert),),
                dHdt,
            )
    r = check_nonnegative(
        sp.expand(S - dHdt), claim, variables=(*states, *inputs), samples=samples, candidates=candidates
    )
    if r.status is Status.INCONCLUSIVE:
        # function atoms of the states (tanh(q), sin(q), ...) as generators of a quadratic form
        from . import facts  # (local: keeps this fallback self-contained)

        cert = facts.prove_with_atoms(sp.expand(S - dHdt), (*states, *inputs))
        if cert is not None:
            cert = Certificate(claim, cert.method, cert.detail, cert.data, cert.parts)
            r = CheckResult(claim, Status.PROVED, certificate=cert)
    checks.append(r)
    return VerificationResult("vector field", claim, r.status, tuple(checks), dHdt)


def match(f: Any, system: PHSystem, extra_params: Sequence[sp.Symbol] = ()) -> sp.ImmutableMatrix:
    r"""Exact residual ``f - ((J - R) grad H + sum_p g_p u_p)``, simplified per state.

    Zero (every entry literally 0) iff the pH form reproduces ``f`` exactly; a nonzero
    entry is shown in its simplest form found. ``f`` may use the system's states,
    parameters and port inputs, and the symbols in ``extra_params`` (parameters of the
    vector field that the pH form does not use -- any other symbol is an error).

    Examples
    --------
    >>> import sympy as sp
    >>> from models.components import mass_spring_damper
    >>> msd = mass_spring_damper()
    >>> q, p = msd.states; m, k, c = msd.params; (u,) = msd.inputs
    >>> match([p/m, -k*q - c*p/m + u], msd).T
    Matrix([[0, 0]])
    >>> match([p/m, -k*q + u], msd).T
    Matrix([[0, c*p/m]])
    """
    problems: list[str] = []
    F = _as_field(f, system.n, problems)
    if F is not None:
        free = (
            F.free_symbols - set(system.states) - set(system.params) - set(system.inputs) - set(extra_params)
        )
        if free:
            problems.append(
                f"f: symbols {_sym.names(free)} are free (not states, params or inputs of {system.name!r})"
            )
    if problems:
        raise ModelError(problems, context=f"match against {system.name!r}")
    res = F - system.dynamics
    return sp.ImmutableMatrix([_simplest(e) for e in res])


def _simplest(e: sp.Expr) -> sp.Expr:
    """0 if ``e`` simplifies to 0; otherwise a short equal form. A residual that is nonzero
    at a point (50 digits) gets only cheap rewriting: full simplification is spent on
    entries that may be zero."""
    ex = sp.expand(e)
    if ex == 0:
        return sp.Integer(0)
    if _sym.nonzero_point(ex, np.random.default_rng(6), 2) is not None:
        return min((e, ex, sp.factor_terms(ex)), key=sp.count_ops)
    if _sym.provably_zero(e):
        return sp.Integer(0)
    return min(_sym.simplify_candidates(e), key=sp.count_ops)


def verify_match(
    f: Any, system: PHSystem, samples: int = 8, extra_params: Sequence[sp.Symbol] = ()
) -> VerificationResult:
    """Three-outcome check that ``f`` equals the pH dynamics of ``system`` exactly.

    PROVED when every residual entry simplifies to 0; REFUTED with a point where an entry
    is nonzero at 50 digits; INCONCLUSIVE otherwise.

    Examples
    --------
    >>> import sympy as sp
    >>> from models.components import mass_spring_damper
    >>> msd = mass_spring_damper()
    >>> q, p = msd.states; m, k, c = msd.params; (u,) = msd.inputs
    >>> verify_match([p/m, -k*q - c*p/m + u], msd).status
    <Status.PROVED: 'proved'>
    """
    res = match(f, system, extra_params)
    rng = np.random.default_rng(5)
    checks = []
    for i, e in enumerate(res):
        claim = f"residual[{system.states[i]}] = 0"
        if e == 0:
            checks.append(
                CheckResult(
                    claim, Status.PROVED, certificate=Certificate(claim, "simplification", "simplifies to 0")
                )
            )
            continue
        point = _sym.nonzero_point(e, rng, samples)
        if point is not None:
            val = _sym.eval_hp(e, point)
            checks.append(
                CheckResult(
                    claim,
                    Status.REFUTED,
                    counterexample=point,
                    reason=f"residual {e} = {sp.N(val, 6)} there",
                    evidence={"residual": e},
                )
            )
        else:
            checks.append(
                CheckResult(
                    claim,
                    Status.INCONCLUSIVE,
                    reason=f"residual {e} not simplified to 0, nonzero nowhere sampled",
                )
            )
    return VerificationResult(
        subject=f"f vs {system.name}",
        claim="f = (J - R) grad H + g u",
        status=Status.combine([c.status for c in checks]),
        checks=tuple(checks),
    )
