"""Regression tests of review 8 (a user's own agents and couplings, end to end)."""

import numpy as np
import pytest
import sympy as sp

import phsym as ph
from phsym.models.components import mass, spring


def test_coupling_below_diagonal_entry_is_not_skew():
    """Coupling's skew check visited only the entries on and above the diagonal: Gamma =
    [[0, 0], [1, 0]] (u_spring = y_mass, no reaction on the mass) was accepted with the
    certificate "Gamma + Gamma^T = 0", and ph.verify then PROVED dH/dt <= 0 for a J that is
    not skew (dH/dt = k z p / m, indefinite: z = p = m = k = 1 gives +1)."""
    m1, s = mass("m1"), spring("s")
    with pytest.raises(ph.ModelError, match=r"Gamma\[0,1\] \+ Gamma\[1,0\] = 1, not 0"):
        ph.Coupling((m1.port("force"), s.port("in")), [[0, 0], [1, 0]])
    # the mirror image (above the diagonal) was refused already; both are refused now
    with pytest.raises(ph.ModelError, match="skew"):
        ph.Coupling((m1.port("force"), s.port("in")), [[0, 1], [0, 0]])
    # a genuinely skew coupling is still accepted
    c = ph.Coupling((m1.port("force"), s.port("in")), [[0, -1], [1, 0]])
    assert ph.verify(ph.interconnect(m1, s, connections=[c])).status is ph.Status.PROVED


def test_damper_below_diagonal_entry_is_not_symmetric():
    """add_damper's construction check of D = D^T skipped the entries below the diagonal as
    Coupling's did (phsym.verify refuted such a D later; the documented ModelError at
    construction was not raised)."""
    x1, x2 = sp.symbols("x1 x2", real=True)
    two = ph.PHSystem("two", (x1, x2), (x1**2 + x2**2) / 2, sp.zeros(2), ports={"u": sp.eye(2)})
    with pytest.raises(ph.ModelError, match="D must be symmetric"):
        ph.add_damper(two, two.port("u"), [[1, 0], [5, 1]])


@pytest.mark.parametrize(
    ("head", "tail", "bad"),
    [((1.7,), (0,), "head[0] = 1.7"), (("1",), (0,), "head[0] = '1'"), ((True,), (False,), "head[0] = True")],
)
def test_graph_refuses_non_integer_node_indices(head, tail, bad):
    """ph.Graph converted head and tail with int(): Graph(2, (1.7,), (0,)) silently became the
    edge 0 -> 1 (and "1", True likewise), while n_nodes = 2.0 was refused."""
    with pytest.raises(ph.GraphError, match=r"is not an integer node index") as err:
        ph.Graph(2, head, tail)
    assert bad in str(err.value)
    import numpy as np

    assert ph.Graph(3, np.array([1, 2]), [0, 1]).head == (1, 2)  # numpy integers are integers
    with pytest.raises(ph.GraphError, match="sequences of node indices"):
        ph.Graph(2, 1, 0)


def test_unrolled_network_takes_an_edge_list():
    """ph.network documents an edge list of (tail, head) pairs for every call, but with
    unrolled=True the list was read as an incidence matrix: [(0, 1), (1, 2)] gave "incidence
    column 0 (edge 1) has 0 entries +1, 0 entries -1". Truth: the chain 0 -> 1 -> 2, the same
    system as ph.line_incidence(3) gives (an incidence matrix as a nested list still works)."""
    args = (mass("m"), spring("s"), "force", "in")
    un = ph.network([(0, 1), (1, 2)], *args, unrolled=True)
    ref = ph.network(ph.line_incidence(3), *args, unrolled=True)
    assert un.states == ref.states and un.J == ref.J and un.hamiltonian == ref.hamiltonian
    rows = ph.network([[-1, 0], [1, -1], [0, 1]], *args, unrolled=True)
    assert rows.J == ref.J
    with pytest.raises(ph.GraphError, match="neither") as err:
        ph.network([(0, 0)], *args, unrolled=True)
    assert "self-loop" in str(err.value)


