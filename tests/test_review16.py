"""Regression tests of review 16 (the export and simulation paths of single systems and of the
deployed controller)."""

import numpy as np
import pytest
import sympy as sp

import phsym as ph


def _generator():
    """A controller without measurements: a reference decaying from x0p (a parameter)."""
    xa = sp.Symbol("xa", real=True)
    a, x0p = sp.symbols("a x0p", positive=True)
    law, dyn = sp.Matrix([xa]), {xa: -a * xa}
    c = ph.Controller("gen", (), states=(xa,), law=law, dynamics=dyn, params=(a, x0p), initial={xa: x0p})
    return c, {a: 1.0, x0p: 2.0}


@pytest.mark.parametrize("method", [ph.ImplicitEuler(), ph.DiscreteGradient(), ph.ExactLinear()])
def test_controller_without_measurements_starts_at_its_initial_value(tmp_path, method):
    """The generated step of a controller without measurements set ``started`` but never the
    declared initial values: the state began at 0 (u = 0 at the first step), not at x0p = 2."""
    c, vals = _generator()
    lib = ph.CompiledController(ph.generate_controller_c(c, tmp_path, vals, prefix="tg", method=method))
    s = lib.init("gen")
    status, u = lib.step("gen", s, [], [], 0.1)
    assert status == 0 and u == [pytest.approx(2.0, abs=1e-15)]
    status, u = lib.step("gen", s, [], [], 0.1)  # then it decays from 2, not from 0 (set once)
    assert status == 0 and 1.7 < u[0] < 2.0


def test_compiled_controller_step_refuses_wrong_lengths(tmp_path):
    """CompiledController.step filled missing measurements (and slots) with zeros: a robot
    given two of its three own measurements, or one of its two neighbour slots, ran."""
    q, r1, r2, xs = sp.symbols("q r1 r2 xs", real=True)
    k = sp.Symbol("k", positive=True)
    law, dyn = sp.Matrix([xs + r1 - r2]), {xs: -k * xs + q}
    c = ph.Controller("two", (q,), ((r1,), (r2,)), (xs,), law=law, dynamics=dyn, params=(k,))
    lib = ph.CompiledController(ph.generate_controller_c(c, tmp_path, {k: 1.0}, prefix="tw"))
    s = lib.init("two")
    for own, nb, what in (
        ([], [[1.0], [2.0]], "own: expected 1 measurements, found 0"),
        ([1.0, 2.0], [[1.0], [2.0]], "own: expected 1 measurements, found 2"),
        ([1.0], [[1.0]], "controller 'two' has 2 neighbour slots, found 1"),
        ([1.0], [[1.0], []], r"neighbours\[1\]: expected 1 measurements, found 0"),
    ):
        with pytest.raises(ph.ModelError, match=what):
            lib.step("two", s, own, nb, 0.1)
    assert s.started == 0  # nothing ran
    assert lib.step("two", s, [1.0], [[3.0], [2.0]], 0.1) == (0, [pytest.approx(1.0)])


def _msd():
    from phsym.models.components import mass_spring_damper

    return mass_spring_damper()


def test_params_given_twice_with_different_values_is_refused():
    """A parameter given by its symbol and by its name ({"m": 1.0, m: 5.0}) ran with whichever
    came last; with different values it is now refused, naming both keys (the same value twice
    is harmless and accepted)."""
    msd = _msd()
    m = msd.params[0]
    vals = {"m": 1.0, "k": 1.0, "c": 0.1}
    with pytest.raises(ph.ExportError, match=r"m is given 2 times with different values \('m': 1.0, m: 5"):
        ph.simulate(msd, [1.0, 0.0], [0.0, 1.0], params={**vals, m: 5.0})
    with pytest.raises(ph.ExportError, match="m is given 2 times"):
        ph.to_control(msd, {**vals, m: 5.0})
    a = ph.simulate(msd, [1.0, 0.0], [0.0, 1.0], params={**vals, m: 1})
    b = ph.simulate(msd, [1.0, 0.0], [0.0, 1.0], params=vals)
    assert (a.x == b.x).all()


