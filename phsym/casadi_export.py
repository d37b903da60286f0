"""Export of a :class:`~phsym.PHSystem` to CasADi functions.

The translation from sympy to CasADi ``SX`` is explicit: every supported sympy node has a
rule, and anything else raises :class:`ExportError` naming the function. ``log(cosh(u))``
is rewritten as ``|u| + log1p(exp(-2|u|)) - log 2``, which is exact and does not overflow
for large ``|u|``.
"""

from __future__ import annotations

import re
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import casadi as ca
import sympy as sp

from . import _sym
from .cnames import c_identifier, check_c_identifier, unique_identifiers
from .errors import PHSymError
from .system import PHSystem
from .vector_field import VectorField

__all__ = ["CasadiModel", "ExportError", "output_labels", "sympy_to_casadi", "to_casadi"]


class ExportError(PHSymError, ValueError):
    """An expression or system cannot be exported (unsupported function, free symbols)."""


_UNARY = {
    sp.sin: ca.sin,
    sp.cos: ca.cos,
    sp.tan: ca.tan,
    sp.asin: ca.asin,
    sp.acos: ca.acos,
    sp.atan: ca.atan,
    sp.sinh: ca.sinh,
    sp.cosh: ca.cosh,
    sp.tanh: ca.tanh,
    sp.asinh: ca.asinh,
    sp.acosh: ca.acosh,
    sp.atanh: ca.atanh,
    sp.exp: ca.exp,
    sp.Abs: ca.fabs,
    sp.sign: ca.sign,
    sp.floor: ca.floor,
    sp.ceiling: ca.ceil,
    sp.erf: ca.erf,
}
SUPPORTED = sorted(
    [f.__name__ for f in _UNARY]
    + ["log", "sqrt", "Pow", "atan2", "Min", "Max", "Heaviside", "Piecewise", "sec", "csc", "cot"]
)


def sympy_to_casadi(expr: sp.Expr, mapping: Mapping[sp.Symbol, ca.SX], _memo: dict | None = None) -> ca.SX:
    """Translate a sympy expression into CasADi SX, with ``mapping`` for its symbols.

    Raises
    ------
    ExportError
        For a symbol without a mapping ("free") or an unsupported function.

    Examples
    --------
    >>> import casadi as ca, sympy as sp
    >>> x = sp.Symbol("x", real=True); X = ca.SX.sym("x")
    >>> f = ca.Function("f", [X], [sympy_to_casadi(sp.log(sp.cosh(x)), {x: X})])
    >>> round(float(f(800.0)), 6)   # no overflow: log(cosh(800)) = 800 - log 2
    799.306853
    """
    memo = {} if _memo is None else _memo
    return _tr(sp.sympify(expr), mapping, memo)


def _tr(e: sp.Basic, mp: Mapping, memo: dict) -> ca.SX:
    hit = memo.get(e)
    if hit is not None:
        return hit
    out = _tr_node(e, mp, memo)
    memo[e] = out
    return out


