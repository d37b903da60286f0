"""Software in the loop: the plant (6) -- the robot model phsym computes from (1) and (3), exported
by :func:`phsym.to_casadi` -- integrated by CVODES between samples with the inputs held, and each
robot's *compiled* controller (the C of :func:`phsym.generate_controller_c`, called through
ctypes) run at a fixed sampling rate. Each controller is given only what it measures: its own
position and heading, and per incident edge the neighbour's front end relative to its own.
"""

from __future__ import annotations

import tempfile
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path

import casadi as ca
import numpy as np
import sympy as sp

import phsym as ph
from phsym.models import paper
from phsym.models.controller import controller_values, paper_controllers, zstar_symbols
from phsym.models.section_iv import GRAPHS, TABLE_I, physical_signals
from phsym.models.section_iv import simulate as continuous

__all__ = [
    "SilRun",
    "SilTrajectory",
    "compare",
    "compare_runs",
    "met_at",
    "plot_runs",
    "plot_sil",
    "record_line",
    "run_scenario_sil",
    "run_sil",
    "simulate_sil",
]


@dataclass(frozen=True)
class SilRun:
    """A SIL run sampled at the controller's sampling instants.

    Attributes
    ----------
    name : str
    dt : float
        Sampling period [s].
    t : ndarray (K,)
    signals : dict
        ``phi_i``, ``v_f_i`` per robot, ``z_x_j``, ``z_y_j`` per edge (front ends), ``u_f_i``,
        ``u_phi_i`` the held inputs.
    real : str
        The C real type the controllers were built with.
    """

    name: str
    dt: float
    t: np.ndarray
    signals: dict
    real: str


@dataclass(frozen=True)
class SilTrajectory:
    """A SIL run on the output grid (``grid`` seconds, a divisor of the sampling period).

    Attributes
    ----------
    t : ndarray (n,)
        The grid times, 0 to t_final.
    plant : ndarray (n, N, 5)
        Each robot's (q_x, q_y, phi, p_f, p_phi) of (6).
    ref, zd : ndarray (n, N, 2), (n, M, 2)
        The controller states q* (per robot) and z^d (per edge, the head robot's copy) that the
        controllers hold over each sampling period (zero-order hold).
    u : ndarray (n, N, 2)
        The held inputs (u_f, u_phi); at the final time, the last held value.
    noise : ndarray (n, N, 2)
        The position-measurement errors in effect.
    records : list of tuple
        Per ``step`` call: (robot index from 0, dt, own measurements, neighbour measurements
        padded to ``max_neighbours`` slots, status, outputs), in call order -- the input format
        of the generated test driver (``<prefix>_main.c``) and its expected output.
    """

    t: np.ndarray
    plant: np.ndarray
    ref: np.ndarray
    zd: np.ndarray
    u: np.ndarray
    noise: np.ndarray
    records: list


def _incidence(head: Sequence[int], tail: Sequence[int], n: int) -> sp.Matrix:
    B = sp.zeros(n, len(head))
    for j, (h, t) in enumerate(zip(head, tail, strict=True)):
        B[h, j], B[t, j] = 1, -1
    return B


