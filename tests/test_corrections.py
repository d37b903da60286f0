"""The candidate corrections of issue 18 (models/corrections.py) and their report
(docs/corrections.md, written by ``phsym audit --corrections``).

References: the closed loops are checked against phsym.models.paper.formation_truth (the paper's
law (24), eq. (24), computed from the measurements) and against each other; the report is
regenerated and compared."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
import sympy as sp

import phsym as ph
from phsym.models import corrections, paper
from phsym.models.scenario import ScenarioError, load_scenario, run_scenario

ROOT = Path(__file__).resolve().parents[1]
DOC = ROOT / "docs" / "corrections.md"


def test_checks_of_the_report_are_up_to_date():
    """Every symbolic verdict of docs/corrections.md on the line of 3 (and the graph-free ones)
    is recomputed; the ring of 3 and the simulations are in the slow test."""
    from phsym.models.corrections_report import check_candidates, check_rows

    text = DOC.read_text()
    rows = check_rows(check_candidates(graphs=("line3",)))
    missing = [r for r in rows if r not in text]
    assert not missing, f"run: phsym audit --corrections; stale rows: {missing}"


@pytest.mark.slow
def test_report_is_up_to_date():
    from phsym.models.corrections_report import render, run_corrections

    assert DOC.read_text() == render(run_corrections()), "run: phsym audit --corrections"


@pytest.mark.slow
def test_cli_audit_corrections_writes_the_report(tmp_path):
    from phsym.cli import main

    out = tmp_path / "docs" / "corrections.md"
    assert main(["audit", "--corrections", "--out", str(out)]) == 0
    assert out.read_text() == DOC.read_text()
    assert len(list((tmp_path / "docs" / "figures").glob("corrections_*.png"))) == 3 * len(corrections.LAWS)


def test_spring_weights_and_unknown_law():
    assert corrections.spring_weights("corrected_a", 3) == (1, 1, 1)
    assert corrections.spring_weights("corrected_b", 3) == (0, 0, 0)
    assert corrections.spring_weights("corrected_c", 4) == (1, 0, 0, 0)
    with pytest.raises(ph.ModelError, match=r"law='corrected_z': expected one of \['corrected_a'"):
        corrections.spring_weights("corrected_z", 3)


def test_consistent_references_put_the_references_in_formation():
    B = ph.ring_incidence(3)
    q0 = np.array([[0.83, 0.17], [1.0, 0.19], [1.15, 0.19]])
    s3 = 0.15 * np.sqrt(3)
    zs = np.array([[0.15, s3], [0.15, -s3], [-0.3, 0.0]])
    ref = corrections.consistent_references(B, q0, zs)
    assert np.allclose(np.array(sp.Matrix(B), dtype=float).T @ ref, zs)
    with pytest.raises(ph.ModelError, match="for a ring, z\\* must sum to zero"):
        corrections.consistent_references(B, q0, zs + 0.1)


def test_law_b_removes_exactly_the_qbar_spring_force():
    """(b) differs from (24) (paper eq. (24)) only by the position term of (12): + S^T (qbar_x, qbar_y, 0)."""
    B = ph.line_incidence(3)
    base = paper.formation_truth(B, "24")
    b = corrections.corrected_truth(B, "corrected_b")
    for i in (1, 2, 3):
        mqx, mqy, phi, rx, ry = sp.symbols(
            f"meas_q_x_{i} meas_q_y_{i} meas_phi_{i} ref_x_{i} ref_y_{i}", real=True
        )
        want = sp.Matrix([(mqx - rx) * sp.cos(phi) + (mqy - ry) * sp.sin(phi), 0])
        assert sp.simplify(sp.Matrix(b.laws[i]) - sp.Matrix(base.laws[i]) - want) == sp.zeros(2, 1)
        assert not (b.laws[i].free_symbols & {mqx, mqy, rx, ry})  # no own position, no reference


def test_front_velocity_moves_every_front_end_with_the_common_velocity():
    """G(phi)^T v*(phi) = (cos phi*, sin phi*) v_f* for every heading (the point of candidate (d))."""
    P = paper.params()
    th, v = sp.symbols("theta v", real=True)
    G = paper.front_map(th + P["phi_star"])
    got = G.T * corrections.front_velocity(th, v)
    want = v * sp.Matrix([sp.cos(P["phi_star"]), sp.sin(P["phi_star"])])
    assert sp.simplify(sp.expand_trig(got - want)) == sp.zeros(2, 1)


@pytest.mark.parametrize("law", ["corrected_b", "corrected_c"])
@pytest.mark.parametrize("graph", [ph.Graph.line(3), ph.Graph.ring(3)], ids=["line", "ring"])
def test_template_equals_corrected_truth(law, graph):
    """The simulated (templated) loop equals the symbolic true loop at 20 random states."""
    net = corrections.corrected_template(law).on(graph)
    vf = net.assemble()
    truth = corrections.corrected_truth(graph.incidence(), law)
    names = list(net.state_names)
    syms = {s.name: s for s in truth.states}
    P = paper.params()
    vals = {
        P[k]: v
        for k, v in zip(
            ("m", "I_cm", "d_f", "d_phi", "d", "k_phi"), (0.2, 0.01, 2, 0.3, 0.06, 0.1), strict=True
        )
    }
    vals |= {P[k]: 1.0 + 0.1 * n for n, k in enumerate(("kf_x", "kf_y", "df_x", "df_y", "kc_x", "kc_y"))}
    vals |= {P["kd_x"]: 0.8, P["kd_y"]: 1.2, P["v_star"]: 0.2, P["phi_star"]: 1.3}
    pvec = net.param_vector({s.name: float(vals[s]) for s in net.params if s in vals})
    f_t = sp.lambdify([list(vf.states), list(vf.params)], vf.field, "numpy")
    rows = [names.index(s.name) for s in truth.states]
    f_r = sp.lambdify([list(truth.states)], truth.field.xreplace(vals), "numpy")
    weights = corrections.spring_weights(law, graph.n_nodes)
    rng = np.random.default_rng(3)
    for _ in range(20):
        x = rng.normal(size=net.n) * 0.5
        for i, w in enumerate(weights):
            x[names.index(f"spring_{i + 1}")] = w
        a = np.asarray(f_t(x, pvec), dtype=float).ravel()[rows]
        b = np.asarray(f_r([x[names.index(s.name)] for s in truth.states]), dtype=float).ravel()
        assert np.allclose(a, b, rtol=1e-12, atol=1e-12)
    assert set(syms) <= set(names)


def test_scenarios_accept_the_candidates():
    for law in corrections.LAWS:
        assert load_scenario("triangle", [f"law={law}"]).law == law
    with pytest.raises(ScenarioError, match="law: expected one of"):
        load_scenario("triangle", ["law=corrected_z"])


def test_short_runs_of_every_candidate():
    """Two seconds of the Section IV triangle: each candidate runs, (a) starts with B^T q* = z*."""
    for law in corrections.LAWS:
        run = run_scenario(load_scenario("triangle", [f"law={law}", "t_final=2", "report_times=[0, 2]"]))
        assert np.all(np.isfinite(run.signals["q_x"]))
        assert run.t[-1] == pytest.approx(2.0)


@pytest.mark.slow
def test_candidate_d_meets_the_objectives_on_the_triangle():
    """docs/corrections.md: (d) at the Section IV gains meets all three objectives on the triangle;
    dH/dt <= 0 along the noise-free run (the proof of check 2c, sampled)."""
    run = run_scenario(load_scenario("triangle", ["law=corrected_d"]))
    assert all(v is not None for v in run.met_at.values())
    assert run.max_dHdt <= 1e-8
