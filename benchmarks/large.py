"""Issue 14, the large-N row: the ring of benchmarks/run.py (law (24), the ring_N layout, 20 s
simulated, rtol 1e-6 / atol 1e-9) at N = 100,000, and at smaller N for the check that the time
per step grows linearly in N, through the public path ``ph.simulate(net, x0, [0, 20],
params=..., integrator=ph.CBDF(...))``. Each N runs in its own process: the first call (the
block plan and the C build, then the integration) and the second (the cached build), wall and
CPU time, steps, time per step and per step and robot, and the process's peak RSS. The expert
baseline (c) (hand-written CasADi SX + cvodes) runs beside it in its own process, under a time
limit; where it does not finish, the row says so.

    python benchmarks/large.py [--sizes 10000,100000] [--threads 1,2] [--baseline-limit 600] [--out DIR]

(``--threads``: one c_bdf row per thread count, ``ph.CBDF(threads=k)``; the baseline's speed-up
is against the first.)

writes large.json and large.md (default DIR: benchmarks/results/issue14). ``--plot`` only draws
time_vs_N_cpu.png: CPU time of (c) and c_bdf against N from DIR's interleaved.json (N <= 10,000,
``run.py --interleaved``) and large.json.
"""

from __future__ import annotations

import argparse
import json
import resource
import subprocess
import sys
import time
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE))
sys.path.insert(0, str(HERE.parent))

import run  # noqa: E402  (the ring, its parameters and the expert baseline of benchmarks/run.py)


def peak_mb() -> float:
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0


def one_c_bdf(N: int, out: Path, threads: int = 1) -> dict:
    import phsym as ph
    from phsym.models.formation import formation_template

    p = run.values()
    t0 = time.perf_counter()
    x0 = run.initial(N)
    name = "g_simulate_c_bdf" if threads == 1 else f"g_simulate_c_bdf_{threads}threads"
    res: dict = {"approach": name, "N": N, "initial_state_s": time.perf_counter() - t0}
    net = formation_template().on(ph.Graph.ring(N))
    params = {k: p[k] for k in run.PNAMES}
    integ = ph.CBDF(run.RTOL, run.ATOL, threads=threads)
    for key in ("first_call", "sim"):
        t0, c0 = time.perf_counter(), time.process_time()
        r = ph.simulate(net, x0, [0.0, run.T_FINAL], params=params, integrator=integ)
        res[f"{key}_s"], res[f"{key}_cpu_s"] = time.perf_counter() - t0, time.process_time() - c0
    st = r.stats
    res |= {k: int(st[k]) for k in ("steps", "rejected", "rhs", "jacobians", "factorisations")}
    attempts = res["steps"] + res["rejected"]
    res["cpu_per_step_ms"] = 1e3 * res["sim_cpu_s"] / attempts
    res["cpu_per_step_robot_ns"] = 1e9 * res["sim_cpu_s"] / attempts / N
    res["peak_mb"] = peak_mb()
    np.save(out, r.x[-1])
    return res


def one_baseline(N: int, out: Path) -> dict:
    import casadi as ca

    p = run.values()
    x0 = run.initial(N)
    t0 = time.perf_counter()
    x, xdot = run.casadi_sx(N, p)
    F = ca.integrator(
        "F", "cvodes", {"x": x, "ode": xdot}, 0.0, run.T_FINAL, {"abstol": run.ATOL, "reltol": run.RTOL}
    )
    res: dict = {"approach": "c_casadi_sx", "N": N, "build_s": time.perf_counter() - t0}
    t0, c0 = time.perf_counter(), time.process_time()
    xf = np.array(F(x0=x0)["xf"]).ravel()
    res["sim_s"], res["sim_cpu_s"] = time.perf_counter() - t0, time.process_time() - c0
    st = F.stats()
    res["steps"], res["rhs"] = int(st.get("nsteps", 0)), int(st.get("nfevals", 0))
    res["cpu_per_step_ms"] = 1e3 * res["sim_cpu_s"] / max(1, res["steps"])
    res["peak_mb"] = peak_mb()
    np.save(out, xf)
    return res