def simulate_sil(
    B: sp.MatrixBase,
    values: Mapping[str, float],
    zstar: Sequence[Sequence[float]],
    initial: Sequence[Sequence[float]],
    *,
    dt: float,
    t_final: float,
    options: Mapping[str, str] | None = None,
    real: str = "double",
    method: ph.controller.Discretisation | None = None,
    noise: tuple[float, int, int] | None = None,
    integrator: str = "cvodes",
    rtol: float = 1e-10,
    atol: float = 1e-11,
    grid: float = 1e-3,
    directory: str | Path | None = None,
    prefix: str = "sil",
) -> SilTrajectory:
    """Robots (6) under their compiled controllers of law (24), sampled every ``dt`` seconds.

    Parameters
    ----------
    B : Matrix
        The formation graph's incidence matrix (N x M).
    values : mapping name -> float
        Table I, the gains and ``phi_star`` by name (the names of :func:`phsym.models.paper.params`).
    zstar : M pairs
        The desired relative front-end positions.
    initial : N triples
        (q_x, q_y, phi) per robot at t = 0; p(0) = 0.
    dt, t_final : float
        Sampling period and horizon, both multiples of ``grid``.
    options : mapping
        ``friction``, ``potential_kind``, ``feedforward`` for :func:`phsym.models.paper.formation_truth`
        (the controllers) and ``friction`` for the plant.
    real, method
        The controllers' C real type and discretisation (:func:`phsym.generate_controller_c`).
    noise : (std, hold, seed), optional
        Gaussian errors on every measured position, drawn per robot every ``hold`` grid intervals
        (from t = 0) in the order of the scenario driver, so that SIL and the continuous-time
        loop see the same errors: robot i measures q_i + n_i and r_o - r_i + n_o - n_i.
    integrator, rtol, atol
        The SUNDIALS integrator of the plant between samples (inputs held).
    """
    options = dict(options or {})
    N, M = B.shape
    every = round(dt / grid)
    n_grid = round(t_final / grid)
    if every < 1 or abs(every * grid - dt) > 1e-12 or n_grid % every:
        raise ph.ModelError(f"SIL: dt = {dt!r} and t_final = {t_final!r} must be multiples of {grid} s "
                            "and t_final a multiple of dt")  # fmt: skip
    ctrls = paper_controllers(B, **options)
    P = paper.params()
    cvals = {P[k]: float(v) for k, v in values.items() if k in P}
    for (sx, sy), (vx, vy) in zip(zstar_symbols(M), zstar, strict=True):
        cvals[sx], cvals[sy] = float(vx), float(vy)
    d = Path(directory) if directory else Path(tempfile.mkdtemp(prefix="phsym-sil-"))
    gen = ph.generate_controller_c(ctrls, d, cvals, prefix=prefix, method=method)
    lib = ph.CompiledController(gen, real=real)
    states = [lib.init(c.name) for c in ctrls]
    robots = [paper.wheeled_robot(options.get("friction", "physical"), i).system for i in range(1, N + 1)]
    models = [ph.to_casadi(r) for r in robots]
    nx, nu = models[0].nx, models[0].nu
    x = ca.SX.sym("x", N * nx)
    q = ca.SX.sym("q", N * nu + models[0].np)
    pp = q[N * nu :]
    ode = ca.vertcat(
        *(m.f(x[k * nx : (k + 1) * nx], q[k * nu : (k + 1) * nu], pp) for k, m in enumerate(models))
    )
    opts = {"abstol": atol, "reltol": rtol}
    F = ca.integrator("sil_plant", integrator, {"x": x, "p": q, "ode": ode}, 0.0,
                      [grid * (i + 1) for i in range(every)], opts)  # fmt: skip
    pvec = [float(values[s.name]) for s in robots[0].params]
    dd = float(values["d"])
    Bn = np.array(B, dtype=float)
    incident = [[j for j in range(M) if Bn[i, j] != 0] for i in range(N)]
    heads = [int(np.argmax(Bn[:, j])) for j in range(M)]
    tails = [int(np.argmin(Bn[:, j])) for j in range(M)]
    rng = np.random.default_rng(noise[2]) if noise else None
    n_noise = np.zeros((N, 2))
    X = np.zeros((n_grid + 1, N, nx))
    X[0, :, :3] = np.asarray(initial, dtype=float)
    ref = np.zeros((n_grid + 1, N, 2))
    zd = np.zeros((n_grid + 1, M, 2))
    U = np.zeros((n_grid + 1, N, 2))
    NZ = np.zeros((n_grid + 1, N, 2))
    records = []
    pad = gen.max_neighbours
    xk = X[0].reshape(-1).copy()
    for g in range(0, n_grid, every):
        if rng is not None and noise is not None:  # new errors at every multiple of the hold (as the driver)
            for h in range(g, g + every):
                if h % noise[1] == 0:
                    n_noise = np.array([rng.normal(0.0, noise[0], 2) for _ in range(N)])
                NZ[h] = n_noise
        Xk = xk.reshape(N, nx)
        r = Xk[:, :2] + dd * np.stack([np.cos(Xk[:, 2]), np.sin(Xk[:, 2])], 1)
        u = np.zeros(2 * N)
        nz = NZ[g]
        for i, c in enumerate(ctrls):
            own = [Xk[i, 0] + nz[i, 0], Xk[i, 1] + nz[i, 1], Xk[i, 2]]
            nb = []
            for j in incident[i]:
                o = tails[j] if heads[j] == i else heads[j]
                nb.append(list(r[o] - r[i] + nz[o] - nz[i]))
            if g == 0:  # the state the first step starts from: q* = measured q, z^d = 0
                held = own[:2] + [0.0] * (len(c.all_states) - 2)
            else:
                held = lib.state_values(c.name, states[i])
            status, ui = lib.step(c.name, states[i], own, nb, dt)
            records.append((i, dt, own, nb + [[0.0, 0.0]] * (pad - len(nb)), status, ui))
            if status != 0:
                raise ph.ModelError(f"SIL: {c.name} step returned status {status} at t = {g * grid:g}")
            u[2 * i : 2 * i + 2] = ui
            ref[g : g + every, i] = held[:2]
            for slot, j in enumerate(incident[i]):
                if heads[j] == i:
                    zd[g : g + every, j] = held[2 + 2 * slot : 4 + 2 * slot]
        U[g : g + every] = u.reshape(N, 2)
        out = np.array(F(x0=xk, p=np.concatenate([u, pvec]))["xf"]).T  # every x (N nx)
        X[g + 1 : g + every + 1] = out.reshape(every, N, nx)
        xk = out[-1].copy()
    ref[-1], zd[-1], U[-1], NZ[-1] = ref[-2], zd[-2], U[-2], NZ[-2]
    if not np.all(np.isfinite(X)):
        raise ph.IntegratorError("SIL: the plant state is not finite")
    return SilTrajectory(np.arange(n_grid + 1) * grid, X, ref, zd, U, NZ, records)


