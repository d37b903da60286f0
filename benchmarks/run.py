"""Benchmarks (issue 6): a ring of N robots under the true closed loop of law (24)
(conventions' defaults, the ring_N scenario's initial layout), 20 s simulated, built and run
by each approach side by side in one run:

(a) hand-written vectorised numpy RHS + scipy solve_ivp (BDF, sparse Jacobian pattern)
(b) plain sympy Matrices + lambdify + solve_ivp (BDF, same pattern)
(c) hand-written CasADi SX model + casadi.integrator (cvodes)
(d) hand-written C RHS (benchmarks/handwritten.c) + its RK4 at dt = 1e-3
(e) phsym -> CasADi (map over the kernels) + cvodes
(f) phsym's generated C: RK4 (dt = 1e-3), SDIRK3 (dt = 0.01) and the adaptive ROS34PW2
    (rtol 1e-6 / atol 1e-9), the implicit ones with the block lower-triangular Jacobian
(g) the public path ``ph.simulate(net, x0, [0, 20], params=..., integrator=...)`` with cvodes,
    c_rosenbrock, c_rosenbrock_exact (ROS34PW2 with the exact Jacobian and the structured
    block LU) and c_bdf (variable-order BDF on the same solve; also at rtol 2e-7 / atol 1e-10,
    the loosest tolerance of a sweep at which its error is at most that of cvodes at the common
    tolerances at N = 300, 3000 and 10,000); sim_s is the second call
    (the cached build), first_call_s the first

Each (approach, N) runs in its own process (peak memory = that process's max RSS, Python and
the libraries included) with a 5 minute limit; an approach whose build alone is known to take
longer (b at N >= 3000, see shared/perf-baselines.md) is skipped and reported as such.
Accuracy: max abs error of the final state against CVODES at rtol 1e-11 / atol 1e-13.
Tolerances of the adaptive runs: rtol 1e-6, atol 1e-9.

    python benchmarks/run.py [--sizes 3,30,300,3000,10000] [--out benchmarks/results]

writes results.json, results.md and time_vs_N.png. The N = 100,000 row (c_bdf through
ph.simulate, time per step, peak memory) is benchmarks/large.py. Under a shared machine's changing load the
ratio of two approaches run minutes apart is noisy; ``--interleaved REPS`` instead calls (c)
and the public ph.simulate paths alternately in one process per N (best of REPS rounds, wall
and CPU time) and writes interleaved.json and interleaved.md.
"""

from __future__ import annotations

import argparse
import ctypes
import json
import platform
import resource
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent
ROOT = HERE.parent
sys.path.insert(0, str(ROOT))

T_FINAL = 20.0
GRID = np.linspace(0.0, T_FINAL, 41)
"""The output times of the accuracy over the trajectory (--interleaved): every 0.5 s."""
RTOL, ATOL = 1e-6, 1e-9
# the loosest of a sweep (2026-12-21, session 15, c_bdf with a fresh Jacobian per factorisation:
# rtol 5e-7 to 1.2e-7 at N = 300 and 3000, 5e-7 to 2e-7 at 10000; atol rtol / 2000) at which
# c_bdf's final-state error <= cvodes' at RTOL, ATOL at N = 300, 3000 and 10000 at that rtol and
# every tighter one of the sweep (3e-7 passed too, but 2.5e-7 and 2.2e-7 missed at N = 300 by
# 2-4 %: the final state's error is not monotone in rtol); over the 40 output times its error
# is below cvodes' there too
RTOL_TIGHT, ATOL_TIGHT = 2e-7, 1e-10
LIMIT_S = 300
APPROACHES = (
    "a_numpy_bdf",
    "b_sympy_lambdify",
    "c_casadi_sx",
    "d_handwritten_c",
    "e_phsym_casadi",
    "f_phsym_c_rk4",
    "f_phsym_c_implicit",
    "f_phsym_c_rosenbrock",
    "g_simulate_cvodes",
    "g_simulate_c_rosenbrock",
    "g_simulate_c_rosenbrock_exact",
    "g_simulate_c_bdf",
    "g_simulate_c_bdf_tight",
)
SKIP = {
    ("b_sympy_lambdify", n): "build > 5 min (sympy ~31 ms/robot + lambdify; perf-baselines.md)"
    for n in (3000, 10000)
}


def values() -> dict[str, float]:
    from phsym.models.section_iv import table_values

    return {s.name: float(v) for s, v in table_values().items()}


PNAMES = (
    "I_cm",
    "d",
    "d_f",
    "d_phi",
    "df_x",
    "df_y",
    "k_phi",
    "kc_x",
    "kc_y",
    "kd_x",
    "kd_y",
    "kf_x",
    "kf_y",
    "m",
    "phi_star",
    "v_star",
)


