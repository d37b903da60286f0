"""Target (iv) of issue 6: the 3-robot Section IV scenarios (line, triangle), 60 s simulated
with phsym's generated fixed-step C (templated network), time per run and max abs error of the
final state against CVODES at rtol 1e-12. One ctypes call per run: the C does all steps.

    python benchmarks/embedded.py [--out benchmarks/results]
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE.parent))


def main() -> None:
    import phsym as ph
    from phsym.models.formation import formation_template
    from phsym.models.scenario import initial_state, load_scenario

    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", default=str(HERE / "results"))
    args = ap.parse_args()
    rows = []
    for name in ("line", "triangle"):
        sc = load_scenario(name)
        net = formation_template().on(sc.graph_obj)
        x0 = initial_state(sc, net)
        p = net.param_vector({s.name: sc.values[s.name] for s in net.params})
        ref = ph.simulate(net, x0, [0.0, 60.0], params=p, integrator=ph.Cvodes(1e-12, 1e-14, 10**7)).x[-1]
        lib = ph.load_network(net)
        for method, dt in (
            ("rosenbrock", 0.05),
            ("rosenbrock", 0.02),
            ("implicit", 0.05),
            ("implicit", 0.02),
            ("rk4", 1e-3),
        ):
            n = round(60.0 / dt)
            times = []
            for _ in range(7):
                t0 = time.perf_counter()
                traj, st, done, _ = lib.simulate(method, dt, n, n, x0, p)
                times.append(time.perf_counter() - t0)
            err = float(np.abs(traj[-1] - ref).max())
            row = {
                "scenario": name,
                "method": method,
                "dt": dt,
                "ms": 1e3 * float(np.median(times)),
                "max_abs_error": err,
                "status": st,
            }
            rows.append(row)
            print(
                f"{name:8s} {method:10s} dt={dt:<6g} {row['ms']:7.2f} ms  error {err:.1e}  status {st}",
                flush=True,
            )
    Path(args.out).mkdir(parents=True, exist_ok=True)
    (Path(args.out) / "embedded.json").write_text(json.dumps(rows, indent=2) + "\n")


if __name__ == "__main__":
    main()
