"""summary.json: a schema version, units, and a JSON Schema every written summary satisfies."""

from __future__ import annotations

import json

import pytest

from phsym.cli import main
from phsym.models import summary_schema
from phsym.models.scenario import SCENARIO_DIR, load_scenario, run_scenario

jsonschema = pytest.importorskip("jsonschema")

SHORT = ["t_final=2", "report_times=[0, 1, 2]"]


def _summary(name: str, extra: list[str] | None = None) -> dict:
    import phsym.models.scenario  # the conftest wrapper validates what summary builds

    doc = phsym.models.scenario.summary(run_scenario(load_scenario(name, SHORT + (extra or []))))
    return json.loads(json.dumps(doc, allow_nan=False))  # as written to summary.json


def test_the_schema_is_a_valid_json_schema():
    jsonschema.Draft202012Validator.check_schema(summary_schema.schema())
    assert summary_schema.schema()["properties"]["schema"]["const"] == summary_schema.SCHEMA_VERSION


@pytest.mark.parametrize("name", ["line", "triangle", "triangle_noise"])
def test_bundled_scenarios_write_valid_summaries(name):
    doc = _summary(name)
    summary_schema.validate(doc)
    assert doc["schema"] == "phsym-summary/1"
    assert doc["units"]["phi"] == "rad" and doc["units"]["max_dHdt"] == "W"
    assert list(doc)[:2] == ["schema", "units"]
    for s in doc["samples"]:  # what the schema cannot say: one entry per robot / per edge
        assert all(len(s[k]) == doc["robots"] for k in ("q_x", "q_y", "phi", "v_f", "v_phi"))
        assert all(len(s[k]) == doc["edges"] for k in ("z_x", "z_y", "zd_x", "zd_y"))


def test_failure_summary_with_nulls_is_valid():
    doc = _summary("ring_failure", ["failure.time=1"])
    summary_schema.validate(doc)
    assert None in doc["samples"][-1]["z_x"]  # the stopped robot's edges are no longer in the network


def test_every_bundled_scenario_file_is_covered():
    bundled = {p.stem for p in SCENARIO_DIR.glob("*.toml")}
    assert bundled == {"line", "line_noise", "ring_N", "ring_failure", "triangle", "triangle_noise"}


def test_cli_simulate_writes_a_valid_summary(tmp_path, capsys):
    out = tmp_path / "run"
    assert main(["simulate", "line", "--out", str(out), "--no-figures", *(f"--set={s}" for s in SHORT)]) == 0
    summary_schema.validate(json.loads((out / "summary.json").read_text()))


@pytest.mark.parametrize(
    ("change", "where"),
    [
        (lambda d: d.pop("schema"), "'schema' is a required property"),
        (lambda d: d.update(schema="phsym-summary/0"), "'phsym-summary/1' was expected"),
        (lambda d: d["units"].update(phi="deg"), "'rad' was expected"),
        (lambda d: d["samples"][0].update(H="big"), "'big' is not of type 'number', 'null'"),
        (lambda d: d.update(extra=1), "Additional properties are not allowed \\('extra' was unexpected\\)"),
        (lambda d: d["objectives"]["heading"].update(met_at=-1.0), "-1.0 is less than the minimum of 0"),
    ],
)
def test_invalid_summaries_are_rejected_by_name(change, where):
    doc = _summary("triangle")
    change(doc)
    with pytest.raises(jsonschema.ValidationError, match=where):
        summary_schema.validate(doc)