def _tr_node(e: sp.Basic, mp: Mapping, memo: dict) -> ca.SX:
    if e.is_Symbol:
        if e not in mp:
            raise ExportError(f"symbol {e} is free (not a state, input or parameter)")
        return mp[e]
    if e.is_Number or e in (sp.pi, sp.E):
        if e.has(sp.nan, sp.zoo, sp.oo, -sp.oo) or not e.is_real:
            raise ExportError(f"constant {e} is not a finite real number")
        return ca.SX(float(e))
    if e.is_Add:
        terms = [_tr(a, mp, memo) for a in e.args]
        out = terms[0]
        for t in terms[1:]:
            out = out + t
        return out
    if e.is_Mul:
        args = list(e.args)
        # sinh(u) / cosh(u) -> tanh(u): one call instead of two, and no inf/inf for |u| > 710
        for a in list(args):
            if isinstance(a, sp.sinh) and sp.Pow(sp.cosh(a.args[0]), -1) in args:
                args.remove(a)
                args.remove(sp.Pow(sp.cosh(a.args[0]), -1))
                args.append(sp.tanh(a.args[0]))
        if len(args) == 1:
            return _tr(args[0], mp, memo)
        facs = [_tr(a, mp, memo) for a in args]
        out = facs[0]
        for f in facs[1:]:
            out = out * f
        return out
    if e.is_Pow:
        base, ex = e.args
        b = _tr(base, mp, memo)
        if ex == sp.Rational(1, 2):
            return ca.sqrt(b)
        if ex == -sp.Rational(1, 2):
            return 1 / ca.sqrt(b)
        if ex.is_Integer:
            n = int(ex)
            if n == -1:
                return 1 / b
            if 0 < abs(n) <= 4:
                out = b
                for _ in range(abs(n) - 1):
                    out = out * b
                return out if n > 0 else 1 / out
            return ca.power(b, n) if n > 0 else 1 / ca.power(b, -n)
        return ca.power(b, _tr(ex, mp, memo))
    if isinstance(e, sp.log):
        (arg,) = e.args
        if isinstance(arg, sp.cosh):
            a = ca.fabs(_tr(arg.args[0], mp, memo))
            return a + ca.log1p(ca.exp(-2 * a)) - float(sp.log(2))
        return ca.log(_tr(arg, mp, memo))
    if isinstance(e, sp.sec):
        return 1 / ca.cos(_tr(e.args[0], mp, memo))
    if isinstance(e, sp.csc):
        return 1 / ca.sin(_tr(e.args[0], mp, memo))
    if isinstance(e, sp.cot):
        return 1 / ca.tan(_tr(e.args[0], mp, memo))
    if isinstance(e, sp.atan2):
        return ca.atan2(_tr(e.args[0], mp, memo), _tr(e.args[1], mp, memo))
    if isinstance(e, (sp.Min, sp.Max)):
        op = ca.fmin if isinstance(e, sp.Min) else ca.fmax
        args = [_tr(a, mp, memo) for a in e.args]
        out = args[0]
        for a in args[1:]:
            out = op(out, a)
        return out
    if isinstance(e, sp.Piecewise):
        return _piecewise(e, mp, memo)
    if isinstance(e, sp.Heaviside):  # the derivative of Max and Min (a one-sided spring's grad H)
        a = _tr(e.args[0], mp, memo)
        h0 = _tr(e.args[1] if len(e.args) > 1 else sp.S.Half, mp, memo)
        return ca.if_else(a > 0, 1, ca.if_else(a < 0, 0, h0))
    if isinstance(e, (sp.Rel, sp.And, sp.Or, sp.Not)) or e in (sp.true, sp.false):
        return _condition(e, mp, memo)
    for f, cf in _UNARY.items():
        if isinstance(e, f):
            return cf(_tr(e.args[0], mp, memo))
    name = type(e).__name__
    raise ExportError(
        f"sympy function {name!r} (in {e}) is not supported by the CasADi export; "
        f"supported: {', '.join(SUPPORTED)}"
    )


def _piecewise(e: sp.Piecewise, mp: Mapping, memo: dict) -> ca.SX:
    pieces = list(e.args)
    expr_last, cond_last = pieces[-1]
    if cond_last != sp.true:
        raise ExportError(f"Piecewise {e} has no otherwise-branch (last condition must be True)")
    out = _tr(expr_last, mp, memo)
    for ex, cond in reversed(pieces[:-1]):
        out = ca.if_else(_condition(cond, mp, memo), _tr(ex, mp, memo), out)
    return out


def _condition(c: sp.Basic, mp: Mapping, memo: dict) -> ca.SX:
    if c == sp.true:
        return ca.SX(1)
    if c == sp.false:
        return ca.SX(0)
    if isinstance(c, sp.And):
        return (
            ca.logic_and(*[_condition(a, mp, memo) for a in c.args[:2]])
            if len(c.args) == 2
            else _fold(ca.logic_and, c, mp, memo)
        )
    if isinstance(c, sp.Or):
        return (
            ca.logic_or(*[_condition(a, mp, memo) for a in c.args[:2]])
            if len(c.args) == 2
            else _fold(ca.logic_or, c, mp, memo)
        )
    if isinstance(c, sp.Not):
        return ca.logic_not(_condition(c.args[0], mp, memo))
    lhs, rhs = (_tr(a, mp, memo) for a in c.args)
    ops = {
        sp.StrictLessThan: lambda a, b: a < b,
        sp.LessThan: lambda a, b: a <= b,
        sp.StrictGreaterThan: lambda a, b: a > b,
        sp.GreaterThan: lambda a, b: a >= b,
        sp.Eq: lambda a, b: a == b,
        sp.Ne: lambda a, b: a != b,
    }
    for cls, op in ops.items():
        if isinstance(c, cls):
            return op(lhs, rhs)
    raise ExportError(f"condition {c} is not supported by the CasADi export")


