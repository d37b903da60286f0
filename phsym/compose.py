"""Composition of pH systems. Every function returns a new :class:`~phsym.PHSystem` that
records how it was built (its ``derivation``), so that :func:`phsym.verify` proves its
structure from the parts' proofs instead of simplifying the whole system.
"""

from __future__ import annotations

import warnings
import weakref
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field, fields
from types import MappingProxyType
from typing import Any, ClassVar

import numpy as np
import sympy as sp

from . import _sym
from ._deadline import Deadline, TimeLimitError
from .errors import GraphError, ModelError, PHSymError, PHSymTypeError, PHSymWarning, PortError
from .graphs import incidence_matrix, is_connected
from .results import Certificate
from .system import PHSystem, Port

#: Seconds allowed to each symbolic zero test made while *building* a composite (the skew
#: check of a :class:`Coupling`, the symmetry check of :func:`add_damper`'s ``D``). A coupling
#: whose skew-symmetry is not proved in that time is rejected (fail closed); an undecided
#: damper symmetry is left to :func:`phsym.verify`, which checks it under its own time limit.
CONSTRUCTION_TIME_LIMIT = 10.0

__all__ = [
    "CoordinateChange",
    "Coupling",
    "Damping",
    "Derivation",
    "Interconnection",
    "Renaming",
    "Substitution",
    "add_damper",
    "change_coordinates",
    "interconnect",
    "network",
    "rename",
    "substitute",
]


@dataclass(frozen=True, eq=False)
class Derivation:
    """How a composite system was built: the operation, its parts and its arguments.

    One subclass per operation (:class:`Interconnection`, :class:`Damping`,
    :class:`Renaming`, :class:`Substitution`, :class:`CoordinateChange`). A derivation
    is a *recipe*: :meth:`rebuild` runs the operation again on the parts. :func:`phsym.verify`
    cites the parts' proofs only for a system that its recipe reproduces exactly (same
    states, ``H``, ``J``, ``R``, ports and parameters); any other system -- a copy made with
    :func:`dataclasses.replace` with a changed field, or a hand-made ``derivation=`` -- is
    proved from its own matrices. A certificate therefore always belongs to the exact
    matrices it certifies.

    A derivation is immutable: every field is frozen when it is made (mappings become
    read-only views of a private copy, sequences tuples, matrices immutable), so a recipe
    cannot be edited after the system it describes was sealed.

    Attributes
    ----------
    parts : tuple of PHSystem
        The systems it was built from.
    """

    parts: tuple[PHSystem, ...]

    kind: ClassVar[str] = ""

    def __post_init__(self) -> None:
        for f in fields(self):
            object.__setattr__(self, f.name, _frozen(getattr(self, f.name)))

    def __reduce__(self) -> tuple[Any, tuple[type, dict[str, Any]]]:
        """Pickled as its constructor arguments (read-only mappings as plain dicts); unpickling
        freezes them again."""
        state = {f.name: _thawed(getattr(self, f.name)) for f in fields(self)}
        return (_derivation_from_fields, (type(self), state))

    def rebuild(self, name: str) -> PHSystem:
        """Run the operation again on :attr:`parts` (the result is named ``name``)."""
        raise NotImplementedError

    def reproduces(self, system: PHSystem) -> bool:
        """Does running the recipe again give exactly ``system`` (up to its name)?

        A system made by a composition function of this module is known to be its
        recipe's result (a registry of the objects it returned, held weakly, with the
        field objects of the system, its derivation and its parts when it was sealed), so
        the answer is immediate while those objects are unchanged; any other system -- a
        copy, a hand-made ``derivation=``, an unpickled object, a sealed system whose
        fields were swapped -- is rebuilt from the parts and compared structurally, its
        derivation included.

        Examples
        --------
        >>> import dataclasses
        >>> import phsym as ph
        >>> from phsym.models.components import mass_spring_damper
        >>> msd = mass_spring_damper()
        >>> heavy = ph.substitute(msd, {msd.params[0]: 2})
        >>> heavy.derivation.reproduces(heavy)
        True
        >>> tampered = dataclasses.replace(heavy, R=[[0, 0], [0, 0]])
        >>> tampered.derivation.reproduces(tampered)
        False
        """
        seal = _PROVENANCE.get(system)
        if seal is not None and seal[0] is self and _same_objects(seal[1], _references(system)):
            return True
        try:
            again = self.rebuild(system.name)
        except (PHSymError, TypeError, ValueError, KeyError, AttributeError):
            return False
        return same_content(again, system) and _same_recipe(again.derivation, self)


# system -> (the derivation it was returned with, the objects it was sealed with), for the
# systems this module built. The objects (see _references) are all immutable, so holding the
# same ones means holding the same content; a field swapped behind a frozen dataclass's back
# (object.__setattr__) is a different object, and the system is then rebuilt and compared.
_PROVENANCE: weakref.WeakKeyDictionary[PHSystem, tuple[Derivation, tuple[Any, ...]]] = (
    weakref.WeakKeyDictionary()
)