@pytest.mark.parametrize("real", ["double", "float"])
def test_controller_c_mod_is_floored_as_sympy_mod(tmp_path, real):
    """sympy's C99 printer writes Mod(p, q) (floored: the sign of q) as C's fmod (truncated: the
    sign of p), so the generated controller wrapped an angle wrongly: Mod(phi + pi, 2 pi) - pi
    at phi = -3.5 gave fmod(-0.358, 2 pi) - pi = -3.5 instead of 2.78. Truth: Python's float %,
    which is floored like sympy's Mod, and Controller.evaluate (sympy at 20 digits)."""
    import math

    phi = sp.Symbol("phi", real=True)
    k = sp.Symbol("k", positive=True)
    law = sp.Matrix([sp.Mod(phi + sp.pi, 2 * sp.pi) - sp.pi, sp.Mod(phi, -k)])
    c = ph.Controller("wrap", (phi,), law=law, params=(k,))
    lib = ph.CompiledController(ph.generate_controller_c(c, tmp_path, {k: 1.5}, prefix="wrap8"), real=real)
    tol = 1e-12 if real == "double" else 1e-5
    for x in (-7.0, -3.5, -1.0, 0.0, 2.0, 4.0, 10.0):
        status, u = lib.step("wrap", lib.init("wrap"), [x], [], 0.1)
        assert status == 0
        want = [(x + math.pi) % (2 * math.pi) - math.pi, x % -1.5]
        assert u == pytest.approx(want, abs=tol), x
        assert u == pytest.approx(c.evaluate({k: 1.5}, [x], [])[0], abs=tol)


def test_controller_c_cube_root_of_a_negative_number_is_not_real(tmp_path):
    """x**(1/3) is the principal root (sympy: (-8)**(1/3) = 1 + sqrt(3) i, not real), but
    the C printer wrote C's real cbrt, so the controller returned -2 and status OK where the
    law is not real. Now NaN and NOT_FINITE, as sqrt of a negative number; cbrt is kept where
    the base is known nonnegative."""
    x = sp.Symbol("x", real=True)
    assert sp.N((-8) ** sp.Rational(1, 3)).is_real is False  # the truth, sympy's own evaluation
    c = ph.Controller("root", (x,), law=sp.Matrix([x ** sp.Rational(1, 3), sp.Abs(x) ** sp.Rational(1, 3)]))
    gen = ph.generate_controller_c(c, tmp_path, {}, prefix="root8")
    lib = ph.CompiledController(gen)
    status, u = lib.step("root", lib.init("root"), [-8.0], [], 0.1)
    assert status == ph.controller.STATUS_CODES["NOT_FINITE"]
    assert u[1] == pytest.approx(2.0)
    assert lib.step("root", lib.init("root"), [8.0], [], 0.1) == (0, [pytest.approx(2.0), pytest.approx(2.0)])
    assert "cbrt(fabs(x))" in gen.source.read_text()


def test_controller_parameter_named_dt_is_not_the_sampling_period(tmp_path):
    """A parameter of the law named dt (declared positive) was the same sympy symbol as the
    sampling period of the discrete update, so its number replaced the run-time dt: the low-pass
    x_c' = (q - x_c) / dt with dt = 0.5 stepped x_c to 0.5 whatever the sampling period. Truth:
    implicit Euler by hand, x_1 = (h / 0.5) / (1 + h / 0.5) from x_0 = 0, q = 1."""
    q, xc = sp.symbols("q x_c", real=True)
    tau = sp.Symbol("dt", positive=True)
    c = ph.Controller(
        "lp", (q,), states=(xc,), law=sp.Matrix([xc]), dynamics={xc: (q - xc) / tau}, params=(tau,)
    )
    lib = ph.CompiledController(ph.generate_controller_c(c, tmp_path, {tau: 0.5}, prefix="lp8"))
    for h in (0.01, 0.1):
        s = lib.init("lp")
        assert lib.step("lp", s, [1.0], [], h)[0] == 0
        assert lib.state_values("lp", s)[0] == pytest.approx((h / 0.5) / (1 + h / 0.5), rel=1e-14)