def initial(N: int) -> np.ndarray:
    import phsym as ph
    from phsym.models.formation import formation_template
    from phsym.models.scenario import initial_state, load_scenario

    sc = load_scenario("ring_N", [f"robots={N}"])
    return initial_state(sc, formation_template().on(ph.Graph.ring(N)))


def ring(N: int):
    return np.array([(j + 1) % N for j in range(N)]), np.arange(N)  # head, tail


def sparsity(N: int):
    from scipy.sparse import lil_matrix

    head, tail = ring(N)
    n = 9 * N
    S = lil_matrix((n, n), dtype=np.int8)
    for i in range(N):
        S[5 * i : 5 * i + 5, 5 * i : 5 * i + 5] = 1
    for j in range(N):
        e = 5 * N + 4 * j
        S[e : e + 4, e : e + 4] = 1
        for v in (head[j], tail[j]):
            S[5 * v : 5 * v + 5, e : e + 4] = 1  # node <- edge force
            S[e : e + 2, 5 * v : 5 * v + 5] = 1  # edge <- node front-end velocity
    return S.tocsr()


def numpy_rhs(N: int, p: dict):
    head, tail = ring(N)
    m, I, d, df, dphi, kphi, vs, ps = (
        p[k] for k in ("m", "I_cm", "d", "d_f", "d_phi", "k_phi", "v_star", "phi_star")
    )
    kf, dfc, kc, kd = (np.array([p[f"{k}_x"], p[f"{k}_y"]]) for k in ("kf", "df", "kc", "kd"))

    def f(t, x):
        X = x[: 5 * N].reshape(N, 5)
        E = x[5 * N :].reshape(N, 4)
        phi = X[:, 2] + ps
        c, s = np.cos(phi), np.sin(phi)
        vf, vp = X[:, 3] / m + vs, X[:, 4] / I
        y = np.stack([c * vf - d * s * vp, s * vf + d * c * vp], 1)
        e = E[:, :2] - kd * E[:, 2:]
        w = kf * E[:, :2] + dfc * kc * e
        a = np.zeros((N, 2))
        np.add.at(a, head, w)
        np.add.at(a, tail, -w)
        fn = np.stack(
            [
                c * X[:, 3] / m,
                s * X[:, 3] / m,
                X[:, 4] / I,
                -df * X[:, 3] / m - (c * X[:, 0] + s * X[:, 1]) - (c * a[:, 0] + s * a[:, 1]),
                -kphi * np.tanh(X[:, 2]) - dphi * X[:, 4] / I - d * (-s * a[:, 0] + c * a[:, 1]),
            ],
            1,
        )
        fe = np.concatenate([y[head] - y[tail], kc * e], 1)
        return np.concatenate([fn.ravel(), fe.ravel()])

    return f


def sympy_rhs(N: int, p: dict):
    """Plain sympy: symbols per robot and edge, the field as a Matrix, lambdify."""
    import sympy as sp

    head, tail = ring(N)
    P = {k: sp.Float(v) for k, v in p.items()}
    X = [sp.symbols(f"qx{i} qy{i} ph{i} pf{i} pp{i}", real=True) for i in range(N)]
    E = [sp.symbols(f"zx{j} zy{j} dx{j} dy{j}", real=True) for j in range(N)]
    phis = [x[2] + P["phi_star"] for x in X]
    vf = [x[3] / P["m"] + P["v_star"] for x in X]
    vp = [x[4] / P["I_cm"] for x in X]
    y = [
        sp.Matrix([sp.cos(ph) * a - P["d"] * sp.sin(ph) * b, sp.sin(ph) * a + P["d"] * sp.cos(ph) * b])
        for ph, a, b in zip(phis, vf, vp, strict=True)
    ]
    A = [sp.zeros(2, 1) for _ in range(N)]
    fe = []
    for j, e in enumerate(E):
        ex, ey = e[0] - P["kd_x"] * e[2], e[1] - P["kd_y"] * e[3]
        w = sp.Matrix(
            [P["kf_x"] * e[0] + P["df_x"] * P["kc_x"] * ex, P["kf_y"] * e[1] + P["df_y"] * P["kc_y"] * ey]
        )
        A[head[j]] += w
        A[tail[j]] -= w
        fe += [*(y[head[j]] - y[tail[j]]), P["kc_x"] * ex, P["kc_y"] * ey]
    fn = []
    for i, x in enumerate(X):
        c, s = sp.cos(phis[i]), sp.sin(phis[i])
        fn += [
            c * x[3] / P["m"],
            s * x[3] / P["m"],
            x[4] / P["I_cm"],
            -P["d_f"] * x[3] / P["m"] - (c * x[0] + s * x[1]) - (c * A[i][0] + s * A[i][1]),
            -P["k_phi"] * sp.tanh(x[2])
            - P["d_phi"] * x[4] / P["I_cm"]
            - P["d"] * (-s * A[i][0] + c * A[i][1]),
        ]
    F = sp.Matrix(fn + fe)
    flat = [s for x in X for s in x] + [s for e in E for s in e]
    g = sp.lambdify([flat], F, "numpy")
    return lambda t, x: np.asarray(g(x), dtype=float).ravel()


