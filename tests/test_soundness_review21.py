"""Red team of session 16: two wrong PROVEDs, both about solutions that slide along a jump of
the dynamics (Filippov's solutions, which the integrators follow).

1. A kink of H that ``kinks()`` did not know: ``acosh(1 + d**2)``, about ``sqrt(2) |d|``, has
   the kink of an ``Abs``; with a J that jumps there, ``dH/dt <= 0`` was PROVED while H rises
   along the tie (the session-15 bug with ``Max``, reached through another function).
   ``kinks()`` is now a whitelist of functions smooth wherever they are real.
2. A port map g that jumps, with a smooth H: PROVED passive, while with u = 1 a solution slides
   along the jump with H rising and the output y = g^T grad H zero there. The supplied power on
   the sliding set is a combination of the two sides', not y^T u.

The truth is computed independently: the exact sliding solution substituted into H, and its
velocity shown to be a convex combination of the one-sided fields (evaluated from J, g at
points just off the jump)."""

from __future__ import annotations

import numpy as np
import sympy as sp

import phsym as ph
from phsym import Status
from phsym.verify import kinks

q1, q2, t = sp.symbols("q1 q2 t", real=True)
d = q1 - q2


def _field(sys_, point, u=0):
    """f = (J - R) grad H + g u at a numeric point (the raw definitions, not phsym's)."""
    grad = sp.Matrix([sp.diff(sys_.hamiltonian, s) for s in sys_.states])
    f = (sp.Matrix(sys_.J) - sp.Matrix(sys_.R)) * grad
    for port in sys_.ports.values():
        f += sp.Matrix(port.g) * u
    return [float(v) for v in f.subs(dict(zip(sys_.states, point, strict=True)))]


def test_an_acosh_kink_where_J_jumps_is_not_proved():
    """H = (q1 + q2)/2 + acosh(1 + d^2) / (2 sqrt 2), J = [[0, s], [-s, 0]], s = -sign(d)."""
    s = -sp.sign(d)
    H = (q1 + q2) / 2 + sp.acosh(1 + d**2) / (2 * sp.sqrt(2))
    sys_ = ph.PHSystem("hidden_kink", (q1, q2), H, J=[[0, s], [-s, 0]])
    # the truth: just above and below the tie the fields point into it, (0, 1) and (1, 0) to
    # 1e-6; their mean (1/2, 1/2) runs along it, and on x(t) = (t/2, t/2) H = t/2 rises
    eps = 1e-6
    fa, fb = _field(sys_, (eps, 0.0)), _field(sys_, (0.0, eps))
    assert abs(fa[0]) < 1e-5 and abs(fa[1] - 1) < 1e-5 and abs(fb[0] - 1) < 1e-5 and abs(fb[1]) < 1e-5
    assert sp.simplify(H.subs({q1: t / 2, q2: t / 2}) - t / 2) == 0
    r = ph.verify(sys_)
    assert r.status is Status.INCONCLUSIVE
    assert "acosh" in r.checks[-1].reason or any("acosh" in (c.reason or "") for c in r.checks)
    # the same field as a VectorField and verify_dynamics
    f = (sp.Matrix([[0, s], [-s, 0]]) * sp.Matrix([sp.diff(H, q1), sp.diff(H, q2)])).T.tolist()[0]
    assert ph.verify_dynamics(f, (q1, q2), H).status is Status.INCONCLUSIVE


def test_smooth_acosh_and_asin_stay_proved_and_their_kinks_are_named():
    """acosh(2 + d^2) is smooth (its argument stays above 1): the same jumping J is PROVED, as
    for any smooth H. asin/acos are kinks unless their argument is shown inside (-1, 1)."""
    s = -sp.sign(d)
    H = (q1 + q2) / 2 + sp.acosh(2 + d**2)
    assert ph.verify(ph.PHSystem("smooth_acosh", (q1, q2), H, J=[[0, s], [-s, 0]])).status is Status.PROVED
    assert kinks(sp.acosh(2 + d**2), [q1, q2]) == []
    assert kinks(sp.acosh(1 + d**2), [q1, q2]) == ["acosh"]
    assert kinks(sp.asin(sp.sin(q1)), [q1]) == ["asin"]
    assert kinks(sp.acos(sp.tanh(q1) / 2), [q1]) == []  # inside (-1, 1)
    assert kinks(sp.exp(q1) * sp.atan(q2) + sp.log(1 + q1**2), [q1, q2]) == []
    f = sp.Function("f")
    assert kinks(f(q1), [q1]) == []  # an undefined function: smooth by convention (a generic potential)
    assert kinks(sp.floor(q1), [q1]) == ["floor"]  # a known function off the list: a possible kink


