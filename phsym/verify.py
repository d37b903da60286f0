"""Verification: structure (J skew, R symmetric PSD), passivity, dissipativity of an explicit
vector field, and matching of a claimed pH form against an explicit vector field."""

from __future__ import annotations

import contextlib
import functools
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
import sympy as sp
from sympy.core.function import AppliedUndef

from . import _sym
from ._deadline import DEFAULT_TIME_LIMIT, NO_DEADLINE, Deadline, TimeLimitError
from .compose import (
    CoordinateChange,
    Coupling,
    Damping,
    Derivation,
    Interconnection,
    Renaming,
    Substitution,
)
from .errors import ModelError, PHSymError, PHSymTypeError
from .prove import (
    DEFAULT_SAMPLES,
    check_nonnegative,
    check_psd,
    check_real,
    prove_nonnegative,
    prove_positive,
    time_limit_result,
)
from .results import Certificate, CheckResult, Status, VerificationResult
from .system import PHSystem

__all__ = ["match", "verify", "verify_dynamics", "verify_match"]

SKEW = "J + J^T = 0"
SYM = "R = R^T"
PSD = "R >= 0"
REAL = "H, J, R, g real"


@dataclass(frozen=True)
class _Structure:
    skew: CheckResult
    sym: CheckResult
    psd: CheckResult

    def all(self) -> tuple[CheckResult, ...]:
        return (self.skew, self.sym, self.psd)


_CACHE_ATTR = "_phsym_structure"
_BOUND_ATTR = "_phsym_lower_bound"
_SEEN_ATTR = "_phsym_cached_for"


def _memo(system: PHSystem, attr: str) -> dict:
    """The proof memo ``attr`` of ``system`` (in its ``__dict__``), valid only for the fields it
    was computed from: when any field a proof reads (states, parameters, ``H``, ``J``, ``R``,
    the ports, the derivation) is no longer the one the memos were made for -- a private
    ``object.__setattr__`` on the frozen object -- the memos
    are dropped first (``grad_H`` and ``dynamics`` check their own inputs). The fields are
    compared by identity: a few comparisons."""
    d = system.__dict__
    s = system
    ports = tuple(x for p in s.ports.values() for x in (p, p.g, p.inputs))
    key: tuple[Any, ...] = (s.states, s.params, s.hamiltonian, s.J, s.R, s.derivation, s.ports, *ports)
    seen = d.get(_SEEN_ATTR)
    if seen is None or len(seen) != len(key) or any(a is not b for a, b in zip(seen, key, strict=True)):
        for name in (_CACHE_ATTR, _BOUND_ATTR, _REAL_ATTR):
            d.pop(name, None)
        d[_SEEN_ATTR] = key
    return d.setdefault(attr, {})


def _derivation(system: PHSystem) -> Derivation | None:
    """The system's derivation if its recipe reproduces the system exactly, else None.

    This is the rule that keeps every reused certificate sound: the parts' proofs are
    cited only for the very matrices the operation produces from those parts. A copy
    made with :func:`dataclasses.replace` that changes a field, or a hand-made
    ``derivation=``, is proved from its own matrices.
    """
    d = system.derivation
    if d is None:
        return None
    if not isinstance(d, Derivation) or type(d) is Derivation:
        return None
    return d if d.reproduces(system) else None


def structure(
    system: PHSystem, samples: int = DEFAULT_SAMPLES, time_limit: float | None = DEFAULT_TIME_LIMIT
) -> _Structure:
    """Structure checks of a system, computed once per system object and time limit.

    A composite whose derivation reproduces it is proved from its parts' (cached) proofs
    and the operation, never by simplifying its own matrices -- unless a part's proof
    fails and a direct attempt is the only way left (the certificate then says so).
    ``time_limit``: seconds per check.
    """
    memo = _memo(system, _CACHE_ATTR)  # (samples, time limit) -> structure
    cached = memo.get((samples, time_limit))
    if cached is not None:
        return cached
    d = _derivation(system)
    if d is None:
        out = _leaf_structure(system, samples, time_limit)
        if system.derivation is not None:
            out = _Structure(*(_note_stale(r) for r in out.all()))
    else:
        out = _DERIVED[type(d)](system, d, samples, time_limit)
    memo[(samples, time_limit)] = out  # memo of a pure function on an immutable object
    return out


_STALE = "proved from the system's own matrices: its derivation does not reproduce them"


def _note_stale(r: CheckResult) -> CheckResult:
    if r.status is not Status.PROVED:
        return r
    cert = Certificate(r.claim, "direct", _STALE, parts=(r.proof,))
    return CheckResult(r.claim, r.status, certificate=cert)


def _entrywise(
    M: sp.MatrixBase, label: str, sign: int, claim: str, time_limit: float | None = None
) -> CheckResult:
    try:
        return _entrywise_until(M, label, sign, claim, Deadline.after(time_limit))
    except TimeLimitError as exc:
        return time_limit_result(claim, exc)


def _entrywise_until(M: sp.MatrixBase, label: str, sign: int, claim: str, deadline: Deadline) -> CheckResult:
    rng = np.random.default_rng(1)
    M = _sym.exact(M)  # floats as their exact binary values
    op = "+" if sign > 0 else "-"
    unknown = []
    # only pairs with a structurally nonzero entry can fail
    pairs = _sym.mirror_pairs(M)
    for i, j in pairs:
        if sign < 0 and i == j:
            continue
        e = M[i, j] + sign * M[j, i]
        if e == 0 or sp.expand(e) == 0:
            continue
        point = _sym.nonzero_point(e, rng, deadline=deadline)  # certain (50 digits), and it is the witness
        if point is not None:
            return CheckResult(
                claim,
                Status.REFUTED,
                counterexample=point,
                reason=f"{label}[{i},{j}] {op} {label}[{j},{i}] = {e} is nonzero there",
            )
        if not _sym.provably_zero(e, deadline):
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


def _leaf_structure(system: PHSystem, samples: int, time_limit: float | None) -> _Structure:
    return _matrix_structure(system.J, system.R, samples, time_limit)


@functools.lru_cache(maxsize=512)
def _matrix_structure(
    J: sp.ImmutableMatrix, R: sp.ImmutableMatrix, samples: int, time_limit: float | None
) -> _Structure:
    """The structure checks of (J, R): a pure function of the matrices (their symbols carry
    their assumptions), memoised so that many separately declared copies of one component
    are proved once."""
    rng = np.random.default_rng(2)
    skew = _entrywise(J, "J", +1, SKEW, time_limit)
    sym = _entrywise(R, "R", -1, SYM, time_limit)
    psd = check_psd(R, "R", rng=rng, samples=samples, deadline=Deadline.after(time_limit))
    return _Structure(skew, sym, psd)


@functools.lru_cache(maxsize=512)
def _hamiltonian_bound(
    H: sp.Expr, states: tuple[sp.Symbol, ...], samples: int, time_limit: float | None
) -> CheckResult:
    """``H >= 0`` directly (memoised like :func:`_matrix_structure`)."""
    return check_nonnegative(H, LOWER, variables=states, samples=samples, deadline=Deadline.after(time_limit))


def _content_key(s: PHSystem) -> tuple:
    """Everything a proof about ``s`` depends on (hashable; symbols carry assumptions)."""
    ports = tuple((p.name, p.g, p.inputs) for p in s.ports.values())
    return (s.states, s.params, s.hamiltonian, s.J, s.R, ports)


def _cite(result: CheckResult, system: PHSystem, how: str) -> Certificate:
    """A citation of a PROVED ``result`` (``CheckResult.proof`` raises for any other)."""
    return Certificate(result.claim, "cited", f"{how} {system.name!r}", parts=(result.proof,))


def _type_root(system: PHSystem) -> PHSystem:
    """Follow renamings (that reproduce their system) back to the system they copy."""
    d = _derivation(system)
    while isinstance(d, Renaming):
        system = d.parts[0]
        d = _derivation(system)
    return system


def _grouped_citations(
    parts: Sequence[tuple[PHSystem, CheckResult]], root_result: Callable[[PHSystem], CheckResult]
) -> tuple[Certificate, ...]:
    """One citation per *type* of part: renamed copies of one system share its proof,
    cited once with the number of copies (so a network's certificate does not grow with N)."""
    groups: dict[tuple, list[PHSystem]] = {}
    roots: dict[tuple, PHSystem] = {}
    for s, _ in parts:
        root = _type_root(s)
        key = _content_key(root)
        groups.setdefault(key, []).append(s)
        roots.setdefault(key, root)
    certs: list[Certificate] = []
    for key, members in groups.items():
        root = roots[key]
        r = root_result(root)
        if r.status is not Status.PROVED:
            # the type root is not proved on its own (e.g. its time limit): cite each member's proof
            member_result = {id(s): res for s, res in parts}
            certs.extend(_cite(member_result[id(s)], s, "proof of") for s in members)
            continue
        if len(members) == 1 and members[0] is root:
            certs.append(_cite(r, root, "proof of"))
        else:
            certs.append(
                Certificate(
                    r.claim,
                    "cited",
                    f"{len(members)} renamed copies of {root.name!r} (same matrices up to the renaming of "
                    "states and inputs, same assumptions); proof of "
                    f"{root.name!r}",
                    parts=(r.proof,),
                )
            )
    return tuple(certs)