def casadi_sx(N: int, p: dict):
    import casadi as ca

    head, tail = ring(N)
    x = ca.SX.sym("x", 9 * N)
    X = ca.reshape(x[: 5 * N], 5, N)
    E = ca.reshape(x[5 * N :], 4, N)
    phi = X[2, :] + p["phi_star"]
    c, s = ca.cos(phi), ca.sin(phi)
    vf, vp = X[3, :] / p["m"] + p["v_star"], X[4, :] / p["I_cm"]
    Y = ca.vertcat(c * vf - p["d"] * s * vp, s * vf + p["d"] * c * vp)
    Bh = ca.DM(ca.Sparsity.triplet(N, N, list(head), list(range(N))), 1.0)
    Bt = ca.DM(ca.Sparsity.triplet(N, N, list(tail), list(range(N))), 1.0)
    B = Bh - Bt
    ex = E[0, :] - p["kd_x"] * E[2, :]
    ey = E[1, :] - p["kd_y"] * E[3, :]
    W = ca.vertcat(
        p["kf_x"] * E[0, :] + p["df_x"] * p["kc_x"] * ex, p["kf_y"] * E[1, :] + p["df_y"] * p["kc_y"] * ey
    )
    A = ca.mtimes(W, B.T)
    fn = ca.vertcat(
        c * X[3, :] / p["m"],
        s * X[3, :] / p["m"],
        X[4, :] / p["I_cm"],
        -p["d_f"] * X[3, :] / p["m"] - (c * X[0, :] + s * X[1, :]) - (c * A[0, :] + s * A[1, :]),
        -p["k_phi"] * ca.tanh(X[2, :])
        - p["d_phi"] * X[4, :] / p["I_cm"]
        - p["d"] * (-s * A[0, :] + c * A[1, :]),
    )
    fe = ca.vertcat(ca.mtimes(Y, B), p["kc_x"] * ex, p["kc_y"] * ey)
    xdot = ca.vertcat(ca.vec(fn), ca.vec(fe))
    return x, xdot


def peak_mb() -> float:
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0


def time_calls(fn, min_time: float = 0.3) -> float:
    """Median seconds per call over >= 5 batches."""
    fn()
    k, t0 = 1, time.perf_counter()
    while time.perf_counter() - t0 < min_time / 5:
        fn()
        k += 1
    reps = max(1, k)
    batches = []
    for _ in range(5):
        t0 = time.perf_counter()
        for _ in range(reps):
            fn()
        batches.append((time.perf_counter() - t0) / reps)
    return float(np.median(batches))


def phsym_build(N: int, cache: Path | None, compile_c: bool):
    """declare + compose + verify + export (+ generate + compile)."""
    import phsym as ph
    from phsym.models import paper
    from phsym.models.formation import formation_template

    t0 = time.perf_counter()
    tmpl = formation_template()  # declare: robot + edge kernels from the computed model
    checks = [ph.verify(paper.robot_closed_loop_node(front_ports=True)), ph.verify(paper.edge_coupling("24"))]
    assert all(c.status is ph.Status.PROVED for c in checks)  # the templates' pH structure, once
    net = tmpl.on(ph.Graph.ring(N))  # compose
    cas = ph.network_casadi(net)  # export
    lib = ph.load_network(net, cache_dir=cache) if compile_c else None  # generate + compile
    return net, cas, lib, time.perf_counter() - t0


