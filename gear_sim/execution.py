"""Where independent tasks run: this process, a local process pool, or a Dask cluster.

An analysis cuts its work into tasks (a batch of lanes, a tile of a map, a
block of Monte Carlo draws) whose results depend only on their inputs.  This
module runs those tasks on one of three backends and hands the results back
in task order, so that a result never depends on the backend or on the number
of workers:

- ``Backend("pool", workers=n)``: the built-in process pool (the default; one
  worker per CPU), forked so that compiled kernels are inherited;
- ``Backend("serial")``: this process (what ``workers=1`` means);
- ``Backend("dask", scheduler="tcp://HOST:PORT")``: an existing Dask
  distributed cluster, or ``scheduler="local"`` for a
  :class:`distributed.LocalCluster` of ``workers`` single-threaded processes
  on this machine, forked like the pool's.  A worker that dies costs only the tasks it held: the
  scheduler runs them again elsewhere.

Task functions must be importable module-level functions and their arguments
picklable.  The command-line verbs add ``--workers``, ``--scheduler`` and
``--dask local`` with :func:`add_backend_arguments` and build the backend with
:func:`backend_from_args`.
"""
from __future__ import annotations

import argparse
import math
import os
from dataclasses import dataclass
from typing import Any, Callable, Iterator, Sequence

BACKEND_KINDS = ("serial", "pool", "dask")

#: seconds to wait for a Dask scheduler to answer before giving up
DASK_CONNECT_TIMEOUT_S = 10.0


class BackendError(ValueError):
    """A backend that cannot be built or reached (the message names the setting)."""


def default_workers() -> int:
    """Worker processes to use by default: the CPUs this process may run on."""
    try:
        return max(1, len(os.sched_getaffinity(0)))
    except AttributeError:  # pragma: no cover - not Linux
        return max(1, os.cpu_count() or 1)


@dataclass(frozen=True)
class Backend:
    """Where tasks run.

    kind: ``"serial"``, ``"pool"`` or ``"dask"``.
    workers: processes for ``pool`` and for a local Dask cluster (None: all CPUs).
    scheduler: for ``dask``, ``"tcp://HOST:PORT"`` of a running scheduler or ``"local"``.
    connect_timeout_s: seconds to wait for a running scheduler to answer.
    """

    kind: str = "pool"
    workers: int | None = None
    scheduler: str | None = None
    connect_timeout_s: float = DASK_CONNECT_TIMEOUT_S

    def __post_init__(self) -> None:
        if self.kind not in BACKEND_KINDS:
            raise BackendError(f"backend must be one of {BACKEND_KINDS}, got {self.kind!r}")
        if self.workers is not None and (not isinstance(self.workers, int) or self.workers < 1):
            raise BackendError(f"workers must be an integer >= 1, got {self.workers!r}")
        if self.kind == "dask":
            if not self.scheduler:
                raise BackendError("a dask backend needs scheduler='tcp://HOST:PORT' or scheduler='local'")
            if self.scheduler != "local" and "://" not in self.scheduler:
                raise BackendError(f"--scheduler must look like tcp://HOST:PORT, got {self.scheduler!r}")
        elif self.scheduler is not None:
            raise BackendError(f"scheduler is only for the dask backend, got kind={self.kind!r}")
        if not (0 < self.connect_timeout_s < math.inf):
            raise BackendError(f"--scheduler-timeout must be a finite number of seconds > 0, got "
                               f"{self.connect_timeout_s!r}")

    @property
    def n_workers(self) -> int:
        return 1 if self.kind == "serial" else (self.workers or default_workers())

    def describe(self) -> str:
        if self.kind == "serial":
            return "this process"
        if self.kind == "pool":
            return f"process pool of {self.n_workers}"
        if self.scheduler == "local":
            return f"Dask LocalCluster of {self.n_workers} workers"
        return f"Dask cluster at {self.scheduler}"


def as_backend(backend: Backend | None = None, *, workers: int | None = None) -> Backend:
    """The backend to use: ``backend`` if given, else the pool (serial for ``workers=1``)."""
    if backend is not None:
        return backend
    if workers is not None and int(workers) < 1:
        raise BackendError(f"workers must be >= 1, got {workers}")
    if workers is not None and int(workers) == 1:
        return Backend("serial")
    return Backend("pool", workers=None if workers is None else int(workers))


def _pool_context():
    import multiprocessing as mp
    # fork: workers inherit loaded modules and compiled kernels (no recompilation)
    return mp.get_context("fork") if "fork" in mp.get_all_start_methods() else None


#: a LocalCluster runs one command's tasks with no dashboard: no statistical profiling of the workers
#: (a stack sample every 10 ms) and slower health and memory monitors, which an idle cluster of two
#: workers otherwise spends about 0.2 CPU s per second on (0.04 with these)
LOCAL_QUIET = {"distributed.worker.profile.enabled": False, "distributed.admin.system-monitor.interval": "2s",
               "distributed.admin.tick.interval": "500ms", "distributed.worker.memory.monitor-interval": "1s"}


def _worker_start_method() -> str:
    """How a LocalCluster's nannies start their workers: forked where the platform can fork (like the
    pool), so that each worker inherits this process's imports and loaded kernels instead of importing
    and loading them again in a fresh interpreter; spawned otherwise."""
    import multiprocessing as mp
    return "fork" if "fork" in mp.get_all_start_methods() else "spawn"


