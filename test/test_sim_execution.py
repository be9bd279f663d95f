"""gear_sim.execution: every backend gives the same results, in task order; bad settings are named."""
from __future__ import annotations

import argparse
import os

import numpy as np
import pytest

from gear_sim.execution import (Backend, BackendError, add_backend_arguments, as_backend,
                                backend_from_args, map_tasks)


def _square_after(i: int, delay_s: float) -> tuple[int, float]:
    import time
    time.sleep(delay_s)
    return i, float(i) ** 2


def _tasks(n: int) -> list[tuple]:
    # later tasks finish first on a parallel backend: the order must still be the tasks'
    return [(i, 0.02 * (n - i)) for i in range(n)]


@pytest.mark.parametrize("backend", [Backend("serial"), Backend("pool", workers=2)], ids=["serial", "pool"])
def test_results_come_back_in_task_order_with_progress(backend):
    seen = []
    out = map_tasks(_square_after, _tasks(6), backend=backend, progress=seen.append, weights=[1, 2, 3, 4, 5, 6])
    assert out == [(i, float(i) ** 2) for i in range(6)]
    assert sorted(seen) == [1, 2, 3, 4, 5, 6]


def test_dask_local_cluster_equals_the_pool_for_a_sweep():
    from gear_sim.analysis.orbit import orbit_diagram
    from gear_sim.model import GEAR_PAIR
    values = np.linspace(0.2, 2.0, 40)
    kw = dict(n_transient=20, n_record=8, steps_per_period=64)
    ref = orbit_diagram(GEAR_PAIR, "omega", values, workers=1, **kw).points
    got = orbit_diagram(GEAR_PAIR, "omega", values, backend=Backend("dask", workers=2, scheduler="local"), **kw).points
    np.testing.assert_array_equal(got, ref)


def _parent_marker() -> object:
    import gear_sim.execution as ex
    return getattr(ex, "_parent_marker", None)


def test_local_dask_workers_are_forked_with_this_process_s_modules(monkeypatch):
    """A LocalCluster's workers inherit this process's loaded modules (and so its compiled kernels): a
    value set here on a module is there in every worker, which a freshly spawned interpreter would not have."""
    import gear_sim.execution as ex
    marker = ("set in the parent", os.getpid())
    monkeypatch.setattr(ex, "_parent_marker", marker, raising=False)
    got = map_tasks(_parent_marker, [()] * 4, backend=Backend("dask", workers=2, scheduler="local"))
    assert got == [marker] * 4


def _args(*argv: str) -> argparse.Namespace:
    p = argparse.ArgumentParser()
    add_backend_arguments(p)
    return p.parse_args(list(argv))


def test_arguments_build_the_backend_they_name():
    assert backend_from_args(_args()) == Backend("pool")
    assert backend_from_args(_args("--workers", "1")) == Backend("serial")
    assert backend_from_args(_args("--workers", "3")) == Backend("pool", workers=3)
    assert backend_from_args(_args("--dask", "local", "--workers", "2")) == Backend("dask", 2, "local")
    assert backend_from_args(_args("--scheduler", "tcp://127.0.0.1:8786")).scheduler == "tcp://127.0.0.1:8786"


@pytest.mark.parametrize("argv, words", [
    (("--workers", "0"), "--workers must be >= 1"),
    (("--scheduler", "127.0.0.1:8786"), "tcp://HOST:PORT"),
    (("--scheduler", "tcp://127.0.0.1:1", "--dask", "local"), "not both"),
])
def test_inconsistent_arguments_are_refused_naming_them(argv, words):
    with pytest.raises(BackendError, match=words):
        backend_from_args(_args(*argv))


def test_bad_backends_are_refused_naming_the_setting():
    with pytest.raises(BackendError, match="backend must be one of"):
        Backend("threads")
    with pytest.raises(BackendError, match="workers must be an integer >= 1"):
        Backend("pool", workers=0)
    with pytest.raises(BackendError, match="needs scheduler"):
        Backend("dask")
    with pytest.raises(BackendError, match="workers must be >= 1"):
        as_backend(None, workers=0)


def test_an_unreachable_scheduler_is_named():
    with pytest.raises(BackendError, match=r"--scheduler tcp://127.0.0.1:9: cannot reach the Dask scheduler "
                                           r"within 1 s .*--scheduler-timeout gives it longer"):
        map_tasks(_square_after, _tasks(2), backend=Backend("dask", scheduler="tcp://127.0.0.1:9",
                                                            connect_timeout_s=1.0))
    with pytest.raises(BackendError, match=r"--scheduler-timeout must be a finite number of seconds > 0, got 0"):
        Backend("dask", scheduler="tcp://127.0.0.1:9", connect_timeout_s=0)