@pytest.mark.parametrize("integrator", ["cvodes", "c_rk4"])
def test_input_table_is_not_flattened_into_one_vector(integrator):
    """A constant input (or a callable's value) of shape (2, 3) was flattened into the six
    inputs of a six-input system and simulated; a vector, a column or a row still is one."""
    q = sp.symbols("q0:6", real=True)
    six = ph.PHSystem("six", q, sum(v**2 for v in q) / 2, sp.zeros(6), ports={"u": sp.eye(6)})
    t = np.linspace(0.0, 0.1, 3)
    table = np.arange(6.0).reshape(2, 3)
    with pytest.raises(ph.InputError, match=r"6 values .*found an array of shape \(2, 3\), not a vector"):
        ph.simulate(six, np.zeros(6), t, inputs=table, integrator=integrator)
    with pytest.raises(ph.InputError, match=r"u\(0\) is an array of shape \(2, 3\), not a vector"):
        ph.simulate(six, np.zeros(6), t, inputs=lambda s: table, integrator=integrator)
    ref = ph.simulate(six, np.zeros(6), t, inputs=np.arange(6.0), integrator=integrator)
    for ok in (np.arange(6.0).reshape(6, 1), np.arange(6.0).reshape(1, 6)):
        assert (ph.simulate(six, np.zeros(6), t, inputs=ok, integrator=integrator).x == ref.x).all()


def test_to_control_parameter_override_is_held_to_the_assumptions():
    """to_control checked the parameters it was given, but python-control's per-call override
    (input_output_response(..., params={"c": -1.0})) ran a damper declared positive at -1, a
    negative damper the proofs exclude; now it raises naming c, and a valid override runs."""
    ct = pytest.importorskip("control")
    msd = _msd()
    plant = ph.to_control(msd, {"m": 1.0, "k": 1.0, "c": 0.1})
    t = np.linspace(0.0, 1.0, 11)
    with pytest.raises(ph.ExportError, match=r"c = -1.0 violates its assumption positive"):
        ct.input_output_response(plant, t, 0, [1.0, 0.0], params={"c": -1.0})
    kw = {"solve_ivp_kwargs": {"rtol": 1e-10, "atol": 1e-12}}
    resp = ct.input_output_response(plant, t, 0, [1.0, 0.0], params={"c": 1.0}, **kw)
    same = ph.simulate(msd, [1.0, 0.0], t, params={"m": 1.0, "k": 1.0, "c": 1.0})
    assert np.abs(resp.states.T - same.x).max() < 1e-6


def test_discrete_gradient_balance_is_exact_up_to_the_newton_residual():
    """The README said the discrete gradient's energy balance is "exact to round-off"; on a
    quartic oscillator with H = 2500 at dt = 0.05 a step's imbalance reaches 4e-9 (1.6e-12 of H),
    and it is exactly -dgH . r for the Newton residual r of that step (recomputed here at 50
    digits from the logged states): the balance holds up to the Newton tolerance, as the docs
    now say. (A documentation fix: this passes on the parent commit too.)"""
    mp = pytest.importorskip("mpmath")
    q, p = sp.symbols("q p", real=True)
    s = ph.PHSystem("duf4", (q, p), q**4 / 4 + p**2 / 2, J=[[0, 1], [-1, 0]], ports={"f": [[0], [1]]})
    dt, u = 0.05, 0.3
    dg_ = ph.CFixedStep("discrete_gradient", dt)
    r = ph.simulate(s, [10.0, 0.0], np.arange(101) * dt, inputs=[u], integrator=dg_)
    log = r.energy_log
    bal = log[:, 1] - log[:, 0] + log[:, 2] - log[:, 3]
    k = int(np.argmax(np.abs(bal)))
    assert 1e-9 < abs(bal[k]) < 1e-8 and abs(bal[k]) / r.H[0] < 1e-11
    with mp.workdps(50):
        x0, x1 = ([mp.mpf(float(v)) for v in r.x[j]] for j in (k, k + 1))

        def H(x):
            return x[0] ** 4 / 4 + x[1] ** 2 / 2

        d = [b - a for a, b in zip(x0, x1, strict=True)]
        g = [((x0[0] + x1[0]) / 2) ** 3, (x0[1] + x1[1]) / 2]  # grad H at the midpoint
        corr = (H(x1) - H(x0) - g[0] * d[0] - g[1] * d[1]) / (d[0] ** 2 + d[1] ** 2)
        dg = [g[i] + corr * d[i] for i in range(2)]  # Gonzalez: H(x1) - H(x0) = dg . d exactly
        res = [x0[0] + dt * dg[1] - x1[0], x0[1] + dt * (-dg[0] + u) - x1[1]]
        assert abs(float(dg[0] * res[0] + dg[1] * res[1]) + bal[k]) < 1e-3 * abs(bal[k])


