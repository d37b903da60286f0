"""The README's Python blocks run as written; the CLI's subcommands and exit codes."""

from __future__ import annotations

import json
import re
from pathlib import Path

import numpy as np
import pytest

from phsym.cli import main

ROOT = Path(__file__).resolve().parents[1]


def readme_blocks() -> list[str]:
    text = (ROOT / "README.md").read_text()
    return re.findall(r"```python\n(.*?)```", text, flags=re.S)


def test_readme_has_the_two_commands():
    text = (ROOT / "README.md").read_text()
    assert "pip install -e . && phsym reproduce --out results" in text
    assert 'pip install -e ".[test]" && pytest' in text


def test_readme_python_blocks_run(capsys):
    blocks = readme_blocks()
    assert len(blocks) >= 4
    namespace: dict = {}
    for block in blocks:
        exec(compile(block, "README.md", "exec"), namespace)
    out = capsys.readouterr().out
    assert "mass_spring_damper: dH/dt <= y^T u -- PROVED" in out
    assert "R: expected (2, 2), found (1, 2)" in out
    assert "0 0.336432 -0.023299" in out  # "Deploying the controller": robot_2's compiled step
    assert "(0, 1, 1, 0) 30 (11, 29)" in out  # the templated team: types, run-time parameters, states


def test_cli_verify_exit_codes(capsys, tmp_path):
    assert main(["verify", "models/components.py:mass_spring_damper"]) == 0
    assert "PROVED" in capsys.readouterr().out
    assert main(["verify", "phsym.models.components:dc_motor", "--json"]) == 0
    data = json.loads(capsys.readouterr().out)
    assert data["status"] == "proved" and data["checks"][2]["method"] == "diagonal"
    bad = tmp_path / "bad.py"
    bad.write_text(
        "import sympy as sp\nimport phsym as ph\n"
        "def neg():\n"
        "    x = sp.Symbol('x', real=True); r = sp.Symbol('r', positive=True)\n"
        "    return ph.PHSystem('neg', (x,), x**2/2, [[0]], R=[[-r]], params=(r,))\n"
        "def broken():\n"
        "    x = sp.Symbol('x', real=True)\n"
        "    return ph.PHSystem('broken', (x,), x**2/2, [[1]])\n"
    )
    assert main(["verify", f"{bad}:neg"]) == 1
    assert main(["verify", f"{bad}:broken"]) == 3
    assert "J must be skew-symmetric" in capsys.readouterr().err
    assert main(["verify", "phsym.models.components:nothing"]) == 3
    assert main(["verify", "no_colon"]) == 3
    assert main(["verify", "missing.py:f"]) == 3


def test_cli_verify_inconclusive_exit_code(tmp_path):
    f = tmp_path / "inc.py"
    f.write_text(
        "import sympy as sp\nimport phsym as ph\n"
        "def inc():\n"
        "    x = sp.Symbol('x', real=True)\n"
        "    y = sp.Symbol('y', real=True)\n"
        "    m = x**4*y**2 + x**2*y**4 - 3*x**2*y**2 + 1\n"
        "    return ph.PHSystem('inc', (x, y), (x**2 + y**2)/2, [[0, 0], [0, 0]], R=[[m, 0], [0, 0]])\n"
    )
    assert main(["verify", f"{f}:inc"]) == 2


@pytest.mark.slow  # about 55 s; CI also runs the README's reproduce command itself
def test_cli_reproduce_writes_complete_report(tmp_path):
    out = tmp_path / "results"
    out.mkdir()  # an empty directory is accepted (one with files of the user's is not: test_outdir_safety)
    assert main(["reproduce", "--out", str(out)]) == 0
    names = sorted(p.name for p in out.iterdir())
    assert names == [
        ".phsym-output",
        "audit.md",
        "energy_triangle.png",
        "fig2_trajectories.png",
        "fig3_line.png",
        "fig4_triangle.png",
        "generated",
        "ring_failure.png",
        "scenarios",
        "scenarios.md",
        "triangle.gif",
        "verification.json",
        "verification.md",
    ]
    for f in (
        "fig2_trajectories.png",
        "fig3_line.png",
        "fig4_triangle.png",
        "energy_triangle.png",
        "ring_failure.png",
    ):
        assert (out / f).stat().st_size > 10_000, f  # a real figure, not an empty file
    assert (out / "triangle.gif").read_bytes()[:6] == b"GIF89a"
    scen = sorted(p.name for p in (out / "scenarios").iterdir())
    assert scen == sorted(["line", "triangle", "line_noise", "triangle_noise", "ring_failure", "ring_N"])
    doc = json.loads((out / "scenarios" / "line" / "summary.json").read_text())
    assert [s["t"] for s in doc["samples"]] == [0, 1, 5, 10, 20, 40, 60]
    assert abs(doc["samples"][-1]["phi"][0] - np.pi / 2) < 1e-6
    assert doc["objectives"]["formation"]["met_at"] is None  # the along-track offset (audit T5)
    assert (out / "generated" / "network" / "formation_24.c").read_bytes() == (
        ROOT / "generated" / "network" / "formation_24.c"
    ).read_bytes()
    for name in ("line", "triangle"):
        gen = out / "generated" / name
        assert (gen / f"paper_{name}.c").read_bytes() == (
            ROOT / "generated" / name / f"paper_{name}.c"
        ).read_bytes()
    assert (out / "audit.md").read_text() == (ROOT / "docs" / "audit.md").read_text()
    data = json.loads((out / "verification.json").read_text())
    status = {d["case"]: d["status"] for d in data}
    assert status["negative resistor (must be refuted)"] == "refuted"
    assert status["ring of 6 masses"] == "proved"
    assert not list(tmp_path.glob(".results.*"))  # no temporary left behind


def test_cli_requires_subcommand():
    with pytest.raises(SystemExit) as exc:
        main([])
    assert exc.value.code == 64  # EX_USAGE, not 2 (INCONCLUSIVE)