def _sealed(system: PHSystem) -> PHSystem:
    """Record that ``system`` is exactly what its derivation's recipe produces."""
    _PROVENANCE[system] = (system.derivation, _references(system))
    return system


def _references(system: PHSystem) -> tuple[Any, ...]:
    """The field values a citation of the parts' proofs rests on: the system's, its
    derivation's and each part's (never the system itself: the registry holds them strongly)."""
    d = system.derivation
    refs = [getattr(system, f.name) for f in fields(system)]
    refs += [getattr(d, f.name) for f in fields(d)]
    for part in d.parts:
        refs += [getattr(part, f.name) for f in fields(part)]
    return tuple(refs)


def _same_objects(a: Sequence[Any], b: Sequence[Any]) -> bool:
    return len(a) == len(b) and all(x is y for x, y in zip(a, b, strict=True))


def _same_recipe(a: Derivation, b: Derivation) -> bool:
    """Do two derivations record the same operation with the same parts (by identity) and the
    same arguments, including those the recipe derives itself (offsets, ``G``, ``Phi^-1``,
    the renaming map), which :func:`phsym.verify` reads?"""
    if type(a) is not type(b):
        return False
    for f in fields(a):
        x, y = getattr(a, f.name), getattr(b, f.name)
        if f.name == "parts":
            if not _same_objects(x, y):
                return False
        elif x != y:
            return False
    return True


def _frozen(value: Any) -> Any:
    """An immutable copy of a derivation field."""
    if isinstance(value, Mapping):
        return MappingProxyType(dict(value))
    if isinstance(value, sp.MatrixBase):
        return sp.ImmutableMatrix(value)
    if isinstance(value, (list, tuple)):
        return tuple(value)
    return value


def _thawed(value: Any) -> Any:
    return dict(value) if isinstance(value, MappingProxyType) else value


def _derivation_from_fields(cls: type[Derivation], state: Mapping[str, Any]) -> Derivation:
    """Unpickling: rebuild through the constructor (fields frozen again)."""
    return cls(**state)


def same_content(a: PHSystem, b: PHSystem) -> bool:
    """Structural equality of everything a proof depends on: states, ``H``, ``J``, ``R``,
    ports (name, ``g``, inputs) and parameters (symbols carry their assumptions)."""
    if a.states != b.states or a.params != b.params:
        return False
    if a.hamiltonian != b.hamiltonian or a.J != b.J or a.R != b.R:
        return False
    pa = [(p.name, p.g, p.inputs) for p in a.ports.values()]
    pb = [(p.name, p.g, p.inputs) for p in b.ports.values()]
    return pa == pb


@dataclass(frozen=True, eq=False)
class Interconnection(Derivation):
    """Built by :func:`interconnect` or :func:`network`: parts coupled by skew couplings.

    Attributes
    ----------
    couplings : tuple of Coupling
    offsets : mapping (read-only)
        Part name -> index of its first state in the composite.
    incidence : sympy.ImmutableMatrix or None
        The graph's incidence matrix (networks only).
    port_dim : int or None
        The coupling port dimension (networks only).
    """

    couplings: tuple[Coupling, ...] = ()
    offsets: Mapping[str, int] = field(default_factory=dict)
    incidence: sp.ImmutableMatrix | None = None
    port_dim: int | None = None

    kind: ClassVar[str] = "interconnect"

    def rebuild(self, name: str) -> PHSystem:
        used = {(p.owner, p.name): 1 for c in self.couplings for p in c.ports}
        extra = {} if self.incidence is None else {"incidence": self.incidence, "port_dim": self.port_dim}
        return _assemble(self.parts, self.couplings, used, name, extra=extra)


@dataclass(frozen=True, eq=False)
class Damping(Derivation):
    """Built by :func:`add_damper`: ``R + G D G^T`` with the damped ports' ``G``.

    Attributes
    ----------
    ports : tuple of Port
    D : sympy.ImmutableMatrix
    params : tuple of sympy.Symbol
        The damper's own parameters.
    G : sympy.ImmutableMatrix
        The damped ports' input maps, side by side.
    """

    ports: tuple[Port, ...] = ()
    D: sp.ImmutableMatrix | None = None
    params: tuple[sp.Symbol, ...] = ()
    G: sp.ImmutableMatrix | None = None

    kind: ClassVar[str] = "damper"

    def rebuild(self, name: str) -> PHSystem:
        return add_damper(self.parts[0], self.ports, self.D, self.params, name=name)


@dataclass(frozen=True, eq=False)
class Renaming(Derivation):
    """Built by :func:`rename`: states and inputs renamed with a suffix, assumptions kept.

    Attributes
    ----------
    suffix : str
    mapping : mapping (read-only)
        Old symbol -> new symbol (states and port inputs).
    """

    suffix: str = ""
    mapping: Mapping[sp.Symbol, sp.Symbol] = field(default_factory=dict)

    kind: ClassVar[str] = "rename"

    def rebuild(self, name: str) -> PHSystem:
        return rename(self.parts[0], self.suffix, name=name)