def _dask_client(backend: Backend):
    try:
        import dask
        from distributed import Client, LocalCluster
    except ImportError as exc:  # pragma: no cover - distributed is a dependency
        raise BackendError(f"the dask backend needs the 'distributed' package: {exc}") from None
    if backend.scheduler == "local":
        with dask.config.set({"distributed.worker.multiprocessing-method": _worker_start_method(), **LOCAL_QUIET}):
            cluster = LocalCluster(n_workers=backend.n_workers, threads_per_worker=1, processes=True,
                                   host="127.0.0.1", dashboard_address=None)
        return Client(cluster), cluster
    try:
        client = Client(backend.scheduler, timeout=f"{backend.connect_timeout_s}s")
    except (OSError, TimeoutError) as exc:
        raise BackendError(f"--scheduler {backend.scheduler}: cannot reach the Dask scheduler "
                           f"within {backend.connect_timeout_s:g} s ({exc}; --scheduler-timeout gives it "
                           f"longer)") from None
    return client, None


def iter_results(fn: Callable[..., Any], tasks: Sequence[tuple], *,
                 backend: Backend | None = None) -> Iterator[tuple[int, Any]]:
    """Run ``fn(*task)`` for every task; yield ``(index, result)`` as each finishes.

    The order of arrival depends on the backend; the results do not.
    """
    backend = as_backend(backend)
    tasks = [tuple(t) for t in tasks]
    if not tasks:
        return
    if backend.kind == "serial" or (backend.kind == "pool" and (backend.n_workers == 1 or len(tasks) == 1)):
        for i, task in enumerate(tasks):
            yield i, fn(*task)
        return
    if backend.kind == "pool":
        from concurrent.futures import ProcessPoolExecutor, as_completed
        with ProcessPoolExecutor(max_workers=min(backend.n_workers, len(tasks)),
                                 mp_context=_pool_context()) as pool:
            futures = {pool.submit(fn, *task): i for i, task in enumerate(tasks)}
            for fut in as_completed(futures):
                # drop our reference once handed over, so that finished results are not all kept
                yield futures.pop(fut), fut.result()
        return
    from distributed import as_completed as dask_completed
    client, cluster = _dask_client(backend)
    try:
        # pure=False: every task is submitted, even equal ones (each has its own index)
        futures = [client.submit(fn, *task, pure=False, retries=2) for task in tasks]
        index = {f.key: i for i, f in enumerate(futures)}
        done = dask_completed(futures)
        del futures  # as_completed holds them; each is released once its result is handed over
        for fut in done:
            result = fut.result()
            i = index.pop(fut.key)
            fut.release()
            yield i, result
    finally:
        client.close()
        if cluster is not None:
            cluster.close()


def map_tasks(fn: Callable[..., Any], tasks: Sequence[tuple], *, backend: Backend | None = None,
              progress: Callable[[int], None] | None = None,
              weights: Sequence[int] | None = None) -> list[Any]:
    """``[fn(*task) for task in tasks]``, run on ``backend``; results in task order.

    ``progress(w)`` is called as each task finishes, with its weight (``weights[i]``,
    default 1): e.g. the number of parameter sets in a batch.
    """
    tasks = list(tasks)
    results: list[Any] = [None] * len(tasks)
    for i, res in iter_results(fn, tasks, backend=backend):
        results[i] = res
        if progress is not None:
            progress(1 if weights is None else int(weights[i]))
    return results


def add_backend_arguments(parser: argparse.ArgumentParser) -> None:
    """Add ``--workers``, ``--scheduler`` and ``--dask`` to a verb's parser."""
    group = parser.add_argument_group("execution (results do not depend on these)")
    group.add_argument("--workers", type=int, default=None,
                       help="worker processes (default: all CPUs); for --dask local, the cluster's workers")
    group.add_argument("--scheduler", default=None, metavar="tcp://HOST:PORT",
                       help="run on an existing Dask distributed cluster")
    group.add_argument("--scheduler-timeout", type=float, default=DASK_CONNECT_TIMEOUT_S, metavar="S",
                       help=f"seconds to wait for --scheduler to answer (default {DASK_CONNECT_TIMEOUT_S:g})")
    group.add_argument("--dask", choices=("local",), default=None,
                       help="'local': start a Dask LocalCluster on this machine")


def backend_from_args(args: argparse.Namespace) -> Backend:
    """The backend a verb's ``--workers/--scheduler/--dask`` ask for (BackendError if inconsistent)."""
    workers = getattr(args, "workers", None)
    scheduler = getattr(args, "scheduler", None)
    dask = getattr(args, "dask", None)
    if workers is not None and workers < 1:
        raise BackendError(f"--workers must be >= 1, got {workers}")
    if scheduler and dask:
        raise BackendError("give either --scheduler tcp://HOST:PORT or --dask local, not both")
    if scheduler:
        if "://" not in scheduler:
            raise BackendError(f"--scheduler must look like tcp://HOST:PORT, got {scheduler!r}")
        return Backend("dask", scheduler=scheduler,
                       connect_timeout_s=getattr(args, "scheduler_timeout", DASK_CONNECT_TIMEOUT_S))
    if dask == "local":
        return Backend("dask", workers=workers, scheduler="local")
    return as_backend(None, workers=workers)
