"""Every proof attempt is bounded (issue 12): ``time_limit`` per check, INCONCLUSIVE at it.

Timing bounds are generous (limit + several seconds) so that a loaded CI machine does not
make them flaky; what they catch is a hang (the example below ran for > 400 s before).
"""

from __future__ import annotations

import signal
import threading
import time

import numpy as np
import pytest
import sympy as sp

from phsym import Status, verify, verify_dynamics, verify_match
from phsym._deadline import DEFAULT_TIME_LIMIT, Deadline, TimeLimitError
from phsym._sym import HP_DIGITS
from phsym.models.components import mass_spring_damper
from phsym.prove import check_nonnegative, prove_nonnegative

SLACK = 7.0  # seconds on top of a time limit

q, p = sp.symbols("q p", real=True)
H = (q**2 + p**2) / 2
# a localized Gaussian term: sympy.factor of dH/dt ran for more than 400 s
GAUSS = [p, -q - p + 2 * p * sp.exp(-(10**4) * (q**2 + p**2))]


def _dHdt_at(point: dict) -> sp.Float:
    dHdt = q * GAUSS[0] + p * GAUSS[1]
    return dHdt.evalf(HP_DIGITS, subs={s: sp.Rational(v) for s, v in point.items()})


def _assert_sound(res) -> None:
    """INCONCLUSIVE, or REFUTED with a genuine witness: dH/dt > 0 there (the field is not
    dissipative: dH/dt = p^2 (2 exp(-10^4 (q^2 + p^2)) - 1) > 0 near the origin)."""
    assert res.status in (Status.INCONCLUSIVE, Status.REFUTED)
    if res.status is Status.REFUTED:
        assert _dHdt_at(res.checks[0].counterexample) > 0


def test_gaussian_example_returns_within_the_limit():
    t0 = time.monotonic()
    res = verify_dynamics(GAUSS, (q, p), H, time_limit=3)
    assert time.monotonic() - t0 < 3 + SLACK
    _assert_sound(res)
    if res.status is Status.INCONCLUSIVE:
        assert res.checks[0].reason.startswith("time limit reached in ")


def test_gaussian_example_refuted_with_a_genuine_counterexample_from_a_guess():
    res = verify_dynamics(GAUSS, (q, p), H, time_limit=3, candidates=[{q: 0.0, p: 1e-3}])
    assert res.status is Status.REFUTED
    assert _dHdt_at(res.checks[0].counterexample) > 0


def test_expensive_factor_with_a_tiny_limit_is_inconclusive_with_the_step():
    expr = p**2 - 2 * p**2 * sp.exp(-(10**4) * p**2) * sp.exp(-(10**4) * q**2)
    t0 = time.monotonic()
    r = check_nonnegative(expr, "e >= 0", deadline=Deadline.after(1.5))
    assert time.monotonic() - t0 < 1.5 + SLACK
    assert r.status is Status.INCONCLUSIVE
    assert r.reason.startswith("time limit reached in ")
    assert r.evidence["time_limit"] in r.reason


def test_prove_raises_time_limit_error_naming_the_step():
    expr = sp.cancel(sp.together(p**2 - 2 * p**2 * sp.exp(-(10**4) * p**2) * sp.exp(-(10**4) * q**2)))
    with pytest.raises(TimeLimitError, match="time limit reached in "):
        prove_nonnegative(expr, deadline=Deadline.after(0.5))


def test_zero_limit_never_proves_or_refutes_because_of_the_limit_and_is_not_cached():
    msd = mass_spring_damper()
    res = verify(msd, time_limit=0)
    assert res.status is Status.INCONCLUSIVE
    for c in res.checks:
        # J + J^T is literally 0 here: proved without a single rewriting step
        assert c.status is Status.PROVED or c.reason.startswith("time limit reached in "), c
    assert verify(msd, time_limit=None).status is Status.PROVED  # not the cached time-out
    assert verify(msd).status is Status.PROVED