@pytest.mark.parametrize("real", ["double", "float"])
@pytest.mark.parametrize(("rate", "dt"), [(1e-3, 1e-4), (1e-6, 1e-3), (1e-9, 1e-3), (1.0, 1e-3)])
def test_exact_linear_update_of_a_slow_state_keeps_its_input(tmp_path, real, rate, dt):
    """ExactLinear printed A^{-1}(e^{a dt} - 1) b as (q/a) e^{a dt} - q/a: for a slow leak
    (x' = -a x + q, a = 1e-6, dt = 1e-3) the float build's one step from 0 gave x = 0 instead of
    (1 - e^{-a dt}) / a = 1e-3 (the whole input lost), 22 % off at a = 1e-3, dt = 1e-4, and the
    double build 7e-5 off at a = 1e-9; with expm1 it is right to the real type's precision."""
    q, xs = sp.symbols("q xs", real=True)
    a = sp.Symbol("a", positive=True)
    law, dyn = sp.Matrix([xs]), {xs: -a * xs + q}
    c = ph.Controller("leak", (q,), states=(xs,), law=law, dynamics=dyn, params=(a,))
    gen = ph.generate_controller_c(c, tmp_path, {a: rate}, prefix="lk", method=ph.ExactLinear())
    lib = ph.CompiledController(gen, real=real)
    s = lib.init("leak")
    x = 0.0  # the state starts at 0; then 20 steps with q = 1 and a decaying state
    tol = 1e-14 if real == "double" else 1e-6
    for _ in range(20):
        assert lib.step("leak", s, [1.0], [], dt)[0] == 0
        x = np.exp(-rate * dt) * x - np.expm1(-rate * dt) / rate
        assert lib.state_values("leak", s)[0] == pytest.approx(x, rel=tol)


def test_failed_first_controller_step_leaves_the_state_unstarted(tmp_path):
    """The README: "on any error the state is kept". A first step whose output is not finite
    (law sqrt(q) at q = -1) had already written the initial values (xs = 3 q = -3) and set
    ``started``: the next, good sample (q = 4) ran from xs = -3 (u = -1) instead of starting
    afresh from its own measurement (u = sqrt(4) + 3 * 4 = 14)."""
    q, xs = sp.symbols("q xs", real=True)
    a = sp.Symbol("a", positive=True)
    law, dyn = sp.Matrix([sp.sqrt(q) + xs]), {xs: -a * xs + q}
    c = ph.Controller("sq", (q,), states=(xs,), law=law, dynamics=dyn, params=(a,), initial={xs: 3 * q})
    for real in ("double", "float"):
        gen = ph.generate_controller_c(c, tmp_path / real, {a: 1.0}, prefix="sq")
        lib = ph.CompiledController(gen, real=real)
        s = lib.init("sq")
        status, _ = lib.step("sq", s, [-1.0], [], 0.1)
        assert status == ph.controller.STATUS_CODES["NOT_FINITE"]
        assert s.started == 0 and lib.state_values("sq", s) == [0.0]
        assert lib.step("sq", s, [4.0], [], 0.1) == (0, [pytest.approx(14.0)])


def test_a_measurement_named_before_is_a_plain_measurement(tmp_path):
    """The state is written only when a step succeeds (review 15's fix of the failed first
    step), so the step keeps no saved copy of it (review 16's fix of the same bug kept one in a
    local ``before``, which a measurement of that name would have shadowed)."""
    before, xs = sp.symbols("before xs", real=True)
    c = ph.Controller("b", (before,), states=(xs,), law=sp.Matrix([xs + before]), dynamics={xs: before})
    lib = ph.CompiledController(ph.generate_controller_c(c, tmp_path, {}, prefix="b"))
    s = lib.init("b")
    assert lib.step("b", s, [2.0], [], 0.5) == (0, [pytest.approx(2.0)])


