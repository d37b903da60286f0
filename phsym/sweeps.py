"""Sweeps and Monte Carlo: run one case function over many parameter sets, in this process,
in a pool of processes, or on a Dask cluster; resumable through a directory of per-case
results.

The engine is generic (:func:`run_cases`): a case is a mapping of names to TOML-like values,
the case function maps a case to a mapping of results. :func:`grid` and :func:`seeds` build
case lists. A case that raises is reported in its row (``error``) without losing the others.
With ``store``, every finished case is written atomically as ``<id>.json`` (the id hashes the
case with everything else its result depends on: the case function and its bound arguments,
the phsym version and the caller's ``context``), and a restarted sweep skips the cases
already stored with a result; failed cases run again.
"""

from __future__ import annotations

import functools
import hashlib
import itertools
import json
import os
import sys
import time
import traceback
import warnings
from collections.abc import Callable, Iterable, Mapping, Sequence
from pathlib import Path
from typing import Any

from .errors import PHSymError, PHSymWarning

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


def _fn_identity(fn: Callable) -> Any:
    """What names a case function: module and qualified name; a ``functools.partial`` adds
    its bound arguments (``scenario_case(spec, base)``)."""
    if isinstance(fn, functools.partial):
        return {"fn": _fn_identity(fn.func), "args": list(fn.args), "keywords": dict(fn.keywords)}
    return f"{getattr(fn, '__module__', '?')}.{getattr(fn, '__qualname__', type(fn).__qualname__)}"


def case_id(case: Mapping[str, Any], context: Any = None) -> str:
    """A stable id of a case: the hash of its values and of ``context``, everything else its
    result depends on (:func:`run_cases` passes the case function, its bound arguments, the
    phsym version and the caller's ``context``, e.g. the scenario file's contents).

    Examples
    --------
    >>> case_id({"x": 1}) == case_id({"x": 1}) != case_id({"x": 1}, {"scenario": "other"})
    True
    """
    text = json.dumps({"case": dict(case), "context": context}, sort_keys=True, default=str)
    return hashlib.sha256(text.encode()).hexdigest()[:16]


def _run_one(fn: Callable[[Mapping], Mapping], case: Mapping, cid: str) -> dict:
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
    row["case_id"] = cid
    return row


def _store(row: dict, store: Path) -> None:
    tmp = store / f".{row['case_id']}.{os.getpid()}.tmp"
    tmp.write_text(json.dumps(row, default=float, indent=1))
    tmp.replace(store / f"{row['case_id']}.json")


def _load_stored(f: Path, cid: str) -> dict | None:
    """A stored row to resume from, or None (run the case): no file, a failed case (retried),
    or a file that is empty, corrupt or of another case (warned about by name)."""
    if not f.exists():
        return None
    try:
        row = json.loads(f.read_text())
        if not isinstance(row, dict) or row.get("case_id") != cid:
            raise ValueError(f"not the result of case {cid}")
    except (ValueError, OSError, UnicodeDecodeError) as exc:
        warnings.warn(
            f"sweep store: {f} is not a valid case result ({type(exc).__name__}: {exc}); running the case "
            "again",
            PHSymWarning,
            stacklevel=3,
        )
        return None
    if row.get("error") is not None:
        return None  # a failed case is retried, not served from the store
    return row


_WATCH_PERIOD = 0.5  # seconds between the worker's checks that its parent is alive


def _die_with_parent(parent: int) -> None:
    """Process-pool initializer: the worker exits when the sweep's process dies (kill -9
    included). Linux: ``prctl(PR_SET_PDEATHSIG, SIGKILL)``; everywhere: a daemon thread that
    exits the worker once it is re-parented or ``parent`` is gone."""
    import threading

    ppid = os.getppid()
    if sys.platform.startswith("linux"):
        try:
            import ctypes
            import signal

            libc = ctypes.CDLL(None, use_errno=True)
            libc.prctl(1, int(signal.SIGKILL), 0, 0, 0)  # PR_SET_PDEATHSIG = 1
        except (OSError, AttributeError):  # pragma: no cover - no prctl: the watchdog remains
            pass

    def orphaned() -> bool:  # re-parented (fork: the parent died), or the sweep's process is gone
        if os.getppid() != ppid:
            return True
        try:
            os.kill(parent, 0)
        except ProcessLookupError:
            return True
        except PermissionError:  # pragma: no cover - alive, another user's pid
            pass
        return False

    if orphaned():  # the parent died before prctl took effect
        os._exit(1)

    def watch() -> None:
        while not orphaned():
            time.sleep(_WATCH_PERIOD)
        os._exit(1)

    threading.Thread(target=watch, name="phsym-sweep-parent-watchdog", daemon=True).start()


def _connect(client: Any, timeout: float) -> tuple[Any, bool]:
    """A ``dask.distributed.Client`` (given, or connected to the address within ``timeout``
    seconds) and whether it is ours to close. Dask's own timeout does not cover a listener
    that accepts and never answers, so the connection is made in a thread and abandoned."""
    if not isinstance(client, str):
        return client, False
    import threading

    from dask.distributed import Client

    box: dict[str, Any] = {}

    def connect() -> None:
        try:
            # never the process-wide default: an abandoned attempt would leave it set
            box["client"] = Client(client, timeout=timeout, set_as_default=False)
        except BaseException as exc:  # reported below
            box["error"] = exc

    th = threading.Thread(target=connect, name="phsym-dask-connect", daemon=True)
    th.start()
    th.join(timeout + 1.0)
    if "client" in box:
        return box["client"], True
    why = f"{type(box['error']).__name__}: {box['error']}" if "error" in box else "no answer"
    raise SweepError(
        f"scheduler {client!r}: no Dask scheduler answered within {timeout:g} s ({why}); check the "
        "address (tcp://host:port) and that `dask scheduler` runs there"
    )


