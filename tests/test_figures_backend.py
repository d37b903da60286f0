"""Plotting leaves the caller's matplotlib alone: no matplotlib.use, no pyplot (issue 16)."""

from __future__ import annotations

import os
import re
import subprocess
import sys
import textwrap
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def test_no_backend_switch_in_library_code():
    offenders = sorted(
        str(p.relative_to(ROOT))
        for d in ("phsym", "models")
        for p in (ROOT / d).rglob("*.py")
        if re.search(r"matplotlib\.use\(|import matplotlib\.pyplot", p.read_text())
    )
    assert not offenders, f"matplotlib.use or pyplot in library code: {offenders}"


def test_no_plain_tqdm_in_phsym():
    offenders = sorted(
        str(p.relative_to(ROOT))
        for d in ("phsym", "models")
        for p in (ROOT / d).rglob("*.py")
        if re.search(r"from tqdm import tqdm", p.read_text())
    )
    assert not offenders, f"use tqdm.auto: {offenders}"


SCRIPT = textwrap.dedent(
    """
    import sys
    from types import SimpleNamespace
    import numpy as np
    import matplotlib
    matplotlib.use("svg")  # the caller's choice, which plotting must not change
    from phsym.models import figures, section_iv

    out = sys.argv[1]
    t = np.linspace(0, 2, 21)
    K, N, E = len(t), 3, 2
    sig = {"t": t, "H": np.exp(-t), "dHdt": -np.exp(-t)}
    for i in (1, 2, 3):
        sig[f"phi_{i}"], sig[f"v_f_{i}"] = np.sin(t + i), np.cos(t + i)
    for j in (1, 2):
        sig[f"z_x_{j}"], sig[f"z_y_{j}"] = t * j, -t * j
    section_iv.plot("line", sig, f"{out}/section_iv.png")
    graph = SimpleNamespace(head=(1, 2), tail=(0, 1))
    sc = SimpleNamespace(name="fake", robots=N, values={"d": 0.1, "phi_star": 1.0, "v_star": 0.1},
                         graph_obj=graph, zstar=[(0.5, 0.0), (0.5, 0.0)], law="24", failure=None)
    rng = np.random.default_rng(0)
    signals = {k: rng.normal(size=(K, N)) for k in ("q_x", "q_y", "phi", "v_f")}
    signals |= {k: rng.normal(size=(K, E)) for k in ("z_x", "z_y")}
    signals |= {"H": np.exp(-t), "dHdt": -np.exp(-t)}
    run = SimpleNamespace(t=t, signals=signals, scenario=sc, failed_robot=None, max_dHdt=0.0,
                          met_at={"heading": 1.0})
    figures.plot_energy(run, f"{out}/energy.png")
    figures.plot_signals(run, f"{out}/signals.png")
    figures.plot_trajectories([run], f"{out}/traj.png", times=(0, 1))
    figures.animate(run, f"{out}/anim.gif", frames=3)
    assert matplotlib.get_backend() == "svg", matplotlib.get_backend()
    assert "matplotlib.pyplot" not in sys.modules
    print("ok")
    """
)


def test_plots_keep_the_callers_backend(tmp_path):
    env = {**os.environ, "PYTHONPATH": str(ROOT)}
    out = subprocess.run(
        [sys.executable, "-c", SCRIPT, str(tmp_path)], capture_output=True, text=True, env=env, timeout=300
    )
    assert out.returncode == 0 and out.stdout.strip() == "ok", out.stderr
    for f in ("section_iv.png", "energy.png", "signals.png", "traj.png", "anim.gif"):
        data = (tmp_path / f).read_bytes()
        assert data[:4] in (b"\x89PNG", b"GIF8"), f
