"""Section IV of the paper: Table I parameters, Section IV gains, Table II initial conditions,
the line and triangle formations -- as the *true* closed loop of law (24) (conventions'
defaults), an explicit :class:`phsym.VectorField` with H of (25) monitored.

The paper's claimed pH form (26) is not this closed loop (see docs/audit.md, F6), so the loop
is exported as a vector field, not as a pH system.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import cache

import numpy as np
import sympy as sp

import phsym as ph
from phsym.models import paper

__all__ = ["GRAPHS", "Scenario", "physical_signals", "plot", "scenario", "simulate", "table_values"]

TABLE_I = {"m": "0.167", "I_cm": "9.69e-5", "d_f": "2", "d_phi": "0.2", "d": "0.06"}
GAINS = {
    "k_phi": "0.1",
    "v_star": "0.2",
    "kf_x": "2",
    "kf_y": "2",
    "df_x": "1",
    "df_y": "1",
    "kc_x": "3",
    "kc_y": "3",
    "kd_x": "1",
    "kd_y": "1",
}
PHI_STAR = sp.pi / 2
TABLE_II = {"q_x": (0.83, 1.00, 1.15), "q_y": (0.17, 0.19, 0.19), "phi": (1.68, 1.89, 1.48)}
S3 = 0.15 * np.sqrt(3)
GRAPHS = {
    "line": (ph.line_incidence(3), ((0.4, 0.0), (0.4, 0.0))),
    "triangle": (ph.ring_incidence(3), ((0.15, S3), (0.15, -S3), (-0.3, 0.0))),
}


def table_values() -> dict:
    """Exact values of every parameter (Table I, Section IV gains, phi* = pi/2)."""
    P = paper.params()
    out = {P[k]: sp.Rational(v) for k, v in {**TABLE_I, **GAINS}.items()}
    out[P["phi_star"]] = PHI_STAR
    return out


@dataclass(frozen=True)
class Scenario:
    """A Section IV closed loop ready to export or simulate."""

    name: str
    system: ph.VectorField
    x0: tuple[float, ...]
    params: dict
    incidence: sp.ImmutableMatrix
    zstar: tuple[tuple[float, float], ...]


@cache  # pure: builds the same frozen scenario for the same name
def scenario(name: str) -> Scenario:
    """``"line"`` or ``"triangle"``: the true loop of (24) with symbolic parameters (run-time
    inputs of the export), the Table II initial state and the parameter values."""
    if name not in GRAPHS:
        raise ph.ModelError(f"scenario {name!r}: expected one of {sorted(GRAPHS)}")
    B, zstar = GRAPHS[name]
    claim = paper.formation_claim(B, "24")
    truth = paper.formation_truth(B, "24")
    states = claim.states
    params = tuple(s for s in truth.params if s != paper.params()["phi_star"])
    sub = {paper.params()["phi_star"]: PHI_STAR}
    vf = ph.VectorField(
        f"paper_{name}",
        states,
        truth.field_in(states).xreplace(sub),
        hamiltonian=claim.hamiltonian.xreplace(sub),
        params=params,
    )
    vals = table_values()
    return Scenario(name, vf, _initial_state(states, B, zstar), {s: float(vals[s]) for s in params}, B, zstar)


def _initial_state(states, B, zstar) -> tuple[float, ...]:
    """Table II in the closed-loop coordinates: qbar(0) = 0, pbar(0) = -M v* (p(0) = 0),
    zbar(0) = B^T r(0) - z* with front ends r = q + d (cos phi, sin phi), z^d(0) = 0."""
    d, m, v = float(TABLE_I["d"]), float(TABLE_I["m"]), float(GAINS["v_star"])
    qx, qy, phi = (np.array(TABLE_II[k]) for k in ("q_x", "q_y", "phi"))
    r = np.stack([qx + d * np.cos(phi), qy + d * np.sin(phi)], 1)
    z = np.array(B, dtype=float).T @ r
    x0: dict[str, float] = {}
    for i in range(3):
        x0 |= {f"qbar_x_{i + 1}": 0.0, f"qbar_y_{i + 1}": 0.0, f"phibar_{i + 1}": phi[i] - np.pi / 2}
        x0 |= {f"pbar_f_{i + 1}": -m * v, f"pbar_phi_{i + 1}": 0.0}
    for j in range(B.cols):
        x0 |= {f"zbar_x_{j + 1}": z[j, 0] - zstar[j][0], f"zbar_y_{j + 1}": z[j, 1] - zstar[j][1]}
        x0 |= {f"zd_x_{j + 1}": 0.0, f"zd_y_{j + 1}": 0.0}
    return tuple(x0[s.name] for s in states)


def simulate(name: str, t_final: float = 60.0, dt_out: float = 0.05) -> ph.SimulationResult:
    """The scenario integrated with CVODES (rtol 1e-8, atol 1e-10) on a uniform output grid."""
    sc = scenario(name)
    t = np.linspace(0.0, t_final, round(t_final / dt_out) + 1)
    return ph.simulate(sc.system, sc.x0, t, params=sc.params, integrator=ph.Cvodes(rtol=1e-8, atol=1e-10))


def physical_signals(name: str, res: ph.SimulationResult) -> dict[str, np.ndarray]:
    """phi, v_f per robot and z per edge (front ends) from the closed-loop coordinates."""
    sc = scenario(name)
    m, v = float(TABLE_I["m"]), float(GAINS["v_star"])
    out = {"t": res.t}
    for i in (1, 2, 3):
        out[f"phi_{i}"] = res.state(f"phibar_{i}") + np.pi / 2
        out[f"v_f_{i}"] = res.state(f"pbar_f_{i}") / m + v
    for j, (zx, zy) in enumerate(sc.zstar, start=1):
        out[f"z_x_{j}"] = res.state(f"zbar_x_{j}") + zx
        out[f"z_y_{j}"] = res.state(f"zbar_y_{j}") + zy
    out["H"] = res.H
    return out


def plot(name: str, signals: dict[str, np.ndarray], path) -> None:
    """phi, v_f, z_x, z_y over time (desired values dotted), as in the paper's Figs. 3-4."""
    from matplotlib.figure import Figure  # no pyplot: the caller's backend is left alone

    sc = scenario(name)
    t = signals["t"]
    fig = Figure(figsize=(7, 9))
    axes = fig.subplots(4, 1, sharex=True)
    for i in (1, 2, 3):
        axes[0].plot(t, signals[f"phi_{i}"], label=f"robot {i}")
        axes[1].plot(t, signals[f"v_f_{i}"], label=f"robot {i}")
    axes[0].axhline(np.pi / 2, ls=":", c="k", label="phi*")
    axes[1].axhline(float(GAINS["v_star"]), ls=":", c="k", label="v_f*")
    for j, (zx, zy) in enumerate(sc.zstar, start=1):
        (line,) = axes[2].plot(t, signals[f"z_x_{j}"], label=f"edge {j}")
        axes[2].axhline(zx, ls=":", c=line.get_color())
        (line,) = axes[3].plot(t, signals[f"z_y_{j}"], label=f"edge {j}")
        axes[3].axhline(zy, ls=":", c=line.get_color())
    for ax, lab in zip(axes, ("phi [rad]", "v_f [m/s]", "z_x [m]", "z_y [m]"), strict=True):
        ax.set_ylabel(lab)
        ax.legend(loc="right", fontsize=7)
        ax.grid(alpha=0.3)
    axes[-1].set_xlabel("t [s]")
    fig.suptitle(f"Section IV, {name}: true closed loop of law (24) (conventions' defaults)")
    fig.tight_layout()
    fig.savefig(path, dpi=110)
