"""The real upstream ROS 2 tools against the installed package: ros2 launch, param, lifecycle, topic.

Every test here starts the installed executables (``pip install .`` into a
fresh venv, :mod:`installed_package`) through the real ``ros2`` command line
(the system's, or the ros2cli/launch wheels scripts/setup_env.sh installs),
as a ROS user would, and checks the result with independent readers (the
``mcap`` library for recordings).  ``ros2 param`` uses the domain's daemon, as
at a terminal (started before the test's nodes, :class:`ros_peers.Ros2Daemon`);
the test's ``env`` stops it at the end, so that no daemon outlives a test.
"""
from __future__ import annotations

import os
import re
import signal
from pathlib import Path

import pytest

from conftest import next_domain_id, readme_commands
from installed_package import installed_env, ros2_command, shared_installation
from ros_peers import (NodeProcess, Ros2Daemon, Ros2DaemonWedged, assert_served, final_stats,
                             process_running, run_or_dump, run_ros2, run_ros2_until_seen)

pytestmark = pytest.mark.ros

#: what launch prints for each process it starts / that ends
STARTED = re.compile(r"\[INFO\] \[(\w+)-\d+\]: process started with pid \[(\d+)\]")
CLEAN = re.compile(r"\[INFO\] \[(\w+)-\d+\]: process has finished cleanly")


@pytest.fixture(scope="module")
def installed() -> Path:
    return shared_installation()


@pytest.fixture
def ros2() -> list[str]:
    return ros2_command()


@pytest.fixture
def env(ros_env, installed, ros2, tmp_path) -> dict:
    env = installed_env(ros_env, installed)
    yield env
    Ros2Daemon(ros2, env, tmp_path).stop()  # the ros2_daemon fixture's, or one a test's ros2 param started


@pytest.fixture
def ros2_daemon(ros2, env, tmp_path) -> Ros2Daemon:
    """The domain's ros2 daemon, running from before the test's nodes start (list it before them), as at a
    terminal: it has discovered them by the first ros2 param (one started at that call may not yet have,
    on a loaded machine).  ``env`` stops it."""
    daemon = Ros2Daemon(ros2, env, tmp_path)
    daemon.start()
    return daemon


def _mcap_messages(path: Path) -> dict[str, list]:
    """topic -> [(sequence, log_time), ...], read by the mcap library (not the project's reader)."""
    from mcap.reader import make_reader

    out: dict[str, list] = {}
    with open(path, "rb") as f:
        for _schema, channel, message in make_reader(f).iter_messages():
            out.setdefault(channel.topic, []).append((message.sequence, message.log_time))
    return out


def launch_loop(ros2, env, tmp_path, *args: str, name: str = "launch") -> NodeProcess:
    return NodeProcess(name, [*ros2, "launch", "gear_sim", "gear_loop.launch.py", *args], env, tmp_path)


def stop_launch(launch: NodeProcess, timeout: float = 60.0) -> tuple[int, str]:
    """SIGINT to ``ros2 launch`` alone (not its process group): launch must stop its children."""
    os.kill(launch.pid, signal.SIGINT)
    rc = launch.wait(timeout)
    return rc, launch.text()