def _combine_parts(
    claim: str,
    parts: Sequence[tuple[PHSystem, CheckResult]],
    method: str,
    detail: str,
    extra: Sequence[Certificate] = (),
    lift: Mapping[str, int] | None = None,
    n: int = 0,
    root_result: Callable[[PHSystem], CheckResult] | None = None,
) -> CheckResult:
    """Conjunction of the parts' results. ``lift`` (part name -> state offset in a
    composite with ``n`` states) maps a part's refuting vector into the composite.
    With ``root_result`` (the same check on a part's type root), renamed copies are cited
    once per type."""
    statuses = [r.status for _, r in parts]
    status = Status.combine(statuses)
    if status is Status.PROVED:
        if root_result is None:
            certs = tuple(_cite(r, s, "proof of") for s, r in parts)
        else:
            certs = _grouped_citations(parts, root_result)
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


def _coupling_certificate(c: Coupling) -> Certificate:
    if c.certificate is None:  # a Coupling is built only with its skew proof
        raise PHSymError(f"coupling of ports {[p.name for p in c.ports]} carries no skew certificate")
    return c.certificate


def _interconnect_structure(
    system: PHSystem, d: Interconnection, samples: int, time_limit: float | None
) -> _Structure:
    parts = [(p, structure(p, samples, time_limit)) for p in d.parts]
    couplings = d.couplings
    gamma = tuple(_coupling_certificate(c) for c in couplings)
    ntypes = len({_content_key(_type_root(p)) for p in d.parts})

    def root(attr: str) -> Callable[[PHSystem], CheckResult]:
        return lambda s: getattr(structure(s, samples, time_limit), attr)

    skew = _combine_parts(
        SKEW,
        [(p, st.skew) for p, st in parts],
        "composition",
        f"blkdiag of {len(parts)} skew J's ({ntypes} types) "
        f"plus G Gamma G^T with {len(couplings)} skew Gamma",
        extra=gamma,
        root_result=root("skew"),
    )
    sym = _combine_parts(
        SYM,
        [(p, st.sym) for p, st in parts],
        "block-diagonal",
        f"{len(parts)} symmetric blocks ({ntypes} types)",
        root_result=root("sym"),
    )
    psd = _combine_parts(
        PSD,
        [(p, st.psd) for p, st in parts],
        "block-diagonal",
        f"{len(parts)} PSD blocks ({ntypes} types)",
        lift=d.offsets,
        n=system.n,
        root_result=root("psd"),
    )
    return _Structure(skew, sym, psd)


def _damper_structure(system: PHSystem, d: Damping, samples: int, time_limit: float | None) -> _Structure:
    (base,) = d.parts
    st = structure(base, samples, time_limit)
    D = d.D
    dsym = _entrywise(D, "D", -1, "D = D^T", time_limit)
    dpsd = check_psd(
        D, "D", rng=np.random.default_rng(3), samples=samples, deadline=Deadline.after(time_limit)
    )
    # a congruence keeps D >= 0 only with a real G (and a real D): G = [[0], [i]] makes
    # G D G^T = -D (review 14: R = c - d was PROVED >= 0 for positive c, d); the damped ports
    # are gone from the composite, so its own realness check does not see their g
    real = check_real(
        [*_matrix_entries("G", d.G), *_matrix_entries("D", D)],
        "G, D real",
        deadline=Deadline.after(time_limit),
    )
    skew = _carry(st.skew, base, "J unchanged by a damper; proof of")
    sym = _combine_parts(SYM, [(base, st.sym), (base, dsym)], "sum", "R + G D G^T with R, D symmetric")
    if st.psd.status is Status.PROVED and dpsd.status is Status.PROVED and real.status is Status.PROVED:
        cong = Certificate(
            "G D G^T >= 0",
            "congruence",
            "of D >= 0 by the ports' input maps G (G, D real)",
            parts=(dpsd.proof, real.proof),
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
            system,
            samples,
            f"sum rule failed (base: {st.psd.status.value}, D: {dpsd.status.value}, "
            f"G and D real: {real.status.value})",
            time_limit,
        )
    return _Structure(skew, sym, psd)


def _direct_psd(system: PHSystem, samples: int, why: str, time_limit: float | None = None) -> CheckResult:
    deadline = Deadline.after(time_limit)
    r = check_psd(system.R, "R", rng=np.random.default_rng(4), samples=samples, deadline=deadline)
    if r.status is Status.PROVED:
        return CheckResult(PSD, r.status, certificate=Certificate(PSD, "direct", why, parts=(r.proof,)))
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


def _rename_structure(system: PHSystem, d: Renaming, samples: int, time_limit: float | None) -> _Structure:
    (base,) = d.parts
    st = structure(base, samples, time_limit)
    return _Structure(*(_carry(r, base, "renamed copy of", d.mapping) for r in st.all()))


_SIGN_KEYS = {
    # assumption -> the property that must hold when the assumption is False
    "positive": "nonpositive",
    "negative": "nonnegative",
    "nonnegative": "negative",
    "nonpositive": "positive",
    "zero": "nonzero",
    "nonzero": "zero",
}


def _has(value: sp.Expr, prop: str, dl: Deadline = NO_DEADLINE) -> bool:
    """Is ``prop`` (a sympy assumption name) provably true of ``value``?"""
    if getattr(value, f"is_{prop}", None) is True:
        return True
    if value.is_real is not True:
        return False
    if prop == "positive":
        return prove_positive(value, deadline=dl) is not None
    if prop == "negative":
        return prove_positive(-value, deadline=dl) is not None
    if prop == "nonnegative":
        return prove_nonnegative(value, deadline=dl) is not None
    if prop == "nonpositive":
        return prove_nonnegative(-value, deadline=dl) is not None
    if prop == "nonzero":
        return (
            prove_positive(value, deadline=dl) is not None or prove_positive(-value, deadline=dl) is not None
        )
    if prop == "zero":
        return _sym.provably_zero(value, dl)
    return False


def _admissible(value: sp.Expr, symbol: sp.Symbol, time_limit: float | None = None) -> bool:
    """Does ``value`` provably satisfy every assumption of ``symbol``? (False at the time limit.)

    Every assumption declared True must provably hold of ``value`` (sign facts by the
    proof rules, others by sympy); every assumption declared False must provably fail
    (sign facts: the complementary sign fact is proved). Unknown means not admissible.
    A proof that holds for every value allowed by ``symbol``'s assumptions then holds
    for ``value``.
    """
    try:
        return _admissible_until(sp.sympify(value), symbol, Deadline.after(time_limit))
    except TimeLimitError:
        return False


def _admissible_until(value: sp.Expr, symbol: sp.Symbol, dl: Deadline) -> bool:
    for key, flag in symbol.assumptions0.items():
        if flag is True:
            if not _has(value, key, dl):
                return False
        elif flag is False:
            if getattr(value, f"is_{key}", None) is False:
                continue
            if key in _SIGN_KEYS and _has(value, _SIGN_KEYS[key], dl):
                continue
            return False
    return True


def _coordinates_structure(
    system: PHSystem, d: CoordinateChange, samples: int, time_limit: float | None
) -> _Structure:
    """Congruence carries the base proofs only if ``phi`` maps the new states (under their
    assumptions) into the base's domain: every old state's assumptions hold of its
    expression. Otherwise the base proofs say nothing about the new points, and the new
    matrices are proved (or refuted) directly."""
    (base,) = d.parts
    outside = [x for x in base.states if not _admissible(d.phi[x], x, time_limit)]
    if outside:
        why = (
            f"phi does not provably map into the domain of {base.name!r} "
            f"(assumptions of {_sym.names(outside)} not shown for their expressions)"
        )
        leaf = _leaf_structure(system, samples, time_limit)
        return _Structure(*(_direct(r, why) for r in leaf.all()))
    st = structure(base, samples, time_limit)
    out: list[CheckResult | None] = []
    for r, label in ((st.skew, "J"), (st.sym, "R"), (st.psd, "R")):
        if r.status is Status.PROVED:
            cert = Certificate(
                r.claim,
                "congruence",
                f"{label}' = Phi^-1 {label}(phi(xi)) Phi^-T preserves the property; "
                "phi maps into the base's domain",
                data={"Phi_inv": d.Phi_inv},
                parts=(_cite(r, base, "proof of"),),
            )
            out.append(CheckResult(r.claim, Status.PROVED, certificate=cert))
        else:
            out.append(None)
    skew = out[0] or _entrywise(system.J, "J", +1, SKEW, time_limit)
    sym = out[1] or _entrywise(system.R, "R", -1, SYM, time_limit)
    psd = out[2] or _direct_psd(system, samples, f"base {base.name!r}: {st.psd.status.value}", time_limit)
    return _Structure(skew, sym, psd)


