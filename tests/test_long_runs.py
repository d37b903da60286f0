"""Long runs (issue 7, item 3): one hour of simulated time with the implicit C integrators.
Marked slow: CI runs them with ``pytest -m slow``."""

from __future__ import annotations

import shutil

import numpy as np
import pytest

import phsym as ph
from phsym.models import paper, section_iv
from phsym.models.formation import formation_template

pytestmark = [
    pytest.mark.slow,
    pytest.mark.skipif(shutil.which("gcc") is None and shutil.which("cc") is None, reason="no C compiler"),
]
HOUR = 3600.0


def _values(names):
    vals = {s.name: float(v) for s, v in section_iv.table_values().items()}
    return {n: vals[n] for n in names}


@pytest.mark.parametrize("method", ["implicit", "rosenbrock"])
def test_true_loop_ring_of_6_for_an_hour(method):
    """The true loop of law (24) on a ring of 6 (ring_N layout): finite throughout, H bounded
    by its initial value, the headings and velocities converged, the formation at rest."""
    from phsym.models.scenario import initial_state, load_scenario

    net = formation_template().on(ph.Graph.ring(6))
    x0 = initial_state(load_scenario("ring_N", ["robots=6"]), net)
    p = _values(s.name for s in net.params)
    t = np.linspace(0.0, HOUR, 361)
    res = ph.simulate(net, x0, t, params=p, integrator=ph.CFixedStep(method, dt=1e-2))
    assert np.all(np.isfinite(res.x)) and np.all(np.isfinite(res.H))
    assert res.H.max() <= res.H[0] * (1 + 1e-12)
    last = res.x[-1]
    assert np.abs(last[[net.state_names.index(f"phibar_{i}") for i in range(1, 7)]]).max() < 1e-9
    assert np.abs(res.x[-1] - res.x[-2]).max() < 1e-9  # at rest in these coordinates


def test_discrete_gradient_energy_balance_for_an_hour():
    """The corrected pH form of law (24) (proved passive; audit) on the ring of 3 with the
    discrete gradient at dt = 0.01 for an hour: the per-step energy balance
    H_k+1 - H_k = -dt * dissipation holds to round-off at every one of the 360,000 steps, and H
    never increases."""
    sys = paper.formation_claim(ph.ring_incidence(3), "24_corrected")
    sc = section_iv.scenario("triangle")
    x0 = dict(zip(sc.system.states, sc.x0, strict=True))
    x0 = [x0[s] if s in x0 else 0.0 for s in sys.states]
    vals = {s.name: v for s, v in sc.params.items()} | {"phi_star": np.pi / 2}
    p = {s.name: vals[s.name] for s in sys.params}
    res = ph.simulate(
        sys, x0, np.linspace(0.0, HOUR, 361), params=p, integrator=ph.CFixedStep("discrete_gradient", 1e-2)
    )
    log = res.energy_log
    assert log.shape == (360_000, 4)
    resid = log[:, 1] - log[:, 0] + log[:, 2] - log[:, 3]
    scale = np.abs(log[:, 0]).max()
    assert np.abs(resid).max() <= 1e-12 * scale, np.abs(resid).max() / scale
    assert np.all(np.diff(log[:, 0]) <= 1e-13 * scale)
    assert np.all(np.isfinite(res.x))
