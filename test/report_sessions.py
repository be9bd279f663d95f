"""Recorded sessions with known numbers, for the report's tests (fixtures registered in conftest.py).

Each is an offline closed-loop run (gear_adrc.closed_loop.simulate) written
as the loop's topics with real CDR messages (offline_session.py), so every
number in the file is known.  Built once per test run.
"""
from __future__ import annotations

import pytest
import yaml

from gear_adrc.closed_loop import simulate
from gear_adrc.config import ControllerConfig
from gear_loop.report import assemble_samples, load_session, make_report
from gear_sim.params import GearParams
from offline_session import write_offline_session

OMEGA = 1.6
ON = 50.0
N = 20000         # 200 time units: uncontrolled 0..50, controlled 50..200

#: the mark of the modules that use these fixtures: pytest-xdist builds a session fixture once per
#: worker, so test.sh (--dist loadgroup) runs those modules on one worker, which builds them once
ONE_WORKER = pytest.mark.xdist_group("report_sessions")


@pytest.fixture(scope="session")
def offline(tmp_path_factory):
    """(folder, mcap path, ClosedLoopResult) of a band-4 run with the control on at t = 40."""
    d = tmp_path_factory.mktemp("offline_session")
    res = simulate(GearParams(omega=OMEGA), ControllerConfig(), N, control_on_time=ON, noise_std=1e-4, noise_seed=3)
    path = write_offline_session(res, d / "session.mcap", rate_hz=100.0, latency_s=3e-4)
    (d / "scenario.yaml").write_text(yaml.safe_dump({
        "scenario": "test-band4", "mode": "lockstep", "control_on_time": ON,
        "plant": {"omega": OMEGA, "h": 0.01}, "controller": {"h": 0.01}}))
    return d, path, res


@pytest.fixture(scope="session")
def small(tmp_path_factory):
    """A short run (30 time units, control on at 15) for the command-line tests."""
    d = tmp_path_factory.mktemp("small_session")
    res = simulate(GearParams(omega=OMEGA), ControllerConfig(), 3000, control_on_time=15.0)
    path = write_offline_session(res, d / "session.mcap")
    (d / "scenario.yaml").write_text(yaml.safe_dump({"scenario": "small", "control_on_time": 15.0,
                                                     "plant": {"omega": OMEGA}, "controller": {"h": 0.01}}))
    return d, path, res


@pytest.fixture(scope="session")
def loaded(offline):
    session = load_session(offline[1])
    return session, assemble_samples(session)


@pytest.fixture(scope="session")
def report(offline, tmp_path_factory):
    out = tmp_path_factory.mktemp("report")
    return out, make_report(offline[1], out)
