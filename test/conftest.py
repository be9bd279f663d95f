"""Shared test fixtures.

``ros_env``: an environment for child processes that start ROS 2 nodes, with
DDS kept on this machine (ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST) and a
ROS_DOMAIN_ID of the test's own, so that tests never see each other's traffic.

``offline``, ``small``, ``loaded``, ``report``: recorded sessions with known
numbers and what the report makes of them (see report_sessions.py).

``scenario``: a session scenario file (a ROS parameter YAML, band 4 at 500
samples/s) for the session's input checks and runs without ROS nodes.

A test that runs longer than pytest-timeout's ``timeout`` (pytest.ini) first gets the Python stacks of
every child it started (ros_peers.NodeProcess) into its failure report, and the children killed
(:func:`ros_peers.stop_children`), then pytest-timeout dumps the test's own stacks and fails it.
"""
from __future__ import annotations

import fcntl
import itertools
import os
import re
import signal
import sys
import tempfile
import threading
from pathlib import Path

import pytest
import yaml

from report_sessions import loaded, offline, report, small  # noqa: F401 (fixtures of the report's tests)

REPO = Path(__file__).resolve().parents[1]

# Domain ids 1..200 are handed out one per test that asks.  Each id is claimed with an
# exclusive lock on a file in the temporary folder, held until the test ends, so that
# test runs at the same time on this machine (other checkouts, other users) never share
# a domain; the search starts at an offset from the process id.
_BASE = os.getpid() % 200
_ids = itertools.count(0)
_LOCK_DIR = Path(tempfile.gettempdir())


def claim_domain_id() -> tuple[int, int]:
    """A free domain id and the open lock file that holds it (close it to release the id)."""
    for _ in range(400):
        dom = 1 + (_BASE + next(_ids)) % 200
        fd = os.open(_LOCK_DIR / f"gear-ros-domain-{dom}.lock", os.O_RDWR | os.O_CREAT, 0o666)
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except OSError:
            os.close(fd)
            continue
        return dom, fd
    raise RuntimeError("no free ROS_DOMAIN_ID in 1..200: too many test runs at once on this machine")


def next_domain_id() -> int:
    """A domain id claimed for the rest of this process (for helpers outside a test's fixture)."""
    return claim_domain_id()[0]


def readme_commands(prefix: str) -> list[str]:
    """The README's shell lines that start with ``prefix``, continuation lines joined, comments cut."""
    text = (REPO / "README.md").read_text(encoding="utf-8")
    blocks = re.findall(r"^```bash\n(.*?)^```", text, re.S | re.M)
    lines = [re.sub(r"\s+#.*$", "", line).strip() for line in "\n".join(blocks).replace("\\\n", " ").splitlines()]
    return [" ".join(line.split()) for line in lines if line.startswith(prefix)]


@pytest.fixture
def ros_domain_id():
    dom, fd = claim_domain_id()
    try:
        yield dom
    finally:
        os.close(fd)


@pytest.fixture
def rclpy_context(ros_domain_id: int):
    """An rclpy context of the test's own, initialised on its domain, shut down after it."""
    import rclpy

    ctx = rclpy.Context()
    rclpy.init(context=ctx, domain_id=ros_domain_id)
    yield ctx
    rclpy.try_shutdown(context=ctx)