def _direct(r: CheckResult, why: str) -> CheckResult:
    if r.status is not Status.PROVED:
        return r
    return CheckResult(r.claim, r.status, certificate=Certificate(r.claim, "direct", why, parts=(r.proof,)))


def _substitute_structure(
    system: PHSystem, d: Substitution, samples: int, time_limit: float | None
) -> _Structure:
    (base,) = d.parts
    bad = [k for k, v in d.values.items() if not _admissible(v, k, time_limit)]
    if not bad:
        st = structure(base, samples, time_limit)
        if all(r.status is Status.PROVED for r in st.all()):
            how = "instance (values satisfy the parameters' assumptions) of"
            return _Structure(*(_carry(r, base, how) for r in st.all()))
    return _leaf_structure(system, samples, time_limit)


_DERIVED: dict[type, Callable[[PHSystem, Any, int, float | None], _Structure]] = {
    Interconnection: _interconnect_structure,
    Damping: _damper_structure,
    Renaming: _rename_structure,
    CoordinateChange: _coordinates_structure,
    Substitution: _substitute_structure,
}


# ---------------------------------------------------------------------------
# H >= 0, from the parts where the system is a composite

LOWER = "H >= 0"


def lower_bound(
    system: PHSystem, samples: int = DEFAULT_SAMPLES, time_limit: float | None = DEFAULT_TIME_LIMIT
) -> CheckResult:
    """``H >= 0``, computed once per system object; a composite (reproduced by its
    derivation) from its parts: a sum of parts' Hamiltonians (interconnections, networks:
    one proof per type of part), the base's ``H`` (dampers), a renamed copy, an admissible
    instance or coordinate change. Otherwise, or when a part's proof fails, directly."""
    memo = _memo(system, _BOUND_ATTR)  # (samples, time limit) -> result
    cached = memo.get((samples, time_limit))
    if cached is not None:
        return cached
    d = _derivation(system)
    out = None
    if isinstance(d, Interconnection):
        parts = [(p, lower_bound(p, samples, time_limit)) for p in d.parts]
        if all(r.status is Status.PROVED for _, r in parts):
            out = _combine_parts(
                LOWER,
                parts,
                "sum",
                f"H = sum of {len(parts)} parts' Hamiltonians, each >= 0",
                root_result=lambda s: lower_bound(s, samples, time_limit),
            )
    elif (
        isinstance(d, (Damping, Renaming))
        or (isinstance(d, Substitution) and all(_admissible(v, k, time_limit) for k, v in d.values.items()))
        or (
            isinstance(d, CoordinateChange)
            and all(_admissible(d.phi[x], x, time_limit) for x in d.parts[0].states)
        )
    ):
        (base,) = d.parts
        r = lower_bound(base, samples, time_limit)
        if r.status is Status.PROVED:
            how = {
                Damping: "H unchanged by a damper; proof of",
                Renaming: "renamed copy of",
                Substitution: "instance (values satisfy the parameters' assumptions) of",
                CoordinateChange: "H' = H(phi(xi)) with phi into the domain of",
            }[type(d)]
            out = _carry(r, base, how)
    if out is None:
        out = _hamiltonian_bound(system.hamiltonian, system.states, samples, time_limit)
    memo[(samples, time_limit)] = out
    return out


# ---------------------------------------------------------------------------
# public entry points


def _fill(point: Mapping[sp.Symbol, float] | None, symbols: Sequence[sp.Symbol]) -> dict | None:
    if point is None:
        return None
    # a symbol the counterexample does not depend on takes a value of its own domain: 0.0 for a
    # positive state would put the counterexample outside the declared domain
    out = {s: next((v for v in (0.0, 1.0, -1.0) if _sym.admits(s, v)), 0.0) for s in symbols}
    out.update(point)
    return out


_REAL_ATTR = "_phsym_real"


def _matrix_entries(label: str, M: sp.MatrixBase) -> list[tuple[str, sp.Expr]]:
    return [(f"{label}[{i},{j}]", e) for i, j, e in _sym.nonzero_items(M)]


def _real_values(system: PHSystem, time_limit: float | None = DEFAULT_TIME_LIMIT) -> CheckResult:
    """``H``, ``J``, ``R`` and every port's ``g`` are real-valued wherever defined, on the
    domain the symbols' assumptions declare (computed once per system object and time limit).

    The pH argument (``grad H^T J grad H = 0``, ``-grad H^T R grad H <= 0``, ``y^T u`` the
    power) is about real numbers: ``H = sqrt(q)`` with ``q`` real, or ``R`` with an entry
    ``sqrt(k - 1)`` for ``k > 0``, is refuted at a point where it is not real."""
    ports = tuple((p.name, p.g) for p in system.ports.values())
    # keyed by the very expressions it is about: a result is never reused for others
    key = (time_limit, system.hamiltonian, system.J, system.R, ports)
    memo = _memo(system, _REAL_ATTR)
    cached = memo.get(key)
    if cached is not None:
        return cached
    entries = [("H", system.hamiltonian), *_matrix_entries("J", system.J), *_matrix_entries("R", system.R)]
    for name, g in ports:
        entries += _matrix_entries(f"port {name!r}: g", g)
    out = check_real(entries, REAL, deadline=Deadline.after(time_limit))
    memo[key] = out
    return out


def _needs_real(result: CheckResult, real: CheckResult) -> CheckResult:
    """A PROVED ``result`` stands only on real values: with ``real`` not proved it is
    INCONCLUSIVE (``real`` is reported as its own check, REFUTED or INCONCLUSIVE)."""
    if result.status is not Status.PROVED:
        return result
    if real.status is Status.PROVED:
        cert = result.proof
        return CheckResult(
            result.claim,
            Status.PROVED,
            certificate=Certificate(
                cert.claim, cert.method, cert.detail, cert.data, (*cert.parts, real.proof)
            ),
        )
    return CheckResult(
        result.claim,
        Status.INCONCLUSIVE,
        reason=f"proved for real values only, and {real.claim} is {real.status.value}: {real.reason}",
    )


#: Functions that are defined but jump on the real line: ``Piecewise`` (sympy differentiates
#: it branch by branch), ``Heaviside`` and ``sign`` (a jump, ``DiracDelta`` in the gradient),
#: ``floor``, ``ceiling``, ``frac``, ``Mod`` (jumps at the integers), and the branch cuts of
#: ``atan2`` (across the negative x axis), ``acot`` (at 0: atan(1/x)) and ``arg`` (at 0),
#: whose derivatives are smooth where they exist, so nothing in ``dH/dt`` shows the jump.
DISCONTINUOUS = (
    sp.Piecewise, sp.Heaviside, sp.sign, sp.floor, sp.ceiling, sp.frac, sp.Mod, sp.atan2, sp.acot,
    sp.arg, sp.DiracDelta,
)  # fmt: skip


#: Functions continuous wherever they are real (the realness check covers the rest of their
#: argument's range): a ``PROVED`` ``dH/dt`` claim with any other function in ``H``, one of
#: :data:`DISCONTINUOUS` or one whose continuity is not known here (``tan`` and its poles,
#: ``re``, ``im``, ``KroneckerDelta``, ``gamma``, ...), is INCONCLUSIVE. The singular points of
#: ``log`` (0) and ``atanh`` (-1, 1) are treated as zeros of denominators: two logarithms can
#: cancel their ``-oo`` and leave a jump (``log(Max(q, 0) + 2 Max(-q, 0)) - log(Abs(q))`` by
#: ``log 2`` at ``q = 0``, ``Abs(log(q) - log(-q) + I pi)`` by ``2 pi``). Undefined functions
#: (``V(q)``) are the user's, smooth as sympy differentiates them.
CONTINUOUS = (
    sp.exp, sp.log, sp.sin, sp.cos, sp.sinh, sp.cosh, sp.tanh, sp.sech, sp.atan, sp.asinh, sp.acosh,
    sp.atanh, sp.asin, sp.acos, sp.Abs, sp.erf, sp.erfc,
)  # fmt: skip