def test_a_port_map_that_jumps_is_not_proved_passive():
    """H = (q1^2 + q2^2)/2, J = R = 0, g = (-1 - 2 sign q1, sign q1)."""
    sg = sp.sign(q1)
    sys_ = ph.PHSystem(
        "jumping_g", (q1, q2), (q1**2 + q2**2) / 2, J=[[0, 0], [0, 0]], ports={"u": [[-1 - 2 * sg], [sg]]}
    )
    # the truth with u = 1: the fields beside q1 = 0 are (-3, 1) and (1, -1), both toward it;
    # 1/4 and 3/4 of them make (0, -1/2), along it: x(t) = (0, -1 - t/2), H from 1/2 to 2 over
    # [0, 2], while y = g^T grad H is 0 on q1 = 0, so the supplied energy is 0
    fa, fb = _field(sys_, (1e-9, -1.0), u=1), _field(sys_, (-1e-9, -1.0), u=1)
    assert fa == [-3.0, 1.0] and fb == [1.0, -1.0]
    v = [0.25 * a + 0.75 * b for a, b in zip(fa, fb, strict=True)]
    assert v == [0.0, -0.5]
    H = sys_.hamiltonian
    path = {q1: 0, q2: -1 - t / 2}
    assert H.subs(path).subs(t, 2) - H.subs(path).subs(t, 0) == sp.Rational(3, 2)
    y = (sp.Matrix(sys_.ports["u"].g).T * sp.Matrix([q1, q2]))[0, 0]
    assert y.subs(path) == 0
    r = ph.verify(sys_)
    assert r.status is Status.INCONCLUSIVE
    assert any("g of port 'u' may jump" in (c.reason or "") for c in r.checks)
    # a smooth g is still PROVED
    smooth = ph.PHSystem(
        "smooth_g", (q1, q2), (q1**2 + q2**2) / 2, J=[[0, 0], [0, 0]], ports={"u": [[1], [q1]]}
    )
    assert ph.verify(smooth).status is Status.PROVED


def test_a_field_and_a_supply_that_both_jump_are_not_proved():
    """verify_dynamics: f = g u with the jumping g above and the supply (g . grad H) u, which
    jumps with it: INCONCLUSIVE. A jumping f with a continuous supply stays PROVED: f = (-sign
    q1, u), dH/dt = -|q1| + q2 u <= q2 u (on the sliding set q1 = 0 the combination is (0, u)
    and the rate q2 u, the supply)."""
    u = sp.Symbol("u", real=True)
    sg = sp.sign(q1)
    g = [-1 - 2 * sg, sg]
    H = (q1**2 + q2**2) / 2
    S = (g[0] * q1 + g[1] * q2) * u
    r = ph.verify_dynamics([g[0] * u, g[1] * u], (q1, q2), H, inputs=(u,), supply=S)
    assert r.status is Status.INCONCLUSIVE and "the supply may jump" in r.checks[0].reason
    ok = ph.verify_dynamics([-sg, u], (q1, q2), H, inputs=(u,), supply=q2 * u)
    assert ok.status is Status.PROVED


