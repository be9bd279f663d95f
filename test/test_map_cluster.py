"""A parameter map on a real Dask cluster: a scheduler and two workers started as separate processes
on 127.0.0.1; one worker is killed mid-map; the map must still complete and equal the process
pool's bit for bit.  Every child runs in its own process group with faulthandler on SIGUSR1, so a
hang shows its Python stacks in the failure before it is killed (ros_peers helpers)."""
from __future__ import annotations

import os
import re
import signal
import socket
import sys
import time
from pathlib import Path

import numpy as np

from ros_peers import NodeProcess, run_or_dump

REPO = Path(__file__).resolve().parents[1]
FIELDS = ("motion", "period", "max_exponent", "attractors")
# a dask CLI (scheduler / worker) with the stack-dump handler registered first
DASK = ("import faulthandler, signal, sys; faulthandler.register(signal.SIGUSR1, all_threads=True); "
        "from distributed.cli.dask_{0} import main; sys.argv[0] = 'dask-{0}'; main()")
MAP_ARGS = ["map", "--num1", "24", "--num2", "12", "--range1", "0.3", "1.9", "--tile", "3",
            "--steps-per-period", "200", "--transient", "150", "--record", "32", "--periods", "150", "--ics", "3"]


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def _env() -> dict:
    return {**os.environ, "PYTHONPATH": str(REPO), "PYTHONFAULTHANDLER": "1",
            "DASK_DISTRIBUTED__SCHEDULER__ALLOWED_FAILURES": "5"}


def _gear_sim(*args: str) -> list[str]:
    return [sys.executable, "-m", "gear_sim.cli", *args]


def _arrays(folder: Path) -> dict[str, np.ndarray]:
    return {k: np.load(folder / f"{k}.npy") for k in FIELDS}


def test_a_map_survives_a_killed_worker_and_equals_the_pool_bit_for_bit(tmp_path):
    ref = run_or_dump(_gear_sim(*MAP_ARGS, "--workers", "2", "--out", str(tmp_path / "pool"), "--quiet"),
                      timeout=300, env=_env(), cwd=str(REPO))
    assert ref.returncode == 0, ref.stderr
    port = _free_port()
    address = f"tcp://127.0.0.1:{port}"
    procs: list[NodeProcess] = []
    try:
        sched = NodeProcess("scheduler", [sys.executable, "-c", DASK.format("scheduler"), "--host", "127.0.0.1",
                                          "--port", str(port), "--no-dashboard"], _env(), tmp_path)
        procs.append(sched)
        sched.wait_for(r"Scheduler at:", timeout=60)
        for k in range(2):
            w = NodeProcess(f"worker{k}", [sys.executable, "-c", DASK.format("worker"), address, "--nthreads", "1",
                                           "--no-nanny", "--no-dashboard", "--name", f"w{k}", "--host", "127.0.0.1"],
                            _env(), tmp_path, cwd=REPO)
            procs.append(w)
            w.wait_for(r"Registered to", timeout=60)
        out = tmp_path / "dask"
        run = NodeProcess("map", _gear_sim(*MAP_ARGS, "--scheduler", address, "--out", str(out)), _env(), tmp_path,
                          cwd=REPO)
        procs.append(run)
        # kill worker 1 (SIGKILL, its whole process group) once the first tiles are in
        end = time.monotonic() + 240
        while len(list((out / "tiles").glob("tile_*.npz"))) < 3:
            assert run.proc.poll() is None, run.text()[-4000:]
            assert time.monotonic() < end, f"no tiles within 240 s:\n{run.text()[-4000:]}"
            time.sleep(0.05)
        n_before = len(list((out / "tiles").glob("tile_*.npz")))
        procs[2].send(signal.SIGKILL)
        assert procs[2].proc.wait(10) == -signal.SIGKILL
        assert run.wait(300) == 0, run.text()[-4000:]
        text = run.text()
        assert n_before < 32, "the map was over before the worker was killed; make it bigger"
        assert "32 tiles computed, 0 reused" in text and "map omega x fe: 288/288" in text  # progress lines
        got, want = _arrays(out), _arrays(tmp_path / "pool")
        for k in FIELDS:
            np.testing.assert_array_equal(got[k], want[k], err_msg=k)
        assert (out / "map.png").stat().st_size > 10_000
        # the scheduler saw the worker go; the other one is still there and did the rest
        assert procs[1].proc.poll() is None
        assert re.search(r"Remove worker .*name: w1", sched.text()), sched.text()[-3000:]
        print(f"worker killed after {n_before} of 32 tiles")
    finally:
        for p in reversed(procs):
            p.stop(signal.SIGTERM, timeout=10)


def test_an_unreachable_scheduler_is_named_and_exits_non_zero(tmp_path):
    port = _free_port()  # nothing listens there
    r = run_or_dump(_gear_sim(*MAP_ARGS, "--scheduler", f"tcp://127.0.0.1:{port}", "--scheduler-timeout", "2",
                              "--out", str(tmp_path)),
                    timeout=120, env=_env(), cwd=str(REPO))
    assert r.returncode == 2
    assert f"--scheduler tcp://127.0.0.1:{port}: cannot reach the Dask scheduler within 2 s" in r.stderr
