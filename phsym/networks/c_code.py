"""C99 of a templated network (:func:`generate_network_c`): the per-type CasADi kernels and
``phsym/c/network*.in`` filled in; nothing depends on the graph or on N."""

from __future__ import annotations

from dataclasses import dataclass
from importlib import resources
from pathlib import Path
from string import Template

import casadi as ca
import sympy as sp

from .. import _sym
from ..casadi_export import c_prefix
from ..cnames import c_comment, c_string
from ..codegen import MAX_STEPS, _csv_field, _status_rows, _write_sources
from .c_inline import inline_c
from .casadi_map import _kernel_functions, _kernel_name, _structurally_nonzero
from .discrete_gradient import dg_kernel_functions
from .elements import EdgeKernel, NetworkTemplate, NodeKernel

__all__ = ["GeneratedNetworkC", "generate_network_c"]


#: status codes of the network C (the header lists them from here, so C and Python agree)
_NET_STATUS = {
    1: "Newton did not converge (reduce dt or raise newton_maxit)",
    2: "a state became NaN or infinite (reduce dt or use the implicit method)",
    3: "a Newton block is singular",
    4: "bad argument (dt <= 0, bad graph, non-finite state, unknown method or another graph's plan)",
}


@dataclass(frozen=True)
class GeneratedNetworkC:
    """Files written by :func:`generate_network_c` (independent of the graph)."""

    directory: Path
    prefix: str
    header: Path
    sources: tuple[Path, ...]
    main: Path


def generate_network_c(
    template: NetworkTemplate, directory: str | Path, *, prefix: str | None = None
) -> GeneratedNetworkC:
    """Write C99 for ``template``: kernels, network RHS / Jacobian / H over a run-time graph,
    and the fixed-step integrators. The files do not depend on the graph or on N.

    Examples
    --------
    >>> import tempfile
    >>> from phsym.models.formation import formation_template
    >>> gen = generate_network_c(formation_template(), tempfile.mkdtemp())
    >>> sorted(p.name for p in gen.directory.iterdir())
    ['formation_24.c', 'formation_24.h', 'formation_24_kernels.c', 'formation_24_kernels.h', \
'formation_24_main.c']
    """
    pre = c_prefix(template.name, prefix)
    k = _kernel_functions(template, pre)
    dg = dg_kernel_functions(template, pre)  # a template of pH types: also the discrete gradient
    k = k | (dg if dg is not None else _grad_kernels(k, template, pre))
    nz = _structurally_nonzero(template)
    s = template.sizes
    het = template.heterogeneous
    nks, eks = template.node_kernels, template.edge_kernels

    def table(kind: str, what: str, count: int) -> str:
        return ", ".join(f"{pre}_{_kernel_name(kind, i, het)}_{what}" for i in range(count))

    groups: tuple[tuple[str, tuple[str, ...], tuple[NodeKernel | EdgeKernel, ...]], ...] = (
        ("node", template.node_types, nks),
        ("edge", template.edge_types, eks),
    )
    types = "".join(
        f" * {kind} type {i}: {c_comment(name)} ({len(k.states)} states: "
        f"{c_comment(', '.join(x.name for x in k.states))})\n"
        for kind, names, kernels in groups
        for i, (name, k) in enumerate(zip(names, kernels, strict=True))
    )

    def idx(group: tuple[sp.Symbol, ...]) -> str:
        return ", ".join(str(template.params.index(x)) for x in group)

    subs = {
        "pre": pre,
        "PRE": pre.upper(),
        "name": c_comment(template.name),
        "max_steps": f"{MAX_STEPS}.0",
        "TYPES": types,
        "NTN": len(nks),
        "NTE": len(eks),
        "NX_NODE_T": ", ".join(str(len(k.states)) for k in nks),
        "NX_EDGE_T": ", ".join(str(len(k.states)) for k in eks),
        **{f"NODE_{w.upper()}": table("node", w, len(nks)) for w in ("H", "jac")},
        **{f"EDGE_{w.upper()}": table("edge", w, len(eks)) for w in ("H", "jac")},
        "NODE_GH": table("node", "grad_H", len(nks)),
        "EDGE_GH": table("edge", "grad_H", len(eks)),
        "FUSED_KERNELS": _fused_kernels(k, len(nks), len(eks), het),
        "NXN": s["nx_node"],
        "NA": s["n_coupling"],
        "NY": s["n_output"],
        "NXE": s["nx_edge"],
        "NP": len(template.shared_params),
        "NP_K": len(template.params),
        "NS": len(template.shared_params),
        "NPN": len(template.per_node),
        "NPE": len(template.per_edge),
        "SHARED_IDX": idx(template.shared_params) or "0",
        "PN_IDX": idx(template.per_node) or "0",
        "PE_IDX": idx(template.per_edge) or "0",
        "PARAMS": c_comment(
            ", ".join(x.name for x in template.shared_params)
            + "".join(f", {x.name}[N]" for x in template.per_node)
            + "".join(f", {x.name}[M]" for x in template.per_edge)
        ).lstrip(", "),
        "SZ_ARG": max(4, *(f.sz_arg() for f in k.values())),
        "SZ_RES": max(9, *(f.sz_res() for f in k.values())),
        "SZ_IW": max(1, *(f.sz_iw() for f in k.values())),
        "SZ_W": max(1, *(f.sz_w() for f in k.values())),
        **{f"NZ_{key.upper()}": int(v) for key, v in nz.items()},
        **_layout_subs(template, pre),
    }
    subs |= _dg_subs(subs, dg is not None, len(nks), len(eks), table)
    subs |= _solve_subs(subs)
    out = Path(directory)
    templates = (
        ("network.h.in", f"{pre}.h"),
        ("network.c.in", f"{pre}.c"),
        ("network_main.c.in", f"{pre}_main.c"),
    )
    _write_sources(out, pre, k.values(), templates, subs, f"network template {template.name!r}")
    return GeneratedNetworkC(
        out, pre, out / f"{pre}.h", (out / f"{pre}.c", out / f"{pre}_kernels.c"), out / f"{pre}_main.c"
    )


