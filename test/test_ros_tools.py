"""The real upstream ROS 2 tools against the installed package: ros2 launch, param, lifecycle, topic.

Every test here starts the installed executables (``pip install .`` into a
fresh venv, :mod:`installed_package`) through the real ``ros2`` command line
(the system's, or the ros2cli/launch wheels scripts/setup_env.sh installs),
as a ROS user would, and checks the result with independent readers (the
``mcap`` library for recordings).  ``ros2`` verbs run with ``--no-daemon``, so
that no daemon outlives a test.
"""
from __future__ import annotations

import os
import re
import signal
from pathlib import Path

import pytest

from installed_package import install_package, installed_env, ros2_command
from test_ros_peers import NodeProcess, final_stats, run_or_dump

pytestmark = pytest.mark.ros

#: what launch prints for each process it starts / that ends
STARTED = re.compile(r"\[INFO\] \[(\w+)-\d+\]: process started with pid \[(\d+)\]")
CLEAN = re.compile(r"\[INFO\] \[(\w+)-\d+\]: process has finished cleanly")


@pytest.fixture(scope="module")
def installed(tmp_path_factory) -> Path:
    return install_package(tmp_path_factory.mktemp("install"))


@pytest.fixture
def ros2() -> list[str]:
    return ros2_command()


@pytest.fixture
def env(ros_env, installed) -> dict:
    return installed_env(ros_env, installed)


def _alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    try:  # a zombie is gone for our purposes
        return Path(f"/proc/{pid}/stat").read_text().split(")")[-1].split()[0] != "Z"
    except OSError:
        return False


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
        # the recorder's status line names every topic of the contract as flowing: the loop runs
        launch.wait_for(rf"gear-record: \d+ messages \([\d.]+/s\), {len(C.TOPICS)}/{len(C.TOPICS)} topics", 90, count=2)
        rc, text = stop_launch(launch)
    finally:
        launch.kill()
    started = dict(STARTED.findall(text))
    assert set(started) == {"plant", "controller", "record"}, text[-3000:]
    assert rc == 0, text[-4000:]
    assert sorted(CLEAN.findall(text)) == ["controller", "plant", "record"], text[-4000:]
    assert "process has died" not in text
    assert not [n for n, pid in started.items() if _alive(int(pid))]
    plant = final_stats(text[text.index("plant: stopped"):])
    assert plant["samples"] > 300 and plant["controls_received"] > 0.9 * plant["samples"], text[-3000:]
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


def test_ros2_launch_refuses_an_unknown_scenario(ros2, env, tmp_path):
    r = run_or_dump([*ros2, "launch", "gear_sim", "gear_loop.launch.py", "scenario:=band9",
                     f"output:={tmp_path / 'x.mcap'}"], env=env, cwd=tmp_path, timeout=60)
    text = r.stdout + r.stderr
    assert r.returncode != 0, text
    assert 'Argument "scenario" provided value "band9" is not valid' in text and "'band5'" in text, text
    assert not STARTED.findall(text)
    assert not list(tmp_path.glob("x.mcap*"))


def ros2_param_get(ros2, env, tmp_path, node: str, name: str) -> str:
    r = run_or_dump([*ros2, "param", "get", "--no-daemon", "--spin-time", "5", "--timeout", "20", node, name],
                    env=env, cwd=tmp_path, timeout=90)
    assert r.returncode == 0, r.stdout + r.stderr
    return r.stdout.strip()


# =========================================================================== 2: namespaces
def test_two_namespaced_loops_run_different_scenarios(ros2, env, tmp_path):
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
            launches[ns].wait_for(r"gear-record: \d+ messages \([\d.]+/s\), \d+/\d+ topics", 90)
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
        assert s["samples"] > 100 and s["controls_received"] > 0.9 * s["samples"], text[-3000:]
        msgs = _mcap_messages(tmp_path / ns / "session.mcap")
        loop_topics = {C.resolve_name(t.name, ns) for t in C.TOPICS if t is not C.CLOCK_TOPIC}
        assert loop_topics <= set(msgs), set(msgs)
        assert all(t.startswith(f"/{ns}/") or t == C.CLOCK_TOPIC.name for t in msgs), set(msgs)