def test_a_network_whose_external_input_map_jumps_is_not_proved():
    """A mass pushed through a map that jumps with its momentum (g_u = 1 + 2 sign p - a smooth
    coupling): the network claim with external inputs is INCONCLUSIVE, naming the node type;
    with a smooth map it is PROVED."""
    from phsym.models.components import spring

    p = sp.Symbol("p", real=True)
    m, c = sp.symbols("m c", positive=True)

    def mass(gu):
        return ph.PHSystem(
            "pushed",
            (p,),
            p**2 / (2 * m),
            [[0]],
            R=[[c]],
            ports={"force": [[1]], "push": [[gu]]},
            params=(m, c),
        )

    bad = ph.network(
        [(0, 1)], mass(1 + 2 * sp.sign(p)), spring("s"), "force", "in", shared=True, inputs={"push": "all"}
    )
    r = ph.verify(bad)
    assert r.status is Status.INCONCLUSIVE
    assert any("'pushed'" in (c.reason or "") and "may jump" in (c.reason or "") for c in r.checks)
    good = ph.network(
        [(0, 1)], mass(2 + sp.tanh(p)), spring("s"), "force", "in", shared=True, inputs={"push": "all"}
    )
    assert ph.verify(good).status is Status.PROVED


def test_a_kernel_whose_external_input_map_jumps_is_not_proved():
    """The same through hand-written kernels (the kernel energy balance of network_proof):
    f = a + (1 + 2 sign p) d - c p / m is INCONCLUSIVE, naming the input map; with
    (2 + tanh p) d it is PROVED."""
    p, a, d, yh, yt, z = sp.symbols("p a d yh yt z", real=True)
    m, k, c = sp.symbols("m k c", positive=True)

    def template(gu):
        node = ph.NodeKernel(
            (p,), (a,), [a + gu * d - c * p / m], [p / m], hamiltonian=p**2 / (2 * m), inputs=(d,)
        )
        edge = ph.EdgeKernel((z,), (yh,), (yt,), [yh - yt], [-k * z], [k * z], hamiltonian=k * z**2 / 2)
        return ph.NetworkTemplate("kern", node, edge, (m, k, c))

    bad = ph.verify(template(1 + 2 * sp.sign(p)).on(ph.Graph.line(3), inputs={"d": [0]}))
    assert bad.status is Status.INCONCLUSIVE
    assert any("external input map" in (ch.reason or "") for ch in bad.checks), bad
    good = ph.verify(template(2 + sp.tanh(p)).on(ph.Graph.line(3), inputs={"d": [0]}))
    assert good.status is Status.PROVED


def test_a_kink_of_H_with_a_port_that_acts_is_not_proved_passive():
    """The review of this change: H = |q1| + q2^2/2, J = [[0, 1], [-1, 0]], R = diag(4, 0),
    g = (-3, 0), all constant, was still PROVED passive. With u = 1 the fields beside q1 = 0 are
    (q2 - 7, -1) and (q2 + 1, 1), both toward it; the combination with weight lam = (1 + q2)/8
    runs along it with q2' = 1 - 2 lam, so q2 = 3 - 3 exp(-t/4) from q2 = 0, and H = q2^2/2
    rises, while y = -3 sign(q1) = 0 there supplies nothing. Without the port it stays PROVED
    (the rate on the kink is -xi^T R xi <= 0)."""
    H = sp.Abs(q1) + q2**2 / 2
    sys_ = ph.PHSystem("kink_port", (q1, q2), H, [[0, 1], [-1, 0]], R=sp.diag(4, 0), ports={"u": [[-3], [0]]})
    q2v = 0.5
    fa, fb = _field(sys_, (1e-9, q2v), u=1), _field(sys_, (-1e-9, q2v), u=1)
    assert (
        abs(fa[0] - (q2v - 7)) < 1e-12 and fa[1] == -1.0 and abs(fb[0] - (q2v + 1)) < 1e-12 and fb[1] == 1.0
    )
    lam = (1 + q2v) / 8
    assert abs(lam * fa[0] + (1 - lam) * fb[0]) < 1e-12  # tangent to q1 = 0
    path = 3 - 3 * sp.exp(-t / 4)
    assert (
        sp.simplify(sp.diff(path, t) - (1 - 2 * (1 + path) / 8)) == 0
    )  # q2' = 1 - 2 lam = lam (-1) + (1 - lam) (1)
    assert float(H.subs({q1: 0, q2: path}).subs(t, 4)) > 1.7
    r = ph.verify(sys_)
    assert r.status is Status.INCONCLUSIVE and any("ports ['u'] act" in (c.reason or "") for c in r.checks)
    closed = ph.PHSystem("kink_closed", (q1, q2), H, [[0, 1], [-1, 0]], R=sp.diag(4, 0))
    assert ph.verify(closed).status is Status.PROVED