def one(approach: str, N: int, out: Path) -> dict:
    """Run one (approach, N) in this process; the final state goes to ``out``."""
    p = values()
    x0 = initial(N)
    res: dict = {"approach": approach, "N": N}
    if approach == "reference":
        import phsym as ph

        net, cas, _, _ = phsym_build(N, None, False)
        t0 = time.perf_counter()
        r = ph.simulate(
            net,
            x0,
            GRID,
            params={k: p[k] for k in PNAMES},
            integrator=ph.Cvodes(1e-11, 1e-13, 10**7),
        )
        res["sim_s"] = time.perf_counter() - t0
        xf = r.x[-1]
        np.save(out.with_name(f"reference_trajectory_{N}.npy"), r.x)  # at GRID
    elif approach in ("a_numpy_bdf", "b_sympy_lambdify"):
        from scipy.integrate import solve_ivp

        t0 = time.perf_counter()
        f = numpy_rhs(N, p) if approach[0] == "a" else sympy_rhs(N, p)
        S = sparsity(N)
        res["build_s"] = time.perf_counter() - t0
        res["rhs_ns_per_robot"] = time_calls(lambda: f(0.0, x0)) * 1e9 / N
        t0 = time.perf_counter()
        sol = solve_ivp(f, (0.0, T_FINAL), x0, method="BDF", jac_sparsity=S, rtol=RTOL, atol=ATOL)
        res["sim_s"] = time.perf_counter() - t0
        res["rhs_calls"] = int(sol.nfev)
        xf = sol.y[:, -1]
    elif approach == "c_casadi_sx":
        import casadi as ca

        t0 = time.perf_counter()
        x, xdot = casadi_sx(N, p)
        F = ca.integrator(
            "F", "cvodes", {"x": x, "ode": xdot}, 0.0, T_FINAL, {"abstol": ATOL, "reltol": RTOL}
        )
        fx = ca.Function("f", [x], [xdot])
        res["build_s"] = time.perf_counter() - t0
        res["rhs_ns_per_robot"] = time_calls(lambda: fx(x0)) * 1e9 / N
        t0 = time.perf_counter()
        xf = np.array(F(x0=x0)["xf"]).ravel()
        res["sim_s"] = time.perf_counter() - t0
        st = F.stats()
        res["rhs_calls"] = int(st.get("nfevals", 0))
        res["steps"] = int(st.get("nsteps", 0))
    elif approach == "d_handwritten_c":
        import phsym as ph

        t0 = time.perf_counter()
        lib = ctypes.CDLL(
            str(ph.compile_c([HERE / "handwritten.c"], "handwritten", cache_dir=Path(tempfile.mkdtemp())))
        )
        res["build_s"] = time.perf_counter() - t0
        head, tail = (np.ascontiguousarray(a, dtype=np.intc) for a in ring(N))
        pv = np.array([p[k] for k in PNAMES])
        x = x0.copy()
        work = np.zeros(5 * 9 * N + 4 * N)
        dp, ip = ctypes.POINTER(ctypes.c_double), ctypes.POINTER(ctypes.c_int)
        lib.hw_rk4.argtypes = [
            ctypes.c_long,
            ctypes.c_long,
            ip,
            ip,
            dp,
            dp,
            ctypes.c_double,
            ctypes.c_long,
            dp,
        ]
        args = (N, N, head.ctypes.data_as(ip), tail.ctypes.data_as(ip))
        t0 = time.perf_counter()
        lib.hw_rk4(
            *args,
            x.ctypes.data_as(dp),
            pv.ctypes.data_as(dp),
            1e-3,
            round(T_FINAL / 1e-3),
            work.ctypes.data_as(dp),
        )
        res["sim_s"] = time.perf_counter() - t0
        res["rhs_calls"] = 4 * round(T_FINAL / 1e-3)
        xf = x
        res["rhs_ns_per_robot"] = c_rhs_timing(N)["handwritten_ns_per_robot"]
    elif approach == "e_phsym_casadi":
        import phsym as ph

        net, cas, _, b = phsym_build(N, None, False)
        pv = net.param_vector({k: p[k] for k in PNAMES})
        t0 = time.perf_counter()
        strategy = ph.Cvodes(RTOL, ATOL)
        F = strategy._make(cas, 0.0, [T_FINAL])  # what ph.simulate builds: cvodes on the expanded map
        res["build_s"] = b + time.perf_counter() - t0  # like (c): the integrator is part of the build
        res["rhs_ns_per_robot"] = time_calls(lambda: cas.f(x0, [], pv)) * 1e9 / N
        t0 = time.perf_counter()
        xf = np.array(F(x0=x0, p=pv)["xf"]).ravel()
        res["sim_s"] = time.perf_counter() - t0
        st = F.stats()
        res["rhs_calls"], res["steps"] = int(st.get("nfevals", 0)), int(st.get("nsteps", 0))
    elif approach.startswith("f_phsym_c"):
        net, cas, lib, b = phsym_build(N, Path(tempfile.mkdtemp()), True)
        res["build_s"] = b
        pv = net.param_vector({k: p[k] for k in PNAMES})
        if approach.endswith("rosenbrock"):  # adaptive, at the tolerances of (c) and (e)
            t0 = time.perf_counter()
            traj, st, stats = lib.integrate_adaptive([0.0, T_FINAL], x0, pv, RTOL, ATOL)
            res["sim_s"] = time.perf_counter() - t0
            if st:
                raise RuntimeError(f"{approach}: status {st}")
            res["rhs_calls"], res["steps"] = stats["rhs"], stats["steps"]
        else:
            method, dt = ("rk4", 1e-3) if approach.endswith("rk4") else ("implicit", 1e-2)
            t0 = time.perf_counter()
            traj, st, done, iters = lib.simulate(method, dt, round(T_FINAL / dt), round(T_FINAL / dt), x0, pv)
            res["sim_s"] = time.perf_counter() - t0
            if st:
                raise RuntimeError(f"{approach}: status {st} after {done} steps")
            res["dt"] = dt
            res["rhs_calls"] = (
                4 * round(T_FINAL / dt) if method == "rk4" else int(iters) + 3 * round(T_FINAL / dt)
            )
        rt = c_rhs_timing(N)  # the generated RHS and benchmarks/handwritten.c, in one executable
        res["rhs_ns_per_robot"] = rt["phsym_ns_per_robot"]
        res["rhs_handwritten_ns_per_robot"] = rt["handwritten_ns_per_robot"]
        res["rhs_ratio_vs_handwritten"] = rt["phsym_ns_per_robot"] / rt["handwritten_ns_per_robot"]
        xf = traj[-1]
    elif approach.startswith("g_simulate_"):  # the public path: ph.simulate, called twice
        import phsym as ph

        net, _, _, b = phsym_build(N, None, False)
        cache = Path(tempfile.mkdtemp())
        integ = {
            "g_simulate_cvodes": ph.Cvodes(RTOL, ATOL),
            "g_simulate_c_rosenbrock": ph.CRosenbrock(RTOL, ATOL, cache),
            "g_simulate_c_rosenbrock_exact": ph.CRosenbrock(RTOL, ATOL, cache, "exact"),
            "g_simulate_c_bdf": ph.CBDF(RTOL, ATOL, cache),
            # at RTOL / ATOL c_bdf's final-state error is 2-5x cvodes'; these give at most cvodes' error
            "g_simulate_c_bdf_tight": ph.CBDF(RTOL_TIGHT, ATOL_TIGHT, cache),
        }[approach]
        params = {k: p[k] for k in PNAMES}
        t0 = time.perf_counter()
        ph.simulate(net, x0, [0.0, T_FINAL], params=params, integrator=integ)
        res["first_call_s"] = time.perf_counter() - t0  # builds (CasADi / C) and integrates
        res["build_s"] = b
        t0 = time.perf_counter()
        r = ph.simulate(net, x0, [0.0, T_FINAL], params=params, integrator=integ)
        res["sim_s"] = time.perf_counter() - t0  # the second call: the cached build, integration only
        res["steps"] = int(r.stats.get("steps", 0))
        res["rhs_calls"] = int(r.stats.get("rhs", 0))
        xf = r.x[-1]
    else:
        raise SystemExit(f"unknown approach {approach}")
    res["peak_mb"] = peak_mb()
    np.save(out, xf)
    return res


