"""The CasADi export's input Jacobian ``jac_u = df/du`` and all-ports output ``y(x, u, p)``,
checked against the symbolic Jacobian ``d(dynamics)/d(inputs)`` and the symbolic port outputs
``g_p^T grad H`` (:meth:`phsym.PHSystem.output`) at seeded random points."""

from __future__ import annotations

import numpy as np
import pytest
import sympy as sp

import phsym as ph
from phsym.control import output_names
from phsym.models.components import dc_motor, mass_spring_damper
from phsym.models.paper import rigid_body_robot


def _multiport() -> ph.PHSystem:
    """A two-port system whose input maps depend on the state (so df/du depends on x) and whose
    port names need the label cleaning (a dot, a two-dimensional port)."""
    x1, x2, x3 = sp.symbols("x1 x2 x3", real=True)
    a, r = sp.symbols("a r", positive=True)
    return ph.PHSystem(
        name="multi",
        states=(x1, x2, x3),
        hamiltonian=a * x1**2 / 2 + sp.log(sp.cosh(x2)) + x3**4 / 4,
        J=[[0, x3, 0], [-x3, 0, 1], [0, -1, 0]],
        R=[[r, 0, 0], [0, 0, 0], [0, 0, r * x1**2]],
        ports={"in.a": [[sp.cos(x3)], [0], [1]], "b": [[1, 0], [0, x1], [0, 0]]},
        params=(a, r),
    )


SYSTEMS = {
    "mass_spring_damper": mass_spring_damper,
    "dc_motor": dc_motor,
    "rigid_body_robot": rigid_body_robot,
    "multiport": _multiport,
}


def _point(system, rng):
    x = rng.normal(size=system.n)
    u = rng.normal(size=len(system.inputs))
    p = rng.uniform(0.5, 2.0, size=len(system.params))  # every parameter here is positive
    subs = dict(zip(system.states, x, strict=True))
    subs.update(zip(system.inputs, u, strict=True))
    subs.update(zip(system.params, p, strict=True))
    return x, u, p, subs


@pytest.mark.parametrize("name", sorted(SYSTEMS))
def test_jac_u_and_y_match_the_symbolic_ones(name):
    system = SYSTEMS[name]()
    model = ph.to_casadi(system)
    jac_sym = system.dynamics.jacobian(sp.Matrix(system.inputs))  # n x m
    y_sym = sp.Matrix.vstack(*[system.output(pt) for pt in system.ports])
    rng = np.random.default_rng(16)
    for _ in range(5):
        x, u, p, subs = _point(system, rng)
        jac_ref = np.array(jac_sym.evalf(30, subs=subs).tolist(), dtype=float)
        y_ref = np.array(y_sym.evalf(30, subs=subs).tolist(), dtype=float).ravel()
        jac = np.array(model.jac_u(x, u, p).full())
        y = np.array(model.y(x, u, p).full()).ravel()
        assert jac.shape == (system.n, len(system.inputs))
        np.testing.assert_allclose(jac, jac_ref, rtol=1e-12, atol=1e-12)
        np.testing.assert_allclose(y, y_ref, rtol=1e-12, atol=1e-12)
        # the stacked y is the per-port outputs one after the other
        per_port = np.concatenate([np.array(model.outputs[k](x, p).full()).ravel() for k in system.ports])
        np.testing.assert_array_equal(y, per_port)


def test_jac_u_is_the_derivative_of_f_by_finite_differences():
    system = _multiport()
    model = ph.to_casadi(system)
    rng = np.random.default_rng(3)
    x, u, p, _ = _point(system, rng)
    h = 1e-6
    fd = np.column_stack(
        [
            (np.array(model.f(x, u + h * e, p).full()) - np.array(model.f(x, u - h * e, p).full())).ravel()
            / (2 * h)
            for e in np.eye(len(u))
        ]
    )
    np.testing.assert_allclose(np.array(model.jac_u(x, u, p).full()), fd, rtol=1e-7, atol=1e-8)


def test_y_does_not_depend_on_u():
    """pH port outputs have no feed-through: dy/du = 0."""
    system = _multiport()
    model = ph.to_casadi(system)
    x, u, p, _ = _point(system, np.random.default_rng(5))
    y0 = np.array(model.y(x, u, p).full())
    y1 = np.array(model.y(x, 10 * u + 1, p).full())
    np.testing.assert_array_equal(y0, y1)


def test_names_and_labels():
    system = _multiport()
    model = ph.to_casadi(system, prefix="mp")
    assert model.jac_u.name() == "mp_jac_u" and model.y.name() == "mp_y"
    assert model.jac_u.name_in() == ["x", "u", "p"] and model.jac_u.name_out() == ["jac"]
    assert model.y.name_in() == ["x", "u", "p"] and model.y.name_out() == ["y"]
    assert model.output_labels == ("y_in_a", "y_b_0", "y_b_1")
    assert model.y.size1_out(0) == len(model.output_labels) == 3
    # the same names as the python-control outputs
    assert list(model.output_labels) == output_names(system)
    # the existing functions keep their names
    assert model.f.name() == "mp_f" and model.jac_f.name() == "mp_jac_f"
    assert sorted(model.outputs) == ["b", "in.a"]


def test_vector_field_has_empty_inputs_and_outputs():
    x, v = sp.symbols("x v", real=True)
    c = sp.Symbol("c", positive=True)
    vf = ph.VectorField("osc", (x, v), [v, -x - c * v], hamiltonian=(x**2 + v**2) / 2, params=(c,))
    model = ph.to_casadi(vf)
    assert model.output_labels == ()
    assert model.jac_u.size_out(0) == (2, 0)
    assert model.y.size_out(0) == (0, 1)
    assert model.y.name_in() == ["x", "u", "p"]