#: Functions of :data:`CONTINUOUS` continuous on the whole complex plane: the others (``log``,
#: ``sqrt`` = a power, ``atan``, ``tanh``, ...) are continuous on the real line only, their branch
#: cuts and poles lie off it: ``Abs(sqrt(I*q - 1) + I)`` is real but jumps from 0 to 2 where ``q``
#: crosses 0 (``I*q - 1`` crosses the cut of ``sqrt``), so their arguments must be real.
ENTIRE = (sp.exp, sp.sin, sp.cos, sp.sinh, sp.cosh, sp.erf, sp.erfc, sp.Abs)


def _complex_of_states(e: sp.Expr, xs: set[sp.Symbol]) -> bool:
    """``e`` depends on the states and is not shown real by sympy's facts."""
    return bool(e.free_symbols & xs) and e.is_extended_real is not True


def continuity_doubts(H: sp.Expr, states: Sequence[sp.Symbol]) -> list[str]:
    """Why ``H`` may jump along a solution, where ``dH/dt`` does not see it (empty: ``H`` is
    continuous on the declared domain wherever it is real): a function of
    :data:`DISCONTINUOUS` or one outside :data:`CONTINUOUS`, an unevaluated operation
    (``Derivative``, ``Integral``, ...), a branch cut off the real line (an argument of ``log``,
    ``atan``, ``tanh``, ..., or a base of a non-integer power, not shown real), a power whose
    exponent depends on the states and whose base is not shown positive (``0**(q**2)`` is 1 at
    ``q = 0`` and 0 elsewhere), or a denominator of the states (or an argument of ``log``,
    ``1 -+ x`` of ``atanh(x)``) not shown nonzero (sympy's facts or the sign rules):
    ``5 Abs(q - 1)/(q - 1)`` jumps by 10 where ``q`` crosses 1 with a zero gradient on both
    sides, and ``1/(q - 1)`` from ``-oo`` to ``+oo``, which a vector field bounded there carries a
    solution across. A configuration-dependent mass ``2 + sin(q)``, never zero, is not shown
    nonzero by these rules, and leaves the claim INCONCLUSIVE too. ``Max`` or ``Min`` of three
    or more functions of the states is doubted too: ``H`` is continuous, but sympy's gradient
    at a tie of three is not a subgradient (each tied argument weighs ``Heaviside(0) = 1/2``), so
    ``dH/dt`` is not the rate of ``H`` along a solution that stays on the tie (``Abs`` and ``Max``
    or ``Min`` of two are: their gradients at a kink, ``sign(0) = 0`` and ``1/2, 1/2``, are
    subgradients, and where a solution stays on the kink the tied functions have the same
    rate).

    Examples
    --------
    >>> q = sp.Symbol("q", real=True)
    >>> continuity_doubts(q**2 + sp.tanh(q) + 1 / (1 + sp.cos(q) ** 2), [q])
    []
    >>> continuity_doubts(5 * sp.Abs(q - 1) / (q - 1), [q])
    ['the denominator q - 1 is not shown nonzero']
    >>> q1, q2, q3 = sp.symbols("q1 q2 q3", real=True)
    >>> continuity_doubts(sp.Max(q1, q2) + sp.Min(q1, q2, 0), [q1, q2])
    []
    >>> continuity_doubts(sp.Max(q1, q2, q3), [q1, q2, q3])
    ['Max of three or more functions of the states: its gradient at a tie of three is not a subgradient']
    """
    from .prove import prove_positive

    H = sp.sympify(H)
    xs = set(states)
    doubts: set[str] = set()
    denominators: set[sp.Expr] = set()
    for node in sp.preorder_traversal(H):
        if isinstance(node, DISCONTINUOUS):
            doubts.add(f"{type(node).__name__} may jump")
        elif isinstance(node, (sp.Max, sp.Min)):
            # continuous (lattice operations, not sympy Functions), but sympy's gradient at a tie
            # weighs each tied argument by Heaviside(0) = 1/2: a subgradient where two tie, not
            # where three or more of the states do (the weights add up to 3/2), and solutions
            # can stay on such a tie (agents in lockstep): Max(q1, q2, q3) - (q1 + q2 + q3)/2
            # + p**2/2 with J coupling p to all three was PROVED dH/dt <= 0 while H rose
            # (adversarial review, session 15)
            if sum(1 for a in node.args if a.free_symbols & xs) >= 3:
                doubts.add(
                    f"{type(node).__name__} of three or more functions of the states: its gradient at a "
                    "tie of three is not a subgradient"
                )
        elif isinstance(node, AppliedUndef):
            continue
        elif isinstance(node, sp.Function):
            if not isinstance(node, CONTINUOUS):
                doubts.add(f"{type(node).__name__} is not known to be continuous")
            elif not isinstance(node, ENTIRE) and any(_complex_of_states(a, xs) for a in node.args):
                doubts.add(
                    f"the argument of {node} is not shown real (a branch cut or pole off the real line)"
                )
            if isinstance(node, (sp.log, sp.atanh)) and node.args[0].free_symbols & xs:
                # the continuous functions with real singular points: log(Max(q, 0) + 2 Max(-q, 0))
                # - log(Abs(q)) jumps; their zeros as in the matching check (_POLES)
                denominators.update(_POLES[type(node)](node.args[0]))
        elif isinstance(node, (sp.Derivative, sp.Subs, *_UNEVALUATED)):
            doubts.add(f"{type(node).__name__} is not evaluated")
        elif isinstance(node, sp.Pow):
            if node.base.free_symbols & xs and node.exp.is_nonnegative is not True:
                denominators.add(node.base)
            if node.exp.free_symbols & xs and node.base.is_positive is not True:
                doubts.add(f"the power {node} has an exponent of the states and a base not shown positive")
            if node.exp.is_integer is not True and _complex_of_states(node.base, xs):
                doubts.add(f"the base of {node} is not shown real (a branch cut off the real line)")
    for d in sorted(denominators, key=sp.default_sort_key):
        if d.is_nonzero or d.is_positive or d.is_negative:
            continue
        if prove_positive(d) is None and prove_positive(-d) is None:
            doubts.add(f"the denominator {d} is not shown nonzero")
    return sorted(doubts)


#: Functions that are smooth (C^1) wherever they are real and finite, of arguments of the states
#: (poles and branch points are the denominators and realness of :func:`continuity_doubts`); any
#: other function of the states counts as a possible kink for :func:`kinks`.
SMOOTH = (
    sp.Add,
    sp.Mul,
    sp.exp,
    sp.log,
    sp.sin,
    sp.cos,
    sp.tan,
    sp.cot,
    sp.sec,
    sp.csc,
    sp.sinh,
    sp.cosh,
    sp.tanh,
    sp.coth,
    sp.sech,
    sp.csch,
    sp.atan,
    sp.asinh,
    sp.atanh,
    sp.erf,
    sp.erfc,
)


def kinks(H: sp.Expr, states: Sequence[sp.Symbol]) -> list[str]:
    """The possible kinks of ``H`` in the states, by name: every function of the states that is
    not smooth wherever it is real (a whitelist, :data:`SMOOTH`), so ``Abs``, ``Max``, ``Min``
    and any function not listed except an undefined one (``V(q)``: smooth, as
    :func:`continuity_doubts` takes it continuous, the convention for a generic potential);
    non-integer powers of a base not shown positive (``(q**2)**(1/3)``); ``acosh(a)`` unless
    ``a - 1`` is shown positive and ``asin(a)``,
    ``acos(a)`` unless ``1 - a`` and ``1 + a`` are: their slope is infinite at the end of their
    real domain, so that ``acosh(1 + (q1 - q2)**2)``, about ``sqrt(2) |q1 - q2|``, has the kink
    of an ``Abs`` (red team of session 16: PROVED with a ``J`` that jumps there, while a solution
    slid along ``q1 = q2`` with ``H`` rising, as with ``Max(q1, q2)``). Sympy's gradient at a kink
    is a valid one (a combination of the sides' gradients with weights adding up to 1) only for
    the vector field that uses it; a solution that slides along the kink because the dynamics
    jump there moves with another velocity (:func:`_sliding_doubts`).

    Examples
    --------
    >>> q1, q2 = sp.symbols("q1 q2", real=True)
    >>> kinks(sp.Max(q1, q2) + sp.sqrt(q1**2 + 1), [q1, q2])
    ['Max']
    >>> kinks(sp.acosh(1 + (q1 - q2) ** 2) + sp.acosh(2 + q1**2), [q1, q2])
    ['acosh']
    """
    from .prove import prove_positive

    xs = set(states)
    out: set[str] = set()
    for node in sp.preorder_traversal(sp.sympify(H)):
        if node.is_Atom or not node.free_symbols & xs or isinstance(node, (*SMOOTH, AppliedUndef)):
            continue
        if isinstance(node, sp.Pow):
            if node.exp.is_integer is not True and node.base.is_positive is not True:
                out.add(f"the power {node}")
        elif isinstance(node, sp.acosh):
            if prove_positive(node.args[0] - 1) is None:
                out.add("acosh")
        elif isinstance(node, (sp.asin, sp.acos)):
            a = node.args[0]
            if prove_positive(1 - a) is None or prove_positive(1 + a) is None:
                out.add(type(node).__name__)
        else:
            out.add(type(node).__name__)
    return sorted(out)


