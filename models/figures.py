"""Figures of simulated scenarios, drawn like the paper's Figs. 2-4.

- Fig. 2 (:func:`plot_trajectories`): each robot's axle-centre path in its own colour with
  start and end markers and the formation shape at a few times; beside it the shape relative
  to its centroid against the desired z*.
- Figs. 3-4 (:func:`plot_signals`): the *errors* of the objectives of (4) per robot / edge on
  a log scale -- heading ``|phi - phi*|``, velocity ``|v_f - v_f*|``, formation
  ``||z_j - z_j*||`` -- with the 1 % band and the times the objectives are met, and as a
  second view the signals phi, v_f, z_x, z_y with the desired values dotted
  (:func:`plot_errors` draws the errors alone).
- H(t) with dH/dt (:func:`plot_energy`), and an animation (:func:`animate`).

Every function returns the :class:`matplotlib.figure.Figure` it saved (no pyplot, no backend
switch).
"""

from __future__ import annotations

import warnings
from collections.abc import Sequence
from pathlib import Path

import numpy as np

from phsym.models.scenario import Run

__all__ = [
    "BAND",
    "animate",
    "errors",
    "plot_energy",
    "plot_errors",
    "plot_signals",
    "plot_trajectories",
    "tolerances",
]


def _subplots(*args, figsize: tuple[float, float], **kwargs):
    """A figure and its axes, without pyplot: no backend switch, no global figure registry
    (the caller's interactive backend is left alone; savefig renders with Agg)."""
    from matplotlib.figure import Figure

    fig = Figure(figsize=figsize)
    return fig, fig.subplots(*args, **kwargs)


def _front(run: Run, k: int) -> np.ndarray:
    """Front-end positions (robots x 2) at sample k."""
    s, d = run.signals, run.scenario.values["d"]
    return np.stack([s["q_x"][k] + d * np.cos(s["phi"][k]), s["q_y"][k] + d * np.sin(s["phi"][k])], 1)


def _edges(run: Run, k: int) -> list[tuple[int, int]]:
    """(tail, head) robot pairs of the edges present at sample k."""
    g = run.scenario.graph_obj
    present = ~np.isnan(run.signals["z_x"][k])
    return [(t, h) for j, (h, t) in enumerate(zip(g.head, g.tail, strict=True)) if present[j]]


def _draw_formation(ax, run: Run, k: int, color, label: str | None) -> None:
    r = _front(run, k)
    for t, h in _edges(run, k):
        ax.plot([r[t, 0], r[h, 0]], [r[t, 1], r[h, 1]], "-", color=color, lw=1.0, alpha=0.8)
    ax.plot(r[:, 0], r[:, 1], "o", color=color, ms=4, label=label)


def _desired(run: Run) -> np.ndarray:
    """Front ends of the desired formation (z* chained along the first edges), centred."""
    g, zs = run.scenario.graph_obj, np.array(run.scenario.zstar)
    pos = np.zeros((run.scenario.robots, 2))
    for j in range(run.scenario.robots - 1):
        pos[g.head[j]] = pos[g.tail[j]] + zs[j]
    return pos - pos.mean(0)


#: The objectives' tolerance: an error within 1 % of its target (as in
#: :func:`phsym.models.scenario.run_scenario`, which computes the met-at times on the 1 ms grid).
BAND = 0.01
#: Above this many robots or edges the error plots show the max and median over them.
MANY = 50


def _robot_colors(n: int) -> list:
    """One colour per robot: the tab10 cycle up to 10 robots, a continuous colormap beyond."""
    import matplotlib

    if n <= 10:
        return [matplotlib.colormaps["tab10"](i) for i in range(n)]
    cmap = matplotlib.colormaps["turbo"]
    return [cmap(0.05 + 0.9 * i / (n - 1)) for i in range(n)]