def c_rhs_timing(N: int) -> dict:
    """ns per robot of one RHS evaluation in C (no Python in the loop), phsym vs hand-written
    (benchmarks/rhs_timer.c: alternating batches, best of each, CPU time; median of 5 runs)."""
    import phsym as ph
    from phsym.models.formation import formation_template

    d = Path(tempfile.mkdtemp())
    gen = ph.generate_network_c(formation_template(), d)
    exe = ph.compile_c(
        [HERE / "rhs_timer.c", HERE / "handwritten.c", *gen.sources],
        "rhs_timer",
        shared=False,
        flags=("-std=c99", "-O2", "-D_POSIX_C_SOURCE=199309L", f"-I{d}"),
        cache_dir=d,
    )
    runs = [
        json.loads(subprocess.run([str(exe), str(N)], capture_output=True, text=True, check=True).stdout)
        for _ in range(5)
    ]
    return {
        k: float(np.median([r[k] for r in runs])) for k in ("phsym_ns_per_robot", "handwritten_ns_per_robot")
    }


def interleaved(N: int, reps: int, reference: Path) -> list[dict]:
    """The expert baseline (c) and the public ph.simulate paths called alternately in one
    process, ``reps`` rounds after a warm-up call each (so all see the same machine load);
    best wall and CPU time per approach, and the speed-up over (c) of each. Then, untimed,
    the accuracy: the max abs error of the final state, and over the 40 output times of GRID,
    against the reference trajectory (``reference``: CVODES at rtol 1e-11, at GRID). The
    c_bdf runs through GRID take the same steps as the timed calls (their output times are
    interpolated), which the row checks (``grid_run_same``: the same final state to the bit);
    (c) and g_simulate_cvodes through GRID are CVODES runs of their own (CasADi's integrator
    with an output grid takes other steps), so their errors over GRID are of a run like the
    timed one, not of the timed one."""
    import casadi as ca

    import phsym as ph

    p = values()
    x0 = initial(N)
    x, xdot = casadi_sx(N, p)
    F = ca.integrator("F", "cvodes", {"x": x, "ode": xdot}, 0.0, T_FINAL, {"abstol": ATOL, "reltol": RTOL})
    net, _, _, _ = phsym_build(N, None, False)
    params = {k: p[k] for k in PNAMES}
    cache = Path(tempfile.mkdtemp())

    def public(integ):
        return lambda: ph.simulate(net, x0, [0.0, T_FINAL], params=params, integrator=integ).x[-1]

    integs = {
        "g_simulate_cvodes": ph.Cvodes(RTOL, ATOL),
        "g_simulate_c_bdf": ph.CBDF(RTOL, ATOL, cache),
        "g_simulate_c_bdf_tight": ph.CBDF(RTOL_TIGHT, ATOL_TIGHT, cache),
        # the same on two threads (the same results to the bit; wall time is what they gain)
        "g_simulate_c_bdf_2threads": ph.CBDF(RTOL, ATOL, cache, threads=2),
        "g_simulate_c_bdf_tight_2threads": ph.CBDF(RTOL_TIGHT, ATOL_TIGHT, cache, threads=2),
    }
    runs = {"c_casadi_sx": lambda: np.array(F(x0=x0)["xf"]).ravel()}
    runs |= {k: public(integ) for k, integ in integs.items()}
    finals = {k: f() for k, f in runs.items()}  # warm-up: builds
    wall: dict[str, list[float]] = {k: [] for k in runs}
    cpu: dict[str, list[float]] = {k: [] for k in runs}
    for _ in range(reps):
        for k, f in runs.items():
            t0, c0 = time.perf_counter(), time.process_time()
            finals[k] = f()
            cpu[k].append(time.process_time() - c0)
            wall[k].append(time.perf_counter() - t0)
    ref = np.load(reference)
    FG = ca.integrator("FG", "cvodes", {"x": x, "ode": xdot}, 0.0, GRID[1:], {"abstol": ATOL, "reltol": RTOL})
    rows = []
    for k in runs:
        if k == "c_casadi_sx":
            traj = np.vstack([x0, np.array(FG(x0=x0)["xf"]).T])
        else:
            traj = ph.simulate(net, x0, GRID, params=params, integrator=integs[k]).x
        rows.append(
            {
                "approach": k,
                "N": N,
                "wall_s": min(wall[k]),
                "cpu_s": min(cpu[k]),
                "speedup_wall": min(wall["c_casadi_sx"]) / min(wall[k]),
                "speedup_cpu": min(cpu["c_casadi_sx"]) / min(cpu[k]),
                "max_abs_error": float(np.abs(finals[k] - ref[-1]).max()),
                "max_abs_error_grid": float(np.abs(traj[1:] - ref[1:]).max()),
                "grid_run_same": bool(np.array_equal(traj[-1], finals[k])),
            }
        )
    return rows


