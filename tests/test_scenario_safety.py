"""Scenario safety (issue 17): names that are safe directory names, validation of the
time grid, noise, failure and inapplicable keys, diverging runs that fail with the time they
diverged, summary.json as strict JSON, failure times of every integrator, CasADi's per-step
warnings silenced, the SUNDIALS ODE expanded to SX and the memory estimate before a run."""

from __future__ import annotations

import dataclasses
import json
import shutil

import casadi as ca
import numpy as np
import pytest
import sympy as sp

import phsym as ph
from phsym.cli import main
from phsym.models import scenario as scn
from phsym.models.scenario import ScenarioError, load_scenario, run_scenario, summary

SHORT = ["t_final=1", "report_times=[0, 1]"]


def _write(tmp_path, text: str, name: str = "s.toml"):
    f = tmp_path / name
    f.write_text(text)
    return f


# ---------------------------------------------------------------------------- 1. names


@pytest.mark.parametrize("name", ["../victim", "/tmp/abs", "a/b", "a b", "", "..", "x.y"])
def test_unsafe_scenario_names_are_rejected(tmp_path, name):
    with pytest.raises(ScenarioError, match=r"name: expected an identifier of letters, digits"):
        load_scenario(_write(tmp_path, f"name = {json.dumps(name)}\n"))


def test_generate_does_not_write_outside_out(tmp_path, capsys):
    spec = _write(tmp_path, 'name = "../victim"\n')
    out = tmp_path / "out"
    assert main(["generate", str(spec), "--out", str(out), "--no-build"]) == 3
    assert "name: expected an identifier" in capsys.readouterr().err
    assert not (tmp_path / "victim").exists() and not out.exists()
    assert load_scenario("ring_N").name == "ring_N"  # bundled names are identifiers


# ---------------------------------------------------------------------------- 4. validation


@pytest.mark.parametrize(
    ("text", "message"),
    [
        ("dt = 5.42e-23\n", r"dt: expected 1 ms divided by an integer of at most 1e\+06"),
        ("dt = 2e-3\n", r"dt: expected 1 ms divided by an integer"),
        (
            'integrator = "c_rk4"\ndt = 1e-9\nt_final = 60\n',
            r"dt: t_final / dt = 6e\+10 steps of c_rk4, more than 1e\+09",
        ),
        ("t_final = 1e-12\n", r"t_final: expected a positive multiple of 1 ms, found 1e-12"),
        ("t_final = 1.0005\n", r"t_final: expected a positive multiple of 1 ms"),
        ("sample_dt = 1e-13\n", r"sample_dt: expected a positive multiple of 1 ms, found 1e-13"),
        ("t_final = 1\nreport_times = [0]\nsample_dt = 2\n", r"sample_dt: 2.0 is longer than t_final"),
        ("[noise]\nrate = 1e13\n", r"noise.rate: the hold period 1/rate must be a positive multiple of 1 ms"),
        ("[noise]\nrate = 2000\n", r"noise.rate: .* found rate = 2000"),
        ("[noise]\nrate = 300\n", r"noise.rate: .* 1000/rate an integer"),
        (
            'graph = "ring"\nrobots = 6\n[failure]\ntime = 1e-13\nrobot = 2\n',
            r"failure.time: expected a multiple of 1 ms in \[1 ms, t_final = 60.0\], found 1e-13",
        ),
        ('graph = "ring"\nrobots = 6\n[failure]\ntime = 0\nrobot = 2\n', r"failure.time: .* found 0"),
        ('graph = "ring"\nrobots = 6\n[failure]\ntime = 61\nrobot = 2\n', r"failure.time: .* found 61"),
        (
            "[initial]\nq_x = [0, 1, 2]\nq_y = [0, 0, 0]\nphi = [1, 1, 1]\nseed = 3\n",
            r"\['initial.seed'\]: do not apply to initial.layout = 'explicit'",
        ),
        (
            '[initial]\nlayout = "formation"\nq_x = [0, 1, 2]\n',
            r"\['initial.q_x'\]: do not apply to initial.layout = 'formation'",
        ),
        ("zstar = [[0.4, 0.0], [0.4, 0.0]]\nspacing = 0.5\n", r"spacing: applies to zstar = 'polygon' only"),
        ("description = 3\n", r"description: expected a string"),
    ],
)
def test_scenario_values_the_driver_cannot_honour_name_the_key(tmp_path, text, message):
    with pytest.raises(ScenarioError, match=message):
        load_scenario(_write(tmp_path, text))


