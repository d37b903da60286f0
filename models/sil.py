"""Software in the loop: the plant (6) -- the robot model phsym computes from (1) and (3), exported
by :func:`phsym.to_casadi` -- integrated by CVODES between samples with the inputs held, and each
robot's *compiled* controller (the C of :func:`phsym.generate_controller_c`, called through
ctypes) run at a fixed sampling rate. Each controller is given only what it measures: its own
position and heading, and per incident edge the neighbour's front end relative to its own.
"""

from __future__ import annotations

import tempfile
from dataclasses import dataclass
from pathlib import Path

import casadi as ca
import numpy as np

import phsym as ph
from models import paper
from models.controller import controller_values, paper_controllers
from models.section_iv import GRAPHS, TABLE_I, physical_signals
from models.section_iv import simulate as continuous

__all__ = ["SilRun", "compare", "met_at", "plot_sil", "run_sil"]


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


def _plant(N: int, dt: float):
    """One CVODES step of the N robots (6) over dt with held inputs, and the parameter vector."""
    models = [ph.to_casadi(paper.wheeled_robot("physical", i).system) for i in range(1, N + 1)]
    nx, nu, npar = models[0].nx, models[0].nu, models[0].np
    x = ca.SX.sym("x", N * nx)
    q = ca.SX.sym("q", N * nu + npar)
    p = q[N * nu :]
    ode = ca.vertcat(
        *(m.f(x[k * nx : (k + 1) * nx], q[k * nu : (k + 1) * nu], p) for k, m in enumerate(models))
    )
    opts = {"abstol": 1e-11, "reltol": 1e-10}
    F = ca.integrator("sil_plant", "cvodes", {"x": x, "p": q, "ode": ode}, 0.0, dt, opts)
    vals = controller_values_plant()
    pvec = [vals[s.name] for s in models[0].system.params]
    return F, nx, pvec


def controller_values_plant() -> dict[str, float]:
    """Table I by name (the plant's parameters)."""
    return {k: float(v) for k, v in TABLE_I.items()}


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
    period ``dt`` (Table II initial state, p(0) = 0). ``noise_std`` adds Gaussian noise (fixed
    ``seed``) to every measured position and heading, as the scenario's noise variant does."""
    B, _ = GRAPHS[name]
    N, M = B.shape
    ctrls = paper_controllers(B)
    d = Path(directory) if directory else Path(tempfile.mkdtemp(prefix="phsym-sil-"))
    gen = ph.generate_controller_c(ctrls, d, controller_values(name), prefix=f"sil_{name}", method=method)
    lib = ph.CompiledController(gen, real=real)
    states = [lib.init(c.name) for c in ctrls]
    F, nx, pvec = _plant(N, dt)
    from models.section_iv import TABLE_II

    x = np.zeros(N * nx)
    for i in range(N):
        x[i * nx : i * nx + 3] = TABLE_II["q_x"][i], TABLE_II["q_y"][i], TABLE_II["phi"][i]
    dd, m = float(TABLE_I["d"]), float(TABLE_I["m"])
    Bn = np.array(B, dtype=float)
    incident = [[j for j in range(M) if Bn[i, j] != 0] for i in range(N)]
    heads = [int(np.argmax(Bn[:, j])) for j in range(M)]
    tails = [int(np.argmin(Bn[:, j])) for j in range(M)]
    rng = np.random.default_rng(seed)
    K = round(t_final / dt)
    rec = {f"phi_{i + 1}": np.empty(K + 1) for i in range(N)}
    rec |= {f"v_f_{i + 1}": np.empty(K + 1) for i in range(N)}
    rec |= {f"z_{a}_{j + 1}": np.empty(K + 1) for j in range(M) for a in "xy"}
    rec |= {f"u_{a}_{i + 1}": np.zeros(K + 1) for i in range(N) for a in ("f", "phi")}
    for k in range(K + 1):
        X = x.reshape(N, nx)
        r = X[:, :2] + dd * np.stack([np.cos(X[:, 2]), np.sin(X[:, 2])], 1)
        for i in range(N):
            rec[f"phi_{i + 1}"][k] = X[i, 2]
            rec[f"v_f_{i + 1}"][k] = X[i, 3] / m
        for j in range(M):
            z = r[heads[j]] - r[tails[j]]
            rec[f"z_x_{j + 1}"][k], rec[f"z_y_{j + 1}"][k] = z
        if k == K:
            break
        u = np.zeros(2 * N)
        for i, c in enumerate(ctrls):
            own = X[i, :3] + (rng.normal(0.0, noise_std, 3) if noise_std else 0.0)
            nb = []
            for j in incident[i]:
                other = tails[j] if heads[j] == i else heads[j]
                rel = r[other] - r[i] + (rng.normal(0.0, noise_std, 2) if noise_std else 0.0)
                nb.append(list(rel))
            status, ui = lib.step(c.name, states[i], list(own), nb, dt)
            if status != 0:
                raise ph.ModelError(f"SIL {name}: {c.name} step returned status {status} at t = {k * dt:g}")
            u[2 * i : 2 * i + 2] = ui
            rec[f"u_f_{i + 1}"][k], rec[f"u_phi_{i + 1}"][k] = ui
        x = np.array(F(x0=x, p=np.concatenate([u, pvec]))["xf"]).reshape(-1)
    return SilRun(name, dt, np.arange(K + 1) * dt, rec, real)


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
    out = {}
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

    ``python -m models.sil`` regenerates ``docs/figures/sil_line.png``.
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


if __name__ == "__main__":  # pragma: no cover
    import json

    print(json.dumps(main(), indent=2))