def _fold(op, c, mp, memo):
    args = [_condition(a, mp, memo) for a in c.args]
    out = args[0]
    for a in args[1:]:
        out = op(out, a)
    return out


@dataclass(frozen=True, eq=False)
class CasadiModel:
    """CasADi functions of a pH system. Inputs ``x`` (states), ``u`` (all port inputs,
    port by port), ``p`` (parameters, in ``params`` order) -- parameters are run-time inputs.

    Attributes
    ----------
    f : casadi.Function
        ``(x, u, p) -> xdot``.
    jac_f : casadi.Function
        ``(x, u, p) -> df/dx`` (sparse).
    jac_u : casadi.Function
        ``(x, u, p) -> df/du`` (sparse, n x m; n x 0 for a VectorField, which has no inputs).
    H, grad_H : casadi.Function
        ``(x, p) -> H``, ``(x, p) -> dH/dx``.
    dHdt : casadi.Function
        ``(x, u, p) -> dH/dt = -grad H^T R grad H + y^T u``.
    dissipation, supply : casadi.Function or None
        ``(x, p) -> grad H^T R grad H`` and ``(x, u, p) -> y^T u`` (None for a VectorField).
    JR, g : casadi.Function or None
        ``(x, p) -> J - R`` (n x n) and ``(x, p) -> [g_1 ... g_k]`` (n x m) (None for a
        VectorField).
    outputs : dict of casadi.Function
        Port name -> ``(x, p) -> y``.
    y : casadi.Function
        ``(x, u, p) -> y``: the outputs ``y = g^T grad H`` of all ports, stacked port by
        port in ``system.ports`` order (no feed-through: ``u`` does not enter; it is an
        input so that ``y`` has the signature of ``f``). Empty (0 x 1) for a VectorField.
    output_labels : tuple of str
        The name of each entry of ``y`` (see :func:`output_labels`), the python-control
        output names of :func:`phsym.to_control`.

    Examples
    --------
    >>> from phsym.models.components import mass_spring_damper
    >>> model = to_casadi(mass_spring_damper())   # params (m, k, c)
    >>> model.y.name_in(), model.y.name_out(), model.output_labels
    (['x', 'u', 'p'], ['y'], ('y_force',))
    >>> float(model.y([1.0, 2.0], [0.0], [2.0, 3.0, 0.5]))   # y = p/m
    1.0
    >>> model.jac_u([1.0, 2.0], [0.0], [2.0, 3.0, 0.5]).full().ravel().tolist()   # df/du = g
    [0.0, 1.0]
    """

    system: PHSystem | VectorField
    f: ca.Function
    jac_f: ca.Function
    H: ca.Function
    grad_H: ca.Function
    dHdt: ca.Function
    dissipation: ca.Function | None
    supply: ca.Function | None
    JR: ca.Function | None
    g: ca.Function | None
    outputs: Mapping[str, ca.Function]
    jac_u: ca.Function
    y: ca.Function
    output_labels: tuple[str, ...]

    @property
    def is_ph(self) -> bool:
        """Whether the pH structure (J - R, g, dissipation, supply) is available."""
        return self.JR is not None

    @property
    def nx(self) -> int:
        return self.system.n

    @property
    def nu(self) -> int:
        return len(self.system.inputs)

    @property
    def np(self) -> int:
        return len(self.system.params)


def c_prefix(name: str, prefix: str | None) -> str:
    """The C prefix of exported functions: ``prefix`` if given (it must be a C identifier that
    is neither a keyword nor reserved, see :func:`phsym.cnames.check_c_identifier`), else
    ``name`` made an identifier."""
    return c_identifier(name) if prefix is None else check_c_identifier(prefix)


def output_labels(system: PHSystem | VectorField) -> tuple[str, ...]:
    """The names of the stacked port outputs (:attr:`CasadiModel.y`), port by port:
    ``y_<port>`` for a one-dimensional port, ``y_<port>_<k>`` (k = 0, 1, ...) otherwise;
    characters other than letters, digits and ``_`` become ``_``. A VectorField has none.

    Examples
    --------
    >>> import sympy as sp
    >>> from phsym import PHSystem
    >>> q1, q2 = sp.symbols("q1 q2", real=True)
    >>> s = PHSystem("two", (q1, q2), (q1**2 + q2**2) / 2, J=[[0, 1], [-1, 0]], R=[[0, 0], [0, 0]],
    ...              ports={"a.b": [[1], [0]], "c": [[1, 0], [0, 1]]})
    >>> output_labels(s)
    ('y_a_b', 'y_c_0', 'y_c_1')
    """
    if isinstance(system, VectorField):
        return ()
    out: list[str] = []
    for pt in system.ports.values():
        base = "y_" + re.sub(r"[^0-9A-Za-z_]", "_", pt.name)
        out.extend([base] if pt.dim == 1 else [f"{base}_{k}" for k in range(pt.dim)])
    return tuple(out)


