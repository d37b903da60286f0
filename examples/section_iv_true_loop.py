"""Section IV of the paper with the *true* closed loop of law (24) (exploratory).

Simulates ``phsym.models.section_iv.scenario("line")`` and ``("triangle")`` -- plant (6) + law (24)
+ extension (23), Table I/II, conventions' defaults -- with CVODES via ``phsym.simulate`` and
prints the errors at t = 20, 40, 60 s. Run: ``python examples/section_iv_true_loop.py``.
The full scenario machinery (TOML files, figures, summary.json) is issue 5.
"""

from __future__ import annotations

import numpy as np

import phsym as ph
from phsym.models.section_iv import GRAPHS, scenario

TIMES = [0.0, 20.0, 40.0, 60.0]


def run() -> dict[str, ph.SimulationResult]:
    """One CVODES run per graph, sampled at ``TIMES``."""
    out = {}
    for name in GRAPHS:
        sc = scenario(name)
        out[name] = ph.simulate(
            sc.system, sc.x0, TIMES, params=sc.params, integrator=ph.Cvodes(rtol=1e-8, atol=1e-10)
        )
    return out


def main() -> None:
    for name, res in run().items():
        _, zstar = GRAPHS[name]
        M = len(zstar)
        for k, tk in enumerate(res.t[1:], start=1):
            zb = [(res.state(f"zbar_x_{j}")[k], res.state(f"zbar_y_{j}")[k]) for j in range(1, M + 1)]
            rel = [np.hypot(*e) / np.hypot(*zs) for e, zs in zip(zb, zstar, strict=True)]
            heading = max(abs(res.state(f"phibar_{i}")[k]) for i in (1, 2, 3))
            print(
                f"{name:8s} t={tk:4.0f}  max|phibar|={heading:.1e}"
                f"  zbar_y [mm]={np.round([1e3 * e[1] for e in zb], 2).tolist()}"
                f"  |zbar|/|z*| [%]={np.round([100 * x for x in rel], 2).tolist()}"
            )


if __name__ == "__main__":
    main()
