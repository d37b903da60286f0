"""The figures drawn like the paper's Figs. 2-4 (issue 16): the errors per robot / edge on a log
scale with the 1 % band and the met-at times, the signals as a second view, and Fig. 2 with a
colour per robot, start and end markers and the formation at a few times."""

from __future__ import annotations

from types import SimpleNamespace

import numpy as np
import pytest
from matplotlib.colors import to_rgba
from matplotlib.patches import Polygon, Rectangle

from phsym.models import figures
from phsym.models.scenario import load_scenario, run_scenario

PHI_STAR, V_STAR = np.pi / 2, 0.2
ZSTAR = [(0.4, 0.0), (0.3, 0.4)]  # lengths 0.4 and 0.5: two different 1 % levels


def _fake_run(met_at):
    """Three robots on a line, errors decaying as exp(-t) from known amplitudes."""
    t = np.linspace(0, 10, 101)
    decay = np.exp(-t)[:, None]
    s = {
        "phi": PHI_STAR + np.array([0.5, -0.2, 0.1]) * decay,
        "v_f": V_STAR + np.array([0.1, 0.05, -0.02]) * decay,
        "z_x": np.array(ZSTAR)[:, 0] + np.array([0.03, 0.04]) * decay,
        "z_y": np.array(ZSTAR)[:, 1] + np.array([0.04, 0.03]) * decay,
        "H": np.exp(-t),
        "dHdt": -np.exp(-t),
    }
    s["q_x"] = np.array([0.0, 0.5, 1.0]) + 0 * decay
    s["q_y"] = np.array([0.0, 0.1, 0.2]) + t[:, None] * V_STAR
    graph = SimpleNamespace(head=(1, 2), tail=(0, 1))
    sc = SimpleNamespace(
        name="fake",
        robots=3,
        values={"d": 0.1, "phi_star": PHI_STAR, "v_star": V_STAR},
        graph_obj=graph,
        zstar=ZSTAR,
        law="24",
        failure=None,
    )
    return SimpleNamespace(t=t, signals=s, scenario=sc, failed_robot=None, max_dHdt=0.0, met_at=met_at)


def test_errors_and_tolerances_are_the_objectives_of_4():
    run = _fake_run({})
    err, tol = figures.errors(run), figures.tolerances(run)
    e = np.exp(-run.t)[:, None]
    np.testing.assert_allclose(err["heading"], np.array([0.5, 0.2, 0.1]) * e, rtol=1e-12, atol=1e-15)
    np.testing.assert_allclose(err["velocity"], np.array([0.1, 0.05, 0.02]) * e, rtol=1e-9, atol=1e-15)
    np.testing.assert_allclose(err["formation"], np.array([0.05, 0.05]) * e, rtol=1e-9, atol=1e-15)
    np.testing.assert_allclose(tol["heading"], 0.01 * PHI_STAR)
    np.testing.assert_allclose(tol["velocity"], 0.01 * V_STAR)
    np.testing.assert_allclose(tol["formation"], [0.004, 0.005])


def _band(ax):
    """The shaded 1 % band of an error axis: (lower, upper) in data units."""
    spans = [p for p in ax.patches if isinstance(p, (Polygon, Rectangle)) and p.get_label() == "within 1 %"]
    assert len(spans) == 1, [p.get_label() for p in ax.patches]
    p = spans[0]  # axhspan: a Rectangle (matplotlib >= 3.9) or a Polygon, y in data units
    ys = p.get_xy()[:, 1] if isinstance(p, Polygon) else np.array([p.get_y(), p.get_y() + p.get_height()])
    return float(np.min(ys)), float(np.max(ys))


def test_plot_signals_errors_on_a_log_scale_with_the_band_and_met_at(tmp_path):
    run = _fake_run({"heading": 4.5, "velocity": 3.0, "formation": None})
    path = tmp_path / "fig3.png"
    fig = figures.plot_signals(run, path)
    assert path.read_bytes()[:4] == b"\x89PNG" and path.stat().st_size > 20_000
    axes = fig.axes
    assert len(axes) == 7  # three error axes, then four signal axes
    err_axes, sig_axes = axes[:3], axes[3:]
    assert [a.get_yscale() for a in err_axes] == ["log"] * 3
    assert [a.get_yscale() for a in sig_axes] == ["linear"] * 4
    assert "phi" in err_axes[0].get_ylabel() and "v_f" in err_axes[1].get_ylabel()
    assert "z_j" in err_axes[2].get_ylabel()
    # the band reaches the 1 % level (the smallest one for the edges) from below
    assert _band(err_axes[0])[1] == pytest.approx(0.01 * PHI_STAR)
    assert _band(err_axes[1])[1] == pytest.approx(0.01 * V_STAR)
    assert _band(err_axes[2])[1] == pytest.approx(0.004)
    # one line per robot / edge, with its error
    for ax, n in zip(err_axes, (3, 3, 2), strict=True):
        data = [ln for ln in ax.get_lines() if ln.get_label().startswith(("robot", "edge"))]
        assert len(data) == n
    np.testing.assert_allclose(
        err_axes[0].get_lines()[0].get_ydata(), 0.5 * np.exp(-run.t), rtol=1e-12, atol=1e-15
    )
    # the met-at times marked where met, "not met" where not
    labels = [[ln.get_label() for ln in a.get_lines()] for a in err_axes]
    met = [ln for ln in err_axes[0].get_lines() if ln.get_label() == "met at 4.50 s"]
    assert len(met) == 1 and list(met[0].get_xdata()) == [4.5, 4.5]
    assert "met at 3.00 s" in labels[1]
    assert not any(lab.startswith("met at") for lab in labels[2])
    assert "not met (outside 1 % at the end)" in labels[2]
    # the second view: the signals, with the desired value dotted
    assert sig_axes[0].get_ylabel() == "phi [rad]"
    dotted = [ln for ln in sig_axes[0].get_lines() if ln.get_label() == "phi*"]
    assert len(dotted) == 1 and dotted[0].get_linestyle() == ":"
    assert "heading 4.500 s" in fig._suptitle.get_text() and "formation never" in fig._suptitle.get_text()