def spawn(approach: str, N: int, work: Path) -> dict:
    if (approach, N) in SKIP:
        return {"approach": approach, "N": N, "skipped": SKIP[(approach, N)]}
    out = work / f"{approach}_{N}.npy"
    t0 = time.perf_counter()
    try:
        proc = subprocess.run(
            [sys.executable, __file__, "--one", approach, str(N), str(out)],
            capture_output=True,
            text=True,
            timeout=LIMIT_S,
        )
    except subprocess.TimeoutExpired:
        return {"approach": approach, "N": N, "skipped": f"over {LIMIT_S} s"}
    if proc.returncode != 0:
        return {"approach": approach, "N": N, "error": proc.stderr.strip().splitlines()[-1:]}
    res = json.loads(proc.stdout.strip().splitlines()[-1])
    res["wall_s"] = time.perf_counter() - t0
    res["final_state"] = str(out)
    return res


def machine() -> str:
    try:
        cpu = next(
            ln.split(":", 1)[1].strip()
            for ln in Path("/proc/cpuinfo").read_text().splitlines()
            if "model name" in ln
        )
    except (OSError, StopIteration):
        cpu = platform.processor()
    import os

    return (
        f"{cpu}, {os.cpu_count()} cores, {platform.system()} {platform.release()}, "
        f"Python {platform.python_version()}"
    )


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--sizes", default="3,30,300,3000,10000")
    ap.add_argument("--approaches", default=",".join(APPROACHES))
    ap.add_argument("--out", default=str(HERE / "results"))
    ap.add_argument("--one", nargs=3, metavar=("APPROACH", "N", "OUT"), help=argparse.SUPPRESS)
    ap.add_argument("--report-only", action="store_true", help="redo the table and plot from results.json")
    ap.add_argument(
        "--interleaved",
        type=int,
        default=0,
        metavar="REPS",
        help="instead: (c) and the public ph.simulate paths alternately in one process per N, "
        "best of REPS rounds (writes interleaved.json, interleaved.md)",
    )
    ap.add_argument("--interleaved-one", nargs=3, metavar=("N", "REPS", "REF"), help=argparse.SUPPRESS)
    args = ap.parse_args()
    if args.one:
        print(json.dumps(one(args.one[0], int(args.one[1]), Path(args.one[2]))))
        return
    if args.interleaved_one:
        n_, reps_, ref_ = args.interleaved_one
        print(json.dumps(interleaved(int(n_), int(reps_), Path(ref_))))
        return
    if args.interleaved:
        write_interleaved([int(s) for s in args.sizes.split(",")], args.interleaved, Path(args.out))
        return
    out = Path(args.out)
    if args.report_only:
        write_report(json.loads((out / "results.json").read_text()), out)
        return
    out.mkdir(parents=True, exist_ok=True)
    work = Path(tempfile.mkdtemp(prefix="phsym-bench-"))
    sizes = [int(s) for s in args.sizes.split(",")]
    rows = []
    for N in sizes:
        ref = spawn("reference", N, work)
        xr = np.load(ref["final_state"]) if "final_state" in ref else None
        print(f"N = {N}: reference in {ref.get('sim_s', float('nan')):.2f} s", flush=True)
        for a in args.approaches.split(","):
            r = spawn(a, N, work)
            if xr is not None and "final_state" in r:
                r["max_abs_error"] = float(np.abs(np.load(r["final_state"]) - xr).max())
            r.pop("final_state", None)
            rows.append(r)
            brief = (
                r.get("skipped")
                or r.get("error")
                or f"sim {r['sim_s']:.3f} s, build {r.get('build_s', 0):.2f} s, "
                f"err {r.get('max_abs_error', float('nan')):.1e}"
            )
            print(f"  {a:22s} {brief}", flush=True)
    doc = {
        "date": time.strftime("%Y-%m-%d"),
        "machine": machine(),
        "t_final": T_FINAL,
        "rtol": RTOL,
        "atol": ATOL,
        "rows": rows,
    }
    (out / "results.json").write_text(json.dumps(doc, indent=2) + "\n")
    write_report(doc, out)
    print(f"wrote {out}/results.json, results.md, time_vs_N.png")


