"""gear_sim.loop.settings, flow and trajectory: the plant's run-time changes, the recorder's flow control and
its own record of the samples (no DDS)."""
from __future__ import annotations

import logging

import numpy as np

from gear_sim.loop.flow import RecorderFlow
from gear_sim.loop.settings import PendingChanges
from gear_sim.loop.trajectory import COLUMNS, Trajectory
from gear_sim.nodes.params import GEAR_FIELDS, PLANT_PARAMETERS
from gear_sim.params import GearParams
from gear_sim.plant import GearPlant
from gear_sim.loop.progress import Progress, RecorderLag

LOG = logging.getLogger("test.settings")


def _plant_and_settings():
    settings = {s.name: s.default for s in PLANT_PARAMETERS}
    return GearPlant.from_settings(GearParams(), settings), settings


def test_changes_are_checked_by_name_and_as_a_whole_and_wait_for_the_boundary():
    plant, settings = _plant_and_settings()
    changes = PendingChanges({s.name: s for s in PLANT_PARAMETERS}, GEAR_FIELDS)
    assert "read-only" in changes.check(plant, {"lockstep": True})
    assert "noise_std" in changes.check(plant, {"noise_std": -1.0})
    assert changes.check(plant, {"omega": 1.4, "noise_std": 0.01}) is None
    assert changes.check(plant, {"use_sim_time": True}) is None  # not the plant's: rclpy's
    changes.accept({"omega": 1.4, "noise_std": 0.01, "use_sim_time": True})
    assert plant.params.omega != 1.4  # not yet: at the next boundary
    assert changes.apply(plant, settings) == {"omega": 1.4, "noise_std": 0.01}
    assert plant.params.omega == 1.4 and plant.noise_std == 0.01 and settings["omega"] == 1.4
    assert changes.apply(plant, settings) == {}


def test_flow_waits_while_the_recorder_lags_and_gives_up_once(caplog):
    published = {"/gear/displacement": 0, "/gear/control": 0}
    flow = RecorderFlow(RecorderLag(5, 0.2), published, "/gear/control", lambda: 0, LOG, "gear/recorder/progress")
    with caplog.at_level(logging.WARNING, "test.settings"):
        flow.progress("/a,/b", [1.0])
        flow.progress("/a,/b", [1.0])
    assert len(caplog.records) == 1 and "ignoring a bad message on gear/recorder/progress" in caplog.text
    taken = Progress(("/gear/displacement", "/gear/control"), (0, 0))
    flow.progress(taken.label, [0.0, 0.0])
    spins = []
    flow.wait(spins.append, lambda: False)
    assert spins == []  # not ahead: no wait
    published["/gear/displacement"] = 20
    with caplog.at_level(logging.WARNING, "test.settings"):
        flow.wait(lambda timeout_sec: spins.append(timeout_sec), lambda: False)  # no progress: gives up after 0.2 s
        flow.wait(lambda timeout_sec: spins.append(timeout_sec), lambda: False)
    assert flow.lag.gave_up and spins
    assert sum("no longer waiting for it" in r.getMessage() for r in caplog.records) == 1


def test_trajectory_columns_round_trip_through_npz(tmp_path):
    tr = Trajectory()
    tr.add(0.0, 1.2, 1.2, 0.0, 0.1, 0.5, True, float("nan"))
    tr.add(0.01, 1.21, 1.2, 0.01, 0.1, 0.0, False, 3.0)
    tr.save(tmp_path / "t.npz")
    got = np.load(tmp_path / "t.npz")
    assert sorted(got.files) == sorted(COLUMNS) and len(tr) == 2
    assert list(got["answered"]) == [1.0, 0.0] and got["control_age"][1] == 3.0 and got["y"][1] == 1.21
    Trajectory().save(tmp_path / "empty.npz")
    assert len(np.load(tmp_path / "empty.npz")["t"]) == 0
