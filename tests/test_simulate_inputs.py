"""ph.simulate: names of composites, and time-varying inputs (callables, held samples)."""

from __future__ import annotations

import itertools

import numpy as np
import pytest

import phsym as ph
from phsym.models.components import mass, mass_spring_damper, spring


def test_default_composite_names_simulate():
    """``ph.interconnect``/``ph.add_damper`` name composites ``"m1+s"``, ``"msd+damper"``: not
    CasADi function names; the integrator's name is derived through phsym.cnames. Checked
    against the free response of m z'' + d z' + k z = 0, z(0) = 1, z'(0) = 0 (underdamped:
    z = exp(-zeta w t) (cos(wd t) + zeta / sqrt(1 - zeta^2) sin(wd t)), w = sqrt(k/m),
    zeta = d / (2 sqrt(k m)), wd = w sqrt(1 - zeta^2); Ogata, Modern Control Engineering, 5.3),
    d = 0 for the undamped loop, d = c + d_damper for the other."""
    import sympy as sp

    d_sym = sp.Symbol("d", positive=True)
    a, b = mass("m1"), spring("s")
    loop = ph.interconnect(a, b, connections=[(a.port("force"), b.port("in"))])
    msd = mass_spring_damper("msd")
    damped = ph.add_damper(msd, msd.port("force"), [[d_sym]], params=(d_sym,))  # c + d in all
    assert (loop.name, damped.name) == ("m1+s", "msd+damper")
    m, k = 2.0, 0.5
    w = np.sqrt(k / m)
    t = np.linspace(0.0, 5.0, 11)
    for system, d in ((loop, 0.0), (damped, 0.3)):
        zeta = d / (2 * np.sqrt(k * m))
        wd = w * np.sqrt(1 - zeta**2)
        z = np.exp(-zeta * w * t) * (np.cos(wd * t) + zeta / np.sqrt(1 - zeta**2) * np.sin(wd * t))
        pos = "z" if system is loop else "q"
        x0 = {s: (1.0 if s.name == pos else 0.0) for s in system.states}
        params = {"m": m, "k": k} | ({"c": 0.1, "d": d - 0.1} if d else {})
        for integ in ("cvodes", "idas"):
            res = ph.simulate(system, x0, t, params=params, integrator=integ)
            assert np.abs(res.state(pos) - z).max() < 1e-6
    net = ph.network(
        ph.line_incidence(2), nodes=mass("m"), edges=spring("s"), node_port="force", edge_port="in"
    )
    res = ph.simulate(net, np.zeros(net.n), t, params={"m": m, "k": k})
    assert np.abs(res.x).max() == 0.0


# ------------------------------------------------------------------ time-varying inputs


def lags() -> ph.PHSystem:
    """Two first-order lags (a mass with viscous friction each): p_i' = -(c/m) p_i + u_i,
    H = (p_1^2 + p_2^2) / (2 m), ports ``a`` (u_1) and ``b`` (u_2)."""
    import sympy as sp

    p1, p2 = sp.symbols("p1 p2", real=True)
    m, c = sp.symbols("m c", positive=True)
    return ph.PHSystem(
        "lags",
        (p1, p2),
        (p1**2 + p2**2) / (2 * m),
        J=[[0, 0], [0, 0]],
        R=[[c, 0], [0, c]],
        ports={"a": [[1], [0]], "b": [[0], [1]]},
        params=(m, c),
    )


LAG = {"m": 2.0, "c": 3.0}
ALPHA = LAG["c"] / LAG["m"]  # p' = -alpha p + u


def lag_step(t, t0, u0):
    """p' = -alpha p + u0 H(t - t0), p(0) = 0: p = u0 / alpha (1 - exp(-alpha (t - t0))) for
    t >= t0 (first-order step response, Ogata, Modern Control Engineering, 5-3)."""
    s = np.clip(t - t0, 0.0, None)
    return u0 / ALPHA * (1 - np.exp(-ALPHA * s))