@dataclass(frozen=True, eq=False)
class Substitution(Derivation):
    """Built by :func:`substitute`: parameters replaced by values.

    Attributes
    ----------
    values : mapping (read-only)
        Parameter -> value.
    """

    values: Mapping[sp.Symbol, sp.Expr] = field(default_factory=dict)

    kind: ClassVar[str] = "substitute"

    def rebuild(self, name: str) -> PHSystem:
        return substitute(self.parts[0], self.values, name=name)


@dataclass(frozen=True, eq=False)
class CoordinateChange(Derivation):
    """Built by :func:`change_coordinates`: ``x = phi(xi)``.

    Attributes
    ----------
    new_states : tuple of sympy.Symbol
    phi : mapping (read-only)
        Old state -> its expression in the new states.
    Phi_inv : sympy.ImmutableMatrix
        ``(d phi / d xi)^{-1}``.
    """

    new_states: tuple[sp.Symbol, ...] = ()
    phi: Mapping[sp.Symbol, sp.Expr] = field(default_factory=dict)
    Phi_inv: sp.ImmutableMatrix | None = None

    kind: ClassVar[str] = "coordinates"

    def rebuild(self, name: str) -> PHSystem:
        return change_coordinates(self.parts[0], self.new_states, self.phi, name=name)


@dataclass(frozen=True, eq=False)
class Coupling:
    r"""A power-conserving port interconnection ``u_P = Gamma y_P`` with ``Gamma`` skew.

    ``P`` is a sequence of ports (of one or several systems), ``u_P`` and ``y_P`` their
    stacked inputs and outputs. Since ``Gamma^T = -Gamma``, ``y_P^T u_P = 0``.
    ``Gamma`` may depend on parameters (and states), but must be *provably* skew.

    Parameters
    ----------
    ports : sequence of Port
    matrix : matrix-like
        ``Gamma``, square of size sum of port dimensions.

    Examples
    --------
    >>> import phsym as ph
    >>> a, b = ph.Port("a", [[1]]), ph.Port("b", [[1]])
    >>> ph.Coupling.feedback(a, b).matrix
    Matrix([
    [0, -1],
    [1,  0]])
    """

    ports: tuple[Port, ...]
    matrix: Any
    certificate: Certificate | None = field(default=None, repr=False)

    def __post_init__(self) -> None:
        problems: list[str] = []
        ports = tuple(self.ports)
        for p in ports:
            if not isinstance(p, Port):
                raise PHSymTypeError(f"Coupling: expected Port objects, found {type(p).__name__}")
        m = sum(p.dim for p in ports)
        G = _sym.as_matrix(self.matrix, "Gamma", problems)
        if G is not None and G.shape != (m, m):
            problems.append(
                f"Gamma: expected ({m}, {m}) for ports {[_pname(p) for p in ports]}, found {G.shape}"
            )
        if not problems and G is not None:  # as_matrix records a problem whenever it returns None
            rng = np.random.default_rng(0)
            for i, j in _sym.mirror_pairs(G):
                s = G[i, j] + G[j, i]
                if s == 0:
                    continue
                try:
                    z = _sym.is_zero(s, rng, deadline=Deadline.after(CONSTRUCTION_TIME_LIMIT))
                except TimeLimitError as exc:
                    problems.append(
                        f"Gamma[{i},{j}] + Gamma[{j},{i}] = {s}: not proved 0 within "
                        f"{CONSTRUCTION_TIME_LIMIT:g} s ({exc}); a coupling must be provably skew"
                    )
                    continue
                if z is False:
                    problems.append(
                        f"Gamma[{i},{j}] + Gamma[{j},{i}] = {s}, not 0: "
                        "a power-conserving coupling must be skew-symmetric"
                    )
                elif z is None:
                    problems.append(f"Gamma[{i},{j}] + Gamma[{j},{i}] = {s}: cannot prove it is 0")
        if problems:
            raise ModelError(problems, context="Coupling")
        object.__setattr__(self, "ports", ports)
        object.__setattr__(self, "matrix", G)
        object.__setattr__(
            self,
            "certificate",
            Certificate("Gamma + Gamma^T = 0", "entrywise", "every entry of Gamma + Gamma^T simplifies to 0"),
        )

    @classmethod
    def feedback(cls, a: Port, b: Port) -> Coupling:
        """Negative feedback ``u_a = -y_b``, ``u_b = y_a``."""
        if a.dim != b.dim:
            raise PortError(
                f"cannot connect {_pname(a)} (dimension {a.dim}) to {_pname(b)} (dimension {b.dim})"
            )
        eye = sp.eye(a.dim)
        zero = sp.zeros(a.dim)
        return cls((a, b), sp.BlockMatrix([[zero, -eye], [eye, zero]]).as_explicit())


def _pname(p: Port) -> str:
    return f"{p.owner}.{p.name}" if p.owner else p.name


# ---------------------------------------------------------------------------
# interconnection


