"""gear-sim session end to end (gear_loop.session, gear_loop.cli.session): real plant, controller and
recorder processes over DDS (localhost).

Each test runs the session command as a separate process with its own
ROS_DOMAIN_ID (fixture ros_env) and checks what it leaves behind.
"""
from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest
import yaml

from gear_adrc.closed_loop import simulate
from gear_adrc.config import ControllerConfig
from gear_loop.evaluate import evaluate_recording
from gear_sim.params import GearParams
from gear_loop.session.wiring import LOCKSTEP_RECORDER_LAG
from gear_sim.storage.reader import read_columns, read_summary

from ros_peers import final_stats, request_stacks, run_or_dump

pytestmark = pytest.mark.ros

REPO = Path(__file__).resolve().parents[1]


def _scenario(tmp_path: Path, omega: float = 1.6, rate_hz: float = 500.0) -> Path:
    p = tmp_path / f"band_{omega:g}.yaml"
    p.write_text(yaml.safe_dump({
        "plant": {"ros__parameters": {"omega": omega, "h": 0.01, "rate_hz": rate_hz}},
        "controller": {"ros__parameters": {"h": 0.01}}}))
    return p


def _session(ros_env, *argv, timeout=240):
    return run_or_dump([sys.executable, "-m", "gear_loop.cli.session", *argv], env=ros_env, timeout=timeout,
                       cwd=REPO)