def test_verify_match_time_limit():
    msd = mass_spring_damper()
    qq, pp = msd.states
    m, k, c = msd.params
    (u,) = msd.inputs
    f = [pp / m, -k * qq - c * pp / m + u]
    res = verify_match(f, msd, time_limit=0)
    assert res.status is Status.INCONCLUSIVE
    assert all(ch.reason.startswith("time limit reached in ") for ch in res.checks)
    assert verify_match(f, msd, time_limit=None).status is Status.PROVED
    assert verify_match(f, msd).status is Status.PROVED


@pytest.mark.parametrize("bad", [-1, float("nan"), "3", True])
def test_bad_time_limit(bad):
    with pytest.raises(ValueError, match="time_limit: expected seconds >= 0 or None"):
        verify_dynamics([p, -q - p], (q, p), H, time_limit=bad)


def test_cli_time_limit():
    from phsym.cli import main

    assert main(["verify", "phsym.models.components:mass_spring_damper", "--time-limit", "5"]) == 0
    with pytest.raises(SystemExit):
        main(["verify", "phsym.models.components:mass_spring_damper", "--time-limit", "-1"])


def test_default_limit_is_a_few_seconds():
    assert 1.0 <= DEFAULT_TIME_LIMIT <= 60.0


def _spin(seconds: float) -> None:
    end = time.monotonic() + seconds
    x = 0
    while time.monotonic() < end:
        x += 1


def test_guard_restores_the_previous_handler_and_timer():
    calls = []

    def mine(signum, frame):
        calls.append(signum)

    old = signal.signal(signal.SIGALRM, mine)
    try:
        signal.setitimer(signal.ITIMER_REAL, 100.0)
        with pytest.raises(TimeLimitError, match="in spin"), Deadline.after(0.2).bounded("spin"):
            _spin(5.0)
        assert signal.getsignal(signal.SIGALRM) is mine
        remaining, _ = signal.getitimer(signal.ITIMER_REAL)
        assert 90.0 < remaining <= 100.0
        assert calls == []
    finally:
        signal.setitimer(signal.ITIMER_REAL, 0)
        signal.signal(signal.SIGALRM, old)


def test_an_enclosing_timer_fires_inside_a_guard():
    calls = []
    old = signal.signal(signal.SIGALRM, lambda signum, frame: calls.append(signum))
    try:
        signal.setitimer(signal.ITIMER_REAL, 0.2)
        with Deadline.after(30).bounded("spin"):
            _spin(0.8)
        assert calls == [signal.SIGALRM]  # on time, while the guard was armed
    finally:
        signal.setitimer(signal.ITIMER_REAL, 0)
        signal.signal(signal.SIGALRM, old)


def test_nested_guards():
    before = signal.getsignal(signal.SIGALRM)
    t0 = time.monotonic()
    with pytest.raises(TimeLimitError, match="in inner"), Deadline.after(0.3).bounded("outer"):
        with Deadline.after(30).bounded("inner"):
            _spin(10.0)
    assert time.monotonic() - t0 < 0.3 + SLACK
    # the inner deadline is earlier: it is the inner one that stops the call
    with pytest.raises(TimeLimitError, match="in inner"), Deadline.after(30).bounded("outer"):
        with Deadline.after(0.2).bounded("inner"):
            _spin(10.0)
    # and the outer one keeps working after an inner guard has exited normally
    with pytest.raises(TimeLimitError, match="in outer"), Deadline.after(0.4).bounded("outer"):
        with Deadline.after(30).bounded("inner"):
            _spin(0.05)
        _spin(10.0)
    assert signal.getsignal(signal.SIGALRM) is before
    assert signal.getitimer(signal.ITIMER_REAL) == (0.0, 0.0)


def test_verify_from_a_thread_is_bounded():
    out: dict = {}

    def work():
        t0 = time.monotonic()
        try:
            out["res"] = verify_dynamics(GAUSS, (q, p), H, time_limit=3)
        except BaseException as exc:  # reported by the assertion below
            out["exc"] = exc
        out["t"] = time.monotonic() - t0

    th = threading.Thread(target=work)
    th.start()
    th.join(3 + 4 * SLACK)
    assert not th.is_alive()
    assert "exc" not in out, out.get("exc")
    assert out["t"] < 3 + SLACK
    _assert_sound(out["res"])
    # an ordinary system is still proved off the main thread
    res = {}
    th = threading.Thread(target=lambda: res.setdefault("r", verify(mass_spring_damper(), time_limit=5)))
    th.start()
    th.join(60)
    assert res["r"].status is Status.PROVED


