"""Figures of simulated scenarios: Fig. 2 (trajectories with formation shapes), Figs. 3-4
(phi, v_f, z_x, z_y over time, desired values dotted), H(t) with dH/dt, and an animation."""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

import numpy as np

from models.scenario import Run

__all__ = ["animate", "plot_energy", "plot_signals", "plot_trajectories"]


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


def plot_trajectories(runs: Sequence[Run], path: str | Path, times: Sequence[float] = (0, 5, 20, 60)) -> None:
    """Fig. 2: per run, the axle-centre paths with the formation (front ends joined along
    the edges) at ``times``, and beside it the formation shape relative to its centroid at
    the same times against the desired shape z* (dotted)."""
    import matplotlib

    fig, axes = _subplots(
        len(runs), 2, figsize=(10, 5.2 * len(runs)), squeeze=False, gridspec_kw={"width_ratios": [1, 1.2]}
    )
    cmap = matplotlib.colormaps["viridis"]
    for (ax, bx), run in zip(axes, runs, strict=True):
        s = run.signals
        for i in range(run.scenario.robots):
            ax.plot(s["q_x"][:, i], s["q_y"][:, i], lw=0.8, color="0.45")
        ts = [t for t in times if t <= run.t[-1]]
        for n, t in enumerate(ts):
            k = int(np.argmin(np.abs(run.t - t)))
            c = cmap(n / max(1, len(ts) - 1))
            _draw_formation(ax, run, k, c, f"t = {run.t[k]:g} s")
            r = _front(run, k)
            alive = ~np.isnan(r[:, 0])
            if run.failed_robot is not None and run.t[k] > run.scenario.failure.time:
                alive[run.failed_robot - 1] = False
            cen = r[alive].mean(0)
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
        ax.set_aspect("equal", adjustable="datalim")
        ax.set_xlabel("x [m]")
        ax.set_ylabel("y [m]")
        ax.set_title(f"{run.scenario.name}: axle-centre paths, formation at times")
        bx.set_aspect("equal", adjustable="datalim")
        bx.set_xlabel("x - centroid [m]")
        bx.set_ylabel("y - centroid [m]")
        bx.set_title("formation shape (front ends) vs desired")
        for a in (ax, bx):
            a.grid(alpha=0.3)
            a.legend(fontsize=7, loc="best")
    fig.suptitle("True closed loop of law (24) (conventions' defaults)")
    fig.tight_layout()
    fig.savefig(path, dpi=110)


def plot_signals(run: Run, path: str | Path) -> None:
    """Figs. 3-4: phi, v_f per robot; z_x, z_y per edge; desired values dotted."""
    sc, s, t = run.scenario, run.signals, run.t
    fig, axes = _subplots(4, 1, figsize=(7.5, 9.5), sharex=True)
    many = sc.robots > 6
    for i in range(sc.robots):
        lab = None if many else f"robot {i + 1}"
        axes[0].plot(t, s["phi"][:, i], lw=0.9, label=lab)
        axes[1].plot(t, s["v_f"][:, i], lw=0.9, label=lab)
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
        if run.failed_robot is not None:
            ax.axvline(sc.failure.time, c="r", lw=0.8, ls="--")
    axes[-1].set_xlabel("t [s]")
    met = ", ".join(f"{k} {'never' if v is None else f'{v:.3f} s'}" for k, v in run.met_at.items())
    fig.suptitle(
        f"{sc.name}: true closed loop of law ({sc.law})\nobjectives (1 %) met at: {met}", fontsize=10
    )
    fig.tight_layout()
    fig.savefig(path, dpi=110)


def plot_energy(run: Run, path: str | Path) -> None:
    """H(t) of (25) along the true loop, and dH/dt (the power H loses is -dH/dt)."""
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
    if run.failed_robot is not None:
        for ax in (a, b):
            ax.axvline(run.scenario.failure.time, c="r", lw=0.8, ls="--")
    fig.suptitle(
        f"{run.scenario.name}: H of (25) along the true loop; max dH/dt = {run.max_dHdt:.3g} W", fontsize=10
    )
    fig.tight_layout()
    fig.savefig(path, dpi=110)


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