@pytest.mark.parametrize("integrator", ["cvodes", "idas"])
def test_input_switch_near_an_output_time_at_a_large_time_axis(integrator):
    """A sample time within SNAP = 1e-12 of the times' scale was moved onto the nearest output
    time: on an epoch-like axis (t ~ 1e9 s) that is 1 ms, so a force switched on at 1e9 + 0.5005
    acted from 1e9 + 0.5 (p(1) 0.46764 instead of 0.46722, 9e-4 off). Now the snap is at most
    1e-6 of the output spacing (and at least 64 ulps of the scale): the run matches the same run
    at t0 = 0 to the time resolution of doubles at 1e9 (1.2e-7 s)."""
    msd, vals = _msd(), {"m": 1, "k": 1, "c": 0.1}
    runs = []
    for t0 in (0.0, 1e9):
        t = t0 + np.linspace(0.0, 1.0, 101)
        push = ph.Samples(t0 + np.array([0.0, 0.5005, 1.0]), [0.0, 1.0, 1.0])
        strategy = ph.integrator(integrator, rtol=1e-12, atol=1e-14)
        runs.append(ph.simulate(msd, [0.0, 0.0], t, params=vals, inputs=push, integrator=strategy).x)
    assert np.abs(runs[1] - runs[0]).max() < 1e-6
    # round-off is still snapped: 1.2000000000000002 (np.linspace) is the output time 1.2
    t = np.linspace(0.0, 2.0, 21)
    step = ph.Samples([0.0, 1.2, 2.0], [0.0, 1.0, 1.0])
    r = ph.simulate(msd, [0.0, 0.0], t, params=vals, inputs=step, integrator=integrator)
    assert r.stats["segments"] == 20


@pytest.mark.parametrize("integrator", ["cvodes", "idas"])
def test_held_run_of_unequal_segments_at_a_large_time_axis(integrator):
    """Zero-order-hold segments of one value were integrated as one run with equally spaced
    outputs when their lengths agreed to 1e-12 of the times: at t ~ 1e9 s that is 1 ms, so the
    output times 1e9 + [0, 0.01, 0.0195, 0.03, 0.04] (segments 10, 9.5, 10.5, 10 ms) were
    reported at 1e9 + [0, 0.01, 0.02, 0.03, 0.04]: the state 1e-3 off. The same run
    at t0 = 0 is the reference (to the resolution of doubles at 1e9)."""
    msd, vals = _msd(), {"m": 1, "k": 1, "c": 0.1}
    runs = []
    for t0 in (0.0, 1e9):
        t = t0 + np.array([0.0, 0.01, 0.0195, 0.03, 0.04])
        force = ph.Samples(t0 + np.array([0.0, 0.04]), [1.0, 1.0])
        strategy = ph.integrator(integrator, rtol=1e-12, atol=1e-14)
        runs.append(ph.simulate(msd, [1.0, 2.0], t, params=vals, inputs=force, integrator=strategy).x)
    assert np.abs(runs[1] - runs[0]).max() < 1e-6


@pytest.mark.parametrize("t0", [1e6, 1e9])
def test_fixed_step_c_takes_a_linspace_grid_far_from_zero(t0):
    """The C fixed-step integrators compared output spacings to 1e-9 of the spacing only: the
    grid t0 + np.linspace(0, 1, 101) from t0 = 1e6 (spacings off by 1e-10 s, round-off) was
    refused as "not uniformly spaced", and a held input's breakpoints as "not on the dt grid".
    Now the times' own round-off (16 ulps) is allowed: the run is the one from t0 = 0, and a
    grid that is not uniform is still refused."""
    msd, vals = _msd(), {"m": 1, "k": 1, "c": 0.1}
    rk4 = ph.CFixedStep("rk4", 1e-3)
    for inputs in (None, "held"):
        runs = []
        for start in (0.0, t0):
            u = None if inputs is None else ph.Samples(start + np.array([0.0, 0.5, 1.0]), [0.0, 1.0, 1.0])
            t = start + np.linspace(0.0, 1.0, 101)
            runs.append(ph.simulate(msd, [1.0, 0.0], t, params=vals, inputs=u, integrator=rk4).x)
        assert (runs[0] == runs[1]).all()
    with pytest.raises(ph.IntegratorError, match="uniformly spaced"):
        ph.simulate(msd, [1.0, 0.0], t0 + np.array([0.0, 0.01, 0.021]), params=vals, integrator=rk4)


@pytest.mark.parametrize(
    ("x0", "message"),
    [
        ({"q": 1.0}, r"x0: unknown \[\], missing \['p'\]"),
        (["a", 0.0], r"x0: expected numbers \(q, p\), found \['a', 0.0\]"),
        ([[1.0, 2.0], [3.0, 4.0]], r"x0: expected 2 values \(q, p\), found 4"),
        ([float("nan"), 0.0], r"x0: values of \['q'\] are not finite"),
    ],
)
def test_generate_c_names_a_bad_x0(tmp_path, x0, message):
    """generate_c turned x0 into floats one entry at a time: a mapping state -> value raised
    "TypeError: Cannot convert expression to float" (it iterated the symbols), a string entry a
    bare ValueError, a nested list a TypeError, none naming x0. It now reads x0 (and inputs) as
    export_fmu does: a sequence or a mapping, the errors naming the argument and the states."""
    with pytest.raises(ph.ExportError, match=message):
        ph.generate_c(_msd(), tmp_path, params={"m": 1, "k": 1, "c": 0.1}, x0=x0)
    q, p = _msd().states
    gen = ph.generate_c(_msd(), tmp_path, params={"m": 1, "k": 1, "c": 0.1}, x0={p: 0.5, q: 2.0})
    assert "X0[2] = {2.0, 0.5};" in gen.main.read_text()