def lag_ramp(t, a):
    """p' = -alpha p + a t, p(0) = 0: p = a t / alpha - a / alpha^2 (1 - exp(-alpha t)) (unit
    ramp response, Ogata 5-3)."""
    return a * t / ALPHA - a / ALPHA**2 * (1 - np.exp(-ALPHA * t))


def lag_sine(t, w):
    """p' = -alpha p + sin(w t), p(0) = 0: p = (alpha sin wt - w cos wt + w exp(-alpha t)) /
    (alpha^2 + w^2) (integrating factor; Boyce & DiPrima, Elementary Differential Equations, 2.1)."""
    return (ALPHA * np.sin(w * t) - w * np.cos(w * t) + w * np.exp(-ALPHA * t)) / (ALPHA**2 + w**2)


@pytest.fixture(scope="module")
def cache(tmp_path_factory):
    return tmp_path_factory.mktemp("phsym-cache")


def c_integrators(cache):
    return [ph.CFixedStep("rk4", 1e-3, cache), ph.CFixedStep("implicit", 1e-3, cache)]


def test_linear_hold_ramps_are_exact(cache):
    """Ramps u_1 = 0.5 t, u_2 = -2 t as two linear-hold samples (one segment): exact input;
    the error is the integrator's (cvodes at rtol 1e-10; rk4/SDIRK3 at dt = 1 ms)."""
    t = np.linspace(0.0, 2.0, 21)
    u = ph.Samples([0.0, 2.0], [[0.0, 0.0], [1.0, -4.0]], hold="linear")
    exact = np.stack([lag_ramp(t, 0.5), lag_ramp(t, -2.0)], 1)
    for integ in (ph.Cvodes(rtol=1e-10, atol=1e-12), ph.Idas(rtol=1e-10, atol=1e-12), *c_integrators(cache)):
        res = ph.simulate(lags(), [0.0, 0.0], t, params=LAG, inputs=u, integrator=integ)
        assert np.abs(res.x - exact).max() < 1e-8, integ
        # the supply y^T u uses the input at the output times: y = p / m
        assert np.allclose(res.supply, (res.x / LAG["m"] * np.stack([0.5 * t, -2 * t], 1)).sum(1), atol=1e-14)


def test_zero_order_hold_step_between_output_times(cache):
    """u_1 steps from 0 to 1.5 at t = 0.35 (not an output time: a breakpoint of its own), u_2
    from 0 to -1 at t = 1.2 (an output time up to round-off); exact against the step response."""
    t = np.linspace(0.0, 2.0, 21)
    u = ph.Samples([0.0, 0.35, 1.2, 2.0], [[0.0, 0.0], [1.5, 0.0], [1.5, -1.0], [1.5, -1.0]])
    exact = np.stack([lag_step(t, 0.35, 1.5), lag_step(t, 1.2, -1.0)], 1)
    dg = ph.CFixedStep("discrete_gradient", 1e-3, cache)
    for integ, tol in (
        (ph.Cvodes(rtol=1e-10, atol=1e-12), 1e-8),
        (ph.Idas(rtol=1e-10, atol=1e-12), 1e-8),
        (c_integrators(cache)[0], 1e-8),
        (c_integrators(cache)[1], 1e-8),
        (dg, 1e-6),
    ):
        res = ph.simulate(lags(), [0.0, 0.0], t, params=LAG, inputs=u, integrator=integ)
        assert np.abs(res.x - exact).max() < tol, integ
    # 20 output intervals, one split at 0.35; the step at 1.2 is the output time
    # np.linspace gives as 1.2000000000000002 (no segment of zero length)
    assert t[12] != 1.2 and res.stats["segments"] == 21
    log = res.energy_log  # the discrete gradient's energy balance holds with the held input
    assert log.shape == (2000, 4)
    assert np.abs(log[:, 1] - log[:, 0] + log[:, 2] - log[:, 3]).max() < 1e-14
    assert np.all(log[:350, 3] == 0.0) and np.all(log[350:, 3] != 0.0)


