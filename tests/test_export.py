"""Export: sympy vs CasADi vs compiled C; integrator orders; energy balance; builds."""

from __future__ import annotations

import shutil
import subprocess

import numpy as np
import pytest
import sympy as sp

import phsym as ph
from phsym.models.components import mass_spring_damper

needs_cc = pytest.mark.skipif(
    shutil.which("gcc") is None and shutil.which("cc") is None, reason="no C compiler on this machine"
)


def nonlinear_system() -> ph.PHSystem:
    """A damped pendulum with a log-cosh spring and a gyrator: trig, log cosh, sqrt, powers."""
    th, p, s = sp.symbols("theta p s", real=True)
    m, k, a, b, c, d, e = sp.symbols("m k a b c d e", positive=True)
    H = p**2 / (2 * m) + k * (1 - sp.cos(th)) + a * sp.log(sp.cosh(s))
    J = [[0, 1, 0], [-1, 0, b * sp.cos(th)], [0, -b * sp.cos(th), 0]]
    R = [[0, 0, 0], [0, c + d * sp.sin(th) ** 2, 0], [0, 0, e * sp.sqrt(1 + s**2)]]
    return ph.PHSystem(
        "pendulum", (th, p, s), H, J, R, ports={"torque": [[0], [1], [0]]}, params=(m, k, a, b, c, d, e)
    )


PARAMS = [0.7, 2.0, 0.5, 1.3, 0.4, 0.2, 0.3]


@pytest.fixture(scope="module")
def cache(tmp_path_factory):
    return tmp_path_factory.mktemp("phsym-cache")


@needs_cc
def test_sympy_casadi_c_agree(cache):
    sys = nonlinear_system()
    model = ph.to_casadi(sys)
    lib = ph.load(sys, cache_dir=cache)
    f_np = sp.lambdify([sys.states, sys.inputs, sys.params], sys.dynamics, "numpy")
    H_np = sp.lambdify([sys.states, sys.params], sys.hamiltonian, "numpy")
    rng = np.random.default_rng(42)
    for _ in range(50):
        x = rng.normal(size=3) * 3
        u = rng.normal(size=1)
        p = np.array(PARAMS) * rng.uniform(0.5, 2.0, size=7)
        ref = np.array(f_np(x, u, p), dtype=float).reshape(-1)
        cas = np.array(model.f(x, u, p)).reshape(-1)
        cc = lib.rhs(x, u, p)
        scale = np.abs(ref).max()
        assert np.abs(cas - ref).max() <= 1e-12 * scale
        assert np.abs(cc - ref).max() <= 1e-12 * scale
        h = float(H_np(x, p))
        assert abs(float(model.H(x, p)) - h) <= 1e-12 * abs(h)
        assert abs(lib.hamiltonian(x, p) - h) <= 1e-12 * abs(h)
        # dH/dt identity: supply - dissipation equals grad H . f
        gH = np.array(model.grad_H(x, p)).reshape(-1)
        assert abs(float(model.dHdt(x, u, p)) - gH @ ref) <= 1e-11 * max(1.0, abs(gH @ ref))


def test_log_cosh_is_stable_for_large_arguments():
    x = sp.Symbol("x", real=True)
    import casadi as ca

    X = ca.SX.sym("x")
    f = ca.Function("f", [X], [ph.sympy_to_casadi(sp.log(sp.cosh(x)), {x: X})])
    for v in (0.0, 1e-8, 0.3, 30.0, 800.0, -1e5):
        exact = float(sp.N(sp.log(sp.cosh(sp.Float(v, 50))), 20))
        assert abs(float(f(v)) - exact) <= 1e-15 * max(1.0, abs(exact))