_METHODS = {
    "implicit_euler": ph.controller.ImplicitEuler,
    "discrete_gradient": ph.controller.DiscreteGradient,
    "exact": ph.controller.ExactLinear,
}


def run_scenario_sil(sc, directory: str | Path | None = None):
    """A scenario with ``controller = "sil"`` as a :class:`phsym.models.scenario.Run`: the plant (6)
    under each robot's compiled controller at ``controller_rate`` Hz (:func:`simulate_sil`, with
    the scenario's noise), sampled every ``sample_dt``; the objectives on the 1 ms grid as
    :func:`phsym.models.scenario.run_scenario` evaluates them. ``H`` is the closed-loop storage of the
    scenario's template at the SIL state (controller states held); ``dHdt`` is its difference
    quotient over the 1 ms grid interval before each sample (the controller states jump at the
    samples), not the continuous-time dH/dt -- a note in the run says so."""
    import time

    from phsym.models.scenario import GRID, Run

    start = time.perf_counter()
    g = sc.graph_obj
    N, M = sc.robots, len(sc.zstar)
    B = _incidence(g.head, g.tail, N)
    v = dict(sc.values)
    hold = round(1.0 / (sc.noise.rate * GRID)) if sc.noise else 0
    traj = simulate_sil(
        B, v, sc.zstar, list(zip(sc.q_x, sc.q_y, sc.phi, strict=True)),
        dt=1.0 / sc.controller_rate, t_final=sc.t_final,
        options={"friction": sc.friction, "potential_kind": sc.potential, "feedforward": sc.feedforward},
        real=sc.controller_real, method=_METHODS[sc.controller_method](),
        noise=(sc.noise.std, hold, sc.noise.seed) if sc.noise else None,
        integrator=sc.integrator, rtol=sc.rtol, atol=sc.atol, grid=GRID, directory=directory,
        prefix=f"sil_{sc.name.replace('-', '_')}",
    )  # fmt: skip
    X = traj.plant
    r = X[:, :, :2] + v["d"] * np.stack([np.cos(X[:, :, 2]), np.sin(X[:, :, 2])], -1)
    z = r[:, list(g.head)] - r[:, list(g.tail)]  # (n, M, 2)
    zs = np.array(sc.zstar, dtype=float).reshape(M, 2)
    phibar = X[:, :, 2] - v["phi_star"]
    pbar_f = X[:, :, 3] - v["m"] * v["v_star"]
    zbar = z - zs
    # the objectives of (4) on the grid (conventions: within 1 % from some time on to the end)
    bad = {
        "heading": np.any(np.abs(phibar) > 0.01 * abs(v["phi_star"]), 1),
        "velocity": np.any(np.abs(pbar_f / v["m"]) > 0.01 * abs(v["v_star"]), 1),
        "formation": np.any(np.linalg.norm(zbar, axis=2) > 0.01 * np.linalg.norm(zs, axis=1), 1)
        if M
        else np.zeros(len(traj.t), dtype=bool),
    }
    met_at = {}
    for key, b in bad.items():
        idx = np.nonzero(b)[0]
        met_at[key] = None if b[-1] else (0.0 if len(idx) == 0 else float(round((idx[-1] + 1) * GRID, 6)))
    final_error = {
        "heading": float(np.max(np.abs(phibar[-1]))),
        "velocity": float(np.max(np.abs(pbar_f[-1] / v["m"]))),
        "formation": float(np.max(np.linalg.norm(zbar[-1], axis=1))) if M else 0.0,
    }
    # the closed-loop storage of the scenario's template at the SIL states
    net = sc.template().on(g)
    cas = ph.network_casadi(net)
    p = net.param_vector({s.name: v[s.name] for s in net.params})
    cols = {
        "qbar_x": X[:, :, 0] - traj.ref[:, :, 0], "qbar_y": X[:, :, 1] - traj.ref[:, :, 1],
        "phibar": phibar, "pbar_f": pbar_f, "pbar_phi": X[:, :, 4],
        "ref_x": traj.ref[:, :, 0], "ref_y": traj.ref[:, :, 1],
        "zbar_x": zbar[:, :, 0], "zbar_y": zbar[:, :, 1], "zd_x": traj.zd[:, :, 0], "zd_y": traj.zd[:, :, 1],
    }  # fmt: skip
    Xn = np.empty((len(traj.t), net.n))
    for k, name in enumerate(net.state_names):
        key, _, idx = name.rpartition("_")
        Xn[:, k] = cols[key][:, int(idx) - 1]
    n = len(traj.t)
    H = np.array(cas.H.map(n)(Xn.T, np.tile(p.reshape(-1, 1), (1, n)))).ravel()
    every = round(sc.sample_dt / GRID)
    rows = np.arange(0, n, every)
    dH = np.diff(H) / GRID
    sig = {
        "q_x": X[rows, :, 0], "q_y": X[rows, :, 1], "phi": X[rows, :, 2],
        "v_f": X[rows, :, 3] / v["m"], "v_phi": X[rows, :, 4] / v["I_cm"],
        "z_x": z[rows, :, 0], "z_y": z[rows, :, 1], "zd_x": traj.zd[rows, :, 0], "zd_y": traj.zd[rows, :, 1],
        "H": H[rows], "dHdt": np.concatenate([dH[:1], dH])[rows],
    }  # fmt: skip
    if not np.all(np.isfinite(H)):
        raise ph.IntegratorError(f"SIL {sc.name}: the closed-loop storage is not finite")
    hz = f"{sc.controller_rate:g} Hz"
    notes = [
        f"controller = sil: each robot's compiled controller ({sc.controller_real}, "
        f"{sc.controller_method}) at {hz}; dHdt is the difference quotient of H over 1 ms",
    ]
    return Run(sc, traj.t[rows], sig, met_at, final_error, float(np.max(dH)), time.perf_counter() - start,
               notes=notes)  # fmt: skip