def _grad_kernels(k: dict, template: NetworkTemplate, pre: str) -> dict[str, ca.Function]:
    """Per element type ``<kind>_grad_H(x, p)``, the gradient of its energy kernel by CasADi's
    AD (``${pre}_energy`` sums grad H . f); a template of pH types has them already, from the
    discrete gradient's symbolic gradients."""
    out: dict[str, ca.Function] = {}
    het = template.heterogeneous
    for kind, count in (("node", len(template.node_kernels)), ("edge", len(template.edge_kernels))):
        for i in range(count):
            name = _kernel_name(kind, i, het)
            H = k[f"{name}_H"]
            x, p = ca.SX.sym("x", H.size1_in(0)), ca.SX.sym("p", H.size1_in(1))
            out[f"{name}_grad_H"] = ca.Function(f"{pre}_{name}_grad_H", [x, p], [ca.gradient(H(x, p), x)])
    return out


def _solve_subs(subs: dict) -> dict[str, str]:
    """The structured solve's C (``network_solve.c.in``) twice: for factor values in double
    (``solve_forward`` ...) and in float (``solve_forward_f`` ..., the BDF's single-precision
    factors)."""
    text = resources.files("phsym").joinpath("c", "network_solve.c.in").read_text()
    return {
        f"solve_{name}": Template(text).substitute(subs | {"T": t, "S": suffix})
        for name, t, suffix in (("double", "double", ""), ("single", "float", "_f"))
    }


def _dg_subs(subs: dict, ph_types: bool, ntn: int, nte: int, table) -> dict[str, str]:
    """The discrete gradient's C (``network_dg.c.in``, appended to ``<pre>.c``) and its
    declaration (``network_dg.h.in``, in ``<pre>.h``) for a template of pH types; empty
    otherwise, so the C of other templates is unchanged."""
    if not ph_types:
        return {"dg_code": "", "dg_decl": ""}
    own = {
        "NODE_EY": table("node", "dg_y", ntn),
        "NODE_EF": table("node", "dg_f", ntn),
        "EDGE_EF": table("edge", "dg_f", nte),
    }

    def fill(name: str) -> str:
        text = resources.files("phsym").joinpath("c", name).read_text()
        return Template(text).substitute(subs | own)

    return {"dg_code": fill("network_dg.c.in"), "dg_decl": fill("network_dg.h.in")}