def test_export_errors():
    x, y = sp.symbols("x y", real=True)
    import casadi as ca

    with pytest.raises(
        ph.ExportError, match=r"sympy function 'besselj' .* is not supported .*supported: Abs"
    ):
        ph.sympy_to_casadi(sp.besselj(0, x), {x: ca.SX.sym("x")})
    with pytest.raises(ph.ExportError, match=r"symbol y is free"):
        ph.sympy_to_casadi(x + y, {x: ca.SX.sym("x")})
    with pytest.raises(ph.ExportError, match=r"Piecewise .* has no otherwise-branch"):
        ph.sympy_to_casadi(sp.Piecewise((x, x > 0)), {x: ca.SX.sym("x")})
    msd = mass_spring_damper()
    with pytest.raises(ph.ExportError, match=r"params: unknown parameters \['mass'\]"):
        ph.simulate(msd, [1, 0], [0, 1], params={"mass": 1, "m": 1, "k": 1, "c": 1})
    with pytest.raises(ph.ExportError, match=r"params: no value for \['c'\]"):
        ph.simulate(msd, [1, 0], [0, 1], params={"m": 1, "k": 1})
    with pytest.raises(ph.ExportError, match=r"params: values of \['k'\] are not finite"):
        ph.simulate(msd, [1, 0], [0, 1], params={"m": 1, "k": float("nan"), "c": 1})
    with pytest.raises(ph.ExportError, match=r"x0: values of \['p'\] are not finite"):
        ph.simulate(msd, [1, float("inf")], [0, 1], params={"m": 1, "k": 1, "c": 1})
    with pytest.raises(ph.ExportError, match=r"x0: expected 2 values, found 3"):
        ph.simulate(msd, [1, 0, 0], [0, 1], params={"m": 1, "k": 1, "c": 1})
    with pytest.raises(ph.IntegratorError, match=r"unknown integrator 'euler'; known: cvodes, idas"):
        ph.simulate(msd, [1, 0], [0, 1], params={"m": 1, "k": 1, "c": 1}, integrator="euler")
    with pytest.raises(ph.IntegratorError, match=r"t: expected finite, strictly increasing times"):
        ph.simulate(msd, [1, 0], [0, 1, 1], params={"m": 1, "k": 1, "c": 1})


def test_piecewise_and_minmax_translate():
    x = sp.Symbol("x", real=True)
    import casadi as ca

    X = ca.SX.sym("x")
    e = sp.Piecewise((x**2, x > 1), (-x, sp.And(x <= 1, x > -1)), (sp.Max(x, -3), True))
    f = ca.Function("f", [X], [ph.sympy_to_casadi(e, {x: X})])
    for v in (2.0, 0.5, -2.0, -5.0):
        assert float(f(v)) == pytest.approx(float(e.subs(x, v)))


def reference(sys, x0, T, u):
    return ph.simulate(
        sys, x0, [0.0, T], params=PARAMS, inputs=u, integrator=ph.Cvodes(rtol=1e-13, atol=1e-14)
    ).x[-1]


@needs_cc
@pytest.mark.parametrize(("method", "order"), [("rk4", 4), ("implicit", 3), ("discrete_gradient", 2)])
def test_c_integrators_converge_at_their_order(method, order, cache):
    sys = nonlinear_system()
    x0, T, u = [1.0, -0.5, 0.8], 1.0, [0.3]
    ref = reference(sys, x0, T, u)
    errs = []
    dts = [0.1, 0.05, 0.025]
    for dt in dts:
        res = ph.simulate(
            sys, x0, [0.0, T], params=PARAMS, inputs=u, integrator=ph.CFixedStep(method, dt, cache)
        )
        errs.append(np.abs(res.x[-1] - ref).max())
    rates = np.log2(np.array(errs[:-1]) / np.array(errs[1:]))
    assert np.all(np.abs(rates - order) < 0.35), (errs, rates)


@needs_cc
def test_discrete_gradient_energy_balance_to_round_off(cache):
    sys = nonlinear_system()
    t = np.linspace(0, 5, 51)
    res = ph.simulate(
        sys,
        [2.5, 1.0, -1.5],
        t,
        params=PARAMS,
        inputs=[0.7],
        integrator=ph.CFixedStep("discrete_gradient", 0.01, cache),
    )
    log = res.energy_log
    assert log.shape == (500, 4)
    resid = log[:, 1] - log[:, 0] + log[:, 2] - log[:, 3]  # H_k+1 - H_k + dt diss - dt supply
    assert np.abs(resid).max() <= 1e-13 * max(1.0, np.abs(log[:, 0]).max())
    assert np.all(log[:, 2] >= 0)  # dissipated energy per step is nonnegative
    # consistent with the sampled trajectory
    assert np.allclose(log[9::10, 1], res.H[1:], rtol=1e-12, atol=1e-14)