@pytest.mark.parametrize("integrator", ["cvodes", "c_rk4", "c_discrete_gradient"])
def test_one_sided_spring_with_max_is_exported(integrator):
    """Max and Min are supported by the export, but the gradient of H = Max(q, 0)^2 / 2 is
    Heaviside(q) Max(0, q), and Heaviside was not: a one-sided spring could not be simulated
    ("sympy function 'Heaviside' ... is not supported"). Now Heaviside(x, H0) is exported (H0 at
    x = 0, 1/2 by default, as sympy). The mass flies freely from q = -0.5 at p = 1, meets the
    spring at t = 0.5 and then moves as sin(t - 0.5)."""
    q, p = sp.symbols("q p", real=True)
    s = ph.PHSystem("one_sided", (q, p), sp.Max(q, 0) ** 2 / 2 + p**2 / 2, J=[[0, 1], [-1, 0]])
    strategy = ph.integrator(integrator, **({"rtol": 1e-10, "atol": 1e-12} if integrator == "cvodes" else {}))
    r = ph.simulate(s, [-0.5, 1.0], [0.0, 0.25, 0.5, 0.75, 1.0, 1.25, 1.5, 1.75, 2.0], integrator=strategy)
    assert np.abs(r.x[1] - [-0.25, 1.0]).max() < 1e-6
    assert np.abs(r.x[-1] - [np.sin(1.5), np.cos(1.5)]).max() < 1e-5
    f = ph.to_casadi(ph.PHSystem("h", (q, p), sp.Min(q, 1) ** 2 / 2 + p**2 / 2, J=[[0, 1], [-1, 0]])).grad_H
    assert [float(f([v, 0.0], [])[0]) for v in (0.5, 1.0, 2.0)] == [0.5, 0.5, 0.0]  # Heaviside(0) = 1/2


def test_c_rk4_and_implicit_do_not_log_energy_per_step(monkeypatch):
    """CFixedStep asked the C for the per-step energy log with every method: for rk4 and the
    SDIRK the log is NaN in its last two columns and is dropped, yet it cost two H evaluations
    per step (about 20 % of an RK4 run of the mass-spring-damper) and 32 bytes per step (320 MB
    for 1e7 steps). Only the discrete gradient asks for it now; its log is unchanged."""
    from phsym.codegen import CIntegrator

    asked = []
    original = CIntegrator.simulate

    def spy(self, method, *args, energy=False):
        asked.append((method, energy))
        return original(self, method, *args, energy=energy)

    monkeypatch.setattr(CIntegrator, "simulate", spy)
    msd, vals = _msd(), {"m": 1, "k": 1, "c": 0.1}
    t = np.linspace(0.0, 1.0, 11)
    push = ph.Samples([0.0, 0.5, 1.0], [0.0, 1.0, 1.0])
    for method in ("rk4", "implicit", "discrete_gradient"):
        for inputs in (None, push):
            r = ph.simulate(
                msd, [1.0, 0.0], t, params=vals, inputs=inputs, integrator=ph.CFixedStep(method, 1e-2)
            )
            assert (r.energy_log is not None) == (method == "discrete_gradient")
            if r.energy_log is not None:
                assert r.energy_log.shape == (100, 4)
    assert {m: e for m, e in asked} == {"rk4": False, "implicit": False, "discrete_gradient": True}