def test_edge_values_that_the_driver_honours_are_accepted(tmp_path):
    sc = load_scenario("line", ["noise.rate=1000", "dt=1e-6", "integrator=c_rk4"])
    assert sc.noise.rate == 1000 and sc.dt == 1e-6
    assert load_scenario("ring_failure", ["failure.time=60"]).failure.time == 60  # (0, t_final]
    assert load_scenario("ring_failure", ["failure.time=0.001"]).failure.time == 0.001
    with pytest.raises(ScenarioError, match=r"\['initial.seed'\]: do not apply"):
        load_scenario("line", ["initial.seed=4"])


def test_failure_at_t_final_runs():
    sc = load_scenario("ring_failure", ["t_final=1", "report_times=[0, 1]", "failure.time=1"])
    run = run_scenario(sc)
    assert run.failed_robot == 4 and np.isfinite(run.max_dHdt)


# ---------------------------------------------------------------------------- 3. divergence

DIVERGING = ["integrator=c_rk4", "kc_x=3000", "t_final=5", "report_times=[0, 1, 5]"]


def test_a_diverging_run_fails_with_the_time():
    with pytest.raises(ph.IntegratorError, match=r"c_rk4: the run diverged: H = .* at t = 1\.\d+ s"):
        run_scenario(load_scenario("triangle", DIVERGING))


def test_cli_simulate_of_a_diverging_run_exits_non_zero(tmp_path, capsys):
    out = tmp_path / "run"
    args = ["simulate", "triangle", "--out", str(out), "--no-figures"]
    assert main([*args, *(a for d in DIVERGING for a in ("--set", d))]) == 1
    err = capsys.readouterr().err
    assert "diverged" in err and "at t = 1." in err
    assert not out.exists()  # no summary with "H": Infinity


def test_summary_is_strict_json_and_flags_non_finite_values():
    run = run_scenario(load_scenario("triangle", [*SHORT, "integrator=c_implicit"]))
    doc = summary(run)
    assert "non_finite" not in doc
    json.dumps(doc, allow_nan=False)
    sig = {**run.signals, "H": np.full_like(run.signals["H"], np.inf)}
    bad = dataclasses.replace(
        run, signals=sig, max_dHdt=float("nan"), final_error={**run.final_error, "formation": np.inf}
    )
    doc = summary(bad)
    text = json.dumps(doc, allow_nan=False)
    assert doc["max_dHdt"] is None and doc["samples"][0]["H"] is None
    assert doc["non_finite"] == [
        "samples[0].H",
        "samples[1].H",
        "objectives.formation.final_error",
        "max_dHdt",
    ]
    assert "Infinity" not in text and "NaN" not in text


# ---------------------------------------------------------------------------- 9. failure times


def test_c_rk4_reports_the_absolute_failure_time():
    # the state overflows in the C loop: the time is absolute, not within the 1 s chunk
    sc = load_scenario("triangle", ["integrator=c_rk4", "kc_x=3300", "t_final=5", "report_times=[0, 1, 5]"])
    with pytest.raises(ph.IntegratorError, match=r"c_rk4 \(dt = 0.001\) failed at t = 0\.9\d+ s"):
        run_scenario(sc)
    net = sc.template().on(sc.graph_obj)
    p = net.param_vector({s.name: sc.values[s.name] for s in net.params})
    st = scn._Stepper(sc, net, p)
    # the same state given as the state at t = 2 s: the time reported is 2 s later
    with pytest.raises(ph.IntegratorError, match=r"c_rk4 \(dt = 0.001\) failed at t = 2\.9\d+ s"):
        st.advance(scn.initial_state(sc, net), 1000, 2.0)


@pytest.mark.parametrize("plugin", ["cvodes", "idas"])
def test_sundials_report_the_absolute_failure_time_and_one_message(plugin, capfd):
    sc = load_scenario("triangle", [*SHORT, f"integrator={plugin}"])
    net = sc.template().on(sc.graph_obj)
    p = net.param_vector({s.name: sc.values[s.name] for s in net.params})
    st = scn._Stepper(sc, net, p)
    assert isinstance(st._dae["ode"], ca.SX)  # item 5: expanded, linear in N
    x, q = st._dae["x"], st._dae["p"]
    st._dae = {"x": x, "p": q, "ode": x * x}  # x' = x^2: x(t) = 1 / (1/x0 - (t - t0))
    x0 = np.zeros(net.n)
    x0[0] = 2.0  # blows up 0.5 s after t0
    with pytest.raises(ph.IntegratorError, match=rf"{plugin} failed between t = 3\.49\d s and 3\.5 s"):
        st.advance(x0, 1000, 3.0)
    captured = capfd.readouterr()
    assert len((captured.out + captured.err).splitlines()) < 10  # not 100,000 warnings


