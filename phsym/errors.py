"""Exceptions and warnings raised by phsym.

Every exception also inherits from the matching builtin (``ValueError`` or
``TypeError``) so that generic handlers keep working. Exceptions that collect
several problems carry them in :attr:`PHSymError.problems`.
"""

from __future__ import annotations

from collections.abc import Iterable

__all__ = [
    "GraphError",
    "ModelError",
    "PHSymError",
    "PHSymTypeError",
    "PHSymWarning",
    "PortError",
]


class PHSymError(Exception):
    """Base class of all phsym errors.

    Parameters
    ----------
    problems : iterable of str
        One message per problem found. The exception message lists them all.
    context : str, optional
        What was being checked, e.g. ``"PHSystem 'msd'"``.
    """

    def __init__(self, problems: str | Iterable[str], context: str | None = None) -> None:
        if isinstance(problems, str):
            problems = (problems,)
        self.problems: tuple[str, ...] = tuple(problems)
        self.context = context
        if len(self.problems) == 1 and context is None:
            msg = self.problems[0]
        else:
            head = f"{context}: " if context else ""
            count = len(self.problems)
            noun = "problem" if count == 1 else "problems"
            msg = f"{head}{count} {noun}:\n" + "\n".join(f"  - {p}" for p in self.problems)
        super().__init__(msg)


class ModelError(PHSymError, ValueError):
    """A declared or composed system is invalid (shape, structure, symbols, names)."""


class PortError(PHSymError, ValueError):
    """A port is unknown, of the wrong dimension, or connected more than once."""


class GraphError(PHSymError, ValueError):
    """An incidence matrix or graph is malformed."""


class PHSymTypeError(PHSymError, TypeError):
    """An argument has the wrong type (e.g. a string where a sympy expression is needed)."""


class PHSymWarning(UserWarning):
    """Something is allowed but probably not what was meant (e.g. a disconnected graph)."""