# =========================================================================== 1: ros2 launch
def test_ros2_launch_runs_the_loop_and_sigint_stops_everything_cleanly(ros2, env, tmp_path):
    from gear_sim import contract as C

    out = tmp_path / "bag" / "session.mcap"
    out.parent.mkdir()
    launch = launch_loop(ros2, env, tmp_path, "scenario:=band4", f"output:={out}")
    try:
        # the recorder's status line names every topic of the contract as flowing, and it has taken
        # the messages of more than 300 samples (5 loop messages each): the loop runs (a count, not a
        # number of status lines: on a loaded machine the plant's start-up wait can span several)
        status = re.compile(rf"gear-record: (\d+) messages \([\d.]+/s\), {len(C.TOPICS)}/{len(C.TOPICS)} topics")
        launch.wait_until(lambda t: any(int(n) >= 5 * 340 for n in status.findall(t)), 120,
                          "a recorder status line with every topic and more than 300 samples")
        rc, text = stop_launch(launch)
    finally:
        launch.kill()
    started = dict(STARTED.findall(text))
    assert set(started) == {"plant", "controller", "record"}, text[-3000:]
    assert rc == 0, text[-4000:]
    assert sorted(CLEAN.findall(text)) == ["controller", "plant", "record"], text[-4000:]
    assert "process has died" not in text
    assert not [n for n, pid in started.items() if process_running(int(pid))]
    plant = final_stats(text[text.index("plant: stopped"):])
    assert plant["samples"] > 300, text[-3000:]
    assert_served(plant, why=text[-3000:])
    assert "omega = 1.6" in text  # band4's parameters reached the plant
    # the recording: finished (not .part), every topic there, and every numbered loop message from the first
    assert out.is_file() and not out.with_name(out.name + ".part").exists()
    msgs = _mcap_messages(out)
    assert set(msgs) == {t.resolve() for t in C.TOPICS}, set(msgs)
    for topic in (C.DISPLACEMENT, C.CONTROL, C.PLANT_STATE, C.OBSERVER_STATE, C.CLOCK_TOPIC):
        # as gear_loop.report.completeness: every number 1 .. the highest recorded is there
        seq = {s for s, _ in msgs[topic.resolve()]}
        assert seq == set(range(1, max(seq) + 1)), (topic.name, sorted(set(range(1, max(seq) + 1)) - seq)[:5])
    assert len(msgs[C.DISPLACEMENT.resolve()]) >= plant["samples"]


RECORDER_STATUS = re.compile(r"gear-record: (\d+) messages \([\d.]+/s\), \d+/\d+ topics")


def _recorded_enough(n: int):
    return lambda t: any(int(m) >= n for m in RECORDER_STATUS.findall(t))


def test_ros2_launch_lockstep_runs_with_the_sessions_flow_control_and_records_every_sample(
        ros2, env, tmp_path, ros2_daemon):
    """``lockstep:=true`` sets what gear-session sets (recorder lag, watchdog); the recording holds every sample."""
    from gear_loop.session.wiring import LOCKSTEP_RECORDER_LAG, measurement_timeout
    from gear_sim import contract as C

    out = tmp_path / "lockstep.mcap"
    launch = launch_loop(ros2, env, tmp_path, "scenario:=band4", "lockstep:=true", "control_on:=5.0",
                         f"output:={out}")
    try:
        launch.wait_until(_recorded_enough(5 * 2000), 180, "a recorder status line with 2000 samples")
        assert ros2_param_get(ros2, env, tmp_path, "/plant", "lockstep_recorder_lag") == \
            f"Integer value is: {LOCKSTEP_RECORDER_LAG}"
        assert ros2_param_get(ros2, env, tmp_path, "/plant", "lockstep") == "Boolean value is: True"
        assert ros2_param_get(ros2, env, tmp_path, "/controller", "measurement_timeout") == \
            f"Double value is: {measurement_timeout({})}"
        rc, text = stop_launch(launch)
    finally:
        launch.kill()
    assert rc == 0, text[-4000:]
    assert sorted(CLEAN.findall(text)) == ["controller", "plant", "record"], text[-4000:]
    plant = final_stats(text[text.index("plant: stopped"):])
    assert plant["samples"] >= 2000 and plant["failsafe_samples"] == 0, text[-3000:]
    msgs = _mcap_messages(out)
    for topic in (C.DISPLACEMENT, C.CONTROL, C.PLANT_STATE, C.OBSERVER_STATE, C.CLOCK_TOPIC):
        seq = sorted(s for s, _ in msgs[topic.resolve()])
        assert seq == list(range(1, len(seq) + 1)), topic.name  # every one from the first, none twice
    # every sample the plant integrated is in the recording, with its control
    assert len(msgs[C.PLANT_STATE.resolve()]) == plant["samples"]
    assert len(msgs[C.DISPLACEMENT.resolve()]) >= plant["samples"]
    assert len(msgs[C.CONTROL.resolve()]) >= plant["controls_received"]


def test_ros2_launch_ends_non_zero_when_a_node_dies(ros2, env, tmp_path):
    """A killed recorder ends the launch (the others stopped) with a non-zero status naming it."""
    launch = launch_loop(ros2, env, tmp_path, "scenario:=band4", f"output:={tmp_path / 'x.mcap'}")
    try:
        text = launch.wait_until(_recorded_enough(500), 120, "a recorder status line with 100 samples")
        started = dict(STARTED.findall(text))
        os.kill(int(started["record"]), signal.SIGKILL)
        rc = launch.wait(60)
        text = launch.text()
    finally:
        launch.kill()
    assert rc != 0, text[-4000:]
    assert re.search(r"record-\d+ exited with status -9: stopping the loop", text), text[-3000:]
    assert sorted(CLEAN.findall(text)) == ["controller", "plant"], text[-4000:]
    assert not [n for n, pid in started.items() if process_running(int(pid))]


