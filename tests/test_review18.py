"""Regression tests of review 18 (the information-pattern checker, the per-robot controller C and
the nonholonomic reduction)."""

import re

import pytest
import sympy as sp

import phsym as ph
from phsym.controller import STATUS_CODES, discrete_update

# ---------------------------------------------------------------------------
# information pattern: quantities that are not free symbols


def _time_signals():
    t, k = sp.symbols("t k", real=True)
    x, v = sp.Function("x")(t), sp.Function("v")(t)
    return t, k, x, v


def test_a_velocity_given_as_a_function_of_time_is_found():
    """``free_symbols`` of ``v(t)`` is ``{t}``: with a clock among the signals, a law using the
    declared velocity ``v(t)`` was reported as having no violations."""
    t, k, x, v = _time_signals()
    viol = ph.information_violations({1: sp.Matrix([-k * x - v])}, {1: {x, t}}, {k}, velocities={v})
    assert viol == ["law of agent 1 uses v(t) (a velocity), which it does not measure"]
    with pytest.raises(ph.ModelError, match=r"uses v\(t\) \(a velocity\)"):
        ph.check_information_pattern({1: sp.Matrix([-k * x - v])}, {1: {x, t}}, {k}, velocities={v})


def test_the_derivative_of_a_measured_signal_is_not_measured():
    """d/dt of a measured position is its velocity: ``Derivative(x(t), t)`` passed."""
    t, k, x, _ = _time_signals()
    viol = ph.information_violations({1: sp.Matrix([-k * x.diff(t)])}, {1: {x, t}}, {k})
    assert len(viol) == 1 and "Derivative(x(t), t) (a derivative" in viol[0]
    # the measured x(t) itself is fine, and does not make t a used signal
    assert ph.information_violations({1: sp.Matrix([-k * x])}, {1: {x}}, {k}) == []


@pytest.mark.parametrize(
    "make, named",
    [
        (lambda q, t: sp.Function("f")(q), "f(q) (an undefined function)"),
        (lambda q, t: sp.Function("v")(q), "v(q) (an undefined function)"),
        (lambda q, t: sp.Derivative(q, t), "Derivative(q, t) (a derivative"),
    ],
)
def test_undefined_functions_and_derivatives_are_refused_by_the_controller(make, named):
    """An undefined function of measured signals hides what it reads; the controller was
    built (and only the C printer failed, with sympy's 'Unsupported by _Printer: f')."""
    q, t, k = sp.symbols("q t k", real=True)
    with pytest.raises(ph.ModelError, match=re.escape(named)):
        ph.Controller("c", (q, t), law=sp.Matrix([k * make(q, t)]), params=(k,))


def test_a_namesake_with_other_assumptions_is_named_as_such():
    """``Symbol('x')`` is not the measured ``Symbol('x', real=True)``: still a violation, but
    the message no longer says the agent does not measure an 'x' it lists."""
    x = sp.Symbol("x", real=True)
    viol = ph.information_violations({1: sp.Matrix([sp.Symbol("x")])}, {1: {x}}, ())
    assert viol == [
        "law of agent 1 uses x (not the declared x: a symbol of that name with other assumptions), "
        "which it does not measure"
    ]


def test_bound_variables_are_not_used_signals():
    """What genuinely does not depend on a velocity stays allowed."""
    q, v, k = sp.symbols("q v k", real=True)
    laws = {1: sp.Matrix([sp.Integral(v, (v, 0, q)), sp.Lambda(v, v**2)(q), k * q])}
    assert ph.information_violations(laws, {1: {q}}, {k}, velocities={v}) == []


# ---------------------------------------------------------------------------
# the per-robot controller C


def test_a_measurement_the_law_does_not_use_compiles(tmp_path):
    """An own measurement (or state) the law does not read left an unused local in ``step``:
    the C failed to build under -Wall -Werror ('unused variable t')."""
    q, t, xc, k = sp.symbols("q t x_c k", real=True)
    c = ph.Controller(
        "c", (q, t), states=(xc,), law=sp.Matrix([-k * sp.Abs(q)]), dynamics={xc: 0}, params=(k,)
    )
    lib = ph.CompiledController(ph.generate_controller_c(c, tmp_path, {k: 2}, prefix="tu"))
    assert lib.step("c", lib.init("c"), [-1.5, 7.0], [], 0.1) == (0, [-3.0])
    assert lib.step("c", lib.init("c"), [-1.5, float("nan")], [], 0.1)[0] == STATUS_CODES["BAD_MEASUREMENT"]


def test_integer_constants_beyond_long_long_build(tmp_path):
    """sympy prints an Integer as a C integer constant: ``2**70 q`` (or ``factorial(21) q``) was
    'integer constant is too large' and the C did not build."""
    q = sp.Symbol("q", real=True)
    law = sp.Matrix([sp.Integer(2) ** 70 * q, sp.factorial(21) * q - sp.Integer(2) ** 200 * q**2])
    c = ph.Controller("c", (q,), law=law)
    gen = ph.generate_controller_c(c, tmp_path, {}, prefix="tb")
    lib = ph.CompiledController(gen)
    status, u = lib.step("c", lib.init("c"), [0.5], [], 0.1)
    assert status == 0
    assert u == [pytest.approx(2.0**69, rel=1e-15), pytest.approx(float(law[1].subs(q, 0.5)), rel=1e-15)]
    lf = ph.CompiledController(gen, real="float")  # 2**200 is no float: HUGE_VALF, the float overflow
    assert lf.step("c", lf.init("c"), [0.5], [], 0.1)[0] == STATUS_CODES["NOT_FINITE"]
    with pytest.raises(ph.ModelError, match=r"the constant 1000000000\d+ does not fit a C double"):
        ph.generate_controller_c(
            ph.Controller("c", (q,), law=sp.Matrix([sp.Integer(10) ** 400 * q])), tmp_path, {}
        )


