"""Explicit vector fields (not necessarily pH), for export and simulation of closed loops that
the verifier found not to be pH -- e.g. the true closed loop of a control law."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import sympy as sp

from . import _sym
from ._memo import derived
from ._states import continuity_problems
from .errors import ModelError, PHSymTypeError

__all__ = ["VectorField"]


@dataclass(frozen=True, eq=False)
class VectorField:
    """``xdot = f(x, p)`` with an optional energy ``H(x, p)`` monitored along solutions.

    Exported by :func:`phsym.to_casadi` and :func:`phsym.generate_c` like a
    :class:`~phsym.PHSystem`, without port inputs; the discrete-gradient integrator needs a pH
    structure and is refused.

    Examples
    --------
    >>> import sympy as sp
    >>> x, v = sp.symbols("x v", real=True); c = sp.Symbol("c", positive=True)
    >>> VectorField("osc", (x, v), [v, -x - c * v], hamiltonian=(x**2 + v**2) / 2, params=(c,)).n
    2
    """

    name: str
    states: tuple[sp.Symbol, ...]
    field: Any
    hamiltonian: Any = None
    params: tuple[sp.Symbol, ...] = ()

    def __post_init__(self) -> None:
        if not isinstance(self.name, str) or not self.name:
            raise PHSymTypeError(f"VectorField name must be a non-empty string, found {self.name!r}")
        problems: list[str] = []
        states = tuple(self.states)
        params = tuple(self.params)
        for label, syms in (("states", states), ("params", params)):
            bad = [s for s in syms if not isinstance(s, sp.Symbol) or s.is_real is not True]
            if bad:
                problems.append(f"{label}: {bad} must be real sympy Symbols")
        problems.extend(continuity_problems(states, "states"))
        problems.extend(_sym.declaration_problems(states, params))
        f = self.field
        if isinstance(f, (list, tuple)) and f and not isinstance(f[0], (list, tuple)):
            f = [[e] for e in f]
        F = _sym.as_matrix(f, "field", problems)
        if F is not None and F.shape != (len(states), 1):
            problems.append(f"field: expected ({len(states)}, 1), found {F.shape}")
        H = None if self.hamiltonian is None else _sym.as_expr(self.hamiltonian, "hamiltonian", problems)
        allowed = set(states) | set(params)
        for label, obj in (("field", F), ("hamiltonian", H)):
            if obj is not None and obj.free_symbols - allowed:
                problems.append(f"{label}: symbols {_sym.names(obj.free_symbols - allowed)} are free")
        if problems:
            raise ModelError(problems, context=f"VectorField {self.name!r}")
        object.__setattr__(self, "states", states)
        object.__setattr__(self, "params", params)
        object.__setattr__(self, "field", F)
        object.__setattr__(self, "hamiltonian", H)

    @property
    def n(self) -> int:
        return len(self.states)

    @property
    def inputs(self) -> tuple[sp.Symbol, ...]:
        return ()

    @property
    def ports(self) -> dict:
        return {}

    @property
    def grad_H(self) -> sp.ImmutableMatrix:
        """Gradient of the energy (zero without one), kept for the very ``hamiltonian`` and
        ``states`` it was computed from (:func:`phsym._memo.derived`)."""
        return derived(self, "_phsym_grad_H", (self.hamiltonian, self.states), self._grad_H_now)

    def _grad_H_now(self) -> sp.ImmutableMatrix:
        H = sp.Integer(0) if self.hamiltonian is None else self.hamiltonian
        return sp.ImmutableMatrix([sp.diff(H, s) for s in self.states])