def test_readme_launch_lines_as_written(ros2, env, tmp_path):
    """The README's launch lines, in a fresh folder, all at once: a loop, and a namespaced second loop beside it."""
    from gear_sim import contract as C

    lines = readme_commands("ros2 launch ")
    assert len(lines) >= 2 and any("namespace:=" in line for line in lines), lines
    launches = {}
    try:
        for name, line in enumerate(lines):
            words = line.split()
            launches[f"launch{name}"] = NodeProcess(f"launch{name}", [*ros2, *words[1:]], env, tmp_path, cwd=tmp_path)
        for lp in launches.values():
            lp.wait_until(_recorded_enough(5 * 200), 120, "a recorder status line with 200 samples")
        results = {name: stop_launch(lp) for name, lp in launches.items()}
    finally:
        for lp in launches.values():
            lp.kill()
    for name, (rc, text) in results.items():
        assert rc == 0, (name, text[-3000:])
        assert "process has died" not in text, (name, text[-3000:])
    for line in lines:
        args = dict(w.split(":=", 1) for w in line.split() if ":=" in w)
        msgs = _mcap_messages(tmp_path / args["output"])
        n = len(msgs[C.resolve_name(C.DISPLACEMENT.name, args.get("namespace", ""))])
        assert n >= 200, (line, {t: len(m) for t, m in msgs.items()})


def test_ros2_launch_refuses_an_unknown_scenario(ros2, env, tmp_path):
    r = run_or_dump([*ros2, "launch", "gear_sim", "gear_loop.launch.py", "scenario:=band9",
                     f"output:={tmp_path / 'x.mcap'}"], env=env, cwd=tmp_path, timeout=60)
    text = r.stdout + r.stderr
    assert r.returncode != 0, text
    assert 'Argument "scenario" provided value "band9" is not valid' in text and "'band5'" in text, text
    assert not STARTED.findall(text)
    assert not list(tmp_path.glob("x.mcap*"))


def ros2_param_get(ros2, env, tmp_path, node: str, name: str) -> str:
    return ros2_param(ros2, env, tmp_path, "get", node, name, stdout_only=True).strip()


# =========================================================================== 2: namespaces
def test_two_namespaced_loops_run_different_scenarios(ros2, env, tmp_path, ros2_daemon):
    """The shipped files' ``/**/plant:`` sections reach /robot1/plant and /robot2/plant (a ``plant:`` key did not)."""
    from gear_sim import contract as C

    loops = {"robot1": ("band2", "0.8", "true"), "robot2": ("band4", "1.6", "false")}
    launches = {}
    try:
        for ns, (scenario, _, clock) in loops.items():
            (tmp_path / ns).mkdir()
            launches[ns] = launch_loop(ros2, env, tmp_path, f"namespace:={ns}", f"scenario:={scenario}",
                                       f"publish_clock:={clock}", f"output:={tmp_path / ns / 'session.mcap'}",
                                       name=ns)
        for ns, (_, omega, _) in loops.items():
            # running: the recorder has the messages of more than 100 samples (4 or 5 each)
            launches[ns].wait_until(lambda t: any(int(n) >= 600 for n in re.findall(
                r"gear-record: (\d+) messages \([\d.]+/s\), \d+/\d+ topics", t)), 120,
                "a recorder status line with more than 100 samples")
            assert ros2_param_get(ros2, env, tmp_path, f"/{ns}/plant", "omega") == f"Double value is: {omega}"
            assert ros2_param_get(ros2, env, tmp_path, f"/{ns}/controller", "beta3") == "Double value is: 50000.0"
        results = {ns: stop_launch(lp) for ns, lp in launches.items()}
    finally:
        for lp in launches.values():
            lp.kill()
    for ns, (rc, text) in results.items():
        assert rc == 0, text[-3000:]
        assert f"omega = {loops[ns][1]}" in text and f"/{ns}/gear/displacement" in text
        s = final_stats(text[text.index("plant: stopped"):])
        assert s["samples"] > 100, text[-3000:]
        assert_served(s, why=text[-3000:])
        msgs = _mcap_messages(tmp_path / ns / "session.mcap")
        loop_topics = {C.resolve_name(t.name, ns) for t in C.TOPICS if t is not C.CLOCK_TOPIC}
        assert loop_topics <= set(msgs), set(msgs)
        assert all(t.startswith(f"/{ns}/") or t in (C.CLOCK_TOPIC.name, C.DIAGNOSTICS.name) for t in msgs), set(msgs)


