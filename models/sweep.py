"""Scenario sweeps: gains over a grid, noise seeds for Monte Carlo, with :mod:`phsym.sweep`.

Every case of a sweep loads the same scenario with its overrides (``--set`` semantics) and
runs it; the closed loop's template is the same for every case (gains and seeds are run-time
parameters and states), so the C kernel is generated and compiled once per process and
reused (the build cache then serves every further process).
"""

from __future__ import annotations

import csv
import hashlib
import json
from collections.abc import Mapping, Sequence
from functools import partial
from pathlib import Path
from typing import Any

import numpy as np

import phsym as ph
from phsym.models.scenario import load_scenario, run_scenario, scenario_path

__all__ = ["plot_sweep", "run_sweep", "scenario_case", "write_table"]


def _override(key: str, value: Any) -> str:
    return f"{key}={json.dumps(value) if isinstance(value, (list, str)) else value!r}"


def scenario_case(spec: str, base: Sequence[str], case: Mapping[str, Any]) -> dict:
    """Run scenario ``spec`` with the ``base`` overrides and the case's values; the row fields:
    met_at and final error per objective, max dH/dt, simulated seconds."""
    sc = load_scenario(spec, [*base, *(_override(k, v) for k, v in case.items())])
    run = run_scenario(sc)
    row: dict[str, Any] = {}
    for k in ("heading", "velocity", "formation"):
        row[f"{k}_met_at"] = run.met_at[k]
        row[f"{k}_final_error"] = run.final_error[k]
    row["max_dHdt"] = run.max_dHdt
    row["simulated_s"] = sc.t_final
    return row


def run_sweep(
    spec: str,
    cases: Sequence[Mapping[str, Any]],
    base: Sequence[str] = (),
    *,
    store: str | Path | None = None,
    workers: int = 1,
    client: Any = None,
    progress: bool = False,
    **options: Any,
) -> list[dict]:
    """:func:`phsym.sweeps.run_cases` of :func:`scenario_case` for scenario ``spec``; a case's
    id (its file in ``store``) covers the scenario file's contents, ``base``, the case's
    values and the phsym version, so another scenario or other base overrides never resume
    from this sweep's results. ``options``: ``connect_timeout``, ``no_worker_timeout``.

    Examples
    --------
    >>> rows = run_sweep("triangle", ph.grid(kf_x=[2.0, 4.0]), ["t_final=1", "report_times=[0, 1]"])
    >>> [r["error"] for r in rows], all(r["heading_final_error"] > 0 for r in rows)
    ([None, None], True)
    """
    load_scenario(spec, list(base))  # fail early on a bad scenario or base override
    fn = partial(scenario_case, str(spec), tuple(base))
    # the store keys every case on the scenario's contents and the base overrides as well
    text = scenario_path(spec).read_bytes()
    context = {"scenario": hashlib.sha256(text).hexdigest(), "base": list(base)}
    return ph.sweep(
        fn, cases, store=store, workers=workers, client=client, progress=progress, context=context, **options
    )


COLUMNS = (
    "heading_met_at",
    "velocity_met_at",
    "formation_met_at",
    "heading_final_error",
    "velocity_final_error",
    "formation_final_error",
    "max_dHdt",
    "wall_time",
    "error",
)


def write_table(rows: Sequence[Mapping], path: str | Path, keys: Sequence[str]) -> None:
    """One row per case: the case's keys, then :data:`COLUMNS` (CSV; empty cell = null)."""
    with open(path, "w", newline="") as fh:
        w = csv.writer(fh)
        w.writerow([*keys, *COLUMNS])
        for r in rows:
            w.writerow([*(r.get(k) for k in keys), *("" if r.get(c) is None else r.get(c) for c in COLUMNS)])


def plot_sweep(rows: Sequence[Mapping], keys: Sequence[str], path: str | Path, title: str = "") -> None:
    """Two grid axes: heat maps of the formation's final error and the heading's settle time;
    one axis or seeds: the distributions of the final errors."""
    from matplotlib.figure import Figure  # no pyplot: the caller's backend is left alone

    ok = [r for r in rows if r.get("error") is None]
    if len(keys) == 2 and not any(k.endswith("seed") for k in keys):
        a, b = keys
        xs = sorted({r[a] for r in rows})
        ys = sorted({r[b] for r in rows})
        fig = Figure(figsize=(11, 4.5))
        axes = fig.subplots(1, 2)
        for ax, col, lab in (
            (axes[0], "formation_final_error", "formation final error [m]"),
            (axes[1], "heading_met_at", "heading objective met at [s] (blank: never)"),
        ):
            Z = np.full((len(ys), len(xs)), np.nan)
            for r in ok:
                v = r.get(col)
                Z[ys.index(r[b]), xs.index(r[a])] = np.nan if v is None else v
            im = ax.imshow(Z, origin="lower", aspect="auto", cmap="viridis")
            ax.set_xticks(range(len(xs)), [f"{v:g}" for v in xs])
            ax.set_yticks(range(len(ys)), [f"{v:g}" for v in ys])
            ax.set_xlabel(a)
            ax.set_ylabel(b)
            ax.set_title(lab, fontsize=10)
            for (i, j), v in np.ndenumerate(Z):
                if np.isfinite(v):
                    ax.text(j, i, f"{v:.3g}", ha="center", va="center", fontsize=7, color="w")
            fig.colorbar(im, ax=ax)
    else:
        fig = Figure(figsize=(12, 4))
        axes = fig.subplots(1, 3)
        for ax, k in zip(axes, ("heading", "velocity", "formation"), strict=True):
            vals = [r[f"{k}_final_error"] for r in ok]
            ax.hist(vals, bins=min(30, max(5, len(vals) // 5)), color="C0", alpha=0.8)
            met = sum(r[f"{k}_met_at"] is not None for r in ok)
            ax.set_title(f"{k}: final error (met in {met}/{len(ok)} cases)", fontsize=9)
            ax.set_xlabel("final error")
            ax.tick_params(axis="x", labelrotation=30)
    fig.suptitle(title or f"sweep of {len(rows)} cases ({len(rows) - len(ok)} failed)", fontsize=10)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
