"""Software in the loop (issue 15): the compiled per-robot controllers of law (24) at 100 Hz and
1 kHz on the plant (6), against the continuous-time true closed loop of Section IV, and the same
through the scenario driver (``phsym simulate SCENARIO --set controller=sil``)."""

from __future__ import annotations

import json
from dataclasses import replace

import numpy as np
import pytest

from phsym.models import summary_schema
from phsym.models.scenario import ScenarioError, load_scenario, run_scenario
from phsym.models.section_iv import physical_signals
from phsym.models.section_iv import simulate as continuous
from phsym.models.sil import compare, compare_runs, met_at, run_sil


@pytest.mark.parametrize("name", ["line", "triangle"])
def test_sil_converges_to_continuous_time_with_the_sampling_period(name):
    t_short = 5.0
    ref = physical_signals(name, continuous(name, t_final=20.0, dt_out=0.01))
    slow = run_sil(name, dt=0.01, t_final=20.0)
    err_slow = compare(slow, ref)
    # 100 Hz: within a few mm, mrad, cm/s of continuous time (largest in the initial transient)
    assert err_slow["phi"] < 5e-3 and err_slow["v_f"] < 3e-2 and err_slow["z"] < 1e-2
    # the heading and velocity objectives (1 % from some time on to the end), as in continuous time
    met = met_at(slow)
    assert met["phi"] is not None and met["phi"] < 15.0
    assert met["v_f"] is not None and met["v_f"] < 15.0
    # ten times the rate: the error shrinks (first order: zero-order hold, implicit Euler)
    ref_fast = physical_signals(name, continuous(name, t_final=t_short, dt_out=0.001))
    fast = run_sil(name, dt=0.001, t_final=t_short)
    err_fast = compare(fast, ref_fast)
    n = round(t_short / 0.01) + 1
    head = {k: v[:n] for k, v in ref.items()}
    short = type(slow)(slow.name, slow.dt, slow.t[:n], {k: v[:n] for k, v in slow.signals.items()}, slow.real)
    err_short = compare(short, head)
    for group in ("phi", "v_f", "z"):
        assert err_fast[group] < 0.2 * err_short[group], (group, err_fast, err_short)


def test_sil_with_the_scenarios_noise_behaves_like_continuous_time():
    """line_noise (1 mm position errors held at 100 Hz, the same draws in both runs): the SIL loop
    meets the heading objective when continuous time does, and its velocity stays in the same
    noise band (neither loop keeps v_f within 1 % with this noise)."""
    sc = load_scenario("line_noise", ["t_final=15", "report_times=[0, 15]", "integrator=cvodes"])
    sil, ct = run_scenario(sc), run_scenario(replace(sc, controller="continuous"))
    assert sil.met_at["heading"] is not None and abs(sil.met_at["heading"] - ct.met_at["heading"]) < 0.2
    band = [float(np.max(np.abs(r.signals["v_f"][-500:] - 0.2))) for r in (sil, ct)]
    assert 0.5 * band[1] < band[0] < 1.5 * band[1], band
    diff = compare_runs(sil, ct)["max_abs_difference"]
    assert diff["phi"] < 5e-3 and diff["z"] < 5e-3, diff


# ---------------------------------------------------------------- phsym simulate --set controller=sil


def test_cli_simulate_sil_writes_the_run_and_the_comparison(tmp_path, capsys):
    from phsym.cli import main

    out = tmp_path / "sil"
    args = [
        "simulate",
        "line",
        "--set",
        "controller=sil",
        "--set",
        "t_final=1",
        "--set",
        "report_times=[0, 1]",
    ]
    assert main([*args, "--out", str(out)]) == 0
    text = capsys.readouterr().out
    assert "controller = sil: each robot's compiled controller (double, implicit_euler) at 100 Hz" in text
    names = {p.name for p in out.iterdir()}
    assert {
        "summary.json",
        "states.npz",
        "states.csv",
        "sil_comparison.json",
        "sil_vs_continuous.png",
    } <= names
    assert {"signals.png", "trajectories.png", "energy.png"} <= names
    doc = json.loads((out / "summary.json").read_text())
    summary_schema.validate(doc)  # the same document as a continuous-time run
    assert doc["samples"][0]["q_x"] == [0.83, 1.0, 1.15]  # Table II, the plant's own state
    cmp = json.loads((out / "sil_comparison.json").read_text())
    assert cmp["controller_rate_hz"] == 100.0 and cmp["controller_method"] == "implicit_euler"
    diff = cmp["max_abs_difference"]
    # 100 Hz against continuous time over 1 s: mm / mrad, but not zero (a real sampled loop)
    assert all(1e-6 < diff[k] < 5e-3 for k in ("q", "phi", "v_f", "z")), diff


def test_sil_scenario_converges_with_the_controller_rate():
    """The same scenario at 100 Hz and 1 kHz: the difference to continuous time shrinks by about
    the ratio of the sampling periods (zero-order hold and implicit Euler are first order)."""
    base = ["controller=sil", "t_final=1", "report_times=[0, 1]", "sample_dt=0.01"]
    ct = None
    diffs = []
    for rate in (100, 1000):
        sc = load_scenario("triangle", [*base, f"controller_rate={rate}"])
        sil = run_scenario(sc)
        ct = ct or run_scenario(replace(sc, controller="continuous"))
        diffs.append(compare_runs(sil, ct)["max_abs_difference"])
    for group in ("q", "phi", "v_f", "z"):
        assert diffs[1][group] < 0.2 * diffs[0][group], (group, diffs)


SIL = "controller=sil"


@pytest.mark.parametrize(
    "scenario,overrides,message",
    [
        ("line", ["controller=hil"], r"controller: expected one of \['continuous', 'sil'\], found 'hil'"),
        ("line", [SIL, "controller_rate=300"], r"controller_rate: the sampling .*, found 300$"),
        ("line", [SIL, "controller_rate=0"], r"controller_rate: expected a positive number, found 0"),
        ("line", ["controller_rate=100"], r"\['controller_rate'\]: apply to controller = 'sil' only"),
        (
            "line",
            [SIL, "controller_real=half"],
            r"controller_real: expected one of \['double', 'float'\]",
        ),
        (
            "line",
            [SIL, "controller_method=rk4"],
            r"controller_method: expected one of \['implicit_euler'",
        ),
        ("line", [SIL, 'law="20"'], r"law = '20' uses the relative velocities, which no robot measures"),
        ("line", [SIL, "integrator=c_rk4"], r"integrates the plant with cvodes or idas, found 'c_rk4'"),
        (
            "ring_N",
            [SIL, "robots=21", "integrator=cvodes"],
            r"robots: controller = 'sil' .* at most 20; found 21",
        ),
    ],
)
def test_bad_controller_keys_are_named(scenario, overrides, message):
    with pytest.raises(ScenarioError, match=message):
        load_scenario(scenario, overrides)


def test_sil_refuses_a_failure_scenario_on_the_command_line(tmp_path, capsys):
    from phsym.cli import main

    assert main(["simulate", "ring_failure", "--set", "controller=sil", "--out", str(tmp_path / "x")]) == 3
    assert "failure: controller = 'sil' does not simulate a robot failure" in capsys.readouterr().err