def interconnect(
    *systems: PHSystem,
    connections: Sequence[tuple[Port, Port] | Coupling] = (),
    name: str | None = None,
) -> PHSystem:
    r"""Power-conserving interconnection of pH systems.

    A pair ``(a_port, b_port)`` is negative feedback ``u_a = -y_b``, ``u_b = y_a``; a
    :class:`Coupling` is the general skew interconnection ``u_P = \Gamma y_P``. The
    result has the stacked state, ``H = sum H_i``, ``R = blkdiag(R_i)`` and
    ``J = blkdiag(J_i) + G \Gamma G^T`` (``G`` stacks the connected ports' input maps).
    Ports not connected stay external, named ``"<system>.<port>"``.

    Raises
    ------
    PortError
        A port that belongs to none of the systems, a dimension mismatch, a port
        connected twice.
    ModelError
        Systems with the same name or sharing state symbols.

    Examples
    --------
    >>> import sympy as sp
    >>> import phsym as ph
    >>> from phsym.models.components import mass, spring
    >>> m1, s = mass("m1"), spring("s")
    >>> sys = ph.interconnect(m1, s, connections=[(m1.port("force"), s.port("in"))])
    >>> sys.J
    Matrix([
    [0, -1],
    [1,  0]])
    >>> list(sys.ports)
    []
    """
    if not systems:
        raise ModelError("interconnect: no systems given")
    for s in systems:
        if not isinstance(s, PHSystem):
            raise PHSymTypeError(f"interconnect: expected PHSystem, found {type(s).__name__}")
    problems: list[str] = []
    names = [s.name for s in systems]
    dup = sorted({n for n in names if names.count(n) > 1})
    if dup:
        problems.append(f"systems must have distinct names; repeated: {dup}")
    owner = {s.name: s for s in systems}
    seen_states: dict[sp.Symbol, str] = {}
    for s in systems:
        for x in s.states:
            if x in seen_states:
                problems.append(
                    f"state {x} belongs to both {seen_states[x]!r} and {s.name!r} "
                    "(rename one; see phsym.rename)"
                )
            seen_states[x] = s.name
    if problems:
        raise ModelError(problems, context="interconnect")

    couplings: list[Coupling] = []
    for c in connections:
        if isinstance(c, Coupling):
            couplings.append(c)
        elif isinstance(c, tuple) and len(c) == 2 and all(isinstance(p, Port) for p in c):
            try:
                couplings.append(Coupling.feedback(*c))
            except PortError as exc:
                problems.extend(exc.problems)
        else:
            problems.append(f"connection {c!r}: expected a pair of Ports or a Coupling")
    used: dict[tuple[str, str], int] = {}
    for c in couplings:
        for p in c.ports:
            sysobj = owner.get(p.owner)
            if sysobj is None or p.name not in sysobj.ports or sysobj.ports[p.name] != p:
                problems.append(f"port {_pname(p)} does not belong to any of the systems {names}")
                continue
            used[(p.owner, p.name)] = used.get((p.owner, p.name), 0) + 1
    for (o, pn), count in used.items():
        if count > 1:
            problems.append(f"port {o}.{pn} is connected {count} times (at most once)")
    if problems:
        raise PortError(problems, context="interconnect")

    return _assemble(systems, couplings, used, name or "+".join(names))


def _assemble(
    systems: Sequence[PHSystem],
    couplings: Sequence[Coupling],
    used: Mapping[tuple[str, str], int],
    name: str,
    extra: Mapping[str, Any] | None = None,
) -> PHSystem:
    offsets: dict[str, int] = {}
    n = 0
    for s in systems:
        offsets[s.name] = n
        n += s.n
    J = sp.zeros(n, n)
    R = sp.zeros(n, n)
    for s in systems:
        o = offsets[s.name]
        for i, j, e in _sym.nonzero_items(s.J):
            J[o + i, o + j] = e
        for i, j, e in _sym.nonzero_items(s.R):
            R[o + i, o + j] = e
    for c in couplings:
        _add_coupling(J, c, offsets)

    ext: list[Port] = []
    all_inputs = [
        u for s in systems for p in s.ports.values() if (s.name, p.name) not in used for u in p.inputs
    ]
    clash = {u for u in all_inputs if all_inputs.count(u) > 1}
    for s in systems:
        for p in s.ports.values():
            if (s.name, p.name) in used:
                continue
            inputs = p.inputs
            if set(inputs) & clash:
                inputs = tuple(
                    sp.Symbol(f"u_{s.name}_{p.name}" + (f"_{k}" if p.dim > 1 else ""), real=True)
                    for k in range(p.dim)
                )
            ext.append(Port(f"{s.name}.{p.name}", _lift(p.g, offsets[s.name], n), inputs))
    params: list[sp.Symbol] = []
    for s in systems:
        params.extend(x for x in s.params if x not in params)
    return _sealed(
        PHSystem(
            name=name,
            states=tuple(x for s in systems for x in s.states),
            hamiltonian=sp.Add(*[s.hamiltonian for s in systems]),
            J=sp.ImmutableMatrix(J),
            R=sp.ImmutableMatrix(R),
            ports=ext,
            params=tuple(params),
            derivation=Interconnection(tuple(systems), tuple(couplings), dict(offsets), **(extra or {})),
        )
    )