def _core_functions(pre, x, u, p, xdot, H, grad, dHdt, y) -> dict[str, ca.Function]:
    """The functions every exported model has: f, its Jacobians, H, grad H, dH/dt, y."""
    xup, xp = [x, u, p], [x, p]
    return {
        "f": ca.Function(f"{pre}_f", xup, [xdot], ["x", "u", "p"], ["xdot"]),
        "jac_f": ca.Function(f"{pre}_jac_f", xup, [ca.jacobian(xdot, x)], ["x", "u", "p"], ["jac"]),
        "jac_u": ca.Function(f"{pre}_jac_u", xup, [ca.jacobian(xdot, u)], ["x", "u", "p"], ["jac"]),
        "y": ca.Function(f"{pre}_y", xup, [y], ["x", "u", "p"], ["y"]),
        "H": ca.Function(f"{pre}_H", xp, [H], ["x", "p"], ["H"]),
        "grad_H": ca.Function(f"{pre}_grad_H", xp, [grad], ["x", "p"], ["grad_H"]),
        "dHdt": ca.Function(f"{pre}_dHdt", xup, [dHdt], ["x", "u", "p"], ["dHdt"]),
    }


def _vector_field_model(vf: VectorField, pre: str) -> CasadiModel:
    x = ca.SX.sym("x", vf.n)
    u = ca.SX.sym("u", 0)
    p = ca.SX.sym("p", len(vf.params))
    mp = {s: x[i] for i, s in enumerate(vf.states)}
    mp.update({s: p[i] for i, s in enumerate(vf.params)})
    memo: dict = {}
    xdot = ca.vertcat(*[_tr(e, mp, memo) for e in vf.field])
    H = ca.SX(0) if vf.hamiltonian is None else _tr(vf.hamiltonian, mp, memo)
    grad = ca.vertcat(*[_tr(e, mp, memo) for e in vf.grad_H])
    return CasadiModel(
        system=vf,
        **_core_functions(pre, x, u, p, xdot, H, grad, ca.mtimes(grad.T, xdot), ca.SX(0, 1)),
        dissipation=None,
        supply=None,
        JR=None,
        g=None,
        outputs={},
        output_labels=(),
    )


def to_casadi(system: PHSystem | VectorField, prefix: str | None = None) -> CasadiModel:
    """CasADi functions for the vector field, H, dH/dt, grad H, the Jacobian and the outputs.

    Parameters
    ----------
    system : PHSystem
    prefix : str, optional
        Prefix of the function names (default: the system name made a C identifier). A
        given prefix must be a C identifier, not a keyword and not reserved.

    Examples
    --------
    >>> from phsym.models.components import mass_spring_damper
    >>> model = to_casadi(mass_spring_damper())
    >>> model.f.name_in(), model.f.name_out()
    (['x', 'u', 'p'], ['xdot'])
    >>> float(model.H([1.0, 2.0], [2.0, 3.0, 0.5]))   # p^2/2m + k q^2/2 = 1 + 1.5
    2.5
    """
    pre = c_prefix(system.name, prefix)
    if isinstance(system, VectorField):
        return _vector_field_model(system, pre)
    x = ca.SX.sym("x", system.n)
    u = ca.SX.sym("u", len(system.inputs))
    p = ca.SX.sym("p", len(system.params))
    mp = {s: x[i] for i, s in enumerate(system.states)}
    mp.update({s: u[i] for i, s in enumerate(system.inputs)})
    mp.update({s: p[i] for i, s in enumerate(system.params)})
    memo: dict = {}

    def mat(M: sp.MatrixBase) -> ca.SX:
        out = ca.SX(M.rows, M.cols)
        for i, j, e in _sym.nonzero_items(M):
            out[i, j] = _tr(e, mp, memo)
        return out

    grad = mat(system.grad_H)
    JR = mat(system.J - system.R)
    R = mat(system.R)
    G = mat(sp.Matrix.hstack(*[pt.g for pt in system.ports.values()])) if system.ports else ca.SX(system.n, 0)
    H = _tr(system.hamiltonian, mp, memo)
    xdot = ca.mtimes(JR, grad) + (ca.mtimes(G, u) if system.ports else 0)
    y = ca.mtimes(G.T, grad) if system.ports else ca.SX(0, 1)
    dissip = ca.mtimes(grad.T, ca.mtimes(R, grad))
    supply = ca.mtimes(y.T, u) if system.ports else ca.SX(0)
    outs = {}
    port_ids = unique_identifiers((pt.name for pt in system.ports.values()), "port")
    for pt in system.ports.values():
        yp = mat(pt.g.T) @ grad
        outs[pt.name] = ca.Function(f"{pre}_y_{port_ids[pt.name]}", [x, p], [yp], ["x", "p"], ["y"])
    xup, xp = [x, u, p], [x, p]
    return CasadiModel(
        system=system,
        **_core_functions(pre, x, u, p, xdot, H, grad, -dissip + supply, y),
        dissipation=ca.Function(f"{pre}_dissipation", xp, [dissip], ["x", "p"], ["dissipation"]),
        supply=ca.Function(f"{pre}_supply", xup, [supply], ["x", "u", "p"], ["supply"]),
        JR=ca.Function(f"{pre}_JR", xp, [JR], ["x", "p"], ["JR"]),
        g=ca.Function(f"{pre}_g", xp, [G], ["x", "p"], ["g"]),
        outputs=outs,
        output_labels=output_labels(system),
    )


