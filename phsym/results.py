"""Outcomes of verification: three statuses, certificates, counterexamples."""

from __future__ import annotations

import enum
from collections.abc import Mapping
from dataclasses import dataclass, field
from types import MappingProxyType
from typing import Any

import sympy as sp

__all__ = ["Certificate", "CheckResult", "Status", "VerificationResult"]


class Status(enum.Enum):
    """The three outcomes of every check.

    ``PROVED`` comes with a :class:`Certificate`, ``REFUTED`` with a counterexample that
    was re-checked at 50 significant digits, ``INCONCLUSIVE`` with the reason.
    """

    PROVED = "proved"
    REFUTED = "refuted"
    INCONCLUSIVE = "inconclusive"

    @property
    def message(self) -> str:
        return {
            Status.PROVED: "proved symbolically; see the certificate",
            Status.REFUTED: "refuted; see the counterexample (re-checked at 50 digits)",
            Status.INCONCLUSIVE: (
                "neither proved nor refuted; see the reason (add assumptions to the symbols, "
                "substitute parameters, or pass a pH form to compare with)"
            ),
        }[self]

    @staticmethod
    def combine(statuses: list[Status]) -> Status:
        """Conjunction: REFUTED if any is refuted, else INCONCLUSIVE if any is, else PROVED."""
        if any(s is Status.REFUTED for s in statuses):
            return Status.REFUTED
        if any(s is Status.INCONCLUSIVE for s in statuses):
            return Status.INCONCLUSIVE
        return Status.PROVED


@dataclass(frozen=True)
class Certificate:
    """Why a claim holds: a method, its data, and the certificates it relies on.

    Attributes
    ----------
    claim : str
        What is proved, e.g. ``"R >= 0"``.
    method : str
        How, e.g. ``"diagonal"``, ``"LDL^T"``, ``"block-diagonal"``, ``"congruence"``,
        ``"cited"``.
    detail : str
        A one-line human explanation.
    data : mapping
        Method-specific evidence (e.g. ``{"L": Matrix, "D": Matrix}`` for LDL^T).
    parts : tuple of Certificate
        Sub-proofs this certificate relies on.
    """

    claim: str
    method: str
    detail: str = ""
    data: Mapping[str, Any] = field(default_factory=dict, compare=False, hash=False)
    parts: tuple[Certificate, ...] = ()

    def __post_init__(self) -> None:
        # a read-only copy: the evidence of a proof cannot be edited after the fact (nor through
        # the mapping it was made from)
        object.__setattr__(self, "data", MappingProxyType(dict(self.data)))
        object.__setattr__(self, "parts", tuple(self.parts))

    def __reduce__(self) -> tuple[Any, tuple[Any, ...]]:
        # a mapping proxy does not pickle: rebuild from a plain dict (read-only again)
        return (type(self), (self.claim, self.method, self.detail, dict(self.data), self.parts))

    def lines(self, indent: int = 0) -> list[str]:
        pad = "  " * indent
        head = f"{pad}{self.claim}: {self.method}"
        if self.detail:
            head += f" ({self.detail})"
        out = [head]
        for p in self.parts:
            out.extend(p.lines(indent + 1))
        return out

    def __str__(self) -> str:
        return "\n".join(self.lines())

    def methods(self) -> set[str]:
        """All methods used in this certificate tree."""
        out = {self.method}
        for p in self.parts:
            out |= p.methods()
        return out


@dataclass(frozen=True)
class CheckResult:
    """The outcome of one check (one claim)."""

    claim: str
    status: Status
    certificate: Certificate | None = None
    counterexample: Mapping[sp.Symbol, float] | None = None
    reason: str | None = None
    evidence: Mapping[str, Any] = field(default_factory=dict, compare=False, hash=False)

    def __post_init__(self) -> None:
        object.__setattr__(self, "evidence", MappingProxyType(dict(self.evidence)))  # read-only copy
        if self.status is Status.PROVED and self.certificate is None:
            raise ValueError(f"check {self.claim!r}: PROVED needs a certificate")
        if self.status is Status.REFUTED and self.counterexample is None:
            raise ValueError(f"check {self.claim!r}: REFUTED needs a counterexample")
        if self.status is Status.INCONCLUSIVE and not self.reason:
            raise ValueError(f"check {self.claim!r}: INCONCLUSIVE needs a reason")

    def __reduce__(self) -> tuple[Any, tuple[Any, ...]]:
        # a mapping proxy does not pickle: rebuild from a plain dict (read-only again)
        fields = (self.claim, self.status, self.certificate, self.counterexample, self.reason)
        return (type(self), (*fields, dict(self.evidence)))

    @property
    def proof(self) -> Certificate:
        """The certificate of a PROVED check, to cite in another proof.

        Raises :class:`ValueError` for a check that is not PROVED (citing it would be unsound).

        Examples
        --------
        >>> ok = CheckResult("x >= 0", Status.PROVED, certificate=Certificate("x >= 0", "direct", "x = y^2"))
        >>> ok.proof.method
        'direct'
        >>> CheckResult("x >= 0", Status.INCONCLUSIVE, reason="no rule").proof
        Traceback (most recent call last):
        ...
        ValueError: check 'x >= 0' is inconclusive, not proved: it has no certificate to cite
        """
        if self.status is not Status.PROVED or self.certificate is None:
            raise ValueError(
                f"check {self.claim!r} is {self.status.value}, not proved: it has no certificate to cite"
            )
        return self.certificate

    def summary(self) -> str:
        s = f"{self.status.value.upper():12s} {self.claim}"
        if self.status is Status.PROVED and self.certificate is not None:
            s += f" [{self.certificate.method}]"
        elif self.status is Status.REFUTED and self.counterexample is not None:
            s += f" at {_fmt_point(self.counterexample)}"
        elif self.reason:
            s += f": {self.reason}"
        return s


