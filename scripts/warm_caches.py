"""Fill the caches every process of the test suite reads, once, before the suite's parallel part.

Usage: ``VENV/bin/python scripts/warm_caches.py`` from the checkout (test.sh runs it).

On a fresh machine they are empty, and the suite's processes (pytest-xdist workers,
their process pools, every node) each compile what they need until one of them has
written it: the numba kernels (those generated per system in ``gear_sim.kernels.cache_dir()``,
30-40 s of CPU together, and those cached beside their modules), the checkout's
bytecode, matplotlib's font list.  Here one process makes each once, with the same
calls the package makes, so that numba compiles the same specialisations.
Prints what it did and how long it took; exits non-zero if anything fails.
"""
from __future__ import annotations

import compileall
import os
import re
import sys
import time
from pathlib import Path

REPO = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(REPO))


def _system_kernels(name: str) -> None:
    """The kernels generated for one system: orbit diagram with and without exponents, steady response,
    attractor search (each compiles for the types the package's own calls pass)."""
    import numpy as np

    from gear_sim.analysis.attractors import find_attractors
    from gear_sim.analysis.catalog import get_system
    from gear_sim.analysis.orbit import orbit_diagram
    from gear_sim.analysis.response import steady_response
    from gear_sim.backlash_axis import GEAR_PAIR_BACKLASH

    system = GEAR_PAIR_BACKLASH if name == GEAR_PAIR_BACKLASH.name else get_system(name)
    param = system.frequency_param
    v = system.defaults[system.param_names.index(param)]
    small = dict(steps_per_period=40, n_transient=2, n_record=2)
    for lyap in (False, True):
        orbit_diagram(system, param, [v, 1.01 * v], workers=1, lyapunov=lyap, n_lyap=2, **small)
    steady_response(system, steps_per_period=40, n_transient=2, n_periods=2, n_lyap=2)
    find_attractors(system, ics=np.array([[0.1, 0.0], [0.2, 0.1]]))


def _loop_kernels() -> None:
    """The plant's held step, the closed loop (offline and batched), the ufuncs."""
    import numpy as np

    from gear_adrc.batch import simulate_batch
    from gear_adrc.closed_loop import simulate
    from gear_adrc.config import ControllerConfig
    from gear_adrc.fal import fal_array
    from gear_sim.model import backlash_array
    from gear_sim.params import GearParams
    from gear_sim.plant import GearPlant

    plant = GearPlant(GearParams(omega=1.6), h=0.01)
    plant.measure()
    plant.disturbance()
    plant.step(0.5)
    simulate(GearParams(omega=1.6), ControllerConfig(), 20, control_on_time=0.1)
    simulate_batch([GearParams(omega=1.6)] * 2, ControllerConfig(), 20)
    backlash_array(np.linspace(-2.0, 2.0, 5))
    fal_array(np.linspace(-1.0, 1.0, 5), 0.5, 0.01)


def _kernels() -> None:
    """Every numba kernel, one task per system on every core (numba writes each kernel's cache once)."""
    from concurrent.futures import ProcessPoolExecutor

    systems = ("gear_pair", "duffing", "linear_oscillator", "gear_pair_backlash")  # the last: --backlash-um axes
    with ProcessPoolExecutor(max_workers=min(len(systems) + 1, os.cpu_count() or 1)) as pool:
        futures = [pool.submit(_system_kernels, name) for name in systems] + [pool.submit(_loop_kernels)]
        for done in futures:
            done.result()


def _fonts() -> None:
    import matplotlib

    matplotlib.use("Agg")
    from matplotlib import font_manager

    font_manager.findfont("DejaVu Sans")


def main() -> int:
    hidden_or_build = re.compile(r"/(\.|build/)")  # .git, .venv*, build/
    steps = [("bytecode of the checkout", lambda: compileall.compile_dir(REPO, quiet=2, rx=hidden_or_build)),
             ("numba kernels", _kernels),
             ("matplotlib font list", _fonts)]
    for what, step in steps:
        t0 = time.monotonic()
        step()
        print(f"[warm] {what}: {time.monotonic() - t0:.1f} s", file=sys.stderr, flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