def test_plot_errors_alone(tmp_path):
    fig = figures.plot_errors(_fake_run({"heading": 1.0}), tmp_path / "e.png")
    assert (tmp_path / "e.png").stat().st_size > 10_000
    assert [a.get_yscale() for a in fig.axes] == ["log"] * 3


def test_plot_trajectories_colours_markers_and_formations(tmp_path):
    run = _fake_run({})
    fig = figures.plot_trajectories([run], tmp_path / "fig2.png", times=(0, 5, 10))
    assert (tmp_path / "fig2.png").stat().st_size > 20_000
    ax, bx = fig.axes[:2]
    paths = {ln.get_label(): ln for ln in ax.get_lines() if ln.get_label().startswith("robot")}
    assert sorted(paths) == ["robot 1", "robot 2", "robot 3"]
    colours = {to_rgba(ln.get_color()) for ln in paths.values()}
    assert len(colours) == 3  # each robot its own colour
    for i, ln in enumerate(paths.values()):
        np.testing.assert_array_equal(ln.get_xdata(), run.signals["q_x"][:, i])
    # a start marker (open circle) and an end marker in each robot's colour
    for c in colours:
        marks = [
            ln
            for ln in ax.get_lines()
            if to_rgba(ln.get_color()) == c and ln.get_linestyle() in ("None", "none")
        ]
        assert any(ln.get_marker() == "o" and ln.get_markerfacecolor() == "white" for ln in marks)
        assert any(ln.get_marker() != "o" for ln in marks)
    # the formation at the three times, labelled on the paths and drawn beside them
    notes = [t.get_text() for t in ax.texts]
    assert notes == ["t = 0 s", "t = 5 s", "t = 10 s"]
    assert [ln.get_label() for ln in bx.get_lines() if ln.get_label().startswith("t =")] == notes
    assert any(ln.get_label() == "desired (z*)" for ln in bx.get_lines())


def test_the_scenario_figures_of_a_short_run(tmp_path):
    """A real run (triangle, 3 s): the figures the CLI writes, with the expected axes."""
    run = run_scenario(load_scenario("triangle", ["t_final=3", "report_times=[0,3]"]))
    fig = figures.plot_signals(run, tmp_path / "signals.png")
    assert [a.get_yscale() for a in fig.axes[:3]] == ["log"] * 3
    for a in fig.axes[:3]:
        lo, hi = _band(a)
        assert lo < hi
    assert _band(fig.axes[2])[1] == pytest.approx(0.01 * np.hypot(*run.scenario.zstar[0]))
    fig2 = figures.plot_trajectories([run], tmp_path / "trajectories.png")
    assert len([ln for ln in fig2.axes[0].get_lines() if ln.get_label().startswith("robot")]) == 3
    for f in ("signals.png", "trajectories.png"):
        assert (tmp_path / f).stat().st_size > 20_000


def test_many_robots_show_the_max_and_median(tmp_path):
    """Above figures.MANY robots the error panels draw the max and median over them."""
    n = figures.MANY + 10
    run = _fake_run({})
    t = run.t
    amp = np.linspace(0.01, 0.5, n)
    run.signals["phi"] = PHI_STAR + amp * np.exp(-t)[:, None]
    run.signals["v_f"] = V_STAR + 0.1 * amp * np.exp(-t)[:, None]
    run.signals["q_x"] = np.tile(np.arange(n, dtype=float), (len(t), 1))
    run.signals["q_y"] = np.tile(t[:, None] * V_STAR, (1, n))
    run.scenario.robots = n
    fig = figures.plot_signals(run, tmp_path / "many.png")
    lines = {ln.get_label(): ln for ln in fig.axes[0].get_lines()}
    np.testing.assert_allclose(lines[f"max over {n} robots"].get_ydata(), 0.5 * np.exp(-t), rtol=1e-9)
    np.testing.assert_allclose(
        lines[f"median over {n} robots"].get_ydata(), np.median(amp) * np.exp(-t), rtol=1e-9
    )
    assert not any(lab.startswith("robot") for lab in lines)
    lo, _ = fig.axes[0].get_ylim()
    assert lo >= np.median(amp) * np.exp(-t[-1]) / 10  # the limits fit the curves drawn


def test_the_docstring_examples_run():
    """``phsym.models`` (the ``models/`` folder) is not in pytest's doctest paths (``testpaths``):
    run this module's here."""
    import doctest

    res = doctest.testmod(figures, optionflags=doctest.NORMALIZE_WHITESPACE)
    assert res.attempted >= 3 and res.failed == 0