def compare_runs(sil, continuous) -> dict:
    """Largest ``|SIL - continuous time|`` over the samples of two :class:`phsym.models.scenario.Run` of
    one scenario, per signal group (``q``, ``phi``, ``v_f``, ``z``), and both runs' met times."""
    out = {}
    for group, keys in (("q", ("q_x", "q_y")), ("phi", ("phi",)), ("v_f", ("v_f",)), ("z", ("z_x", "z_y"))):
        diffs = [np.nanmax(np.abs(sil.signals[k] - continuous.signals[k])) for k in keys]
        out[group] = float(max(diffs))
    sc = sil.scenario
    return {
        "controller_rate_hz": sc.controller_rate,
        "controller_real": sc.controller_real,
        "controller_method": sc.controller_method,
        "max_abs_difference": out,
        "met_at": {"sil": dict(sil.met_at), "continuous": dict(continuous.met_at)},
        "final_error": {"sil": dict(sil.final_error), "continuous": dict(continuous.final_error)},
    }


def plot_runs(sil, continuous, path: str | Path) -> None:
    """phi, v_f and z_x of a SIL :class:`phsym.models.scenario.Run` against the continuous-time run,
    and the largest difference over time."""
    from matplotlib.figure import Figure  # no pyplot: the caller's backend is left alone

    fig = Figure(figsize=(7, 10))
    axes = fig.subplots(4, 1, sharex=True)
    for ax, key in zip(axes[:3], ("phi", "v_f", "z_x"), strict=True):
        for i in range(continuous.signals[key].shape[1]):
            (ln,) = ax.plot(continuous.t, continuous.signals[key][:, i], lw=2.5, alpha=0.35)
            ax.plot(sil.t, sil.signals[key][:, i], "--", c=ln.get_color(), lw=1)
        ax.set_ylabel(key)
        ax.grid(alpha=0.3)
    sc = sil.scenario
    axes[0].plot([], [], lw=2.5, alpha=0.35, c="k", label="continuous time")
    axes[0].plot([], [], "--", c="k", label=f"SIL {sc.controller_rate:g} Hz ({sc.controller_real})")
    axes[0].legend(fontsize=7)
    err = np.zeros(len(sil.t))
    for key in ("phi", "v_f", "z_x", "z_y"):
        err = np.maximum(err, np.max(np.abs(sil.signals[key] - continuous.signals[key]), axis=1))
    axes[3].semilogy(sil.t, np.maximum(err, 1e-16), "k")
    axes[3].set_ylabel("max |SIL - CT|")
    axes[3].grid(alpha=0.3)
    axes[-1].set_xlabel("t [s]")
    fig.suptitle(f"{sc.name}: compiled controllers (SIL) vs continuous time")
    fig.tight_layout()
    fig.savefig(path, dpi=110)


