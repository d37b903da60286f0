"""A literature suite of passive (and deliberately non-passive) systems.

References
----------
[vdSJ14] A. van der Schaft, D. Jeltsema, Port-Hamiltonian Systems Theory: An Introductory
         Overview, Found. Trends Syst. Control 1(2-3), 2014.
[DMSB09] V. Duindam, A. Macchelli, S. Stramigioli, H. Bruyninckx (eds.), Modeling and Control
         of Complex Physical Systems: The Port-Hamiltonian Approach, Springer, 2009.
[OSGB02] R. Ortega, M. W. Spong, F. Gomez-Estern, G. Blankenstein, Stabilization of a class of
         underactuated mechanical systems via interconnection and damping assignment,
         IEEE TAC 47(8), 2002 (ball-on-beam, inertia wheel pendulum).
[OvdSME02] R. Ortega, A. van der Schaft, B. Maschke, G. Escobar, Interconnection and damping
         assignment passivity-based control of port-controlled Hamiltonian systems,
         Automatica 38(4), 2002 (magnetic levitation).
[K02]    H. K. Khalil, Nonlinear Systems, 3rd ed., Prentice Hall, 2002 (Sec. 6.1: passive
         resistors, Ex. 6.2-6.4: mass-spring with nonlinear friction and springs, pendulum).
[EvdSO99] G. Escobar, A. van der Schaft, R. Ortega, A Hamiltonian viewpoint in the modeling of
         switching power converters, Automatica 35(3), 1999 (buck, boost).
[PO01]   V. Petrovic, R. Ortega, A. Stankovic, Interconnection and damping assignment approach
         to control of PM synchronous motors, IEEE TCST 9(6), 2001.
[T67]    M. Toda, Vibration of a chain with nonlinear interaction, J. Phys. Soc. Japan 22, 1967.
[C92]    L. O. Chua, The genesis of Chua's circuit, AEU 46, 1992 (with a passive, monotone
         tanh/atan resistor instead of the active piecewise-linear one).
[Con]    a constructed variant of the cited example (noted per case).

Cases are pure factories. ``PASSIVE`` systems are checked with :func:`phsym.verify` and, with
``f = (J - R) grad H``, with :func:`phsym.verify_dynamics`; ``DYNAMICS`` are explicit passive
vector fields (nonlinear resistors outside a constant-R form); ``NOT_PASSIVE`` are variants
with a genuine witness (noted per case), which must never be PROVED.

Counts, measured with ``python tests/test_literature.py`` (samples=400) on the code at clone
time (dcffbd7) and with ``phsym/facts.py``:

=============================  ==========================  ==========================
suite                          before (P / I / R)          after (P / I / R)
=============================  ==========================  ==========================
verify, 31 passive systems     27 / 4 / 0                  31 / 0 / 0
verify_dynamics, 31 + 14       32 / 13 / 0                 43 / 2 / 0
not passive, 19 checks         0 / 0 / 19                  0 / 0 / 19
=============================  ==========================  ==========================
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import pytest
import sympy as sp

import phsym as ph

R_ = dict(real=True)
P_ = dict(positive=True)


@dataclass(frozen=True)
class Dyn:
    """An explicit vector field with its storage function."""

    name: str
    f: tuple[sp.Expr, ...]
    states: tuple[sp.Symbol, ...]
    H: sp.Expr
    params: tuple[sp.Symbol, ...]


def _canonical(n: int) -> sp.Matrix:
    return sp.Matrix(sp.BlockMatrix([[sp.zeros(n), sp.eye(n)], [-sp.eye(n), sp.zeros(n)]]))


# ---------------------------------------------------------------------------
# passive pH systems


def msd() -> ph.PHSystem:
    """[vdSJ14] Ex. 2.1, mass-spring-damper."""
    q, p = sp.symbols("q p", **R_)
    m, k, c = sp.symbols("m k c", **P_)
    return ph.PHSystem(
        "msd",
        (q, p),
        p**2 / (2 * m) + k * q**2 / 2,
        [[0, 1], [-1, 0]],
        [[0, 0], [0, c]],
        ports={"F": [[0], [1]]},
        params=(m, k, c),
    )


def pendulum() -> ph.PHSystem:
    """[K02] Ex. 6.3 / [OSGB02]: damped pendulum, H = p^2/(2 m l^2) + m g l (1 - cos q)."""
    q, p = sp.symbols("q p", **R_)
    m, g, l, b = sp.symbols("m g l b", **P_)
    H = p**2 / (2 * m * l**2) + m * g * l * (1 - sp.cos(q))
    return ph.PHSystem("pendulum", (q, p), H, [[0, 1], [-1, 0]], [[0, 0], [0, b]], params=(m, g, l, b))


def cosh_spring() -> ph.PHSystem:
    """[K02] Ex. 6.2 (nonlinear spring), H = p^2/2m + k (cosh q - 1)."""
    q, p = sp.symbols("q p", **R_)
    m, k, c = sp.symbols("m k c", **P_)
    return ph.PHSystem(
        "cosh_spring",
        (q, p),
        p**2 / (2 * m) + k * (sp.cosh(q) - 1),
        [[0, 1], [-1, 0]],
        [[0, 0], [0, c]],
        params=(m, k, c),
    )


def duffing() -> ph.PHSystem:
    """[K02] Ex. 6.2, hardening (Duffing) spring k q^2/2 + a q^4/4 with damping."""
    q, p = sp.symbols("q p", **R_)
    m, k, a, c = sp.symbols("m k a c", **P_)
    return ph.PHSystem(
        "duffing",
        (q, p),
        p**2 / (2 * m) + k * q**2 / 2 + a * q**4 / 4,
        [[0, 1], [-1, 0]],
        [[0, 0], [0, c]],
        params=(m, k, a, c),
    )


def asinh_spring() -> ph.PHSystem:
    """[K02] Ex. 6.2 with a softening spring force asinh(q): H = q asinh q - sqrt(q^2+1) + 1."""
    q, p = sp.symbols("q p", **R_)
    m, c = sp.symbols("m c", **P_)
    H = p**2 / (2 * m) + q * sp.asinh(q) - sp.sqrt(q**2 + 1) + 1
    return ph.PHSystem("asinh_spring", (q, p), H, [[0, 1], [-1, 0]], [[0, 0], [0, c]], params=(m, c))


def series_rlc() -> ph.PHSystem:
    """[vdSJ14] Sec. 2.2, series RLC."""
    Q, phi = sp.symbols("Q phi", **R_)
    C, L, r = sp.symbols("C L r", **P_)
    return ph.PHSystem(
        "rlc",
        (Q, phi),
        Q**2 / (2 * C) + phi**2 / (2 * L),
        [[0, 1], [-1, 0]],
        [[0, 0], [0, r]],
        ports={"V": [[0], [1]]},
        params=(C, L, r),
    )


def lc_ladder() -> ph.PHSystem:
    """[vdSJ14] Sec. 2.2 (LC circuits), a three-element ladder with a load resistor."""
    q1, phi, q2 = sp.symbols("q1 phi q2", **R_)
    C1, L, C2, r = sp.symbols("C1 L C2 r", **P_)
    H = q1**2 / (2 * C1) + phi**2 / (2 * L) + q2**2 / (2 * C2)
    J = [[0, -1, 0], [1, 0, -1], [0, 1, 0]]
    return ph.PHSystem("lc_ladder", (q1, phi, q2), H, J, sp.diag(0, 0, 1 / r), params=(C1, L, C2, r))


def dc_motor() -> ph.PHSystem:
    """[vdSJ14] Ex. 2.4, DC motor."""
    phi, p = sp.symbols("phi p", **R_)
    L, I, K, ra, b = sp.symbols("L I K r_a b", **P_)
    return ph.PHSystem(
        "dc_motor",
        (phi, p),
        phi**2 / (2 * L) + p**2 / (2 * I),
        [[0, -K], [K, 0]],
        [[ra, 0], [0, b]],
        ports={"V": [[1], [0]]},
        params=(L, I, K, ra, b),
    )


def maglev() -> ph.PHSystem:
    """[OvdSME02] Sec. 5 magnetic levitation, x = (lambda, q, p); inductance L0/(1 + q^2) [Con]."""
    lam, q, p = sp.symbols("lambda q p", **R_)
    L0, m, g, r = sp.symbols("L0 m g r", **P_)
    H = lam**2 * (1 + q**2) / (2 * L0) + p**2 / (2 * m) + m * g * q
    J = [[0, 0, 0], [0, 0, 1], [0, -1, 0]]
    return ph.PHSystem(
        "maglev", (lam, q, p), H, J, sp.diag(r, 0, 0), ports={"V": [[1], [0], [0]]}, params=(L0, m, g, r)
    )


def ball_on_beam() -> ph.PHSystem:
    """[OSGB02] Sec. 6, ball and beam (with damping on both momenta)."""
    r, th, pr, pth = sp.symbols("r theta p_r p_theta", **R_)
    L, g, b = sp.symbols("L g b", **P_)
    H = pr**2 / 2 + pth**2 / (2 * (L**2 + r**2)) + g * r * sp.sin(th)
    return ph.PHSystem(
        "ball_on_beam", (r, th, pr, pth), H, _canonical(2), sp.diag(0, 0, b, b), params=(L, g, b)
    )


def inertia_wheel() -> ph.PHSystem:
    """[OSGB02] Sec. 5, inertia wheel pendulum, M = [[I2 + e, I2], [I2, I2]]."""
    q1, q2, p1, p2 = sp.symbols("q1 q2 p1 p2", **R_)
    I2, e, a, b = sp.symbols("I2 e a b", **P_)
    Minv = sp.Matrix([[I2 + e, I2], [I2, I2]]).inv()
    pv = sp.Matrix([p1, p2])
    H = (pv.T * Minv * pv)[0, 0] / 2 + a * (sp.cos(q1) - 1)
    return ph.PHSystem(
        "inertia_wheel", (q1, q2, p1, p2), H, _canonical(2), sp.diag(0, 0, 0, b), params=(I2, e, a, b)
    )


def rigid_body() -> ph.PHSystem:
    """[vdSJ14] Ex. 2.? (rigid body, Euler's equations) with friction diag(d1, d2, d3)."""
    p1, p2, p3 = sp.symbols("p1 p2 p3", **R_)
    I1, I2, I3, d1, d2, d3 = sp.symbols("I1 I2 I3 d1 d2 d3", **P_)
    J = [[0, -p3, p2], [p3, 0, -p1], [-p2, p1, 0]]
    H = p1**2 / (2 * I1) + p2**2 / (2 * I2) + p3**2 / (2 * I3)
    return ph.PHSystem("rigid_body", (p1, p2, p3), H, J, sp.diag(d1, d2, d3), params=(I1, I2, I3, d1, d2, d3))


def toda() -> ph.PHSystem:
    """[T67] open Toda lattice of three particles, damped momenta."""
    q1, q2, q3, p1, p2, p3 = sp.symbols("q1 q2 q3 p1 p2 p3", **R_)
    c = sp.Symbol("c", **P_)
    H = (p1**2 + p2**2 + p3**2) / 2 + sp.exp(q1 - q2) + sp.exp(q2 - q3)
    return ph.PHSystem(
        "toda", (q1, q2, q3, p1, p2, p3), H, _canonical(3), sp.diag(0, 0, 0, c, c, c), params=(c,)
    )


def lotka_volterra() -> ph.PHSystem:
    """[vdSJ14] Sec. 7 / [DMSB09] Ch. 2: Lotka-Volterra in Poisson form, log-barrier H, with
    harvesting damping c x^2 [Con]."""
    x, y = sp.symbols("x y", **P_)
    c = sp.Symbol("c", **P_)
    H = x - sp.log(x) + y - sp.log(y)
    return ph.PHSystem(
        "lotka_volterra", (x, y), H, [[0, x * y], [-x * y, 0]], [[c * x**2, 0], [0, 0]], params=(c,)
    )


def wheel_lateral() -> ph.PHSystem:
    """[DMSB09] Ch. 2 (nonholonomic wheel): lateral friction only along n = (cos phi, sin phi),
    R = c n n^T (rank one) [Con]."""
    px, py, phi, w = sp.symbols("p_x p_y phi omega", **R_)
    m, I, c, k = sp.symbols("m I c k", **P_)
    n = sp.Matrix([sp.cos(phi), sp.sin(phi)])
    R = sp.diag(c * n * n.T, sp.zeros(2))
    H = (px**2 + py**2) / (2 * m) + w**2 / (2 * I) + k * phi**2 / 2
    J = [[0, 0, 0, 0], [0, 0, 0, 0], [0, 0, 0, 1], [0, 0, -1, 0]]
    return ph.PHSystem("wheel_lateral", (px, py, phi, w), H, J, R, params=(m, I, c, k))


def planar_anisotropic() -> ph.PHSystem:
    """[DMSB09] Ch. 2 (anisotropic friction of a planar body): R = a n n^T + b t t^T with
    n = (cos phi, sin phi), t = (-sin phi, cos phi) (sum of PSD) [Con]."""
    px, py, phi = sp.symbols("p_x p_y phi", **R_)
    m, a, b, k = sp.symbols("m a b k", **P_)
    n = sp.Matrix([sp.cos(phi), sp.sin(phi)])
    t = sp.Matrix([-sp.sin(phi), sp.cos(phi)])
    R = sp.diag(a * n * n.T + b * t * t.T, sp.zeros(1))
    H = (px**2 + py**2) / (2 * m) + k * phi**2 / 2
    return ph.PHSystem("planar_anisotropic", (px, py, phi), H, sp.zeros(3), R, params=(m, a, b, k))


def radial_damper() -> ph.PHSystem:
    """[vdSJ14] Sec. 2.3 (nonlinear resistive relations): R = c x x^T, x = (q, p) [Con]."""
    q, p = sp.symbols("q p", **R_)
    k, c = sp.symbols("k c", **P_)
    v = sp.Matrix([q, p])
    return ph.PHSystem(
        "radial_damper", (q, p), k * q**2 / 2 + p**2 / 2, [[0, 1], [-1, 0]], c * v * v.T, params=(k, c)
    )


def gram_damper() -> ph.PHSystem:
    """[vdSJ14] Sec. 2.3: R = L L^T with state-dependent L = [[q, 0], [p, 1]] [Con]."""
    q, p = sp.symbols("q p", **R_)
    k = sp.Symbol("k", **P_)
    Lm = sp.Matrix([[q, 0], [p, 1]])
    return ph.PHSystem(
        "gram_damper", (q, p), k * q**2 / 2 + p**2 / 2, [[0, 1], [-1, 0]], Lm * Lm.T, params=(k,)
    )


def congruence_damper() -> ph.PHSystem:
    """[DMSB09] Ch. 2: R = T D T^T with T = [[1, q], [0, 1]], D = diag(0, d(p)) [Con]."""
    q, p = sp.symbols("q p", **R_)
    k, d = sp.symbols("k d", **P_)
    T = sp.Matrix([[1, q], [0, 1]])
    D = sp.diag(0, d * (1 + p**2))
    return ph.PHSystem(
        "congruence_damper", (q, p), k * q**2 / 2 + p**2 / 2, [[0, 1], [-1, 0]], T * D * T.T, params=(k, d)
    )


def buck() -> ph.PHSystem:
    """[EvdSO99] Sec. 3, averaged buck converter, x = (lambda, q)."""
    lam, q = sp.symbols("lambda q", **R_)
    L, C, RL = sp.symbols("L C R_L", **P_)
    return ph.PHSystem(
        "buck",
        (lam, q),
        lam**2 / (2 * L) + q**2 / (2 * C),
        [[0, -1], [1, 0]],
        [[0, 0], [0, 1 / RL]],
        ports={"E": [[1], [0]]},
        params=(L, C, RL),
    )


def boost() -> ph.PHSystem:
    """[EvdSO99] Sec. 4, averaged boost converter with duty ratio mu."""
    lam, q = sp.symbols("lambda q", **R_)
    L, C, RL = sp.symbols("L C R_L", **P_)
    mu = sp.Symbol("mu", **R_)
    return ph.PHSystem(
        "boost",
        (lam, q),
        lam**2 / (2 * L) + q**2 / (2 * C),
        [[0, -(1 - mu)], [1 - mu, 0]],
        [[0, 0], [0, 1 / RL]],
        ports={"E": [[1], [0]]},
        params=(L, C, RL, mu),
    )


def pmsm() -> ph.PHSystem:
    """[PO01] eq. (3), PM synchronous motor in the dq frame, x = (lambda_d, lambda_q, p)."""
    ld, lq, p = sp.symbols("lambda_d lambda_q p", **R_)
    Ld, Lq, Jm, Rs, b, phi0, n = sp.symbols("L_d L_q J_m R_s b Phi_0 n_p", **P_)
    H = ld**2 / (2 * Ld) + lq**2 / (2 * Lq) + p**2 / (2 * Jm)
    J = sp.Matrix([[0, 0, n * lq], [0, 0, -n * (ld + phi0)], [-n * lq, n * (ld + phi0), 0]])
    return ph.PHSystem("pmsm", (ld, lq, p), H, J, sp.diag(Rs, Rs, b), params=(Ld, Lq, Jm, Rs, b, phi0, n))


def coupled_quartic() -> ph.PHSystem:
    """[DMSB09] Ch. 2 mass-spring chain with a quartic coupling spring (q1 - q2)^4."""
    q1, q2, p1, p2 = sp.symbols("q1 q2 p1 p2", **R_)
    m, k, c = sp.symbols("m k c", **P_)
    H = (p1**2 + p2**2) / (2 * m) + k * q1**2 / 2 + (q1 - q2) ** 4 / 4
    return ph.PHSystem(
        "coupled_quartic", (q1, q2, p1, p2), H, _canonical(2), sp.diag(0, 0, c, c), params=(m, k, c)
    )


def position_friction() -> ph.PHSystem:
    """[K02] Ex. 6.4: position-dependent viscous friction c (1 + q^2)."""
    q, p = sp.symbols("q p", **R_)
    m, k, c = sp.symbols("m k c", **P_)
    return ph.PHSystem(
        "position_friction",
        (q, p),
        p**2 / (2 * m) + k * q**2 / 2,
        [[0, 1], [-1, 0]],
        [[0, 0], [0, c * (1 + q**2)]],
        params=(m, k, c),
    )


def tanh_friction_R() -> ph.PHSystem:
    """[K02] Sec. 6.1: friction coefficient c (1 + tanh(q)^2) [Con]."""
    q, p = sp.symbols("q p", **R_)
    m, k, c = sp.symbols("m k c", **P_)
    return ph.PHSystem(
        "tanh_friction_R",
        (q, p),
        p**2 / (2 * m) + k * (sp.cosh(q) - 1),
        [[0, 1], [-1, 0]],
        [[0, 0], [0, c * (1 + sp.tanh(q) ** 2)]],
        params=(m, k, c),
    )


def elastic_pendulum() -> ph.PHSystem:
    """[DMSB09] Ch. 2 (spring pendulum) in polar coordinates, damped; r > 0."""
    r = sp.Symbol("r", **P_)
    th, pr, pth = sp.symbols("theta p_r p_theta", **R_)
    m, k, l0, g, c = sp.symbols("m k l0 g c", **P_)
    H = pr**2 / (2 * m) + pth**2 / (2 * m * r**2) + k * (r - l0) ** 2 / 2 - m * g * r * sp.cos(th)
    return ph.PHSystem(
        "elastic_pendulum", (r, th, pr, pth), H, _canonical(2), sp.diag(0, 0, c, c), params=(m, k, l0, g, c)
    )


def two_tank() -> ph.PHSystem:
    """[DMSB09] Ch. 2 (hydraulic tanks), linearised two-tank with a connecting resistance."""
    v1, v2 = sp.symbols("V1 V2", **R_)
    A1, A2, rho, r = sp.symbols("A1 A2 rho r", **P_)
    H = rho * v1**2 / (2 * A1) + rho * v2**2 / (2 * A2)
    R = sp.Matrix([[1, -1], [-1, 1]]) / r
    return ph.PHSystem("two_tank", (v1, v2), H, sp.zeros(2), R, params=(A1, A2, rho, r))


def log_capacitor() -> ph.PHSystem:
    """[vdSJ14] Sec. 2.2 nonlinear capacitor with log-barrier energy q/C0 - log(q/C0) (q > 0),
    in parallel with a resistor [Con]."""
    q = sp.Symbol("q", **P_)
    phi = sp.Symbol("phi", **R_)
    C0, L, r = sp.symbols("C0 L r", **P_)
    H = q / C0 - 1 - sp.log(q / C0) + phi**2 / (2 * L)
    return ph.PHSystem(
        "log_capacitor", (q, phi), H, [[0, 1], [-1, 0]], [[1 / r, 0], [0, 0]], params=(C0, L, r)
    )


def quartic_capacitor() -> ph.PHSystem:
    """[vdSJ14] Sec. 2.2 nonlinear capacitor H = q^4/4 with an inductor and resistor."""
    q, phi = sp.symbols("q phi", **R_)
    L, r = sp.symbols("L r", **P_)
    return ph.PHSystem(
        "quartic_capacitor",
        (q, phi),
        q**4 / 4 + phi**2 / (2 * L),
        [[0, 1], [-1, 0]],
        [[0, 0], [0, r]],
        params=(L, r),
    )


def rank_one_toda() -> ph.PHSystem:
    """[T67] two-particle Toda with a rank-one relative damper c (e e^T), e = (1, -1) [Con]."""
    q1, q2, p1, p2 = sp.symbols("q1 q2 p1 p2", **R_)
    c = sp.Symbol("c", **P_)
    H = (p1**2 + p2**2) / 2 + sp.exp(q1 - q2)
    e = sp.Matrix([1, -1])
    return ph.PHSystem(
        "rank_one_toda", (q1, q2, p1, p2), H, _canonical(2), sp.diag(sp.zeros(2), c * e * e.T), params=(c,)
    )


def rotating_damper() -> ph.PHSystem:
    """[DMSB09] Ch. 2: damping along a state-dependent direction n = (sin q, 1) (rank one)
    on the momenta of a planar two-mass system [Con]."""
    q, p1, p2 = sp.symbols("q p1 p2", **R_)
    c, k = sp.symbols("c k", **P_)
    n = sp.Matrix([sp.sin(q), 1])
    R = sp.diag(0, c * n * n.T)
    J = [[0, 1, 0], [-1, 0, 0], [0, 0, 0]]
    return ph.PHSystem(
        "rotating_damper", (q, p1, p2), k * q**2 / 2 + (p1**2 + p2**2) / 2, J, R, params=(c, k)
    )


PASSIVE: list[Callable[[], ph.PHSystem]] = [
    msd,
    pendulum,
    cosh_spring,
    duffing,
    asinh_spring,
    series_rlc,
    lc_ladder,
    dc_motor,
    maglev,
    ball_on_beam,
    inertia_wheel,
    rigid_body,
    toda,
    lotka_volterra,
    wheel_lateral,
    planar_anisotropic,
    radial_damper,
    gram_damper,
    congruence_damper,
    buck,
    boost,
    pmsm,
    coupled_quartic,
    position_friction,
    tanh_friction_R,
    elastic_pendulum,
    two_tank,
    log_capacitor,
    quartic_capacitor,
    rank_one_toda,
    rotating_damper,
]


def as_dynamics(s: ph.PHSystem) -> Dyn:
    """``f = (J - R) grad H`` (port inputs zero)."""
    f = (s.J - s.R) * s.grad_H
    return Dyn(s.name, tuple(f), s.states, s.hamiltonian, s.params)


# ---------------------------------------------------------------------------
# explicit passive vector fields (nonlinear resistors)


def _mech(name: str, friction: Callable[[sp.Expr], sp.Expr], potential=None) -> Dyn:
    q, p = sp.symbols("q p", **R_)
    m, k, c = sp.symbols("m k c", **P_)
    V = k * q**2 / 2 if potential is None else potential(q, k)
    H = p**2 / (2 * m) + V
    return Dyn(name, (p / m, -sp.diff(V, q) - c * friction(p / m)), (q, p), H, (m, k, c))


def chua_passive(g: Callable[[sp.Expr], sp.Expr]) -> Dyn:
    """[C92] Chua's circuit with a passive monotone resistor g through 0."""
    q1, q2, phi = sp.symbols("q1 q2 phi", **R_)
    C1, C2, L, Rc, a = sp.symbols("C1 C2 L R_c a", **P_)
    v1, v2, i = q1 / C1, q2 / C2, phi / L
    H = q1**2 / (2 * C1) + q2**2 / (2 * C2) + phi**2 / (2 * L)
    f = ((v2 - v1) / Rc - a * g(v1), (v1 - v2) / Rc + i, -v2)
    return Dyn("chua_" + g.__name__, f, (q1, q2, phi), H, (C1, C2, L, Rc, a))


def relative_tanh_damper() -> Dyn:
    """[K02] Sec. 6.1: two masses joined by a spring and a tanh damper on the relative velocity."""
    q, p1, p2 = sp.symbols("q p1 p2", **R_)
    m1, m2, k, c = sp.symbols("m1 m2 k c", **P_)
    v1, v2 = p1 / m1, p2 / m2
    H = k * q**2 / 2 + p1**2 / (2 * m1) + p2**2 / (2 * m2)
    F = c * sp.tanh(v1 - v2)
    return Dyn("relative_tanh", (v1 - v2, -k * q - F, k * q + F), (q, p1, p2), H, (m1, m2, k, c))


def sinh_spring_damper() -> Dyn:
    """[K02] Ex. 6.2: cosh-potential spring with a sinh damper."""
    q, p = sp.symbols("q p", **R_)
    m, k, c = sp.symbols("m k c", **P_)
    H = p**2 / (2 * m) + k * (sp.cosh(q) - 1)
    return Dyn("sinh_spring_damper", (p / m, -k * sp.sinh(q) - c * sp.sinh(p / m)), (q, p), H, (m, k, c))


def cross_coupled() -> Dyn:
    """[vdSJ14] Sec. 6 (dissipation as a quadratic form in grad H): q' = -sinh q,
    p' = -p + sinh q with H = p^2/2 + cosh q; -dH/dt = w^T [[1, -1/2], [-1/2, 1]] w,
    w = (sinh q, p) [Con]."""
    q, p = sp.symbols("q p", **R_)
    return Dyn("cross_coupled", (-sp.sinh(q), -p + sp.sinh(q)), (q, p), p**2 / 2 + sp.cosh(q), ())


def tanh_pendulum() -> Dyn:
    """[K02] Ex. 6.3 pendulum with a tanh (smoothed Coulomb) friction."""
    q, p = sp.symbols("q p", **R_)
    m, g, l, c, eps = sp.symbols("m g l c epsilon", **P_)
    H = p**2 / (2 * m * l**2) + m * g * l * (1 - sp.cos(q))
    w = p / (m * l**2)
    return Dyn(
        "tanh_pendulum", (w, -m * g * l * sp.sin(q) - c * sp.tanh(w / eps)), (q, p), H, (m, g, l, c, eps)
    )


DYNAMICS: list[Callable[[], Dyn]] = [
    lambda: _mech("tanh_friction", sp.tanh),
    lambda: _mech("atan_friction", sp.atan),
    lambda: _mech("asinh_friction", sp.asinh),
    lambda: _mech("erf_friction", sp.erf),
    lambda: _mech("coulomb_friction", sp.sign),
    lambda: _mech("cubic_friction", lambda v: v**3),
    lambda: _mech("tanh_cosh", sp.tanh, lambda q, k: k * (sp.cosh(q) - 1)),
    lambda: chua_passive(sp.tanh),
    lambda: chua_passive(sp.atan),
    relative_tanh_damper,
    sinh_spring_damper,
    cross_coupled,
    tanh_pendulum,
    lambda: _mech("scaled_tanh", lambda v: sp.tanh(3 * v) + v),
]


# ---------------------------------------------------------------------------
# not passive: (system or field, witness)


def _neg_msd() -> ph.PHSystem:
    """msd with R = diag(0, -c): dH/dt = c p^2/m^2 > 0 at p != 0."""
    q, p = sp.symbols("q p", **R_)
    m, k, c = sp.symbols("m k c", **P_)
    return ph.PHSystem(
        "neg_msd",
        (q, p),
        p**2 / (2 * m) + k * q**2 / 2,
        [[0, 1], [-1, 0]],
        [[0, 0], [0, -c]],
        params=(m, k, c),
    )


def _neg_rank_one() -> ph.PHSystem:
    """R = -c n n^T: v = n gives v^T R v = -c."""
    px, py, phi = sp.symbols("p_x p_y phi", **R_)
    c = sp.Symbol("c", **P_)
    n = sp.Matrix([sp.cos(phi), sp.sin(phi)])
    return ph.PHSystem(
        "neg_rank_one",
        (px, py, phi),
        (px**2 + py**2) / 2 + phi**2 / 2,
        sp.zeros(3),
        sp.diag(-c * n * n.T, sp.zeros(1)),
        params=(c,),
    )


def _indefinite_sum() -> ph.PHSystem:
    """R = a n n^T - b t t^T: v = t gives -b."""
    px, py, phi = sp.symbols("p_x p_y phi", **R_)
    a, b = sp.symbols("a b", **P_)
    n = sp.Matrix([sp.cos(phi), sp.sin(phi)])
    t = sp.Matrix([-sp.sin(phi), sp.cos(phi)])
    return ph.PHSystem(
        "indefinite_sum",
        (px, py, phi),
        (px**2 + py**2) / 2 + phi**2 / 2,
        sp.zeros(3),
        sp.diag(a * n * n.T - b * t * t.T, sp.zeros(1)),
        params=(a, b),
    )


def _neg_lv() -> ph.PHSystem:
    """Lotka-Volterra with R = diag(-c x^2, 0): dH/dt = c x^2 (1 - 1/x)^2 > 0 at x = 2."""
    x, y = sp.symbols("x y", **P_)
    c = sp.Symbol("c", **P_)
    return ph.PHSystem(
        "neg_lv",
        (x, y),
        x - sp.log(x) + y - sp.log(y),
        [[0, x * y], [-x * y, 0]],
        [[-c * x**2, 0], [0, 0]],
        params=(c,),
    )


def _neg_rigid_body() -> ph.PHSystem:
    """Rigid body with friction diag(d1, -d2, d3): p = (0, 1, 0) gains energy."""
    p1, p2, p3 = sp.symbols("p1 p2 p3", **R_)
    I1, I2, I3, d1, d2, d3 = sp.symbols("I1 I2 I3 d1 d2 d3", **P_)
    J = [[0, -p3, p2], [p3, 0, -p1], [-p2, p1, 0]]
    H = p1**2 / (2 * I1) + p2**2 / (2 * I2) + p3**2 / (2 * I3)
    return ph.PHSystem(
        "neg_rigid_body", (p1, p2, p3), H, J, sp.diag(d1, -d2, d3), params=(I1, I2, I3, d1, d2, d3)
    )


NOT_PASSIVE_SYSTEMS: list[Callable[[], ph.PHSystem]] = [
    _neg_msd,
    _neg_rank_one,
    _indefinite_sum,
    _neg_lv,
    _neg_rigid_body,
]


def _van_der_pol() -> Dyn:
    """[K02] Ex. 2.6 Van der Pol: dH/dt = mu (1 - q^2) p^2 > 0 at q = 0, p = 1."""
    q, p = sp.symbols("q p", **R_)
    mu = sp.Symbol("mu", **P_)
    return Dyn("van_der_pol", (p, -q + mu * (1 - q**2) * p), (q, p), (q**2 + p**2) / 2, (mu,))


def _chua_active() -> Dyn:
    """[C92] Chua with an active resistor -a tanh(v1): dH/dt = a v1 tanh(v1) > 0 at q2 = q1 * C2/C1."""
    d = chua_passive(sp.tanh)
    a = d.params[-1]
    f = tuple(e.subs(a, -a) for e in d.f)
    return Dyn("chua_active", f, d.states, d.H, d.params)


def _sin_friction() -> Dyn:
    """Friction sin(v): dH/dt = -p sin(p) > 0 at p = 4."""
    q, p = sp.symbols("q p", **R_)
    return Dyn("sin_friction", (p, -q - sp.sin(p)), (q, p), (q**2 + p**2) / 2, ())


def _cos_damper() -> Dyn:
    """Relative damper cos(v1) - cos(v2) (not monotone): dH/dt > 0 at p1 = 2, p2 = 0.5."""
    q, p1, p2 = sp.symbols("q p1 p2", **R_)
    H = q**2 / 2 + (p1**2 + p2**2) / 2
    F = sp.cos(p1) - sp.cos(p2)
    return Dyn("cos_damper", (p1 - p2, -q - F, q + F), (q, p1, p2), H, ())


def _abs_pump() -> Dyn:
    """p' = -q + 2 p - |p|: dH/dt = 2 p^2 - p |p| > 0 at p = 1."""
    q, p = sp.symbols("q p", **R_)
    return Dyn("abs_pump", (p, -q + 2 * p - sp.Abs(p)), (q, p), (q**2 + p**2) / 2, ())


def _tanh_pump() -> Dyn:
    """Negative tanh friction: dH/dt = c v tanh(v) > 0 at p != 0."""
    return _mech("tanh_pump", lambda v: -sp.tanh(v))


def _symmetric_J() -> Dyn:
    """f = (p, q) (J symmetric), H = (q^2 + p^2)/2: dH/dt = 2 q p > 0 at q = p = 1."""
    q, p = sp.symbols("q p", **R_)
    return Dyn("symmetric_J", (p, q), (q, p), (q**2 + p**2) / 2, ())


def _weak_cross() -> Dyn:
    """cross_coupled with a too-strong coupling 3 sinh q: -dH/dt = s^2 + p^2 - 3 p s < 0 at s = p."""
    q, p = sp.symbols("q p", **R_)
    return Dyn("weak_cross", (-sp.sinh(q), -p + 3 * sp.sinh(q)), (q, p), p**2 / 2 + sp.cosh(q), ())


def _tanh_mismatch() -> Dyn:
    """Damper tanh(v2) on the relative velocity v1 - v2 (not sign-matched): dH/dt > 0 at p1 = 0, p2 = 1."""
    q, p1, p2 = sp.symbols("q p1 p2", **R_)
    H = q**2 / 2 + (p1**2 + p2**2) / 2
    F = sp.tanh(p2)
    return Dyn("tanh_mismatch", (p1 - p2, -q - F, q + F), (q, p1, p2), H, ())


NOT_PASSIVE_DYNAMICS: list[Callable[[], Dyn]] = [
    _van_der_pol,
    _chua_active,
    _sin_friction,
    _cos_damper,
    _abs_pump,
    _tanh_pump,
    _symmetric_J,
    _weak_cross,
    _tanh_mismatch,
]


def _run_dyn(d: Dyn, samples: int, time_limit: float | None = None) -> ph.VerificationResult:
    kw = {} if time_limit is None else {"time_limit": time_limit}
    return ph.verify_dynamics(list(d.f), d.states, d.H, d.params, samples=samples, **kw)


SAMPLES = 150
# the explicit-field proofs run long rewritings (trigsimp of rotated dampers): in the slow tier,
# with a limit generous enough that machine load does not decide the verdict
SLOW_LIMIT = 120.0

# passive cases the rules do not cover; they must still never be REFUTED
NOT_COVERED: set[str] = set()
# chua_tanh: no proof within SLOW_LIMIT (the simplify of its slack does not finish; measured
# 120 s on this 2-core machine); it is checked never to be REFUTED
NOT_COVERED_FIELDS: set[str] = {"chua_tanh"}


@pytest.mark.parametrize("factory", PASSIVE, ids=lambda f: f.__name__)
def test_passive_system_proved(factory):
    s = factory()
    res = ph.verify(s, samples=SAMPLES)
    assert res.status is not ph.Status.REFUTED, res
    if s.name not in NOT_COVERED:
        assert res.status is ph.Status.PROVED, [(c.claim, c.reason) for c in res.checks]


@pytest.mark.slow
@pytest.mark.parametrize("factory", PASSIVE, ids=lambda f: f.__name__)
def test_passive_system_field_proved(factory):
    s = factory()
    rd = _run_dyn(as_dynamics(s), SAMPLES, SLOW_LIMIT)
    assert rd.status is not ph.Status.REFUTED
    if s.name not in NOT_COVERED_FIELDS:
        assert rd.status is ph.Status.PROVED, [(c.claim, c.reason) for c in rd.checks]


@pytest.mark.slow
@pytest.mark.parametrize("factory", DYNAMICS, ids=lambda f: f().name)
def test_passive_dynamics_proved(factory):
    d = factory()
    rd = _run_dyn(d, SAMPLES, SLOW_LIMIT)
    assert rd.status is not ph.Status.REFUTED
    if d.name not in NOT_COVERED_FIELDS:
        assert rd.status is ph.Status.PROVED, [(c.claim, c.reason) for c in rd.checks]
        assert rd.certificate is not None


@pytest.mark.parametrize("factory", NOT_PASSIVE_SYSTEMS, ids=lambda f: f.__name__)
def test_not_passive_system_never_proved(factory):
    s = factory()
    assert ph.verify(s, samples=SAMPLES).status is not ph.Status.PROVED
    assert _run_dyn(as_dynamics(s), SAMPLES).status is not ph.Status.PROVED


@pytest.mark.parametrize("factory", NOT_PASSIVE_DYNAMICS, ids=lambda f: f().name)
def test_not_passive_dynamics_never_proved(factory):
    assert _run_dyn(factory(), SAMPLES).status is not ph.Status.PROVED


def test_witnesses_are_genuine():
    # the documented witnesses: dH/dt > 0 there, exactly
    q, p = sp.symbols("q p", **R_)
    d = _van_der_pol()
    dH = sum(sp.diff(d.H, s) * e for s, e in zip(d.states, d.f, strict=True))
    assert dH.subs({q: 0, p: 1}).subs(d.params[0], 1) > 0
    d = _sin_friction()
    dH = sum(sp.diff(d.H, s) * e for s, e in zip(d.states, d.f, strict=True))
    assert dH.subs({q: 0, p: 4}) > 0
    d = _weak_cross()
    dH = sp.simplify(sum(sp.diff(d.H, s) * e for s, e in zip(d.states, d.f, strict=True)))
    assert dH.subs({q: sp.asinh(1), p: 1}) > 0


def _tally(samples: int = 400) -> dict[str, dict[str, int]]:
    """Counts of PROVED / INCONCLUSIVE / REFUTED per suite (the table in the docstring)."""
    out: dict[str, dict[str, int]] = {}

    def add(key: str, st: ph.Status) -> None:
        out.setdefault(key, {"proved": 0, "inconclusive": 0, "refuted": 0})[st.value] += 1

    for fac in PASSIVE:
        s = fac()
        add("verify passive", ph.verify(s, samples=samples).status)
        add("verify_dynamics passive", _run_dyn(as_dynamics(s), samples).status)
    for fac in DYNAMICS:
        add("verify_dynamics passive", _run_dyn(fac(), samples).status)
    for fac in NOT_PASSIVE_SYSTEMS:
        s = fac()
        add("not passive", ph.verify(s, samples=samples).status)
        add("not passive", _run_dyn(as_dynamics(s), samples).status)
    for fac in NOT_PASSIVE_DYNAMICS:
        add("not passive", _run_dyn(fac(), samples).status)
    return out


if __name__ == "__main__":
    import json

    print(json.dumps(_tally(), indent=1))