def spawn(kind: str, N: int, work: Path, limit: float) -> dict:
    out = work / f"{kind}_{N}.npy"
    try:
        proc = subprocess.run(
            [sys.executable, __file__, "--one", kind, str(N), str(out)],
            capture_output=True,
            text=True,
            timeout=limit,
        )
    except subprocess.TimeoutExpired:
        name = "c_casadi_sx" if kind == "baseline" else f"g_simulate_{kind}"
        return {"approach": name, "N": N, "skipped": f"not done within {limit:g} s"}
    if proc.returncode != 0:
        raise SystemExit(proc.stderr)
    res = json.loads(proc.stdout.strip().splitlines()[-1])
    res["final_state"] = str(out)
    return res


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--sizes", default="10000,100000")
    ap.add_argument("--baseline-limit", type=float, default=600.0, help="seconds for (c) per N")
    ap.add_argument("--no-baseline", action="store_true")
    ap.add_argument("--threads", default="1", help="c_bdf's thread counts, e.g. 1,2 (one row each)")
    ap.add_argument("--out", default=str(HERE / "results" / "issue14"))
    ap.add_argument("--one", nargs=3, metavar=("KIND", "N", "OUT"), help=argparse.SUPPRESS)
    ap.add_argument("--plot", action="store_true", help="only draw time_vs_N_cpu.png from DIR's JSON")
    args = ap.parse_args()
    if args.plot:
        plot(Path(args.out))
        return
    if args.one:
        kind, n_, path = args.one[0], int(args.one[1]), Path(args.one[2])
        if kind == "baseline":
            print(json.dumps(one_baseline(n_, path)))
        else:  # c_bdf, or c_bdf_<k>threads
            k = 1 if kind == "c_bdf" else int(kind.removeprefix("c_bdf_").removesuffix("threads"))
            print(json.dumps(one_c_bdf(n_, path, k)))
        return
    import tempfile

    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    work = Path(tempfile.mkdtemp(prefix="phsym-large-"))
    rows = []
    for N in (int(s) for s in args.sizes.split(",")):
        r = None  # (c)'s speed-up and difference are against the first c_bdf row
        for k in (int(v) for v in args.threads.split(",")):
            kind = "c_bdf" if k == 1 else f"c_bdf_{k}threads"
            rk = spawn(kind, N, work, 3600.0)
            rows.append(rk)
            print(f"N = {N}: {kind} {rk}", flush=True)
            r = rk if r is None else r
        if not args.no_baseline and r is not None:
            b = spawn("baseline", N, work, args.baseline_limit)
            if "final_state" in b:
                b["speedup_cpu"] = b["sim_cpu_s"] / r["sim_cpu_s"]
                b["max_abs_diff_vs_c_bdf"] = float(
                    np.abs(np.load(b["final_state"]) - np.load(r["final_state"])).max()
                )
            rows.append(b)
            print(f"N = {N}: baseline {b}", flush=True)
    for r in rows:
        r.pop("final_state", None)
    with open("/proc/loadavg") as fh:
        load = fh.read().split()[:3]
    doc = {
        "date": time.strftime("%Y-%m-%d %H:%M"),
        "machine": run.machine(),
        "load_average_at_end": load,
        "t_final": run.T_FINAL,
        "rtol": run.RTOL,
        "atol": run.ATOL,
        "rows": rows,
    }
    (out / "large.json").write_text(json.dumps(doc, indent=2) + "\n")
    (out / "large.md").write_text(markdown(doc))
    print(f"wrote {out}/large.json, large.md")


def markdown(doc: dict) -> str:
    lines = [
        f"Ring of N robots, law (24), {doc['t_final']:g} s simulated, rtol {doc['rtol']:g} / atol "
        f"{doc['atol']:g}; {doc['machine']}; {doc['date']} "
        f"(load average {' '.join(doc['load_average_at_end'])}).",
        "",
        "| approach | N | first call; (c): its build [s] | 2nd call wall [s] | CPU [s] | steps (+rejected) "
        "| RHS | CPU per step [ms] | per step and robot [ns] | peak RSS [MB] |",
        "|---|---|---|---|---|---|---|---|---|---|",
    ]
    for r in doc["rows"]:
        if "skipped" in r:
            lines.append(f"| {r['approach']} | {r['N']} | {r['skipped']} | | | | | | | |")
            continue
        steps = f"{r['steps']}" + (f" (+{r['rejected']})" if "rejected" in r else "")
        per_robot = r.get("cpu_per_step_robot_ns", 1e6 * r["cpu_per_step_ms"] / r["N"])
        lines.append(
            f"| {r['approach']} | {r['N']} | {r.get('first_call_s', r.get('build_s', 0)):.2f} | "
            f"{r['sim_s']:.2f} | {r['sim_cpu_s']:.2f} | {steps} | {r['rhs']} | {r['cpu_per_step_ms']:.2f} | "
            f"{per_robot:.0f} | {r['peak_mb']:.0f} |"
        )
    return "\n".join(lines) + "\n"


def plot(out: Path) -> None:
    """CPU time of the 20 s simulation against N: (c) and the c_bdf rows of interleaved.json
    (best of its rounds) and, at the other N, of large.json (one call)."""
    from matplotlib.figure import Figure  # no pyplot, no backend switch

    inter = json.loads((out / "interleaved.json").read_text())["rows"]
    large = json.loads((out / "large.json").read_text())["rows"]
    fig = Figure(figsize=(7, 5))
    ax = fig.subplots()
    for name, label in (
        ("c_casadi_sx", "(c) expert: CasADi SX + cvodes"),
        ("g_simulate_c_bdf", "ph.simulate, c_bdf"),
        ("g_simulate_c_bdf_tight", "ph.simulate, c_bdf, matched accuracy"),
    ):
        pts = {r["N"]: r["sim_cpu_s"] for r in large if r["approach"] == name and "sim_cpu_s" in r}
        pts |= {r["N"]: r["cpu_s"] for r in inter if r["approach"] == name}  # best of rounds where run
        if pts:
            n = sorted(pts)
            ax.loglog(n, [pts[k] for k in n], "o-", label=label)
    ax.set_xlabel("robots N")
    ax.set_ylabel("20 s simulation, CPU time [s]")
    ax.grid(alpha=0.3, which="both")
    ax.legend(fontsize=8)
    ax.set_title("Ring, law (24), rtol 1e-6: CPU time vs N")
    fig.tight_layout()
    fig.savefig(out / "time_vs_N_cpu.png", dpi=110)


if __name__ == "__main__":
    main()