@pytest.fixture
def ros_env(ros_domain_id: int) -> dict[str, str]:
    env = dict(os.environ)
    env["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"
    env["ROS_DOMAIN_ID"] = str(ros_domain_id)
    env.pop("ROS_STATIC_PEERS", None)
    env["PYTHONUNBUFFERED"] = "1"
    # a child that dies of a fatal signal (or gets SIGABRT from a helper because it hung before it
    # registered its SIGUSR1 stack dump) writes its Python stacks to stderr (ros_peers.py)
    env["PYTHONFAULTHANDLER"] = "1"
    # the source tree first, so that tests run what is checked out
    env["PYTHONPATH"] = os.pathsep.join([str(REPO)] + [p for p in env.get("PYTHONPATH", "").split(os.pathsep) if p])
    return env


@pytest.fixture
def sim_cli(capfd):
    """``gear-sim ARGV`` run in this process (test/cli_run.py), from ``cwd``: a ``CompletedProcess``."""
    import cli_run

    return lambda *argv, cwd=None: cli_run.gear_sim(argv, capfd, cwd)


@pytest.fixture
def adrc_cli(capfd):
    """``gear-adrc ARGV`` run in this process (test/cli_run.py): a ``CompletedProcess``."""
    import cli_run

    return lambda *argv, cwd=None: cli_run.gear_adrc(argv, capfd, cwd)


@pytest.fixture
def python_exe() -> str:
    return sys.executable


@pytest.fixture
def scenario(tmp_path):
    p = tmp_path / "mine.yaml"
    p.write_text(yaml.safe_dump({
        "gear_plant": {"ros__parameters": {"omega": 1.6, "h": 0.01, "rate_hz": 500.0}},
        "gear_controller": {"ros__parameters": {"beta3": 5e4}}}))
    return p


#: the modules whose tests take longest (tens of seconds each: real nodes, sessions, the ros2 command line),
#: collected first: test.sh's parallel runs hand the tests out one by one in collection order
#: (--dist loadgroup --no-loadscope-reorder; a group's tests go together), and these came near the
#: end, so a run's last minute waited for one or two of them while the other workers had nothing
#: left to do.  (test_ros_tools.py not first: its first tests wait
#: for the one shared installation, installed_package.shared_installation.)
LONG_MODULES_FIRST = ("test_replay_control.py", "test_ros_lifecycle.py", "test_loop_session.py", "test_ros_tools.py",
                      "test_ros_params.py", "test_install.py")
#: the longest single tests, before even those modules: the README's lockstep session with its report and
#: evaluate lines (the CPU-heaviest test of the parallel part) and its real-time session
LONG_TESTS_FIRST = ("test_readme_lockstep_session_report_and_evaluate_as_written",
                    "test_readme_realtime_session_as_written")


def _is_offline(item) -> bool:
    """No ROS 2 participant (no ``ros_domain_id``, which ``ros_env`` and every DDS fixture build on) and not
    marked ``ros`` or ``realtime``: the numerical core, the command line's offline verbs, the files."""
    return ("ros_domain_id" not in getattr(item, "fixturenames", ())
            and item.get_closest_marker("ros") is None and item.get_closest_marker("realtime") is None)


@pytest.hookimpl(tryfirst=True)  # before -m deselects: the marker it selects on is added here
def pytest_collection_modifyitems(config, items):
    for item in items:
        if _is_offline(item):
            item.add_marker(pytest.mark.offline)
    first = {name: i for i, name in enumerate(LONG_TESTS_FIRST)}
    rank = {name: len(first) + i for i, name in enumerate(LONG_MODULES_FIRST)}
    rest = len(first) + len(rank)

    def order(item) -> int:
        return first.get(getattr(item, "originalname", item.name), rank.get(item.path.name, rest))

    items.sort(key=order)  # stable: the rest keep their order


@pytest.hookimpl(hookwrapper=True, optionalhook=True)
def pytest_timeout_set_timer(item, settings):
    """pytest-timeout's alarm, preceded by the children's stacks (see the module docstring)."""
    yield
    if settings.method != "signal" or threading.current_thread() is not threading.main_thread():
        return
    fail = signal.getsignal(signal.SIGALRM)
    if not callable(fail):
        return

    def on_timeout(signum, frame):
        from ros_peers import stop_children

        children = stop_children()
        if children:
            item.add_report_section("call", "children's stacks at the timeout", children)
        fail(signum, frame)

    signal.signal(signal.SIGALRM, on_timeout)