def write_interleaved(sizes: list[int], reps: int, out: Path) -> None:
    """One process per N (its own reference first), the rows of :func:`interleaved`."""
    out.mkdir(parents=True, exist_ok=True)
    work = Path(tempfile.mkdtemp(prefix="phsym-bench-"))
    rows, rhs = [], []
    for N in sizes:
        ref = spawn("reference", N, work)
        if "final_state" not in ref:
            raise SystemExit(f"the reference at N = {N}: {ref}")
        traj = Path(ref["final_state"]).with_name(f"reference_trajectory_{N}.npy")
        proc = subprocess.run(
            [sys.executable, __file__, "--interleaved-one", str(N), str(reps), str(traj)],
            capture_output=True,
            text=True,
            timeout=LIMIT_S * 4,
        )
        if proc.returncode != 0:
            raise SystemExit(proc.stderr)
        for r in json.loads(proc.stdout.strip().splitlines()[-1]):
            rows.append(r)
            print(
                f"N = {N}: {r['approach']:24s} wall {r['wall_s']:.3f} s, cpu {r['cpu_s']:.3f} s, "
                f"speed-up {r['speedup_wall']:.2f} (cpu {r['speedup_cpu']:.2f}), "
                f"err {r['max_abs_error']:.1e}, over the grid {r['max_abs_error_grid']:.1e}"
                f"{'' if r['grid_run_same'] else ' (a run of its own)'}",
                flush=True,
            )
        rt = c_rhs_timing(N)  # the generated RHS against benchmarks/handwritten.c, in C
        rhs.append({"N": N, **rt, "ratio": rt["phsym_ns_per_robot"] / rt["handwritten_ns_per_robot"]})
        print(f"N = {N}: RHS {rhs[-1]}", flush=True)
    with open("/proc/loadavg") as fh:
        load = " ".join(fh.read().split()[:3])
    doc = {
        "date": time.strftime("%Y-%m-%d %H:%M"),
        "machine": machine(),
        "load_average_at_end": load,
        "reps": reps,
        "rows": rows,
        "rhs": rhs,
    }
    (out / "interleaved.json").write_text(json.dumps(doc, indent=2) + "\n")
    lines = [
        f"(c) and the public ph.simulate paths alternately in one process, best of {reps} rounds; "
        f"{doc['machine']}; {doc['date']} (load average at the end {doc['load_average_at_end']}).",
        "",
        "Max abs error against CVODES at rtol 1e-11: of the final state (the timed call's), and over",
        "the 40 output times t = 0.5, 1, ..., 20 (the c_bdf rows: the timed call's steps, with output;",
        "rows marked *: CVODES through the output times, a run of its own).",
        "",
        "| approach | N | wall [s] | CPU [s] | speed-up over (c), wall | CPU | error, final "
        "| error, 40 times |",
        "|---|---|---|---|---|---|---|---|",
    ]
    for r in rows:
        lines.append(
            f"| {r['approach']} | {r['N']} | {r['wall_s']:.3f} | {r['cpu_s']:.3f} | "
            f"{r['speedup_wall']:.2f} | {r['speedup_cpu']:.2f} | {r['max_abs_error']:.1e} | "
            f"{r['max_abs_error_grid']:.1e}{'' if r['grid_run_same'] else ' *'} |"
        )
    lines += [
        "",
        "One RHS evaluation in C (benchmarks/rhs_timer.c: alternating batches, best of each, CPU time):",
        "",
        "| N | generated [ns/robot] | hand-written [ns/robot] | ratio |",
        "|---|---|---|---|",
        *(
            f"| {r['N']} | {r['phsym_ns_per_robot']:.1f} | {r['handwritten_ns_per_robot']:.1f} "
            f"| {r['ratio']:.2f} |"
            for r in rhs
        ),
    ]
    (out / "interleaved.md").write_text("\n".join(lines) + "\n")