def test_lockstep_session_records_the_offline_loop_exactly_and_reports(ros_env, tmp_path):
    out = tmp_path / "lock"
    r = _session(ros_env, "--scenario", "band4", "--lockstep", "--duration", "60", "--control-on", "30",
                 "--out", str(out))
    assert r.returncode == 0, r.stderr[-3000:]
    # progress, the clean end and the metrics table
    assert "session: completed after 6001 samples" in r.stderr
    assert "uncontrolled" in r.stdout and "controlled" in r.stdout and "ptp_red" in r.stdout
    for name in ("session.mcap", "scenario.yaml", "logs/plant.log", "logs/controller.log", "logs/recorder.log",
                 "report/report.md", "report/metrics.json", "report/time_history.png", "report/poincare.png",
                 "report/observer.png", "report/latency.png", "report/segments.png", "report/phase.png"):
        assert (out / name).is_file(), name
    summ = read_summary(out / "session.mcap")
    # lockstep runs as fast as the machine allows, with no fixed cap: the plant waits whenever it is more
    # than lockstep_recorder_lag messages ahead of what the recorder reports it took, so nothing is lost
    n_recorded = summ.topics["/gear/plant_state"].message_count
    assert n_recorded == 6001
    assert "6001 of 6001 plant samples recorded (0 missing)" in r.stdout
    assert "recording complete: every message the publishers numbered is in the file (7 topics)" in r.stdout
    scn = yaml.safe_load((out / "scenario.yaml").read_text())
    assert scn["mode"] == "lockstep" and scn["control_on_time"] == 30.0 and scn["plant"]["omega"] == 1.6
    lag = scn["plant"]["lockstep_recorder_lag"]
    assert lag == LOCKSTEP_RECORDER_LAG and scn["plant"].get("lockstep_max_rate_hz", 0.0) == 0.0
    # the flow control seen in the file: the plant published sample s only after the recorder had
    # received sample s - lag - 1 (receive and source times are both this machine's clock)
    y = read_columns(out / "session.mcap", ["/gear/displacement"])["/gear/displacement"]
    # every sample is there; in file (receive-time) order a message the writer re-sent after a stalled
    # recorder comes later than its neighbours, so compare in sequence order
    order = np.argsort(y.seq, kind="stable")
    seq, log_ns, pub_ns = y.seq[order], y.log_ns[order], y.pub_ns[order]
    assert np.array_equal(seq, np.arange(1, 6002))
    assert np.all(log_ns[:-(lag + 1)] < pub_ns[lag + 1:])
    assert "no longer waiting" not in (out / "logs" / "plant.log").read_text()
    # a clean run trips no watchdog: the session stops the controller as soon as the plant has run its
    # samples, before the silence after the last one (measurement_timeout) looks like a lost plant
    ctl = final_stats((out / "logs" / "controller.log").read_text())
    assert ctl["watchdog_trips"] == 0 and ctl["meas_received"] == 6001, (out / "logs" / "controller.log").read_text()

    # lockstep = the offline closed loop, number for number (docs/model.md, sampling), on every row
    z = np.load(out / "report" / "samples.npz")
    res = simulate(GearParams(omega=1.6), ControllerConfig(), 6000, control_on_time=30.0)
    k = z["k"]                                       # sample numbers of the recorded rows
    assert np.array_equal(k, np.arange(6001))
    for c in ("x1", "x2", "x3", "v", "y", "v_cmd", "z1", "z2", "z3"):
        ok = np.isfinite(z[c])
        assert ok.all(), c
        np.testing.assert_array_equal(z[c], getattr(res, c)[k], err_msg=c)

    # the report's metrics are those of the recorded arrays, computed here independently
    doc = json.loads((out / "report" / "metrics.json").read_text())
    t, x1 = z["t"], z["x1"]
    w0 = doc["windows"]["controlled"]["window_start"]
    assert abs(w0 - (30.0 + t[-1]) / 2) <= 0.01          # the second half of the controlled segment
    w = (t >= w0 - 1e-9) & np.isfinite(x1)
    assert doc["controlled"]["u_ptp"] == float(np.ptp(x1[w]))
    mean = 0.0                                       # the mean as gear_adrc.window defines it: Welford's update
    for i, u in enumerate(x1[w], start=1):
        mean += (u - mean) / i
    assert doc["controlled"]["u_mean"] == mean
    assert doc["controlled"]["mesh_fraction"] == float(np.mean(x1[w] > 1.0))
    pair = w[1:] & np.isfinite(z["z1"][:-1])        # estimate made at t_k (row k) of x(t_{k+1})
    assert doc["controlled"]["err_max"][0] == float(np.max(np.abs(z["z1"][:-1][pair] - x1[1:][pair])))
    wu = (t >= 15.0 - 1e-9) & (t < 30.0 - 1e-9) & np.isfinite(x1)
    assert doc["uncontrolled"]["u_ptp"] == float(np.ptp(x1[wu]))
    assert doc["controlled"]["ptp_ratio"] == float(np.ptp(x1[w])) / float(np.ptp(x1[wu]))
    assert doc["latency"]["source"]["count"] > 0.5 * n_recorded

    # evaluate: the recorded gains reproduce the recorded estimates exactly (up to the first sample whose
    # measurement and truth were both lost, if any); other gains give different, sensible numbers
    same = evaluate_recording(out / "session.mcap", {})
    assert same.reproduction_before(same.exact_until) == (0.0, 0.0, 0.0)
    assert max(same.reproduction_max_abs) < 1e-2
    ev = evaluate_recording(out / "session.mcap", {"beta3": 7e4})
    a = next(s for s in ev.stats["recorded controller"] if s.window == "controlled")
    b = next(s for s in ev.stats["re-tuned"] if s.window == "controlled")
    assert b.err_rms[2] < 0.9 * a.err_rms[2] and b.err_max[0] < 1e-4


