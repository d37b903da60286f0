"""Batch throughput of sweeps (issue 8): the same cases run one by one in this process and on
2 worker processes (phsym.sweep), as cases per second in one run.

    python benchmarks/sweep_bench.py [--cases 16] [--out benchmarks/results]
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE.parent))


def main() -> None:
    import phsym as ph
    from phsym.models.sweep import run_sweep

    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--cases", type=int, default=16)
    ap.add_argument("--out", default=str(HERE / "results"))
    args = ap.parse_args()
    base = ["t_final=20", "report_times=[0, 20]"]
    cases = ph.seeds(args.cases, 100)
    run_sweep("line_noise", ph.seeds(1, 99), base)  # warm the build cache (not timed)
    out = {}
    for workers in (1, 2):
        t0 = time.perf_counter()
        rows = run_sweep("line_noise", cases, base, workers=workers)
        wall = time.perf_counter() - t0
        assert not any(r["error"] for r in rows)
        out[f"workers_{workers}"] = {"wall_s": wall, "cases_per_s": len(cases) / wall}
        print(
            f"workers={workers}: {len(cases)} cases (line_noise, 20 s each) in {wall:.2f} s "
            f"= {len(cases) / wall:.2f} cases/s",
            flush=True,
        )
    out["speedup"] = out["workers_2"]["cases_per_s"] / out["workers_1"]["cases_per_s"]
    print(f"speed-up on 2 workers: {out['speedup']:.2f}x")
    Path(args.out).mkdir(parents=True, exist_ok=True)
    (Path(args.out) / "sweep.json").write_text(json.dumps(out, indent=2) + "\n")


if __name__ == "__main__":
    main()
