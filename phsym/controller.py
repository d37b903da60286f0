"""What one agent runs: a control law as a function of declared measurements and of the
controller's own states, plus those states' equations -- and its export as standalone C99.

A :class:`Controller` is checked when it is built: its law and its state equations may use only
its declared measurements, its own states and its parameters (the information pattern of
:func:`phsym.information_violations`); anything else (a velocity, a non-neighbour's position) is
refused with the offending symbol named. :func:`generate_controller_c` writes, per controller,
``<prefix>_<name>_init(state*)`` and ``<prefix>_<name>_step(state*, const measurement*, real dt,
output*)``: no heap, no globals, no stdio, only ``<math.h>``; ``real`` is ``double``, or
``float`` with ``-DPHSYM_REAL_FLOAT`` (then the ``f`` math functions and ``F`` literals, as
printed by sympy's C99 printer for ``float32``). The controller states are discretised by a
strategy object (:class:`ExactLinear`, :class:`ImplicitEuler`, :class:`DiscreteGradient`).
"""

from __future__ import annotations

import math
import re
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field, fields
from pathlib import Path
from types import MappingProxyType
from typing import Any

import numpy as np
import sympy as sp
from sympy.codegen.ast import float32, float64, real
from sympy.codegen.cfunctions import expm1
from sympy.printing.c import C99CodePrinter

from . import _sym
from .casadi_export import ExportError
from .cnames import c_comment as _comment
from .cnames import identifier_problem
from .errors import ModelError, PHSymTypeError
from .information import information_violations

__all__ = [
    "ARM_LINUX_TARGET",
    "ARM_TARGET",
    "STATUS_CODES",
    "CompiledController",
    "Controller",
    "DiscreteGradient",
    "Discretisation",
    "ElfInfo",
    "ExactLinear",
    "GeneratedController",
    "ImplicitEuler",
    "cross_compile",
    "discrete_update",
    "elf_info",
    "generate_controller_c",
    "zig_cc",
]

STATUS_CODES: dict[str, int] = {
    "OK": 0,
    "NULL_POINTER": 1,
    "BAD_DT": 2,
    "BAD_MEASUREMENT": 3,
    "NOT_FINITE": 4,
}
"""The status codes ``step`` returns (``<PREFIX>_<NAME>``). On any code but ``OK`` the state is
left unchanged; on ``NOT_FINITE`` the outputs are written but the state is not advanced."""

_OWN_NAMES = frozenset({"real"})  # the typedef every generated header declares


def _name_problem(name: object, what: str, reserved: frozenset[str] = _OWN_NAMES) -> str | None:
    """The problem with ``name`` as a name of the generated C (the rule of
    :func:`phsym.cnames.identifier_problem`, at most 63 characters), as a sentence naming ``what``."""
    problem = identifier_problem(name, max_length=63, reserved=reserved)
    return None if problem is None else f"{what} {name!r} {problem}"


def _check_name(name: object, what: str) -> str:
    problem = _name_problem(name, what)
    if problem:
        raise ModelError(problem)
    return name  # type: ignore[return-value]


def _tuple(xs) -> tuple:
    return tuple(xs)