def _lift(g: sp.MatrixBase, offset: int, n: int) -> sp.ImmutableMatrix:
    out = sp.zeros(n, g.cols)
    for i, j, e in _sym.nonzero_items(g):
        out[offset + i, j] = e
    return sp.ImmutableMatrix(out)


def _add_coupling(J: sp.Matrix, c: Coupling, offsets: Mapping[str, int]) -> None:
    """J += G Gamma G^T, one structurally nonzero entry of Gamma at a time:
    ``Gamma[r, s]`` adds ``Gamma[r, s] g_a[:, i] g_b[:, j]^T`` (r the i-th input of port a,
    s the j-th input of port b). The cost follows Gamma's nonzeros, not its size."""
    where = [(p, k) for p in c.ports for k in range(p.dim)]
    cols = {id(p): [_sym.nonzero_items(p.g[:, k]) for k in range(p.dim)] for p in c.ports}
    for r, s, e in _sym.nonzero_items(c.matrix):
        pa, i = where[r]
        pb, j = where[s]
        oa, ob = offsets[pa.owner], offsets[pb.owner]
        for ia, _, ga in cols[id(pa)][i]:
            for jb, _, gb in cols[id(pb)][j]:
                J[oa + ia, ob + jb] += ga * e * gb


# ---------------------------------------------------------------------------
# resistive elements


def add_damper(
    system: PHSystem,
    ports: Port | Sequence[Port],
    D: Any,
    params: Sequence[sp.Symbol] = (),
    name: str | None = None,
) -> PHSystem:
    r"""Terminate ports with a static damper ``u_P = -D y_P``: ``R`` becomes ``R + G D G^T``.

    ``D`` (symmetric, size = sum of the ports' dimensions) may depend on the system's
    states and parameters and on the damper's own parameters ``params`` (real symbols,
    appended to the system's). Its positive semi-definiteness is proved by :func:`phsym.verify`
    (a damper with ``D`` not PSD makes the composite refutable, not invalid).
    The damped ports are no longer external.

    Examples
    --------
    >>> import sympy as sp
    >>> import phsym as ph
    >>> from phsym.models.components import mass
    >>> c = sp.Symbol("c", positive=True)
    >>> m1 = mass("m1")
    >>> damped = ph.add_damper(m1, m1.port("force"), [[c]], params=(c,))
    >>> damped.R
    Matrix([[c]])
    """
    if isinstance(ports, Port):
        ports = (ports,)
    ports = tuple(ports)
    problems: list[str] = []
    for p in ports:
        if p.owner != system.name or p.name not in system.ports or system.ports[p.name] != p:
            problems.append(f"port {_pname(p)} is not a port of {system.name!r}")
    names = [p.name for p in ports]
    if len(set(names)) != len(names):
        problems.append(f"a port is damped twice: {names}")
    m = sum(p.dim for p in ports)
    new_params = tuple(params)
    for s in new_params:
        if not isinstance(s, sp.Symbol) or s.is_real is not True:
            problems.append(f"damper parameter {s!r} must be a real sympy Symbol")
        elif s in system.states or s in system.params:
            problems.append(f"damper parameter {s} is already a state or parameter of {system.name!r}")
    Dm = _sym.as_matrix(D, "D", problems)
    if Dm is not None:
        if Dm.shape != (m, m):
            problems.append(f"D: expected ({m}, {m}), found {Dm.shape}")
        free = Dm.free_symbols - set(system.states) - set(system.params) - set(new_params)
        if free:
            problems.append(
                f"D: symbols {_sym.names(free)} are free (not states or params of {system.name!r}; "
                "pass the damper's own parameters as params=...)"
            )
    if problems:
        raise ModelError(problems, context=f"add_damper on {system.name!r}")
    if Dm is None:  # as_matrix records a problem whenever it returns None
        raise ModelError(["D: cannot be read as a matrix"], context=f"add_damper on {system.name!r}")
    rng = np.random.default_rng(0)
    for i, j in ((i, j) for i, j in _sym.mirror_pairs(Dm) if i != j):
        e = Dm[i, j]
        try:
            z = _sym.is_zero(e - Dm[j, i], rng, deadline=Deadline.after(CONSTRUCTION_TIME_LIMIT))
        except TimeLimitError:
            z = None  # undecided here: phsym.verify proves or refutes D = D^T with its own limit
        if z is False:
            problems.append(f"D[{i},{j}] - D[{j},{i}] = {e - Dm[j, i]}, not 0: D must be symmetric")
    if problems:
        raise ModelError(problems, context=f"add_damper on {system.name!r}")
    G = sp.Matrix.hstack(*[p.g for p in ports])
    R = sp.ImmutableMatrix(system.R + G * Dm * G.T)
    remaining = [p for p in system.ports.values() if p.name not in names]
    return _sealed(
        PHSystem(
            name=name or f"{system.name}+damper",
            states=system.states,
            hamiltonian=system.hamiltonian,
            J=system.J,
            R=R,
            ports=remaining,
            params=(*system.params, *new_params),
            derivation=Damping((system,), ports, Dm, new_params, sp.ImmutableMatrix(G)),
        )
    )