@pytest.mark.parametrize("plugin", ["cvodes", "idas"])
def test_ph_simulate_blow_up_prints_one_error(plugin, capfd):
    x = sp.Symbol("x", real=True)
    vf = ph.VectorField("blow", (x,), [x**2], hamiltonian=x**2 / 2)
    with pytest.raises(ph.IntegratorError, match=rf"{plugin} failed between t = 0.9 and 1"):
        ph.simulate(vf, [1.0], np.linspace(0, 2, 21), integrator=plugin)
    captured = capfd.readouterr()
    assert len((captured.out + captured.err).splitlines()) < 10


# ---------------------------------------------------------------------------- 5. memory


def test_memory_estimate_refuses_a_run_that_cannot_fit(monkeypatch):
    sc = load_scenario("ring_N", ["robots=100000", "integrator=cvodes"])
    need = scn.memory_estimate(sc)
    assert need > 100000 * 10_000  # bytes: SX graph, integrator and the sampled signals
    monkeypatch.setattr(scn, "_available_memory", lambda: need // 2)
    with pytest.raises(ph.IntegratorError, match=r"ring_N: needs about .* GB .* available"):
        run_scenario(sc)


def test_cli_simulate_says_it_cannot_fit_before_starting(tmp_path, monkeypatch, capsys):
    monkeypatch.setattr(scn, "_available_memory", lambda: 10**6)
    out = tmp_path / "big"
    assert main(["simulate", "ring_N", "--set", "robots=200", "--out", str(out)]) == 1
    assert "needs about" in capsys.readouterr().err and not out.exists()


def test_ring_200_under_cvodes_runs():
    sc = load_scenario("ring_N", ["robots=200", "integrator=cvodes", "t_final=0.2", "report_times=[0, 0.2]"])
    run = run_scenario(sc)
    assert run.signals["q_x"].shape == (3, 200) and np.isfinite(run.max_dHdt)


@pytest.mark.skipif(shutil.which("gcc") is None and shutil.which("cc") is None, reason="no C compiler")
@pytest.mark.parametrize("integ", ["c_bdf", "c_rosenbrock"])
def test_an_adaptive_c_network_method_names_its_failure_and_keeps_the_rows_reached(integ, tmp_path):
    # x' = x^2 on every node, x(t) = 1 / (1 - t) from x0 = 1: it blows up at t = 1. The
    # adaptive methods fail by their step size, not by a Newton iteration at a fixed dt (the
    # message used to say "reduce dt or raise newton_maxit", which they do not have; review 13)
    x, a, yh, yt = sp.symbols("x a yh yt", real=True)
    node = ph.NodeKernel((x,), (a,), [x**2 + 0 * a], [x])
    edge = ph.EdgeKernel((), (yh,), (yt,), [], [0 * yh], [0 * yt])
    net = ph.NetworkTemplate(f"blowup_{integ}", node, edge, ()).on(ph.Graph.line(2))
    t = np.linspace(0.0, 2.0, 21)
    with pytest.raises(ph.IntegratorError, match=r"step size fell below its minimum") as err:
        ph.simulate(net, [1.0, 1.0], t, integrator=ph.integrator(integ, cache_dir=tmp_path))
    assert "newton_maxit" not in str(err.value) and "reduce dt" not in str(err.value)
    # the states at the output times passed before the failure, interpolated
    lib = ph.load_network(net, cache_dir=tmp_path)
    run = {"c_bdf": lib.integrate_bdf, "c_rosenbrock": lib.integrate_adaptive}[integ]
    traj, st, _ = run(t, [1.0, 1.0], [], 1e-8, 1e-10)
    # t = 0, 0.1, ..., 0.9; the Rosenbrock method also reaches t = 1 itself, creeping up to the
    # pole (x about 7.6e7 there, 1 / (1 - t) a few 1e-8 before it), and fails after it
    assert st != 0 and traj.shape == ((10, 2) if integ == "c_bdf" else (11, 2))
    assert np.allclose(traj[:10], (1.0 / (1.0 - t[:10]))[:, None], rtol=1e-5, atol=0)