@dataclass(frozen=True)
class Controller:
    """A control law with its own states, as one agent runs it.

    Parameters
    ----------
    name : str
        A C identifier (the generated functions are ``<prefix>_<name>_init`` / ``_step``).
    measurements : tuple of Symbol
        What the agent measures of itself, in the order of ``measurement.own[]``.
    neighbour_measurements : tuple of tuple of Symbol
        Per neighbour slot, what the agent measures about that neighbour (``measurement.nb[k][]``);
        every slot has the same length.
    states : tuple of Symbol
        The controller's own states (``state.x[]``).
    neighbour_states : tuple of tuple of Symbol
        Per neighbour slot, the controller states kept for that neighbour (``state.nb[k][]``).
    law : Matrix
        The outputs (``output.u[]``), a column in the measurements, states and ``params``.
    dynamics : Mapping Symbol -> Expr
        The rate of every state (own and per neighbour).
    params : tuple of Symbol
        Parameters (given numbers when C is generated).
    initial : Mapping Symbol -> Expr
        Initial value of a state, in the measurements and parameters (set at the first ``step``);
        states not listed start at 0.
    outputs : tuple of str
        Names of the outputs (for the header); default ``u0, u1, ...``.
    velocities : frozenset of Symbol
        Symbols that are velocities, named as such when a law uses one.

    Examples
    --------
    >>> import sympy as sp
    >>> q, xc, v, a, k = sp.symbols("q x_c v a k", real=True)
    >>> c = Controller("pd", (q,), states=(xc,), law=sp.Matrix([-k * (xc + a * q)]),
    ...                dynamics={xc: -a * (xc + a * q)}, params=(a, k))
    >>> c.n_outputs, c.all_states
    (1, (x_c,))
    >>> Controller("bad", (q,), law=sp.Matrix([-k * q - v]), params=(k,), velocities={v})
    Traceback (most recent call last):
    ...
    phsym.errors.ModelError: controller 'bad': 1 problem:
      - law of agent bad uses v (a velocity), which it does not measure
    """

    name: str
    measurements: tuple[sp.Symbol, ...]
    neighbour_measurements: tuple[tuple[sp.Symbol, ...], ...] = ()
    states: tuple[sp.Symbol, ...] = ()
    neighbour_states: tuple[tuple[sp.Symbol, ...], ...] = ()
    law: sp.ImmutableMatrix = field(default_factory=lambda: sp.ImmutableMatrix([]))
    dynamics: Mapping[sp.Symbol, sp.Expr] = field(default_factory=dict)
    params: tuple[sp.Symbol, ...] = ()
    initial: Mapping[sp.Symbol, sp.Expr] = field(default_factory=dict)
    outputs: tuple[str, ...] = ()
    velocities: frozenset = frozenset()

    def __post_init__(self) -> None:
        set_ = object.__setattr__
        set_(self, "measurements", _tuple(self.measurements))
        set_(self, "neighbour_measurements", tuple(_tuple(s) for s in self.neighbour_measurements))
        set_(self, "states", _tuple(self.states))
        set_(self, "neighbour_states", tuple(_tuple(s) for s in self.neighbour_states))
        set_(self, "law", sp.ImmutableMatrix(self.law))
        # read-only views of private copies: the information pattern checked here stays checked
        set_(self, "dynamics", MappingProxyType({s: sp.sympify(e) for s, e in dict(self.dynamics).items()}))
        set_(self, "params", _tuple(self.params))
        set_(self, "initial", MappingProxyType({s: sp.sympify(e) for s, e in dict(self.initial).items()}))
        set_(self, "velocities", frozenset(self.velocities))
        if not self.outputs:
            set_(self, "outputs", tuple(f"u{k}" for k in range(self.law.rows)))
        set_(self, "outputs", _tuple(self.outputs))
        problems = self._problems()
        if problems:
            raise ModelError(problems, context=f"controller {self.name!r}")

    def __reduce__(self) -> tuple[Any, tuple[dict[str, Any]]]:
        """Pickled as its constructor arguments (read-only mappings as plain dicts)."""
        state = {f.name: getattr(self, f.name) for f in fields(self)}
        state.update(dynamics=dict(self.dynamics), initial=dict(self.initial))
        return (_controller_from_fields, (state,))

    def _problems(self) -> list[str]:
        out: list[str] = []
        out += filter(None, [_name_problem(self.name, "controller name")])
        out += filter(None, [_name_problem(o, f"outputs[{k}] =") for k, o in enumerate(self.outputs)])
        if len(self.outputs) != self.law.rows:
            out.append(
                f"outputs: expected {self.law.rows} names (one per law row), found {len(self.outputs)}"
            )
        if self.law.cols > 1:
            out.append(f"law: expected a column ({self.law.rows}, 1), found {self.law.shape}")
        if self.law.rows == 0:
            out.append("law: no outputs")
        for what, slots in (("neighbour_measurements", self.neighbour_measurements),
                            ("neighbour_states", self.neighbour_states)):  # fmt: skip
            if len({len(s) for s in slots}) > 1:
                out.append(f"{what}: every neighbour slot must have the same length, found "
                           f"{[len(s) for s in slots]}")  # fmt: skip
        if self.neighbour_states and len(self.neighbour_states) != len(self.neighbour_measurements):
            out.append(f"neighbour_states: {len(self.neighbour_states)} slots but "
                       f"{len(self.neighbour_measurements)} neighbour measurement slots")  # fmt: skip
        seen: dict[sp.Symbol, str] = {}
        for role, syms in (("measurement", self.all_measurements), ("state", self.all_states),
                           ("parameter", self.params)):  # fmt: skip
            for s in syms:
                if not isinstance(s, sp.Symbol):
                    out.append(f"{role} {s!r} is not a sympy Symbol")
                elif s in seen:
                    out.append(f"{s.name} is declared twice (as a {seen[s]} and as a {role})")
                else:
                    seen[s] = role
        for s in _sym.sort_symbols(v for v in self.velocities if v in seen):
            out.append(
                f"{s.name} is declared a velocity and a {seen[s]}: a velocity is a signal the agent "
                f"does not measure, so it cannot also be a {seen[s]}"
            )
        states = set(self.all_states)
        missing = [s.name for s in self.all_states if s not in self.dynamics]
        if missing:
            out.append(f"dynamics: no rate for the states {missing}")
        extra = [s for s in self.dynamics if s not in states]
        if extra:
            out.append(f"dynamics: {[str(s) for s in extra]} are not states")
        bad_init = [s for s in self.initial if s not in states]
        if bad_init:
            out.append(f"initial: {[str(s) for s in bad_init]} are not states")
        known = set(self.all_measurements) | set(self.params)
        for s, e in self.initial.items():
            free = e.free_symbols - known
            if free:
                out.append(f"initial value of {s.name} uses {sorted(map(str, free))}: only measurements "
                           "and parameters are known at the first step")  # fmt: skip
        signals = set(self.all_measurements) | states
        rows = [*self.law, *(self.dynamics.get(s, 0) for s in self.all_states)]
        out += information_violations(
            {self.name: sp.Matrix(rows)}, {self.name: signals}, self.params, self.velocities
        )
        return out

    @property
    def all_measurements(self) -> tuple[sp.Symbol, ...]:
        """Own measurements, then each neighbour slot's."""
        return self.measurements + tuple(s for slot in self.neighbour_measurements for s in slot)

    @property
    def all_states(self) -> tuple[sp.Symbol, ...]:
        """Own states, then each neighbour slot's."""
        return self.states + tuple(s for slot in self.neighbour_states for s in slot)

    @property
    def n_outputs(self) -> int:
        """Number of outputs (rows of the law)."""
        return self.law.rows

    @property
    def n_neighbours(self) -> int:
        """Number of neighbour slots this controller uses."""
        return len(self.neighbour_measurements)

    def rate_matrix(self) -> sp.ImmutableMatrix:
        """The state equations as a column in the order of :attr:`all_states`."""
        return sp.ImmutableMatrix([self.dynamics[s] for s in self.all_states])

    def evaluate(self, values: Mapping[sp.Symbol, float], measurement, state) -> tuple[list, list]:
        """The outputs and the state rates at numbers (``measurement``, ``state`` flat, in the
        order of :attr:`all_measurements` and :attr:`all_states`), parameters from ``values``."""
        sub = dict(values)
        sub.update(zip(self.all_measurements, measurement, strict=True))
        sub.update(zip(self.all_states, state, strict=True))
        u = [float(sp.N(e.xreplace(sub), 20)) for e in self.law]
        f = [float(sp.N(e.xreplace(sub), 20)) for e in self.rate_matrix()]
        return u, f


def _controller_from_fields(state: Mapping[str, Any]) -> Controller:
    """Unpickling: rebuild through the constructor (checked again)."""
    return Controller(**state)


# ---------------------------------------------------------------------------- discretisation


@dataclass(frozen=True)
class Discretisation:
    """How the controller states are advanced over a sampling period ``dt`` with the
    measurements held (zero-order hold). The state equations must be affine in the states,
    x' = A x + b(measurements); the update is returned as an explicit expression in x_k."""

    name = "base"

    def update(self, A: sp.Matrix, x: sp.Matrix, b: sp.Matrix, dt: sp.Symbol) -> sp.Matrix:
        raise NotImplementedError


@dataclass(frozen=True)
class ImplicitEuler(Discretisation):
    """x_{k+1} = x_k + dt (A x_{k+1} + b): unconditionally stable for a Hurwitz A."""

    name = "implicit Euler"

    def update(self, A, x, b, dt):
        n = A.rows
        return (sp.eye(n) - dt * A).LUsolve(x + dt * b)


@dataclass(frozen=True)
class DiscreteGradient(Discretisation):
    """x_{k+1} = x_k + dt (A (x_k + x_{k+1}) / 2 + b): the midpoint rule, which is the discrete
    gradient of a quadratic storage. For A = (J - R) Q with the storage x^T Q x / 2, the storage
    changes over a step by exactly -dt xm^T Q R Q xm + dt (Q xm)^T b (xm the midpoint): the
    controller's own dissipation inequality holds in discrete time."""

    name = "discrete gradient (midpoint)"

    def update(self, A, x, b, dt):
        n = A.rows
        return (sp.eye(n) - dt * A / 2).LUsolve((sp.eye(n) + dt * A / 2) * x + dt * b)