@needs_cc
def test_implicit_is_l_stable_where_rk4_blows_up(cache):
    # stiff: damping c = 1e4, mass 1: the eigenvalue -1e4 needs dt < 2.8e-4 for RK4
    msd = mass_spring_damper()
    p = {"m": 1.0, "k": 1.0, "c": 1e4}
    t = np.linspace(0, 1, 11)
    with pytest.raises(ph.IntegratorError, match=r"c_rk4 failed at t = .* a state became NaN or infinite"):
        ph.simulate(msd, [1, 0], t, params=p, integrator=ph.CFixedStep("rk4", 0.01, cache))
    imp = ph.simulate(msd, [1, 0], t, params=p, integrator=ph.CFixedStep("implicit", 0.01, cache))
    ref = ph.simulate(msd, [1, 0], t, params=p, integrator=ph.Cvodes(rtol=1e-12, atol=1e-14))
    assert np.abs(imp.x - ref.x).max() < 1e-5


@needs_cc
def test_grid_must_match_dt(cache):
    msd = mass_spring_damper()
    p = {"m": 1.0, "k": 1.0, "c": 1.0}
    with pytest.raises(ph.IntegratorError, match=r"output spacing 0.15 is not a multiple of dt = 0.1"):
        ph.simulate(msd, [1, 0], [0, 0.15], params=p, integrator=ph.CFixedStep("rk4", 0.1, cache))
    with pytest.raises(ph.IntegratorError, match=r"must be uniformly spaced"):
        ph.simulate(msd, [1, 0], [0, 0.1, 0.3], params=p, integrator=ph.CFixedStep("rk4", 0.1, cache))


def test_generation_is_reproducible_byte_for_byte(tmp_path):
    a = ph.generate_c(nonlinear_system(), tmp_path / "a", params=PARAMS, x0=[1, 0, 0])
    ph.generate_c(nonlinear_system(), tmp_path / "b", params=PARAMS, x0=[1, 0, 0])
    for fa in a.files:
        assert fa.read_bytes() == (tmp_path / "b" / fa.name).read_bytes(), fa.name
    assert not list((tmp_path / "a").glob(".phsym-gen.*"))


@needs_cc
def test_build_cache_is_keyed_by_content(tmp_path):
    gen = ph.generate_c(mass_spring_damper(), tmp_path / "src")
    lib1 = ph.compile_c(gen.sources, gen.prefix, cache_dir=tmp_path / "cache")
    assert ph.compile_c(gen.sources, gen.prefix, cache_dir=tmp_path / "cache") == lib1
    # a changed header beside the sources is a different build: never the stale one
    gen.header.write_text(gen.header.read_text() + "\n/* changed */\n")
    lib2 = ph.compile_c(gen.sources, gen.prefix, cache_dir=tmp_path / "cache")
    assert lib2 != lib1 and lib2.exists()
    lib3 = ph.compile_c(
        gen.sources, gen.prefix, flags=(*ph.STRICT_FLAGS, "-DEXTRA"), cache_dir=tmp_path / "cache"
    )
    assert lib3 not in (lib1, lib2)


@needs_cc
def test_compile_failure_raises_with_compiler_output(tmp_path):
    bad = tmp_path / "bad.c"
    bad.write_text("int f(void) { int unused; return 0 }\n")
    with pytest.raises(ph.CompileError, match=r"(?s)C compilation failed.*bad.c.*error"):
        ph.compile_c([bad], "bad", cache_dir=tmp_path / "cache")
    assert not any((tmp_path / "cache").rglob("libbad.so"))  # no library left behind, at any depth
    with pytest.raises(ph.CompileError, match=r"no C compiler found \(looked for no-such-cc"):
        ph.compile_c([bad], "bad", compiler="no-such-cc", cache_dir=tmp_path / "cache")