def test_fmu_refuses_a_step_that_does_not_start_where_the_last_ended(tmp_path, fmpy_callbacks):
    """fmi2DoStep ignored currentCommunicationPoint: an importer repeating the step 0 -> 0.1
    (a rejected step, without fmi2SetFMUstate, which this FMU does not offer) got q = cos(0.2)
    while the FMU's time said 0.1. Such a step is now an fmi2Error naming both times; steps
    that do follow on are unchanged."""
    fmpy = pytest.importorskip("fmpy")
    from fmpy.fmi2 import FMU2Slave

    # own callbacks (conftest.fmpy_callbacks): through FMPy's default ones this test's error
    # message crashed the process whenever test_fmu.py had run before it there
    callbacks, msgs = fmpy_callbacks
    vals = {"m": 1, "k": 1, "c": 0.1}
    fmu = ph.export_fmu(_msd(), tmp_path / "m.fmu", params=vals, x0=[1, 0], method="rk4")
    md = fmpy.read_model_description(str(fmu.path))
    f = FMU2Slave(guid=md.guid, unzipDirectory=fmpy.extract(str(fmu.path)),
                  modelIdentifier=md.coSimulation.modelIdentifier, instanceName="x")  # fmt: skip
    f.instantiate(callbacks=callbacks)
    f.setupExperiment(startTime=0.0)
    f.enterInitializationMode()
    f.exitInitializationMode()
    q = fmu.variable("q").value_reference
    f.doStep(0.0, 0.1)
    after = f.getReal([q])[0]
    with pytest.raises(Exception, match="fmi2DoStep"):
        f.doStep(0.0, 0.1)
    assert any(b"currentCommunicationPoint = 0" in m and b"expected 0.1" in m for m in msgs), msgs
    assert f.getReal([q])[0] == after  # nothing was integrated
    f.doStep(0.1, 0.1)
    ref = ph.simulate(_msd(), [1.0, 0.0], [0.0, 0.1, 0.2], params=vals, integrator=ph.CFixedStep("rk4", 1e-3))
    assert f.getReal([q])[0] == pytest.approx(ref.x[-1, 0], abs=1e-14)
    f.terminate()
    f.freeInstance()


def test_x0_mapping_names_keys_that_are_not_states():
    """An x0 mapping's keys that were not states were ignored (a typo ran silently when the
    right keys were there too); a state given by its name was refused as missing. Now a name
    is a state's name (as for params), and any other key is named."""
    msd, vals, t = _msd(), {"m": 1, "k": 1, "c": 0.1}, [0.0, 1.0]
    q, p = msd.states
    ref = ph.simulate(msd, [1.0, 0.5], t, params=vals).x
    assert (ph.simulate(msd, {"q": 1.0, "p": 0.5}, t, params=vals).x == ref).all()
    assert (ph.simulate(msd, {q: 1.0, "p": 0.5}, t, params=vals).x == ref).all()
    with pytest.raises(ph.ExportError, match=r"x0: 'qq' is not a state of 'mass_spring_damper'"):
        ph.simulate(msd, {q: 1.0, p: 0.5, "qq": 3.0}, t, params=vals)
    with pytest.raises(ph.ExportError, match=r"x0: q is not a state"):  # q without real=True
        ph.simulate(msd, {sp.Symbol("q"): 1.0, p: 0.5}, t, params=vals)
    with pytest.raises(ph.ExportError, match=r"x0: state q is given twice"):
        ph.simulate(msd, {q: 1.0, "q": 2.0, p: 0.5}, t, params=vals)


@pytest.mark.parametrize("method", ["rk4", "implicit", "discrete_gradient"])
def test_c_integrators_take_a_positive_state_and_a_negative_parameter(method):
    """The C integrators built their library through generate_c with the example main's
    defaults, x0 = 0 and every parameter 1.0: a system with a state declared positive (a volume)
    was refused by every C integrator with "x0: V = 0.0 violates its assumption positive",
    whatever x0 the user gave (and a parameter declared negative with "the default value 1.0 of
    the example main"). The defaults are now taken in the declared domains."""
    V, p = sp.Symbol("V", positive=True), sp.Symbol("p", real=True)
    a = sp.Symbol("a", negative=True)
    H = V**2 / 2 - sp.log(V) + p**2 / 2 - a * p**4
    s = ph.PHSystem("tank", (V, p), H, J=[[0, 1], [-1, 0]], ports={"f": [[0], [1]]}, params=(a,))
    t = np.linspace(0.0, 1.0, 11)
    ref = ph.simulate(
        s, [1.5, 0.0], t, params={"a": -0.3}, inputs=[0.2], integrator=ph.Cvodes(rtol=1e-10, atol=1e-12)
    )
    r = ph.simulate(
        s, [1.5, 0.0], t, params={"a": -0.3}, inputs=[0.2], integrator=ph.CFixedStep(method, 1e-3)
    )
    assert np.abs(r.x - ref.x).max() < 1e-6
