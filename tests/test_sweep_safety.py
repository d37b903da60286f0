"""Sweep safety (issue 17): store keys that cover everything a result depends on, failed
cases retried, corrupt case files reported and re-run, exit codes, duplicate grid keys,
pool workers that die with the sweep, Dask schedulers that do not answer or lose every
worker (all on 127.0.0.1, bounded in time)."""

from __future__ import annotations

import os
import signal
import socket
import subprocess
import sys
import textwrap
import threading
import time
from pathlib import Path

import pytest

import phsym as ph
from phsym.cli import main
from phsym.models.sweep import run_sweep

SHORT = ["t_final=1", "report_times=[0, 1]", "integrator=c_implicit"]


def _square(case):
    return {"y": case["x"] ** 2}


# ---------------------------------------------------------------------------- the store


def test_another_base_or_scenario_does_not_resume(tmp_path):
    cases = [{"kf_x": 2.0}]
    a = run_sweep("triangle", cases, SHORT, store=tmp_path)
    b = run_sweep("triangle", cases, [*SHORT[1:], "t_final=3", "report_times=[0, 3]"], store=tmp_path)
    c = run_sweep("line", cases, SHORT, store=tmp_path)
    again = run_sweep("triangle", cases, SHORT, store=tmp_path)
    assert [r["resumed"] for r in (a[0], b[0], c[0], again[0])] == [False, False, False, True]
    assert len({r["case_id"] for r in (a[0], b[0], c[0])}) == 3
    assert len({r["formation_final_error"] for r in (a[0], b[0], c[0])}) == 3  # three results
    assert again[0]["formation_final_error"] == a[0]["formation_final_error"]
    assert len(list(tmp_path.glob("*.json"))) == 3


def test_the_case_function_and_context_are_part_of_the_id(tmp_path):
    ph.sweep(_square, [{"x": 2}], store=tmp_path)
    other = ph.sweep(lambda c: {"y": -c["x"]}, [{"x": 2}], store=tmp_path)
    assert other[0]["resumed"] is False and other[0]["y"] == -2
    ctx = ph.sweep(_square, [{"x": 2}], store=tmp_path, context={"model": "v2"})
    assert ctx[0]["resumed"] is False
    assert ph.sweep(_square, [{"x": 2}], store=tmp_path, context={"model": "v2"})[0]["resumed"] is True


def test_a_failed_case_is_retried_on_resume(tmp_path):
    flag = tmp_path / "ready"

    def flaky(case):
        if not flag.exists():
            raise RuntimeError("not ready")
        return {"y": case["x"]}

    store = tmp_path / "s"
    first = ph.sweep(flaky, [{"x": 1}], store=store)
    assert first[0]["error"] == "RuntimeError: not ready"
    flag.touch()
    second = ph.sweep(flaky, [{"x": 1}], store=store)
    assert second[0]["resumed"] is False and second[0]["error"] is None and second[0]["y"] == 1
    assert ph.sweep(flaky, [{"x": 1}], store=store)[0]["resumed"] is True


@pytest.mark.parametrize("content", ["", "{not json", "[1, 2]", '{"case_id": "0000000000000000"}'])
def test_a_corrupt_case_file_is_reported_and_run_again(tmp_path, content):
    rows = ph.sweep(_square, [{"x": 3}], store=tmp_path)
    f = tmp_path / f"{rows[0]['case_id']}.json"
    f.write_text(content)
    with pytest.warns(ph.PHSymWarning, match=rf"sweep store: .*{f.name} is not a valid case result"):
        again = ph.sweep(_square, [{"x": 3}], store=tmp_path)
    assert again[0]["resumed"] is False and again[0]["y"] == 9
    assert ph.sweep(_square, [{"x": 3}], store=tmp_path)[0]["resumed"] is True  # rewritten


def test_cli_sweep_exit_codes_and_duplicate_grid_keys(tmp_path, capsys):
    base = ["--set", "t_final=1", "--set", "report_times=[0, 1]"]
    out = tmp_path / "dup"
    assert (
        main(["sweep", "triangle", "--grid", "kf_x=1,2", "--grid", "kf_x=3", "--out", str(out), *base]) == 3
    )
    assert "--grid kf_x: given twice" in capsys.readouterr().err
    assert not out.exists()
    bad = tmp_path / "bad"
    assert main(["sweep", "triangle", "--grid", "noise.std=-1,-2", "--out", str(bad), *base]) == 1
    io = capsys.readouterr()
    assert "all 2 cases failed" in io.err and "noise.std: expected a number >= 0" in io.out


# ---------------------------------------------------------------------------- process pool

