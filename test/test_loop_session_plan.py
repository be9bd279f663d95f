"""gear-sim session's input checks (gear_loop.session.plan): bad options are refused before anything starts."""
from __future__ import annotations

import os
import sys
from pathlib import Path

import pytest

from gear_loop.session import plan as S

from ros_peers import run_or_dump

REPO = Path(__file__).resolve().parents[1]


def _session_cli(*argv, cwd):
    env = dict(os.environ)
    env["PYTHONPATH"] = os.pathsep.join([str(REPO)] + [p for p in env.get("PYTHONPATH", "").split(os.pathsep) if p])
    return run_or_dump([sys.executable, "-m", "gear_loop.cli.session", *argv], env=env, cwd=cwd, timeout=60)


@pytest.mark.parametrize("argv, message", [
    (["--scenario", "no_such_band"], "--scenario no_such_band: unknown scenario"),
    (["--duration", "-5"], "--duration must be a finite simulation time > 0, got -5"),
    (["--duration", "10", "--control-on", "12"], "--control-on 12 is beyond --duration 10"),
    (["--control-on", "later"], "--control-on must be a time >= 0 or 'never'"),
    (["--domain-id", "999"], "--domain-id must be in 0..232"),
    (["--state-every", "0"], "--state-every 0: parameter 'state_publish_every' must be >= 1, got 0"),
    (["--rate", "0"], "--rate must be a finite number > 0"),
    (["--set", "enable_time=3"], "use --control-on"),
    (["--set", "beta9=2"], "--set beta9: unknown controller parameter"),
    (["--set", "beta3=1e7"], "unstable discrete observer"),
    (["--set", "observer=lin"], "must be one of ['han', 'linear', 'plain']"),
    (["--plant", "rate_hz=5"], "--plant rate_hz: set by the session; use --rate"),
    (["--plant", "noise_std=-1"], "--plant noise_std=-1: parameter 'noise_std' must be >= 0"),
    (["--live", "70000"], "--live must be a TCP port in 0..65535"),
])
def test_bad_input_names_the_option_and_starts_nothing(tmp_path, scenario, argv, message):
    if argv[:2] != ["--scenario", "no_such_band"]:
        argv = ["--scenario", str(scenario)] + argv
    out = tmp_path / "out"
    r = _session_cli(*argv, "--out", str(out), cwd=tmp_path)
    assert r.returncode == 2, r.stderr
    assert message in r.stderr
    assert not (out / "logs").exists()


def test_unwritable_or_used_output_folder_is_refused(tmp_path, scenario):
    ro = tmp_path / "ro"
    ro.mkdir()
    used = tmp_path / "used"
    used.mkdir()
    (used / "session.mcap").write_bytes(b"keep me")
    r = _session_cli("--scenario", str(scenario), "--out", str(used), cwd=tmp_path)
    assert r.returncode == 2 and "already holds session.mcap" in r.stderr
    assert (used / "session.mcap").read_bytes() == b"keep me"
    afile = tmp_path / "afile"
    afile.write_text("x")
    r = _session_cli("--scenario", str(scenario), "--out", str(afile / "sub"), cwd=tmp_path)
    assert r.returncode == 2 and "--out" in r.stderr
    if os.geteuid() != 0:  # root writes anywhere
        ro.chmod(0o500)
        r = _session_cli("--scenario", str(scenario), "--out", str(ro / "x"), cwd=tmp_path)
        assert r.returncode == 2 and "--out" in r.stderr


def test_default_domain_id_is_in_range(monkeypatch):
    monkeypatch.delenv("ROS_DOMAIN_ID", raising=False)
    assert 100 <= S.default_domain_id() <= 199
    monkeypatch.setenv("ROS_DOMAIN_ID", "42")
    assert S.default_domain_id() == 42


