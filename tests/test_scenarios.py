"""Scenario files, the simulation driver, summary.json and the `phsym simulate` command
(issue 5). References: the unrolled true loop of phsym.models.section_iv (CVODES) and the
conventions' objective rule (1 %, from some time to the end, on a 1 ms grid)."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

import phsym as ph
from phsym.cli import main
from phsym.models import section_iv
from phsym.models.scenario import (
    SCENARIO_DIR,
    ScenarioError,
    load_scenario,
    parse_override,
    run_scenario,
    summary,
)

BUNDLED = ("line", "triangle", "line_noise", "triangle_noise", "ring_failure", "ring_N")


def test_bundled_scenarios_load_and_match_section_iv():
    assert sorted(p.stem for p in SCENARIO_DIR.glob("*.toml")) == sorted(BUNDLED)
    for name in BUNDLED:
        load_scenario(name)
    for name in ("line", "triangle"):
        sc = load_scenario(name)
        ref = section_iv.scenario(name)
        assert np.allclose(sc.zstar, ref.zstar, rtol=0, atol=1e-15)
        vals = {s.name: v for s, v in ref.params.items()}
        for k, v in vals.items():
            assert sc.values[k] == pytest.approx(v, rel=1e-15), k
        assert sc.q_x == section_iv.TABLE_II["q_x"] and sc.phi == section_iv.TABLE_II["phi"]


def _write(tmp_path: Path, text: str) -> Path:
    f = tmp_path / "s.toml"
    f.write_text(text)
    return f


@pytest.mark.parametrize(
    ("text", "message"),
    [
        ('robots = 3\ncolour = "red"\n', r"unknown keys \['colour'\]"),
        ("robots = 3.5\n", r"robots: expected an integer, found float 3.5"),
        ("robots = 1\n", r"robots: expected an integer >= 2, found 1"),
        ('graph = "star"\n', r"graph: expected one of \['line', 'ring'\], found 'star'"),
        ("m = -0.1\n", r"m: expected a positive number, found -0.1"),
        ('kf_x = "two"\n', r"kf_x: expected a number, found str 'two'"),
        (
            "t_final = 10\nreport_times = [0, 20]\n",
            r"report_times: \[20.0\] lie outside \[0, t_final = 10.0\]",
        ),
        ("[initial]\nq_x = [0, 1]\nq_y = [0, 0, 0]\nphi = [1, 1, 1]\n", r"initial.q_x: expected 3 values"),
        ("[initial]\nspeed = 1\n", r"unknown keys \['initial.speed'\]"),
        ("zstar = [[0.4, 0.0]]\n", r"zstar: expected 2 pairs \(one per edge of the line\), found 1"),
        (
            'integrator = "euler"\n',
            r"integrator: expected one of \['cvodes', 'idas', 'c_rk4', 'c_implicit'\]",
        ),
        ("dt = 3e-4\n", r"dt: expected 1 ms divided by an integer"),
        ("[noise]\nstd = -1\n", r"noise.std: expected a number >= 0, found -1"),
        (
            'graph = "ring"\nrobots = 6\n[failure]\ntime = 20.0\nrobot = 9\n',
            r"failure.robot: expected 1..6, found 9",
        ),
        ("[failure]\ntime = 20.0\nrobot = 2\n", r"failure: needs a ring of at least 4 robots"),
        ("robots = [\n", r"not valid TOML"),
    ],
)
def test_bad_scenario_files_name_the_key(tmp_path, text, message):
    with pytest.raises(ScenarioError, match=message):
        load_scenario(_write(tmp_path, text))


def test_overrides_are_toml_values_and_unknown_keys_fail():
    assert parse_override("kf_x=3") == ("kf_x", 3)
    assert parse_override("report_times=[0,1,5]") == ("report_times", [0, 1, 5])
    assert parse_override("feedforward=as_printed_12") == ("feedforward", "as_printed_12")
    sc = load_scenario("ring_N", ["robots=300", "integrator=c_implicit", "noise.std=0.002", "t_final=120"])
    assert sc.robots == 300 and len(sc.zstar) == 300 and sc.noise.std == 0.002 and sc.t_final == 120
    assert load_scenario("line", ["friction=as_printed"]).friction == "as_printed"
    with pytest.raises(ScenarioError, match=r"--set gain: unknown key"):
        load_scenario("line", ["gain=3"])
    with pytest.raises(ScenarioError, match=r"--set noise.sigma: unknown key"):
        load_scenario("line", ["noise.sigma=3"])
    with pytest.raises(ScenarioError, match=r"--set kf_x: '\[1' is not a TOML value"):
        load_scenario("line", ["kf_x=[1"])
    with pytest.raises(ScenarioError, match=r"friction: expected one of \['physical', 'as_printed'\]"):
        load_scenario("line", ["friction=sideways"])
    with pytest.raises(ScenarioError, match=r"scenario 'nosuch': no such file"):
        load_scenario("nosuch")


def _met_at(t, err, tol):
    """First grid time after the last violation (None if violated at the end)."""
    bad = err > tol
    if bad[-1]:
        return None
    return 0.0 if not bad.any() else t[np.nonzero(bad)[0][-1] + 1]


def test_objectives_against_an_independent_1ms_evaluation():
    """met_at and final errors of the driver (templated network, CVODES in 1 s chunks) against
    the unrolled Section IV loop integrated by phsym.simulate on a 1 ms grid (20 s)."""
    sc = load_scenario("line", ["t_final=20", "report_times=[0, 10, 20]"])
    run = run_scenario(sc)
    ref = section_iv.scenario("line")
    t = np.round(np.arange(20001) * 1e-3, 6)
    res = ph.simulate(ref.system, ref.x0, t, params=ref.params, integrator=ph.Cvodes(rtol=1e-10, atol=1e-12))
    head = np.max(np.abs(np.stack([res.state(f"phibar_{i}") for i in (1, 2, 3)])), 0)
    vel = np.max(np.abs(np.stack([res.state(f"pbar_f_{i}") for i in (1, 2, 3)])) / 0.167, 0)
    want_h, want_v = _met_at(t, head, 0.01 * np.pi / 2), _met_at(t, vel, 0.01 * 0.2)
    assert abs(run.met_at["heading"] - want_h) <= 1e-3 + 1e-9
    assert abs(run.met_at["velocity"] - want_v) <= 1e-3 + 1e-9
    zb = np.hypot(res.state("zbar_x_1"), res.state("zbar_y_1"))
    assert run.met_at["formation"] is None and _met_at(t, zb, 0.004) is None
    assert run.final_error["formation"] == pytest.approx(
        max(zb[-1], np.hypot(res.state("zbar_x_2"), res.state("zbar_y_2"))[-1]), rel=1e-5
    )
    doc = summary(run)
    assert [s["t"] for s in doc["samples"]] == [0.0, 10.0, 20.0]
    k = 10000
    assert doc["samples"][1]["phi"][0] == pytest.approx(res.state("phibar_1")[k] + np.pi / 2, abs=1e-7)


def test_summary_schema(tmp_path):
    sc = load_scenario("triangle", ["t_final=2", "report_times=[0, 1, 2]"])
    doc = summary(run_scenario(sc))
    assert set(doc) == {"schema", "units", "scenario", "robots", "edges", "samples", "objectives", "max_dHdt"}
    assert doc["scenario"] == "triangle" and doc["robots"] == 3 and doc["edges"] == 3
    assert len(doc["samples"]) == 3
    for s in doc["samples"]:
        assert set(s) == {"t", "q_x", "q_y", "phi", "v_f", "v_phi", "z_x", "z_y", "zd_x", "zd_y", "H"}
        assert all(
            len(s[k]) == 3 for k in ("q_x", "q_y", "phi", "v_f", "v_phi", "z_x", "z_y", "zd_x", "zd_y")
        )
    assert set(doc["objectives"]) == {"heading", "velocity", "formation"}
    for v in doc["objectives"].values():
        assert set(v) == {"met_at", "final_error"} and (v["met_at"] is None or isinstance(v["met_at"], float))
    json.dumps(doc)  # plain JSON types only
    s0 = doc["samples"][0]
    assert s0["q_x"] == list(section_iv.TABLE_II["q_x"]) and s0["v_f"] == [0.0, 0.0, 0.0]


def test_failure_scenario_drops_the_robot_and_its_edges():
    sc = load_scenario("ring_failure", ["t_final=25", "report_times=[0, 20, 25]"])
    run = run_scenario(sc)
    s = run.signals
    k20 = round(20 / sc.sample_dt)
    i = sc.failure.robot - 1
    assert np.all(s["q_x"][k20 + 1 :, i] == s["q_x"][k20 + 1, i])  # it stopped
    assert np.all(s["v_f"][k20 + 1 :, i] == 0.0)
    g = sc.graph_obj
    dropped = [j for j in range(g.n_edges) if i in (g.head[j], g.tail[j])]
    assert len(dropped) == 2
    assert np.all(np.isnan(s["z_x"][k20 + 1 :, dropped])) and not np.isnan(s["z_x"][k20, dropped]).any()
    others = [r for r in range(sc.robots) if r != i]
    assert np.all(np.diff(s["q_y"][k20:, others], axis=0) > 0)  # the others drive on


def test_noise_is_seeded_and_zero_noise_is_the_nominal_loop():
    base = ["t_final=2", "report_times=[0, 2]"]
    a = run_scenario(load_scenario("line_noise", base))
    b = run_scenario(load_scenario("line_noise", base))
    c = run_scenario(load_scenario("line_noise", [*base, "noise.seed=2"]))
    z = run_scenario(load_scenario("line_noise", [*base, "noise.std=0"]))
    nominal = run_scenario(load_scenario("line", [*base, "integrator=c_implicit"]))
    assert np.array_equal(a.signals["q_x"], b.signals["q_x"])
    assert not np.array_equal(a.signals["q_x"], c.signals["q_x"])
    assert np.abs(z.signals["z_y"] - nominal.signals["z_y"]).max() < 1e-12
    assert 1e-6 < np.abs(a.signals["z_y"] - nominal.signals["z_y"]).max() < 1e-2


def test_cli_simulate_end_to_end(tmp_path, capsys):
    out = tmp_path / "run"
    assert (
        main(
            ["simulate", "triangle", "--out", str(out), "--set", "t_final=2", "--set", "report_times=[0,1,2]"]
        )
        == 0
    )
    names = sorted(p.name for p in out.iterdir())
    assert names == [
        ".phsym-output",
        "energy.png",
        "signals.png",
        "states.csv",
        "states.npz",
        "summary.json",
        "trajectories.png",
    ]
    for f in ("energy.png", "signals.png", "trajectories.png"):
        assert (out / f).stat().st_size > 10_000
    doc = json.loads((out / "summary.json").read_text())
    assert doc["samples"][-1]["t"] == 2.0
    data = np.load(out / "states.npz")
    assert data["q_x"].shape == (201, 3)
    csv = np.loadtxt(out / "states.csv", delimiter=",", skiprows=1)
    assert csv.shape == (201, 1 + 5 * 3 + 4 * 3 + 2)
    assert main(["simulate", "triangle", "--out", str(out), "--set", "nokey=1"]) == 3
    assert "--set nokey: unknown key" in capsys.readouterr().err
    bad = tmp_path / "bad.toml"
    bad.write_text("robots = 'three'\n")
    assert main(["simulate", str(bad), "--out", str(tmp_path / "x")]) == 3
    assert not (tmp_path / "x").exists()  # nothing written half
    assert names == sorted(p.name for p in out.iterdir())  # the earlier result is untouched


def test_cli_generate_scenario_writes_c_and_input(tmp_path, capsys):
    assert main(["generate", "ring_N", "--out", str(tmp_path)]) == 0
    assert "built " in capsys.readouterr().out  # and its main is compiled
    d = tmp_path / "ring_N"
    assert {"formation_24_refs.c", "formation_24_refs_main.c", "input.txt", "run.sh", "states.txt"} <= {
        p.name for p in d.iterdir()
    }
    first = (d / "input.txt").read_text().splitlines()[0]
    assert first == "12 12"


def test_cli_verify_scenario(capsys):
    """`phsym verify SCENARIO`: the claimed (26) is a pH system (proved) but not the closed loop
    of (24) (refuted, audit F6), (24) respects the information pattern (proved), and dH/dt <= 0
    fails along the true loop at the Section IV values (refuted, audit F9): exit code 1."""
    assert main(["verify", "line", "--json"]) == 1
    checks = json.loads(capsys.readouterr().out)
    assert [c["status"] for c in checks] == ["proved", "refuted", "proved", "refuted"]
    assert checks[3]["detail"].startswith("dH/dt = ") and "> 0" in checks[3]["detail"]
    assert main(["verify", "nosuch"]) == 3
    with pytest.raises(SystemExit) as exc:
        main(["verify"])
    assert exc.value.code == 64


def test_cli_audit_writes_the_report(tmp_path):
    out = tmp_path / "docs" / "audit.md"
    assert main(["audit", "--out", str(out)]) == 0
    assert out.read_text() == (Path(__file__).resolve().parents[1] / "docs" / "audit.md").read_text()
