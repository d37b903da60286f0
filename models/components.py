"""Textbook pH components, as pure factory functions.

On the components and their pH forms see [vdSJ14]_; on masses and springs as the nodes and
edges of a graph, [vdSM13]_.

References
----------
.. [vdSJ14] A. van der Schaft, D. Jeltsema, "Port-Hamiltonian Systems Theory: An
   Introductory Overview", Foundations and Trends in Systems and Control 1(2-3), 2014.
.. [vdSM13] A. van der Schaft, B. Maschke, "Port-Hamiltonian systems on graphs",
   SIAM J. Control Optim. 51(2), 2013.
"""

from __future__ import annotations

import sympy as sp

from phsym import PHSystem

__all__ = ["dc_motor", "mass", "mass_spring_damper", "series_rlc", "spring"]


def mass_spring_damper(name: str = "mass_spring_damper") -> PHSystem:
    """Mass-spring-damper, x = (q, p), H = p^2/(2m) + k q^2/2, force input ([vdSJ14], Ex. 2.1).

    Examples
    --------
    >>> mass_spring_damper().hamiltonian
    k*q**2/2 + p**2/(2*m)
    """
    q, p = sp.symbols("q p", real=True)
    m, k, c = sp.symbols("m k c", positive=True)
    return PHSystem(
        name=name,
        states=(q, p),
        hamiltonian=p**2 / (2 * m) + k * q**2 / 2,
        J=[[0, 1], [-1, 0]],
        R=[[0, 0], [0, c]],
        ports={"force": [[0], [1]]},
        params=(m, k, c),
    )


def mass(name: str = "mass", m: sp.Symbol | None = None) -> PHSystem:
    """A point mass with momentum p, H = p^2/(2m); port ``force`` (output: velocity)."""
    p = sp.Symbol("p", real=True)
    m = sp.Symbol("m", positive=True) if m is None else m
    return PHSystem(
        name=name, states=(p,), hamiltonian=p**2 / (2 * m), J=[[0]], ports={"force": [[1]]}, params=(m,)
    )


def spring(name: str = "spring", k: sp.Symbol | None = None) -> PHSystem:
    """A linear spring with elongation z, H = k z^2/2; port ``in`` (input: elongation rate,
    output: spring force)."""
    z = sp.Symbol("z", real=True)
    k = sp.Symbol("k", positive=True) if k is None else k
    return PHSystem(
        name=name, states=(z,), hamiltonian=k * z**2 / 2, J=[[0]], ports={"in": [[1]]}, params=(k,)
    )


def series_rlc(name: str = "series_rlc") -> PHSystem:
    """Series RLC circuit driven by a voltage source ([vdSJ14], Sec. 2.2).

    x = (Q, phi) (capacitor charge, inductor flux), H = Q^2/(2C) + phi^2/(2L),
    J = [[0, 1], [-1, 0]], R = diag(0, r); the output is the current phi/L.
    """
    Q, phi = sp.symbols("Q phi", real=True)
    C, L, r = sp.symbols("C L r", positive=True)
    return PHSystem(
        name=name,
        states=(Q, phi),
        hamiltonian=Q**2 / (2 * C) + phi**2 / (2 * L),
        J=[[0, 1], [-1, 0]],
        R=[[0, 0], [0, r]],
        ports={"voltage": [[0], [1]]},
        params=(C, L, r),
    )


def dc_motor(name: str = "dc_motor") -> PHSystem:
    """Permanent-magnet DC motor ([vdSJ14], Ex. 2.4): x = (phi, p) (inductor flux, rotor
    angular momentum), H = phi^2/(2L) + p^2/(2I), gyrator constant K, armature resistance
    r_a, viscous friction b; ports ``voltage`` (output current) and ``load`` (output
    angular velocity)."""
    phi, p = sp.symbols("phi p", real=True)
    L, I, K, ra, b = sp.symbols("L I K r_a b", positive=True)
    return PHSystem(
        name=name,
        states=(phi, p),
        hamiltonian=phi**2 / (2 * L) + p**2 / (2 * I),
        J=[[0, -K], [K, 0]],
        R=[[ra, 0], [0, b]],
        ports={"voltage": [[1], [0]], "load": [[0], [-1]]},
        params=(L, I, K, ra, b),
    )