@dataclass(frozen=True)
class ExactLinear(Discretisation):
    """The exact solution over ``dt`` with the measurements held: x_{k+1} = e^{A dt} x_k +
    A^{-1}(e^{A dt} - I) b (dt b where A_ii = 0). Needs a diagonal A. ``e^{a dt} - 1`` is
    computed as ``expm1(a dt)`` (C99), accurate for slow rates ``|a| dt << 1`` too."""

    name = "exact (zero-order hold)"

    def update(self, A, x, b, dt):
        off = [(i, j) for i in range(A.rows) for j in range(A.cols) if i != j and A[i, j] != 0]
        if off:
            raise ModelError(f"ExactLinear needs a diagonal A, found A[{off[0][0]},{off[0][1]}] = "
                             f"{A[off[0]]}: use ImplicitEuler or DiscreteGradient")  # fmt: skip
        rows = []
        for i in range(A.rows):
            a = A[i, i]
            held = x[i] + dt * b[i]
            # e^{a dt} - 1 as expm1: as exp(a dt) - 1 it cancels for a small rate (a = 1e-6,
            # dt = 1e-3 lost the input's whole contribution in float, 7e-5 of it in double at
            # a = 1e-9)
            e1 = expm1(a * dt)
            exact = x[i] + e1 * x[i] + e1 / a * b[i] if a != 0 else held
            if a == 0 or a.is_zero is False:
                rows.append(exact)
            else:
                # a rate that a parameter value can make 0 (a real gain k = 0): the limit
                # dt b there, not (exp(0) - 1)/0 = NaN
                rows.append(sp.Piecewise((held, sp.Eq(a, 0)), (exact, True)))
        return sp.Matrix(rows)


def discrete_update(controller: Controller, method: Discretisation, dt: sp.Symbol) -> sp.Matrix:
    """The state at the next sample as a function of the state, the held measurements and ``dt``.

    Raises :class:`ModelError` naming the state whose rate is not affine in the states.
    """
    x = sp.Matrix(controller.all_states)
    f = controller.rate_matrix()
    if not x:
        return sp.Matrix([])
    A = f.jacobian(x)
    b = sp.expand(f - A * x)
    # A and b in the states are not affine even where the second derivative vanishes: a
    # piecewise linear rate (Piecewise((-x, x > 0), (-2 x, True))) has A(x_k), which no
    # update of x' = A x + b computes
    states = set(x)
    bad = [
        controller.all_states[i].name
        for i in range(A.rows)
        if (A[i, :].free_symbols | b[i].free_symbols) & states
        or any(sp.simplify(e) != 0 for e in A[i, :].jacobian(x))
    ]
    if bad:
        raise ModelError(f"the rates of {bad} are not affine in the controller states: "
                         f"{method.name} needs x' = A x + b(measurements)")  # fmt: skip
    if A.free_symbols & set(controller.all_measurements):
        raise ModelError("the state matrix A depends on the measurements: the update would not be explicit")
    return sp.Matrix(method.update(A, x, b, dt))


# ---------------------------------------------------------------------------- C


@dataclass(frozen=True)
class GeneratedController:
    """The files :func:`generate_controller_c` wrote.

    Attributes
    ----------
    directory, header, source : Path
    main : Path
        A test driver (``<prefix>_main.c``, uses stdio; not for the target): reads records
        ``<controller index> <dt> <own...> <nb[0]...> ... <nb[MAX-1]...>`` from stdin and prints
        ``<status> <u...>`` per record (``%.17g``).
    prefix : str
    controllers : tuple of str
        The controller names (functions ``<prefix>_<name>_init`` and ``_step``).
    max_neighbours, n_own, n_per_neighbour, n_states, n_neighbour_states, n_outputs : int
        The layout sizes (also ``#define``\\ d in the header).
    """

    directory: Path
    header: Path
    source: Path
    main: Path
    prefix: str
    controllers: tuple[str, ...]
    max_neighbours: int
    n_own: int
    n_per_neighbour: int
    n_states: int
    n_neighbour_states: int
    n_outputs: int
    neighbour_slots: Mapping[str, int] = field(default_factory=dict)
    """The number of neighbour slots each controller uses, by name (what ``step`` reads of
    ``measurement.nb``)."""


_MISSING = object()


def _norm(name: str) -> str:
    """A name without case and underscores: ``Kp``, ``k_p`` and ``kp`` are near misses of one another."""
    return name.lower().replace("_", "")


def _numeric(values: Mapping[sp.Symbol | str, object], params: Sequence[sp.Symbol]) -> dict:
    """A number for every parameter, looked up by symbol, else by name (as :func:`phsym.simulate`
    takes them), checked against the parameter's assumptions."""

    def lookup(p: sp.Symbol) -> object:
        return values[p] if p in values else values.get(p.name, _MISSING)

    missing = [p.name for p in params if lookup(p) is _MISSING]
    if missing:
        raise ModelError(f"values: no number for the parameters {missing}")
    twice = [p.name for p in params if p in values and p.name in values]
    if twice:  # as ph.simulate and ph.substitute refuse it: which one was meant is not known
        raise ModelError(f"values: the parameters {twice} are given twice (by symbol and by name)")
    out, problems = {}, []
    for p in params:
        raw = lookup(p)
        try:
            v = None if isinstance(raw, (bool, np.bool_)) else sp.N(sp.sympify(raw), 17)
        except (sp.SympifyError, TypeError, ValueError, AttributeError):
            v = None
        if v is None or not v.is_real or not v.is_finite:
            problems.append(f"values: {p.name} = {raw!r} is not a finite real number")
            continue
        # the law was written (and a closed loop proved) under the parameter's assumptions: a
        # gain declared positive is not baked into the C as -1
        flag = _sym.domain_violation(p, float(v))
        if flag is not None:
            problems.append(f"values: {p.name} = {raw!r} violates its assumption {flag}")
            continue
        out[p] = sp.Float(v, 17)
    if problems:
        raise ModelError(problems)
    return out