@pytest.mark.parametrize("method", [ph.ImplicitEuler(), ph.DiscreteGradient(), ph.ExactLinear()])
def test_a_piecewise_linear_rate_is_not_affine(method):
    """Piecewise((-x, x > 0), (-2 x, True)) + q has a zero second derivative in x: it was taken
    for affine with A = A(x_k), and 'exact (zero-order hold)' generated for it."""
    q, x = sp.symbols("q x_c", real=True)
    rate = sp.Piecewise((-x, x > 0), (-2 * x, True)) + q
    c = ph.Controller("c", (q,), states=(x,), law=sp.Matrix([x]), dynamics={x: rate})
    with pytest.raises(ph.ModelError, match=r"rates of \['x_c'\] are not affine"):
        discrete_update(c, method, sp.Symbol("dt", positive=True))
    # an affine rate with a piecewise input is fine
    ok = ph.Controller("c", (q,), states=(x,), law=sp.Matrix([x]), dynamics={x: -x + sp.Abs(q)})
    assert discrete_update(ok, method, sp.Symbol("dt", positive=True)).free_symbols >= {x, q}


# ---------------------------------------------------------------------------
# the nonholonomic reduction


def _planar_body(with_param=()):
    """A free planar body (x, y, theta), M = diag(m, m, I), no potential, no ports."""
    from phsym.mechanics import reduce_nonholonomic

    q = sp.symbols("x y theta", real=True)
    p = sp.symbols("p_x p_y p_theta", real=True)
    m, inertia = sp.symbols("m I", positive=True)
    H = (p[0] ** 2 + p[1] ** 2) / (2 * m) + p[2] ** 2 / (2 * inertia)
    J = sp.BlockMatrix([[sp.zeros(3), sp.eye(3)], [-sp.eye(3), sp.zeros(3)]]).as_explicit()
    body = ph.PHSystem("body", q + p, H, J, params=(m, inertia, *with_param))
    return (lambda A, pr: reduce_nonholonomic(body, q, p, A, pr)), q, p, (m, inertia)


@pytest.mark.parametrize(
    "make_A, n_red, message",
    [
        # sympy's NonInvertibleMatrixError from (A^T M^-1 A)^-1
        (lambda q: sp.Matrix([[1, 2], [-sp.cos(q[2]), -2 * sp.cos(q[2])], [0, 0]]), 2,
         r"constraint A: 2 columns of rank 1: the constraints are dependent"),
        (lambda q: sp.zeros(3, 1), 3, r"constraint A: 1 columns of rank 0"),
        # a ShapeError from the empty kernel
        (lambda q: sp.eye(3), 0, r"constraint A: rank 3 = the number of coordinates: no admissible velocity"),
        # accepted: a complex S and J (i sin(theta) xdot = cos(theta) ydot is two real constraints)
        (lambda q: sp.Matrix([sp.I * sp.sin(q[2]), -sp.cos(q[2]), 0]), 2,
         r"constraint A\[0,0\] = I\*sin\(theta\) is not real"),
        # the reduced PHSystem's 'hamiltonian: symbols p_x are free'
        (lambda q: sp.Matrix([sp.Symbol("p_x", real=True), -sp.cos(q[2]), 0]), 2,
         r"constraint A uses p_x: it may depend on the configuration and the system's parameters only"),
    ],
)  # fmt: skip
def test_degenerate_constraints_are_named(make_A, n_red, message):
    reduce, q, _, _ = _planar_body()
    with pytest.raises(ph.ModelError, match=message):
        reduce(make_A(q), sp.symbols(f"r0:{n_red}", real=True))


def test_kernel_basis_pivots_on_a_constant_entry():
    """A^T = (x, y, 1) (never zero): the basis (-y, x, 0), (-1, 0, x) built on the pivot x has
    rank 1 at x = 0, and the reduced Hamiltonian had 1/x**2 where the constrained body is
    regular (kinetic energy p^T M^-1 p / 2 finite on the constraint manifold)."""
    reduce, q, _, (m, inertia) = _planar_body()
    x, y, _ = q
    red = reduce(sp.Matrix([x, y, 1]), sp.symbols("r1 r2", real=True))
    assert red.S == sp.Matrix([[1, 0], [0, 1], [-x, -y]])
    assert sp.Matrix(red.S).subs(x, 0).rank() == 2
    H = red.system.hamiltonian
    assert sp.simplify(H.subs(x, 0) - sp.limit(H, x, 0)) == 0 and H.subs(x, 0).is_finite is not False
    # and the unicycle basis is unchanged (no constant nonzero entry to move)
    from phsym.mechanics import kernel_basis

    th = q[2]
    assert kernel_basis(sp.Matrix([[sp.sin(th), -sp.cos(th), 0]])) == sp.Matrix(
        [[sp.cos(th), 0], [sp.sin(th), 0], [0, 1]]
    )


def test_a_law_without_c99_form_is_refused_naming_the_controller(tmp_path):
    # review 18's leftover: sympy's PrintMethodNotImplementedError (LambertW, Integral) reached the
    # user without the controller or the output it was printing
    q = sp.Symbol("q", real=True)
    c = ph.Controller("lw", (q,), law=sp.Matrix([sp.LambertW(q) + 1, q]))
    with pytest.raises(
        ph.ExportError, match=r"controller 'lw': out->u\[0\] = LambertW\(q\) \+ 1 has no C99 form"
    ):
        ph.generate_controller_c(c, tmp_path, {}, prefix="lw")