def test_no_wrong_cache_entry_after_an_interrupt():
    x, y, z = sp.symbols("x_tl y_tl z_tl")
    factors = (x + y * z + 1) ** 8 * (x - y + 2 * z) ** 7 * (x * y - z + 3)
    e = sp.expand(factors)
    with pytest.raises(TimeLimitError), Deadline.after(0.3).bounded("factor"):
        sp.factor(e)
    assert sp.factor(e) == factors
    # and a proof that needs the factored form still goes through after an interrupt
    a = sp.Symbol("a_tl", real=True)
    sq = sp.expand((a - 1) ** 2 * (a**2 + 1))
    assert prove_nonnegative(sq, deadline=Deadline.after(30)) is not None


def test_numeric_search_stops_at_the_deadline():
    s = sp.symbols("s0:6", real=True)
    expr = sum(si**2 for si in s)  # nonnegative: the search never finds a witness
    rng = np.random.default_rng(0)
    from phsym.prove import refute_nonnegative

    t0 = time.monotonic()
    with pytest.raises(TimeLimitError, match="counterexample search"):
        refute_nonnegative(expr, rng, samples=10**7, deadline=Deadline.after(0.5))
    assert time.monotonic() - t0 < 0.5 + SLACK


def test_an_alarm_swallowed_by_a_finalizer_is_not_reported_and_the_limit_still_holds():
    # an object whose finalizer runs (and is interrupted) while the guarded call is slow
    import gc
    import sys

    seen = []
    hook = sys.unraisablehook
    sys.unraisablehook = seen.append
    try:

        class Slow:
            def __del__(self):
                t = time.monotonic()
                while time.monotonic() - t < 0.3:
                    pass

        start = time.monotonic()
        with pytest.raises(TimeLimitError):
            with Deadline.after(0.2).bounded("busy"):
                Slow()
                gc.collect()
                while True:
                    sum(range(1000))
        assert time.monotonic() - start < 5
    finally:
        sys.unraisablehook = hook
    assert not [u for u in seen if type(u.exc_value).__name__ == "_Alarm"]


def test_construction_zero_tests_are_bounded(monkeypatch):
    """Building a Coupling or a damper runs symbolic zero tests; each is bounded by
    ``compose.CONSTRUCTION_TIME_LIMIT``. At a zero limit, a Coupling whose skew-symmetry is not
    syntactic is rejected (fail closed, the entry named), and add_damper leaves an undecided
    D = D^T to verify, which refutes a D that is not symmetric."""
    import phsym as ph
    from phsym import compose

    monkeypatch.setattr(compose, "CONSTRUCTION_TIME_LIMIT", 0.0)
    x1, x2 = sp.symbols("x1 x2", real=True)
    A = ph.PHSystem("A", (x1,), x1**2 / 2, [[0]], ports={"p": [[1]]})
    B = ph.PHSystem("B", (x2,), x2**2 / 2, [[0]], ports={"p": [[1]]})
    # skew only after expansion: (x1 + 1)**2 - (x1**2 + 2 x1 + 1) = 0
    gamma = [[0, -((x1 + 1) ** 2)], [x1**2 + 2 * x1 + 1, 0]]
    with pytest.raises(ph.ModelError, match=r"Gamma\[0,1\].*within 0 s"):
        ph.Coupling((A.port("p"), B.port("p")), gamma)
    monkeypatch.setattr(compose, "CONSTRUCTION_TIME_LIMIT", 10.0)
    assert ph.Coupling((A.port("p"), B.port("p")), gamma).matrix.shape == (2, 2)

    monkeypatch.setattr(compose, "CONSTRUCTION_TIME_LIMIT", 0.0)
    two = ph.PHSystem("T", (x1, x2), (x1**2 + x2**2) / 2, [[0, 0], [0, 0]], ports={"u": [[1, 0], [0, 1]]})
    c = sp.Symbol("c", positive=True)
    damped = ph.add_damper(two, two.port("u"), [[c, 1], [0, c]], params=(c,))  # not symmetric
    assert ph.verify(damped).status is ph.Status.REFUTED
