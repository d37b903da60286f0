"""CasADi SX functions as ``static inline`` C99 (the fused RHS kernels of the network C).

CasADi's generator gives every function the calling convention ``f(arg, res, iw, w, mem)``:
pointer arrays built per call, a null test per input and output entry, and (in the network C)
a call through a table of function pointers per element. For the right-hand side, which is
evaluated at every Newton iteration, :func:`inline_c` prints the same SX algorithm (CasADi's
instruction list, each operation printed by :func:`casadi.print_operator`) as a function of
plain ``restrict`` arrays in the network's own translation unit, so the compiler inlines it
into the loops over nodes and edges. The result is the same arithmetic in the same order as
CasADi's generated code.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import casadi as ca

from ..casadi_export import ExportError

__all__ = ["inline_c"]

#: operations whose C is not CasADi's printed form (or that C99 lacks)
_SPECIAL = {ca.OP_SQ: "({0} * {0})", ca.OP_SIGN: "(({0}) > 0 ? 1.0 : (({0}) < 0 ? -1.0 : ({0})))"}
_UNSUPPORTED = {ca.OP_ERFINV: "erfinv", ca.OP_PRINTME: "printme"}


def _literal(v: float) -> str:
    if math.isnan(v):
        return "NAN"
    if math.isinf(v):
        return "INFINITY" if v > 0 else "(-INFINITY)"
    s = repr(float(v))  # the shortest text that reads back as v
    if not any(c in s for c in ".en"):
        s += ".0"
    return f"({s})" if s.startswith("-") else s


def _operation(op: int, args: list[str]) -> str:
    if op in _SPECIAL:
        return _SPECIAL[op].format(*args)
    if op in _UNSUPPORTED:
        raise ExportError(f"operation {_UNSUPPORTED[op]!r} has no C99 form in the fused network kernels")
    a, b = ca.SX.sym("a"), ca.SX.sym("b")
    e = ca.SX.binary(op, a, b) if len(args) == 2 else ca.SX.unary(op, a)
    return ca.print_operator(e, args)


def inline_c(f: ca.Function, name: str, inputs: Sequence[str], outputs: Sequence[str]) -> str:
    """``static inline void name(const double *restrict <input>, ..., double *restrict <output>,
    ...)``: the SX function ``f`` (dense column-vector inputs and outputs) as straight-line C.
    Every output entry is written (structural zeros as 0.0); unused inputs and outputs without
    entries are cast to void.

    Examples
    --------
    >>> x = ca.SX.sym("x", 2)
    >>> f = ca.Function("f", [x], [ca.vertcat(ca.sin(x[0]) * x[1], ca.SX(1, 1))])  # o[1]: a structural 0
    >>> print(inline_c(f, "k", ["x"], ["o"]))
    static inline void k(const double *restrict x, double *restrict o) {
        double w0, w1;
        w0 = x[0];
        w0 = sin(w0);
        w1 = x[1];
        w0 = (w0*w1);
        o[0] = w0;
        o[1] = 0.0;
    }
    """
    if not f.is_a("SXFunction"):
        raise ExportError(f"{f.name()}: only SX functions can be inlined")
    if len(inputs) != f.n_in() or len(outputs) != f.n_out():
        raise ExportError(f"{f.name()}: {f.n_in()} inputs and {f.n_out()} outputs, not the names given")
    for i in range(f.n_in()):
        if not (f.sparsity_in(i).is_dense() and f.sparsity_in(i).size2() <= 1):
            raise ExportError(f"{f.name()}: input {i} is not a dense column vector")
    for i in range(f.n_out()):
        if f.sparsity_out(i).size2() > 1:
            raise ExportError(f"{f.name()}: output {i} is not a column vector")
    rows = [f.sparsity_out(i).row() for i in range(f.n_out())]
    written = [[False] * f.sparsity_out(i).size1() for i in range(f.n_out())]
    used_in = [False] * f.n_in()
    body: list[str] = []
    n_work = 0
    for k in range(f.n_instructions()):
        op = f.instruction_id(k)
        out, arg = f.instruction_output(k), f.instruction_input(k)
        if op == ca.OP_OUTPUT:
            o, nz = out
            r = rows[o][nz]
            written[o][r] = True
            body.append(f"{outputs[o]}[{r}] = w{arg[0]};")
            continue
        n_work = max(n_work, out[0] + 1)
        if op == ca.OP_INPUT:
            used_in[arg[0]] = True
            rhs = f"{inputs[arg[0]]}[{arg[1]}]"
        elif op == ca.OP_CONST:
            rhs = _literal(f.instruction_constant(k))
        elif op == ca.OP_ASSIGN:
            rhs = f"w{arg[0]}"
        elif len(arg) in (1, 2):
            rhs = _operation(op, [f"w{a}" for a in arg])
        else:
            raise ExportError(f"{f.name()}: operation {op} cannot be inlined")
        body.append(f"w{out[0]} = {rhs};")
    for o, w in enumerate(written):
        body += [f"{outputs[o]}[{r}] = 0.0;" for r, done in enumerate(w) if not done]
    params = [f"const double *restrict {a}" for a in inputs] + [f"double *restrict {o}" for o in outputs]
    head = [f"double {', '.join(f'w{i}' for i in range(n_work))};"] if n_work else []
    head += [f"(void){a};" for a, used in zip(inputs, used_in, strict=True) if not used]
    head += [f"(void){o};" for o, w in zip(outputs, written, strict=True) if not w]  # no entries
    lines = [f"static inline void {name}({', '.join(params)}) {{", *(f"    {s}" for s in head + body), "}"]
    return "\n".join(lines)
