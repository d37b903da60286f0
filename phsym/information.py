"""Information patterns: which signals a control law may use."""

from __future__ import annotations

from collections.abc import Hashable, Iterable, Mapping
from typing import TypeVar

import sympy as sp
from sympy.core.function import AppliedUndef

from .errors import ModelError

__all__ = ["check_information_pattern", "information_violations"]

_Agent = TypeVar("_Agent", bound=Hashable)  # agent keys: the same type in laws and signals


def _quantities(law: sp.MatrixBase, declared: Iterable[sp.Basic]) -> set[sp.Basic]:
    """What ``law`` depends on: its free symbols, and every applied undefined function
    (``v(t)``) and unevaluated derivative (``Derivative(x(t), t)``) in it. A declared
    quantity that is not a symbol (a signal ``x(t)``) counts as a whole, not as its symbols."""
    whole = {s: sp.Dummy() for s in declared if not isinstance(s, sp.Symbol)}
    back = {d: s for s, d in whole.items()}
    e = sp.Matrix(law).xreplace(whole)
    found = e.free_symbols | e.atoms(AppliedUndef) | e.atoms(sp.Derivative)
    return {back.get(s, s.xreplace(back)) for s in found}


def _describe(s: sp.Basic, vel: set, allowed: set) -> str:
    if s in vel:
        return f"{s} (a velocity)"
    if isinstance(s, sp.Derivative):
        return f"{s} (a derivative: a rate, not a measured value)"
    if isinstance(s, AppliedUndef):
        return f"{s} (an undefined function)"
    twins = [a for a in allowed | vel if isinstance(a, sp.Symbol) and a.name == str(s)]
    if twins:  # Symbol('v') is not Symbol('v', real=True)
        return f"{s} (not the declared {s}: a symbol of that name with other assumptions)"
    return str(s)


def information_violations(
    laws: Mapping[_Agent, sp.MatrixBase],
    signals: Mapping[_Agent, Iterable[sp.Basic]],
    params: Iterable[sp.Basic],
    velocities: Iterable[sp.Basic] = (),
) -> list[str]:
    """One message per agent whose law uses a quantity outside its signals and the parameters.

    Symbols in ``velocities`` are named as velocities (velocity-free laws must not use them):
    they are never allowed, even when also listed among an agent's signals or the parameters
    (a velocity is not measured, and it is a signal, not a constant). Signals and velocities
    may also be applied functions (``v(t)``) or derivatives; an undefined function or an
    unevaluated derivative in a law that is not a declared signal is a violation (it hides
    what it is computed from), and so is a symbol that only shares a declared one's name.

    Examples
    --------
    >>> import sympy as sp
    >>> x, v, k = sp.symbols("x v k", real=True)
    >>> information_violations({1: sp.Matrix([-k * x - v])}, {1: {x}}, {k}, velocities={v})
    ['law of agent 1 uses v (a velocity), which it does not measure']
    >>> information_violations({1: sp.Matrix([-k * x - v])}, {1: {x}}, {k, v}, velocities={v})
    ['law of agent 1 uses v (a velocity), which it does not measure']
    >>> t = sp.Symbol("t", real=True)
    >>> X = sp.Function("X")(t)
    >>> information_violations({1: sp.Matrix([-k * X.diff(t)])}, {1: {X, t}}, {k})  # doctest: +ELLIPSIS
    ['law of agent 1 uses Derivative(X(t), t) (a derivative: a rate, not a measured value), which ...']
    """
    pset = set(params)
    vel = set(velocities)
    out = []
    for agent, law in laws.items():
        sig = set(signals.get(agent, ()))
        allowed = (sig | pset) - vel
        extra = _quantities(law, sig | pset | vel) - allowed
        if extra:
            named = [_describe(s, vel, allowed) for s in sorted(extra, key=str)]
            out.append(f"law of agent {agent} uses {', '.join(named)}, which it does not measure")
    return out


def check_information_pattern(laws, signals, params, velocities=()) -> None:
    """Raise :class:`~phsym.ModelError` listing every violation of the information pattern."""
    problems = information_violations(laws, signals, params, velocities)
    if problems:
        raise ModelError(problems, context="information pattern")