def ros2_param(ros2, env, tmp_path, *args: str, stdout_only: bool = False) -> str:
    """``ros2 param VERB ... ARGS``: its output (stdout + stderr); fails the test on a non-zero exit.

    Again while the node is not seen yet (loaded machine, many nodes); the first call of a test starts
    the domain's ros2 daemon, as at a terminal (:func:`run_ros2_until_seen`)."""
    verb, rest = args[0], args[1:]
    r = run_ros2_until_seen([*ros2, "param", verb, "--spin-time", "1", "--timeout", "20", *rest],
                            daemon=Ros2Daemon(ros2, env, tmp_path), env=env, cwd=tmp_path)
    assert r.returncode == 0, f"ros2 param {' '.join(args)}:\n{r.stdout}{r.stderr}"
    return r.stdout if stdout_only else r.stdout + r.stderr


def _ros2_run(ros2, pkg: str, exe: str, *args: str) -> list[str]:
    return [*ros2, "run", pkg, exe, "--ros-args", *args]


@pytest.fixture
def running_loop(ros2, env, tmp_path, installed):
    """``ros2 run`` controller and plant (band4, real time) from the installed package."""
    params = str(installed / "share" / "gear_sim" / "msg_configs" / "band4.yaml")
    ctl = NodeProcess("controller", _ros2_run(ros2, "gear_adrc", "controller", "--params-file", params), env, tmp_path)
    plant = NodeProcess("plant", _ros2_run(ros2, "gear_sim", "plant", "--params-file", params,
                                           "-p", "wait_for_controller:=true"), env, tmp_path)
    try:
        plant.wait_for(r"controller connected", 60)
        yield plant, ctl
    finally:
        plant.kill()
        ctl.kill()


# =========================================================================== 3 and 6: the sample time, read-only
def test_the_sample_time_is_read_only_in_both_nodes_with_rclpys_message(ros2, env, tmp_path, ros2_daemon,
                                                                       running_loop):
    plant, ctl = running_loop
    docs = (Path(__file__).resolve().parents[1] / "docs" / "ros.md").read_text()
    quoted = re.search(r"`ros2 param set /controller h 0\.02`\s+prints `([^`]+)`", docs)
    assert quoted, "docs/ros.md must quote what ros2 param set prints for a read-only parameter"
    for node in ("/plant", "/controller"):
        out = ros2_param(ros2, env, tmp_path, "set", node, "h", "0.02")
        assert "Setting parameter failed: Trying to set a read-only parameter: h." in out, out
        assert quoted.group(1) in out, (quoted.group(1), out)
        assert "Read only: true" in ros2_param(ros2, env, tmp_path, "describe", node, "h")
        assert ros2_param(ros2, env, tmp_path, "get", node, "h").strip() == "Double value is: 0.01"
    # a writable gain still changes at run time
    assert "Set parameter successful" in ros2_param(ros2, env, tmp_path, "set", "/controller", "beta3", "40000.0")
    assert plant.proc.poll() is None and ctl.proc.poll() is None


