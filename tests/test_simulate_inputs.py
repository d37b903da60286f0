"""ph.simulate: names of composites, and time-varying inputs (callables, held samples)."""

from __future__ import annotations

import numpy as np

import phsym as ph
from models.components import mass, mass_spring_damper, spring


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
