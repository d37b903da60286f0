"""States move continuously: the assumptions a state symbol may carry."""

from __future__ import annotations

from collections.abc import Iterable

import sympy as sp

#: The assumptions of a real state that describe an interval (or, ``nonzero``, two): a flow
#: moves through every point of it. Anything else (integer, rational, prime, even, odd, ...)
#: restricts a state to a set the flow leaves at once, and proofs that use it (sympy knows
#: ``binomial(n, 2) >= 0`` for an integer ``n``) say nothing about the points in between.
CONTINUOUS_ASSUMPTIONS = ("real", "positive", "negative", "nonnegative", "nonpositive", "nonzero")


def _extra_facts(s: sp.Symbol) -> list[str]:
    """The facts of ``s`` that its sign assumptions do not imply, as the user declared them."""
    facts = s.assumptions0
    implied = sp.Dummy(**{k: v for k, v in facts.items() if k in CONTINUOUS_ASSUMPTIONS}).assumptions0
    extra = {k: v for k, v in facts.items() if implied.get(k) != v}
    if s.is_zero is True:
        extra["zero"] = True
    if not extra:
        return []
    declared = getattr(s, "_assumptions_orig", None) or extra
    shown = {k: v for k, v in declared.items() if k in extra or k == "zero"} or extra
    return [k if v else f"{k}=False" for k, v in sorted(shown.items())]


def continuity_problems(states: Iterable[object], label: str) -> list[str]:
    """One message per real state symbol whose assumptions are not those of a continuum.

    Examples
    --------
    >>> import sympy as sp
    >>> n, x = sp.Symbol("n", integer=True), sp.Symbol("x", positive=True)
    >>> continuity_problems((n, x), "states")  # doctest: +ELLIPSIS
    ['states: n is declared integer, but a state moves continuously: declare it real (...
    """
    out = []
    for s in states:
        if not isinstance(s, sp.Symbol) or s.is_real is not True:
            continue  # reported by the callers' own checks
        facts = _extra_facts(s)
        if facts:
            out.append(
                f"{label}: {s.name} is declared {', '.join(facts)}, but a state moves continuously: "
                "declare it real (optionally positive, negative, nonnegative, nonpositive or nonzero); "
                "parameters may be integer"
            )
    return out