@pytest.mark.kilted_only
def test_a_session_with_the_state_every_nth_sample_records_and_reports_the_same_loop(ros_env, tmp_path):
    """--state-every 10: plant_state for the samples k % 10 == 0, observer_state where its estimates refer
    to those; every displacement and control still there, each matched to its sample, and the report's
    and evaluate's numbers those of the offline loop on the recorded rows."""
    out, every, n = tmp_path / "thin", 10, 6001
    r = _session(ros_env, "--scenario", "band4", "--lockstep", "--duration", "60", "--control-on", "30",
                 "--state-every", str(every), "--out", str(out))
    assert r.returncode == 0, r.stderr[-3000:]
    assert f"601 of 601 plant state rows recorded (every {every}th sample of {n}; 0 missing)" in r.stdout, r.stdout
    assert "recording complete: every message the publishers numbered is in the file (7 topics)" in r.stdout
    counts = {t: s.message_count for t, s in read_summary(out / "session.mcap").topics.items()}
    assert counts["/gear/plant_state"] == 601 and counts["/gear/observer_state"] == 600, counts
    assert counts["/gear/displacement"] == n and counts["/gear/control"] == n, counts

    z = np.load(out / "report" / "samples.npz")
    res = simulate(GearParams(omega=1.6), ControllerConfig(), n - 1, control_on_time=30.0)
    k = z["k"]
    assert np.array_equal(k, np.arange(n))
    state, estimate = k % every == 0, (k + 1) % every == 0
    for c, rows in (("x1", state), ("x2", state), ("x3", state), ("v", state), ("y", k >= 0),
                    ("v_cmd", k >= 0), ("z1", estimate), ("z2", estimate), ("z3", estimate)):
        assert np.array_equal(np.isfinite(z[c]), rows), c
        np.testing.assert_array_equal(z[c][rows], getattr(res, c)[k[rows]], err_msg=c)
    doc = json.loads((out / "report" / "metrics.json").read_text())
    assert doc["samples"]["state_every"] == every and doc["samples"]["state_rows"] == 601
    w0 = doc["windows"]["controlled"]["window_start"]
    w = (z["t"] >= w0 - 1e-9) & state
    assert doc["controlled"]["u_ptp"] == float(np.ptp(z["x1"][w]))
    # every estimate recorded is paired with its truth, one sample later
    pair = w[1:] & estimate[:-1]
    assert doc["controlled"]["err_max"][0] == float(np.max(np.abs(z["z1"][:-1][pair] - z["x1"][1:][pair])))
    assert doc["latency"]["source"]["count"] == n
    same = evaluate_recording(out / "session.mcap", {})
    assert same.reproduction_max_abs == (0.0, 0.0, 0.0)


