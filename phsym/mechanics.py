r"""Reduction of mechanical pH systems with nonholonomic (Pfaffian) constraints.

For a mechanical pH system in canonical coordinates (q, p),

.. math:: H = \tfrac12 p^T M(q)^{-1} p + V(q), \quad J = [[0, I], [-I, 0]], \quad
          R = \mathrm{blkdiag}(0, D(q)), \quad g = [[0], [F(q)]],

and constraints :math:`A(q)^T \dot q = 0`, let the columns of :math:`S(q)` span
:math:`\ker A^T`. With reduced momenta :math:`\tilde p = S^T p` the constrained motion is the
pH system (van der Schaft & Maschke, Rep. Math. Phys. 34, 1994)

.. math:: \dot q = S \,\partial_{\tilde p} \tilde H, \quad
          \dot{\tilde p} = -S^T \partial_q \tilde H + \Lambda(q, \tilde p) \partial_{\tilde p}\tilde H
          - S^T D S \,\partial_{\tilde p} \tilde H + S^T F u,

with :math:`\tilde H = \tfrac12 \tilde p^T (S^T M S)^{-1} \tilde p + V` and
:math:`\Lambda_{ij} = -p^T [S_i, S_j]` (Lie bracket of the columns, p on the constraint
manifold :math:`p = M S (S^T M S)^{-1} \tilde p`). The constraint force
:math:`A\lambda` that keeps the motion on the constraint manifold is returned as well.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import sympy as sp

from . import _sym
from .errors import ModelError
from .system import PHSystem, Port

__all__ = ["Reduction", "kernel_basis", "reduce_nonholonomic"]


def kernel_basis(At: sp.MatrixBase) -> sp.ImmutableMatrix:
    """Columns spanning ``ker At`` with denominators cleared (a polynomial/trigonometric basis).

    Examples
    --------
    >>> import sympy as sp
    >>> phi = sp.Symbol("phi", real=True)
    >>> kernel_basis(sp.Matrix([[sp.sin(phi), -sp.cos(phi), 0]])).T
    Matrix([
    [cos(phi), sin(phi), 0],
    [       0,        0, 1]])
    """
    At = sp.Matrix(At)
    # pivots on constant entries first: sympy pivots on the first nonzero column, and a basis
    # built on the pivot x of A^T = (x, y, 1) is (-y, x, 0), (-1, 0, x), of rank 1 at x = 0
    # (a reduced mass singular where the constrained system is not); pivoting on the 1 gives
    # (1, 0, -x), (0, 1, -y), independent everywhere
    order = sorted(range(At.cols), key=lambda j: not any(e.is_number and e != 0 for e in At[:, j]))
    cols = []
    for w in At[:, order].nullspace(simplify=True):
        v = sp.zeros(At.cols, 1)
        for pos, j in enumerate(order):
            v[j] = w[pos]
        v = v.applyfunc(sp.cancel)
        den = sp.lcm([sp.fraction(sp.together(e))[1] for e in v])
        w = (v * den).applyfunc(lambda e: sp.simplify(sp.cancel(e)))
        cols.append(w)
    return sp.ImmutableMatrix(sp.Matrix.hstack(*cols))


@dataclass(frozen=True, eq=False)
class Reduction:
    """Result of :func:`reduce_nonholonomic`.

    Attributes
    ----------
    system : PHSystem
        The reduced pH system in (q, reduced momenta).
    S : Matrix
        Basis of the admissible velocities (columns span ker A^T).
    reduced_mass : Matrix
        ``S^T M S``.
    bracket : Matrix
        ``Lambda`` (the gyroscopic block of J from the Lie brackets of S's columns).
    constraint_force : Matrix
        ``A lambda`` in terms of the reduced states and inputs (the force the reduction drops).
    momenta_on_manifold : Matrix
        ``p = M S (S^T M S)^{-1} p_reduced``.
    """

    system: PHSystem
    S: sp.ImmutableMatrix
    reduced_mass: sp.ImmutableMatrix
    bracket: sp.ImmutableMatrix
    constraint_force: sp.ImmutableMatrix
    momenta_on_manifold: sp.ImmutableMatrix


def _constraint_problems(A: sp.MatrixBase, q: tuple, params: tuple) -> list[str]:
    """What makes ``A(q)`` no constraint map: an entry that is not real (``I sin(theta)`` is two
    real constraints, not one; the reduction came out complex), symbols other than the
    configuration and the parameters (a momentum: not a Pfaffian constraint), dependent
    columns (their multipliers are not determined), or no admissible velocity left."""
    out = []
    for (i, j), e in sorted(sp.Matrix(A).todok().items()):
        if e.is_extended_real is False or e.has(sp.I):
            out.append(f"constraint A[{i},{j}] = {e} is not real")
    free = sp.Matrix(A).free_symbols - set(q) - set(params)
    if free:
        out.append(
            f"constraint A uses {', '.join(sorted(map(str, free)))}: it may depend on the configuration "
            "and the system's parameters only"
        )
    if out:
        return out
    rank = sp.Matrix(A).rank(simplify=True)
    if rank < A.cols:
        out.append(
            f"constraint A: {A.cols} columns of rank {rank}: the constraints are dependent (keep "
            f"{rank} independent ones)"
        )
    elif rank == len(q):
        out.append(f"constraint A: rank {rank} = the number of coordinates: no admissible velocity is left")
    return out


def reduce_nonholonomic(
    system: PHSystem,
    configuration: Sequence[sp.Symbol],
    momenta: Sequence[sp.Symbol],
    constraint: sp.MatrixBase,
    reduced_momenta: Sequence[sp.Symbol],
    S: sp.MatrixBase | None = None,
    name: str | None = None,
) -> Reduction:
    """Reduce a canonical mechanical pH system by the constraints ``A(q)^T qdot = 0``.

    Parameters
    ----------
    system : PHSystem
        States exactly ``configuration + momenta``; H quadratic in the momenta; J canonical;
        R zero on the configuration block; ports acting on the momenta only.
    configuration, momenta : sequences of sympy.Symbol (length k)
    constraint : Matrix (k x r)
        ``A(q)``: the constraints are ``A^T qdot = 0``.
    reduced_momenta : sequence of sympy.Symbol (length k - r)
        Names of the reduced momenta ``S^T p``.
    S : Matrix, optional
        A basis of ``ker A^T`` to use instead of the computed one (checked).

    Raises
    ------
    ModelError
        If the system is not of the canonical mechanical form, or ``S`` is not a kernel basis.
    """
    q = tuple(configuration)
    p = tuple(momenta)
    k = len(q)
    problems: list[str] = []
    if tuple(system.states) != q + p:
        problems.append(f"states must be configuration + momenta {q + p}, found {system.states}")
    A = _sym.as_matrix(constraint, "constraint A", problems)
    if A is not None and A.rows != k:
        problems.append(f"constraint A: expected {k} rows (one per coordinate), found {A.rows}")
    if problems or A is None:
        raise ModelError(problems, context=f"reduce_nonholonomic of {system.name!r}")
    H = system.hamiltonian
    Minv = sp.Matrix(k, k, lambda i, j: sp.diff(H, p[i], p[j]))
    if any(sp.diff(Minv[i, j], s) != 0 for i in range(k) for j in range(k) for s in p):
        problems.append("H must be quadratic in the momenta (1/2 p^T M(q)^-1 p + V(q))")
    V = sp.simplify(H.subs({s: 0 for s in p}))
    lin = [sp.simplify(sp.diff(H, s).subs({t: 0 for t in p})) for s in p]
    if any(e != 0 for e in lin):
        problems.append("H has terms linear in the momenta")
    Jc = sp.BlockMatrix([[sp.zeros(k), sp.eye(k)], [-sp.eye(k), sp.zeros(k)]]).as_explicit()
    if sp.Matrix(system.J) != Jc:
        problems.append("J must be canonical [[0, I], [-I, 0]] in (configuration, momenta)")
    Rm = sp.Matrix(system.R)
    if any(Rm[i, j] != 0 for i in range(2 * k) for j in range(2 * k) if i < k or j < k):
        problems.append("R must vanish outside the momentum block")
    for port in system.ports.values():
        if any(port.g[i, j] != 0 for i in range(k) for j in range(port.dim)):
            problems.append(f"port {port.name!r} must act on the momenta only")
    problems += _constraint_problems(A, q, tuple(system.params))
    if problems:
        raise ModelError(problems, context=f"reduce_nonholonomic of {system.name!r}")
    M = sp.simplify(Minv.inv())
    D = Rm[k:, k:]
    if S is None:
        S = kernel_basis(A.T)
    else:
        S = sp.ImmutableMatrix(S)
        if S.rows != k:
            raise ModelError(f"S: expected {k} rows (one per coordinate), found {S.rows}")
        if sp.simplify(A.T * S) != sp.zeros(A.cols, S.cols):
            raise ModelError("S: A^T S is not zero; S must span the kernel of A^T")
        # A^T S = 0 puts S's columns in the kernel; they must also be a basis of it, or the
        # reduction silently adds constraints (a unicycle given S = (cos, sin, 0) loses its heading)
        dim = k - sp.Matrix(A).rank(simplify=True)
        rank = sp.Matrix(S).rank(simplify=True)
        if S.cols != dim or rank != S.cols:
            raise ModelError(
                f"S: {S.cols} columns of rank {rank}, but ker A^T has dimension {dim}: S must be a basis "
                "of the kernel of A^T (linearly independent columns spanning it)"
            )
    ell = S.cols
    pr = tuple(reduced_momenta)
    if len(pr) != ell:
        raise ModelError(f"reduced_momenta: expected {ell} symbols (dim ker A^T), found {len(pr)}")
    Mr = sp.simplify(S.T * M * S)
    Mr_inv = sp.simplify(Mr.inv())
    p_on = sp.simplify(M * S * Mr_inv * sp.Matrix(pr))

    def jac(v: sp.MatrixBase) -> sp.Matrix:
        return sp.Matrix(v).jacobian(sp.Matrix(q))

    Lam = sp.zeros(ell, ell)
    for i in range(ell):
        for j in range(i + 1, ell):
            br = jac(S[:, j]) * S[:, i] - jac(S[:, i]) * S[:, j]
            val = sp.simplify(-(p_on.T * br)[0, 0])
            Lam[i, j], Lam[j, i] = val, -val
    Ht = sp.simplify((sp.Matrix(pr).T * Mr_inv * sp.Matrix(pr))[0, 0] / 2 + V)
    Jr = sp.BlockMatrix([[sp.zeros(k), S], [-S.T, Lam]]).as_explicit()
    Dr = sp.simplify(S.T * D * S)
    Rr = sp.diag(sp.zeros(k), Dr)
    ports = []
    for port in system.ports.values():
        F = port.g[k:, :]
        gr = sp.Matrix.vstack(sp.zeros(k, port.dim), sp.simplify(S.T * F))
        ports.append(Port(port.name, gr, port.inputs))
    reduced = PHSystem(
        name=name or f"{system.name}_reduced",
        states=q + pr,
        hamiltonian=Ht,
        J=Jr,
        R=Rr,
        ports=ports,
        params=system.params,
    )
    # constraint force A lambda: d/dt (A^T M^-1 p) = 0 along qdot = M^-1 p,
    # pdot = -dH/dq - D M^-1 p + F u + A lambda
    pv = sp.Matrix(p)
    qdot = Minv * pv
    G = A.T * Minv
    dG = sp.zeros(*G.shape)
    for s, qd in zip(q, qdot, strict=True):
        dG += sp.diff(G, s) * qd
    force = -sp.Matrix([sp.diff(H, s) for s in q]) - D * Minv * pv
    for port in system.ports.values():
        force += port.g[k:, :] * sp.Matrix(port.inputs)
    lam = -(G * A).inv() * (dG * pv + G * force)
    subs = dict(zip(p, p_on, strict=True))
    cf = sp.simplify((A * lam).xreplace(subs))
    return Reduction(
        system=reduced,
        S=sp.ImmutableMatrix(S),
        reduced_mass=sp.ImmutableMatrix(Mr),
        bracket=sp.ImmutableMatrix(Lam),
        constraint_force=sp.ImmutableMatrix(cf),
        momenta_on_manifold=sp.ImmutableMatrix(p_on),
    )
