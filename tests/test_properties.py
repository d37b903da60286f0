"""Property tests: composition of passive parts is proved; an indefinite R is never proved."""

from __future__ import annotations

import numpy as np
import sympy as sp
from hypothesis import given
from hypothesis import strategies as st

import phsym as ph

ints = st.integers(-2, 2)
PARAMS = sp.symbols("a0:3", positive=True)


@st.composite
def passive_part(draw, tag: str, indefinite: bool = False):
    """A random pH system with R = L D L^T (D >= 0, or D with a negative entry)."""
    n = draw(st.integers(1, 3))
    x = sp.symbols(f"x{tag}_0:{n}", real=True)
    J = sp.zeros(n)
    for i in range(n):
        for j in range(i + 1, n):
            v = draw(ints) * draw(st.sampled_from([1, PARAMS[0]]))
            J[i, j], J[j, i] = v, -v
    L = sp.eye(n)
    for i in range(n):
        for j in range(i):
            L[i, j] = draw(ints)
    d = [draw(st.sampled_from([0, 1, 2, sp.Rational(1, 3), PARAMS[1], PARAMS[2]])) for _ in range(n)]
    if indefinite:
        k = draw(st.integers(0, n - 1))
        d[k] = -draw(st.sampled_from([1, 3, PARAMS[1]]))
    R = sp.expand(L * sp.diag(*d) * L.T)
    Q = [draw(st.sampled_from([1, 2, 5, PARAMS[2]])) for _ in range(n)]
    H = sum(q * xi**2 for q, xi in zip(Q, x, strict=True)) / 2
    g = sp.Matrix([draw(ints) for _ in range(n)])
    if all(e == 0 for e in g):
        g[0] = 1
    used = (J.free_symbols | R.free_symbols | H.free_symbols) & set(PARAMS)
    params = tuple(s for s in PARAMS if s in used)
    return ph.PHSystem(f"P{tag}", x, H, J, R=R, ports={"p": g, "q": g * 2}, params=params)


@st.composite
def composite(draw, bad_part: bool = False):
    k = draw(st.integers(2, 4))
    bad = draw(st.integers(0, k - 1)) if bad_part else -1
    parts = [draw(passive_part(str(i), indefinite=(i == bad))) for i in range(k)]
    how = draw(st.sampled_from(["chain", "network", "damper", "coordinates"]))
    if how == "network":
        B = ph.ring_incidence(k) if k >= 3 and draw(st.booleans()) else ph.line_incidence(k)
        edges = [
            ph.PHSystem(
                f"E{j}",
                (sp.Symbol(f"z{j}", real=True),),
                sp.Symbol(f"z{j}", real=True) ** 2,
                [[0]],
                ports={"p": [[1]]},
            )
            for j in range(B.cols)
        ]
        return ph.network(B, nodes=parts, edges=edges, node_port="p", edge_port="p", unrolled=True)
    conns = [(parts[i].port("p"), parts[i + 1].port("q")) for i in range(k - 1)]
    sys = ph.interconnect(*parts, connections=conns)
    if how == "damper":
        ports = [sys.port(f"{parts[0].name}.q"), sys.port(f"{parts[-1].name}.p")]
        w = draw(st.lists(ints, min_size=2, max_size=2))
        D = sp.Matrix(w) * sp.Matrix(w).T + sp.diag(PARAMS[1], 0)
        new = () if PARAMS[1] in sys.params else (PARAMS[1],)
        sys = ph.add_damper(sys, ports, D, params=new)
    if how == "coordinates":
        xi = sp.symbols(f"xi0:{sys.n}", real=True)
        T = sp.eye(sys.n)
        for i in range(sys.n - 1):
            T[i, i + 1] = draw(ints)
        phi = dict(zip(sys.states, T * sp.Matrix(xi), strict=True))
        sys = ph.change_coordinates(sys, xi, phi)
    return sys


@given(composite())
def test_compositions_of_passive_parts_are_proved(sys):
    res = ph.verify(sys)
    assert res.status is ph.Status.PROVED, str(res)


@given(passive_part("s"))
def test_random_passive_parts_are_proved(sys):
    assert ph.verify(sys).status is ph.Status.PROVED


def _refutation_is_genuine(sys, res):
    psd = res.check("R >= 0")
    if psd.status is ph.Status.REFUTED and "vector" in psd.evidence:
        v = sp.Matrix(psd.evidence["vector"])
        val = (v.T * sys.R * v)[0, 0].subs({s: sp.Rational(x) for s, x in psd.counterexample.items()})
        assert sp.N(val, 30) < 0


@given(passive_part("n", indefinite=True))
def test_indefinite_R_is_never_proved(sys):
    res = ph.verify(sys)
    assert res.status is not ph.Status.PROVED, str(res)
    assert res.check("R >= 0").status is not ph.Status.PROVED
    _refutation_is_genuine(sys, res)


def _numerically_psd(sys, points: int = 60) -> bool:
    rng = np.random.default_rng(0)
    syms = sorted(sys.R.free_symbols, key=lambda s: s.name)
    f = sp.lambdify(syms, sys.R, "numpy")
    for _ in range(points):
        vals = [rng.uniform(0.01, 10) if s.is_positive else rng.normal() * 5 for s in syms]
        A = np.array(f(*vals), dtype=float)
        if np.linalg.eigvalsh((A + A.T) / 2)[0] < -1e-9 * max(1.0, np.abs(A).max()):
            return False
    return True


@given(composite(bad_part=True))
def test_composite_with_an_indefinite_part_is_never_proved_wrongly(sys):
    # a damper may repair an indefinite part, so "PROVED" is allowed -- but only if true
    res = ph.verify(sys)
    if res.check("R >= 0").status is ph.Status.PROVED:
        assert _numerically_psd(sys), str(res)
    _refutation_is_genuine(sys, res)