def errors(run: Run) -> dict[str, np.ndarray]:
    """The errors of the objectives of (4) at the samples: ``heading`` ``|phi - phi*|`` and
    ``velocity`` ``|v_f - v_f*|`` (samples x robots), ``formation`` ``||z_j - z_j*||``
    (samples x edges); NaN where a robot or edge is not part of the network.

    Examples
    --------
    >>> from types import SimpleNamespace
    >>> import numpy as np
    >>> sc = SimpleNamespace(values={"phi_star": 1.0, "v_star": 0.1}, zstar=[(0.3, 0.4)])
    >>> sig = {"phi": np.array([[1.5]]), "v_f": np.array([[0.0]]),
    ...        "z_x": np.array([[0.0]]), "z_y": np.array([[0.0]])}
    >>> {k: v.tolist() for k, v in errors(SimpleNamespace(scenario=sc, signals=sig)).items()}
    {'heading': [[0.5]], 'velocity': [[0.1]], 'formation': [[0.5]]}
    """
    v, s = run.scenario.values, run.signals
    zs = np.asarray(run.scenario.zstar, dtype=float).reshape(-1, 2)
    return {
        "heading": np.abs(s["phi"] - v["phi_star"]),
        "velocity": np.abs(s["v_f"] - v["v_star"]),
        "formation": np.hypot(s["z_x"] - zs[:, 0], s["z_y"] - zs[:, 1]),
    }


def tolerances(run: Run) -> dict[str, np.ndarray]:
    """The 1 % band of each robot (heading, velocity) or edge (formation): ``0.01 |phi*|``,
    ``0.01 |v_f*|``, ``0.01 ||z_j*||``."""
    v, sc = run.scenario.values, run.scenario
    zs = np.asarray(sc.zstar, dtype=float).reshape(-1, 2)
    return {
        "heading": np.full(sc.robots, BAND * abs(v["phi_star"])),
        "velocity": np.full(sc.robots, BAND * abs(v["v_star"])),
        "formation": BAND * np.hypot(zs[:, 0], zs[:, 1]),
    }


_ERROR_LABELS = {
    "heading": (r"$|\phi - \phi^*|$ [rad]", "robot"),
    "velocity": (r"$|v_f - v_f^*|$ [m/s]", "robot"),
    "formation": (r"$\|z_j - z_j^*\|$ [m]", "edge"),
}


def _draw_errors(axes, run: Run) -> None:
    """The three error panels (log scale, 1 % band shaded, met-at time marked)."""
    err, tol = errors(run), tolerances(run)
    t = run.t
    met_at = getattr(run, "met_at", {}) or {}
    for ax, key in zip(axes, ("heading", "velocity", "formation"), strict=True):
        ylabel, part = _ERROR_LABELS[key]
        e, tl = err[key], tol[key]
        n = e.shape[1]
        colors = _robot_colors(n) if part == "robot" else [f"C{j % 10}" for j in range(n)]
        pos = np.where(e > 0, e, np.nan)  # a log axis cannot show an exact 0
        if n > MANY:
            with warnings.catch_warnings():
                warnings.simplefilter("ignore", RuntimeWarning)  # samples where every entry is NaN
                shown = np.stack([np.nanmax(pos, 1), np.nanmedian(pos, 1)], 1)
            ax.plot(t, shown[:, 0], "k-", lw=1.0, label=f"max over {n} {part}s")
            ax.plot(t, shown[:, 1], "-", c="0.5", lw=1.0, label=f"median over {n} {part}s")
        else:
            shown = pos
            for j in range(n):
                lab = f"{part} {j + 1}" if n <= 6 else None
                ax.plot(t, pos[:, j], lw=0.9, color=colors[j], label=lab)
        ax.set_yscale("log")
        finite = shown[np.isfinite(shown)]  # the limits fit what is drawn
        lo = min(float(finite.min()) if finite.size else tl.min(), tl.min()) / 3
        hi = max(float(finite.max()) if finite.size else tl.max(), tl.max()) * 3
        ax.set_ylim(lo, hi)
        levels = np.unique(np.round(tl, 15))
        ax.axhspan(lo, levels.min(), color="tab:green", alpha=0.12, lw=0, label="within 1 %")
        if levels.size == 1:
            ax.axhline(levels[0], color="tab:green", ls="--", lw=1.0)
        else:  # edges of different lengths: each its own 1 % level, in its colour
            for j in range(n):
                ax.axhline(tl[j], color=colors[j], ls="--", lw=0.8)
        met = met_at.get(key)
        if met is not None:
            ax.axvline(met, color="k", ls="-.", lw=1.0, label=f"met at {met:.2f} s")
        elif key in met_at:  # a proxy entry: text on the axes would hide under the legend
            ax.plot([], [], "rx", label="not met (outside 1 % at the end)")
        ax.set_ylabel(ylabel)
        ax.grid(alpha=0.3, which="both")
        ax.legend(loc="upper right", fontsize=7)
        if run.failed_robot is not None and run.scenario.failure is not None:
            ax.axvline(run.scenario.failure.time, c="r", lw=0.8, ls="--")
    axes[0].set_title("errors (log scale), 1 % band shaded", fontsize=9)
    axes[-1].set_xlabel("t [s]")