def test_a_port_map_with_the_sign_of_a_parameter_only_stays_proved():
    """The review of this change: sign(c) of a parameter c is constant along solutions: g = (q1
    sign(c), 1) is PROVED passive; sign(c q1) may jump and is not."""
    c = sp.Symbol("c", real=True)
    H = (q1**2 + q2**2) / 2
    ok = ph.PHSystem("g_c", (q1, q2), H, [[0, 0], [0, 0]], ports={"u": [[q1 * sp.sign(c)], [1]]}, params=(c,))
    assert ph.verify(ok).status is Status.PROVED
    bad = ph.PHSystem(
        "g_cq", (q1, q2), H, [[0, 0], [0, 0]], ports={"u": [[sp.sign(c * q1)], [1]]}, params=(c,)
    )
    assert ph.verify(bad).status is Status.INCONCLUSIVE


def test_a_kink_of_H_where_the_field_does_not_jump_stays_proved():
    """A rope of rest length L in the plane, H = k (sqrt(z^T z) - L)^2 / 2 (a kink at z = 0),
    J = R = 0, g = I: z' = u does not depend on grad H, so no solution slides, and the
    dissipation inequality holds wherever y is defined: PROVED, alone and in a closed network of
    pucks (where a solution may slide on the kink, its rate is -xi^T R xi of the whole with
    every type's R >= 0 proved and its coupling continuous)."""
    import networkx as nx

    zx, zy, px, py = sp.symbols("zx zy px py", real=True)
    k, L, m, c = sp.symbols("k L m c", positive=True)
    rope = ph.PHSystem(
        "rope",
        (zx, zy),
        k * (sp.sqrt(zx**2 + zy**2) - L) ** 2 / 2,
        J=sp.zeros(2),
        ports={"in": sp.eye(2)},
        params=(k, L),
    )
    assert kinks(rope.hamiltonian, rope.states) != []
    assert ph.verify(rope).status is Status.PROVED
    puck = ph.PHSystem(
        "puck",
        (px, py),
        (px**2 + py**2) / (2 * m),
        J=sp.zeros(2),
        R=sp.diag(c, c),
        ports={"f": sp.eye(2)},
        params=(m, c),
    )
    assert ph.verify(ph.network(nx.star_graph(3), puck, rope, "f", "in", shared=True)).status is Status.PROVED


def test_two_kernel_types_whose_jumps_cancel_in_shared_symbols_are_not_proved():
    """Red team (second round) of session 16: node types A (H = step(x) + p^2/2, x' = 1) and B
    (H = -step(x) + p^2/2, x' = 0) written in the same symbols: the guard saw their sum, in
    which the steps cancel, and the network was PROVED. In the network each node has its own
    x: x_1 = t - 1, x_2 = -1, p = 0 is an exact solution, and H = step(x_1) - step(x_2) rises by
    5 at t = 1. Each type's H is now guarded on its own."""
    x, pp, a, yh, yt = sp.symbols("x p a yh yt", real=True)
    step = sp.Piecewise((0, x < 0), (5, True))
    A = ph.NodeKernel((x, pp), (a,), [1, a], [pp], hamiltonian=step + pp**2 / 2)
    B = ph.NodeKernel((x, pp), (a,), [0, a], [pp], hamiltonian=-step + pp**2 / 2)
    E = ph.EdgeKernel((), (yh,), (yt,), [], [-(yh - yt)], [yh - yt])
    T = ph.NetworkTemplate("cancel", {"A": A, "B": B}, E)
    net = T.on(ph.Graph(2, (1,), (0,)), node_type=["A", "B"], edge_type=[0])
    vf = net.vector_field()
    sol = dict(zip(vf.states, [t - 1, 0, -1, 0], strict=True))
    residual = [sp.simplify(sp.diff(v, t) - f.subs(sol)) for v, f in zip(sol.values(), vf.field, strict=True)]
    assert residual == [0, 0, 0, 0]  # an exact solution
    Ht = vf.hamiltonian.subs(sol)
    assert Ht.subs(t, sp.Rational(1, 2)) == 0 and Ht.subs(t, sp.Rational(3, 2)) == 5
    assert ph.verify(net).status is Status.INCONCLUSIVE
    assert ph.verify(T).status is Status.INCONCLUSIVE


