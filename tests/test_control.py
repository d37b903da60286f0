"""python-control export: names, interconnection, linearisation, simulation."""

from __future__ import annotations

import numpy as np
import pytest
import sympy as sp

import phsym as ph
from phsym.models.components import mass_spring_damper, spring

ct = pytest.importorskip("control")

MSD = {"m": 2.0, "k": 3.0, "c": 0.4}


def _jacobians(system: ph.PHSystem, x0, u0, values):
    """A = df/dx, B = df/du, C = dy/dx at (x0, u0), from the symbolic expressions."""
    sub = dict(zip(system.states, x0, strict=True)) | dict(zip(system.inputs, u0, strict=True))
    sub |= {s: values[s.name] for s in system.params}
    f = system.dynamics
    y = sp.Matrix.vstack(*[system.output(p) for p in system.ports])
    num = lambda M: np.array(M.subs(sub).evalf(), dtype=float)  # noqa: E731
    return (
        num(f.jacobian(system.states)),
        num(f.jacobian(system.inputs)),
        num(y.jacobian(system.states)),
    )


def test_names_and_params():
    sys = ph.to_control(mass_spring_damper(), MSD)
    assert isinstance(sys, ct.NonlinearIOSystem)
    assert sys.state_labels == ["q", "p"]
    assert sys.input_labels == ["u_force"]
    assert sys.output_labels == ["y_force"]
    assert sys.name == "mass_spring_damper"
    assert sys.params == MSD


def test_missing_params_are_named():
    with pytest.raises(ph.ExportError, match=r"no value for \['k', 'c'\]"):
        ph.to_control(mass_spring_damper(), {"m": 1.0})


def test_assumption_violations_are_named():
    with pytest.raises(ph.ExportError, match=r"m = -1.0 violates its assumption positive"):
        ph.to_control(mass_spring_damper(), {**MSD, "m": -1.0})


def test_not_a_system():
    with pytest.raises(ph.PHSymTypeError, match="expected a PHSystem, found str"):
        ph.to_control("msd", MSD)  # type: ignore[arg-type]


def test_linearize_matches_the_symbolic_jacobian():
    msd = mass_spring_damper()
    x0, u0 = [0.3, -0.7], [0.25]
    lin = ph.to_control(msd, MSD).linearize(x0, u0)
    A, B, C = _jacobians(msd, x0, u0, MSD)
    np.testing.assert_allclose(lin.A, A, atol=1e-6)
    np.testing.assert_allclose(lin.B, B, atol=1e-6)
    np.testing.assert_allclose(lin.C, C, atol=1e-6)
    np.testing.assert_allclose(lin.D, 0, atol=1e-6)


def test_linearize_nonlinear_multi_port_system():
    # a pendulum-like nonlinear H and a state-dependent input map, two ports
    q, p = sp.symbols("q p", real=True)
    m, k = sp.symbols("m k", positive=True)
    sys = ph.PHSystem(
        "nl",
        (q, p),
        p**2 / (2 * m) + k * (1 - sp.cos(q)),
        [[0, 1], [-1, 0]],
        R=[[0, 0], [0, q**2]],
        ports={"a": [[0], [1]], "b": [[sp.sin(q), 0], [0, 1]]},
        params=(m, k),
    )
    vals = {"m": 1.5, "k": 2.0}
    csys = ph.to_control(sys, vals)
    assert csys.output_labels == ["y_a", "y_b_0", "y_b_1"]
    x0, u0 = [0.4, 0.3], [0.1, -0.2, 0.3]
    lin = csys.linearize(x0, u0)  # forward differences with step 1e-6: error O(1e-6 * f'')
    A, B, C = _jacobians(sys, x0, u0, vals)
    np.testing.assert_allclose(lin.A, A, atol=1e-5)
    np.testing.assert_allclose(lin.B, B, atol=1e-5)
    np.testing.assert_allclose(lin.C, C, atol=1e-5)


def test_interconnect_matches_ph_interconnect():
    """control.interconnect of a mass and a spring (u_m = -y_s, u_s = y_m) is the same
    closed loop as ph.interconnect of the two (a pair is negative feedback); the mass's
    second port stays an external input."""
    p_ = sp.Symbol("p", real=True)
    m, ks = sp.symbols("m ks", positive=True)
    m1 = ph.PHSystem("m1", (p_,), p_**2 / (2 * m), [[0]], ports={"f": [[1]], "ext": [[1]]}, params=(m,))
    s = spring("s", k=ks)
    vals = {"m": 2.0, "ks": 5.0}
    loop = ct.interconnect(
        [ph.to_control(m1, {"m": vals["m"]}), ph.to_control(s, {"ks": vals["ks"]})],
        connections=[["s.u_in", "m1.y_f"], ["m1.u_f", "-s.y_in"]],
        inplist=["m1.u_ext"],
        outlist=["m1.y_ext"],
    )
    closed = ph.interconnect(m1, s, connections=[(m1.port("f"), s.port("in"))], name="loop")
    ref = ph.to_control(closed, vals)
    assert ref.input_labels == ["u_ext"] and ref.output_labels == ["y_m1_ext"]
    x0, u0 = [0.3, -0.2], [0.1]
    la, lb = loop.linearize(x0, u0), ref.linearize(x0, u0)
    for M in "ABCD":
        np.testing.assert_allclose(getattr(la, M), getattr(lb, M), atol=1e-8, err_msg=M)
    t = np.linspace(0, 3, 61)
    opts = {"rtol": 1e-10, "atol": 1e-12}
    a = ct.input_output_response(loop, t, u0[0], x0, solve_ivp_kwargs=opts)
    b = ph.simulate(closed, x0, t, params=vals, inputs=u0)
    np.testing.assert_allclose(a.states.T, b.x, atol=1e-6)
    np.testing.assert_allclose(a.outputs, b.outputs["m1.ext"][:, 0], atol=1e-6)


def test_input_output_response_matches_simulate():
    """Forced, damped mass-spring-damper: python-control (RK45, rtol 1e-10) and ph.simulate
    (CVODES, rtol 1e-8 default) agree to 1e-6 on states and output."""
    msd = mass_spring_damper()
    t = np.linspace(0.0, 5.0, 101)
    x0, u = [1.0, 0.0], 0.5
    a = ct.input_output_response(
        ph.to_control(msd, MSD), t, u, x0, solve_ivp_kwargs={"rtol": 1e-10, "atol": 1e-12}
    )
    b = ph.simulate(msd, x0, t, params=MSD, inputs=[u])
    np.testing.assert_allclose(a.states.T, b.x, atol=1e-6)
    np.testing.assert_allclose(a.outputs, b.outputs["force"][:, 0], atol=1e-6)


def test_call_time_params_override():
    msd = mass_spring_damper()
    t = np.linspace(0.0, 2.0, 21)
    opts = {"rtol": 1e-10, "atol": 1e-12}
    a = ct.input_output_response(
        ph.to_control(msd, MSD), t, 0, [1, 0], params={"c": 2.0}, solve_ivp_kwargs=opts
    )
    b = ph.simulate(msd, [1, 0], t, params={**MSD, "c": 2.0})
    np.testing.assert_allclose(a.states.T, b.x, atol=1e-6)