@dataclass(frozen=True)
class VerificationResult:
    """The outcome of :func:`phsym.verify`, :func:`phsym.verify_dynamics` or
    :func:`phsym.verify_match`.

    Attributes
    ----------
    subject : str
        What was verified (a system name or a description).
    claim : str
        The overall claim, e.g. ``"dH/dt <= y^T u"``.
    status : Status
        The conjunction of the checks' statuses.
    checks : tuple of CheckResult
        The individual checks.
    dHdt : sympy.Expr or None
        dH/dt along the dynamics (port inputs as symbols), where it applies.
    domain : tuple of str
        The domain the symbols' sympy assumptions declare (``("m > 0", "q > 0")``; empty when
        every symbol is a plain real): the proofs use these assumptions, so a PROVED claim is
        proved there, and a counterexample lies there. Printed under the headline.
    """

    subject: str
    claim: str
    status: Status
    checks: tuple[CheckResult, ...]
    dHdt: sp.Expr | None = None
    domain: tuple[str, ...] = ()

    @property
    def certificate(self) -> Certificate | None:
        """For PROVED: the certificate of the overall claim, citing each check's certificate."""
        if self.status is not Status.PROVED:
            return None
        for c in self.checks:
            if c.claim == self.claim and c.certificate is not None:
                return c.certificate  # the overall claim's own proof cites the others
        parts = tuple(c.certificate for c in self.checks if c.certificate is not None)
        return Certificate(self.claim, "conjunction", f"{len(parts)} checks", parts=parts)

    @property
    def proof(self) -> Certificate:
        """The certificate of a PROVED result, to cite in another proof (raises
        :class:`ValueError` for any other status)."""
        cert = self.certificate
        if cert is None:
            raise ValueError(
                f"{self.subject!r}: {self.claim!r} is {self.status.value}, not proved: "
                "it has no certificate to cite"
            )
        return cert

    @property
    def counterexample(self) -> Mapping[sp.Symbol, float] | None:
        """For REFUTED: the point (symbol -> float) of the first refuted check."""
        for c in self.checks:
            if c.status is Status.REFUTED:
                return c.counterexample
        return None

    @property
    def reason(self) -> str | None:
        """For INCONCLUSIVE (or REFUTED): why, from the first check that is not proved."""
        if self.status is Status.PROVED:
            return None
        for c in self.checks:
            if c.status is self.status:
                return c.reason or f"{c.claim} refuted at {_fmt_point(c.counterexample or {})}"
        return None

    def check(self, claim_prefix: str) -> CheckResult:
        """The check whose claim starts with ``claim_prefix``."""
        for c in self.checks:
            if c.claim.startswith(claim_prefix):
                return c
        raise KeyError(f"no check starting with {claim_prefix!r}; checks: {[c.claim for c in self.checks]}")

    def __str__(self) -> str:
        head = f"{self.subject}: {self.claim} -- {self.status.value.upper()}"
        own = next((c for c in self.checks if c.claim == self.claim), None)
        if own is not None and own.status is not self.status:
            # the status is the conjunction: say which checks set it when the claim's own check
            # differs (review 12: "dH/dt <= 0 -- REFUTED" headed a PROVED "dH/dt <= 0", the
            # refuted check being R >= 0)
            by = [c.claim for c in self.checks if c.status is self.status]
            head += f" (by {'; '.join(by)}; the check {self.claim!r} itself is {own.status.value.upper()})"
        lines = [head]
        if self.domain:
            # the claims hold on it (review 15: "q > 0" made R >= 0, and nothing said so)
            lines.append(f"  on the declared domain: {'; '.join(self.domain)} (the symbols' assumptions)")
        lines.extend("  " + c.summary() for c in self.checks)
        return "\n".join(lines)


def _fmt_point(point: Mapping[sp.Symbol, float]) -> str:
    items = sorted(point.items(), key=lambda kv: kv[0].name)
    return "{" + ", ".join(f"{k.name}={v:.6g}" for k, v in items) + "}"