def test_a_kink_where_R_is_only_nonnegative_at_the_gradients_is_not_proved():
    """Review of this session's change: H = sqrt(q1^2 + q2^2) + q3 with R = diag(2, 2, -1), whose
    dH/dt = -grad H^T R grad H = -3 is proved from grad H^T R grad H >= 0, while R >= 0 is
    refuted. From (1, 0, 0) the solution q1 = 1 - 2t, q3 = t reaches the apex at t = 1/2 (H = 1 - t
    until then) and stays there with q3' = 1: (0, 0, 1) is the mean of the fields beside the
    apex in the directions +e1 and -e1, so it is a Filippov solution, along which H = t rises.
    With a kink of H, R >= 0 must be proved: INCONCLUSIVE alone and in a network (another type's
    field could make a solution slide on the kink)."""
    import networkx as nx

    a1, a2, a3, e = sp.symbols("a1 a2 a3 e", real=True)
    H = sp.sqrt(a1**2 + a2**2) + a3
    cone = ph.PHSystem(
        "cone", (a1, a2, a3), H, J=sp.zeros(3), R=sp.diag(2, 2, -1), ports={"c": [[0], [0], [1]]}
    )
    east, west = _field(cone, (1e-9, 0.0, 0.0)), _field(cone, (-1e-9, 0.0, 0.0))
    assert east == [-2.0, 0.0, 1.0] and west == [
        2.0,
        0.0,
        1.0,
    ]  # their mean (0, 0, 1): the apex holds, q3 rises
    assert H.subs({a1: 1 - 2 * t, a2: 0, a3: t}).subs(t, sp.Rational(1, 4)) == sp.Rational(3, 4)
    assert H.subs({a1: 0, a2: 0, a3: t}).subs(t, 2) == 2  # from 1/2 at t = 1/2
    closed = ph.PHSystem("cone_closed", (a1, a2, a3), H, J=sp.zeros(3), R=sp.diag(2, 2, -1))
    for sys_ in (cone, closed):
        r = ph.verify(sys_)
        assert r.status is not Status.PROVED
        assert any("R >= 0 is refuted" in (c.reason or "") for c in r.checks)
    spring = ph.PHSystem("spring", (e,), e**2 / 2, J=[[0]], ports={"in": [[1]]})
    net = ph.network(nx.path_graph(2), cone, spring, "c", "in", shared=True)
    assert ph.verify(net).status is Status.INCONCLUSIVE


def test_one_types_kink_and_another_types_jumping_coupling_are_not_proved():
    """Review of this session's change: a node type with a smooth H = q^2/2 + p, J = [[0, -s],
    [s, 0]] and coupling g = (0, 2 s), s = sign q, and an edge type H = |z|, R = 3, g = 1: each
    type alone is INCONCLUSIVE (a jumping g; a kink with an acting port where the field jumps),
    and so is their network (an exemption of the coupling ports, tried and reverted, made it
    PROVED while q = z = 0, p_i = p_i(0) + 2 t, a Filippov solution, has H rising at rate 4)."""
    import networkx as nx

    q, pp, z = sp.symbols("q p z", real=True)
    s = sp.sign(q)
    node = ph.PHSystem(
        "node", (q, pp), q**2 / 2 + pp, J=sp.Matrix([[0, -s], [s, 0]]), ports={"c": [[0], [2 * s]]}
    )
    edge = ph.PHSystem("edge", (z,), sp.Abs(z), J=sp.zeros(1), R=[[3]], ports={"in": [[1]]})
    net = ph.network(nx.path_graph(2), node, edge, "c", "in", shared=True)
    vf = net.vector_field()
    f = sp.lambdify(vf.states, vf.field)
    eps = 1e-9
    # the fields beside q_1 = q_2 = z = 0 in the orthants (+, -, +) and (-, +, -)
    one = [float(v) for v in np.asarray(f(eps, 0.0, -eps, 0.0, eps), dtype=float).ravel()]
    two = [float(v) for v in np.asarray(f(-eps, 0.0, eps, 0.0, -eps), dtype=float).ravel()]
    mean = [(a + b) / 2 for a, b in zip(one, two, strict=True)]
    assert [round(v, 6) for v in mean] == [0.0, 2.0, 0.0, 2.0, 0.0]  # q = z = 0 held, p rising at 2
    assert sp.diff(vf.hamiltonian, vf.states[1]) == 1 and sp.diff(vf.hamiltonian, vf.states[3]) == 1  # H' = 4
    assert ph.verify(net).status is Status.INCONCLUSIVE
    assert ph.verify(ph.ph_template(node, edge, "c", "in")).status is Status.INCONCLUSIVE


