"""Sweeps and Monte Carlo: run one case function over many parameter sets, in this process,
in a pool of processes, or on a Dask cluster; resumable through a directory of per-case
results.

The engine is generic (:func:`run_cases`): a case is a mapping of names to TOML-like values,
the case function maps a case to a mapping of results. :func:`grid` and :func:`seeds` build
case lists. A case that raises is reported in its row (``error``) without losing the others.
With ``store``, every finished case is written atomically as ``<id>.json`` (the id hashes the
case), and a restarted sweep skips the cases already stored.
"""

from __future__ import annotations

import hashlib
import itertools
import json
import os
import time
import traceback
from collections.abc import Callable, Iterable, Mapping, Sequence
from pathlib import Path
from typing import Any

from .errors import PHSymError

__all__ = ["SweepError", "case_id", "grid", "run_cases", "seeds", "sweep"]


class SweepError(PHSymError, ValueError):
    """A sweep specification that is not valid."""


def grid(**axes: Sequence[Any]) -> list[dict[str, Any]]:
    """The Cartesian product of the axes, in order.

    Examples
    --------
    >>> grid(kf_x=[1, 2], kc_x=[3])
    [{'kf_x': 1, 'kc_x': 3}, {'kf_x': 2, 'kc_x': 3}]
    """
    for k, v in axes.items():
        if isinstance(v, (str, bytes)) or not isinstance(v, Iterable) or not list(v):
            raise SweepError(f"grid axis {k!r}: expected a non-empty list of values, found {v!r}")
    keys = list(axes)
    return [
        dict(zip(keys, combo, strict=True)) for combo in itertools.product(*(list(axes[k]) for k in keys))
    ]


def seeds(n: int, seed: int, key: str = "noise.seed") -> list[dict[str, Any]]:
    """``n`` Monte Carlo cases with the seeds ``seed, seed + 1, ...`` under ``key``.

    Examples
    --------
    >>> seeds(3, 10)
    [{'noise.seed': 10}, {'noise.seed': 11}, {'noise.seed': 12}]
    """
    if not isinstance(n, int) or n < 1 or not isinstance(seed, int) or seed < 0:
        raise SweepError(f"seeds: expected n >= 1 and seed >= 0 (integers), found n={n!r}, seed={seed!r}")
    return [{key: seed + i} for i in range(n)]


def case_id(case: Mapping[str, Any]) -> str:
    """A stable id of a case (hash of its sorted JSON)."""
    text = json.dumps(dict(case), sort_keys=True, default=str)
    return hashlib.sha256(text.encode()).hexdigest()[:16]


def _run_one(fn: Callable[[Mapping], Mapping], case: Mapping) -> dict:
    start = time.perf_counter()
    try:
        out = dict(fn(dict(case)))
        row = {**case, **out, "error": None}
    except Exception as exc:  # a failing case is a row, not a lost sweep
        row = {
            **case,
            "error": f"{type(exc).__name__}: {exc}".strip(),
            "traceback": traceback.format_exc(limit=3),
        }
    row["wall_time"] = time.perf_counter() - start
    row["case_id"] = case_id(case)
    return row


def _store(row: dict, store: Path) -> None:
    tmp = store / f".{row['case_id']}.{os.getpid()}.tmp"
    tmp.write_text(json.dumps(row, default=float, indent=1))
    tmp.replace(store / f"{row['case_id']}.json")


def run_cases(
    fn: Callable[[Mapping], Mapping],
    cases: Sequence[Mapping[str, Any]],
    *,
    store: str | Path | None = None,
    workers: int = 1,
    client: Any = None,
    progress: bool = False,
) -> list[dict]:
    """Run ``fn`` on every case; return one row per case, in the order of ``cases``.

    Parameters
    ----------
    fn : picklable callable case -> mapping of results (a module-level function)
    cases : list of mappings (unique)
    store : directory for per-case results; cases found there are not run again
    workers : processes on this machine (1: in this process)
    client : a ``dask.distributed.Client`` or a scheduler address (``"tcp://host:port"``):
        run the cases on that cluster instead
    progress : show a progress bar

    Examples
    --------
    >>> rows = run_cases(lambda c: {"y": c["x"] ** 2}, grid(x=[1, 2, 3]))
    >>> [r["y"] for r in rows]
    [1, 4, 9]
    """
    ids = [case_id(c) for c in cases]
    if len(set(ids)) != len(ids):
        raise SweepError("cases: the list has duplicates")
    if not isinstance(workers, int) or workers < 1:
        raise SweepError(f"workers: expected an integer >= 1, found {workers!r}")
    done: dict[str, dict] = {}
    sdir = None
    if store is not None:
        sdir = Path(store)
        sdir.mkdir(parents=True, exist_ok=True)
        for i in ids:
            f = sdir / f"{i}.json"
            if f.exists():
                done[i] = json.loads(f.read_text())
                done[i]["resumed"] = True
    todo = [c for c, i in zip(cases, ids, strict=True) if i not in done]
    bar = None
    if progress:
        from tqdm import tqdm

        bar = tqdm(total=len(cases), initial=len(done), desc="sweep", unit="case")

    def finish(row: dict) -> None:
        row["resumed"] = False
        done[row["case_id"]] = row
        if sdir is not None:
            _store(row, sdir)
        if bar is not None:
            bar.update(1)

    try:
        if client is not None:
            from dask.distributed import Client, as_completed

            own = isinstance(client, str)
            cl = Client(client) if own else client
            try:
                futures = [cl.submit(_run_one, fn, c, pure=False) for c in todo]
                for fut in as_completed(futures):
                    finish(fut.result())
            finally:
                if own:
                    cl.close()
        elif workers == 1:
            for c in todo:
                finish(_run_one(fn, c))
        else:
            from concurrent.futures import ProcessPoolExecutor, as_completed

            with ProcessPoolExecutor(max_workers=workers) as ex:
                futs = [ex.submit(_run_one, fn, c) for c in todo]
                for fut in as_completed(futs):
                    finish(fut.result())
    finally:
        if bar is not None:
            bar.close()
    return [done[i] for i in ids]


sweep = run_cases  # ``ph.sweep(fn, cases, ...)``
