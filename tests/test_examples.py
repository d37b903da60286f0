"""examples/ run, and what they show is asserted (not just that they run)."""

from __future__ import annotations

import importlib.util
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]


def load(name: str):
    spec = importlib.util.spec_from_file_location(name, ROOT / "examples" / f"{name}.py")
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


def test_section_iv_true_loop_settles_on_the_T5_equilibria(capsys):
    ex = load("section_iv_true_loop")
    from phsym.models.section_iv import GRAPHS

    for name, res in ex.run().items():
        B = np.array(GRAPHS[name][0], dtype=float)
        last, before = res.x[-1], res.x[-2]
        assert np.abs(last - before).max() < 1e-5  # nearly at rest between t = 40 and 60 s
        names = [s.name for s in res.system.states]
        along = [k for k, n in enumerate(names) if n.startswith(("zbar_y", "qbar_y"))]
        assert np.abs(last[along] - before[along]).max() < 1e-6  # the along-track errors are settled
        assert max(abs(res.state(f"phibar_{i}")[-1]) for i in (1, 2, 3)) < 1e-6  # phi -> phi*
        zy = np.array([res.state(f"zbar_y_{j}")[-1] for j in range(1, B.shape[1] + 1)])
        qy = np.array([res.state(f"qbar_y_{i}")[-1] for i in (1, 2, 3)])
        # docs/audit.md T5: qbar_y = -(B k_f zbar_y), k_f = 2 -- and the along-track error stays
        assert np.allclose(qy, -(B @ (2.0 * zy)), atol=1e-7)
        assert np.abs(zy).max() > 1e-3
    ex.main()
    assert "triangle t=  60" in capsys.readouterr().out