class _Printer(C99CodePrinter):
    """sympy's C99 printer; ``pi`` and ``E`` as 17-digit numbers (M_PI is not C99)."""

    def _print_Pi(self, expr):
        return self._print(sp.Float(math.pi, 17))

    def _print_Exp1(self, expr):
        return self._print(sp.Float(math.e, 17))

    def _print_Integer(self, expr):
        """An integer beyond ``int`` as the floating literal of its nearest double: from 2**63 on
        it is no C integer constant at all (``2**70 q`` failed to build), and it is converted
        to ``real`` anyway. One beyond the range of ``double`` is refused, naming it; one beyond
        that of ``float`` is ``HUGE_VALF`` in the float build (the overflow float arithmetic gives;
        a literal there failed to build, a cast from double is undefined)."""
        n = int(expr)
        if abs(n) < 2**31:
            return super()._print_Integer(expr)
        try:
            v = float(n)
        except OverflowError:
            raise ModelError(f"the constant {n} does not fit a C double") from None
        return self._print_Float(sp.Float(v))

    def _print_Rational(self, expr):
        """A fraction of a numerator or denominator beyond ``int`` as its nearest double, as
        :meth:`_print_Integer` prints an integer (sympy printed ``p.0/q.0``: ``10**40/3`` failed
        the float build, ``10**400/3`` and ``1/10**400`` the double one); one whose value is
        beyond ``double`` is refused, naming it."""
        if abs(expr.p) < 2**31 and abs(expr.q) < 2**31:
            return super()._print_Rational(expr)
        v = float(expr)  # correctly rounded (sympy rounds p/q to 53 bits)
        if not math.isfinite(v):
            raise ModelError(f"the constant {expr} does not fit a C double")
        return self._print_Float(sp.Float(v))

    def _print_Float(self, expr):
        """A floating literal of the build's type. In the float build, a value beyond ``float``
        is ``HUGE_VALF`` (the overflow float arithmetic gives; a literal there failed to build,
        a cast from double is undefined) and one that rounds to zero in ``float`` is ``0.0F`` (the
        literal failed to build: 'floating constant truncated to zero'); a value beyond
        ``double`` (a parameter of 1e400) is refused, naming it."""
        v = float(expr)
        if not math.isfinite(v):
            raise ModelError(f"the constant {expr} does not fit a C double")
        if self.type_aliases.get(real) == float32:
            with np.errstate(over="ignore", under="ignore"):
                f = float(np.float32(v))
            if math.isinf(f):
                return "HUGE_VALF" if v > 0 else "(-HUGE_VALF)"
            if f == 0.0:
                return "0.0F"
        return super()._print_Float(expr)

    def _print_Mod(self, expr):
        """sympy's ``Mod(p, q)`` is floored (the sign of ``q``: ``Mod(-1, 3) = 2``), C's ``fmod``
        truncated (the sign of ``p``: ``fmod(-1, 3) = -1``), and sympy prints one as the other:
        an angle wrapped with ``Mod(phi + pi, 2 pi) - pi`` came out wrong for ``phi < -pi``. The
        remainder is moved to the sign of ``q`` where the two differ."""
        num, den = expr.args
        r = f"{self._ns}fmod{self._get_func_suffix(real)}({self._print(num)}, {self._print(den)})"
        q = self._print(den)
        return f"(({r} != 0 && ({r} < 0) != ({q} < 0)) ? {r} + ({q}) : {r})"

    def _print_Pow(self, expr):
        """``x**(1/3)`` is the principal cube root (not real for ``x < 0``, as sympy evaluates the
        law), but sympy prints it as C's real ``cbrt``: printed as ``pow``, which is NaN there
        (the step then reports NOT_FINITE, as for ``sqrt`` of a negative number), unless ``x`` is
        known nonnegative."""
        if expr.exp == sp.Rational(1, 3) and expr.base.is_nonnegative is not True:
            suffix = self._get_func_suffix(real)
            return f"{self._ns}pow{suffix}({self._print(expr.base)}, {self._print(expr.exp)})"
        return super()._print_Pow(expr)


def _tanh(expr: sp.Expr) -> sp.Expr:
    """sinh(a) / cosh(a) -> tanh(a) (one call instead of two, and no overflow for large a)."""

    def rule(m: sp.Mul) -> sp.Expr:
        args = list(m.args)
        for f in [a for a in args if isinstance(a, sp.sinh)]:
            inv = sp.Pow(sp.cosh(f.args[0]), -1)
            if inv in args:
                args.remove(f)
                args.remove(inv)
                args.append(sp.tanh(f.args[0]))
        return sp.Mul(*args)

    return expr.replace(lambda t: t.is_Mul, rule)


def _printers() -> tuple[C99CodePrinter, C99CodePrinter]:
    return (
        _Printer({"type_aliases": {real: float64}}),
        _Printer({"type_aliases": {real: float32}}),
    )


def _assignments(
    lhs: Sequence[str], exprs: Sequence[sp.Expr], indent: str = "    ", who: str = "controller"
) -> list[str]:
    """Common subexpressions and assignments, printed twice (double, float) under PHSYM_REAL_FLOAT.

    Raises :class:`~phsym.ExportError` naming ``who`` and the expression when sympy's C printer
    has no C for it (``Integral``, ``LambertW``, ...)."""
    tmp = sp.numbered_symbols("t_")
    reps, red = sp.cse([_tanh(e) for e in exprs], symbols=tmp, optimizations="basic")
    pd, pf = _printers()

    def c_of(printer: C99CodePrinter, e: sp.Expr, what: str) -> str:
        try:
            return printer.doprint(e)
        except NotImplementedError as exc:  # sympy's PrintMethodNotImplementedError
            raise ExportError(
                f"{who}: {what} = {e} has no C99 form ({exc}); write it with the functions of "
                "C99's math.h, or evaluate it"
            ) from exc

    lines = ["#ifdef PHSYM_REAL_FLOAT"]
    for printer in (pf, pd):
        for s, e in reps:
            lines.append(f"{indent}const real {s.name} = {c_of(printer, e, 'a subexpression')};")
        for name, e in zip(lhs, red, strict=True):
            lines.append(f"{indent}{name} = {c_of(printer, e, name)};")
        if printer is pf:
            lines.append("#else")
    lines.append("#endif")
    return lines