def _jumps(structure: Sequence[tuple[str, Any]], states: Sequence[sp.Symbol]) -> list[str]:
    """The labels of ``structure`` (label, matrix or expression) with an entry of the states
    that may jump (:func:`continuity_doubts`)."""
    xs = set(states)

    def frozen(e: sp.Expr) -> sp.Expr:
        # a real part free of the states is constant along solutions: sign(c) of a parameter c
        # does not jump (review of session 16: g = (q1 sign(c), 1) was left inconclusive); a part
        # not shown real is kept (sqrt(c) of a real c: sqrt(sqrt(c) x - 1) crosses a branch cut)
        return e.replace(
            lambda n: (
                isinstance(n, sp.Expr)
                and not n.is_Atom
                and bool(n.free_symbols)
                and not n.free_symbols & xs
                and n.is_extended_real is True
            ),
            lambda n: sp.Dummy(real=True),
        )

    out = []
    for label, obj in structure:
        entries = list(sp.Matrix(obj)) if isinstance(obj, (sp.MatrixBase, list, tuple)) else [sp.sympify(obj)]
        if any(continuity_doubts(frozen(e), states) for e in entries if e.free_symbols & xs):
            out.append(label)
    return out


def _needs_continuous_supply(
    result: CheckResult, supply: Sequence[tuple[str, Any]], states: Sequence[sp.Symbol]
) -> CheckResult:
    """A PROVED ``dH/dt <= supply`` stands on the supply being continuous where the dynamics
    jump: a solution that slides along a jump of the dynamics (Filippov's, which the integrators
    follow) moves with a combination ``lam f_A + (1 - lam) f_B`` of the two sides' fields, and
    its rate of a smooth ``H`` is at most ``lam s_A + (1 - lam) s_B``, the sides' supplies, which
    is the supply there only if it does not jump. ``H = (q1**2 + q2**2)/2`` with a port
    ``g = (-1 - 2 sign(q1), sign(q1))`` was PROVED passive, while with ``u = 1`` a solution slides
    along ``q1 = 0`` with ``H`` rising from 0.5 to 2 over 2 s and ``y = g^T grad H = 0`` there
    (red team of session 16). ``supply``: (label, matrix or expression) whose jumps make the
    supply jump (a port's ``g``, or the supply itself where the field may jump too)."""
    if result.status is not Status.PROVED:
        return result
    jumps = _jumps(supply, states)
    if not jumps:
        return result
    return CheckResult(
        result.claim,
        Status.INCONCLUSIVE,
        reason=f"{', '.join(jumps)} may jump: a solution can slide along the jump, where its rate of H is "
        "a combination of the two sides' supplies, not the supply there",
    )


def _needs_smooth_H_for_ports(result: CheckResult, system: PHSystem, psd: CheckResult) -> CheckResult:
    """A PROVED ``dH/dt <= y^T u`` with a kink of ``H`` and a port that acts: the output
    ``y = g^T grad H`` jumps with ``grad H`` at the kink, and so does the field, so a solution
    can slide along the kink with a supply that is a combination of the sides', not ``y^T u``.
    ``H = |q1| + q2**2/2``, ``J = [[0, 1], [-1, 0]]``, ``R = diag(4, 0)``, ``g = (-3, 0)`` was
    PROVED while with ``u = 1`` a solution slid along ``q1 = 0`` with ``H`` rising from 0 to 1.8
    by t = 4 and ``y = -3 sign(q1) = 0`` there (review of session 16). Without a port (or with
    ``g = 0``) the claim stands: on the kink the rate is ``-xi^T R xi <= 0`` for the
    combination ``xi`` of the sides' gradients, if ``R >= 0`` is proved (``psd``): a proof from
    ``grad H^T R grad H >= 0`` alone covers sympy's gradients, not their combinations on a kink
    (``H = sqrt(q1^2 + q2^2) + q3`` with ``R = diag(2, 2, -1)`` was PROVED in a network while a
    solution stayed at the apex with ``H`` rising as ``2 t``: the review of session 16), so with a
    kink of ``H`` and ``R >= 0`` not proved the claim is INCONCLUSIVE, with or without ports (in a
    network another type's field may make it slide). With a proved ``R >= 0`` it stands where
    ``(J - R) grad H`` does not jump (and ``g`` does not: :func:`_needs_continuous_supply`), since
    then no solution slides and on the kink the rate is ``-xi0^T R xi0 + y^T u`` with sympy's
    gradient ``xi0`` there; in a network, where the other types' fields may make a solution
    slide on this type's kink, the rate is ``-xi^T R xi`` of the whole (its coupling continuous,
    each type's ``g`` being so: :func:`_needs_continuous_supply`)."""
    if result.status is not Status.PROVED:
        return result
    k = kinks(system.hamiltonian, system.states)
    if not k:
        return result
    if psd.status is not Status.PROVED:
        return CheckResult(
            result.claim,
            Status.INCONCLUSIVE,
            reason=f"H has a kink ({', '.join(k)}) and R >= 0 is {psd.status.value}: the proof from "
            "grad H^T R grad H >= 0 covers the gradients, not the combinations of the two sides' "
            "gradients with which a solution slides along the kink",
        )
    acting = [n for n, port in system.ports.items() if any(e != 0 for e in sp.Matrix(port.g))]
    if not acting:
        return result
    # no sliding where the field does not jump: (J - R) grad H continuous (a rope's sqrt(z^T z)
    # with J = R = 0 and g = I: z' = u crosses z = 0), g's jumps being the other rules'
    if not _jumps((("(J - R) grad H", (system.J - system.R) * system.grad_H),), system.states):
        return result
    return CheckResult(
        result.claim,
        Status.INCONCLUSIVE,
        reason=f"H has a kink ({', '.join(k)}) and the ports {acting} act: their output g^T grad H jumps "
        "there, and a solution can slide along the kink with a supply that is a combination of the two "
        "sides', not y^T u",
    )


def _sliding_doubts(
    H: sp.Expr, states: Sequence[sp.Symbol], structure: Sequence[tuple[str, Any]]
) -> list[str]:
    """Why a solution may slide along a kink of ``H`` with a velocity other than the vector
    field's there: ``H`` has a kink (:func:`kinks`) and an entry of the dynamics (``J``, ``R``, a
    port's ``g``, or ``f``) may jump (:func:`continuity_doubts`). ``H = Max(q1, q2)`` with
    ``J = [[0, s], [-s, 0]]``, ``s = -sign(q1 - q2)``, was PROVED ``dH/dt <= 0`` while a solution
    slid along ``q1 = q2`` (Filippov's, which the integrators follow) with ``H`` rising as ``t/2``
    (review of session 15): the velocity on the tie is a combination of the two sides' fields,
    and its rate of ``H`` has the cross term ``grad b . (J_A - J_B) grad a``, zero only when the
    dynamics do not jump. (With a smooth ``H`` a jump of ``J`` or ``R`` is harmless: the rate
    is ``-grad H^T R grad H`` on either side and on the combination.)"""
    k = kinks(H, states)
    if not k:
        return []
    jumps = _jumps(structure, states)
    if not jumps:
        return []
    return [
        f"H has a kink ({', '.join(k)}) and {', '.join(jumps)} may jump: a solution can slide along the "
        "kink, where the rate of H is not dH/dt"
    ]


