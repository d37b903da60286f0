"""Declaring port-Hamiltonian systems: :class:`Port` and :class:`PHSystem`."""

from __future__ import annotations

import types
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field, replace
from typing import Any

import numpy as np
import sympy as sp

from . import _sym
from ._deadline import Deadline, TimeLimitError
from ._memo import derived
from ._states import continuity_problems
from .errors import ModelError, PHSymTypeError, PortError

#: Seconds allowed to each pair test of the construction-time screen of J and R
#: (:class:`PHSystem`); the proof is :func:`phsym.verify`'s.
PAIR_CHECK_TIME_LIMIT = 10.0

__all__ = ["PHSystem", "Port"]


@dataclass(frozen=True)
class Port:
    """A named power port: input map ``g`` (n x m) and its input symbols.

    The port's output is ``y = g^T dH/dx``; the power it carries is ``y^T u``.

    Parameters
    ----------
    name : str
        Port name, unique within its system.
    g : matrix-like
        Input map, one column per input.
    inputs : tuple of sympy.Symbol, optional
        Input symbols; by default ``u_<name>`` (one input) or ``u_<name>_<k>``.
    owner : str
        Name of the system the port belongs to (set by :class:`PHSystem`).

    Examples
    --------
    >>> import phsym as ph
    >>> ph.Port("force", [[0], [1]]).inputs
    (u_force,)
    """

    name: str
    g: Any
    inputs: tuple[sp.Symbol, ...] | None = None
    owner: str = ""

    def __post_init__(self) -> None:
        problems: list[str] = []
        if not isinstance(self.name, str) or not self.name:
            raise PHSymTypeError(f"port name must be a non-empty string, found {self.name!r}")
        g = _sym.as_matrix(self.g, f"port {self.name!r}: g", problems)
        if g is not None and g.cols == 0:
            problems.append(f"port {self.name!r}: g has no columns (a port needs at least one input)")
        inputs = self.inputs
        if g is not None and inputs is None:
            if g.cols == 1:
                inputs = (sp.Symbol(f"u_{self.name}", real=True),)
            else:
                inputs = tuple(sp.Symbol(f"u_{self.name}_{k}", real=True) for k in range(g.cols))
        if inputs is not None:
            inputs = tuple(inputs)
            bad = [u for u in inputs if not isinstance(u, sp.Symbol)]
            if bad:
                problems.append(f"port {self.name!r}: inputs must be sympy Symbols, found {bad}")
            elif g is not None and len(inputs) != g.cols:
                problems.append(
                    f"port {self.name!r}: {len(inputs)} input symbols for g with {g.cols} columns"
                )
            elif len(set(inputs)) != len(inputs):
                problems.append(f"port {self.name!r}: duplicate input symbols {inputs}")
            else:
                notreal = [u for u in inputs if u.is_real is not True]
                if notreal:
                    problems.append(
                        f"port {self.name!r}: inputs {_sym.names(notreal)} are not declared real "
                        "(use sympy.Symbol(..., real=True))"
                    )
        if problems:
            raise ModelError(problems, context=f"Port {self.name!r}")
        object.__setattr__(self, "g", g)
        object.__setattr__(self, "inputs", inputs)

    @property
    def dim(self) -> int:
        """Number of inputs (= number of outputs)."""
        return self.g.cols

    def __repr__(self) -> str:
        owner = f"{self.owner}." if self.owner else ""
        return f"Port({owner}{self.name}, dim={self.dim})"