def generate_controller_c(
    controllers: Controller | Sequence[Controller],
    directory: str | Path,
    values: Mapping[sp.Symbol | str, object],
    *,
    prefix: str = "phsym_ctrl",
    method: Discretisation | None = None,
    max_neighbours: int | None = None,
    description: str = "",
) -> GeneratedController:
    """Write ``<prefix>.h`` and ``<prefix>.c``: for every controller, ``init`` and ``step``.

    Parameters
    ----------
    controllers : Controller or sequence of Controller
        Controllers sharing one layout (same own measurement, state and output counts; neighbour
        slots of the same width), e.g. one per robot of a formation.
    directory : path
        Created if missing; the two files are (re)written.
    values : mapping Symbol or name -> number
        A number for every parameter of every controller (baked into the C as literals), keyed
        by the parameter's symbol or its name.
    prefix : str
        A C identifier; names every type, macro and function.
    method : Discretisation
        How the controller states are advanced (default :class:`ImplicitEuler`).
    max_neighbours : int, optional
        ``<PREFIX>_MAX_NEIGHBOURS`` (default: the most slots any controller uses).
    description : str
        A line for the header comment (escaped).

    Returns
    -------
    GeneratedController

    Examples
    --------
    >>> import tempfile, sympy as sp
    >>> q, xc, a, k = sp.symbols("q x_c a k", real=True)
    >>> c = Controller("pd", (q,), states=(xc,), law=sp.Matrix([-k * (xc + a * q)]),
    ...                dynamics={xc: -a * (xc + a * q)}, params=(a, k))
    >>> g = generate_controller_c(c, tempfile.mkdtemp(), {a: 2, k: 1})
    >>> "int phsym_ctrl_pd_step(phsym_ctrl_state *s" in g.source.read_text()
    True
    """
    ctrls = (controllers,) if isinstance(controllers, Controller) else tuple(controllers)
    if not ctrls or not all(isinstance(c, Controller) for c in ctrls):
        raise PHSymTypeError("controllers: expected a Controller or a non-empty sequence of them")
    method = ImplicitEuler() if method is None else method
    if not isinstance(method, Discretisation):
        raise PHSymTypeError(f"method: expected a Discretisation strategy, found {type(method).__name__}")
    _check_name(prefix, "prefix")
    names = [c.name for c in ctrls]
    dup = sorted({n for n in names if names.count(n) > 1})
    problems = [f"controller name {n!r} is used twice" for n in dup]

    def common(what: str, get) -> int:
        sizes = {c.name: get(c) for c in ctrls}
        if len(set(sizes.values())) > 1:
            problems.append(f"{what} differs between controllers: {sizes}")
        return max(sizes.values())

    n_own = common("number of own measurements", lambda c: len(c.measurements))
    n_pn = common(
        "measurements per neighbour",
        lambda c: len(c.neighbour_measurements[0]) if c.neighbour_measurements else 0,
    )
    n_x = common("number of own states", lambda c: len(c.states))
    n_xn = common("states per neighbour", lambda c: len(c.neighbour_states[0]) if c.neighbour_states else 0)
    n_u = common("number of outputs", lambda c: c.n_outputs)
    common("output names", lambda c: c.outputs)
    most = max(c.n_neighbours for c in ctrls)
    if max_neighbours is None:
        max_neighbours = max(most, 1)
    elif not isinstance(max_neighbours, int) or max_neighbours < max(most, 1):
        problems.append(f"max_neighbours = {max_neighbours!r}: the controllers use up to {most} slots")
    if problems:
        raise ModelError(problems, context="generate_controller_c")
    d = Path(directory)
    d.mkdir(parents=True, exist_ok=True)
    P = prefix.upper()
    bodies = []
    # the sampling period: a Dummy, so that a parameter of the law named dt (a time constant,
    # baked in as a number) is not taken for it
    dt = sp.Dummy("dt", positive=True)
    known = {q for c in ctrls for q in c.params}
    pnames = {q.name for q in known}
    # a misspelt override ({**defaults, "Kp": 5}) would bake the default kp in silently; other
    # names are allowed (one mapping of the plant's and the controllers' values, as the paper's:
    # a close match by difflib took the plant's d_phi for the gain k_phi)
    unknown = [str(k) for k in values if not (k in known or (isinstance(k, str) and k in pnames))]
    near = {k: close for k in unknown if (close := [n for n in sorted(pnames) if _norm(n) == _norm(k)])}
    if near:
        raise ModelError(
            [
                f"values: {k!r} is no parameter of the controllers: did you mean {v[0]!r}?"
                for k, v in near.items()
            ]
        )
    for c in ctrls:
        nums = _numeric(values, c.params)
        bodies.append(_step_function(c, prefix, P, nums, method, dt))
    header = _header(ctrls, prefix, P, method, description, max_neighbours, n_own, n_pn, n_x, n_xn, n_u)
    h = d / f"{prefix}.h"
    src = d / f"{prefix}.c"
    main = d / f"{prefix}_main.c"
    h.write_text(header)
    main.write_text(_driver(ctrls, prefix, P))
    src.write_text(
        f"/* {_comment(prefix)}.c: generated by phsym (phsym.controller); do not edit. */\n"
        f'#include "{prefix}.h"\n\n#include <math.h>\n#include <stddef.h>\n\n' + "\n".join(bodies)
    )
    return GeneratedController(
        d,
        h,
        src,
        main,
        prefix,
        tuple(names),
        max_neighbours,
        n_own,
        n_pn,
        n_x,
        n_xn,
        n_u,
        MappingProxyType({c.name: c.n_neighbours for c in ctrls}),
    )


def _driver(ctrls, prefix, P) -> str:
    calls = []
    for k, c in enumerate(ctrls):
        calls += [
            f"        case {k}:",
            f"            status = {prefix}_{c.name}_step(&s[{k}], &m, (real)dt, &out);",
            "            break;",
        ]
    inits = [f"    {prefix}_{c.name}_init(&s[{k}]);" for k, c in enumerate(ctrls)]
    lines = [
        f"/* {_comment(prefix)}_main.c: a test driver of {_comment(prefix)}.c, generated by phsym. */",
        "/* stdin: records '<controller index> <dt> <own...> <nb...>'; stdout: '<status> <u...>'. */",
        f'#include "{prefix}.h"',
        "",
        "#include <stdio.h>",
        "",
        "static int read_real(real *v)",
        "{",
        "    double x;",
        '    if (scanf("%lf", &x) != 1) {',
        "        return 0;",
        "    }",
        "    *v = (real)x;",
        "    return 1;",
        "}",
        "",
        "int main(void)",
        "{",
        f"    {prefix}_state s[{len(ctrls)}];",
        "    int which, i, j;",
        "    double dt;",
        *inits,
        '    while (scanf("%d %lf", &which, &dt) == 2) {',
        f"        {prefix}_measurement m;",
        f"        {prefix}_output out;",
        f"        int status = {P}_OK;",
        f"        for (i = 0; i < {P}_N_OWN; ++i) {{",
        "            if (!read_real(&m.own[i])) {",
        "                return 2;",
        "            }",
        "        }",
        f"        for (j = 0; j < {P}_MAX_NEIGHBOURS; ++j) {{",
        f"            for (i = 0; i < {P}_N_PER_NEIGHBOUR; ++i) {{",
        "                if (!read_real(&m.nb[j][i])) {",
        "                    return 2;",
        "                }",
        "            }",
        "        }",
        f"        for (i = 0; i < {P}_N_OUTPUTS; ++i) {{",
        "            out.u[i] = 0;",
        "        }",
        "        switch (which) {",
        *calls,
        "        default:",
        "            return 3;",
        "        }",
        '        printf("%d", status);',
        f"        for (i = 0; i < {P}_N_OUTPUTS; ++i) {{",
        '            printf(" %.17g", (double)out.u[i]);',
        "        }",
        '        printf("\\n");',
        "    }",
        "    return 0;",
        "}",
        "",
    ]
    return "\n".join(lines)


