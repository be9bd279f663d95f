"""Run a compiled kernel over many parameter sets, in batches, on all cores.

Batches have a fixed number of rows (:data:`LANES` for the sweep kernels, the last batch padded),
so every parameter set is computed in the same lane position whatever the backend
(:mod:`gear_sim.execution`) and the number of workers: results are bit-identical.
"""
from __future__ import annotations

from typing import Any, Callable, Sequence

import numpy as np

from gear_sim.execution import Backend, as_backend, map_tasks
from gear_sim.kernels import kernel_spec, load_kernels

LANES = 16


def _run_batch(spec: dict[str, Any], kernel: str, P: np.ndarray, X0: np.ndarray, args: tuple) -> tuple:
    res = getattr(load_kernels(spec), kernel)(P, X0, *args)
    return res if isinstance(res, tuple) else (res,)


def run_batches(system: Any, kernel: str, P: np.ndarray, X0: np.ndarray, args: Sequence[Any], *,
                size: int = LANES, pad: bool = True, workers: int | None = None, backend: Backend | None = None,
                progress: Callable[[int], None] | None = None) -> tuple[np.ndarray, ...]:
    """Apply ``kernel`` of ``system`` to the rows of (P, X0) in batches of ``size`` rows, one task each
    (with ``pad`` the last batch is filled up with copies of its last row); returns the kernel's outputs
    concatenated along the first axis, one row per row of P.  ``progress(n)``: a batch of n rows finished."""
    spec = kernel_spec(system)
    backend = as_backend(backend, workers=workers)
    tasks, real = [], []
    for start in range(0, P.shape[0], size):
        p, x = P[start:start + size], X0[start:start + size]
        real.append(len(p))
        if pad and len(p) < size:
            p, x = (np.pad(a, ((0, size - len(a)), (0, 0)), mode="edge") for a in (p, x))
        tasks.append((spec, kernel, np.ascontiguousarray(p), np.ascontiguousarray(x), tuple(args)))
    if backend.kind == "pool" and backend.n_workers > 1 and len(tasks) > 1:
        load_kernels(spec)  # generate and compile once; forked workers inherit it
    outs = map_tasks(_run_batch, tasks, backend=backend, progress=progress, weights=real)
    return tuple(np.concatenate([o[k][:r] for o, r in zip(outs, real)], axis=0) for k in range(len(outs[0])))


def run_sweep(system: Any, kernel: str, P: np.ndarray, X0: np.ndarray, args: Sequence[Any], *,
              workers: int | None = None, backend: Backend | None = None,
              progress: Callable[[int], None] | None = None) -> tuple[np.ndarray, ...]:
    """Apply the sweep ``kernel`` of ``system`` to every row of P (initial states X0, same rows), in
    batches of :data:`LANES` (:func:`run_batches`) on ``backend`` (default: the process pool of ``workers``)."""
    P = np.asarray(P, dtype=np.float64)
    X0 = np.asarray(X0, dtype=np.float64)
    if P.ndim != 2 or P.shape[1] != system.n_params:
        raise ValueError(f"P must have shape (n, {system.n_params}), got {P.shape}")
    if X0.shape != (P.shape[0], 2):
        raise ValueError(f"X0 must have shape ({P.shape[0]}, 2), got {X0.shape}")
    return run_batches(system, kernel, P, X0, args, workers=workers, backend=backend, progress=progress)