def _assert_observer_integrated_the_applied_input(out: Path) -> dict:
    """The recorded observer rows against a re-run of the observer on the recorded applied controls; the
    controller's final statistics."""
    # the observer integrated what the plant applied (observer_input = applied, from gear/plant/applied_input):
    # re-running it on the recorded applied controls reproduces the recorded estimates exactly.  A row
    # may differ while the plant's news that it held another control is on its way: z2 of the row
    # published with the control, by one correction h*b0*(v applied - v sent), and, on a loaded machine
    # where a later measurement overtakes that news, the rows published before it came.  Once it came,
    # the observer replayed its history: the rows after it are exact again.  Fed the commanded
    # controls instead, the observer would stay off from the first held control on.
    ev = evaluate_recording(out / "session.mcap", {}, feed="applied")
    rec, same = ev.runs[0], ev.runs[1]
    m = np.isfinite(rec.z1) & np.isfinite(same.z1)
    row_same = (rec.z1 == same.z1) & (rec.z3 == same.z3)
    exact = row_same[m]
    r = ev.reproduction_max_abs
    c_log = (out / "logs" / "controller.log").read_text()
    c_stats = final_stats(c_log)
    warned = [line[-160:] for line in c_log.splitlines() if "WARN" in line or "re-initialised" in line]
    # (a str: pytest shows it whole, where it cuts the repr of a tuple)
    why = (f"max |recorded - re-run| {r}; {np.count_nonzero(~exact)} of {m.sum()} rows differ; controller "
           f"{c_stats}; its log:\n" + "\n".join(warned[-12:]))
    # every row that differs follows, within the observer's replay window (64 samples), a sample whose
    # applied input was not the one the controller assumed: its news was on its way (a lost news would
    # leave every later row off; how many rows are in flight depends on the load, so no fixed fraction).
    # Through measurements it never got (no observer row) the controller predicts holding its last
    # control, so that is what it assumed there: after a stall the plant held or decayed the control
    # over the lost samples, and the rows after the gap differ until those samples' news are taken.
    from gear_loop.report import load_session
    from gear_loop.report.samples import assemble_samples
    smp = assemble_samples(load_session(out / "session.mcap"))
    assert len(smp.v) == len(rec.z1), (len(smp.v), len(rec.z1))
    assumed = smp.v_cmd.copy()
    last = np.maximum.accumulate(np.where(np.isfinite(assumed), np.arange(len(assumed)), 0))
    assumed = np.where(np.isfinite(rec.z1), assumed, assumed[last])  # held through a gap
    held = np.flatnonzero(np.isfinite(smp.v) & np.isfinite(assumed) & (smp.v != assumed))
    bad = np.flatnonzero(m & ~row_same)
    i = np.searchsorted(held, bad)  # held samples before each differing row
    assert np.all(i > 0), f"rows {bad[i == 0][:10]} differ before any held sample; {why}"
    far = bad[(bad - held[i - 1]) > 64]
    assert far.size == 0, f"rows {far[:10]} differ more than 64 samples after the last held one; {why}"
    assert exact.mean() > 0.5, why
    # a row equal in z1 and z3 but not in z2 is the row published with the control, before the news of
    # sample k-1 came: its z2 is off by exactly one input step, h b0 (v assumed - v applied)
    # (a bound on |dz2| in absolute terms failed after a re-initialisation: its first controls are large)
    k = np.flatnonzero(m & row_same & (rec.z2 != same.z2))
    assert np.all(k > 0), why
    step = rec.config.h * rec.config.b0 * (assumed[k - 1] - smp.v[k - 1])
    assert np.allclose(rec.z2[k] - same.z2[k], step, rtol=1e-9, atol=1e-12), \
        f"rows {k[:10]}: z2 off by {(rec.z2[k] - same.z2[k])[:10]}, one input step is {step[:10]}; {why}"
    return {**c_stats, "exact_fraction": float(exact.mean())}


@pytest.mark.realtime
def test_realtime_session_is_a_real_control_loop(ros_env, tmp_path):
    out = tmp_path / "rt"
    t0 = time.monotonic()
    r = _session(ros_env, "--scenario", "band2", "--realtime", "--rate", "400", "--duration", "40", "--out", str(out))
    wall = time.monotonic() - t0
    assert r.returncode == 0, r.stderr[-3000:]
    assert "real time at 400 samples/s" in r.stderr and "this takes about 10 s" in r.stderr
    assert final_stats((out / "logs" / "controller.log").read_text())["watchdog_trips"] == 0
    assert wall > 10.0  # 4001 samples at 400 per second cannot go faster
    assert "loop latency" in r.stdout
    doc = json.loads((out / "report" / "metrics.json").read_text())
    assert doc["samples"]["n"] == 4001 and doc["scenario"]["mode"] == "realtime"
    assert doc["latency"]["source"]["count"] > 3000
    assert 0 < doc["latency"]["source"]["p50_s"] < 0.02
    assert doc["latency"]["plant_diagnostics"]["rate_hz_target"] == 400.0
    # the default switch-on is at a third; band 2 separates without control
    assert abs(doc["samples"]["control_on_time"] - 40 / 3) < 1e-12
    assert doc["plant"]["omega"] == 0.8
    assert doc["uncontrolled"]["separations"] > 0
    _assert_observer_integrated_the_applied_input(out)