#: the right-hand side's kernels inlined into the network C: (kind, what, inputs, outputs)
_FUSED = (
    ("node", "y", ("x", "p"), ("y",)),
    ("edge", "f", ("x", "yh", "yt", "p"), ("fe", "wh", "wt")),
    ("node", "f", ("x", "a", "p"), ("f",)),
)


def _fused_kernels(k: dict, n_node_types: int, n_edge_types: int, het: bool) -> str:
    """The RHS kernels of every type as ``static inline`` C (:func:`inline_c`), and per kernel
    a dispatcher ``<kind>_<what>(type, ...)`` (a direct call when there is one type)."""
    parts: list[str] = []
    for kind, what, ins, outs in _FUSED:
        count = n_node_types if kind == "node" else n_edge_types
        names = [f"{kind}_{what}_{i}" for i in range(count)]
        parts += [
            inline_c(k[f"{_kernel_name(kind, i, het)}_{what}"], names[i], ins, outs) for i in range(count)
        ]
        args = ", ".join((*ins, *outs))
        params = ", ".join(["int t", *(f"const double *{a}" for a in ins), *(f"double *{o}" for o in outs)])
        if count == 1:
            body = f"    (void)t;\n    {names[0]}({args});"
        else:
            cases = [f"    case {i}: {n}({args}); break;" for i, n in enumerate(names[:-1])]
            last = f"    default: {names[-1]}({args}); break;"
            body = "\n".join(["    switch (t) {", *cases, last, "    }"])
        parts.append(f"static inline void {kind}_{what}({params}) {{\n{body}\n}}")
    return "\n\n".join(parts)


def _layout_subs(template: NetworkTemplate, pre: str) -> dict[str, str]:
    """The header's status codes, and the example main's CSV header fields per element type
    (``<state>_<i>``, 1-based as :attr:`Network.state_names`): every type's state names in
    one array with per-type offsets and counts, each split into a head and a tail around the
    index so that a name CSV must quote stays one field."""

    def fields(kernels) -> dict[str, str]:
        heads: list[str] = []
        tails: list[str] = []
        offsets: list[str] = []
        counts: list[str] = []
        names: list[str] = []
        assume: list[str] = []
        for k in kernels:
            offsets.append(str(len(heads)))
            counts.append(str(len(k.states)))
            for st in k.states:
                quoted = _csv_field(st.name + "_") != st.name + "_"
                heads.append(c_string(_csv_field(st.name + "_")[:-1] if quoted else st.name + "_"))
                tails.append(c_string('"' if quoted else ""))
                names.append(c_string(st.name))
                assume.append(str(_sym.assumption_bits(st)))
        if not heads:  # C99 has no empty initialiser; no state reads them
            heads, tails, names, assume = ['""'], ['""'], ['""'], ["0"]
        return {
            "heads": ", ".join(heads),
            "tails": ", ".join(tails),
            "names": ", ".join(names),
            "assume": ", ".join(assume),
            "n": str(len(heads)),
            "offsets": ", ".join(offsets),
            "counts": ", ".join(counts),
        }

    def params(group: tuple[sp.Symbol, ...], key: str, size: str) -> dict[str, str]:
        """The assumption masks and names of a group of parameters (the example main checks the
        values it reads against them)."""
        return {
            f"{key}_assume": ", ".join(str(_sym.assumption_bits(x)) for x in group) or "0",
            f"{key}_names": ", ".join(c_string(x.name) for x in group) or "0",
            f"{size}_or1": str(max(1, len(group))),
        }

    node, edge = fields(template.node_kernels), fields(template.edge_kernels)
    return {
        "domain_check": _sym.c_domain_check(),
        **params(template.shared_params, "p", "np"),
        **params(template.per_node, "pn", "npn"),
        **params(template.per_edge, "pe", "npe"),
        "status_rows": _status_rows(pre, _NET_STATUS),
        **{f"node_{key}": v for key, v in node.items()},
        **{f"edge_{key}": v for key, v in edge.items()},
    }