def write_report(doc: dict, out: Path) -> None:
    """results.md (all rows, then one approach x N table per measure) and time_vs_N.png."""
    tables = [
        ("20 s simulation [s]", "sim_s", ".3g"),
        ("max abs error of the final state", "max_abs_error", ".1e"),
        ("build [s]", "build_s", ".2f"),
        ("one RHS evaluation [ns per robot]", "rhs_ns_per_robot", ".0f"),
        ("generated RHS / hand-written RHS (the same executable; rows f)", "rhs_ratio_vs_handwritten", ".2f"),
        ("peak RSS [MB]", "peak_mb", ".0f"),
    ]
    text = markdown(doc) + "".join(f"\n### {t}\n\n" + pivot(doc, f, fm) for t, f, fm in tables)
    for r in doc["rows"]:  # speed-up over the expert baseline (c) of the same N, same run
        base = next((b for b in doc["rows"] if b["approach"] == "c_casadi_sx" and b["N"] == r["N"]), None)
        if base and "sim_s" in base and "sim_s" in r:
            r["speedup_vs_c"] = base["sim_s"] / r["sim_s"]
    text += "\n### speed-up over c_casadi_sx (its simulation time / this one's)\n\n"
    text += pivot(doc, "speedup_vs_c", ".2f")
    text += "\n### first ph.simulate call (build + integration) [s]\n\n" + pivot(doc, "first_call_s", ".3g")
    (out / "results.md").write_text(text)
    plot(doc, out / "time_vs_N.png")


def markdown(doc: dict) -> str:
    lines = [
        f"Ring of N robots, law (24), {doc['t_final']:g} s simulated; {doc['machine']}; {doc['date']}.",
        "",
        "| approach | N | build [s] | RHS [ns/robot] | simulation [s] | peak RSS [MB] | max abs error |",
        "|---|---|---|---|---|---|---|",
    ]
    for r in doc["rows"]:
        if "skipped" in r or "error" in r:
            lines.append(f"| {r['approach']} | {r['N']} | {r.get('skipped') or r.get('error')} | | | | |")
            continue
        lines.append(
            f"| {r['approach']} | {r['N']} | {r.get('build_s', 0):.2f} | "
            f"{r.get('rhs_ns_per_robot', float('nan')):.0f} | "
            f"{r['sim_s']:.3f} | {r['peak_mb']:.0f} | {r.get('max_abs_error', float('nan')):.1e} |"
        )
    return "\n".join(lines) + "\n"


def pivot(doc: dict, field: str, fmt: str) -> str:
    """approach x N table of one field (skips and errors shown as such)."""
    sizes = sorted({r["N"] for r in doc["rows"]})
    lines = ["| approach | " + " | ".join(f"N={n}" for n in sizes) + " |", "|---" * (len(sizes) + 1) + "|"]
    for a in APPROACHES:
        cells = []
        for n in sizes:
            r = next((r for r in doc["rows"] if r["approach"] == a and r["N"] == n), None)
            if r is None:
                cells.append("")
            elif "skipped" in r:
                cells.append("skipped")
            elif "error" in r:
                cells.append("error")
            else:
                v = r.get(field)
                cells.append("" if v is None else format(v, fmt))
        lines.append(f"| {a} | " + " | ".join(cells) + " |")
    return "\n".join(lines) + "\n"


def plot(doc: dict, path: Path) -> None:
    from matplotlib.figure import Figure  # no pyplot, no backend switch

    fig = Figure(figsize=(7, 5))
    ax = fig.subplots()
    for a in APPROACHES:
        pts = [(r["N"], r["sim_s"]) for r in doc["rows"] if r["approach"] == a and "sim_s" in r]
        if pts:
            n, t = zip(*pts, strict=True)
            ax.loglog(n, t, "o-", label=a)
    ax.set_xlabel("robots N")
    ax.set_ylabel(f"{doc['t_final']:g} s simulation [s]")
    ax.grid(alpha=0.3, which="both")
    ax.legend(fontsize=8)
    ax.set_title("Ring, law (24): simulation time vs N")
    fig.tight_layout()
    fig.savefig(path, dpi=110)


if __name__ == "__main__":
    main()
