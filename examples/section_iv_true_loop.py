"""Section IV of the paper with the *true* closed loop of law (24) (exploratory).

Integrates plant (6) + law (24) + the extension (23) in the closed-loop coordinates
(``models.paper.formation_truth``), at Table I / Section IV parameters and Table II initial
conditions (qbar(0) = 0, p(0) = 0, z^d(0) = 0), with CasADi + CVODES, and prints the errors
at t = 20, 40, 60 s. Run: ``python examples/section_iv_true_loop.py``.

The full scenario machinery (TOML files, figures, summary.json) is issue 5; this script only
shows where the true loop settles.
"""

from __future__ import annotations

import casadi as ca
import numpy as np

import phsym as ph
from models import paper
from models.audit import section_iv_values

M_ROBOT, D_FRONT, V_STAR = 0.167, 0.06, 0.2
Q_X0, Q_Y0, PHI0 = np.array([0.83, 1.00, 1.15]), np.array([0.17, 0.19, 0.19]), np.array([1.68, 1.89, 1.48])
GRAPHS = {
    "line": (ph.line_incidence(3), [(0.4, 0.0), (0.4, 0.0)]),
    "triangle": (ph.ring_incidence(3), [(0.15, 0.15 * np.sqrt(3)), (0.15, -0.15 * np.sqrt(3)), (-0.3, 0.0)]),
}


def initial_state(states, B, zstar) -> list[float]:
    """Table II in the closed-loop coordinates (front ends r = q + d (cos phi, sin phi))."""
    r = np.stack([Q_X0 + D_FRONT * np.cos(PHI0), Q_Y0 + D_FRONT * np.sin(PHI0)], 1)
    z = np.array(B, dtype=float).T @ r
    x0 = {}
    for i in range(3):
        x0 |= {f"qbar_x_{i + 1}": 0.0, f"qbar_y_{i + 1}": 0.0, f"phibar_{i + 1}": PHI0[i] - np.pi / 2}
        x0 |= {f"pbar_f_{i + 1}": -M_ROBOT * V_STAR, f"pbar_phi_{i + 1}": 0.0}  # p(0) = 0
    for j in range(B.cols):
        x0 |= {f"zbar_x_{j + 1}": z[j, 0] - zstar[j][0], f"zbar_y_{j + 1}": z[j, 1] - zstar[j][1]}
        x0 |= {f"zd_x_{j + 1}": 0.0, f"zd_y_{j + 1}": 0.0}
    return [x0[s.name] for s in states]


def run() -> dict[str, np.ndarray]:
    """Final states (t = 20, 40, 60 s) per graph, rows in ``formation_claim(B).states`` order."""
    vals = section_iv_values()
    out = {}
    for name, (B, zstar) in GRAPHS.items():
        states = paper.formation_claim(B, "24").states
        f = paper.formation_truth(B, "24").field_in(states).xreplace(vals)
        X = ca.SX.sym("x", len(states))
        mp = {s: X[i] for i, s in enumerate(states)}
        F = ca.vertcat(*[ph.sympy_to_casadi(e, mp) for e in f])
        t = [20.0, 40.0, 60.0]
        integ = ca.integrator("I", "cvodes", {"x": X, "ode": F}, 0.0, t, {"abstol": 1e-10, "reltol": 1e-8})
        out[name] = (states, np.array(integ(x0=initial_state(states, B, zstar))["xf"]).T, t)
    return out


def main() -> None:
    for name, (states, xf, t) in run().items():
        B, zstar = GRAPHS[name]
        idx = {s.name: k for k, s in enumerate(states)}
        for tk, row in zip(t, xf, strict=True):
            zb = [(row[idx[f"zbar_x_{j}"]], row[idx[f"zbar_y_{j}"]]) for j in range(1, B.cols + 1)]
            rel = [np.hypot(*e) / np.hypot(*zs) for e, zs in zip(zb, zstar, strict=True)]
            heading = max(abs(row[idx[f"phibar_{i}"]]) for i in (1, 2, 3))
            print(
                f"{name:8s} t={tk:4.0f}  max|phibar|={heading:.1e}"
                f"  zbar_y [mm]={np.round([1e3 * e[1] for e in zb], 2).tolist()}"
                f"  |zbar|/|z*| [%]={np.round([100 * x for x in rel], 2).tolist()}"
            )


if __name__ == "__main__":
    main()