POOL_SCRIPT = """
import os, sys, time
import phsym as ph

def slow(case):
    (PIDS / str(os.getpid())).touch()
    time.sleep(60)
    return {{}}

PIDS = __import__("pathlib").Path({pids!r})
if __name__ == "__main__":
    ph.sweep(slow, ph.grid(x=list(range(6))), workers=2)
"""


def _gone(pid: int) -> bool:
    try:
        with open(f"/proc/{pid}/status") as fh:
            state = next(line for line in fh if line.startswith("State:"))
        return "Z" in state.split()[1]  # a zombie is dead (its new parent reaps it)
    except (FileNotFoundError, StopIteration):
        return True


@pytest.mark.skipif(not sys.platform.startswith("linux"), reason="reads /proc")
def test_pool_workers_die_with_a_killed_parent(tmp_path):
    pids = tmp_path / "pids"
    pids.mkdir()
    script = tmp_path / "pool.py"
    script.write_text(textwrap.dedent(POOL_SCRIPT.format(pids=str(pids))))
    env = {**os.environ, "PYTHONPATH": os.pathsep.join(sys.path)}
    proc = subprocess.Popen([sys.executable, str(script)], env=env)
    try:
        deadline = time.monotonic() + 60
        while len(list(pids.iterdir())) < 2 and time.monotonic() < deadline:
            time.sleep(0.1)
        workers = [int(p.name) for p in pids.iterdir()]
        assert len(workers) == 2, "the two workers did not start"
        os.kill(proc.pid, signal.SIGKILL)
        proc.wait(timeout=10)
        deadline = time.monotonic() + 5
        while not all(_gone(w) for w in workers) and time.monotonic() < deadline:
            time.sleep(0.1)
        alive = [w for w in workers if not _gone(w)]
        assert not alive, f"workers {alive} outlived their parent"
    finally:
        if proc.poll() is None:
            proc.kill()
        for w in [int(p.name) for p in pids.iterdir()]:
            if not _gone(w):
                os.kill(w, signal.SIGKILL)


# ---------------------------------------------------------------------------- Dask


@pytest.fixture
def silent_listener():
    """A TCP listener on 127.0.0.1 that accepts connections and never says a word."""
    srv = socket.socket()
    srv.bind(("127.0.0.1", 0))
    srv.listen(8)
    conns = []

    def accept():
        while True:
            try:
                conns.append(srv.accept()[0])
            except OSError:
                return

    threading.Thread(target=accept, daemon=True).start()
    yield f"tcp://127.0.0.1:{srv.getsockname()[1]}"
    srv.close()
    for c in conns:
        c.close()


def test_a_silent_listener_is_not_a_scheduler(silent_listener):
    pytest.importorskip("dask.distributed")
    t0 = time.monotonic()
    with pytest.raises(
        ph.SweepError, match=r"scheduler 'tcp://127.0.0.1:\d+': no Dask scheduler answered within 2 s"
    ):
        ph.sweep(_square, [{"x": 1}], client=silent_listener, connect_timeout=2)
    assert time.monotonic() - t0 < 10
    # the abandoned connection attempt must not make Dask's distributed scheduler the
    # process-wide default (it did: later dask/xarray computations then failed, "no Client")
    import dask

    assert dask.config.get("scheduler", None) != "dask.distributed"


def test_a_closed_port_fails_fast_with_a_clear_message():
    pytest.importorskip("dask.distributed")
    t0 = time.monotonic()
    with pytest.raises(ph.SweepError, match=r"scheduler 'tcp://127.0.0.1:1': no Dask scheduler answered"):
        ph.sweep(_square, [{"x": 1}], client="tcp://127.0.0.1:1", connect_timeout=2)
    assert time.monotonic() - t0 < 10


def _nap(case):
    time.sleep(1.0)
    return {"y": case["x"]}


def test_a_cluster_without_workers_fails_instead_of_waiting(tmp_path):
    distributed = pytest.importorskip("dask.distributed")
    with (
        distributed.LocalCluster(
            n_workers=1, threads_per_worker=1, host="127.0.0.1", dashboard_address=None
        ) as cl,
        distributed.Client(cl) as client,
    ):

        def kill_workers_after_the_first_case() -> None:
            deadline = time.monotonic() + 30
            while not list(tmp_path.glob("*.json")) and time.monotonic() < deadline:
                time.sleep(0.05)
            cl.scale(0)

        threading.Thread(target=kill_workers_after_the_first_case, daemon=True).start()
        t0 = time.monotonic()
        with pytest.raises(
            ph.SweepError, match=r"dask: no worker alive at .* for 2 s with \d+ cases unfinished"
        ):
            ph.sweep(_nap, ph.grid(x=list(range(8))), client=client, store=tmp_path, no_worker_timeout=2)
        assert time.monotonic() - t0 < 45
    assert 1 <= len(list(Path(tmp_path).glob("*.json"))) < 8  # the finished cases are kept
