"""Templated networks from pH parts, and their proofs for *every* graph.

:func:`ph_template` turns a verified agent and a verified coupling (two
:class:`~phsym.PHSystem` s and the ports that connect them) into a
:class:`~phsym.NetworkTemplate`: the node kernel is the agent's pH vector field with its port
input as the coupling input, the edge kernel the coupling's, wired as :func:`phsym.network`
wires them (``u_edge = y_head - y_tail``, ``u_node = -sum_head y_edge + sum_tail y_edge``).
The template then exports to CasADi and C at any N with code whose size does not depend on N.

:func:`verify_network` proves a templated :class:`~phsym.Network` without unrolling it:

- a template made by :func:`ph_template` (and still exactly what it made, checked like a
  derivation) is proved from the two types' own proofs, once each, plus the fact that the
  ``(B kron I)`` interconnection is skew for every incidence matrix ``B``; what it takes of
  a type is its dissipation inequality ``dH/dt <= y^T u`` (a type whose ``R >= 0`` is refuted
  while that inequality is proved, ``R`` indefinite only where ``grad H`` never points, is no
  counterexample to the network; nor, with the inequality undecided, a refutation: the network
  is then INCONCLUSIVE);
- a hand-written template is proved by four kernel-level facts which together give
  ``dH/dt <= 0`` for every graph: the node field is affine in its coupling input,
  ``f_n = f0(x) + G(x) a``; its output is the conjugate one, ``h_n = G^T grad H_n``; the node
  drift dissipates, ``grad H_n . f0 <= 0``; and every edge dissipates what it exchanges,
  ``y_h . w_h + y_t . w_t + grad H_e . f_e <= 0`` for all ``x_e, y_h, y_t``. Then
  ``dH/dt = sum_i grad H_n . f0(x_i) + sum_j (y_h . w_h + y_t . w_t + grad H_e . f_e) <= 0``.
  When a fact fails, the one-edge network of the network's types (one node, for a network
  without edges) is searched for a counterexample (a genuine one: that graph is a network of
  those types); otherwise the verdict is INCONCLUSIVE and names
  the kernel and the fact.

The edge fact is proved for all real ``y_h, y_t``: the port symbols carry no assumption
beyond ``real`` (:class:`~phsym.NetworkTemplate` refuses one), since they stand for node
outputs of any value. The facts about states are proved on the states' declared domain (their
sympy assumptions), which every copy in the network keeps (:attr:`Network.states`); the
certificate then names that domain and says that its invariance under the flow is not proved.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import replace

import numpy as np
import sympy as sp

from . import _sym
from ._deadline import DEFAULT_TIME_LIMIT
from .errors import PHSymTypeError
from .networks.elements import EdgeKernel, NetworkTemplate, NodeKernel, _kernel_symbols, _restriction
from .networks.from_ph import _source_of, network, ph_template
from .networks.graph import Graph
from .networks.network import Network
from .prove import DEFAULT_SAMPLES
from .results import Certificate, CheckResult, Status, VerificationResult
from .system import PHSystem
from .verify import REAL

__all__ = ["network", "ph_template", "verify_network", "verify_template"]


# ---------------------------------------------------------------------------- proofs

CLAIM = "dH/dt <= 0 on every graph"
CLAIM_INPUTS = "dH/dt <= y^T u (the external inputs) on every graph"


def _claim(net: Network) -> str:
    """The network's claim: ``dH/dt <= 0`` without external inputs, else passivity with respect
    to them (``y`` the inputs' conjugate outputs). A template whose node types declare inputs
    claims passivity even on a network that takes none (they are then zero, and the claim
    holds with ``y^T u = 0``): the proof is about the template."""
    return CLAIM_INPUTS if net.template.input_symbols else CLAIM


def verify_network(
    net: Network,
    *,
    require_lower_bound: bool = False,
    samples: int = DEFAULT_SAMPLES,
    time_limit: float | None = DEFAULT_TIME_LIMIT,
    _template: bool = False,
) -> VerificationResult:
    """Verify a templated network for every graph (see the module docstring).

    Called by :func:`phsym.verify` for a :class:`~phsym.Network`; the graph of ``net`` is
    not unrolled, so the work and the certificate do not depend on N. The proof is about the
    element types the network has: a type of its template that no node or edge takes is not
    verified (the certificate names it), and is no counterexample to the network
    (:func:`verify_template` verifies every type).
    """
    from .verify import lower_bound

    if not isinstance(net, Network):
        raise PHSymTypeError(f"verify_network: expected a Network, found {type(net).__name__}")
    t = net.template
    # a network is verified for the element types it has (another type of its template, not
    # passive, is no counterexample to it); the template, for all of them
    used = (
        (frozenset(range(len(t.node_types))), frozenset(range(len(t.edge_types))))
        if _template
        else (frozenset(net.node_type), frozenset(net.edge_type))
    )
    src = _source_of(t)  # the pH types, if t is still exactly what ph_template made of them
    if src is not None:
        res = _verify_from_types(
            net, src, samples, time_limit, lower_bound, require_lower_bound, used, whole=_template
        )
    else:
        res = _verify_kernels(net, samples, time_limit, require_lower_bound, used, whole=_template)
    # here, not in phsym.verify only: ph.verify_network and verify_template are public too (they
    # said nothing of "k > 0" that the proof of a spring type rests on)
    return replace(res, domain=_declared_domain(t, used))


def _declared_domain(t: NetworkTemplate, used: tuple[frozenset[int], frozenset[int]]) -> tuple[str, ...]:
    """The declared domain of the verified types (``used``): their states and the template's
    parameters they use (an entry holds for that symbol of every node or edge of its type; a type
    that is not verified adds nothing)."""
    kernels: tuple[NodeKernel | EdgeKernel, ...] = (
        *(k for i, k in enumerate(t.node_kernels) if i in used[0]),
        *(k for j, k in enumerate(t.edge_kernels) if j in used[1]),
    )
    read = set().union(*(_kernel_symbols(k) for k in kernels))
    return _sym.declared_domain(
        (*(p for p in t.params if p in read), *(s for k in kernels for s in k.states))
    )


def verify_template(
    template: NetworkTemplate,
    *,
    require_lower_bound: bool = False,
    samples: int = DEFAULT_SAMPLES,
    time_limit: float | None = DEFAULT_TIME_LIMIT,
) -> VerificationResult:
    """Verify a :class:`~phsym.NetworkTemplate` for every graph and every assignment of its
    element types: :func:`verify_network`'s proof, which is about the kernels (or the pH
    types) and never about the graph, so it is the template's. A refutation is shown on the
    one-edge network (a network of the template, so a genuine counterexample).

    Called by :func:`phsym.verify` for a template.
    """
    if not isinstance(template, NetworkTemplate):
        raise PHSymTypeError(f"verify_template: expected a NetworkTemplate, found {type(template).__name__}")
    # the two-node, one-edge network of the first types: only its counterexample search reads it
    net = template.on(Graph(2, (1,), (0,)), node_type=(0, 0), edge_type=(0,))
    return verify_network(
        net, require_lower_bound=require_lower_bound, samples=samples, time_limit=time_limit, _template=True
    )


def _verify_from_types(net, src, samples, time_limit, lower_bound, require_lower_bound, used, whole=False):
    from .verify import kinks, verify

    t = net.template
    claim = _claim(net)
    # src lists the types in the template's order (ph_template made both from one mapping)
    nodes = tuple(x for i, x in enumerate(src.nodes) if i in used[0])
    edges = tuple(x for j, x in enumerate(src.edges) if j in used[1])
    kinds = tuple(("node", x) for _, x in nodes) + tuple(("edge", x) for _, x in edges)
    # the types by the template's names (two PHSystems of one name are 'agent' and 'agent_'; a
    # user's refuted 'agent_' was reported as 'agent', the name of the good one) and the elements
    # of each type here, 1-based as the states' suffixes
    named = [("node", i, n) for i, (n, _) in enumerate(src.nodes) if i in used[0]] + [
        ("edge", j, n) for j, (n, _) in enumerate(src.edges) if j in used[1]
    ]
    type_name = {id(s): name for (_, s), (_, _, name) in zip(kinds, named, strict=True)}

    def members(label: str, s: PHSystem) -> str:
        if whole:
            return ""
        i = next(ti for (lb, ti, _), (_, x) in zip(named, kinds, strict=True) if lb == label and x is s)
        of = np.flatnonzero(np.asarray(net.node_type if label == "node" else net.edge_type) == i) + 1
        shown = ", ".join(str(int(v)) for v in of[:10]) + (", ..." if of.size > 10 else "")
        return f" ({label}{'s' if of.size > 1 else ''} {shown})"

    checks: list[CheckResult] = []
    parts = []
    for label, s in kinds:
        r = verify(s, samples=samples, time_limit=time_limit)
        parts.append((label, s, r))
    # what the network's balance needs of a type is its dissipation inequality (with the
    # realness and continuity it stands on), not R >= 0 or J skew themselves: R may be
    # indefinite where grad H never points, and verify then proves the inequality from
    # grad H^T R grad H >= 0 while its R >= 0 is refuted -- a refutation of the structure, not
    # a point where the network's dH/dt is positive (review 12)
    passive = [_passivity(r) for _, _, r in parts]
    statuses = [_type_status(r, pc) for (_, _, r), pc in zip(parts, passive, strict=True)]
    status = Status.combine(statuses)
    coupling = Certificate(
        "(B kron I) coupling is power-conserving",
        "skew by construction",
        "u_edge = (B^T kron I) y_node, u_node = -(B kron I) y_edge: [[0, -B], [B^T, 0]] kron I is skew "
        "for every incidence matrix B"
        + (
            "; so the coupling ports' supplies cancel and dH/dt <= the sum of the node types' other ports' "
            "supplies y^T u (zero where a node does not take an input)"
            if t.input_symbols
            else ""
        ),
    )
    if status is Status.PROVED:

        def copies(kind: str, types) -> str:
            names = [x.name for _, x in types]
            if not names:
                return f"no {kind}s"
            return (
                f"every {kind} a copy of {names[0]!r}"
                if len(names) == 1
                else (f"every {kind} a copy of one of {names}")
            )

        cert = Certificate(
            claim,
            "pH types",
            f"{copies('node', nodes)}, {copies('edge', edges)} "
            + (
                "(the template: the proof holds for any graph and any assignment of the types)"
                if whole
                else f"({net.graph.n_nodes} and {net.graph.n_edges} here; the proof holds for any graph and "
                "any assignment of the types" + _unused(t, used) + ")"
            )
            + _domain(net),
            parts=(
                *(
                    Certificate(r.claim, "cited", f"proof of {label} type {s.name!r}", parts=(r.certificate,))
                    if r.status is Status.PROVED
                    else Certificate(
                        r.claim,
                        "cited",
                        f"the dissipation inequality of {label} type {s.name!r} (its pH structure is "
                        f"{r.status.value}: {_structure_failure(r)})",
                        parts=(pc.proof,),
                    )
                    for (label, s, r), pc in zip(parts, passive, strict=True)
                ),
                coupling,
            ),
        )
        # external inputs on a type whose H has a kink: in the network the coupling can make
        # the field jump at the kink (a neighbour's force follows this node's output g^T grad H),
        # so a solution can slide along it, where the external supply is a combination of the
        # two sides', not y^T u (the type alone, with a continuous field, does not slide)
        kinked = sorted(
            {
                type_name[id(x)]
                for label, x in kinds
                if label == "node"
                and (t.input_symbols if whole else any(len(ns) for ns in net.input_nodes))
                and any(
                    n != src.node_port and any(e != 0 for e in sp.Matrix(pt.g)) for n, pt in x.ports.items()
                )
                and kinks(x.hamiltonian, x.states)
            }
        )
        if kinked:
            checks.append(
                CheckResult(
                    claim,
                    Status.INCONCLUSIVE,
                    reason=f"node types {kinked} have a kink in H and external inputs: the coupling can make "
                    "the network's field jump at the kink, so a solution can slide along it with an external "
                    "supply that is a combination of the two sides', not y^T u",
                )
            )
        else:
            checks.append(CheckResult(claim, Status.PROVED, certificate=cert))
    else:
        label, s, r = next(p for p, st in zip(parts, statuses, strict=True) if st is status)
        bad = next(
            c for c in r.checks if c.status is status and (status is not Status.REFUTED or _refutes(r, c))
        )
        tn = type_name[id(s)]
        if status is Status.REFUTED:
            where = _where_refuted(label, bad.claim == r.claim)
            checks.append(
                CheckResult(
                    f"{bad.claim} ({label} type {tn!r})",
                    status,
                    counterexample=bad.counterexample,
                    reason=f"{label} type {tn!r}{members(label, s)}: {bad.reason} ({where})",
                    evidence=dict(bad.evidence),
                )
            )
        else:
            refuted = [c.claim for c in r.checks if c.status is Status.REFUTED]
            also = (
                f"; its {', '.join(refuted)} refuted, which is no point where the network's dH/dt > 0 (the "
                "balance needs the dissipation inequality only)"
                if refuted
                else ""
            )
            why = f"{label} type {tn!r}{members(label, s)}: {bad.reason}{also}"
            checks.append(CheckResult(claim, status, reason=why))
    if require_lower_bound:
        bounds = [(label, s, lower_bound(s, samples, time_limit)) for label, s in kinds]
        st = Status.combine([b.status for _, _, b in bounds])
        if st is Status.PROVED:
            checks.append(
                CheckResult(
                    "H >= 0",
                    st,
                    certificate=Certificate(
                        "H >= 0",
                        "sum",
                        "H = sum of node and edge Hamiltonians, each type >= 0",
                        parts=tuple(b.certificate for _, _, b in bounds),
                    ),
                )
            )
        elif not whole:
            # copies of each type here (src lists the types in the template's order)
            counts = [net.node_type.count(i) for i in range(len(src.nodes)) if i in used[0]] + [
                net.edge_type.count(j) for j in range(len(src.edges)) if j in used[1]
            ]
            checks.append(
                _network_bound(
                    net,
                    [
                        (lb, x.name, x.hamiltonian, x.states, n, b)
                        for (lb, x, b), n in zip(bounds, counts, strict=True)
                    ],
                    samples,
                )
            )
        else:
            label, s, b = next(x for x in bounds if x[2].status is st)
            checks.append(
                CheckResult(
                    "H >= 0",
                    st,
                    counterexample=b.counterexample,
                    reason=f"{label} type {s.name!r}: {b.reason}{_witness(label)}",
                    evidence=dict(b.evidence),
                )
                if st is Status.REFUTED
                else CheckResult("H >= 0", st, reason=f"{label} type {s.name!r}: {b.reason}")
            )
    return VerificationResult(
        subject=t.name,
        claim=claim + (" and H >= 0" if require_lower_bound else ""),
        status=Status.combine([c.status for c in checks]),
        checks=tuple(checks),
    )


def _witness(label: str) -> str:
    """Why one type's negative H refutes ``H >= 0`` "on every graph": a graph where that type's
    copies outweigh the rest (a node type: one such node and no edges, which :class:`Graph`
    takes; an edge type: its copies grow with the square of the nodes, theirs with the nodes)."""
    if label == "node":
        return "; a graph of one such node and no edges has this H"
    return (
        "; a graph with enough such edges (the complete graph on n nodes has n (n - 1) / 2 edges, its "
        "nodes' H grows with n only) has H < 0"
    )


#: a type's bound for :func:`_network_bound`: label, type name, H, states, copies, its check
_TypeBound = tuple[str, str, sp.Expr, Sequence[sp.Symbol], int, CheckResult]


def _network_bound(net: Network, items: Sequence[_TypeBound], samples: int) -> CheckResult:
    """``H >= 0`` of this network from its types' bounds ``items`` (label, type name, ``H``,
    states, copies in the network, the type's ``H >= 0`` check), when one is not PROVED.

    A type whose ``H`` can be negative is no counterexample by itself: the network's ``H`` is
    the sum over all its nodes and edges, and the other types may make up for it (review 12:
    nodes with ``H >= -1`` and springs with ``H >= 5`` on a ring, ``H >= 16``, was REFUTED at a
    node's state). So this is REFUTED only at a network state where that sum is negative and
    certain at 50 digits: every copy of a type at one point of that type (a type whose bound
    is refuted at its counterexample, any other at the lowest of the origin and ``samples``
    points of its domain), one value per parameter. Otherwise INCONCLUSIVE."""
    rng = np.random.default_rng(11)
    values: dict[sp.Symbol, float] = {}
    total = size = sp.Float(0, _sym.HP_DIGITS)
    where: list[str] = []
    order = sorted(items, key=lambda it: it[5].status is not Status.REFUTED)  # refuted types first
    for label, name, H, xs, count, r in order:
        if r.status is Status.REFUTED and r.counterexample is not None:
            candidates = [{k: v for k, v in r.counterexample.items() if k not in values}]
        else:
            free = [x for x in _sym.sort_symbols(H.free_symbols | set(xs)) if x not in values]
            sampler = _sym.Sampler(free)
            drawn = [sampler.point(sampler.sample(rng)) for _ in range(max(1, samples))]
            origin = {**drawn[0], **{x: 0.0 for x in xs if x in drawn[0]}}  # the states at 0
            candidates = [origin, *drawn]
        best = None
        for c in candidates:
            pt = {**values, **c}
            if not _sym.admitted(pt) or not (H.free_symbols <= set(pt)):
                continue
            v = _sym.eval_hp(H, pt)
            if v is not None and (best is None or v < best[0]):
                best = (v, pt)
        if best is None:
            why = r.reason or "no value of H found"
            return CheckResult("H >= 0", Status.INCONCLUSIVE, reason=f"{label} type {name!r}: {why}")
        v, pt = best
        values.update({k: x for k, x in pt.items() if k not in values})
        total += count * v
        size += abs(count * v)
        where.append(
            f"every {label} of type {name!r} ({count}) at "
            + ", ".join(f"{x}={pt[x]:.6g}" for x in xs if x in pt)
            + f" (H = {sp.N(v, 6)})"
        )
    # each value certain to 50 digits: a sum far above its rounding
    if total < 0 and abs(total) > sp.Float(10, _sym.HP_DIGITS) ** -30 * (size + 1):
        return CheckResult(
            "H >= 0",
            Status.REFUTED,
            counterexample=dict(values),
            reason=f"H = {sp.N(total, 6)} < 0 with " + "; ".join(where),
            evidence={"value": total},
        )
    bad = next((it for it in items if it[5].status is not Status.PROVED), items[0])
    return CheckResult(
        "H >= 0",
        Status.INCONCLUSIVE,
        reason=f"{bad[0]} type {bad[1]!r}: {bad[5].reason or bad[5].status.value}; but the network's H, "
        f"the sum over its {net.graph.n_nodes} nodes and {net.graph.n_edges} edges, was not found negative "
        f"(the lowest found: {sp.N(total, 6)}, with " + "; ".join(where) + ")",
    )


def _passivity(r: VerificationResult) -> CheckResult | None:
    """The PROVED dissipation inequality ``dH/dt <= y^T u`` of a pH type's verification (the
    check that carries its realness and continuity), else None."""
    pc = next((c for c in r.checks if c.claim == r.claim), None)
    return pc if pc is not None and pc.status is Status.PROVED else None


def _refutes(r: VerificationResult, c: CheckResult) -> bool:
    """Whether the REFUTED check ``c`` of a type's verification ``r`` refutes the network: its
    dissipation inequality (a state where ``grad H^T R grad H < 0``), or its realness (a state
    where ``H``, ``J``, ``R`` or ``g`` is not real). A refuted ``R >= 0``, ``R = R^T`` or
    ``J + J^T = 0`` alone is not: ``R`` may be indefinite where ``grad H`` never points
    (``R = diag(M + p**2, -1)`` with ``grad H = (1, p)`` gives ``grad H^T R grad H = M``, the
    Motzkin polynomial, >= 0 everywhere; review 15)."""
    return c.status is Status.REFUTED and c.claim in (r.claim, REAL)


def _where_refuted(label: str, inequality: bool) -> str:
    """Where a type's refutation shows on a network, for the reason of a REFUTED network. Not
    realness: every copy there makes ``H`` not real, whatever the other states. The
    inequality: ``dH/dt`` is the copies' excesses plus the other elements' supplies
    ``-grad H^T R grad H``, which may outweigh them (a stiff damper on every edge), so the
    other states are not arbitrary (review 15)."""
    if not inequality:
        return "every copy there, other states arbitrary"
    if label == "node":
        return (
            "every copy there: dH/dt > 0 on a graph of such nodes alone, and wherever the other elements "
            "dissipate less than the copies' excess; not at every state of the other elements"
        )
    return (
        "every copy there: dH/dt > 0 wherever the nodes and the other edges dissipate less than the "
        "copies' excess (on a complete graph of enough nodes, all at one state); not at every state of "
        "the other elements"
    )


def _type_status(r: VerificationResult, pc: CheckResult | None) -> Status:
    """What a type's verification ``r`` gives the network: PROVED with its dissipation
    inequality ``pc`` proved, REFUTED when a check of it refutes the network (see
    :func:`_refutes`), else INCONCLUSIVE (a refuted structure with the inequality not
    decided is no counterexample to the network's balance)."""
    if pc is not None:
        return Status.PROVED
    if any(_refutes(r, c) for c in r.checks):
        return Status.REFUTED
    return Status.INCONCLUSIVE


def _structure_failure(r: VerificationResult) -> str:
    """The structure checks of a type's verification that are not proved, for a certificate."""
    return "; ".join(f"{c.claim} {c.status.value}" for c in r.checks if c.status is not Status.PROVED)


def _unused(t: NetworkTemplate, used: tuple[frozenset[int], frozenset[int]]) -> str:
    """The certificate's note on the template's types that the network does not have (not
    verified: the proof is about the network's types)."""
    un = [f"node type {n!r}" for i, n in enumerate(t.node_types) if i not in used[0]] + [
        f"edge type {n!r}" for j, n in enumerate(t.edge_types) if j not in used[1]
    ]
    return f"; the template's {', '.join(un)} not here, not verified" if un else ""


def _domain(net: Network) -> str:
    """The certificate's note on the domain: empty when every type's states are plain reals;
    else the states' assumptions, which every copy keeps (:attr:`Network.states`), and that
    their invariance under the flow is not part of the proof."""
    t = net.template
    kernels: tuple[NodeKernel | EdgeKernel, ...] = (*t.node_kernels, *t.edge_kernels)
    seen = dict.fromkeys(s for k in kernels for s in k.states)
    restricted = [(s, _restriction(s)) for s in seen if _restriction(s)]
    if not restricted:
        return ""
    return (
        f"; on the states' declared domain ({'; '.join(f'{s.name} {r}' for s, r in restricted)}: every "
        f"copy, e.g. {restricted[0][0].name}_1, carries it); that the flow keeps the states in it is not "
        "proved"
    )


KERNELS_REAL = "kernel fields, outputs, actions and energies real"


def _kernels_real(t, who, time_limit, used) -> CheckResult:
    """Every kernel's field, output, node actions and energy are real-valued wherever defined,
    on the states' declared domain and for real port values (as :func:`phsym.verify` checks
    ``H``, ``J``, ``R`` and ``g`` of a pH system)."""
    from ._deadline import Deadline
    from .prove import check_real

    entries: list[tuple[str, sp.Expr]] = []
    groups: tuple[tuple[str, tuple[str, ...], tuple[NodeKernel | EdgeKernel, ...], tuple[str, ...]], ...] = (
        ("node", t.node_types, t.node_kernels, ("field", "output")),
        ("edge", t.edge_types, t.edge_kernels, ("field", "to_head", "to_tail")),
    )
    for (kind, names, kernels, fields), have in zip(groups, used, strict=True):
        for ti, (tname, k) in enumerate(zip(names, kernels, strict=True)):
            if ti not in have:
                continue
            label = who(kind, tname)
            for f in fields:
                entries += [(f"{label}.{f}[{i}]", e) for i, e in enumerate(getattr(k, f)) if e != 0]
            entries.append((f"{label}.hamiltonian", k.hamiltonian))
    return check_real(entries, KERNELS_REAL, deadline=Deadline.after(time_limit))


def _grad(H: sp.Expr, xs: Sequence[sp.Symbol]) -> sp.Matrix:
    return sp.Matrix([sp.diff(H, s) for s in xs])


def _verify_kernels(
    net: Network,
    samples: int,
    time_limit,
    require_lower_bound: bool,
    used: tuple[frozenset[int], frozenset[int]],
    whole: bool = False,
) -> VerificationResult:
    from ._deadline import Deadline, TimeLimitError
    from .prove import check_nonnegative, time_limit_result
    from .verify import _needs_continuous_H, _needs_continuous_supply, verify_dynamics

    t = net.template
    claim = _claim(net)
    checks: list[CheckResult] = []
    kernels: tuple[NodeKernel | EdgeKernel, ...] = (
        *(k for i, k in enumerate(t.node_kernels) if i in used[0]),
        *(k for j, k in enumerate(t.edge_kernels) if j in used[1]),
    )
    # the one-edge network of a counterexample takes the network's own types
    e0 = min(used[1], default=0)
    n0 = min(used[0], default=0)
    if all(k.hamiltonian == 0 for k in kernels):
        checks.append(
            CheckResult(
                claim,
                Status.INCONCLUSIVE,
                reason="the template declares no energy (node and edge hamiltonian are 0)",
            )
        )
        return VerificationResult(t.name, claim, Status.INCONCLUSIVE, tuple(checks))
    het = t.heterogeneous

    def who(kind: str, tname: str) -> str:
        return f"{kind} kernel" + (f" (type {tname!r})" if het else "")

    facts: list[CheckResult] = []
    # which types each fact is about, for the one-edge counterexample search
    about: list[tuple[int, int]] = []
    for ti, (tname, n) in enumerate(zip(t.node_types, t.node_kernels, strict=True)):
        if ti not in used[0]:
            continue
        if len(n.coupling) != n.output.rows:
            # the balance pairs the node's output with its coupling input, entry by entry
            facts.append(
                CheckResult(
                    f"{who('node', tname)}: a power port",
                    Status.INCONCLUSIVE,
                    reason=f"{len(n.coupling)} coupling inputs but {n.output.rows} outputs: the energy "
                    "balance needs an output conjugate to the coupling input (as many entries)",
                )
            )
            about.append((ti, e0))
            continue
        # affine in the coupling and the external inputs together: f = f0 + G a + G_u u, so
        # dH/dt = sum grad H . f0 + (edge balances) + sum (G_u^T grad H)^T u
        a = sp.Matrix(len(n.coupling), 1, list(n.coupling))
        w = (*n.coupling, *n.inputs)
        wv = sp.Matrix(len(w), 1, list(w))  # (k, 1), k = 0 too
        Gw = n.field.jacobian(wv) if w else sp.zeros(len(n.states), 0)
        G = n.field.jacobian(a) if n.coupling else sp.zeros(len(n.states), 0)
        try:
            dl = Deadline.after(time_limit)
            f0 = n.field.xreplace(dict.fromkeys(w, 0))
            # G constant in a, and the field exactly f0 + G a: a zero second derivative alone
            # passes a jump (Piecewise((a + 1, a > 0), (a, True)) has G = 1, f0 = 0)
            affine = all(_sym.provably_zero(sp.diff(gij, ai), dl) for gij in Gw for ai in w) and all(
                _sym.provably_zero(v, dl) for v in (n.field - f0 - Gw * wv)
            )
            conj = affine and all(
                _sym.provably_zero(v, dl) for v in (G.T * _grad(n.hamiltonian, n.states) - n.output)
            )
        except TimeLimitError as exc:
            r = time_limit_result(claim, exc)
            return VerificationResult(t.name, claim, r.status, (r,))
        # the edge fact is proved for real y_h, y_t: it covers the network only where the node
        # outputs, which take their places, are real (q log q is not, for q < 0)
        unreal = [i for i, h in enumerate(n.output) if h.is_real is not True]
        if unreal:
            facts.append(
                CheckResult(
                    f"{who('node', tname)}: output real",
                    Status.INCONCLUSIVE,
                    reason=f"output entries {unreal} (0-based) are not shown real on the states' domain "
                    "(the edge fact is proved for real y_h, y_t)",
                )
            )
        elif not affine:
            facts.append(
                CheckResult(
                    f"{who('node', tname)}: field affine in its coupling input"
                    + (" and its external inputs" if n.inputs else ""),
                    Status.INCONCLUSIVE,
                    reason="not shown",
                )
            )
        elif not conj:
            facts.append(
                CheckResult(
                    f"{who('node', tname)}: output = G^T grad H_node",
                    Status.INCONCLUSIVE,
                    reason="not shown (not the conjugate output)",
                )
            )
        else:
            drift = (_grad(n.hamiltonian, n.states).T * f0)[0, 0]
            facts.append(
                check_nonnegative(
                    sp.expand(-drift),
                    f"{who('node', tname)}: grad H_node . f0 <= 0",
                    variables=n.states,
                    samples=samples,
                    deadline=Deadline.after(time_limit),
                )
            )
        about.append((ti, e0))
    if all(f.status is Status.PROVED for f in facts):
        for tj, (tname, e) in enumerate(zip(t.edge_types, t.edge_kernels, strict=True)):
            if tj not in used[1]:
                continue
            yh, yt = (sp.Matrix(len(v), 1, list(v)) for v in (e.head, e.tail))  # (k, 1), k = 0 too
            bal = yh.T * e.to_head + yt.T * e.to_tail
            if e.states:
                bal += _grad(e.hamiltonian, e.states).T * e.field
            facts.append(
                check_nonnegative(
                    sp.expand(-bal[0, 0]),
                    f"{who('edge', tname)}: y_h . w_h + y_t . w_t + grad H_edge . f_edge <= 0",
                    variables=(*e.states, *e.head, *e.tail),
                    samples=samples,
                    deadline=Deadline.after(time_limit),
                )
            )
            about.append((n0, tj))
    real = _kernels_real(t, who, time_limit, used) if all(f.status is Status.PROVED for f in facts) else None
    if real is not None and real.status is not Status.PROVED:
        # the balance is an argument about real numbers (a complex field has no real flow)
        checks.append(
            CheckResult(
                claim,
                Status.INCONCLUSIVE,
                reason=f"proved for real values only, and {real.claim} is {real.status.value}: {real.reason}",
            )
        )
        checks.append(real)
    elif real is not None:
        cert = Certificate(
            claim,
            "kernel energy balance",
            "dH/dt = sum_i grad H_n . f0(x_i) + sum_j (y_h.w_h + y_t.w_t + grad H_e.f_e) <= 0 for any graph "
            "(node field affine in a with the conjugate output, which is real; y_h, y_t any reals)"
            + (
                " + sum_i (G_u^T grad H_n)^T u_i: the node field is affine in the external inputs u too "
                "(f = f0 + G a + G_u u), whose conjugate outputs are y_u = G_u^T grad H_n"
                if t.input_symbols
                else ""
            )
            + _unused(t, used)
            + _domain(net),
            parts=(*(f.proof for f in facts), real.proof),  # all PROVED: each has its certificate
        )
        xs = tuple(x for k in kernels for x in k.states)
        dynamics = [
            (f"the {type(k).__name__} field", e)
            for k in kernels
            for e in (k.field, *((k.output,) if isinstance(k, NodeKernel) else (k.to_head, k.to_tail)))
        ]
        # the fields' jumps in the coupling variables too (a node field with sign(a) jumps with
        # its neighbours' states)
        ys = tuple(
            v for k in kernels for v in (k.coupling if isinstance(k, NodeKernel) else (*k.head, *k.tail))
        )
        # the external inputs' maps G_u: where one jumps, so does the supply (G_u^T grad H)^T u
        supply = [
            (f"the external input map of node type {tname!r}", k.field.jacobian(sp.Matrix(list(k.inputs))))
            for i, (tname, k) in enumerate(zip(t.node_types, t.node_kernels, strict=True))
            if i in used[0] and k.inputs
        ]
        # each type's H on its own: in the network every element has its own copies of the
        # states, but types may share the symbols, and their sum cancels (step(x) - step(x) of two
        # node types, or Max - Max, was PROVED while x of one node crossed the step: red team of
        # session 16)
        r = CheckResult(claim, Status.PROVED, certificate=cert)
        for k in kernels:
            r = _needs_continuous_H(r, k.hamiltonian, (*xs, *ys), dynamics)
        checks.append(_needs_continuous_supply(r, supply, (*xs, *ys)))
    else:
        fi = next(i for i, f in enumerate(facts) if f.status is not Status.PROVED)
        failed = facts[fi]
        ni, ej = about[fi]
        # the external inputs held at zero (inputs={}): a counterexample there is one to the
        # passivity claim too (its supply y^T u is zero). A network without edges has no edge
        # type: its counterexample is sought on one node of the failing type, not on an edge
        # of a type that no element of it takes
        nt1: tuple[int, ...]
        et1: tuple[int, ...]
        if used[1]:
            where, g1, nt1, et1 = "the one-edge network", Graph(2, (1,), (0,)), (ni, ni), (ej,)
        else:
            where, g1, nt1, et1 = "the one-node network (no edges here)", Graph(1, (), ()), (ni,), ()
        one = t.on(g1, node_type=nt1, edge_type=et1, inputs={}).vector_field()
        # one.params: the run-time parameters (shared ones, <p>_1, <p>_2, <p>_e1), every one a
        # distinct symbol from the states (NetworkTemplate refuses names that would merge them)
        d = verify_dynamics(
            one.field, one.states, one.hamiltonian, one.params, samples=samples, time_limit=time_limit
        )
        if d.status is Status.REFUTED:
            c = next(r for r in d.checks if r.status is Status.REFUTED)  # dH/dt or realness
            checks.append(
                CheckResult(
                    claim,
                    Status.REFUTED,
                    counterexample=c.counterexample,
                    reason=(
                        f"{c.claim} fails on {where} "
                        f"(states {', '.join(s.name for s in one.states)}); "
                        f"kernel fact not holding: {failed.claim} ({failed.status.value})"
                    ),
                    evidence=dict(c.evidence),
                )
            )
        else:
            checks.append(
                CheckResult(
                    claim,
                    Status.INCONCLUSIVE,
                    reason=f"{failed.claim}: {failed.reason or failed.status.value}; "
                    f"no counterexample on {where}",
                )
            )
    if require_lower_bound:
        from .prove import check_nonnegative as cn

        groups: tuple[tuple[str, tuple[str, ...], tuple[NodeKernel | EdgeKernel, ...]], ...] = (
            ("node", t.node_types, t.node_kernels),
            ("edge", t.edge_types, t.edge_kernels),
        )
        bounds: list[_TypeBound] = []
        for (kind, names, kind_kernels), have, of in zip(
            groups, used, (net.node_type, net.edge_type), strict=True
        ):
            for ti, (tname, k) in enumerate(zip(names, kind_kernels, strict=True)):
                if ti not in have:
                    continue
                label = f"H_{kind}" + (f" (type {tname!r})" if het else "")
                r = cn(
                    k.hamiltonian,
                    f"{label} >= 0",
                    variables=k.states,
                    samples=samples,
                    deadline=Deadline.after(time_limit),
                )
                bounds.append((kind, tname, k.hamiltonian, k.states, of.count(ti), r))
        if whole:  # "every graph": a type's refuted bound refutes it, in its witness graph
            checks.extend(
                CheckResult(
                    b[5].claim,
                    b[5].status,
                    counterexample=b[5].counterexample,
                    reason=f"{b[5].reason or 'refuted at the counterexample'}{_witness(b[0])}",
                    evidence=dict(b[5].evidence),
                )
                if b[5].status is Status.REFUTED
                else b[5]
                for b in bounds
            )
        elif all(b[5].status is Status.PROVED for b in bounds):
            checks.extend(b[5] for b in bounds)
        else:  # one type's H < 0 somewhere is no counterexample to this network's sum (review 12)
            checks.append(_network_bound(net, bounds, samples))
    return VerificationResult(
        subject=t.name,
        claim=claim + (" and H >= 0" if require_lower_bound else ""),
        status=Status.combine([c.status for c in checks]),
        checks=tuple(checks),
    )
