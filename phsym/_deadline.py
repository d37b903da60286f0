"""Per-check time limits: a :class:`Deadline` passed explicitly down every proof step, and a
guard that bounds a single sympy call.

Nothing here is public API except through the ``time_limit`` keyword of
:func:`phsym.verify`, :func:`phsym.verify_dynamics` and :func:`phsym.verify_match`, and the
``deadline`` keyword of the ``prove_*``/``check_*``/``refute_*`` functions of
:mod:`phsym.prove`.

How a single call is bounded
----------------------------
A deadline checked between steps is not enough: one ``sympy.factor`` of
``p**2 - 2*p**2*exp(-10000*p**2)*exp(-10000*q**2)`` (a polynomial of degree 10000 in
``exp(p**2)``, ``exp(q**2)``) ran for more than 400 s. Three ways to stop it were weighed:

- ``SIGALRM`` (``setitimer(ITIMER_REAL)``) whose handler raises a private exception inside
  :meth:`Deadline.bounded`. Costs a few microseconds per step; sympy's polynomial, simplification
  and assumption code is pure Python, so the exception arrives within milliseconds of the
  deadline (measured: a ``factor`` bounded at 0.5 s returns after 0.50-0.52 s). Only possible
  in the main thread of the main interpreter, on systems with ``setitimer``.
- A worker process per step: a spawned worker must import sympy (about 1 s, more than most
  steps take), and forking a process that runs Dask or other threads is unsafe. Rejected.
- Off the main thread nothing can interrupt a running call. There the guard falls back to
  :meth:`Deadline.affordable`: rewrites known to blow up (factor, cancel, trigsimp, simplify)
  are skipped for an expression with many nodes or with a large integer in an exponent or in
  the argument of ``exp``/``sin``/``cosh``/... (``exp(-10000*q**2)`` becomes a power 10000 of
  ``exp(q**2)`` in sympy's polynomial code), plus the checks between steps. A skipped rewrite
  only means a proof that is not found (never a wrong verdict).

The alarm's exception derives from ``BaseException`` so that sympy's ``except Exception``
clauses do not swallow it, and the timer repeats every 50 ms after the deadline in case some
code does. The previous ``SIGALRM`` handler and timer are restored on exit (guards nest: an
outer timer that is due first runs the outer handler). An interrupted sympy call leaves no
wrong cache entry behind: ``cacheit`` stores a result only when the call returns, and the
assumptions system stores only deduced (true) facts.
"""

from __future__ import annotations

import math
import numbers
import signal
import sys
import threading
import time
from collections.abc import Callable
from dataclasses import dataclass
from types import TracebackType
from typing import Any, Literal

import sympy as sp
from sympy.functions.elementary.hyperbolic import HyperbolicFunction
from sympy.functions.elementary.trigonometric import TrigonometricFunction

DEFAULT_TIME_LIMIT = 10.0  # seconds per check (verify, verify_dynamics, verify_match)

_RETRY = 0.05  # s: the alarm repeats after the deadline until the guarded call has stopped
_MAX_NODES = 1500  # off the main thread: skip expensive rewrites of larger expressions
_MAX_DEGREE = 64  # ... or of expressions with a larger integer in an exponent / exp argument
# ... and no Sturm sequence (root counting) of a polynomial of a higher degree or with longer
# coefficients: its cost grows steeply with both (degree 32 with 117-bit coefficients: seconds)
_MAX_STURM_DEGREE = 24
_MAX_STURM_BITS = 128


class TimeLimitError(TimeoutError):
    """A proof step was stopped at its check's deadline; the check is then INCONCLUSIVE.

    Attributes
    ----------
    step : str
        The step that was stopped, e.g. ``"factor"``.
    """

    def __init__(self, step: str) -> None:
        super().__init__(f"time limit reached in {step}")
        self.step = step


class _Alarm(BaseException):
    """Raised by the SIGALRM handler of :class:`_Guard` (never escapes the guard)."""


@dataclass(frozen=True)
class Deadline:
    """The end of a check's time budget, as a :func:`time.monotonic` value (``None``: no limit).

    Examples
    --------
    >>> Deadline.after(None).expired()
    False
    >>> Deadline.after(0).expired()
    True
    """

    end: float | None = None

    @classmethod
    def after(cls, seconds: float | None) -> Deadline:
        """A deadline ``seconds`` from now; ``None`` is unlimited."""
        if seconds is None:
            return cls(None)
        if isinstance(seconds, bool) or not isinstance(seconds, numbers.Real) or not seconds >= 0:
            raise ValueError(f"time_limit: expected seconds >= 0 or None, found {seconds!r}")
        if math.isinf(seconds):
            return cls(None)
        return cls(time.monotonic() + float(seconds))

    def remaining(self) -> float:
        """Seconds left (``inf`` without a limit, 0 once expired)."""
        if self.end is None:
            return math.inf
        return max(0.0, self.end - time.monotonic())

    def expired(self) -> bool:
        return self.end is not None and time.monotonic() >= self.end

    def check(self, step: str) -> None:
        """Raise :class:`TimeLimitError` if the deadline has passed (a check between steps)."""
        if self.expired():
            raise TimeLimitError(step)

    def bounded(self, step: str) -> _Guard:
        """Context manager: raise :class:`TimeLimitError` ``(step)`` at the deadline, also in the
        middle of a single sympy call when an alarm is available (main thread, ``setitimer``)."""
        return _Guard(self, step)

    def affordable(self, expr: sp.Basic) -> bool:
        """May an expensive rewrite (factor, cancel, trigsimp, simplify) of ``expr`` be started?

        Always, without a limit or where alarms interrupt calls; otherwise only for an
        expression that is small and has no large integer in an exponent or function argument.
        """
        if self.end is None or _alarms_available():
            return True
        return _cheap(expr)

    def affordable_sturm(self, degree: float, bits: int = 0) -> bool:
        """May the real roots of a polynomial of ``degree`` with coefficients of up to ``bits``
        bits be counted (a Sturm sequence, which no alarm may interrupt off the main thread)?

        Always, without a limit or where alarms interrupt calls; otherwise only for a small
        degree and short coefficients (a degree-302 polynomial of a few nodes, which
        :meth:`affordable` admits, ran for minutes past a 3 s limit in a thread).
        """
        if self.end is None or _alarms_available():
            return True
        return degree <= _MAX_STURM_DEGREE and bits <= _MAX_STURM_BITS


