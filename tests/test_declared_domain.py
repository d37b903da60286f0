"""A verdict names the domain its symbols' assumptions declare (review 15: ``R = diag(0, q)``
with ``q`` declared positive was PROVED ``R >= 0`` and nothing under the headline said it holds
for ``q > 0`` only; with ``q`` a plain real the same ``R`` is refuted at ``q < 0``)."""

from __future__ import annotations

import itertools
import json

import networkx as nx
import sympy as sp

import phsym as ph
from phsym import _sym
from phsym.cli import result_json

p = sp.Symbol("p", real=True)
m = sp.Symbol("m", positive=True)


def _system(q: sp.Symbol) -> ph.PHSystem:
    return ph.PHSystem(
        "s", (q, p), q**2 / 2 + p**2 / (2 * m), J=[[0, 1], [-1, 0]], R=[[0, 0], [0, q]], params=(m,)
    )


def test_each_assumption_is_named_and_a_plain_real_is_not():
    syms = [
        sp.Symbol("a", real=True),
        sp.Symbol("b", positive=True),
        sp.Symbol("c", nonnegative=True, integer=True),
        sp.Symbol("d", negative=True),
        sp.Symbol("e", nonpositive=True),
        sp.Symbol("f", nonzero=True, real=True),
        sp.Symbol("g", prime=True),
        sp.Symbol("h", odd=True),
        sp.Symbol("i", real=True, rational=False),
        sp.Symbol("j", integer=True),
    ]
    assert _sym.declared_domain(syms) == (
        "b > 0",
        "c >= 0, integer",
        "d < 0",
        "e <= 0",
        "f != 0",
        "g > 0, integer, prime",  # prime implies positive and integer (sympy's facts)
        "h != 0, odd",
        "i != 0, not rational",  # a real that is not rational is not 0
        "j integer",
    )


def test_a_proof_that_rests_on_a_declared_sign_says_so():
    res = ph.verify(_system(sp.Symbol("q", positive=True)))
    assert res.status is ph.Status.PROVED
    assert res.domain == ("m > 0", "q > 0")
    assert str(res).splitlines()[1] == "  on the declared domain: m > 0; q > 0 (the symbols' assumptions)"
    # the same R with q a plain real is refuted (q < 0): the domain is what made it PROVED
    plain = ph.verify(_system(sp.Symbol("q", real=True)))
    assert plain.check("R >= 0").status is ph.Status.REFUTED
    assert plain.counterexample[sp.Symbol("q", real=True)] < 0
    assert plain.domain == ("m > 0",)


def test_no_line_when_every_symbol_is_a_plain_real():
    q = sp.Symbol("q", real=True)
    res = ph.verify(ph.PHSystem("free", (q, p), (q**2 + p**2) / 2, J=[[0, 1], [-1, 0]]))
    assert res.domain == ()
    assert "declared domain" not in str(res)


def test_verify_dynamics_and_verify_match_name_it_too():
    q = sp.Symbol("q", positive=True)
    c = sp.Symbol("c", nonnegative=True)
    f = [p / m, -q - c * p / m]
    dyn = ph.verify_dynamics(f, (q, p), q**2 / 2 + p**2 / (2 * m), (m, c))
    assert dyn.status is ph.Status.PROVED and dyn.domain == ("c >= 0", "m > 0", "q > 0")
    form = ph.PHSystem(
        "f", (q, p), q**2 / 2 + p**2 / (2 * m), J=[[0, 1], [-1, 0]], R=[[0, 0], [0, c]], params=(m, c)
    )
    match = ph.verify_match(f, form)
    assert match.status is ph.Status.PROVED and match.domain == ("c >= 0", "m > 0", "q > 0")
    assert json.loads(json.dumps(result_json(match)))["domain"] == ["c >= 0", "m > 0", "q > 0"]