def test_a_kinked_type_with_an_external_input_is_not_proved_in_a_network():
    """A node type with H = |q| + p^2/2 and no field of its own through grad H (J = R = 0, so
    alone it does not slide), a coupling port and an external port: in a network the coupling
    makes the field jump at the kink (the edge's rate follows the node's output), so the external
    supply on a sliding solution is not y^T u: INCONCLUSIVE with inputs, PROVED without."""
    import networkx as nx

    q, pp, z = sp.symbols("q p z", real=True)
    node = ph.PHSystem(
        "kinked", (q, pp), sp.Abs(q) + pp**2 / 2, J=sp.zeros(2), ports={"c": [[1], [0]], "push": [[1], [0]]}
    )
    spring = ph.PHSystem("spring", (z,), z**2 / 2, J=[[0]], ports={"in": [[1]]})
    assert ph.verify(node).status is Status.PROVED
    closed = ph.network(nx.path_graph(3), node, spring, "c", "in", shared=True, inputs={})
    assert ph.verify(closed).status is Status.PROVED
    pushed = ph.network(nx.path_graph(3), node, spring, "c", "in", shared=True, inputs={"push": "all"})
    r = ph.verify(pushed)
    assert r.status is Status.INCONCLUSIVE and any("kinked" in (c.reason or "") for c in r.checks)


def test_a_parameter_part_not_shown_real_is_not_frozen_in_the_jump_test():
    """Final review of this session: the jump test replaced every part free of the states by a
    real symbol, so sqrt(c) of a real c hid the branch cut of sqrt(sqrt(c) x - 1):
    sig(x) = |sqrt(sqrt(c) x - 1) + i| - 1 is real, and for c = -1 it is -1 for x < 0 and +1 for
    x >= 0 (its values beside 0 at 50 digits), so J = [[0, -s], [s, 0]], s = sig(q1 - q2), with
    H = Max(q1, q2) is the sliding example of session 15 again: PROVED, now INCONCLUSIVE. A
    generic potential V(q) with a force port stays PROVED (undefined functions are smooth by
    convention)."""
    c = sp.Symbol("c", real=True)

    def sig(x):
        return sp.Abs(sp.sqrt(sp.sqrt(c) * x - 1) + sp.I) - 1

    below, above = (complex(sp.N(sig(sp.Rational(k, 10**6)).subs(c, -1), 50)) for k in (-1, 1))
    assert abs(below + 1) < 1e-5 and abs(above - 1) < 1e-5  # -1 below the tie, +1 above (to 5e-7)
    s = sig(q1 - q2)
    A = ph.PHSystem(
        "cut", (q1, q2), sp.Max(q1, q2), J=[[0, -s], [s, 0]], ports={"c": [[0], [0]]}, params=(c,)
    )
    assert ph.verify(A).status is Status.INCONCLUSIVE
    q, pp = sp.symbols("q p", real=True)
    m = sp.Symbol("m", positive=True)
    V = sp.Function("V", real=True)
    mass = ph.PHSystem(
        "mass", (q, pp), pp**2 / (2 * m) + V(q), [[0, 1], [-1, 0]], ports={"f": [[0], [1]]}, params=(m,)
    )
    assert ph.verify(mass).status is Status.PROVED