# ---------------------------------------------------------------------------
# renaming, networks


def rename(system: PHSystem, suffix: str, name: str | None = None) -> PHSystem:
    """A copy of ``system`` whose states and port inputs carry ``suffix`` (``q`` -> ``q_3``).

    Parameters are shared, not renamed. The copy's structure is proved by citing the
    original's proof.

    Examples
    --------
    >>> from phsym.models.components import mass
    >>> rename(mass("m"), "2").states
    (p_2,)
    """
    mapping = {x: sp.Symbol(f"{x.name}_{suffix}", **x.assumptions0) for x in system.states}
    inputs = {u: sp.Symbol(f"{u.name}_{suffix}", **u.assumptions0) for u in system.inputs}
    both = {**mapping, **inputs}
    ports = [
        Port(p.name, p.g.xreplace(mapping), tuple(inputs[u] for u in p.inputs)) for p in system.ports.values()
    ]
    return _sealed(
        PHSystem(
            name=name or f"{system.name}_{suffix}",
            states=tuple(mapping[x] for x in system.states),
            hamiltonian=system.hamiltonian.xreplace(mapping),
            J=system.J.xreplace(mapping),
            R=system.R.xreplace(mapping),
            ports=ports,
            params=system.params,
            derivation=Renaming((system,), suffix, both),
        )
    )


def network(
    incidence: Any,
    nodes: PHSystem | Sequence[PHSystem],
    edges: PHSystem | Sequence[PHSystem],
    node_port: str | Port,
    edge_port: str | Port,
    name: str = "network",
) -> PHSystem:
    r"""Agents on the nodes of a graph, couplings on its edges.

    With ``B`` the N x M incidence matrix (+1 at an edge's head, -1 at its tail) and ``k``
    the port dimension: edge inputs are relative node outputs, ``u_E = (B^T \otimes I_k) y_N``,
    and node inputs are ``u_N = -(B \otimes I_k) y_E`` -- a skew :class:`Coupling`, so the
    network is power-conserving by construction.

    Parameters
    ----------
    incidence : matrix-like or networkx graph
        The incidence matrix, or a graph (a ``DiGraph`` orients edges tail -> head; an
        undirected graph orients each edge as listed).
    nodes, edges : PHSystem or sequence of PHSystem
        One system for all (replicated, states renamed ``x_1 ... x_N``) or one per
        node/edge. A system that appears more than once is renamed per copy, by its 1-based
        index, and so is one whose states share a name with such a system's.
    node_port, edge_port : str or Port
        The port of each node/edge used for the coupling (by name).
    name : str

    Examples
    --------
    >>> import phsym as ph
    >>> from phsym.models.components import mass, spring
    >>> chain = ph.network(ph.line_incidence(3), nodes=mass("m"), edges=spring("s"),
    ...                    node_port="force", edge_port="in")
    >>> chain.states
    (p_1, p_2, p_3, z_1, z_2)
    """
    problems: list[str] = []
    B = incidence_matrix(incidence)
    N, M = B.shape
    node_list = _replicate(nodes, N, "nodes", problems)
    edge_list = _replicate(edges, M, "edges", problems)
    if problems:
        raise GraphError(problems, context="network")
    node_sys = _instances(node_list)
    edge_sys = _instances(edge_list)
    npn = node_port if isinstance(node_port, str) else node_port.name
    epn = edge_port if isinstance(edge_port, str) else edge_port.name
    nports: list[Port] = []
    eports: list[Port] = []
    for kind, group, pn, out in (("node", node_sys, npn, nports), ("edge", edge_sys, epn, eports)):
        for idx, s in enumerate(group):
            if pn not in s.ports:
                known = ", ".join(repr(k) for k in s.ports) or "none"
                problems.append(f"{kind} {idx + 1} ({s.name!r}) has no port {pn!r}; its ports: {known}")
            else:
                out.append(s.ports[pn])
    if problems:
        raise PortError(problems, context="network")
    dims = {p.dim for p in nports + eports}
    if len(dims) > 1:
        detail = ", ".join(f"{_pname(p)}: {p.dim}" for p in nports + eports)
        raise PortError(f"network: node and edge ports must share one dimension; found {detail}")
    k = dims.pop() if dims else 1
    if N > 1 and not is_connected(B):
        warnings.warn(
            f"network {name!r}: the graph is not connected; "
            "consensus/formation objectives need a connected graph",
            PHSymWarning,
            stacklevel=2,
        )
    Gamma = sp.zeros(N * k + M * k)  # [[0, -B (x) I_k], [B^T (x) I_k, 0]], filled from B's nonzeros
    for i, j, b in _sym.nonzero_items(B):
        for r in range(k):
            Gamma[i * k + r, N * k + j * k + r] = -b
            Gamma[N * k + j * k + r, i * k + r] = b
    coupling = Coupling(tuple(nports + eports), Gamma)
    used = {(p.owner, p.name): 1 for p in nports + eports}
    parts = node_sys + edge_sys
    names = [s.name for s in parts]
    dup = sorted({n for n in names if names.count(n) > 1})
    states = [x for s in parts for x in s.states]
    dup_states = sorted({str(x) for x in states if states.count(x) > 1})
    if dup or dup_states:
        raise ModelError(
            ([f"component names repeat: {dup}"] if dup else [])
            + (
                [
                    f"state symbols repeat across components: {dup_states} (give each part its own "
                    "symbols with phsym.rename(part, suffix), or pass one PHSystem per type to "
                    "phsym.network without unrolled=True, which namespaces every element's states)"
                ]
                if dup_states
                else []
            ),
            context="network",
        )
    return _assemble(parts, [coupling], used, name, extra={"incidence": sp.ImmutableMatrix(B), "port_dim": k})


