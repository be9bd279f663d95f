"""Run a compiled kernel over many parameter sets, in batches, on all cores.

Batches have a fixed number of lanes (:data:`LANES`, the last one padded), so
every parameter set is computed in the same lane position whatever the number
of worker processes: results are bit-identical for any ``workers``.
"""
from __future__ import annotations

import os
from concurrent.futures import ProcessPoolExecutor
from typing import Any, Callable, Sequence

import numpy as np

from gear_sim.kernels import kernel_spec, load_kernels

LANES = 16


def default_workers() -> int:
    """Worker processes to use by default: the CPUs this process may run on."""
    try:
        return max(1, len(os.sched_getaffinity(0)))
    except AttributeError:  # pragma: no cover - not Linux
        return max(1, os.cpu_count() or 1)


def _run_batch(spec: dict[str, Any], kernel: str, P: np.ndarray, X0: np.ndarray, args: tuple) -> tuple:
    mod = load_kernels(spec)
    res = getattr(mod, kernel)(P, X0, *args)
    return res if isinstance(res, tuple) else (res,)


def _batches(P: np.ndarray, X0: np.ndarray) -> list[tuple[np.ndarray, np.ndarray, int]]:
    out = []
    n = P.shape[0]
    for start in range(0, n, LANES):
        stop = min(start + LANES, n)
        p = P[start:stop]
        x = X0[start:stop]
        real = stop - start
        if real < LANES:  # pad with copies of the last row
            p = np.vstack([p, np.repeat(p[-1:], LANES - real, axis=0)])
            x = np.vstack([x, np.repeat(x[-1:], LANES - real, axis=0)])
        out.append((np.ascontiguousarray(p), np.ascontiguousarray(x), real))
    return out


def run_sweep(system: Any, kernel: str, P: np.ndarray, X0: np.ndarray, args: Sequence[Any], *,
              workers: int | None = None, progress: Callable[[int], None] | None = None) -> tuple[np.ndarray, ...]:
    """Apply ``kernel`` of ``system`` to every row of P (initial states X0, same rows).

    Returns the kernel's outputs concatenated along the first axis, one row per
    parameter set.  ``progress(n)`` is called as batches of n rows finish.
    """
    P = np.asarray(P, dtype=np.float64)
    X0 = np.asarray(X0, dtype=np.float64)
    if P.ndim != 2 or P.shape[1] != system.n_params:
        raise ValueError(f"P must have shape (n, {system.n_params}), got {P.shape}")
    if X0.shape != (P.shape[0], 2):
        raise ValueError(f"X0 must have shape ({P.shape[0]}, 2), got {X0.shape}")
    spec = kernel_spec(system)
    batches = _batches(P, X0)
    workers = default_workers() if workers is None else int(workers)
    if workers < 1:
        raise ValueError(f"workers must be >= 1, got {workers}")
    results: list[tuple] = [()] * len(batches)
    args = tuple(args)
    if workers == 1 or len(batches) == 1:
        for i, (p, x, real) in enumerate(batches):
            results[i] = tuple(r[:real] for r in _run_batch(spec, kernel, p, x, args))
            if progress:
                progress(real)
    else:
        load_kernels(spec)  # generate the module once before the workers import it
        import multiprocessing as mp
        # fork: workers inherit the loaded kernels (no re-import, no recompilation)
        ctx = mp.get_context("fork") if "fork" in mp.get_all_start_methods() else None
        with ProcessPoolExecutor(max_workers=min(workers, len(batches)), mp_context=ctx) as pool:
            futs = {pool.submit(_run_batch, spec, kernel, p, x, args): (i, real)
                    for i, (p, x, real) in enumerate(batches)}
            from concurrent.futures import as_completed
            for fut in as_completed(futs):
                i, real = futs[fut]
                results[i] = tuple(r[:real] for r in fut.result())
                if progress:
                    progress(real)
    n_out = len(results[0])
    return tuple(np.concatenate([r[k] for r in results], axis=0) for k in range(n_out))