@dataclass(frozen=True, eq=False)
class PHSystem:
    r"""An input-state-output port-Hamiltonian system.

    .. math:: \dot x = (J(x) - R(x)) \nabla H(x) + \sum_p g_p(x) u_p, \qquad y_p = g_p^T \nabla H

    Construction validates everything it can and raises one :class:`~phsym.ModelError`
    listing every problem: shapes, skew-symmetry of ``J`` and symmetry of ``R`` (refuted
    only at a point where they fail at 50 digits; proofs are :func:`phsym.verify`'s job),
    free symbols, duplicate names, non-real symbols.

    Parameters
    ----------
    name : str
        System name (used to name ports of composites).
    states : sequence of sympy.Symbol
        State vector ``x`` (real symbols; sign assumptions such as ``positive=True`` are
        allowed, discrete ones such as ``integer=True`` are not: states move continuously).
    hamiltonian : sympy.Expr
        ``H(x)``; must depend on at least one state.
    J : matrix-like
        Interconnection matrix (n x n, skew-symmetric).
    R : matrix-like, optional
        Dissipation matrix (n x n, symmetric, positive semi-definite). Zero by default.
    ports : mapping or sequence, optional
        ``{name: g}`` or ``{name: Port}`` or a sequence of :class:`Port`.
    params : sequence of sympy.Symbol, optional
        Parameters (real symbols; their sympy assumptions, e.g. ``positive=True``, are used
        in proofs).
    derivation : object, optional
        Set by the composition functions only: how the system was built from parts, so
        that its structure is proved from theirs.

    Examples
    --------
    >>> import sympy as sp
    >>> import phsym as ph
    >>> q, p = sp.symbols("q p", real=True)
    >>> m, k, c = sp.symbols("m k c", positive=True)
    >>> msd = ph.PHSystem(name="msd", states=(q, p), hamiltonian=p**2/(2*m) + k*q**2/2,
    ...                   J=[[0, 1], [-1, 0]], R=[[0, 0], [0, c]], ports={"force": [[0], [1]]},
    ...                   params=(m, k, c))
    >>> msd.dynamics.T
    Matrix([[p/m, -c*p/m - k*q + u_force]])
    >>> msd.output("force")
    Matrix([[p/m]])
    """

    name: str
    states: tuple[sp.Symbol, ...]
    hamiltonian: sp.Expr
    J: Any
    R: Any = None
    ports: Any = ()
    params: tuple[sp.Symbol, ...] = ()
    derivation: Any = field(default=None, repr=False)

    def __post_init__(self) -> None:
        problems: list[str] = []
        ctx = f"PHSystem {self.name!r}"
        if not isinstance(self.name, str) or not self.name:
            raise PHSymTypeError(f"PHSystem name must be a non-empty string, found {self.name!r}")

        states = _symbol_tuple(self.states, "states", problems)
        params = _symbol_tuple(self.params, "params", problems)
        n = len(states)
        if n == 0:
            problems.append("states: a pH system needs at least one state")
        problems.extend(_sym.declaration_problems(states, params))
        notreal = [s for s in (*states, *params) if s.is_real is not True]
        if notreal:
            problems.append(
                f"symbols {_sym.names(notreal)} are not declared real "
                "(use sympy.Symbol(..., real=True) or positive=True)"
            )
        problems.extend(continuity_problems(states, "states"))

        H = _sym.as_expr(self.hamiltonian, "hamiltonian", problems)
        J = _sym.as_matrix(self.J, "J", problems)
        R = sp.ImmutableMatrix.zeros(n, n) if self.R is None else _sym.as_matrix(self.R, "R", problems)
        for label, mat in (("J", J), ("R", R)):
            if mat is not None and mat.shape != (n, n):
                problems.append(f"{label}: expected ({n}, {n}), found {mat.shape}")

        ports = self._normalise_ports(n, problems)

        allowed = set(states) | set(params)
        port_inputs = {u for p in ports.values() for u in p.inputs or ()}
        for label, obj in [("hamiltonian", H), ("J", J), ("R", R)] + [
            (f"port {p.name!r}: g", p.g) for p in ports.values()
        ]:
            if obj is None:
                continue
            syms = obj.free_symbols
            used_inputs = syms & port_inputs
            if used_inputs:
                problems.append(
                    f"{label} depends on port inputs {_sym.names(used_inputs)}; "
                    "pH matrices and H may depend only on states and parameters"
                )
            free = syms - allowed - port_inputs
            if free:
                problems.append(
                    f"{label}: symbols {_sym.names(free)} are free (declare them as states or params)"
                )
        clash = port_inputs & allowed
        if clash:
            problems.append(f"port input symbols {_sym.names(clash)} are also states or params")
        if H is not None and states and not (H.free_symbols & set(states)):
            problems.append(f"hamiltonian {H} does not depend on any state")

        if self.derivation is None and not problems:
            rng = np.random.default_rng(0)
            _check_pairs(J, "J", +1, "skew-symmetric", rng, problems)
            _check_pairs(R, "R", -1, "symmetric", rng, problems)

        if problems:
            raise ModelError(problems, context=ctx)
        object.__setattr__(self, "states", states)
        object.__setattr__(self, "params", params)
        object.__setattr__(self, "hamiltonian", H)
        object.__setattr__(self, "J", J)
        object.__setattr__(self, "R", R)
        object.__setattr__(self, "ports", types.MappingProxyType(ports))

    def _normalise_ports(self, n: int, problems: list[str]) -> dict[str, Port]:
        raw = self.ports
        items: list[Port] = []
        if isinstance(raw, Mapping):
            for pname, spec in raw.items():
                try:
                    if isinstance(spec, Port):
                        if spec.name != pname:
                            problems.append(f"ports[{pname!r}] is a Port named {spec.name!r}")
                        items.append(spec)
                    else:
                        items.append(Port(pname, spec))
                except (ModelError, PHSymTypeError) as exc:
                    problems.extend(exc.problems)
        elif isinstance(raw, Sequence) and not isinstance(raw, str):
            for spec in raw:
                if not isinstance(spec, Port):
                    problems.append(f"ports: expected Port objects, found {type(spec).__name__}")
                    continue
                items.append(spec)
        else:
            problems.append(
                f"ports: expected a mapping name -> g or a sequence of Port, found {type(raw).__name__}"
            )
        out: dict[str, Port] = {}
        seen_inputs: dict[sp.Symbol, str] = {}
        for p in items:
            if p.name in out:
                problems.append(f"duplicate port name {p.name!r}")
                continue
            if p.g.rows != n:
                problems.append(f"port {p.name!r}: g: expected ({n}, {p.g.cols}), found {p.g.shape}")
            for u in p.inputs or ():
                if u in seen_inputs:
                    problems.append(f"input symbol {u} is used by ports {seen_inputs[u]!r} and {p.name!r}")
                seen_inputs[u] = p.name
            out[p.name] = replace(p, owner=self.name)
        return out

    # ------------------------------------------------------------------ pickling

    def __getstate__(self) -> dict[str, Any]:
        """The constructor arguments, and nothing else.

        Cached derived quantities and cached proofs (everything else in ``__dict__``) are
        left out: an unpickled system is rebuilt by the constructor, so it is validated
        again, and :func:`phsym.verify` proves it afresh (its derivation is trusted only if
        rebuilding the recipe reproduces it).
        """
        return {
            "name": self.name,
            "states": self.states,
            "hamiltonian": self.hamiltonian,
            "J": self.J,
            "R": self.R,
            "ports": tuple(self.ports.values()),
            "params": self.params,
            "derivation": self.derivation,
        }

    def __reduce__(self) -> tuple[Any, tuple[dict[str, Any]]]:
        return (_from_state, (self.__getstate__(),))

    # ------------------------------------------------------------------ derived quantities

    @property
    def n(self) -> int:
        """Number of states."""
        return len(self.states)

    def _cached(self, name: str, deps: tuple, make: Any) -> Any:
        """``make()``, kept in ``__dict__`` for the very objects ``deps`` it was computed from
        (compared by identity): a field replaced behind the frozen dataclass's back (a private
        ``object.__setattr__``) recomputes it instead of serving the old field's value
        (:func:`phsym._memo.derived`)."""
        return derived(self, name, deps, make)

    @property
    def grad_H(self) -> sp.ImmutableMatrix:
        """Gradient of H with respect to the states (n x 1).

        Each state differentiates only the terms of ``H`` that contain it, so a sum of
        many parts' Hamiltonians costs its size, not its size times the number of states.
        """
        return self._cached("_grad_H", (self.hamiltonian, self.states), self._grad_H_now)

    def _grad_H_now(self) -> sp.ImmutableMatrix:
        H = self.hamiltonian
        terms = H.args if H.is_Add else (H,)
        by_state: dict[sp.Symbol, list[sp.Expr]] = {s: [] for s in self.states}
        for t in terms:
            for s in t.free_symbols:
                if s in by_state:
                    by_state[s].append(t)
        return sp.ImmutableMatrix([sp.diff(sp.Add(*by_state[s]), s) for s in self.states])

    @property
    def inputs(self) -> tuple[sp.Symbol, ...]:
        """All port input symbols, port by port."""
        return tuple(u for p in self.ports.values() for u in p.inputs)

    @property
    def dynamics(self) -> sp.ImmutableMatrix:
        """The vector field ``(J - R) grad H + sum_p g_p u_p`` (n x 1)."""
        gH = self.grad_H
        deps = (self.J, self.R, gH, self.ports, *(x for p in self.ports.values() for x in (p.g, p.inputs)))
        return self._cached("_dynamics", deps, lambda: self._dynamics_now(gH))

    def _dynamics_now(self, gH: sp.ImmutableMatrix) -> sp.ImmutableMatrix:
        f = (self.J - self.R) * gH
        for p in self.ports.values():
            f = f + p.g * sp.Matrix(p.inputs)
        return sp.ImmutableMatrix(f)

    def port(self, name: str) -> Port:
        """The port called ``name``.

        Raises
        ------
        PortError
            If there is no such port; the message lists the ports there are.
        """
        try:
            return self.ports[name]
        except KeyError:
            known = ", ".join(repr(k) for k in self.ports) or "none"
            raise PortError(f"system {self.name!r} has no port {name!r}; its ports are: {known}") from None

    def output(self, port: str | Port) -> sp.ImmutableMatrix:
        """The port output ``y = g^T grad H``."""
        p = self.port(port if isinstance(port, str) else port.name)
        return sp.ImmutableMatrix(p.g.T * self.grad_H)

    # ------------------------------------------------------------------ display

    def latex(self) -> str:
        r"""LaTeX for x, H, J, R and each port's g (an ``aligned`` block)."""
        rows = [
            rf"x &= {sp.latex(sp.Matrix(self.states))}",
            rf"H &= {sp.latex(self.hamiltonian)}",
            rf"J &= {sp.latex(self.J)}",
            rf"R &= {sp.latex(self.R)}",
        ]
        for p in self.ports.values():
            rows.append(rf"g_{{\mathrm{{{_latex_text(p.name)}}}}} &= {sp.latex(p.g)}")
        return r"\begin{aligned}" + r" \\ ".join(rows) + r"\end{aligned}"

    def _repr_latex_(self) -> str:
        return f"$${self.latex()}$$"

    def __repr__(self) -> str:
        ports = ", ".join(f"{p.name}:{p.dim}" for p in self.ports.values())
        return f"PHSystem({self.name!r}, n={self.n}, ports=[{ports}], params={len(self.params)})"


