"""Information patterns: which signals a control law may use."""

from __future__ import annotations

from collections.abc import Hashable, Iterable, Mapping
from typing import TypeVar

import sympy as sp

from . import _sym
from .errors import ModelError

__all__ = ["check_information_pattern", "information_violations"]

_Agent = TypeVar("_Agent", bound=Hashable)  # agent keys: the same type in laws and signals


def information_violations(
    laws: Mapping[_Agent, sp.MatrixBase],
    signals: Mapping[_Agent, Iterable[sp.Symbol]],
    params: Iterable[sp.Symbol],
    velocities: Iterable[sp.Symbol] = (),
) -> list[str]:
    """One message per agent whose law uses a symbol outside its signals and the parameters.

    Symbols in ``velocities`` are named as velocities (velocity-free laws must not use them):
    they are never allowed, even when also listed among an agent's signals or the parameters
    (a velocity is not measured, and it is a signal, not a constant).

    Examples
    --------
    >>> import sympy as sp
    >>> x, v, k = sp.symbols("x v k", real=True)
    >>> information_violations({1: sp.Matrix([-k * x - v])}, {1: {x}}, {k}, velocities={v})
    ['law of agent 1 uses v (a velocity), which it does not measure']
    >>> information_violations({1: sp.Matrix([-k * x - v])}, {1: {x}}, {k, v}, velocities={v})
    ['law of agent 1 uses v (a velocity), which it does not measure']
    """
    pset = set(params)
    vel = set(velocities)
    out = []
    for agent, law in laws.items():
        allowed = (set(signals.get(agent, ())) | pset) - vel
        extra = sp.Matrix(law).free_symbols - allowed
        if extra:
            named = [f"{s.name} (a velocity)" if s in vel else s.name for s in _sym.sort_symbols(extra)]
            out.append(f"law of agent {agent} uses {', '.join(named)}, which it does not measure")
    return out


def check_information_pattern(laws, signals, params, velocities=()) -> None:
    """Raise :class:`~phsym.ModelError` listing every violation of the information pattern."""
    problems = information_violations(laws, signals, params, velocities)
    if problems:
        raise ModelError(problems, context="information pattern")
