"""The discrete gradient on stiff dissipation (issue 17): it is A- but not L-stable, so
ph.simulate warns when dt times the largest decay rate at x0 exceeds 2 (the per-step factor
(1 - a dt/2) / (1 + a dt/2) of a mode decaying at rate a turns negative)."""

from __future__ import annotations

import warnings

import numpy as np
import pytest

import phsym as ph
from phsym.models.components import mass_spring_damper

T = np.arange(0, 0.0105, 1e-3)


def test_stiff_damper_warns_naming_dt_and_the_rate():
    dg = ph.CFixedStep("discrete_gradient", dt=1e-3)
    with pytest.warns(ph.PHSymWarning, match=r"dt = 0.001 s times the largest dissipation rate 1e\+08 1/s"):
        res = ph.simulate(
            mass_spring_damper(), [1.0, 1.0], T, params={"m": 1, "k": 1, "c": 1e8}, integrator=dg
        )
    p = res.state("p")
    assert np.all(np.sign(p[1:]) == -np.sign(p[:-1]))  # the behaviour warned about: p flips every step


def test_no_warning_within_the_damping_range():
    with warnings.catch_warnings():
        warnings.simplefilter("error", ph.PHSymWarning)
        ph.simulate(
            mass_spring_damper(),
            [1.0, 1.0],
            T,
            params={"m": 1, "k": 1, "c": 0.5},
            integrator="c_discrete_gradient",
        )
        # the L-stable SDIRK3 on the stiff damper: no warning either (the check is for the discrete gradient)
        res = ph.simulate(
            mass_spring_damper(), [1.0, 1.0], T, params={"m": 1, "k": 1, "c": 1e8}, integrator="c_implicit"
        )
    assert abs(res.state("p")[-1]) < 1e-3
