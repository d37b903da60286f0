"""``phsym generate SCENARIO --set key=value``: the templated C and the input for that size."""

from __future__ import annotations

import subprocess

import numpy as np

from phsym.cli import main


def test_generate_with_overrides_writes_that_size(tmp_path, capsys):
    """ring_N at robots=5: input.txt holds the 5-ring, run.sh and the built main are sized for
    it (-DMAX_NODES), and the built main integrates that input (its CSV has t and the 5 * 7 node
    and 5 * 4 edge states of states.txt)."""
    out = tmp_path / "gen"
    assert (
        main(
            [
                "generate",
                "ring_N",
                "--set",
                "robots=5",
                "--set",
                "t_final=2",
                "--set",
                "report_times=[0, 2]",
                "--out",
                str(out),
            ]
        )
        == 0
    )
    printed = capsys.readouterr().out
    d = out / "ring_N"
    lines = (d / "input.txt").read_text().splitlines()
    assert lines[0] == "5 5"
    assert lines[1:6] == ["1 0", "2 1", "3 2", "4 3", "0 4"]  # ring edges head tail (0-based)
    run = (d / "run.sh").read_text()
    assert "-DMAX_NODES=5 -DMAX_EDGES=5" in run and "./main implicit 0.001 2.0 100 < input.txt" in run
    exe = next(line.split(" ", 1)[1] for line in printed.splitlines() if line.startswith("built "))
    res = subprocess.run(
        [exe, "implicit", "0.001", "0.01", "10"],
        stdin=(d / "input.txt").open(),
        capture_output=True,
        text=True,
        check=True,
    )
    rows = res.stdout.splitlines()
    # a T_FINAL that DT does not divide is refused (0.3 into 1 ended at 0.9, silently), and a
    # graph beyond the build's storage names the macros that size it
    with (d / "input.txt").open() as inp:
        bad = subprocess.run([exe, "implicit", "0.3", "1", "1"], stdin=inp, capture_output=True, text=True)
    assert bad.returncode == 2 and "T_FINAL = 1 is not a whole number of steps DT = 0.3" in bad.stderr
    big = subprocess.run(
        [exe, "implicit", "0.001", "0.01", "10"], input="7 7\n", capture_output=True, text=True
    )
    assert big.returncode == 2 and "-DMAX_NODES=" in big.stderr, big.stderr
    data = np.array([[float(v) for v in r.split(",")] for r in rows[1:]])
    names = (d / "states.txt").read_text().splitlines()
    assert len(names) == 5 * 7 + 5 * 4 and names[0] == "x0 qbar_x_1" and names[-1] == "x54 zd_y_5"
    assert data.shape == (2, 1 + len(names))
    assert np.all(np.isfinite(data))
    x0 = np.array(lines[-1].split(), dtype=float)
    assert np.array_equal(data[0, 1:], x0)  # the first row is the initial state of input.txt
    # run.sh builds its main from the C beside it (with the strict flags) and runs it, from any
    # directory (it called a ./main that only the build cache held)
    assert "-Wall -Wextra -Werror -pedantic" in run
    res = subprocess.run(["sh", str(d / "run.sh")], cwd=tmp_path, capture_output=True, text=True, check=True)
    rows = res.stdout.splitlines()
    assert rows[0].startswith("t,") and len(rows) == 1 + 21, rows[:3]  # t = 0, 0.1, ..., 2 (every 100 steps)
    assert (d / "main").is_file()


def test_generate_override_errors(tmp_path, capsys):
    out = tmp_path / "gen"
    assert main(["generate", "ring_N", "--set", "nokey=1", "--out", str(out)]) == 3
    assert "--set nokey: unknown key" in capsys.readouterr().err
    assert main(["generate", "ring_N", "--set", "robots=2", "--out", str(out)]) == 3
    assert "robots: expected an integer >= 3, found 2" in capsys.readouterr().err
    assert main(["generate", "ring_N", "network", "--set", "robots=5", "--out", str(out)]) == 3
    assert (
        "--set applies to scenarios (TOML path or bundled name), not to ['network']"
        in capsys.readouterr().err
    )
    assert main(["generate", "line", "--controller", "--set", "robots=5", "--out", str(out)]) == 3
    assert "not to --controller" in capsys.readouterr().err
    assert not out.exists()  # nothing written