def _needs_continuous_H(
    result: CheckResult,
    H: sp.Expr,
    states: Sequence[sp.Symbol],
    structure: Sequence[tuple[str, Any]] = (),
) -> CheckResult:
    """A PROVED ``dH/dt`` claim stands on ``H`` being continuous along solutions: sympy
    differentiates a ``Piecewise`` branch by branch, so a jump of ``H`` (``x**2`` below 1,
    ``x**2 - 5`` above) is not in ``dH/dt``, and ``H`` can rise while ``dH/dt <= 0`` wherever
    it is defined. Where :func:`continuity_doubts` finds a reason for doubt, the claim is
    INCONCLUSIVE: ``5 Heaviside(q - 1)`` rises by 5 where ``q`` crosses 1 (adversarial review 5:
    PROVED for a ``PHSystem``, whose ``dH/dt <= 0`` follows from the structure without looking
    at the gradient), ``3 acot(q)`` by ``3 pi`` where ``q`` crosses 0 although its derivative
    ``-3/(1 + q**2)`` is smooth, and ``5 Abs(q - 1)/(q - 1)`` by 10 at ``q = 1``."""
    if result.status is not Status.PROVED:
        return result
    doubts = continuity_doubts(H, states) or _sliding_doubts(H, states, structure)
    if not doubts:
        return result
    return CheckResult(
        result.claim,
        Status.INCONCLUSIVE,
        reason=f"H is piecewise or may jump or be singular, or its gradient may not be its rate "
        f"({'; '.join(doubts)}), and this is not ruled out: a jump of H (across a branch boundary, a step, "
        "a branch cut or a zero of a denominator) is not in dH/dt (sympy differentiates each side), nor is "
        "the rate of H along a tie of a Max or Min that is not its gradient's, so dH/dt <= 0 where defined "
        "does not bound H",
    )


def _listed(real: CheckResult) -> tuple[CheckResult, ...]:
    """The realness check as its own entry of a result's checks when it is not proved
    (when proved, its certificate is a part of the inequality's, see :func:`_needs_real`)."""
    return () if real.status is Status.PROVED else (real,)


def verify(
    system: PHSystem,
    *,
    require_lower_bound: bool = False,
    samples: int = DEFAULT_SAMPLES,
    time_limit: float | None = DEFAULT_TIME_LIMIT,
) -> VerificationResult:
    r"""Verify the pH structure of a system and its passivity with respect to all its ports.

    Checks ``J + J^T = 0``, ``R = R^T``, ``R >= 0`` and the dissipation inequality
    ``dH/dt <= sum_p y_p^T u_p`` (for a system without ports: ``dH/dt <= 0``), and that
    ``H``, ``J``, ``R`` and the ports' ``g`` are real-valued wherever defined on the declared
    domain (see :func:`_real_values`: a part of the dissipation inequality's certificate,
    or, when not proved, its own check ``"H, J, R, g real"``). With
    ``require_lower_bound=True`` also ``H >= 0`` (passivity proper rather than
    cyclo-passivity). Floats in the model are read as their exact binary values (``0.1`` is
    3602879701896397/2**55).

    Parameters
    ----------
    system : PHSystem, VectorField, NetworkTemplate or Network
        A :class:`~phsym.VectorField` (it needs a ``hamiltonian``) is verified by
        :func:`verify_dynamics` (``dH/dt <= 0``); a templated
        :class:`~phsym.Network` or a :class:`~phsym.NetworkTemplate` by
        :func:`phsym.network_proof.verify_network` / ``verify_template``, for every graph.
    require_lower_bound : bool
        Also prove ``H >= 0``.
    samples : int
        Number of random points for refutation searches.
    time_limit : float or None
        Seconds per check (each of ``J + J^T = 0``, ``R = R^T``, ``R >= 0``, the dissipation
        inequality, ``H >= 0``, and of each part of a composite); ``None`` is unlimited. A
        check that reaches it is INCONCLUSIVE with the reason "time limit reached in <step>".

    Returns
    -------
    VerificationResult
        ``status`` is the conjunction of the checks; ``dHdt`` is
        ``-grad H^T R grad H + sum_p y_p^T u_p``, which equals ``grad H^T f`` exactly when
        ``J`` is skew.

    Examples
    --------
    >>> from phsym.models.components import mass_spring_damper
    >>> res = verify(mass_spring_damper())
    >>> res.status
    <Status.PROVED: 'proved'>
    >>> res.dHdt
    -c*p**2/m**2 + p*u_force/m
    """
    from .network_proof import verify_network, verify_template
    from .templated import Network, NetworkTemplate
    from .vector_field import VectorField

    if isinstance(system, Network):
        return verify_network(
            system, require_lower_bound=require_lower_bound, samples=samples, time_limit=time_limit
        )
    if isinstance(system, NetworkTemplate):
        return verify_template(
            system, require_lower_bound=require_lower_bound, samples=samples, time_limit=time_limit
        )
    if isinstance(system, VectorField):
        return _verify_vector_field(system, require_lower_bound, samples, time_limit)
    if not isinstance(system, PHSystem):
        raise PHSymTypeError(
            "verify: expected a PHSystem, a VectorField with a hamiltonian, a NetworkTemplate or a "
            f"templated Network, found {type(system).__name__}"
        )
    return _verify_ph(system, require_lower_bound, samples, time_limit)