def test_callable_is_held_linearly_at_the_output_times(cache):
    """u(t) = (sin 2t, 0): sampled at the output times (h = 1 ms) and held linearly; the
    interpolation error h^2 w^2 / 8 = 5e-7 bounds the error of p by 5e-7 / alpha."""
    t = np.linspace(0.0, 3.0, 3001)
    calls = []

    def u(tk):
        calls.append(tk)
        return [np.sin(2 * tk), 0.0]

    for integ in (ph.Cvodes(rtol=1e-10, atol=1e-12), c_integrators(cache)[1]):
        calls.clear()
        res = ph.simulate(lags(), [0.0, 0.0], t, params=LAG, inputs=u, integrator=integ)
        assert calls == list(t)
        assert np.abs(res.x[:, 0] - lag_sine(t, 2.0)).max() < 5e-7 / ALPHA + 1e-9
        assert np.abs(res.x[:, 1]).max() == 0.0


def test_zero_order_hold_is_the_constant_input_run_segment_by_segment(cache):
    """Seeded random held values at random sample times on the 1 ms grid: the C integrators
    give bit for bit the states of runs with constant inputs, one per segment, chained."""
    rng = np.random.default_rng(7)
    ts = np.concatenate([[0.0], np.sort(rng.choice(np.arange(1, 1000), 6, replace=False)) * 1e-3, [1.0]])
    vals = rng.normal(size=(len(ts), 2))
    t = np.linspace(0.0, 1.0, 5)
    for integ in c_integrators(cache):
        res = ph.simulate(lags(), [0.3, -0.2], t, params=LAG, inputs=ph.Samples(ts, vals), integrator=integ)
        bounds = np.union1d(ts, t)
        x, chained = np.array([0.3, -0.2]), [np.array([0.3, -0.2])]
        for a, b in itertools.pairwise(bounds):
            k = np.searchsorted(ts, a, side="right") - 1
            x = ph.simulate(lags(), x, [a, b], params=LAG, inputs=vals[k], integrator=integ).x[-1]
            chained.append(x)
        assert np.array_equal(res.x, np.array(chained)[np.searchsorted(bounds, t)])


def test_constant_input_path_is_unchanged():
    """A constant input runs the constant path (one integrator call), as before."""
    t = np.linspace(0.0, 2.0, 5)
    res = ph.simulate(lags(), [0.0, 0.0], t, params=LAG, inputs=[1.0, 0.0])
    assert res.stats["calls"] == 1 and "segments" not in res.stats
    assert np.abs(res.x[:, 0] - lag_step(t, 0.0, 1.0)).max() < 1e-7