@pytest.mark.realtime
def test_a_controller_stopped_again_and_again_keeps_its_observer_on_what_the_plant_applied(ros_env, tmp_path):
    """A real-time session whose controller is stopped (SIGSTOP) 10 times, 7 times for 40-120 ms and 3
    times for 200-300 ms: each time it misses measurements, the plant holds, decays or zeroes the
    control, and the controller's answers come late and out of step with the plant's guess of which
    sample they answer; after a long stop (more than max_prediction_samples lost) it re-initialises its
    observer.  The observer must still integrate what the plant applied: every row equals the re-run on
    the recorded applied controls but while the plant's news was on its way, and the rows keep their
    sample (before, the report shifted them by the stall's lag, news the plant thought needless were
    never sent, and a re-initialisation dropped the news of the samples queued after the gap)."""
    import random
    import threading

    out = tmp_path / "stalled"
    p = _start(ros_env, "--scenario", "band2", "--realtime", "--rate", "400", "--duration", "40", "--out", str(out))
    stalls: list[float] = []
    try:
        head = _read_until_time(p, 2.0, 90)  # through the session's "started ... controller (pid N)" line
        assert "controller (pid " in head and "session: t = " in head, head
        pid = int(head.split("controller (pid ")[1].split(")")[0])
        rng = random.Random(13)

        def stall() -> None:
            for n in range(10):
                time.sleep(rng.uniform(0.15, 0.45))
                # 200 ms at 400 Hz: 80 samples, more than max_prediction_samples (50) + the queue (10)
                s = rng.uniform(0.2, 0.3) if n % 3 == 2 else rng.uniform(0.04, 0.12)
                try:
                    os.kill(pid, signal.SIGSTOP)
                    time.sleep(s)
                finally:
                    os.kill(pid, signal.SIGCONT)
                stalls.append(s)

        staller = threading.Thread(target=stall, daemon=True)
        staller.start()
        stdout, stderr = p.communicate(timeout=240)
        staller.join(30)
    finally:
        _cleanup(p)
    assert p.returncode == 0, (head + stderr)[-3000:]
    assert len(stalls) == 10, stalls
    c_stats = _assert_observer_integrated_the_applied_input(out)
    assert c_stats["meas_lost"] > 0 and c_stats["input_corrections"] > 0, c_stats  # the stalls did bite
    assert c_stats["resets"] >= 1, c_stats  # a long one re-initialised the observer
    # the news waiting when the controller resumes are taken before its measurements: what stays off is
    # the few rows published before a news that was still on its way
    assert c_stats["exact_fraction"] > 0.95, c_stats


def _read_until_time(proc, t_min: float, timeout: float) -> str:
    """Lines of proc.stderr until a progress line shows simulation time >= t_min (or the timeout)."""
    seen = []
    end = time.monotonic() + timeout
    while time.monotonic() < end:
        line = proc.stderr.readline()
        if not line:
            break
        seen.append(line)
        if line.startswith("session: t = ") and float(line.split()[3]) >= t_min:
            break
    return "".join(seen)


def _start(ros_env, *argv) -> subprocess.Popen:
    return subprocess.Popen([sys.executable, "-m", "gear_loop.cli.session", *argv], stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True, env=ros_env, cwd=REPO, start_new_session=True)


def _cleanup(p: subprocess.Popen) -> None:
    """If a test failed half-way: stop the session the way a user would (it stops its children)."""
    if p.poll() is None:
        os.killpg(p.pid, signal.SIGINT)
        try:
            p.wait(60)
        except subprocess.TimeoutExpired:
            how = request_stacks(p)  # its Python stacks go to its stderr: shown with the failure
            try:
                out, err = p.communicate(timeout=3)
            except subprocess.TimeoutExpired:
                p.kill()
                out, err = p.communicate()
            print(f"session (pid {p.pid}) did not stop within 60 s after SIGINT; killed. Python stacks ({how}) "
                  f"and output:\n{out[-3000:]}\n{err[-6000:]}")


@pytest.mark.kilted_only
def test_a_child_dying_early_is_named_and_the_recording_kept(ros_env, tmp_path):
    out = tmp_path / "dies"
    p = _start(ros_env, "--scenario", str(_scenario(tmp_path)), "--realtime", "--duration", "200", "--out", str(out))
    try:
        head = _read_until_time(p, 5.0, 90)
        assert "session: t = " in head, head
        pid = int(head.split("controller (pid ")[1].split(")")[0])
        os.killpg(pid, signal.SIGKILL)
        stdout, stderr = p.communicate(timeout=120)
    finally:
        _cleanup(p)
    stderr = head + stderr
    assert p.returncode == 1, stderr[-3000:]
    assert "controller exited early with status -9" in stderr
    summ = read_summary(out / "session.mcap")       # finished by the recorder's clean stop
    assert summ.topics["/gear/plant_state"].message_count > 100
    assert (out / "report" / "report.md").is_file()