def run_sil(
    name: str,
    dt: float = 0.01,
    t_final: float = 60.0,
    real: str = "double",
    noise_std: float = 0.0,
    seed: int = 0,
    method: ph.controller.Discretisation | None = None,
    directory: str | Path | None = None,
) -> SilRun:
    """Run the Section IV ``"line"`` or ``"triangle"`` with each robot's compiled controller at
    period ``dt`` (Table II initial state, p(0) = 0). ``noise_std`` adds Gaussian errors (fixed
    ``seed``) to every measured position, drawn at every sample, as the scenario's noise does."""
    from phsym.models.section_iv import TABLE_II

    B, zstar = GRAPHS[name]
    N, M = B.shape
    values = {k: float(v) for k, v in controller_values_plant().items()}
    values |= {s.name: float(v) for s, v in controller_values(name).items()}
    initial = list(zip(TABLE_II["q_x"], TABLE_II["q_y"], TABLE_II["phi"], strict=True))
    every = round(dt / 1e-3) if dt >= 1e-3 else 1
    grid = dt / every
    traj = simulate_sil(
        B, values, zstar, initial, dt=dt, t_final=t_final, real=real, method=method, grid=grid,
        noise=(noise_std, every, seed) if noise_std else None, directory=directory, prefix=f"sil_{name}",
    )  # fmt: skip
    X = traj.plant[::every]
    dd, m = values["d"], values["m"]
    r = X[:, :, :2] + dd * np.stack([np.cos(X[:, :, 2]), np.sin(X[:, :, 2])], -1)
    Bn = np.array(B, dtype=float)
    rec = {}
    for i in range(N):
        rec[f"phi_{i + 1}"] = X[:, i, 2]
        rec[f"v_f_{i + 1}"] = X[:, i, 3] / m
        rec[f"u_f_{i + 1}"], rec[f"u_phi_{i + 1}"] = traj.u[::every, i, 0], traj.u[::every, i, 1]
    for j in range(M):
        z = r[:, int(np.argmax(Bn[:, j]))] - r[:, int(np.argmin(Bn[:, j]))]
        rec[f"z_x_{j + 1}"], rec[f"z_y_{j + 1}"] = z[:, 0], z[:, 1]
    return SilRun(name, dt, traj.t[::every], rec, real)