def _replicate(spec: Any, count: int, label: str, problems: list[str]) -> list[PHSystem]:
    if isinstance(spec, PHSystem):
        return [spec] * count
    if isinstance(spec, Sequence) and not isinstance(spec, str):
        out = list(spec)
        if len(out) != count:
            problems.append(f"{label}: the incidence matrix has {count} {label}, found {len(out)} systems")
        bad = [type(s).__name__ for s in out if not isinstance(s, PHSystem)]
        if bad:
            problems.append(f"{label}: expected PHSystem objects, found {bad}")
        return out
    problems.append(f"{label}: expected a PHSystem or a sequence of them, found {type(spec).__name__}")
    return []


def _instances(group: list[PHSystem], every_shared: bool = False) -> list[PHSystem]:
    """Rename with their 1-based index the systems that occur more than once (by identity),
    and a system whose states share a name with such a system's (three copies of an agent and
    one leaky agent of the same symbols were q_1, q_2, q_3 and q: a user's counterexamples
    mixed p with p_1; now the fourth is q_4). Two systems used once each that share a state
    name are left as they are (the composition refuses them, as before), unless
    ``every_shared``: then every system whose state names another element's is renamed (the
    elements of a function that builds a fresh system per element, ``lambda i: agent()``)."""
    from collections import Counter

    ids = Counter(id(s) for s in group)
    if every_shared:
        count = Counter(x.name for s in group for x in s.states)
        shared = {n for n, c in count.items() if c > 1}
    else:
        shared = {x.name for s in group if ids[id(s)] > 1 for x in s.states}
    return [
        rename(s, str(i + 1)) if ids[id(s)] > 1 or any(x.name in shared for x in s.states) else s
        for i, s in enumerate(group)
    ]


# ---------------------------------------------------------------------------
# parameters and coordinates


def substitute(system: PHSystem, values: Mapping[sp.Symbol | str, Any], name: str | None = None) -> PHSystem:
    """Replace parameters by numbers or expressions.

    Keys must be parameters of the system (symbols, or their names); values may be numbers
    or expressions in parameters (symbols a value introduces become parameters). If every value provably
    satisfies the assumptions of the parameter it replaces (e.g. a positive mass gets a
    positive value), the structure proofs carry over; otherwise the result is re-proved.

    Examples
    --------
    >>> import sympy as sp
    >>> import phsym as ph
    >>> from phsym.models.components import mass_spring_damper
    >>> msd = mass_spring_damper()
    >>> m, k, c = msd.params
    >>> ph.substitute(msd, {m: 2, k: 3}).params
    (c,)
    """
    problems: list[str] = []
    if not isinstance(values, Mapping):
        raise PHSymTypeError(
            f"substitute: values must be a mapping symbol -> value, found {type(values).__name__}"
        )
    subs: dict[sp.Symbol, sp.Expr] = {}
    by_name = {x.name: x for x in system.params}
    for given, val in values.items():
        key = by_name.get(given) if isinstance(given, str) else given  # a name, as simulate takes
        if key not in system.params:
            alike = isinstance(given, sp.Symbol) and given.name in by_name
            problems.append(
                f"{given} is not a parameter of {system.name!r} (parameters: {_sym.names(system.params)})"
                + (
                    f"; the parameter {given.name} is another symbol (its assumptions differ)"
                    if alike
                    else ""
                )
            )
            continue
        if key in subs:
            problems.append(f"{key} is given twice (by symbol and by name)")
            continue
        e = _sym.as_expr(val, f"value for {key}", problems)
        if e is None:
            continue
        if e.free_symbols & set(system.states):
            problems.append(
                f"value for {key} depends on states {_sym.names(e.free_symbols & set(system.states))}"
            )
        notreal = [s for s in e.free_symbols if s.is_real is not True]
        if notreal:
            problems.append(f"value for {key}: symbols {_sym.names(notreal)} are not declared real")
        subs[key] = e
    if problems:
        raise ModelError(problems, context=f"substitute in {system.name!r}")
    new_params = [x for x in system.params if x not in subs]
    for e in subs.values():
        new_params.extend(s for s in _sym.sort_symbols(e.free_symbols) if s not in new_params)
    ports = [Port(p.name, p.g.xreplace(subs), p.inputs) for p in system.ports.values()]
    return _sealed(
        PHSystem(
            name=name or system.name,
            states=system.states,
            hamiltonian=system.hamiltonian.xreplace(subs),
            J=system.J.xreplace(subs),
            R=system.R.xreplace(subs),
            ports=ports,
            params=tuple(new_params),
            derivation=Substitution((system,), subs),
        )
    )