def test_sigint_to_the_session_stops_everything_and_keeps_the_recording(ros_env, tmp_path):
    out = tmp_path / "int"
    p = _start(ros_env, "--scenario", str(_scenario(tmp_path)), "--realtime", "--duration", "200", "--out", str(out),
               "--no-report")
    try:
        head = _read_until_time(p, 5.0, 90)
        assert "session: t = " in head, head
        pids = [int(x.split(")")[0]) for x in head.split("(pid ")[1:]]
        os.killpg(p.pid, signal.SIGINT)
        stdout, stderr = p.communicate(timeout=120)
    finally:
        _cleanup(p)
    assert p.returncode == 130, (head + stderr)[-3000:]
    assert "interrupted; stopping" in stderr
    for pid in pids:  # every child is gone
        with pytest.raises(ProcessLookupError):
            os.kill(pid, 0)
    summ = read_summary(out / "session.mcap")
    assert summ.topics["/gear/displacement"].message_count > 100
    assert not (out / "report").exists()


@pytest.mark.realtime
def test_a_recorder_that_is_late_for_the_controller_loses_nothing(tmp_path, scenario, ros_domain_id, monkeypatch):
    """The recorder frozen (SIGSTOP, 6 s) the moment the controller starts, so that it cannot discover the
    controller's topics: the plant must not start before it has, and the recording holds every message
    of every loop topic from sequence 1 (before, the first controls of a real-time session could be lost
    while the session still said '0 missing')."""
    import argparse
    import os
    import threading

    from gear_loop.report import load_session
    from gear_loop.report.completeness import topic_completeness
    from gear_loop.session import supervisor
    from gear_loop.session.plan import plan_from_args
    from gear_loop.session.run import run_session
    from gear_adrc.nodes.params import NODE_PARAMETERS
    from gear_sim.spec import defaults
    from gear_sim import contract as C

    queue_depth = defaults(NODE_PARAMETERS)["measurement_queue_depth"]
    monkeypatch.setenv("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")
    children = {}
    real_start = supervisor.Child.start

    def start(self, env, cwd, nice=0, cpus=None):
        real_start(self, env, cwd, nice=nice, cpus=cpus)
        children[self.name] = self
        if self.name == "controller":
            rec = children["recorder"]
            os.killpg(rec.pid, signal.SIGSTOP)
            threading.Timer(6.0, lambda: os.killpg(rec.pid, signal.SIGCONT)).start()

    monkeypatch.setattr(supervisor.Child, "start", start)
    args = argparse.Namespace(scenario=str(scenario), duration=6.0, control_on="3", lockstep=False, realtime=True,
                              rate=None, plant_sets=[], ctl_sets=[], domain_id=ros_domain_id,
                              out=str(tmp_path / "late"), timeout=None, stop_timeout=10.0, no_report=False)
    said = []
    outcome = run_session(plan_from_args(args), say=said.append)
    logs = tmp_path / "late" / "logs"
    story = "\n".join(said + [f"{n}: {final_stats((logs / f'{n}.log').read_text())}" for n in ("plant", "controller")
                              if (logs / f"{n}.log").is_file()])
    assert outcome.status == 0, story
    items = {c.topic: c for c in topic_completeness(load_session(outcome.mcap))}
    ctl = final_stats((logs / "controller.log").read_text())
    for t in (C.DISPLACEMENT, C.CONTROL, C.PLANT_STATE, C.OBSERVER_STATE, C.CLOCK_TOPIC):
        c = items.get(t.resolve())
        assert c is not None, (t.resolve(), story)
        assert c.missing == 0 and c.gaps == () and c.recorded == c.published, (c, story)
        # the plant published all 601 samples; the controller one control a measurement that reached it
        assert c.published == (601 if t.publisher == "plant" else ctl["controls_published"]), (c, story)
    # every measurement the controller took was answered; the others were counted lost (a loaded machine
    # may deschedule it for longer than its queue holds: it predicts through them), but for those still
    # in its queue when it was stopped (at most the queue's depth) and the last, sent as the plant stopped
    assert ctl["controls_published"] == ctl["meas_received"], story
    assert ctl["meas_received"] + ctl["meas_lost"] >= 600 - queue_depth, story
    # whatever else was published before the recorder listened (the controller's diagnostics) is named
    line = next(s for s in outcome.report_lines if s.startswith("recording "))
    lacking = [c.topic for c in items.values() if c.missing]
    assert all(t in line for t in lacking) and line.startswith("recording INCOMPLETE" if lacking else "recording complete")