NO_DEADLINE = Deadline(None)


def _alarms_available() -> bool:
    return hasattr(signal, "setitimer") and threading.current_thread() is threading.main_thread()


def _cheap(expr: sp.Basic) -> bool:
    nodes = 0
    for node in sp.preorder_traversal(expr):
        nodes += 1
        if nodes > _MAX_NODES:
            return False
        if node.is_Pow and node.exp.is_Rational:
            if abs(node.exp.p) > _MAX_DEGREE or node.exp.q > _MAX_DEGREE:
                return False
        elif isinstance(node, (sp.exp, TrigonometricFunction, HyperbolicFunction)):
            for a in node.args[0].atoms(sp.Rational):
                if abs(a.p) > _MAX_DEGREE or a.q > _MAX_DEGREE:
                    return False
    return True


class _Guard:
    """See :meth:`Deadline.bounded`. Re-entrant use of one guard object is not supported."""

    def __init__(self, deadline: Deadline, step: str) -> None:
        self.deadline = deadline
        self.step = step
        self._armed = False
        self._active = False
        self._prev_handler: Any = None
        self._prev_due: float | None = None
        self._prev_interval = 0.0
        self._prev_on_exit = False
        self._prev_hook: Callable[[Any], object] = sys.unraisablehook

    def _unraisable(self, unraisable: Any) -> None:
        """An alarm that lands in a finalizer or a GC callback is swallowed there (and the
        timer repeats): keep it out of ``sys.unraisablehook``; pass everything else on."""
        if isinstance(getattr(unraisable, "exc_value", None), _Alarm):
            return
        self._prev_hook(unraisable)

    def __enter__(self) -> _Guard:
        self.deadline.check(self.step)
        if self.deadline.end is None or not _alarms_available():
            return self
        self._prev_handler = signal.signal(signal.SIGALRM, self._handler)
        delay, interval = signal.setitimer(signal.ITIMER_REAL, 0)
        now = time.monotonic()
        self._prev_due = now + delay if delay > 0 else None
        self._prev_interval = interval
        self._prev_hook = sys.unraisablehook
        sys.unraisablehook = self._unraisable
        self._armed = True
        self._active = True
        self._arm(now)
        return self

    def _arm(self, now: float) -> None:
        due = self.deadline.end
        if due is None:  # armed only with a limit
            return
        if self._prev_due is not None:
            due = min(due, self._prev_due)
        signal.setitimer(signal.ITIMER_REAL, max(due - now, 1e-4), _RETRY)

    def _handler(self, signum: int, frame: object) -> None:
        if not self._active:
            return
        now = time.monotonic()
        if self._prev_due is not None and now >= self._prev_due:
            # the enclosing timer is due: run the enclosing handler now (it may raise), or, if
            # it is not a Python function (SIG_DFL, SIG_IGN), let it fire right after the exit
            run_now = callable(self._prev_handler)
            self._prev_on_exit = self._prev_on_exit or not run_now
            self._prev_due = now + self._prev_interval if self._prev_interval > 0 else None
            self._arm(now)
            if run_now:
                self._prev_handler(signum, frame)
        end = self.deadline.end
        if end is not None and now >= end:
            raise _Alarm
        self._arm(now)

    def __exit__(
        self, exc_type: type[BaseException] | None, exc: BaseException | None, tb: TracebackType | None
    ) -> Literal[False]:
        if self._armed:
            self._active = False
            self._armed = False
            signal.setitimer(signal.ITIMER_REAL, 0)
            prev = self._prev_handler
            signal.signal(signal.SIGALRM, prev if prev is not None else signal.SIG_DFL)
            sys.unraisablehook = self._prev_hook
            now = time.monotonic()
            due = now if self._prev_on_exit else self._prev_due
            if due is not None:
                signal.setitimer(signal.ITIMER_REAL, max(due - now, 1e-6), self._prev_interval)
        if exc_type is not None and issubclass(exc_type, _Alarm):
            raise TimeLimitError(self.step) from None
        return False
