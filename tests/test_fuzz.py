"""Fuzzing (issue 7, item 4): random pH systems through verify -> export -> C -> simulate.

Each case is a member of a parametric family (n = 2 or 3 states, H quadratic plus a quartic
term, a state-dependent skew J, a constant symmetric R = L L^T - s I that is indefinite when
s > lambda_min(L L^T), one port). The family is exported and compiled once with its
parameters as run-time inputs; each case substitutes rational values and is verified
symbolically. Ground truth: with constant R and grad H spanning R^n, the system is passive iff
R is PSD. Seeded (hypothesis, derandomized): 60 cases in the default run, 10,000 with
``HYPOTHESIS_PROFILE=ci`` (CI). The counts are printed and written to
``$PHSYM_FUZZ_REPORT`` when set.
"""

from __future__ import annotations

import json
import os
import shutil
from functools import cache

import numpy as np
import pytest
import sympy as sp
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

import phsym as ph

LONG = os.environ.get("HYPOTHESIS_PROFILE") == "ci"
CASES = 10_000 if LONG else 60
needs_cc = pytest.mark.skipif(
    shutil.which("gcc") is None and shutil.which("cc") is None, reason="no C compiler on this machine"
)


@cache
def family(n: int) -> ph.PHSystem:
    """The symbolic family: every coefficient a parameter (run-time input of the export)."""
    x = sp.symbols(f"x0:{n}", real=True)
    c = sp.symbols(f"c0:{n}", positive=True)
    e = sp.Symbol("e", nonnegative=True)
    a = sp.symbols(f"a0:{n * (n - 1) // 2}", real=True)
    b = sp.Symbol("b", real=True)
    r = sp.symbols(f"r0:{n * (n + 1) // 2}", real=True)
    g = sp.symbols(f"g0:{n}", real=True)
    H = sum(ci * xi**2 / 2 for ci, xi in zip(c, x, strict=True)) + e * x[0] ** 4 / 4
    J = sp.zeros(n)
    k = 0
    for i in range(n):
        for j in range(i + 1, n):
            J[i, j] = a[k] + (b * x[-1] if (i, j) == (0, 1) else 0)
            J[j, i] = -J[i, j]
            k += 1
    R = sp.zeros(n)
    k = 0
    for i in range(n):
        for j in range(i, n):
            R[i, j] = R[j, i] = r[k]
            k += 1
    params = (*c, e, *a, b, *r, *g)
    return ph.PHSystem(f"fuzz{n}", x, H, J, R, ports={"u": sp.Matrix(g)}, params=params)


@cache
def compiled(n: int):
    return ph.to_casadi(family(n)), ph.load(family(n))


def _rational(v: int, den: int = 4) -> sp.Rational:
    return sp.Rational(v, den)


@st.composite
def cases(draw):
    n = draw(st.sampled_from([2, 3]))
    ints = st.integers(-8, 8)
    L = np.array([[draw(ints) for _ in range(n)] for _ in range(n)], dtype=object)
    LLt = sp.Matrix(L.tolist()) * sp.Matrix(L.tolist()).T / 16
    lam = min(float(v) for v in np.linalg.eigvalsh(np.array(LLt.tolist(), dtype=float)))
    indefinite = draw(st.booleans())
    shift = _rational(draw(st.integers(1, 16)), 8) + (sp.nsimplify(round(lam, 6)) if indefinite else 0)
    R = LLt - (shift if indefinite else 0) * sp.eye(n)
    vals = {}
    fam = family(n)
    names = [s.name for s in fam.params]
    for s in fam.params:
        if s.name.startswith("c"):
            vals[s] = _rational(draw(st.integers(1, 12)))
        elif s.name == "e":
            vals[s] = _rational(draw(st.integers(0, 4)))
        elif s.name.startswith(("a", "g")) or s.name == "b":
            vals[s] = _rational(draw(ints))
    k = 0
    for i in range(n):
        for j in range(i, n):
            vals[fam.params[names.index(f"r{k}")]] = R[i, j]
            k += 1
    state = [draw(st.integers(-6, 6)) / 4 for _ in range(n)]
    return n, vals, state, indefinite


COUNTS: dict[str, int] = {}


def _count(key: str) -> None:
    COUNTS[key] = COUNTS.get(key, 0) + 1


@needs_cc
def test_fuzz_verify_export_c_simulate(tmp_path):
    COUNTS.clear()

    @settings(max_examples=CASES, derandomize=True, deadline=None, suppress_health_check=list(HealthCheck))
    @given(cases())
    def one(case):
        n, vals, state, indefinite = case  # ground truth: passive iff R is PSD
        fam = family(n)
        sys = ph.substitute(fam, vals)
        lam = float(np.linalg.eigvalsh(np.array(sys.R.tolist(), dtype=float)).min())
        assert (lam < 0) if indefinite else (lam > -1e-12)
        res = ph.verify(sys)
        _count("cases")
        _count(f"{res.status.value}_{'indefinite' if indefinite else 'psd'}")
        if indefinite:
            assert res.status is not ph.Status.PROVED, (vals, lam)  # never a wrong proof
        else:
            assert res.status is not ph.Status.REFUTED, (vals, lam)
        # export: CasADi and the compiled C of the family at these parameter values agree
        model, lib = compiled(n)
        p = [float(vals[s]) for s in fam.params]
        x = np.array(state, dtype=float)
        u = [0.5]
        want = np.array(model.f(x, u, p)).ravel()
        got = lib.rhs(x, u, p)
        assert np.abs(got - want).max() <= 1e-12 * max(1.0, np.abs(want).max())
        # simulate a short stretch with the discrete gradient: a status, never a crash; when
        # it succeeds, the discrete energy balance holds to round-off
        traj, elog, status, done = lib.simulate("discrete_gradient", 1e-2, 20, 20, x, [0.0], p, energy=True)
        _count(f"simulate_status_{status}")
        if status == 0:
            resid = elog[:, 1] - elog[:, 0] + elog[:, 2] - elog[:, 3]
            assert np.abs(resid).max() <= 1e-10 * max(1.0, np.abs(elog[:, :2]).max())
            if not indefinite:
                assert np.all(np.diff(elog[:, 0]) <= 1e-10 * max(1.0, abs(elog[0, 0])))
        else:
            assert lib.status_message(status)

    one()
    print(f"fuzz counts: {json.dumps(COUNTS, sort_keys=True)}")
    if os.environ.get("PHSYM_FUZZ_REPORT"):
        with open(os.environ["PHSYM_FUZZ_REPORT"], "w") as fh:
            json.dump(COUNTS, fh, indent=2, sort_keys=True)
    assert COUNTS["cases"] >= CASES * 0.95  # hypothesis may stop a few short on duplicates
    assert COUNTS.get("proved_indefinite", 0) == 0
    assert COUNTS.get("refuted_indefinite", 0) > 0 and COUNTS.get("proved_psd", 0) > 0