#: the README's commands and the modules they run from the checkout
README_COMMANDS = {"gear-session": ["-m", "gear_loop.cli.session"], "gear-sim": ["-m", "gear_loop.cli"],
                   "gear-adrc": ["-m", "gear_loop.cli.adrc"]}


def _readme_session_lines() -> list[str]:
    """The README's session, report and evaluate lines, in its order: lockstep, real time, report, evaluate."""
    from conftest import readme_commands

    lines = [*readme_commands("gear-session "), *readme_commands("gear-sim report "),
             *readme_commands("gear-adrc evaluate ")]
    assert len(lines) == 4 and "--realtime" in lines[1], lines
    return lines


def _run_readme_lines(lines: list[str], ros_env: dict[str, str], cwd: Path) -> None:
    """Each line as written, from ``cwd``: it exits 0 and warns of no unsettled window."""
    env = dict(ros_env, PYTHONPATH=str(REPO))
    for line in lines:
        words = line.split()
        r = run_or_dump([sys.executable, *README_COMMANDS[words[0]], *words[1:]], env=env, cwd=cwd, timeout=400)
        assert r.returncode == 0, (line, r.stderr[-3000:])
        assert "not settled" not in r.stdout + r.stderr, (line, r.stdout[-2000:])


def _plant_states(recording: Path) -> int:
    return read_summary(recording).topics["/gear/plant_state"].message_count


# The README's two sessions are two tests (each its own folder): the lockstep one with the lines that
# read its recording, and the real-time one.  Each takes most of the machine's CPU while it runs (the
# lockstep loop runs as fast as it can, the 500 Hz loop uses about one core), so one worker runs them
# one after the other (one xdist group) rather than two workers at once beside the other ROS tests.
@pytest.mark.xdist_group("readme_sessions")
@pytest.mark.kilted_only
def test_readme_lockstep_session_report_and_evaluate_as_written(ros_env, tmp_path):
    """The README's lockstep session, then its report and evaluate lines on that recording, in a fresh
    folder: each exits 0 and leaves what it says (a recording with every sample, the session's report and
    the report line's); no settling warning."""
    lockstep, _, report, evaluate = _readme_session_lines()
    _run_readme_lines([lockstep, report, evaluate], ros_env, tmp_path)
    # 300 time units, t = 0, h, ..., 300: lockstep records every sample
    assert _plant_states(tmp_path / "results/b2/session.mcap") == 30001
    assert (tmp_path / "results/b2/report2/report.md").is_file()
    assert (tmp_path / "results/b2/report/report.md").is_file()


@pytest.mark.xdist_group("readme_sessions")
@pytest.mark.kilted_only
def test_readme_realtime_session_as_written(ros_env, tmp_path):
    """The README's real-time session line in a fresh folder: it exits 0, with no settling warning, and
    records the most of the 300 time units' samples."""
    _run_readme_lines([_readme_session_lines()[1]], ros_env, tmp_path)
    count = _plant_states(tmp_path / "results/rt/session.mcap")
    assert count > 0.9 * 30001, count