# ---------------------------------------------------------------------------- cross-compilation

ARM_TARGET = ("-target", "thumb-linux-musleabihf", "-mcpu=cortex_m4+vfp4d16sp")
"""zig cc flags for a Cortex-M4F (Thumb-2, FPv4-SP hard float). zig's plain ``-mcpu=cortex_m4`` has
no FPU: float arithmetic then goes through the soft-float ``__aeabi_f*`` routines."""
ARM_LINUX_TARGET = ("-target", "arm-linux-musleabihf")
"""zig cc flags for a static ARM Linux executable (runs under ``qemu-arm``)."""


def zig_cc() -> list[str]:
    """The ``zig cc`` command of the ``ziglang`` package (``python -m ziglang cc``)."""
    import importlib.util
    import sys

    if importlib.util.find_spec("ziglang") is None:
        raise ModelError("the ziglang package is not installed (pip install ziglang)")
    return [sys.executable, "-m", "ziglang", "cc"]


def cross_compile(
    sources: Sequence[Path],
    output: Path,
    *,
    target: Sequence[str] = ARM_TARGET,
    real: str = "double",
    link: bool = False,
    extra: Sequence[str] = (),
) -> Path:
    """Compile ``sources`` with ``zig cc`` for ``target`` with ``-std=c99 -O2 -Wall -Wextra -Werror
    -pedantic`` (``-DPHSYM_REAL_FLOAT`` for ``real="float"``): an object (``-c``) or, with ``link``,
    a static executable. Raises :class:`phsym.CompileError` with the compiler's output."""
    import subprocess

    from .build import STRICT_FLAGS, CompileError

    if real not in ("double", "float"):
        raise ModelError(f"real={real!r}: expected 'double' or 'float'")
    cmd = [*zig_cc(), *target, *STRICT_FLAGS, *(("-DPHSYM_REAL_FLOAT",) if real == "float" else ())]
    cmd += [*extra, *(["-static"] if link else ["-c"]), *map(str, sources), "-o", str(output)]
    if link:
        cmd.append("-lm")
    res = subprocess.run(cmd, capture_output=True, text=True, timeout=600)
    if res.returncode != 0:
        raise CompileError(f"zig cc failed ({' '.join(cmd)}):\n{res.stderr}{res.stdout}")
    return Path(output)


@dataclass(frozen=True)
class ElfInfo:
    """What :func:`elf_info` reads from an ELF file: ``machine`` (``e_machine``; 40 is ARM),
    ``bits`` (32 or 64) and the size of every section by name."""

    machine: int
    bits: int
    sections: Mapping[str, int]

    def size(self, prefix: str) -> int:
        """Total size of the sections named ``prefix`` or ``prefix.*`` (``.text``, ``.data``, ...)."""
        return sum(v for k, v in self.sections.items() if k == prefix or k.startswith(prefix + "."))


def elf_info(path: str | Path) -> ElfInfo:
    """Parse the ELF header and section table of ``path`` (no external tools)."""
    import struct

    data = Path(path).read_bytes()
    if data[:4] != b"\x7fELF":
        raise ModelError(f"{path}: not an ELF file")
    bits = 32 if data[4] == 1 else 64
    end = "<" if data[5] == 1 else ">"
    machine = struct.unpack_from(end + "H", data, 18)[0]
    if bits == 32:
        shoff = struct.unpack_from(end + "I", data, 32)[0]
        shentsize, shnum, shstrndx = struct.unpack_from(end + "HHH", data, 46)
    else:
        shoff = struct.unpack_from(end + "Q", data, 40)[0]
        shentsize, shnum, shstrndx = struct.unpack_from(end + "HHH", data, 58)

    def section(k):
        base = shoff + k * shentsize
        if bits == 32:
            name, _, _, _, off, size = struct.unpack_from(end + "IIIIII", data, base)
        else:
            name, _, _, _, off, size = struct.unpack_from(end + "IIQQQQ", data, base)
        return name, off, size

    _, str_off, _ = section(shstrndx)
    sections = {}
    for k in range(1, shnum):
        name, _, size = section(k)
        raw = data[str_off + name : data.index(b"\0", str_off + name)]
        sections[raw.decode("ascii", "replace")] = size
    return ElfInfo(machine, bits, sections)


_MATH = frozenset(
    "sin cos tan sinh cosh tanh exp log sqrt pow fabs atan2 asin acos atan floor ceil fmod".split()
)
_RESERVED = frozenset("s m out dt x_next j k main isfinite NULL".split()) | _MATH
_MATH_F = frozenset(f"{f}f" for f in _MATH)  # the float functions of <math.h>


def _c_names(c: Controller) -> dict[sp.Symbol, sp.Symbol]:
    """Each measurement and state as a C local named after it (validated; names of the generated
    function's own locals and of <math.h> are refused)."""
    out, problems = {}, []
    for s in (*c.all_measurements, *c.all_states):
        name = s.name
        own = _OWN_NAMES | _RESERVED | _MATH_F | ({name} if re.fullmatch(r"t_\d+", name) else set())
        problem = _name_problem(name, f"symbol of controller {c.name!r}", own)
        if problem:
            problems.append(problem)
            continue
        out[s] = sp.Symbol(name, real=True)
    if problems:
        raise ModelError(problems, context="generate_controller_c")
    return out


