"""Run a compiled kernel over many parameter sets, in batches, on all cores.

Batches have a fixed number of lanes (:data:`LANES`, the last one padded), so
every parameter set is computed in the same lane position whatever the backend
(:mod:`gear_sim.execution`) and the number of workers: results are bit-identical.
"""
from __future__ import annotations

from typing import Any, Callable, Sequence

import numpy as np

from gear_sim.execution import Backend, as_backend, map_tasks
from gear_sim.kernels import kernel_spec, load_kernels

LANES = 16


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
              workers: int | None = None, backend: Backend | None = None,
              progress: Callable[[int], None] | None = None) -> tuple[np.ndarray, ...]:
    """Apply ``kernel`` of ``system`` to every row of P (initial states X0, same rows).

    Returns the kernel's outputs concatenated along the first axis, one row per
    parameter set.  ``backend`` (default: the process pool of ``workers``) says where
    the batches run.  ``progress(n)`` is called as batches of n rows finish.
    """
    P = np.asarray(P, dtype=np.float64)
    X0 = np.asarray(X0, dtype=np.float64)
    if P.ndim != 2 or P.shape[1] != system.n_params:
        raise ValueError(f"P must have shape (n, {system.n_params}), got {P.shape}")
    if X0.shape != (P.shape[0], 2):
        raise ValueError(f"X0 must have shape ({P.shape[0]}, 2), got {X0.shape}")
    spec = kernel_spec(system)
    batches = _batches(P, X0)
    backend = as_backend(backend, workers=workers)
    if backend.kind == "pool" and backend.n_workers > 1:
        load_kernels(spec)  # generate and compile once; forked workers inherit it
    args = tuple(args)
    outs = map_tasks(_run_batch, [(spec, kernel, p, x, args) for p, x, _ in batches], backend=backend,
                     progress=progress, weights=[real for _, _, real in batches])
    results = [tuple(r[:real] for r in out) for out, (_, _, real) in zip(outs, batches)]
    n_out = len(results[0])
    return tuple(np.concatenate([r[k] for r in results], axis=0) for k in range(n_out))