def test_a_network_names_its_types_parameters_and_states():
    q, z = sp.Symbol("q", real=True), sp.Symbol("z", real=True)
    k = sp.Symbol("k", positive=True)
    agent = ph.PHSystem(
        "a", (q, p), p**2 / (2 * m) + q**2 / 2, J=[[0, 1], [-1, 0]], R=[[0, 0], [0, 1]],
        ports={"f": [[0], [1]]}, params=(m,),
    )  # fmt: skip
    spring = ph.PHSystem("s", (z,), k * z**2 / 2, J=[[0]], ports={"in": [[1]]}, params=(k,))
    net = ph.network(list(nx.cycle_graph(4).edges()), agent, spring, "f", "in")
    res = ph.verify(net)
    assert res.status is ph.Status.PROVED
    assert res.domain == ("k > 0", "m > 0")
    assert "on the declared domain: k > 0; m > 0" in str(res)
    assert ph.verify(net.template).domain == ("k > 0", "m > 0")


def test_verify_network_and_verify_template_name_it_when_called_directly():
    # ph.verify_network and verify_template are public: called directly they said nothing of
    # "k > 0" (only ph.verify added the domain); a type the network does not have adds nothing
    x, a, yh, yt, z = sp.symbols("x a yh yt z", real=True)
    k, c = sp.Symbol("k", positive=True), sp.Symbol("c", positive=True)
    node = ph.NodeKernel((x,), (a,), [a], [x], hamiltonian=x**2 / 2)
    spring = ph.EdgeKernel((z,), (yh,), (yt,), [yh - yt], [-k * z], [k * z], hamiltonian=k * z**2 / 2)
    stiff = ph.EdgeKernel((z,), (yh,), (yt,), [yh - yt], [-c * z], [c * z], hamiltonian=c * z**2 / 2)
    tpl = ph.NetworkTemplate("t", node, {"spring": spring, "stiff": stiff}, (k, c))
    net = tpl.on(ph.Graph.line(3), edge_type=["spring", "spring"])
    res = ph.verify_network(net)
    assert res.status is ph.Status.PROVED
    assert res.domain == ("k > 0",)  # c is stiff's only, and no edge here is stiff
    assert ph.verify(net).domain == ("k > 0",)
    assert ph.network_proof.verify_template(tpl).domain == ("c > 0", "k > 0")
    assert ph.verify(tpl).domain == ("c > 0", "k > 0")


_SIGN = {"= 0": "zero", "> 0": "positive", ">= 0": "nonnegative", "< 0": "negative", "<= 0": "nonpositive"}
_SIGN["!= 0"] = "nonzero"
_FACTS = (
    "positive", "negative", "nonnegative", "nonpositive", "zero", "nonzero", "integer", "even", "odd",
    "prime", "composite", "rational", "irrational", "algebraic", "transcendental", "noninteger",
)  # fmt: skip


def _declared_by(entry: str, name: str) -> sp.Symbol:
    """The symbol an entry of the domain declares (``"k != 0, noninteger"``)."""
    kw = {"real": True}
    for part in entry[len(name) + 1 :].split(", "):
        if part in _SIGN:
            kw[_SIGN[part]] = True
        else:
            kw[part.removeprefix("not ")] = not part.startswith("not ")
    return sp.Symbol(name, **kw)


def test_the_domain_says_every_fact_the_declaration_makes():
    # integer=False is noninteger (sympy derives it; _assumptions_orig holds integer=False only):
    # the domain said "k != 0", wider than the one the proofs and the value checks use
    assert _sym.declared_domain([sp.Symbol("k", real=True, integer=False)]) == ("k != 0, noninteger",)
    assert _sym.declared_domain([sp.Symbol("k", real=True, even=False)]) == ("k != 0, not even",)
    # every real declaration of one or two facts: the entry declares the same symbol
    for r in (1, 2):
        for names in itertools.combinations(_FACTS, r):
            for values in itertools.product((True, False), repeat=r):
                try:
                    s = sp.Symbol("k", real=True, **dict(zip(names, values, strict=True)))
                except ValueError:  # sympy refuses a contradiction (InconsistentAssumptions)
                    continue
                entry = _sym.declared_domain([s])
                again = _declared_by(entry[0], "k") if entry else sp.Symbol("k", real=True)
                assert again.assumptions0 == s.assumptions0, (names, values, entry)
