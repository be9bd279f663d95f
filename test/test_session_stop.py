"""gear-sim session: input checks, stopping real processes with escalation, keeping the recording.

No ROS nodes here (test_session.py runs real sessions): the processes are
plain Python children that ignore signals the way a hung node would.
"""
from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest
import yaml

from gear_sim.cli import session as S

from test_ros_peers import run_or_dump

REPO = Path(__file__).resolve().parents[1]


def _child(tmp_path: Path, code: str, name: str = "hung") -> S.Child:
    c = S.Child(name, [sys.executable, "-c", code], tmp_path / f"{name}.log")
    c.start(dict(os.environ), tmp_path)
    time.sleep(0.5)  # let it install its handlers
    return c


def test_sigint_is_enough_for_a_well_behaved_child(tmp_path):
    c = _child(tmp_path, "import time\ntry:\n    time.sleep(60)\nexcept KeyboardInterrupt:\n    print('bye')\n")
    said = []
    rc = S.stop_child(c, int_timeout=5, say=said.append)
    c.close_log()
    assert rc == 0 and c.stopped_by == "SIGINT" and said == []
    assert "bye" in c.log_path.read_text()


def test_a_child_ignoring_sigint_gets_sigterm_with_a_message(tmp_path):
    c = _child(tmp_path, "import signal, time\nsignal.signal(signal.SIGINT, signal.SIG_IGN)\ntime.sleep(60)\n")
    said = []
    t0 = time.monotonic()
    rc = S.stop_child(c, int_timeout=1.0, say=said.append)
    c.close_log()
    assert rc == -signal.SIGTERM and c.stopped_by == "SIGTERM"
    assert len(said) == 1 and "did not stop within 1 s after SIGINT; sending SIGTERM" in said[0]
    assert time.monotonic() - t0 < 4


def test_a_child_ignoring_everything_is_killed(tmp_path):
    code = ("import signal, time\nsignal.signal(signal.SIGINT, signal.SIG_IGN)\n"
            "signal.signal(signal.SIGTERM, signal.SIG_IGN)\ntime.sleep(60)\n")
    c = _child(tmp_path, code)
    said = []
    rc = S.stop_child(c, int_timeout=0.5, term_timeout=0.5, say=said.append)
    c.close_log()
    assert rc == -signal.SIGKILL and c.stopped_by == "SIGKILL"
    assert "sending SIGKILL" in said[-1]


def test_the_whole_process_group_is_signalled(tmp_path):
    """A child that started a grandchild: both get the SIGINT (start_new_session=True, killpg)."""
    code = ("import subprocess, sys, time\n"
            "g = subprocess.Popen([sys.executable, '-c', 'import time; time.sleep(60)'])\n"
            "print(g.pid, flush=True)\n"
            "try:\n    time.sleep(60)\nexcept KeyboardInterrupt:\n    g.wait(5)\n")
    c = _child(tmp_path, code)
    time.sleep(0.5)
    grandchild = int(c.log_path.read_text().split()[0])
    rc = S.stop_child(c, int_timeout=5, say=lambda s: None)
    c.close_log()
    assert rc == 0
    with pytest.raises(ProcessLookupError):
        os.kill(grandchild, 0)


@pytest.fixture
def scenario(tmp_path):
    p = tmp_path / "mine.yaml"
    p.write_text(yaml.safe_dump({
        "gear_plant": {"ros__parameters": {"omega": 1.6, "h": 0.01, "rate_hz": 500.0}},
        "gear_controller": {"ros__parameters": {"beta3": 5e4}}}))
    return p


def _session_cli(*argv, cwd):
    env = dict(os.environ)
    env["PYTHONPATH"] = os.pathsep.join([str(REPO)] + [p for p in env.get("PYTHONPATH", "").split(os.pathsep) if p])
    return run_or_dump([sys.executable, "-m", "gear_sim.cli.session", *argv], env=env, cwd=cwd, timeout=60)


@pytest.mark.parametrize("argv, message", [
    (["--scenario", "no_such_band"], "--scenario no_such_band: unknown scenario"),
    (["--duration", "-5"], "--duration must be a finite simulation time > 0, got -5"),
    (["--duration", "10", "--control-on", "12"], "--control-on 12 is beyond --duration 10"),
    (["--control-on", "later"], "--control-on must be a time >= 0 or 'never'"),
    (["--domain-id", "999"], "--domain-id must be in 0..232"),
    (["--rate", "0"], "--rate must be a finite number > 0"),
    (["--set", "enable_time=3"], "use --control-on"),
    (["--set", "beta9=2"], "--set beta9: unknown controller parameter"),
    (["--set", "beta3=1e7"], "unstable discrete observer"),
    (["--set", "observer=lin"], "must be one of ['han', 'linear', 'plain']"),
    (["--plant", "rate_hz=5"], "--plant rate_hz: set by the session; use --rate"),
    (["--plant", "noise_std=-1"], "--plant noise_std=-1: parameter 'noise_std' must be >= 0"),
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


def test_a_cut_off_recording_is_recovered_and_reported(tmp_path, scenario):
    """The recorder killed: its .part is turned into session.mcap, and the report reads it."""
    from gear_adrc.closed_loop import simulate
    from gear_adrc.config import ControllerConfig
    from gear_sim.params import GearParams
    from gear_sim.recording.writer import McapSessionWriter
    from gear_sim.reporting import write_offline_session
    from gear_sim.recording.reader import iter_messages, read_summary

    res = simulate(GearParams(omega=1.6), ControllerConfig(), 2000, control_on_time=10.0)
    full = write_offline_session(res, tmp_path / "full.mcap")
    out = tmp_path / "sess"
    out.mkdir()
    # copy the messages into session.mcap.part and stop without a summary, as a killed recorder does
    summ = read_summary(full)
    w = McapSessionWriter(out / "session.mcap")
    ids = {t: w.add_channel(t, s.type_name) for t, s in summ.topics.items()}
    for m in iter_messages(full):
        w.write(ids[m.topic], m.data, m.log_time_ns, m.publish_time_ns, m.sequence)
    w.abort()
    assert (out / "session.mcap.part").is_file() and not (out / "session.mcap").exists()
    args = S.argparse.Namespace(scenario=str(scenario), duration=20.0, control_on="10", lockstep=True,
                                realtime=False, rate=None, plant_sets=[], ctl_sets=[], domain_id=120, out=str(out),
                                timeout=None, stop_timeout=10.0, no_report=False)
    with pytest.raises(S.UsageError, match="already holds session.mcap.part"):
        S.plan_from_args(args)
    plan = S.plan_from_args(S.argparse.Namespace(**{**vars(args), "out": str(tmp_path / "other")}))
    plan.out = out
    (out / "scenario.yaml").write_text(yaml.safe_dump(plan.scenario_record()))
    said, problems = [], []
    mcap = S._keep_recording(plan, said.append, problems)
    assert mcap == out / "session.mcap" and problems == []
    assert any("recovering" in s for s in said)
    lines = S._report(plan, mcap, said.append, problems)
    assert problems == [] and any("controlled" in s for s in lines)
    rep = np.load(out / "report" / "samples.npz")
    np.testing.assert_array_equal(rep["x1"], res.x1)
