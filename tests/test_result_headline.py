"""The headline of a verification result names the checks that set its status when the claim's
own check has another status (review 12: ``R = diag(1, -1)`` with ``H = q1^2/2`` printed
"dH/dt <= 0 -- REFUTED" above a PROVED check "dH/dt <= 0"; the refuted check was ``R >= 0``)."""

from __future__ import annotations

import sympy as sp

import phsym as ph
from phsym.models.components import mass_spring_damper

q1, q2 = sp.symbols("q1 q2", real=True)


def test_an_indefinite_R_that_grad_H_never_meets_is_named_in_the_headline():
    s = ph.PHSystem("odd", (q1, q2), q1**2 / 2, J=[[0, 0], [0, 0]], R=[[1, 0], [0, -1]])
    res = ph.verify(s)
    # truth: dH/dt = -q1^2 <= 0 everywhere (grad H = (q1, 0) never meets R's -1), R is not >= 0
    assert sp.expand(res.dHdt + q1**2) == 0
    assert res.status is ph.Status.REFUTED
    assert res.check("R >= 0").status is ph.Status.REFUTED
    assert res.check("dH/dt <= 0").status is ph.Status.PROVED
    head = str(res).splitlines()[0]
    assert head == "odd: dH/dt <= 0 -- REFUTED (by R >= 0; the check 'dH/dt <= 0' itself is PROVED)"


def test_a_headline_whose_own_check_agrees_is_unchanged():
    head = str(ph.verify(mass_spring_damper())).splitlines()[0]
    assert head == "mass_spring_damper: dH/dt <= y^T u -- PROVED"
