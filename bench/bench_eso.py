"""Cost of one observer + control-law update, in the form the controller node calls it.

Measures, in the same run and on the same measurement sequence (a closed-loop
trajectory at ω = 1.6, so every fal/backlash branch is exercised):

1. ``Controller.step(y)`` - what the node calls per sample (pure-Python floats);
2. ``HanESO.update(y, v)`` alone (pure-Python floats);
3. the same update compiled with numba (:data:`gear_adrc.compiled.han_update`, what the
   batched kernel inlines) called from Python with floats, plus the law v = -z3/b0 - the
   alternative backend;
4. a naive numpy-array update (:func:`han_update_numpy`, here) - the baseline.

Prints µs per update (best and median of --repeat runs) and the speed-up against
the numpy baseline; the target is at most 5 µs per ``Controller.step``.

    PYTHONPATH=. python bench/bench_eso.py [--samples 100000] [--repeat 5]
"""
from __future__ import annotations

import argparse
import platform
import statistics
import sys
import time

import numpy as np

from gear_adrc.closed_loop import simulate
from gear_adrc.config import ControllerConfig
from gear_adrc.controller import Controller
from gear_adrc.observers import HanESO, observer_gains_tuple
from gear_sim.params import GearParams

TARGET_US = 5.0


def han_update_numpy(z: np.ndarray, y: float, v: float, config: ControllerConfig) -> np.ndarray:
    """Naive numpy form of the Han update: z (shape (3,)) -> new z (shape (3,)).

    Written as a matrix-vector product plus a vector of nonlinear terms, the way one would
    prototype it in numpy: the baseline.
    """
    c = config
    e = z[0] - y
    fe = np.where(np.abs(e) <= np.array([c.delta1, c.delta2]),
                  e * np.array([c.delta1, c.delta2]) ** (np.array([c.alpha1, c.alpha2]) - 1.0),
                  np.sign(e) * np.abs(e) ** np.array([c.alpha1, c.alpha2]))
    a = np.array([[0.0, 1.0, 0.0], [0.0, -2.0 * c.xi, 1.0], [0.0, 0.0, 0.0]])
    fz = np.maximum(z[0] - 1.0, 0.0) + np.minimum(z[0] + 1.0, 0.0)
    corr = np.array([-c.beta1 * e, -c.beta2 * fe[0] - fz + c.fav + c.b0 * v, -c.beta3 * fe[1]])
    return z + c.h * (a @ z + corr)


def _us_per_step(step, ys: list[float]) -> float:
    """Mean µs per call of ``step(y)`` over the sequence."""
    t0 = time.perf_counter_ns()
    for y in ys:
        step(y)
    return (time.perf_counter_ns() - t0) / len(ys) / 1e3


def bench_controller(ys: list[float], cfg: ControllerConfig) -> float:
    return _us_per_step(Controller(cfg).step, ys)


def bench_observer(ys: list[float], cfg: ControllerConfig) -> float:
    obs = HanESO(cfg)
    upd = obs.update
    v = 0.0
    t0 = time.perf_counter_ns()
    for y in ys:
        upd(y, v)
        v = -obs.z3
    return (time.perf_counter_ns() - t0) / len(ys) / 1e3


class NumbaStep:
    """The Controller.step equivalent built on the compiled scalar update."""

    def __init__(self, cfg: ControllerConfig) -> None:
        from gear_adrc.compiled import han_update
        self.update = han_update
        self.g = observer_gains_tuple(cfg)
        self.inv_b0 = 1.0 / cfg.b0
        self.z1 = self.z2 = self.z3 = 0.0
        self.started = False
        self.v = 0.0

    def step(self, y: float) -> float:
        if not self.started:
            self.z1 = y
            self.started = True
        self.z1, self.z2, self.z3 = self.update(self.z1, self.z2, self.z3, y, self.v, self.g)
        self.v = -self.z3 * self.inv_b0
        return self.v


def bench_numba(ys: list[float], cfg: ControllerConfig) -> float:
    s = NumbaStep(cfg)
    s.step(ys[0])  # compile / load outside the timing
    return _us_per_step(NumbaStep(cfg).step, ys)


def bench_numpy(ys: list[float], cfg: ControllerConfig) -> float:
    z = np.array([ys[0], 0.0, 0.0])
    v = 0.0
    t0 = time.perf_counter_ns()
    for y in ys:
        z = han_update_numpy(z, y, v, cfg)
        v = -z[2] / cfg.b0
    return (time.perf_counter_ns() - t0) / len(ys) / 1e3


def check_agreement(ys: list[float], cfg: ControllerConfig) -> tuple[float, float]:
    """Largest difference of v between Controller.step and the numba step, and of z between
    HanESO.update and the numpy update, over the sequence."""
    a, b = Controller(cfg), NumbaStep(cfg)
    dv = max(abs(a.step(y) - b.step(y)) for y in ys)
    obs, z, dz = HanESO(cfg), np.array([ys[0], 0.0, 0.0]), 0.0
    for y in ys:
        obs.update(y, 0.0)
        z = han_update_numpy(z, y, 0.0, cfg)
        dz = max(dz, float(np.max(np.abs(z - obs.z) / np.maximum(np.abs(z), 1.0))))
    return dv, dz


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--samples", type=int, default=100_000, help="updates per timing (default 100000)")
    p.add_argument("--repeat", type=int, default=5, help="timings per variant (default 5)")
    args = p.parse_args(argv)
    if args.samples < 1000 or args.repeat < 1:
        p.error("--samples must be >= 1000 and --repeat >= 1")
    cfg = ControllerConfig()
    res = simulate(GearParams(omega=1.6), cfg, args.samples - 1, control_on_time=100.0)
    ys = [float(y) for y in res.y]
    numpy_n = max(1000, args.samples // 10)   # the baseline is slow; time it on a tenth
    variants = [
        ("Controller.step (pure Python, node form)", bench_controller, ys),
        ("HanESO.update only (pure Python)", bench_observer, ys),
        ("numba scalar update + law, called from Python", bench_numba, ys),
        ("naive numpy-array update + law (baseline)", bench_numpy, ys[:numpy_n]),
    ]
    print(f"python {platform.python_version()}, numpy {np.__version__}, {platform.machine()}, "
          f"{args.samples} updates x {args.repeat} repeats (numpy baseline: {numpy_n})")
    dv, dz = check_agreement(ys[:20000], cfg)
    print(f"agreement: Controller.step vs numba step max |dv| = {dv:.3g}; HanESO vs numpy max rel |dz| = {dz:.3g}")
    results = {}
    for name, fn, data in variants:
        times = [fn(data, cfg) for _ in range(args.repeat)]
        results[name] = (min(times), statistics.median(times))
    base = results[variants[-1][0]][1]
    print(f"{'variant':<48} {'best us':>8} {'median us':>10} {'vs numpy':>9}")
    for name, (best, med) in results.items():
        print(f"{name:<48} {best:8.3f} {med:10.3f} {base / med:8.1f}x")
    node = results[variants[0][0]][1]
    ok = node <= TARGET_US
    print(f"target: Controller.step <= {TARGET_US:g} us per update -> {node:.3f} us: {'met' if ok else 'NOT met'}")
    numba_med = results[variants[2][0]][1]
    print(f"pure Python / numba (per call from Python): {node / numba_med:.2f}")
    return 0 if ok else 1


if __name__ == "__main__":
    sys.exit(main())