def param_vector(
    system: PHSystem | VectorField, params: Mapping[sp.Symbol | str, float] | Sequence[float] | None
) -> list[float]:
    """Parameter values in ``system.params`` order, from a mapping (symbol or name -> value).

    Raises
    ------
    ExportError
        Missing or unknown parameters, non-finite values.
    """
    import math

    names = [s.name for s in system.params]
    if params is None:
        params = {}
    if not isinstance(params, Mapping):
        vals = [float(v) for v in params]
        if len(vals) != len(names):
            raise ExportError(f"params: expected {len(names)} values ({', '.join(names)}), found {len(vals)}")
    else:
        by_name: dict[str, Any] = {}
        keys: dict[str, list[tuple[Any, Any]]] = {}
        for k, v in params.items():
            key = k.name if isinstance(k, sp.Symbol) else str(k)
            by_name[key] = v
            keys.setdefault(key, []).append((k, v))
        unknown = sorted(set(by_name) - set(names))
        missing = [n for n in names if n not in by_name]
        problems = []
        # a symbol and its name (or two symbols of one name) with different values: which one
        # is meant is not for phsym to guess
        for key, given in keys.items():
            if len(given) > 1 and not all(_same_value(v, given[0][1]) for _, v in given):
                problems.append(
                    f"params: {key} is given {len(given)} times with different values "
                    f"({', '.join(f'{k!r}: {v!r}' for k, v in given)})"
                )
        if unknown:
            problems.append(f"params: unknown parameters {unknown} (the system has {names})")
        if missing:
            problems.append(f"params: no value for {missing}")
        if problems:
            raise ExportError(problems)
        vals = [float(by_name[n]) for n in names]
    bad = [n for n, v in zip(names, vals, strict=True) if not math.isfinite(v)]
    if bad:
        raise ExportError(f"params: values of {bad} are not finite")
    check_assumptions(system.params, vals)
    return vals


def _same_value(a: Any, b: Any) -> bool:
    try:
        return float(a) == float(b)
    except (TypeError, ValueError):
        return a is b


def check_assumptions(symbols: Sequence[sp.Symbol], values: Sequence[float], label: str = "params") -> None:
    """Values must satisfy the declared assumptions of their symbols (a mass declared
    ``positive`` cannot be 0 or -1; a state declared ``positive`` cannot start at -1): the
    proofs were made under them. ``label`` names the argument in the message (``params``,
    ``x0``).

    Raises
    ------
    ExportError
        Naming every symbol whose value violates its assumption.
    """
    problems = [
        f"{label}: {s.name} = {float(v)!r} violates its assumption {flag} (proofs use it)"
        for s, v in zip(symbols, values, strict=True)
        if (flag := _sym.domain_violation(s, float(v))) is not None
    ]
    if problems:
        raise ExportError(problems)