# =========================================================================== 5: dump -> load
def test_param_dump_loads_back_into_the_same_node_infinite_defaults_too(ros2, env, tmp_path, ros2_daemon,
                                                                        running_loop):
    plant, ctl = running_loop
    for node, infinite in (("/controller", ("output_limit", "rate_limit")), ("/plant", ("actuator_limit",))):
        dump = ros2_param(ros2, env, tmp_path, "dump", node)
        f = tmp_path / f"{node.strip('/')}.yaml"
        f.write_text(dump)
        for name in infinite:
            assert f"{name}: .inf" in dump, dump
        out = ros2_param(ros2, env, tmp_path, "load", node, str(f))
        failed = [ln for ln in out.splitlines() if "failed" in ln]
        # every parameter loads, except the read-only ones (set at start-up only: rclpy's refusal)
        assert all("Trying to set a read-only parameter" in ln for ln in failed), failed
        for name in infinite:
            assert f"Set parameter {name} successful" in out, out
            assert ros2_param(ros2, env, tmp_path, "get", node, name).strip() == "Double value is: inf"
    assert plant.proc.poll() is None and ctl.proc.poll() is None
    # and the dump starts a fresh /plant (in a domain of its own) as its parameter file
    fresh = run_or_dump(_ros2_run(ros2, "gear_sim", "plant", "--params-file", str(tmp_path / "plant.yaml"),
                                  "-p", "max_samples:=50", "-p", "wait_for_controller:=false"),
                        env={**env, "ROS_DOMAIN_ID": str(next_domain_id())}, cwd=tmp_path, timeout=90)
    assert fresh.returncode == 0 and "omega = 1.6" in fresh.stdout + fresh.stderr, fresh.stderr[-3000:]


# =========================================================================== the ros2 daemon, wedged
@pytest.mark.kilted_only
def test_a_wedged_ros2_daemon_is_killed_with_its_stacks_and_the_command_goes_again(ros2, env, tmp_path):
    """What a user at a terminal does with a ros2 daemon that stopped answering (ros2/ros2cli#737): kill it;
    the next command starts a fresh one (:class:`ros_peers.Ros2Daemon`).  The wedge is made here:
    the daemon is stopped (SIGSTOP) once it serves, so that ``ros2 node list`` waits for its answer."""
    daemon = Ros2Daemon(ros2, env, tmp_path)
    daemon.start()
    (old,) = daemon.pids()
    os.kill(old, signal.SIGSTOP)
    with pytest.warns(Ros2DaemonWedged, match=rf"daemon of domain {env['ROS_DOMAIN_ID']} \(pids \[{old}\]\) "
                                              r"stopped answering: node list --spin-time 1 hung 15 s") as seen:
        r = run_ros2_until_seen([*ros2, "node", "list", "--spin-time", "1"], timeout=15, daemon=daemon,
                                env=env, cwd=tmp_path)
    assert r.returncode == 0, r.stdout + r.stderr
    message = str(seen[0].message)
    # its Python stacks: the XML-RPC server loop it was stopped in
    assert re.search(r"(Current thread|Thread) 0x[0-9a-f]+ \(most recent call first\)", message), message
    assert re.search(r'File ".*ros2cli/daemon/__init__\.py", line \d+ in serve', message), message
    assert not process_running(old)
    (new,) = daemon.pids()
    assert new != old and daemon.listening()
    daemon.stop()
    assert not daemon.listening() and not daemon.pids()


# =========================================================================== 4: one /clock per domain
# the second plant must discover the first within its 4 s before the check, which a loaded machine
# may not give it: it runs with the real-time tests, on a quiet machine
@pytest.mark.realtime
def test_one_clock_per_domain_a_second_clock_publisher_is_refused(ros2, env, tmp_path, running_loop):
    """A second loop (namespace robot2) with publish_clock true refuses to start; with false it runs; one publisher."""
    second = run_or_dump(_ros2_run(ros2, "gear_sim", "plant", "-r", "__ns:=/robot2", "-p", "max_samples:=50"),
                         env=env, cwd=tmp_path, timeout=90)
    text = second.stdout + second.stderr
    assert second.returncode == 2, text[-3000:]
    assert "refusing to start: /plant already publish(es) /clock, and publish_clock is true" in text, text
    assert "publish_clock:=false" in text
    quiet = run_or_dump(_ros2_run(ros2, "gear_sim", "plant", "-r", "__ns:=/robot2", "-p", "max_samples:=200",
                                  "-p", "publish_clock:=false"), env=env, cwd=tmp_path, timeout=90)
    assert quiet.returncode == 0 and "200 samples" in quiet.stdout, quiet.stderr[-3000:]
    r = run_ros2([*ros2, "topic", "info", "--no-daemon", "--spin-time", "6", "-v", "/clock"],
                 env=env, cwd=tmp_path, timeout=60)
    assert r.returncode == 0 and "Publisher count: 1" in r.stdout, r.stdout + r.stderr
    assert re.search(r"Node name: plant\s+Node namespace: /\s", r.stdout), r.stdout