def test_live_is_one_more_child_serving_the_loop(tmp_path, scenario):
    import argparse

    from gear_loop.cli import session as cli

    p = argparse.ArgumentParser()
    cli.add_arguments(p)
    plan = S.plan_from_args(p.parse_args(["--scenario", str(scenario), "--out", str(tmp_path / "a")]))
    assert plan.live_port is None and "live" not in plan.commands()
    # sample 0 waits for the readers of the plant's topics: displacement (controller, recorder), state
    # (recorder; the controller takes the applied input from gear/plant/applied_input, transient-local)
    pp = plan.plant_params()
    assert (pp["wait_for_subscriptions"], pp["wait_for_state_subscriptions"]) == (2, 1)
    plan = S.plan_from_args(p.parse_args(["--scenario", str(scenario), "--out", str(tmp_path / "a3"), "--live"]))
    pp = plan.plant_params()
    assert (pp["wait_for_subscriptions"], pp["wait_for_state_subscriptions"]) == (3, 2)
    plan = S.plan_from_args(p.parse_args(["--scenario", str(scenario), "--out", str(tmp_path / "b"), "--live"]))
    assert plan.live_port == 8765
    plan = S.plan_from_args(p.parse_args(["--scenario", str(scenario), "--out", str(tmp_path / "c"), "--live", "0"]))
    cmd = plan.commands()["live"]
    assert cmd[1:5] == ["-m", "gear_sim.cli", "live", "--port"] and cmd[5] == "0"
    assert set(plan.commands()) == {"recorder", "controller", "plant", "live"}


def test_lockstep_watchdog_outlasts_the_plants_designed_pauses(tmp_path, scenario):
    """A lockstep plant is silent while it waits for the recorder (lockstep_recorder_timeout) or for
    a control (lockstep_timeout): the controller must not take that flow control for a lost plant."""
    import argparse

    from gear_loop.cli import session as cli
    from gear_sim.nodes.params import PLANT_PARAMETERS

    p = argparse.ArgumentParser()
    cli.add_arguments(p)
    default = {sp.name: sp.default for sp in PLANT_PARAMETERS}
    plan = S.plan_from_args(p.parse_args(["--scenario", str(scenario), "--out", str(tmp_path / "a"), "--lockstep"]))
    timeout = plan.controller_params()["measurement_timeout"]
    assert timeout > default["lockstep_recorder_timeout"] + default["lockstep_timeout"]
    assert f"measurement_timeout:={timeout!r}" in " ".join(plan.commands()["controller"])
    # a longer recorder wait asked for lengthens the watchdog with it; the user's own value wins
    plan = S.plan_from_args(p.parse_args(["--scenario", str(scenario), "--out", str(tmp_path / "b"), "--lockstep",
                                          "--plant", "lockstep_recorder_timeout=30"]))
    assert plan.controller_params()["measurement_timeout"] > 30 + default["lockstep_timeout"]
    plan = S.plan_from_args(p.parse_args(["--scenario", str(scenario), "--out", str(tmp_path / "c"), "--lockstep",
                                          "--set", "measurement_timeout=0.25"]))
    assert plan.controller_params()["measurement_timeout"] == 0.25
    # real time keeps the node's default: there a silent plant is a fault to report at once
    plan = S.plan_from_args(p.parse_args(["--scenario", str(scenario), "--out", str(tmp_path / "d"), "--realtime"]))
    assert "measurement_timeout" not in plan.controller_params()


def test_lockstep_is_the_default_mode_and_realtime_is_asked_for(tmp_path, scenario):
    import argparse

    from gear_loop.cli import session as cli

    p = argparse.ArgumentParser()
    cli.add_arguments(p)
    plan = S.plan_from_args(p.parse_args(["--scenario", str(scenario), "--out", str(tmp_path / "a")]))
    assert plan.lockstep and plan.duration == 300.0 and plan.expected_wall_s is None
    assert plan.plant_params()["lockstep"] is True and plan.scenario_record()["mode"] == "lockstep"
    plan = S.plan_from_args(p.parse_args(["--scenario", str(scenario), "--out", str(tmp_path / "b"), "--realtime"]))
    assert not plan.lockstep and plan.plant_params()["lockstep"] is False
    assert plan.expected_wall_s == pytest.approx(S.DEFAULT_REALTIME_WALL_S)
    with pytest.raises(SystemExit):
        p.parse_args(["--lockstep", "--realtime"])