def change_coordinates(
    system: PHSystem,
    new_states: Sequence[sp.Symbol],
    old_in_new: Mapping[sp.Symbol, Any],
    name: str | None = None,
) -> PHSystem:
    r"""Express the system in new coordinates ``xi`` with ``x = phi(xi)``.

    With ``Phi = d phi / d xi`` (invertible): ``J' = Phi^{-1} J Phi^{-T}``,
    ``R' = Phi^{-1} R Phi^{-T}``, ``g' = Phi^{-1} g`` (all at ``x = phi(xi)``) and
    ``H'(xi) = H(phi(xi))``. Port outputs are unchanged. Congruence preserves
    skew-symmetry and semi-definiteness, so the proofs carry over.

    Raises
    ------
    ModelError
        If the mapping does not cover every state exactly, uses undeclared symbols, or its
        Jacobian cannot be shown invertible.

    Examples
    --------
    >>> import sympy as sp
    >>> import phsym as ph
    >>> from phsym.models.components import mass_spring_damper
    >>> msd = mass_spring_damper()
    >>> q, p = msd.states
    >>> Q, P = sp.symbols("Q P", real=True)
    >>> ph.change_coordinates(msd, (Q, P), {q: 2*Q, p: P}).J
    Matrix([
    [   0, 1/2],
    [-1/2,   0]])
    """
    if not isinstance(old_in_new, Mapping):
        raise ModelError(
            [
                f"old_in_new: expected a mapping from each old state to its expression in the new "
                f"states ({{q: 2*Q, ...}}), found {type(old_in_new).__name__}"
            ],
            context=f"change_coordinates of {system.name!r}",
        )
    if isinstance(new_states, (str, sp.Basic)) or not isinstance(new_states, Sequence):
        raise ModelError(
            [f"new_states: expected a sequence of sympy Symbols, found {type(new_states).__name__}"],
            context=f"change_coordinates of {system.name!r}",
        )
    problems: list[str] = []
    xi = tuple(new_states)
    for s in xi:
        if not isinstance(s, sp.Symbol) or s.is_real is not True:
            problems.append(f"new state {s!r} must be a real sympy Symbol")
    if len(set(xi)) != len(xi):
        problems.append(f"new states repeat: {xi}")
    if len(xi) != system.n:
        problems.append(f"{len(xi)} new states for {system.n} old states")
    missing = [x for x in system.states if x not in old_in_new]
    extra = [x for x in old_in_new if x not in system.states]
    if missing:
        problems.append(f"no expression for old states {_sym.names(missing)}")
    if extra:
        problems.append(f"{_sym.names(extra)} are not states of {system.name!r}")
    clash = set(xi) & set(system.params)
    if clash:
        problems.append(f"new states {_sym.names(clash)} are parameters")
    phi: dict[sp.Symbol, sp.Expr] = {}
    for x in system.states:
        if x in old_in_new:
            e = _sym.as_expr(old_in_new[x], f"expression for {x}", problems)
            if e is not None:
                free = e.free_symbols - set(xi) - set(system.params)
                if free:
                    problems.append(f"expression for {x}: symbols {_sym.names(free)} are free")
                phi[x] = e
    if problems:
        raise ModelError(problems, context=f"change_coordinates of {system.name!r}")
    Phi = sp.Matrix([[sp.diff(phi[x], s) for s in xi] for x in system.states])
    det = sp.simplify(Phi.det())
    from .prove import prove_positive

    if not (det.is_nonzero is True or prove_positive(det) or prove_positive(-det)):
        raise ModelError(
            f"cannot show the Jacobian of x = phi(xi) is invertible: det = {det} (must be provably nonzero)",
            context=f"change_coordinates of {system.name!r}",
        )
    Pinv = sp.simplify(Phi.inv())

    def tr(M: sp.MatrixBase) -> sp.ImmutableMatrix:
        return sp.ImmutableMatrix((Pinv * M.xreplace(phi) * Pinv.T).applyfunc(sp.cancel))

    ports = [
        Port(p.name, (Pinv * p.g.xreplace(phi)).applyfunc(sp.cancel), p.inputs) for p in system.ports.values()
    ]
    return _sealed(
        PHSystem(
            name=name or system.name,
            states=xi,
            hamiltonian=system.hamiltonian.xreplace(phi),
            J=tr(system.J),
            R=tr(system.R),
            ports=ports,
            params=system.params,
            derivation=CoordinateChange((system,), xi, phi, sp.ImmutableMatrix(Pinv)),
        )
    )