def controller_values_plant() -> dict[str, float]:
    """Table I by name (the plant's parameters)."""
    return {k: float(v) for k, v in TABLE_I.items()}


def compare(run: SilRun, reference: dict | None = None) -> dict[str, float]:
    """Largest difference over the run between SIL and the continuous-time true closed loop (law
    (24) in continuous time, CVODES), per signal group: ``phi``, ``v_f``, ``z``."""
    if reference is None:
        reference = physical_signals(run.name, continuous(run.name, t_final=run.t[-1], dt_out=run.dt))
    n = min(len(run.t), len(reference["t"]))
    out = {}
    for group in ("phi", "v_f", "z"):
        keys = [k for k in run.signals if k.startswith(group + "_") and k in reference]
        out[group] = max(float(np.max(np.abs(run.signals[k][:n] - reference[k][:n]))) for k in keys)
    return out


def met_at(run: SilRun, tol: float = 0.01) -> dict[str, float | None]:
    """The conventions' "objective met" time for heading and forward velocity (every robot within
    1% of its target from then on to the end), or None if never."""
    phi_star, v_star = np.pi / 2, 0.2
    out: dict[str, float | None] = {}
    for group, target in (("phi", phi_star), ("v_f", v_star)):
        ok = np.ones_like(run.t, dtype=bool)
        for k, v in run.signals.items():
            if k.startswith(group + "_"):
                ok &= np.abs(v - target) <= tol * abs(target)
        bad = np.nonzero(~ok)[0]
        if len(bad) == 0:
            out[group] = float(run.t[0])
        elif bad[-1] == len(ok) - 1:
            out[group] = None
        else:
            out[group] = float(run.t[bad[-1] + 1])
    return out


def plot_sil(runs: list[SilRun], reference: dict, path: str | Path) -> None:
    """phi, v_f and z_x of SIL runs against the continuous-time closed loop."""
    from matplotlib.figure import Figure  # no pyplot: the caller's backend is left alone

    fig = Figure(figsize=(7, 10))
    axes = fig.subplots(4, 1, sharex=True)
    t = reference["t"]
    for ax, group in zip(axes[:3], ("phi", "v_f", "z_x"), strict=True):
        keys = sorted(k for k in reference if k.startswith(group + "_") and k[len(group) + 1 :].isdigit())
        for key in keys:
            (ln,) = ax.plot(t, reference[key], lw=2.5, alpha=0.35)
            for run, style in zip(runs, ("--", ":"), strict=False):
                ax.plot(run.t, run.signals[key], style, c=ln.get_color(), lw=1)
        ax.set_ylabel(group)
        ax.grid(alpha=0.3)
    axes[0].plot([], [], lw=2.5, alpha=0.35, c="k", label="continuous time")
    for run, style in zip(runs, ("--", ":"), strict=False):
        axes[0].plot([], [], style, c="k", label=f"SIL {1 / run.dt:g} Hz ({run.real})")
    axes[0].legend(fontsize=7)
    for run, style in zip(runs, ("--", ":"), strict=False):
        # reference sampled at the run's instants (reference grid: a divisor of every run's dt)
        step = round(run.dt / (t[1] - t[0]))
        n = min(len(run.t), len(t[::step]))
        err = np.zeros(n)
        for key, v in run.signals.items():
            if key.startswith(("phi_", "v_f_", "z_")) and key in reference:
                err = np.maximum(err, np.abs(v[:n] - reference[key][::step][:n]))
        axes[3].semilogy(run.t[:n], np.maximum(err, 1e-16), style, c="k", label=f"{1 / run.dt:g} Hz")
    axes[3].set_ylabel("max |SIL - CT|")
    axes[3].legend(fontsize=7)
    axes[3].grid(alpha=0.3)
    axes[-1].set_xlabel("t [s]")
    fig.suptitle(f"Section IV {runs[0].name}: compiled controllers (SIL) vs continuous time")
    fig.tight_layout()
    fig.savefig(path, dpi=110)