def _draw_signals(axes, run: Run) -> None:
    """The four signal panels: phi, v_f per robot; z_x, z_y per edge; desired values dotted."""
    sc, s, t = run.scenario, run.signals, run.t
    many = sc.robots > 6
    colors = _robot_colors(sc.robots)
    for i in range(sc.robots):
        lab = None if many else f"robot {i + 1}"
        axes[0].plot(t, s["phi"][:, i], lw=0.9, color=colors[i], label=lab)
        axes[1].plot(t, s["v_f"][:, i], lw=0.9, color=colors[i], label=lab)
    axes[0].axhline(sc.values["phi_star"], ls=":", c="k", label="phi*")
    axes[1].axhline(sc.values["v_star"], ls=":", c="k", label="v_f*")
    for j, (zx, zy) in enumerate(sc.zstar):
        lab = None if many else f"edge {j + 1}"
        (ln,) = axes[2].plot(t, s["z_x"][:, j], lw=0.9, label=lab)
        axes[2].axhline(zx, ls=":", c=ln.get_color(), lw=0.8)
        (ln,) = axes[3].plot(t, s["z_y"][:, j], lw=0.9, label=lab)
        axes[3].axhline(zy, ls=":", c=ln.get_color(), lw=0.8)
    for ax, lab in zip(axes, ("phi [rad]", "v_f [m/s]", "z_x [m]", "z_y [m]"), strict=True):
        ax.set_ylabel(lab)
        if not many:
            ax.legend(loc="right", fontsize=7)
        ax.grid(alpha=0.3)
        if run.failed_robot is not None and sc.failure is not None:
            ax.axvline(sc.failure.time, c="r", lw=0.8, ls="--")
    axes[0].set_title("signals, desired values dotted", fontsize=9)
    axes[-1].set_xlabel("t [s]")


def _met_text(run: Run) -> str:
    met_at = getattr(run, "met_at", {}) or {}
    return ", ".join(f"{k} {'never' if v is None else f'{v:.3f} s'}" for k, v in met_at.items())


def plot_errors(run: Run, path: str | Path):
    """Figs. 3-4 as errors: heading, velocity and formation error per robot / edge on a log
    scale, with the 1 % band (:data:`BAND`) shaded and the met-at times marked.

    Returns
    -------
    matplotlib.figure.Figure
        The saved figure (three axes, log y scale).
    """
    fig, axes = _subplots(3, 1, figsize=(7.5, 8), sharex=True)
    _draw_errors(axes, run)
    fig.suptitle(f"{run.scenario.name}: objectives (1 %) met at: {_met_text(run)}", fontsize=10)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    return fig


def plot_signals(run: Run, path: str | Path):
    """Figs. 3-4: on the left the errors of the objectives per robot / edge on a log scale
    with the 1 % band and the met-at times (as :func:`plot_errors`); on the right, the second
    view, phi and v_f per robot and z_x, z_y per edge with the desired values dotted.

    Returns
    -------
    matplotlib.figure.Figure
        The saved figure: the three error axes (log y scale) first, then the four signal axes.
    """
    fig, _ = _subplots(figsize=(14, 9.5))
    fig.clear()
    gs = fig.add_gridspec(12, 2, width_ratios=[1, 1])
    left = [fig.add_subplot(gs[4 * r : 4 * r + 4, 0]) for r in range(3)]
    right = [fig.add_subplot(gs[3 * r : 3 * r + 3, 1]) for r in range(4)]
    for group in (left, right):
        for ax in group[1:]:
            ax.sharex(group[0])
        for ax in group[:-1]:
            ax.tick_params(labelbottom=False)
    _draw_errors(left, run)
    _draw_signals(right, run)
    sc = run.scenario
    fig.suptitle(
        f"{sc.name}: true closed loop of law ({sc.law})\nobjectives (1 %) met at: {_met_text(run)}",
        fontsize=10,
    )
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    return fig


