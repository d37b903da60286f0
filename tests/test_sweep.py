"""Sweeps and Monte Carlo (issue 8): the generic engine, resumable stores, failures in rows,
processes and a Dask LocalCluster on loopback giving the same results as the local run."""

from __future__ import annotations

import json

import numpy as np
import pytest

import phsym as ph
from phsym.cli import main
from phsym.models.sweep import run_sweep

SHORT = ["t_final=1", "report_times=[0, 1]"]
FIELDS = (
    "heading_final_error",
    "velocity_final_error",
    "formation_final_error",
    "max_dHdt",
    "heading_met_at",
)


def _same(a, b):
    assert [r["case_id"] for r in a] == [r["case_id"] for r in b]
    for x, y in zip(a, b, strict=True):
        for k in FIELDS:
            assert x[k] == y[k], (k, x[k], y[k])


def _square(case):
    if case["x"] < 0:
        raise ValueError(f"x = {case['x']} < 0")
    return {"y": case["x"] ** 2}


def test_grid_seeds_and_errors():
    assert ph.grid(a=[1, 2], b=["u"]) == [{"a": 1, "b": "u"}, {"a": 2, "b": "u"}]
    assert ph.seeds(2, 5, "noise.seed") == [{"noise.seed": 5}, {"noise.seed": 6}]
    with pytest.raises(ph.SweepError, match=r"grid axis 'a': expected a non-empty list"):
        ph.grid(a=[])
    with pytest.raises(ph.SweepError, match=r"seeds: expected n >= 1"):
        ph.seeds(0, 1)
    with pytest.raises(ph.SweepError, match="duplicates"):
        ph.sweep(_square, [{"x": 1}, {"x": 1}])
    with pytest.raises(ph.SweepError, match="workers: expected an integer >= 1"):
        ph.sweep(_square, [{"x": 1}], workers=0)


def test_failing_case_is_a_row_and_the_store_resumes(tmp_path):
    cases = ph.grid(x=[1, -1, 3])
    rows = ph.sweep(_square, cases, store=tmp_path)
    assert [r.get("y") for r in rows] == [1, None, 9]
    assert rows[1]["error"] == "ValueError: x = -1 < 0" and rows[0]["error"] is None
    assert len(list(tmp_path.glob("*.json"))) == 3
    (tmp_path / f"{rows[2]['case_id']}.json").unlink()  # as if interrupted before the last case
    again = ph.sweep(_square, cases, store=tmp_path)
    assert [r["resumed"] for r in again] == [True, False, False]  # the failed case is retried
    assert [r.get("y") for r in again] == [1, None, 9]


def test_scenario_sweep_processes_match_in_process():
    cases = ph.grid(kf_x=[1.0, 3.0], kc_x=[2.0])
    local = run_sweep("triangle", cases, [*SHORT, "integrator=c_implicit"])
    pooled = run_sweep("triangle", cases, [*SHORT, "integrator=c_implicit"], workers=2)
    _same(local, pooled)
    assert local[0]["formation_final_error"] != local[1]["formation_final_error"]  # the gain matters


def test_dask_local_cluster_matches_the_local_run(tmp_path):
    distributed = pytest.importorskip("dask.distributed")
    cases = ph.seeds(3, 7)
    local = run_sweep("line_noise", cases, SHORT)
    with (
        distributed.LocalCluster(
            n_workers=2, threads_per_worker=1, host="127.0.0.1", dashboard_address=None
        ) as cl,
        distributed.Client(cl) as client,
    ):
        remote = run_sweep("line_noise", cases, SHORT, client=client, store=tmp_path)
        _same(local, remote)
        bad = run_sweep("line_noise", [{"noise.seed": 1}, {"noise.std": -1.0}], SHORT, client=client)
    assert bad[0]["error"] is None and "noise.std: expected a number >= 0" in bad[1]["error"]
    assert len({r["heading_final_error"] for r in local}) == 3  # different seeds, different runs


def test_cli_sweep(tmp_path, capsys):
    out = tmp_path / "sw"
    args = ["sweep", "triangle", "--grid", "kf_x=1,2", "--grid", "kc_x=[1, 3]", "--out", str(out)]
    assert main([*args, "--set", "t_final=1", "--set", "report_times=[0, 1]"]) == 0
    table = np.genfromtxt(out / "table.csv", delimiter=",", names=True, dtype=None, encoding=None)
    assert table.shape == (4,) and list(table["kf_x"]) == [1, 1, 2, 2] and list(table["kc_x"]) == [1, 3, 1, 3]
    assert (out / "sweep.png").stat().st_size > 10_000
    assert main([*args, "--set", "t_final=1", "--set", "report_times=[0, 1]"]) == 0
    assert "4 resumed" in capsys.readouterr().out
    assert main(["sweep", "triangle", "--out", str(tmp_path / "x")]) == 3
    assert (
        main(
            [
                "sweep",
                "line_noise",
                "--samples",
                "2",
                "--out",
                str(tmp_path / "mc"),
                "--set",
                "t_final=1",
                "--set",
                "report_times=[0, 1]",
            ]
        )
        == 0
    )
    rows = [json.loads(p.read_text()) for p in (tmp_path / "mc" / "cases").glob("*.json")]
    assert sorted(r["noise.seed"] for r in rows) == [0, 1]
