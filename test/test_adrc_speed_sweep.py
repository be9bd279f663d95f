"""The speed sweep with the ADRC loop closed (gear_adrc.speed_sweep, ``gear-adrc speed-sweep --controlled``):
one batched lane per speed, the teeth kept in mesh where the open loop jumps, overlaid on the open-loop sweep."""
import csv
import json
import math
import subprocess
import sys

import numpy as np
import pytest

from gear_adrc.closed_loop import simulate
from gear_adrc.config import ControllerConfig
from gear_adrc.speed_sweep import controlled_run
from gear_sim.analysis.speed_sweep import speed_sweep
from gear_sim.model import GEAR_PAIR
from gear_sim.params import GearParams, ParameterError


@pytest.fixture(scope="module")
def sweep():
    return speed_sweep(GEAR_PAIR, [0.6, 0.65, 0.7, 0.75], n_first=200, n_transient=60, n_record=20, causes=False)


def test_the_closed_loop_keeps_the_mesh_where_the_open_loop_separates(sweep):
    run, batch = controlled_run(sweep, ControllerConfig(), n_settle=10, n_record=5)
    assert run.direction == "controlled" and np.array_equal(run.values, sweep.values)
    assert batch.in_mesh.all() and not run.out_of_contact.any() and not run.back_impacts.any()
    assert np.all(run.dte_ptp < 0.1 * np.minimum(sweep.up.dte_ptp, sweep.down.dte_ptp))
    assert np.allclose(run.dte_mean, 1.2, atol=2e-3)  # the rest point 1 + fav
    assert run.labels == ["closed loop, in mesh"] * 4
    # in mesh at the rest point the force is close to the static one: K_v just above 1, far below the open loop's
    assert np.all((run.dynamic_factor > 1.0) & (run.dynamic_factor < 1.5))
    assert np.all(run.dynamic_factor < np.minimum(sweep.up.dynamic_factor, sweep.down.dynamic_factor))
    # each lane is the offline closed loop of its speed: the lowest speed's window against simulate
    T = 2 * math.pi / 0.6
    n = int(math.ceil(15 * T / 0.01))
    tr = simulate(GearParams(omega=0.6), ControllerConfig(), n, control_on_time=0.0)
    u = tr.x1[tr.t >= 10 * T]
    assert run.dte_ptp[0] == pytest.approx(np.ptp(u), rel=1e-9)


def test_dynamic_factor_is_the_batched_loops_mesh_force_maximum_over_the_static_force(sweep):
    from gear_adrc.batch import simulate_batch
    from gear_adrc.speed_sweep import controlled_run as run_of
    import gear_adrc.speed_sweep as mod
    cfg = ControllerConfig()
    old = mod.TRACE_BYTES
    mod.TRACE_BYTES = 1  # one lane per chunk: the chunking must not change a lane
    try:
        run, batch = run_of(sweep, cfg, n_settle=10, n_record=5)
    finally:
        mod.TRACE_BYTES = old
    T = 2 * math.pi / sweep.values[0]
    w = sweep.values[2]
    p = GearParams(**{k: sweep.base[k] for k in ("xi", "k1", "fe", "fav")}, omega=float(w))
    one = simulate_batch([p], cfg, batch.n_samples, settle_time=10 * T, control_on_time=0.0, record=True)
    tr = one.traces[0]
    t, u, du = tr[:, 0], tr[:, 2], tr[:, 3]
    win = t + 1e-9 * cfg.h >= 10 * T
    f_u = np.where(u > 1, u - 1, np.where(u < -1, u + 1, 0.0))
    force = (1 + p.k1 * np.cos(p.omega * t[win])) * f_u[win] + 2 * p.xi * du[win]
    assert run.force_max[2] == pytest.approx(np.max(np.abs(force)), rel=1e-12)
    assert run.dynamic_factor[2] == pytest.approx(np.max(np.abs(force)) / p.fav, rel=1e-12)
    assert run.force_mean[2] == pytest.approx(np.mean(force), rel=1e-12)
    assert one.u_ptp[0] == batch.u_ptp[2]


def test_a_sweep_of_another_system_is_refused():
    from gear_sim.systems import DUFFING
    r = speed_sweep(DUFFING, [1.0, 1.1], n_first=5, n_transient=5, n_record=2, causes=False, steps_per_period=50)
    with pytest.raises(ParameterError, match="duffing"):
        controlled_run(r, ControllerConfig())


def test_cli_overlays_the_closed_loop(tmp_path):
    cfg = tmp_path / "ctl.yaml"
    cfg.write_text("observer: han\nbeta3: 50000.0\n")
    r = subprocess.run([sys.executable, "-m", "gear_loop.cli.adrc", "speed-sweep", "--controlled", str(cfg),
                        "--omega", "0.6", "0.75", "--num", "4", "--settle", "60", "--record", "20",
                        "--loop-settle", "10", "--loop-record", "5", "--no-causes", "--out", str(tmp_path),
                        "--quiet"], capture_output=True, text=True, timeout=300)
    assert r.returncode == 0, r.stderr
    assert "closed loop: 4 lanes" in r.stdout and "4 of 4 speeds stay in mesh, 0 diverged" in r.stdout
    with open(tmp_path / "speed_sweep.csv") as fh:
        rows = list(csv.DictReader(fh))
    assert [row["direction"] for row in rows] == ["up"] * 4 + ["down"] * 4 + ["controlled"] * 4
    assert all(row["regime"] == "in mesh" for row in rows[8:])
    kv = [float(row["dynamic_factor"]) for row in rows]
    assert all(1.0 < k < 1.5 for k in kv[8:]) and max(kv[8:]) < min(kv[:8])
    data = json.loads((tmp_path / "speed_sweep.json").read_text())
    assert data["controlled"]["in_mesh"] == 4 and data["controlled"]["config"] == str(cfg)
    assert (tmp_path / "speed_sweep.png").stat().st_size > 20_000


def test_cli_refuses_a_bad_controller_file(tmp_path):
    cfg = tmp_path / "ctl.yaml"
    cfg.write_text("nosuch: 1.0\n")
    r = subprocess.run([sys.executable, "-m", "gear_loop.cli.adrc", "speed-sweep", "--controlled", str(cfg),
                        "--num", "4"], capture_output=True, text=True, timeout=300)
    assert r.returncode == 2 and "--controlled" in r.stderr and "nosuch" in r.stderr