def plot_trajectories(runs: Sequence[Run], path: str | Path, times: Sequence[float] = (0, 5, 20, 60)):
    """Fig. 2: per run, each robot's axle-centre path in its own colour (start: open circle,
    end: filled triangle pointing along the final heading) with the formation (front ends
    joined along the edges, grey, darker later) at ``times``; beside it the formation shape
    relative to its centroid at the same times against the desired shape z* (dotted).

    Returns
    -------
    matplotlib.figure.Figure
        The saved figure (one row of two axes per run).
    """
    import matplotlib

    fig, axes = _subplots(
        len(runs), 2, figsize=(10, 5.2 * len(runs)), squeeze=False, gridspec_kw={"width_ratios": [1, 1.2]}
    )
    cmap = matplotlib.colormaps["viridis"]
    for (ax, bx), run in zip(axes, runs, strict=True):
        s = run.signals
        N = run.scenario.robots
        colors = _robot_colors(N)
        ts = [t for t in times if t <= run.t[-1]]
        for n, t in enumerate(ts):
            k = int(np.argmin(np.abs(run.t - t)))
            c = cmap(n / max(1, len(ts) - 1))
            shade = str(0.75 - 0.6 * n / max(1, len(ts) - 1))  # light (early) to dark (late) grey
            _draw_formation(ax, run, k, shade, None)
            r = _front(run, k)
            alive = ~np.isnan(r[:, 0])
            if (
                run.failed_robot is not None
                and run.scenario.failure is not None
                and run.t[k] > run.scenario.failure.time
            ):
                alive[run.failed_robot - 1] = False
            if alive.any():
                cen = r[alive].mean(0)
                ax.annotate(
                    f"t = {run.t[k]:g} s",
                    (r[alive, 0].max(), r[alive, 1].max()),
                    xytext=(3, 3),
                    textcoords="offset points",
                    fontsize=7,
                    color="0.25",
                )
            else:
                continue
            for tl, h in _edges(run, k):
                bx.plot(
                    [r[tl, 0] - cen[0], r[h, 0] - cen[0]],
                    [r[tl, 1] - cen[1], r[h, 1] - cen[1]],
                    "-",
                    color=c,
                    lw=1.2,
                )
            bx.plot(
                r[alive, 0] - cen[0], r[alive, 1] - cen[1], "o", color=c, ms=4, label=f"t = {run.t[k]:g} s"
            )
        ax.plot([], [], "-o", color="0.4", ms=3, lw=1.0, label="formation (front ends) at the times marked")
        for i in range(N):
            x, y = s["q_x"][:, i], s["q_y"][:, i]
            ok = np.nonzero(~np.isnan(x))[0]
            if not ok.size:
                continue
            lab = f"robot {i + 1}" if N <= 10 else None
            ax.plot(x, y, lw=1.1, color=colors[i], label=lab)
            ax.plot(x[ok[0]], y[ok[0]], "o", mfc="white", mec=colors[i], ms=6, mew=1.5)
            end_phi = float(s["phi"][ok[-1], i])
            ax.plot(
                x[ok[-1]],
                y[ok[-1]],
                marker=(3, 0, np.degrees(end_phi) - 90),
                color=colors[i],
                ms=8,
                ls="none",
            )
        ax.plot([], [], "o", mfc="white", mec="0.3", ls="none", label="start")
        ax.plot([], [], marker=(3, 0, -90), color="0.3", ls="none", label="end (heading)")
        P = _desired(run)
        g = run.scenario.graph_obj
        for h, tl in zip(g.head, g.tail, strict=True):
            bx.plot([P[tl, 0], P[h, 0]], [P[tl, 1], P[h, 1]], "k:", lw=1.5)
        bx.plot([], [], "k:", label="desired (z*)")
        if run.failed_robot is not None:
            i = run.failed_robot - 1
            ax.plot(
                s["q_x"][-1, i],
                s["q_y"][-1, i],
                "rx",
                ms=10,
                mew=2,
                label=f"robot {run.failed_robot} stopped",
            )
        # a formation driving far along one axis would be a line at equal scale: stretch the
        # other axis then (the right panel shows the shape to scale)
        span = [np.nanmax(s[k]) - np.nanmin(s[k]) for k in ("q_x", "q_y")]
        to_scale = max(span) <= 4 * max(min(span), 1e-12)
        if to_scale:
            ax.set_aspect("equal", adjustable="datalim")
        ax.set_xlabel("x [m]")
        ax.set_ylabel("y [m]")
        ax.set_title(
            f"{run.scenario.name}: axle-centre paths, formation at times"
            + ("" if to_scale else "\n(x and y not to the same scale)"),
            fontsize=10,
        )
        bx.set_aspect("equal", adjustable="datalim")
        bx.set_xlabel("x - centroid [m]")
        bx.set_ylabel("y - centroid [m]")
        bx.set_title("formation shape (front ends) vs desired")
        for a in (ax, bx):
            a.grid(alpha=0.3)
        # below the paths: inside, it would hide the starts or the last formation
        ax.legend(fontsize=7, loc="upper center", bbox_to_anchor=(0.5, -0.12), ncol=3, frameon=False)
        bx.legend(fontsize=7, loc="best")
    fig.suptitle("True closed loop of law (24) (conventions' defaults)")
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    return fig