@pytest.mark.parametrize(("value", "why"), [(-1.0, "violates its assumption positive"),
                                            (0, "violates its assumption positive"),
                                            (True, "is not a finite real number")])  # fmt: skip
def test_controller_values_respect_the_parameters_assumptions(tmp_path, value, why):
    """generate_controller_c checked only that each value is a finite real: a gain declared
    positive was baked into the C as -1 (or 0), and True raised an AttributeError."""
    q = sp.Symbol("q", real=True)
    k = sp.Symbol("k", positive=True)
    c = ph.Controller("pk", (q,), law=sp.Matrix([-k * q]), params=(k,))
    with pytest.raises(ph.ModelError, match=f"k = {value!r} {why}"):
        ph.generate_controller_c(c, tmp_path, {k: value}, prefix="pk8")


def test_reduce_nonholonomic_refuses_an_S_that_is_not_a_kernel_basis():
    """A user's S was checked only for A^T S = 0: S = (cos th, sin th, 0) for the unicycle
    (A = (sin th, -cos th, 0), ker A^T of dimension 3 - 1 = 2, by hand) was accepted and the
    reduced system silently lost its heading dynamics (theta' = 0, the torque input gone);
    dependent columns raised sympy's NonInvertibleMatrixError instead of a ModelError."""
    from phsym.mechanics import reduce_nonholonomic

    x, y, th, px, py, pth, p1, p2 = sp.symbols("x y theta p_x p_y p_theta p1 p2", real=True)
    m, inertia = sp.symbols("m I", positive=True)
    J = sp.BlockMatrix([[sp.zeros(3), sp.eye(3)], [-sp.eye(3), sp.zeros(3)]]).as_explicit()
    g = sp.Matrix([[0, 0], [0, 0], [0, 0], [sp.cos(th), 0], [sp.sin(th), 0], [0, 1]])
    H = (px**2 + py**2) / (2 * m) + pth**2 / (2 * inertia)
    uni = ph.PHSystem("uni", (x, y, th, px, py, pth), H, J, ports={"u": g}, params=(m, inertia))
    A = sp.Matrix([sp.sin(th), -sp.cos(th), 0])
    args = (uni, (x, y, th), (px, py, pth), A)
    with pytest.raises(ph.ModelError, match="ker A\\^T has dimension 2"):
        reduce_nonholonomic(*args, (p1,), S=sp.Matrix([sp.cos(th), sp.sin(th), 0]))
    with pytest.raises(ph.ModelError, match="2 columns of rank 1"):
        reduce_nonholonomic(
            *args, (p1, p2), S=sp.Matrix([[sp.cos(th), 2 * sp.cos(th)], [sp.sin(th), 2 * sp.sin(th)], [0, 0]])
        )
    good = sp.Matrix([[sp.cos(th), 0], [sp.sin(th), 0], [0, 1]])
    assert reduce_nonholonomic(*args, (p1, p2), S=good).system.n == 5


def test_exact_linear_rate_that_a_real_parameter_makes_zero(tmp_path):
    """Review 8, left open and fixed after: ExactLinear's update (exp(a dt) - 1)/a b with a real
    gain a given the value 0 was printed as (exp(0) - 1)/0: NaN, every step NOT_FINITE. Truth:
    the limit x + dt b (x_c' = q with a = 0), and the exact formula where a != 0."""
    q, xc = sp.symbols("q x_c", real=True)
    a = sp.Symbol("a", real=True)
    c = ph.Controller("el", (q,), states=(xc,), law=sp.Matrix([xc]), dynamics={xc: a * xc + q}, params=(a,))
    for value, h in ((0.0, 0.1), (-2.0, 0.1)):
        gen = ph.generate_controller_c(
            c, tmp_path / str(value), {a: value}, prefix="el8", method=ph.ExactLinear()
        )
        lib = ph.CompiledController(gen)
        s = lib.init("el")
        assert lib.step("el", s, [1.0], [], h)[0] == 0  # one step from x_c = 0
        x1 = lib.state_values("el", s)[0]
        want = h if value == 0 else (np.exp(value * h) - 1) / value  # from x_c = 0, q = 1 held
        assert x1 == pytest.approx(want, rel=1e-13)