def main(out: str | Path = "docs/figures/sil_line.png", name: str = "line", t_final: float = 60.0) -> dict:
    """Write the SIL figure (100 Hz and 1 kHz against continuous time) and return the errors.

    ``python -m phsym.models.sil`` regenerates ``docs/figures/sil_line.png``.
    """
    ref = physical_signals(name, continuous(name, t_final=t_final, dt_out=0.001))
    runs = [run_sil(name, 0.01, t_final), run_sil(name, 0.001, t_final)]
    errors = {}
    for run in runs:
        step = round(run.dt / 0.001)
        sub = {k: v[::step] for k, v in ref.items()}
        errors[f"{1 / run.dt:g} Hz"] = {"max_error": compare(run, sub), "met_at": met_at(run)}
    plot_sil(runs, ref, out)
    return errors


RECORD_COMMAND = "python -m phsym.models.sil record tests/data/sil_line_records.txt"


def record_line(path: str | Path, t_final: float = 1.0, noise_std: float = 1e-3, seed: int = 0) -> Path:
    """Record a SIL run of the Section IV line (100 Hz, double, implicit Euler, 1 mm position
    errors drawn at every sample) into ``path``: one line per ``step`` call, in call order,
    ``<robot index> <dt> <own x3> <nb x4> <status> <u_f> <u_phi>`` (``repr`` of each float, so the
    text gives back the exact doubles). The first nine columns are the input records of the
    generated test driver, the last three what the ctypes build returned."""
    B, zstar = GRAPHS["line"]
    from phsym.models.section_iv import TABLE_II

    values = controller_values_plant() | {s.name: float(v) for s, v in controller_values("line").items()}
    initial = list(zip(TABLE_II["q_x"], TABLE_II["q_y"], TABLE_II["phi"], strict=True))
    traj = simulate_sil(B, values, zstar, initial, dt=0.01, t_final=t_final, noise=(noise_std, 10, seed),
                        prefix="sil_line")  # fmt: skip
    lines = [
        "# A software-in-the-loop run of the Section IV line (law (24), 100 Hz, double, implicit Euler,",
        f"# position errors std {noise_std:g} m drawn at every sample, seed {seed}, t_final {t_final:g} s):",
        "# per step call: robot index, dt, own (q_x, q_y, phi), nb[0], nb[1] (relative front ends,",
        "# zero-padded), then the status and (u_f, u_phi) the ctypes build returned.",
        f"# Regenerate: {RECORD_COMMAND}",
    ]
    for i, dt, own, nb, status, u in traj.records:
        vals = [*own, *(x for slot in nb for x in slot)]
        lines.append(f"{i} {dt!r} " + " ".join(repr(float(x)) for x in vals) + f" {status} "
                     + " ".join(repr(float(x)) for x in u))  # fmt: skip
    out = Path(path)
    out.write_text("\n".join(lines) + "\n")
    return out


if __name__ == "__main__":  # pragma: no cover
    import json
    import sys

    if sys.argv[1:2] == ["record"]:
        print(record_line(sys.argv[2]))
    else:
        print(json.dumps(main(), indent=2))