def _step_function(c, prefix, P, nums, method, dt) -> str:
    ren = _c_names(c)
    fn = f"{prefix}_{c.name}"
    load = []
    for k, s in enumerate(c.measurements):
        load.append(f"    const real {ren[s].name} = m->own[{k}];")
    for j, slot in enumerate(c.neighbour_measurements):
        for k, s in enumerate(slot):
            load.append(f"    const real {ren[s].name} = m->nb[{j}][{k}];")
    # the states as stored, or at the first step their initial values (computed into x_next,
    # written to the state only when the step succeeds: on any error the state is kept)
    for k, s in enumerate(c.states):
        load.append(f"    const real {ren[s].name} = s->started ? s->x[{k}] : x_next[{k}];")
    off = len(c.states)
    for j, slot in enumerate(c.neighbour_states):
        for k, s in enumerate(slot):
            load.append(f"    const real {ren[s].name} = s->started ? s->nb[{j}][{k}] : x_next[{off}];")
            off += 1
    nm = len(c.all_measurements)
    check_m = " ||\n            ".join(f"!isfinite({ren[s].name})" for s in c.all_measurements) or "0"
    law = [e.xreplace(nums).xreplace(ren) for e in c.law]
    nxt = discrete_update(c, method, dt)
    nxt = [sp.expand(e).xreplace(nums).xreplace(ren) for e in nxt]
    targets = [f"x_next[{k}]" for k in range(len(c.all_states))]
    dt_c = sp.Symbol("dt", real=True)
    nxt = [e.xreplace({dt: dt_c}) for e in nxt]
    init_exprs = [c.initial.get(s, sp.S.Zero).xreplace(nums).xreplace(ren) for s in c.all_states]
    init_targets = [f"x_next[{k}]" for k in range(len(c.all_states))]
    lines = [
        f"/* {_comment(c.name)}: own measurements {len(c.measurements)}, neighbour slots {c.n_neighbours}, "
        f"states {len(c.all_states)}, outputs {c.n_outputs}. */",
        f"void {fn}_init({prefix}_state *s)",
        "{",
        "    int j, k;",
        "    if (s == NULL) {",
        "        return;",
        "    }",
        f"    for (k = 0; k < {P}_N_STATES; ++k) {{",
        "        s->x[k] = 0;",
        "    }",
        f"    for (j = 0; j < {P}_MAX_NEIGHBOURS; ++j) {{",
        f"        for (k = 0; k < {P}_N_NEIGHBOUR_STATES; ++k) {{",
        "            s->nb[j][k] = 0;",
        "        }",
        "    }",
        "    s->started = 0;",
        "}",
        "",
        f"int {fn}_step({prefix}_state *s, const {prefix}_measurement *m, real dt, {prefix}_output *out)",
        "{",
    ]
    n_all = len(c.all_states)
    if n_all:
        lines.append(f"    real x_next[{n_all}];")
    lines += [
        "    if (s == NULL || m == NULL || out == NULL) {",
        f"        return {P}_NULL_POINTER;",
        "    }",
        "    if (!(dt > 0) || !isfinite(dt)) {",
        f"        return {P}_BAD_DT;",
        "    }",
    ]
    if nm:
        lines.append("    {")
        lines += ["    " + ln for ln in load[:nm]]
        lines += [
            f"        if ({check_m}) {{",
            f"            return {P}_BAD_MEASUREMENT;",
            "        }",
        ]
        if init_targets:
            lines += ["        if (!s->started) {"]
            lines += _assignments(init_targets, init_exprs, "            ", f"controller {c.name!r}")
            lines += ["        }"]
        lines += ["    }"]
    elif init_targets:  # initial values in the parameters only
        lines += ["    if (!s->started) {"]
        lines += _assignments(init_targets, init_exprs, "        ", f"controller {c.name!r}")
        lines += ["    }"]
    lines.append("    {")
    lines += ["    " + ln for ln in load]
    # a measurement or state the law and the update do not read: no unused local (the C is
    # built with -Wall -Werror, and a robot need not use everything it measures)
    used = set().union(*(e.free_symbols for e in law + nxt))
    lines += [f"        (void){r.name};" for r in ren.values() if r not in used]
    lines += _assignments(
        [f"out->u[{k}]" for k in range(c.n_outputs)] + targets,
        law + nxt,
        "        ",
        f"controller {c.name!r}",
    )
    fin = " ||\n            ".join(
        [f"!isfinite(out->u[{k}])" for k in range(c.n_outputs)] + [f"!isfinite({t})" for t in targets]
    )
    lines += [f"        if ({fin}) {{", f"            return {P}_NOT_FINITE;", "        }", "    }"]
    for k in range(len(c.states)):
        lines.append(f"    s->x[{k}] = x_next[{k}];")
    off = len(c.states)
    for j, slot in enumerate(c.neighbour_states):
        for k in range(len(slot)):
            lines.append(f"    s->nb[{j}][{k}] = x_next[{off}];")
            off += 1
    lines += ["    s->started = 1;", f"    return {P}_OK;", "}", ""]
    return "\n".join(lines)


def _header(ctrls, prefix, P, method, description, max_nb, n_own, n_pn, n_x, n_xn, n_u) -> str:
    c0 = ctrls[0]
    doc = [
        f"{prefix}.h: the controllers {', '.join(c.name for c in ctrls)}, generated by phsym.",
        _comment(description) if description else "",
        "",
        "Call init once, then step every sampling period dt with the latest measurements.",
        "step computes the outputs from the state and measurements at the sample, then advances",
        f"the controller states over dt by {method.name} with the measurements held. At the first",
        "step after init, states with a measured initial value are set from the measurements.",
        "No heap, no globals, no I/O; only <math.h>. real is double, or float with -DPHSYM_REAL_FLOAT.",
        "",
        "Status codes: " + ", ".join(f"{P}_{k} = {v}" for k, v in STATUS_CODES.items()) + ".",
        "On any code but OK the state is not advanced (NOT_FINITE: outputs written, state kept).",
        "",
        "Layouts (per controller):",
    ]
    for c in ctrls:
        doc.append(f"  {c.name}:")
        doc.append("    measurement.own = (" + ", ".join(s.name for s in c.measurements) + ")")
        for j, slot in enumerate(c.neighbour_measurements):
            doc.append(f"    measurement.nb[{j}] = (" + ", ".join(s.name for s in slot) + ")")
        doc.append("    state.x = (" + ", ".join(s.name for s in c.states) + ")")
        for j, slot in enumerate(c.neighbour_states):
            doc.append(f"    state.nb[{j}] = (" + ", ".join(s.name for s in slot) + ")")
        doc.append("    output.u = (" + ", ".join(c.outputs) + ")")
    g = f"{P}_H"
    lines = ["/*"]
    lines += [(" * " + _comment(x)).rstrip() for x in doc]
    lines += [" */", f"#ifndef {g}", f"#define {g}", ""]
    lines += [
        "#ifdef PHSYM_REAL_FLOAT",
        "typedef float real;",
        "#else",
        "typedef double real;",
        "#endif",
        "",
        f"#define {P}_MAX_NEIGHBOURS {max_nb}",
        f"#define {P}_N_OWN {max(n_own, 1)}",
        f"#define {P}_N_PER_NEIGHBOUR {max(n_pn, 1)}",
        f"#define {P}_N_STATES {max(n_x, 1)}",
        f"#define {P}_N_NEIGHBOUR_STATES {max(n_xn, 1)}",
        f"#define {P}_N_OUTPUTS {n_u}",
    ]
    lines += [f"#define {P}_{k} {v}" for k, v in STATUS_CODES.items()]
    lines += [
        "",
        "typedef struct {",
        f"    real own[{P}_N_OWN];",
        f"    real nb[{P}_MAX_NEIGHBOURS][{P}_N_PER_NEIGHBOUR];",
        f"}} {prefix}_measurement;",
        "",
        "typedef struct {",
        f"    real x[{P}_N_STATES];",
        f"    real nb[{P}_MAX_NEIGHBOURS][{P}_N_NEIGHBOUR_STATES];",
        "    int started;",
        f"}} {prefix}_state;",
        "",
        "typedef struct {",
        f"    real u[{P}_N_OUTPUTS]; /* " + _comment(", ".join(c0.outputs)) + " */",
        f"}} {prefix}_output;",
        "",
    ]
    for c in ctrls:
        fn = f"{prefix}_{c.name}"
        lines += [
            f"void {fn}_init({prefix}_state *s);",
            f"int {fn}_step({prefix}_state *s, const {prefix}_measurement *m, real dt,"
            f" {prefix}_output *out);",
        ]
    lines += ["", f"#endif /* {g} */", ""]
    return "\n".join(lines)