@needs_cc
def test_example_main_prints_csv(tmp_path):
    msd = mass_spring_damper()
    gen = ph.generate_c(
        msd, tmp_path / "src", params={"m": 1, "k": 1, "c": 0.1}, x0=[1, 0], t_final=0.5, dt=0.01, every=10
    )
    exe = ph.compile_c([gen.main, *gen.sources], "msd_main", shared=False, cache_dir=tmp_path / "cache")
    out = subprocess.run([str(exe)], capture_output=True, text=True, check=True).stdout.splitlines()
    assert out[0] == "t,q,p,H"
    assert len(out) == 1 + 6
    first = [float(v) for v in out[1].split(",")]
    assert first == [0.0, 1.0, 0.0, 0.5]
    last = [float(v) for v in out[-1].split(",")]
    ref = ph.simulate(
        msd, [1, 0], [0, 0.5], params={"m": 1, "k": 1, "c": 0.1}, integrator=ph.Cvodes(1e-12, 1e-14)
    )
    assert np.allclose(last[1:3], ref.x[-1], atol=1e-6)
    bad = subprocess.run([str(exe), "euler"], capture_output=True, text=True)
    assert bad.returncode == 1 and "usage" in bad.stderr
    rk = subprocess.run([str(exe), "rk4", "0.5", "100"], capture_output=True, text=True)
    assert rk.returncode in (0, 2)


def test_simulation_result_energy_bookkeeping():
    msd = mass_spring_damper()
    t = np.linspace(0, 5, 501)
    res = ph.simulate(
        msd,
        [1.0, 0.0],
        t,
        params={"m": 1, "k": 2, "c": 0.3},
        inputs=[0.2],
        integrator=ph.Cvodes(1e-11, 1e-13),
    )
    # dH/dt = supply - dissipation, and H(T) - H(0) = int (supply - dissipation) dt
    assert np.allclose(res.dHdt, res.supply - res.dissipation)
    integral = np.trapezoid(res.dHdt, t)
    assert abs(res.H[-1] - res.H[0] - integral) < 1e-4
    assert np.all(res.dissipated_energy() >= 0) and np.all(np.diff(res.dissipated_energy()) >= -1e-15)
    assert np.allclose(res.outputs["force"][:, 0], res.state("p") / 1.0)
    with pytest.raises(KeyError, match=r"'z' is not a state"):
        res.state("z")


def oscillator_field():
    x, v = sp.symbols("x v", real=True)
    c = sp.Symbol("c", positive=True)
    # a van der Pol-like field: not pH, H monitored
    return ph.VectorField(
        "vdp", (x, v), [v, -x + c * (1 - x**2) * v], hamiltonian=(x**2 + v**2) / 2, params=(c,)
    )


@needs_cc
def test_vector_field_export_and_simulation(cache):
    vf = oscillator_field()
    t = np.linspace(0, 2, 21)
    ref = ph.simulate(vf, [1.0, 0.0], t, params={"c": 0.5}, integrator=ph.Cvodes(1e-12, 1e-14))
    imp = ph.simulate(vf, [1.0, 0.0], t, params={"c": 0.5}, integrator=ph.CFixedStep("implicit", 1e-3, cache))
    assert np.abs(imp.x - ref.x).max() < 1e-8
    x, v = ref.x[:, 0], ref.x[:, 1]
    assert np.allclose(ref.dHdt, 0.5 * (1 - x**2) * v**2)  # grad H . f
    assert ref.dissipation is None and ref.supply is None
    with pytest.raises(ph.IntegratorError, match=r"not a pH system: no dissipation"):
        ref.dissipated_energy()
    with pytest.raises(ph.IntegratorError, match=r"the discrete gradient needs a pH system"):
        ph.simulate(
            vf, [1.0, 0.0], t, params={"c": 0.5}, integrator=ph.CFixedStep("discrete_gradient", 1e-3, cache)
        )
    with pytest.raises(ph.ExportError, match=r"'discrete_gradient' needs a pH system"):
        ph.generate_c(vf, cache / "x", method="discrete_gradient")


def test_vector_field_errors():
    x = sp.Symbol("x", real=True)
    with pytest.raises(ph.ModelError, match=r"field: expected \(1, 1\), found \(2, 1\)"):
        ph.VectorField("f", (x,), [x, x])
    with pytest.raises(ph.ModelError, match=r"field: symbols w are free"):
        ph.VectorField("f", (x,), [sp.Symbol("w", real=True)])
    with pytest.raises(ph.ModelError, match=r"states: \[y\] must be real sympy Symbols"):
        ph.VectorField("f", (sp.Symbol("y"),), [1])