def test_input_errors(cache):
    t = np.linspace(0.0, 1.0, 11)
    sim = lambda u, **kw: ph.simulate(lags(), [0.0, 0.0], t, params=LAG, inputs=u, **kw)  # noqa: E731
    with pytest.raises(
        ph.InputError, match=r"the samples have 1 column, the system has 2 inputs \(\['u_a', 'u_b'\]\)"
    ):
        sim(ph.Samples([0.0, 1.0], [0.0, 1.0]))
    with pytest.raises(ph.InputError, match=r"values: expected 2 rows \(one per sample time\), found 3"):
        ph.Samples([0.0, 1.0], np.zeros((3, 2)))
    with pytest.raises(ph.InputError, match=r"values\[1, 0\] are not finite"):
        ph.Samples([0.0, 1.0], [[0.0, 0.0], [np.nan, 1.0]])
    with pytest.raises(ph.InputError, match=r"t must be strictly increasing: t\[0\] = 1 >= t\[1\] = 1"):
        ph.Samples([1.0, 1.0], [[0.0, 0.0], [1.0, 1.0]])
    with pytest.raises(ph.InputError, match=r"entries t\[1\] are not finite"):
        ph.Samples([0.0, np.inf], [[0.0, 0.0], [1.0, 1.0]])
    with pytest.raises(ph.InputError, match=r"hold: expected one of \['zoh', 'linear'\], found 'cubic'"):
        ph.Samples([0.0, 1.0], [[0.0, 0.0], [1.0, 1.0]], hold="cubic")
    with pytest.raises(ph.InputError, match="hold 'linear' needs at least two samples"):
        ph.Samples([0.0], [[0.0, 0.0]], hold="linear")
    with pytest.raises(ph.InputError, match=r"Samples: 2 problems"):
        ph.Samples([1.0, 0.0], [[0.0, np.nan], [1.0, 1.0]])
    with pytest.raises(
        ph.InputError, match=r"output times\): \[1.0\] lie outside the samples' interval \[0, 0.95\]"
    ):
        sim(ph.Samples([0.0, 0.95], [[0.0, 0.0], [1.0, 1.0]]))
    with pytest.raises(ph.InputError, match=r"\[0.0\] lie outside the samples' interval \[0.1, 2\]"):
        sim(ph.Samples([0.1, 2.0], [[0.0, 0.0], [1.0, 1.0]]))
    with pytest.raises(ph.InputError, match=r"u\(0\) has 1 values, expected 2 \(\['u_a', 'u_b'\]\)"):
        sim(lambda tk: [tk])
    with pytest.raises(ph.InputError, match=r"u\(0.5\) is not finite for \['u_b'\]"):
        sim(lambda tk: [0.0, 1 / (tk - 0.5) if tk != 0.5 else np.inf])
    with pytest.raises(ph.InputError, match=r"inputs: values of \['u_a'\] are not finite"):
        sim([np.nan, 0.0])
    with pytest.raises(ph.InputError, match=r"inputs: expected 2 values \(\['u_a', 'u_b'\]\), found 3"):
        sim([0.0, 0.0, 1.0])
    step = ph.Samples([0.0, 0.3005, 1.0], [[0.0, 0.0], [1.0, 0.0], [1.0, 0.0]])
    with pytest.raises(
        ph.IntegratorError, match=r"breakpoints \[0.3005\] \(output or sample times\) are not on the dt"
    ):
        sim(step, integrator=ph.CFixedStep("rk4", 1e-3, cache))
    ramp = ph.Samples([0.0, 1.0], [[0.0, 0.0], [1.0, 0.0]], hold="linear")
    with pytest.raises(ph.IntegratorError, match="takes constant or zero-order-hold inputs only"):
        sim(ramp, integrator=ph.CFixedStep("discrete_gradient", 1e-3, cache))
    field = ph.VectorField("decay", lags().states[:1], [-lags().states[0]])
    with pytest.raises(ph.InputError, match=r"the samples have 1 column, the system has 0 inputs \(\[\]\)"):
        ph.simulate(field, [1.0], t, inputs=ph.Samples([0.0, 1.0], [0.0, 1.0]))


def test_cvodes_and_idas_report_their_counters():
    # the fresh-user review: cvodes results had no stats where c_bdf reports steps and RHS calls
    msd = mass_spring_damper()
    vals = {"m": 1.0, "k": 1.0, "c": 0.1}
    t = np.linspace(0, 10, 11)
    for name, strategy in (("cvodes", ph.Cvodes), ("idas", ph.Idas)):
        loose = ph.simulate(msd, [1.0, 0.0], t, params=vals, integrator=name).stats
        tight = ph.simulate(
            msd, [1.0, 0.0], t, params=vals, integrator=strategy(rtol=1e-12, atol=1e-14)
        ).stats
        assert loose["steps"] > 0 and loose["rhs"] >= loose["steps"]
        assert tight["steps"] > 2 * loose["steps"], (
            name,
            loose,
            tight,
        )  # a tighter tolerance takes more steps
