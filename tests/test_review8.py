"""Regression tests of review 8 (a user's own agents and couplings, end to end)."""

import pytest
import sympy as sp

import phsym as ph
from phsym.models.components import mass, spring


def test_coupling_below_diagonal_entry_is_not_skew():
    """Coupling's skew check visited only the entries on and above the diagonal: Gamma =
    [[0, 0], [1, 0]] (u_spring = y_mass, no reaction on the mass) was accepted with the
    certificate "Gamma + Gamma^T = 0", and ph.verify then PROVED dH/dt <= 0 for a J that is
    not skew (dH/dt = k z p / m, indefinite: z = p = m = k = 1 gives +1)."""
    m1, s = mass("m1"), spring("s")
    with pytest.raises(ph.ModelError, match=r"Gamma\[0,1\] \+ Gamma\[1,0\] = 1, not 0"):
        ph.Coupling((m1.port("force"), s.port("in")), [[0, 0], [1, 0]])
    # the mirror image (above the diagonal) was refused already; both are refused now
    with pytest.raises(ph.ModelError, match="skew"):
        ph.Coupling((m1.port("force"), s.port("in")), [[0, 1], [0, 0]])
    # a genuinely skew coupling is still accepted
    c = ph.Coupling((m1.port("force"), s.port("in")), [[0, -1], [1, 0]])
    assert ph.verify(ph.interconnect(m1, s, connections=[c])).status is ph.Status.PROVED


def test_damper_below_diagonal_entry_is_not_symmetric():
    """add_damper's construction check of D = D^T skipped the entries below the diagonal as
    Coupling's did (phsym.verify refuted such a D later; the documented ModelError at
    construction was not raised)."""
    x1, x2 = sp.symbols("x1 x2", real=True)
    two = ph.PHSystem("two", (x1, x2), (x1**2 + x2**2) / 2, sp.zeros(2), ports={"u": sp.eye(2)})
    with pytest.raises(ph.ModelError, match="D must be symmetric"):
        ph.add_damper(two, two.port("u"), [[1, 0], [5, 1]])
