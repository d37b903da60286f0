"""Each robot's controller of the paper as a :class:`phsym.controller.Controller`: law (24) with the
reference integrator q* (7) and the dynamic extension z^d (23) of every incident edge, taken from
the laws, signals and controller dynamics of :func:`phsym.models.paper.formation_truth` (the objects the
audit checks; no second copy of the formulas).

What robot i measures: its own position and heading (q_x, q_y, phi), and per incident edge j
(slots in increasing j) the relative front-end position of that neighbour, r_neighbour - r_i
(``rel_x_i_j``, ``rel_y_i_j``). The edge error of the law is z_j - z*_j with
z_j = r_head - r_tail = -B[i, j] (r_neighbour - r_i). Its states: the reference point
(``ref_x_i``, ``ref_y_i``, set to the measured position at the first step: qbar(0) = 0) and
z^d_j per incident edge (0 at the start).
"""

from __future__ import annotations

import sympy as sp

import phsym as ph
from phsym.controller import Controller
from phsym.models import paper

__all__ = ["controller_values", "paper_controllers", "zstar_symbols"]


def zstar_symbols(M: int) -> list[tuple[sp.Symbol, sp.Symbol]]:
    """The desired relative positions z*_j = (zstar_x_j, zstar_y_j) as parameters, j = 1..M."""
    return [sp.symbols(f"zstar_x_{j} zstar_y_{j}", real=True) for j in range(1, M + 1)]


def paper_controllers(incidence, law: str = "24", **options) -> tuple[Controller, ...]:
    """One :class:`Controller` per robot (``robot_1`` ... ``robot_N``) for the formation graph.

    ``options`` go to :func:`phsym.models.paper.formation_truth` (friction, potential_kind,
    feedforward). ``law="20"`` needs the relative velocities and is refused.

    Examples
    --------
    >>> import phsym as ph
    >>> c1, c2, c3 = paper_controllers(ph.line_incidence(3))
    >>> c2.name, [s.name for s in c2.measurements], c2.n_neighbours
    ('robot_2', ['meas_q_x_2', 'meas_q_y_2', 'meas_phi_2'], 2)
    >>> paper_controllers(ph.line_incidence(2), law="20")  # doctest: +ELLIPSIS
    Traceback (most recent call last):
    ...
    phsym.errors.ModelError: controller 'robot_1': 1 problem:
      - law of agent robot_1 uses meas_zdot_x_1 (a velocity), meas_zdot_y_1 (a velocity), which it ...
    """
    B = ph.incidence_matrix(incidence)
    loop = paper.formation_truth(B, law, **options)
    N, M = B.shape
    zstar = zstar_symbols(M)
    by_name = {s.name: s for s in loop.measurement_map} | {s.name: s for s in loop.controller_dynamics}
    out = []
    for i in range(1, N + 1):
        own = tuple(by_name[f"{n}_{i}"] for n in ("meas_q_x", "meas_q_y", "meas_phi"))
        refs = (by_name[f"ref_x_{i}"], by_name[f"ref_y_{i}"])
        edges = [j for j in range(1, M + 1) if B[i - 1, j - 1] != 0]
        ext = [j for j in edges if sp.Symbol(f"meas_zd_x_{j}", real=True) in loop.controller_dynamics]
        nb_meas, nb_states, sub = [], [], {}
        for j in edges:
            b = B[i - 1, j - 1]
            rel = sp.symbols(f"rel_x_{i}_{j} rel_y_{i}_{j}", real=True)
            zd = sp.symbols(f"zd_x_{j} zd_y_{j}", real=True)
            for ax in range(2):
                axis = "xy"[ax]
                sub[sp.Symbol(f"meas_zbar_{axis}_{j}", real=True)] = -b * rel[ax] - zstar[j - 1][ax]
                sub[sp.Symbol(f"meas_zd_{axis}_{j}", real=True)] = zd[ax]
            nb_meas.append(rel)
            if j in ext:
                nb_states.append(zd)
        dyn = {}
        for s in refs:
            dyn[s] = loop.controller_dynamics[s].xreplace(sub)
        for j in ext:
            for axis in "xy":
                dyn[sp.Symbol(f"zd_{axis}_{j}", real=True)] = loop.controller_dynamics[
                    sp.Symbol(f"meas_zd_{axis}_{j}", real=True)
                ].xreplace(sub)
        law_i = loop.laws[i].xreplace(sub)
        used = law_i.free_symbols.union(*(e.free_symbols for e in dyn.values()))
        params = tuple(p for p in loop.params if p in used) + tuple(s for j in edges for s in zstar[j - 1])
        out.append(
            Controller(
                name=f"robot_{i}",
                measurements=own,
                neighbour_measurements=tuple(nb_meas),
                states=refs,
                neighbour_states=tuple(nb_states),
                law=law_i,
                dynamics=dyn,
                params=params,
                initial={refs[0]: own[0], refs[1]: own[1]},
                outputs=("u_f", "u_phi"),
                velocities=loop.velocity_signals,
            )
        )
    return tuple(out)


def controller_values(name: str) -> dict:
    """Numbers for every parameter of the Section IV ``"line"`` or ``"triangle"`` controllers:
    Table I, the Section IV gains, phi* = pi/2 and the scenario's z*."""
    from phsym.models.section_iv import GRAPHS, table_values

    if name not in GRAPHS:
        raise ph.ModelError(f"scenario {name!r}: expected one of {sorted(GRAPHS)}")
    values = dict(table_values())
    _, zstar = GRAPHS[name]
    for (sx, sy), (vx, vy) in zip(zstar_symbols(len(zstar)), zstar, strict=True):
        values[sx], values[sy] = vx, vy
    return values
