"""The speed sweep with the ADRC loop closed: one batched closed-loop lane per speed.

:func:`controlled_run` runs :func:`gear_adrc.batch.simulate_batch` with one lane per speed of an
open-loop :class:`~gear_sim.analysis.speed_sweep.SpeedSweep` (the same plant parameters), the control
on from the start.  Each lane starts from the plant's initial state: with the disturbance cancelled
the loop has one rest point, u = 1 + fav (docs/model.md), so there is no branch to carry from one
speed to the next.  All lanes run the same number of samples: ``n_settle`` then ``n_record`` forcing
periods of the lowest speed, so every speed's window holds at least ``n_record`` of its periods.

The result is a :class:`~gear_sim.analysis.speed_sweep.SpeedRun` (direction ``"controlled"``) with the
batch's metrics: DTE mean, RMS about the mean, peak-to-peak, the time out of contact and the back-side
impacts per period.  The batch does not accumulate the mesh force, so ``dynamic_factor``,
``force_max`` and ``force_mean`` are NaN; the motion class holds the contact regime only.
"""
from __future__ import annotations

import math
from typing import Any

import numpy as np

from gear_adrc.batch import BatchResult, simulate_batch
from gear_adrc.config import ControllerConfig
from gear_sim.analysis.classify import MotionClass
from gear_sim.analysis.speed_sweep import SpeedRun, SpeedSweep
from gear_sim.model import contact_regime
from gear_sim.params import GearParams, ParameterError

#: the kind of motion class of a closed-loop speed (no section points: the regime alone says it)
CLOSED_LOOP = "closed loop"


def controlled_run(sweep: SpeedSweep, config: ControllerConfig, *, n_settle: int = 30, n_record: int = 20,
                   backend: Any = None) -> tuple[SpeedRun, BatchResult]:
    """The closed-loop run over ``sweep``'s speeds (a gear pair sweep); (run, the batch's metrics)."""
    if sweep.system != "gear_pair":
        raise ParameterError(f"the closed loop controls the gear pair, not {sweep.system!r}")
    for name, n in (("n_settle", n_settle), ("n_record", n_record)):
        if int(n) != n or n < 1:
            raise ParameterError(f"{name} must be an integer >= 1, got {n!r}")
    v = sweep.values
    base = {k: sweep.base[k] for k in ("xi", "k1", "fe", "fav")}
    plants = [GearParams(**base, omega=float(w)) for w in v]
    T = 2.0 * math.pi / float(v[0])
    n_samples = int(math.ceil((n_settle + n_record) * T / config.h))
    b = simulate_batch(plants, config, n_samples, settle_time=n_settle * T, control_on_time=0.0, backend=backend)
    periods = b.n_window * config.h * v / (2.0 * math.pi)
    nan = np.full(v.size, np.nan)
    classes = [MotionClass("diverged" if d else CLOSED_LOOP, 0, contact_regime((lo, hi, np.nan, np.nan)))
               for d, lo, hi in zip(b.diverged, b.u_min, b.u_max)]
    run = SpeedRun("controlled", v, np.empty((v.size, 0, 2)), b.u_mean, b.u_rms_vib, b.u_ptp, nan.copy(),
                   1.0 - b.mesh_fraction - b.backside_fraction, b.backside_fraction,
                   b.backside_impacts / periods, nan.copy(), nan.copy(), classes)
    return run, b