def _verify_ph(
    system: PHSystem, require_lower_bound: bool, samples: int, time_limit: float | None
) -> VerificationResult:
    """:func:`verify` of a :class:`PHSystem`."""
    st = structure(system, samples, time_limit)
    gH = system.grad_H
    dissip = sp.Add(*[gH[i] * e * gH[j] for i, j, e in _sym.nonzero_items(system.R)])
    supply = sp.Add(*[(system.output(p).T * sp.Matrix(p.inputs))[0, 0] for p in system.ports.values()])
    dHdt = -dissip + supply
    if _derivation(system) is None:
        with contextlib.suppress(TimeLimitError), Deadline.after(time_limit).bounded("expand"):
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
                parts=tuple(r.proof for r in pieces),
            ),
        )
    else:
        # R may be indefinite where grad H never points: test the inequality itself.
        r = check_nonnegative(
            dissip,
            f"{claim} (grad H^T R grad H >= 0)",
            variables=system.states,
            samples=samples,
            deadline=Deadline.after(time_limit),
        )
        if r.status is Status.PROVED and st.skew.status is Status.PROVED:
            passivity = CheckResult(
                claim,
                Status.PROVED,
                certificate=Certificate(
                    claim,
                    "dissipation",
                    "J skew and grad H^T R grad H >= 0",
                    parts=(st.skew.proof, r.proof),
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
    real = _real_values(system, time_limit)
    checks = [
        *pieces,
        _needs_smooth_H_for_ports(
            _needs_continuous_supply(
                _needs_continuous_H(
                    _needs_real(passivity, real),
                    system.hamiltonian,
                    system.states,
                    (
                        ("J", system.J),
                        ("R", system.R),
                        *((f"g of port {n!r}", g.g) for n, g in system.ports.items()),
                    ),
                ),
                [(f"g of port {n!r}", g.g) for n, g in system.ports.items()],
                system.states,
            ),
            system,
            st.psd,
        ),
        *_listed(real),
    ]
    if require_lower_bound:
        checks.append(lower_bound(system, samples, time_limit))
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
        domain=_sym.declared_domain((*system.states, *system.params)),
    )


def _verify_vector_field(
    vf: Any, require_lower_bound: bool, samples: int, time_limit: float | None
) -> VerificationResult:
    """``dH/dt <= 0`` of a :class:`~phsym.VectorField` (it has no inputs) by
    :func:`verify_dynamics`, and ``H >= 0`` when asked; refused without an energy."""
    if vf.hamiltonian is None:
        raise ModelError(
            f"verify: VectorField {vf.name!r} has no hamiltonian, so there is no energy whose rate to check: "
            "give it one (VectorField(..., hamiltonian=H)) or call ph.verify_dynamics(f, states, H, params)"
        )
    res = verify_dynamics(
        vf.field, vf.states, vf.hamiltonian, vf.params, samples=samples, time_limit=time_limit
    )
    checks = res.checks
    if require_lower_bound:
        checks = (*checks, _hamiltonian_bound(_sym.exact(vf.hamiltonian), vf.states, samples, time_limit))
    return VerificationResult(
        subject=vf.name,
        claim=res.claim + (" and H >= 0" if require_lower_bound else ""),
        status=Status.combine([c.status for c in checks]),
        checks=tuple(checks),
        dHdt=res.dHdt,
        domain=res.domain,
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
    time_limit: float | None = DEFAULT_TIME_LIMIT,
) -> VerificationResult:
    r"""Verify ``dH/dt = grad H^T f <= supply`` for an explicit vector field ``f``.

    ``candidates`` are points (symbol -> value) tried first in the search for a
    counterexample; like every other point they are re-checked at 50 digits.
    ``time_limit`` (seconds per check, ``None``: unlimited) bounds the check of the
    inequality, and each check of the match to ``form`` and of its verification; a check
    that reaches it is INCONCLUSIVE with the reason "time limit reached in <step>".

    Sound proofs only: an exact match of ``f`` to a verified pH ``form`` with the same
    ``H`` (then ``dH/dt = -grad H^T R grad H``); or ``supply - dH/dt`` shown nonnegative
    (sign rules on equal forms, or a quadratic form ``w^T Q w`` in monomials of the
    states/inputs with ``Q`` proved PSD). Otherwise a 50-digit-checked counterexample, or
    INCONCLUSIVE with the reason. Each needs ``f``, ``H`` and ``supply`` real-valued where
    defined (a part of the certificate; when not proved, a second check ``"f, H, supply
    real"``, refuted at a point where one is not real, else inconclusive). Floats are read
    as their exact binary values.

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
    claim = "dH/dt <= 0" if S == 0 else f"dH/dt <= {S}"
    F, H, S = _sym.exact(F), _sym.exact(H), _sym.exact(S)
    real = check_real(
        [*_matrix_entries("f", F), ("hamiltonian", H), ("supply", S)],
        "f, H, supply real",
        deadline=Deadline.after(time_limit),
    )
    deadline = Deadline.after(time_limit)  # of the inequality's check, from here
    gH = sp.Matrix([sp.diff(H, s) for s in states])
    dHdt = (gH.T * F)[0, 0]
    with contextlib.suppress(TimeLimitError), deadline.bounded("expand"):
        dHdt = sp.expand(dHdt)
    checks: list[CheckResult] = []
    if form is not None:
        m = verify_match(F, form, samples=samples, time_limit=time_limit)
        v = verify(form, samples=samples, time_limit=time_limit)
        try:
            same_H = _sym.provably_zero(form.hamiltonian - H, Deadline.after(time_limit))
        except TimeLimitError:
            same_H = False
        same_H = same_H and tuple(form.states) == states
        if (
            m.status is Status.PROVED
            and v.status is Status.PROVED
            and real.status is Status.PROVED
            and same_H
            and not form.ports
            and S == 0
        ):
            # a match that cancels a denominator holds where f is defined, and so does the claim
            # (review 14: tan(q) cos(q) - sin(q) in f, undefined at q = pi/2)
            where = " where f is defined" if m.claim.endswith("where f is defined") else ""
            cert = Certificate(
                claim + where,
                "match to verified pH form",
                f"f = (J - R) grad H of {form.name!r}{where}, which is verified",
                parts=(m.proof, v.proof, real.proof),
            )
            return VerificationResult(
                "vector field",
                claim + where,
                Status.PROVED,
                (CheckResult(claim + where, Status.PROVED, certificate=cert),),
                dHdt,
                _sym.declared_domain(allowed),
            )
    try:
        with deadline.bounded("expand"):
            slack = sp.expand(S - dHdt)
    except TimeLimitError as exc:
        r = time_limit_result(claim, exc)
    else:
        r = check_nonnegative(
            slack,
            claim,
            variables=(*states, *inputs),
            samples=samples,
            candidates=candidates,
            deadline=deadline,
        )
    if r.status is Status.INCONCLUSIVE and "time_limit" not in r.evidence and deadline.affordable(slack):
        # function atoms of the states (tanh(q), sin(q), ...) as generators of a quadratic form
        from . import facts  # (local: keeps this fallback self-contained)

        try:
            with deadline.bounded("function-atom quadratic form"):
                atoms = facts.prove_with_atoms(slack, (*states, *inputs))
        except TimeLimitError as exc:
            r = time_limit_result(claim, exc)
        else:
            if atoms is not None:
                cert = Certificate(claim, atoms.method, atoms.detail, atoms.data, atoms.parts)
                r = CheckResult(claim, Status.PROVED, certificate=cert)
    r = _needs_continuous_H(_needs_real(r, real), H, states, (("f", F),))
    if S != 0 and _jumps((("f", F),), states):
        r = _needs_continuous_supply(r, (("the supply", S),), states)
    checks.extend((r, *_listed(real)))
    return VerificationResult(
        "vector field",
        claim,
        Status.combine([c.status for c in checks]),
        tuple(checks),
        dHdt,
        _sym.declared_domain(allowed),
    )


def match(f: Any, system: PHSystem, extra_params: Sequence[sp.Symbol] = ()) -> sp.ImmutableMatrix:
    r"""Exact residual ``f - ((J - R) grad H + sum_p g_p u_p)``, simplified per state.

    Zero (every entry literally 0) iff the pH form reproduces ``f`` exactly; a nonzero
    entry is shown in its simplest form found. ``f`` may use the system's states,
    parameters and port inputs, and the symbols in ``extra_params`` (parameters of the
    vector field that the pH form does not use -- any other symbol is an error).

    Examples
    --------
    >>> import sympy as sp
    >>> from phsym.models.components import mass_spring_damper
    >>> msd = mass_spring_damper()
    >>> q, p = msd.states; m, k, c = msd.params; (u,) = msd.inputs
    >>> match([p/m, -k*q - c*p/m + u], msd).T
    Matrix([[0, 0]])
    >>> match([p/m, -k*q + u], msd).T
    Matrix([[0, c*p/m]])
    """
    return sp.ImmutableMatrix([_simplest(e) for e in _residual(f, system, extra_params)])


def _assumptions(s: sp.Symbol) -> str:
    """A symbol's declared domain, as the network's clash message gives it (``k > 0``)."""
    if s.is_real is not True:
        return f"{s.name} not declared real"
    return ", ".join(_sym.declared_domain([s])) or f"{s.name} real"


def _residual(f: Any, system: PHSystem, extra_params: Sequence[sp.Symbol]) -> sp.ImmutableMatrix:
    """``f - ((J - R) grad H + sum_p g_p u_p)`` unsimplified, after checking ``f``'s symbols."""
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
            # the classic sympy pitfall: Symbol("k", real=True) is not Symbol("k", positive=True)
            known = (*system.states, *system.params, *system.inputs, *extra_params)
            for s in sorted(free, key=lambda v: v.name):
                twin = next((k for k in known if k.name == s.name), None)
                if twin is not None:
                    problems.append(
                        f"f: {s.name!r} is declared with other assumptions than in {system.name!r} (f: "
                        f"{_assumptions(s)}; {system.name!r}: {_assumptions(twin)}), so sympy takes them for "
                        "two symbols: declare it alike in both"
                    )
    if problems:
        raise ModelError(problems, context=f"match against {system.name!r}")
    return _sym.exact(sp.ImmutableMatrix(F - system.dynamics))


def _simplest(e: sp.Expr, deadline: Deadline = NO_DEADLINE) -> sp.Expr:
    """0 if ``e`` simplifies to 0; otherwise a short equal form. A residual that is nonzero
    at a point (50 digits) gets only cheap rewriting: full simplification is spent on
    entries that may be zero. The point is one of ``e`` itself: a rewriting such as
    ``expand`` may be defined where ``e`` is not (``c sign(c)/c`` expands to ``sign(c)``).
    Raises :class:`TimeLimitError` at ``deadline``."""
    with deadline.bounded("expand"):
        ex = sp.expand(e)
    if ex == 0:
        return sp.Integer(0)
    if _sym.nonzero_point(e, np.random.default_rng(6), 2, deadline) is not None:
        with deadline.bounded("factor_terms"):
            return min((e, ex, sp.factor_terms(ex)), key=sp.count_ops)
    if _sym.provably_zero(e, deadline):
        return sp.Integer(0)
    forms = list(_sym.simplify_candidates(e, deadline))
    with deadline.bounded("count_ops"):
        return min(forms, key=sp.count_ops)


def verify_match(
    f: Any,
    system: PHSystem,
    samples: int = 8,
    extra_params: Sequence[sp.Symbol] = (),
    *,
    time_limit: float | None = DEFAULT_TIME_LIMIT,
) -> VerificationResult:
    """Three-outcome check that ``f`` equals the pH dynamics of ``system`` exactly.

    PROVED when every residual entry simplifies to 0; REFUTED with a point where an entry
    is nonzero at 50 digits; INCONCLUSIVE otherwise. Where the simplification cancels a
    denominator that may vanish (``(q**2 - 1)/(q - 1) - (q + 1)``), the equality holds
    where the law is defined: the entry's certificate says so (method "simplification
    where defined") and lists the denominators, and the claim ends "where f is defined".
    Denominators proved nonzero (``m`` with ``m > 0``) are not listed. ``time_limit`` is in
    seconds per entry (``None``: unlimited); an entry that reaches it is INCONCLUSIVE with
    the reason "time limit reached in <step>".

    Examples
    --------
    >>> import sympy as sp
    >>> from phsym.models.components import mass_spring_damper
    >>> msd = mass_spring_damper()
    >>> q, p = msd.states; m, k, c = msd.params; (u,) = msd.inputs
    >>> verify_match([p/m, -k*q - c*p/m + u], msd).status
    <Status.PROVED: 'proved'>
    """
    res = _residual(f, system, extra_params)
    rng = np.random.default_rng(5)
    checks = []
    for i, raw in enumerate(res):
        claim = f"residual[{system.states[i]}] = 0"
        try:
            checks.append(_match_entry(claim, raw, rng, samples, Deadline.after(time_limit)))
        except TimeLimitError as exc:
            checks.append(time_limit_result(claim, exc))
    where = any(
        c.certificate is not None
        and (c.certificate.data.get("denominators") or c.certificate.data.get("partial_functions"))
        for c in checks
    )
    return VerificationResult(
        subject=f"f vs {system.name}",
        claim="f = (J - R) grad H + g u" + (" where f is defined" if where else ""),
        status=Status.combine([c.status for c in checks]),
        checks=tuple(checks),
        domain=_sym.declared_domain(
            _sym.free_symbols([system.hamiltonian, system.J, system.R, *res])
            | set(system.states)
            | set(system.params)
            | set(extra_params)
        ),
    )


#: Functions with poles on the real line, by the expression that vanishes there (in the
#: function's argument): ``tan(a)`` is ``sin(a)/cos(a)``, undefined where ``cos(a) = 0``.
_POLES: dict[type, Callable[[sp.Expr], tuple[sp.Expr, ...]]] = {
    sp.tan: lambda a: (sp.cos(a),),
    sp.sec: lambda a: (sp.cos(a),),
    sp.cot: lambda a: (sp.sin(a),),
    sp.csc: lambda a: (sp.sin(a),),
    sp.tanh: lambda a: (sp.cosh(a),),
    sp.sech: lambda a: (sp.cosh(a),),
    sp.coth: lambda a: (sp.sinh(a),),
    sp.csch: lambda a: (sp.sinh(a),),
    sp.log: lambda a: (a,),
    sp.atanh: lambda a: (1 - a, 1 + a),
    sp.acoth: lambda a: (1 - a, 1 + a),
    sp.asec: lambda a: (a,),
    sp.acsc: lambda a: (a,),
    # poles at the nonpositive integers: where 1/gamma(a) = 0
    sp.gamma: lambda a: (1 / sp.gamma(a),),
    sp.loggamma: lambda a: (1 / sp.gamma(a),),
    sp.digamma: lambda a: (1 / sp.gamma(a),),
    sp.factorial: lambda a: (1 / sp.gamma(a + 1),),
}


#: Functions with a finite value at every real argument (complex ones included: ``asin(2)``):
#: no hidden denominator (``atan`` and ``acot`` only at a real argument: they have poles at
#: ``+-i``; ``Heaviside`` only at a real argument: it has no value at a complex one). A
#: function of the states outside this list and :data:`_POLES` (``zeta``, ``Ei``, ``erfinv``,
#: ``Mod``, ``atan2``, a ``Piecewise`` with no ``True`` branch, ...) may have no value somewhere,
#: so a match through it holds "where f is defined". The user's undefined functions (``V(q)``)
#: are taken as defined, as :func:`continuity_doubts` takes them.
_DEFINED_ON_REALS = (
    sp.exp, sp.sin, sp.cos, sp.sinh, sp.cosh, sp.atan, sp.acot, sp.asinh, sp.asin, sp.acos, sp.acosh,
    sp.erf, sp.erfc, sp.Abs, sp.sign, sp.floor, sp.ceiling, sp.frac, sp.Heaviside, sp.re, sp.im,
    sp.conjugate, sp.sinc, sp.KroneckerDelta, AppliedUndef,
)  # fmt: skip


#: Unevaluated operations of the states: sympy does not evaluate them, nor do their values exist
#: everywhere (``Integral(1/s, (s, x, 1))`` is ``-log(x)``), so a match through one holds "where
#: f is defined" (as :func:`continuity_doubts` doubts them).
_UNEVALUATED = (sp.Integral, sp.Sum, sp.Product, sp.Limit)


def _partial_functions(raw: sp.Expr) -> tuple[sp.Expr, ...]:
    """The applied functions of ``raw``'s symbols not known to have a value at every real
    argument: neither in :data:`_DEFINED_ON_REALS` nor in :data:`_POLES` (whose gaps are
    stated as denominators), a ``Piecewise`` whose last condition is not ``True``
    (``Piecewise((q, q > 0))`` is ``nan`` at ``q = -1``), ``atan``, ``acot``, ``Heaviside``,
    ``Max`` and ``Min`` of an argument not shown real, and an unevaluated integral, sum,
    product or limit of the symbols (:data:`_UNEVALUATED`)."""
    found: list[sp.Expr] = []
    for a in sp.preorder_traversal(raw):
        if not a.free_symbols or a in found:
            continue
        if isinstance(a, _UNEVALUATED):
            partial = True  # Integral(1/s, (s, x, 1)) = -log(x): no value at x <= 0
        elif isinstance(a, (sp.Max, sp.Min, sp.atan, sp.acot, sp.Heaviside)):
            # no value where an argument is not real (Max(0, sqrt(q)) and Heaviside(sqrt(q)) at
            # q = -1); atan, acot: poles at +-i (atan(i q) at q = 1). Max and Min are no sympy
            # Functions.
            args = a.args if isinstance(a, (sp.Max, sp.Min)) else a.args[:1]  # not Heaviside's H0
            partial = any(b.is_extended_real is not True for b in args)
        elif isinstance(a, sp.Piecewise):
            partial = a.args[-1].cond is not sp.true
        else:
            defined = isinstance(a, _DEFINED_ON_REALS) or type(a) in _POLES  # _POLES: as denominators
            partial = isinstance(a, sp.Function) and not defined
        if partial:
            found.append(a)
    return tuple(sorted(found, key=sp.default_sort_key))


def _vanishing_denominators(raw: sp.Expr, deadline: Deadline) -> tuple[sp.Expr, ...]:
    """Denominators of ``raw`` not proved nonzero: where they vanish the law is undefined, so
    an equality found by cancelling them holds only off that set (``(q**2 - 1)/(q - 1) -
    (q + 1)`` is 0 for ``q != 1``). Denominators are the bases of powers with an exponent
    not shown nonnegative, and the hidden ones of the functions with poles (``tan(q)``:
    ``cos(q)``; ``log(q)``: ``q``; ``atanh(q)``: ``1 - q``, ``1 + q``; ``gamma(q)``: ``1/gamma(q)``), as in
    :func:`continuity_doubts` (review 14: ``tan(q) cos(q) - sin(q)`` was proved with no
    "where defined", though ``f`` has no value at ``q = pi/2``)."""
    found: list[sp.Expr] = []
    for a in sp.preorder_traversal(raw):
        if a.is_Pow and a.exp.is_nonnegative is not True:
            found.append(a.base)
        elif isinstance(a, sp.Function) and type(a) in _POLES:
            found.extend(_POLES[type(a)](a.args[0]))
    out: list[sp.Expr] = []
    for b in found:
        if b in out or b.is_nonzero is True or _has(b, "nonzero", deadline):
            continue
        out.append(b)
    return tuple(sorted(out, key=sp.default_sort_key))


def _match_entry(
    claim: str, raw: sp.Expr, rng: np.random.Generator, samples: int, deadline: Deadline
) -> CheckResult:
    e = _simplest(raw, deadline)
    if e == 0:
        dens = _vanishing_denominators(raw, deadline)
        partial = _partial_functions(raw)
        if not dens and not partial:
            cert = Certificate(claim, "simplification", "simplifies to 0")
        else:
            where = []
            if dens:
                where.append("denominators " + ", ".join(f"{d} != 0" for d in dens))
            if partial:
                where.append(
                    "functions not known to have a value at every real argument: "
                    + ", ".join(str(a) for a in partial)
                )
            cert = Certificate(
                claim,
                "simplification where defined",
                f"simplifies to 0 where the law is defined ({'; '.join(where)})",
                data={"denominators": dens, "partial_functions": partial},
            )
        return CheckResult(claim, Status.PROVED, certificate=cert)
    # the counterexample is a point of the residual as given, where f and the pH form are both
    # defined: a simplified form may have values where they have none (review 14: the residual
    # x (c sign(c) - c)/c, 0 for every c > 0 and undefined at c = 0, was REFUTED at c = 0 by its
    # expanded form x sign(c) - x)
    point = _sym.nonzero_point(raw, rng, samples, deadline)
    if point is not None:
        with deadline.bounded("evalf"):
            val = _sym.eval_hp(raw, point)
        return CheckResult(
            claim,
            Status.REFUTED,
            counterexample=point,
            reason=f"residual {e} = {sp.N(val, 6)} there",
            evidence={"residual": e},
        )
    return CheckResult(
        claim, Status.INCONCLUSIVE, reason=f"residual {e} not simplified to 0, nonzero nowhere sampled"
    )