def plot_energy(run: Run, path: str | Path):
    """H(t) of (25) along the true loop, and dH/dt (the power H loses is -dH/dt).

    Returns
    -------
    matplotlib.figure.Figure
        The saved figure.
    """
    t, s = run.t, run.signals
    fig, (a, b) = _subplots(2, 1, figsize=(7.5, 6), sharex=True)
    a.semilogy(t, np.maximum(s["H"], 1e-300))
    a.set_ylabel("H [J]")
    a.grid(alpha=0.3, which="both")
    b.plot(t, -s["dHdt"], lw=0.9, label="-dH/dt (power lost by H)")
    b.set_yscale("symlog", linthresh=1e-8)
    pos = s["dHdt"] > 1e-9 * np.nanmax(np.abs(s["dHdt"]))  # above round-off
    if pos.any():
        b.plot(t[pos], -s["dHdt"][pos], "r.", ms=2, label="dH/dt > 0 (above round-off)")
    b.set_ylabel("-dH/dt [W]")
    b.set_xlabel("t [s]")
    b.grid(alpha=0.3)
    b.legend(fontsize=8)
    if run.failed_robot is not None and run.scenario.failure is not None:
        for ax in (a, b):
            ax.axvline(run.scenario.failure.time, c="r", lw=0.8, ls="--")
    fig.suptitle(
        f"{run.scenario.name}: H of (25) along the true loop; max dH/dt = {run.max_dHdt:.3g} W", fontsize=10
    )
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    return fig


def animate(run: Run, path: str | Path, frames: int = 80, fps: int = 10) -> None:
    """A GIF of the formation in a window that follows its centroid: robots as heading
    arrows with 2 s trails, front ends joined along the edges, the desired shape dotted."""
    from matplotlib.animation import FuncAnimation, PillowWriter

    s = run.signals
    ks = np.linspace(0, len(run.t) - 1, frames).round().astype(int)
    P = _desired(run)
    half = max(0.35, 1.3 * float(np.abs(P).max()) + 0.1)
    trail = max(1, round(2.0 / (run.t[1] - run.t[0])))
    g = run.scenario.graph_obj
    fig, ax = _subplots(figsize=(5.5, 5.5))

    def draw(n):
        ax.clear()
        k = ks[n]
        r = _front(run, k)
        cen = np.nanmean(r, 0)
        for h, tl in zip(g.head, g.tail, strict=True):
            ax.plot(
                [P[tl, 0] + cen[0], P[h, 0] + cen[0]], [P[tl, 1] + cen[1], P[h, 1] + cen[1]], "k:", lw=1.2
            )
        lo = max(0, k - trail)
        for i in range(run.scenario.robots):
            ax.plot(s["q_x"][lo : k + 1, i], s["q_y"][lo : k + 1, i], lw=0.8, color="0.6")
            ax.arrow(
                s["q_x"][k, i],
                s["q_y"][k, i],
                0.06 * np.cos(s["phi"][k, i]),
                0.06 * np.sin(s["phi"][k, i]),
                width=0.008,
                color="C0",
                length_includes_head=True,
            )
        _draw_formation(ax, run, k, "C3", None)
        ax.set_xlim(cen[0] - half, cen[0] + half)
        ax.set_ylim(cen[1] - half, cen[1] + half)
        ax.set_aspect("equal")
        ax.grid(alpha=0.3)
        ax.set_xlabel("x [m]")
        ax.set_ylabel("y [m]")
        ax.set_title(
            f"{run.scenario.name}, t = {run.t[k]:5.1f} s (window follows the centroid)\n"
            "arrows: robots; red: front ends along edges; dotted: desired z*",
            fontsize=9,
        )
        return []

    anim = FuncAnimation(fig, draw, frames=len(ks), blit=False)
    anim.save(str(path), writer=PillowWriter(fps=fps))