def _run_dask(
    cl: Any,
    fn: Callable,
    todo: Sequence[tuple[Mapping, str]],
    finish: Callable[[dict], None],
    no_worker_timeout: float,
) -> None:
    """Submit the cases, collect them as they finish; a case whose task failed (a killed
    worker) becomes an error row; no worker alive for ``no_worker_timeout`` s is an error."""
    from dask.distributed import TimeoutError as DaskTimeout
    from dask.distributed import wait

    futures = {cl.submit(_run_one, fn, c, cid, pure=False): (c, cid) for c, cid in todo}
    pending = set(futures)
    alone_since: float | None = None
    poll = min(1.0, no_worker_timeout / 4)
    while pending:
        try:
            done, pending = wait(pending, timeout=poll, return_when="FIRST_COMPLETED")
        except (TimeoutError, DaskTimeout):
            done = set()
        for fut in done:
            c, cid = futures[fut]
            if fut.status == "finished":
                finish(fut.result())
            else:  # the task itself failed (e.g. KilledWorker): the case's row says so
                exc = fut.exception()
                finish({**c, "error": f"{type(exc).__name__}: {exc}", "wall_time": 0.0, "case_id": cid})
        if done or not pending:
            alone_since = None
            continue
        if cl.scheduler_info().get("workers"):
            alone_since = None
        elif alone_since is None:
            alone_since = time.monotonic()
        elif time.monotonic() - alone_since > no_worker_timeout:
            cl.cancel(list(pending))
            raise SweepError(
                f"dask: no worker alive at {cl.scheduler.address} for {no_worker_timeout:g} s with "
                f"{len(pending)} cases unfinished; the finished cases are kept (in the store, if any)"
            )


def run_cases(
    fn: Callable[[Mapping], Mapping],
    cases: Sequence[Mapping[str, Any]],
    *,
    store: str | Path | None = None,
    workers: int = 1,
    client: Any = None,
    progress: bool = False,
    context: Any = None,
    connect_timeout: float = 10.0,
    no_worker_timeout: float = 60.0,
) -> list[dict]:
    """Run ``fn`` on every case; return one row per case, in the order of ``cases``.

    Parameters
    ----------
    fn : picklable callable case -> mapping of results (a module-level function)
    cases : list of mappings (unique)
    store : directory for per-case results; cases found there are not run again, except those
        that failed (retried) and files that are empty or corrupt (warned about, run again)
    workers : processes on this machine (1: in this process); they exit when this process dies
    client : a ``dask.distributed.Client`` or a scheduler address (``"tcp://host:port"``):
        run the cases on that cluster instead
    progress : show a progress bar
    context : JSON-like value naming everything else a case's result depends on (for a
        scenario sweep: the scenario's contents and the base overrides); part of each case's
        id with ``fn`` (and its bound arguments) and the phsym version, so a store never serves
        the result of another sweep
    connect_timeout : seconds to wait for a scheduler at the address ``client``
    no_worker_timeout : seconds a Dask cluster may have no worker while cases are pending

    Examples
    --------
    >>> rows = run_cases(lambda c: {"y": c["x"] ** 2}, grid(x=[1, 2, 3]))
    >>> [r["y"] for r in rows]
    [1, 4, 9]
    """
    from . import __version__

    if not isinstance(workers, int) or workers < 1:
        raise SweepError(f"workers: expected an integer >= 1, found {workers!r}")
    for name, v in (("connect_timeout", connect_timeout), ("no_worker_timeout", no_worker_timeout)):
        if isinstance(v, bool) or not isinstance(v, (int, float)) or not v > 0:
            raise SweepError(f"{name}: expected a positive number of seconds, found {v!r}")
    ctx = {"fn": _fn_identity(fn), "phsym": __version__, "context": context}
    if len({case_id(c) for c in cases}) != len(cases):
        raise SweepError("cases: the list has duplicates")
    ids = [case_id(c, ctx) for c in cases]
    done: dict[str, dict] = {}
    sdir = None
    if store is not None:
        sdir = Path(store)
        sdir.mkdir(parents=True, exist_ok=True)
        for i in ids:
            row = _load_stored(sdir / f"{i}.json", i)
            if row is not None:
                done[i] = {**row, "resumed": True}
    todo = [(c, i) for c, i in zip(cases, ids, strict=True) if i not in done]
    bar = None
    if progress:
        from tqdm.auto import tqdm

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
            cl, own = _connect(client, connect_timeout)
            try:
                _run_dask(cl, fn, todo, finish, no_worker_timeout)
            finally:
                if own:
                    cl.close()
        elif workers == 1:
            for c, i in todo:
                finish(_run_one(fn, c, i))
        else:
            from concurrent.futures import ProcessPoolExecutor, as_completed

            with ProcessPoolExecutor(
                max_workers=workers, initializer=_die_with_parent, initargs=(os.getpid(),)
            ) as ex:
                futs = [ex.submit(_run_one, fn, c, i) for c, i in todo]
                for fut in as_completed(futs):
                    finish(fut.result())
    finally:
        if bar is not None:
            bar.close()
    return [done[i] for i in ids]


sweep = run_cases  # ``ph.sweep(fn, cases, ...)``