# ---------------------------------------------------------------------------- ctypes


class CompiledController:
    """The generated controllers compiled to a shared library and called through ctypes.

    Parameters
    ----------
    generated : GeneratedController
    real : ``"double"`` or ``"float"`` (the latter compiles with ``-DPHSYM_REAL_FLOAT``)
    compiler : str, optional
        Passed to :func:`phsym.compile_c`.

    Examples
    --------
    >>> import tempfile, sympy as sp
    >>> q, xc, a, k = sp.symbols("q x_c a k", real=True)
    >>> c = Controller("pd", (q,), states=(xc,), law=sp.Matrix([-k * (xc + a * q)]),
    ...                dynamics={xc: -a * (xc + a * q)}, params=(a, k))
    >>> lib = CompiledController(generate_controller_c(c, tempfile.mkdtemp(), {a: 2, k: 1}))
    >>> s = lib.init("pd")
    >>> lib.step("pd", s, [1.0], [], 0.1)
    (0, [-2.0])
    """

    def __init__(self, generated: GeneratedController, real: str = "double", compiler: str | None = None):
        import ctypes

        from .build import STRICT_FLAGS, compile_c

        if real not in ("double", "float"):
            raise ModelError(f"real={real!r}: expected 'double' or 'float'")
        flags = (*STRICT_FLAGS, "-fPIC") + (("-DPHSYM_REAL_FLOAT",) if real == "float" else ())
        g = generated
        path = compile_c(
            [g.source, g.header], f"{g.prefix}_{real}", shared=True, flags=flags, compiler=compiler
        )
        self.generated = g
        self.real = real
        R = ctypes.c_float if real == "float" else ctypes.c_double
        self._R = R

        class Measurement(ctypes.Structure):
            _fields_ = [
                ("own", R * max(g.n_own, 1)),
                ("nb", (R * max(g.n_per_neighbour, 1)) * g.max_neighbours),
            ]

        class State(ctypes.Structure):
            _fields_ = [
                ("x", R * max(g.n_states, 1)),
                ("nb", (R * max(g.n_neighbour_states, 1)) * g.max_neighbours),
                ("started", ctypes.c_int),
            ]

        class Output(ctypes.Structure):
            _fields_ = [("u", R * g.n_outputs)]

        self.Measurement, self.State, self.Output = Measurement, State, Output
        self._lib = ctypes.CDLL(str(path))
        self._fns = {}
        for name in g.controllers:
            init = getattr(self._lib, f"{g.prefix}_{name}_init")
            init.argtypes, init.restype = [ctypes.POINTER(State)], None
            step = getattr(self._lib, f"{g.prefix}_{name}_step")
            step.argtypes = [ctypes.POINTER(State), ctypes.POINTER(Measurement), R, ctypes.POINTER(Output)]
            step.restype = ctypes.c_int
            self._fns[name] = (init, step)

    def _fn(self, name: str):
        if name not in self._fns:
            raise ModelError(f"no controller {name!r} in {self.generated.prefix} (has {list(self._fns)})")
        return self._fns[name]

    def init(self, name: str):
        """A fresh state of controller ``name`` (its ``init`` called)."""
        s = self.State()
        self._fn(name)[0](s)
        return s

    def step(self, name: str, state, own, neighbours, dt: float) -> tuple[int, list[float]]:
        """One ``step``: ``own`` measurements, ``neighbours`` one sequence per slot; returns
        (status, outputs) and advances ``state`` in place.

        Raises
        ------
        ModelError
            ``own`` does not hold one number per own measurement, ``neighbours`` not one slot
            per neighbour slot of the controller, or a slot not one number per neighbour
            measurement (the C would read zeros for the missing ones).
        """
        g = self.generated
        fn = self._fn(name)[1]
        slots = g.neighbour_slots.get(name, g.max_neighbours)
        own, neighbours = list(own), [list(slot) for slot in neighbours]
        problems = []
        if len(own) != g.n_own:
            problems.append(f"own: expected {g.n_own} measurements, found {len(own)}")
        if len(neighbours) != slots:
            problems.append(
                f"neighbours: controller {name!r} has {slots} neighbour slots, found {len(neighbours)}"
            )
        problems += [
            f"neighbours[{j}]: expected {g.n_per_neighbour} measurements, found {len(slot)}"
            for j, slot in enumerate(neighbours)
            if len(slot) != g.n_per_neighbour
        ]
        if problems:
            raise ModelError(problems, context=f"{g.prefix} step of {name!r}")
        m = self.Measurement()
        for k, v in enumerate(own):
            m.own[k] = v
        for j, slot in enumerate(neighbours):
            for k, v in enumerate(slot):
                m.nb[j][k] = v
        out = self.Output()
        status = fn(state, m, dt, out)
        return int(status), [float(v) for v in out.u]

    def state_values(self, name: str, state) -> list[float]:
        """The state of controller ``name`` flat, in the order of :attr:`Controller.all_states`."""
        g = self.generated
        vals = [float(state.x[k]) for k in range(g.n_states)]
        vals += [float(state.nb[j][k]) for j in range(g.max_neighbours) for k in range(g.n_neighbour_states)]
        return vals