def _from_state(state: dict[str, Any]) -> PHSystem:
    """Unpickling: rebuild through the constructor (validation included)."""
    return PHSystem(**state)


def _latex_text(s: str) -> str:
    return s.replace("_", r"\_")


def _symbol_tuple(value: object, label: str, problems: list[str]) -> tuple[sp.Symbol, ...]:
    if isinstance(value, sp.Symbol):
        return (value,)
    if isinstance(value, sp.MatrixBase):
        value = list(value)
    if isinstance(value, str) or not isinstance(value, (Sequence, tuple, list)):
        problems.append(f"{label}: expected a sequence of sympy Symbols, found {type(value).__name__}")
        return ()
    out = []
    for s in value:
        if isinstance(s, sp.Symbol):
            out.append(s)
        else:
            problems.append(f"{label}: {s!r} is not a sympy Symbol")
    return tuple(out)


def _check_pairs(
    M: sp.ImmutableMatrix | None,
    label: str,
    sign: int,
    what: str,
    rng: np.random.Generator,
    problems: list[str],
) -> None:
    """Record every pair (i, j) where M[i,j] + sign*M[j,i] is nonzero at a point (50 digits).

    Only structurally nonzero pairs are visited (the cost follows the nonzeros), and each test
    is bounded by :data:`PAIR_CHECK_TIME_LIMIT`: this is a construction-time screen for
    typos, not a proof (an undecided pair is left to :func:`phsym.verify`)."""
    if M is None:
        return
    op = "+" if sign > 0 else "-"
    pairs = _sym.mirror_pairs(M)
    for i, j in pairs:
        if sign < 0 and i == j:
            continue
        e = M[i, j] + sign * M[j, i]
        if e == 0:
            continue
        deadline = Deadline.after(PAIR_CHECK_TIME_LIMIT)
        try:
            with deadline.bounded("expand"):
                if sp.expand(e) == 0:
                    continue
            point = _sym.nonzero_point(e, rng, deadline=deadline)
        except TimeLimitError:
            continue
        if point is not None:
            problems.append(f"{label}[{i},{j}] {op} {label}[{j},{i}] = {e}, not 0: {label} must be {what}")
