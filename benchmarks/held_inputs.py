"""Benchmark (issue 13): time-varying inputs in ``ph.simulate`` and ``phsym generate --set``.

(1) A mass-spring-damper driven by a zero-order-hold input of K samples over 10 s (segments
    between the breakpoints: K + the output intervals), with cvodes, c_rk4 and c_implicit at
    dt = 1 ms; wall time per run (the C build is cached before the timing), and the same
    run with a constant input (one integrator call) for scale.
(2) ``phsym generate ring_N --set robots=10000 --out DIR`` on a cold build cache (an empty
    XDG_CACHE_HOME), wall time of the whole command in a new process.

    python benchmarks/held_inputs.py [--out benchmarks/results]

writes held_inputs.json.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent
ROOT = HERE.parent
sys.path.insert(0, str(ROOT))

SAMPLES = (10, 100, 1000, 10000)
INTEGRATORS = ("cvodes", "c_rk4", "c_implicit")


def held_runs() -> list[dict]:
    import phsym as ph
    from phsym.models.components import mass_spring_damper

    msd = mass_spring_damper()
    vals = {"m": 1.0, "k": 4.0, "c": 0.4}
    t = np.linspace(0.0, 10.0, 101)
    rng = np.random.default_rng(0)
    rows = []
    for name in INTEGRATORS:
        integ = ph.integrator(name, **({"dt": 1e-3} if name.startswith("c_") else {}))
        ph.simulate(msd, [1.0, 0.0], t, params=vals, inputs=[0.0], integrator=integ)  # build once
        start = time.perf_counter()
        ph.simulate(msd, [1.0, 0.0], t, params=vals, inputs=[0.5], integrator=integ)
        rows.append({"integrator": name, "samples": 0, "segments": 1, "seconds": time.perf_counter() - start})
        for K in SAMPLES:
            ts = np.arange(K) * (10.0 / K)
            u = ph.Samples(np.append(ts, 10.0), np.append(rng.normal(size=K), 0.0))
            start = time.perf_counter()
            res = ph.simulate(msd, [1.0, 0.0], t, params=vals, inputs=u, integrator=integ)
            rows.append(
                {
                    "integrator": name,
                    "samples": K,
                    "segments": int(res.stats["segments"]),
                    "seconds": time.perf_counter() - start,
                }
            )
            print(rows[-1], flush=True)
    return rows


def generate_cold() -> dict:
    with tempfile.TemporaryDirectory() as tmp:
        env = {**os.environ, "XDG_CACHE_HOME": str(Path(tmp) / "cache")}
        start = time.perf_counter()
        subprocess.run(
            [
                sys.executable,
                "-m",
                "phsym",
                "generate",
                "ring_N",
                "--set",
                "robots=10000",
                "--out",
                f"{tmp}/out",
            ],
            env=env,
            check=True,
            capture_output=True,
            cwd=ROOT,
        )
        return {"command": "phsym generate ring_N --set robots=10000", "seconds": time.perf_counter() - start}


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--out", default=str(HERE / "results"))
    args = ap.parse_args()
    doc = {
        "machine": {"platform": platform.platform(), "cpus": os.cpu_count(), "load": os.getloadavg()},
        "held_inputs": held_runs(),
        "generate_cold_cache": generate_cold(),
    }
    print(doc["generate_cold_cache"])
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    (out / "held_inputs.json").write_text(json.dumps(doc, indent=2) + "\n")


if __name__ == "__main__":
    main()
