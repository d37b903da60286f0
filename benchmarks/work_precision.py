"""Issue 14, work against precision: the ring of benchmarks/run.py (law (24), the ring_N layout,
20 s simulated) integrated by the expert baseline (c) (hand-written CasADi SX + cvodes) and by
the public path ``ph.simulate(..., integrator=ph.CBDF(rtol, atol))`` over a sweep of tolerances
(atol = 1e-3 rtol), each with its steps, RHS evaluations, CPU time (best of REPS, the two called
alternately) and the max abs error of the final state against CVODES at rtol 1e-11 / atol 1e-13.

A ratio at one tolerance pair compares two points of two curves; the sweep shows the curves.
On this problem cvodes' error is nearly flat (4.8e-9 to 8e-9) from rtol 1.5e-6 to 2e-7, so the
matched-accuracy row of benchmarks/run.py (c_bdf at its loosest tolerance with at most cvodes'
error at rtol 1e-6) sets c_bdf against the cheapest point of that plateau.

    python benchmarks/work_precision.py [--sizes 300,3000] [--reps 3] [--out DIR]

writes work_precision.json and work_precision.md (default DIR: benchmarks/results/issue14).
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE))
sys.path.insert(0, str(HERE.parent))

import run  # noqa: E402  (the ring, its parameters and the expert baseline of benchmarks/run.py)

RTOLS = (3e-6, 2e-6, 1.5e-6, 1e-6, 7e-7, 5e-7, 3e-7, 2e-7, 1e-7, 5e-8, 2e-8)


def sweep(N: int, reps: int) -> list[dict]:
    """Both approaches at every tolerance of :data:`RTOLS` for the ring of ``N``."""
    import casadi as ca

    import phsym as ph

    p = run.values()
    x0 = run.initial(N)
    x, xdot = run.casadi_sx(N, p)
    net, _, _, _ = run.phsym_build(N, None, False)
    params = {k: p[k] for k in run.PNAMES}
    ref = np.array(
        ca.integrator(
            "R", "cvodes", {"x": x, "ode": xdot}, 0.0, run.T_FINAL, {"abstol": 1e-13, "reltol": 1e-11}
        )(x0=x0)["xf"]
    ).ravel()
    rows = []
    for rt in RTOLS:
        at = 1e-3 * rt
        F = ca.integrator(
            "F", "cvodes", {"x": x, "ode": xdot}, 0.0, run.T_FINAL, {"abstol": at, "reltol": rt}
        )
        integ = ph.CBDF(rt, at)

        def expert(F=F):
            return np.array(F(x0=x0)["xf"]).ravel()

        def public(integ=integ):
            return ph.simulate(net, x0, [0.0, run.T_FINAL], params=params, integrator=integ)

        public()  # the build, once
        cpu = {"c_casadi_sx": [], "g_simulate_c_bdf": []}
        for _ in range(reps):
            for k, fn in (("c_casadi_sx", expert), ("g_simulate_c_bdf", public)):
                c0 = time.process_time()
                out = fn()
                cpu[k].append(time.process_time() - c0)
                if k == "c_casadi_sx":
                    xf_c, st_c = out, F.stats()
                else:
                    xf_g, st_g = out.x[-1], out.stats
        rows.append(
            {
                "N": N,
                "rtol": rt,
                "atol": at,
                "c_steps": int(st_c["nsteps"]),
                "c_rhs": int(st_c["nfevals"]),
                "c_cpu_s": min(cpu["c_casadi_sx"]),
                "c_error": float(np.abs(xf_c - ref).max()),
                "g_steps": int(st_g["steps"]),
                "g_rhs": int(st_g["rhs"]),
                "g_cpu_s": min(cpu["g_simulate_c_bdf"]),
                "g_error": float(np.abs(xf_g - ref).max()),
            }
        )
        print(json.dumps(rows[-1]), flush=True)
    return rows


def markdown(rows: list[dict], head: str) -> str:
    lines = [
        head,
        "",
        "| N | rtol | (c) steps | (c) RHS | (c) CPU [s] | (c) error | c_bdf steps | c_bdf RHS | "
        "c_bdf CPU [s] | c_bdf error |",
        "|---|---|---|---|---|---|---|---|---|---|",
    ]
    for r in rows:
        lines.append(
            f"| {r['N']} | {r['rtol']:.1e} | {r['c_steps']} | {r['c_rhs']} | {r['c_cpu_s']:.4f} | "
            f"{r['c_error']:.2e} | {r['g_steps']} | {r['g_rhs']} | {r['g_cpu_s']:.4f} | {r['g_error']:.2e} |"
        )
    lines += [
        "",
        "At matched accuracy: for each (c) point, the cheapest c_bdf point of the same N whose error is "
        "at most (c)'s.",
        "",
        "| N | (c) rtol | (c) error | (c) CPU [s] | c_bdf rtol | c_bdf error | c_bdf CPU [s] | speed-up |",
        "|---|---|---|---|---|---|---|---|",
    ]
    for r in rows:
        ok = [g for g in rows if g["N"] == r["N"] and g["g_error"] <= r["c_error"]]
        if not ok:
            lines.append(
                f"| {r['N']} | {r['rtol']:.1e} | {r['c_error']:.2e} | {r['c_cpu_s']:.4f} | none | | | |"
            )
            continue
        g = min(ok, key=lambda g: g["g_cpu_s"])
        lines.append(
            f"| {r['N']} | {r['rtol']:.1e} | {r['c_error']:.2e} | {r['c_cpu_s']:.4f} | {g['rtol']:.1e} | "
            f"{g['g_error']:.2e} | {g['g_cpu_s']:.4f} | {r['c_cpu_s'] / g['g_cpu_s']:.2f}x |"
        )
    return "\n".join(lines) + "\n"


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--sizes", default="300,3000")
    ap.add_argument("--reps", type=int, default=3)
    ap.add_argument("--out", type=Path, default=HERE / "results" / "issue14")
    ap.add_argument(
        "--report-only", action="store_true", help="redo the table from DIR's work_precision.json"
    )
    a = ap.parse_args()
    if a.report_only:
        doc = json.loads((a.out / "work_precision.json").read_text())
        head = (a.out / "work_precision.md").read_text().splitlines()[0]
        (a.out / "work_precision.md").write_text(markdown(doc["rows"], head))
        return
    rows = [r for N in (int(s) for s in a.sizes.split(",")) for r in sweep(N, a.reps)]
    a.out.mkdir(parents=True, exist_ok=True)
    (a.out / "work_precision.json").write_text(json.dumps({"machine": run.machine(), "rows": rows}, indent=1))
    head = (
        f"Work against precision, {run.machine()}; {time.strftime('%Y-%m-%d %H:%M')}; "
        f"CPU time best of {a.reps}, (c) and ph.simulate called alternately; atol = 1e-3 rtol."
    )
    (a.out / "work_precision.md").write_text(markdown(rows, head))


if __name__ == "__main__":
    main()
