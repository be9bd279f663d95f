"""Fixtures of the ROS tests (no tests here): node processes, commands, the nodes' final statistics, the
probe peer's command (test/ros_probe.py), the ros2 daemon of a test's domain, the host's load.

Hung children: every helper here that waits for a process with a timeout (:class:`NodeProcess`,
:func:`wait_or_dump`, :func:`run_or_dump`) first asks a child that is still running for its Python stacks
(SIGUSR1: the nodes and tools register ``faulthandler`` for it, see ``gear_sim.ros.runtime``; a child that
has not registered it yet gets SIGABRT, which ``PYTHONFAULTHANDLER`` turns into a dump), puts them into the
failure message and only then kills it.  A test that hangs anywhere else meets pytest-timeout (pytest.ini):
conftest.py then does the same for every :class:`NodeProcess` still running (:func:`stop_children`) before
pytest-timeout dumps the test's own stacks and fails it.
"""
from __future__ import annotations

import json
import math
import os
import re
import signal
import socket
import subprocess
import sys
import time
import warnings
import weakref
from pathlib import Path
from typing import Any, Callable, Optional, Sequence

import psutil

HERE = Path(__file__).resolve().parent
REPO = HERE.parent

#: the signal on which the nodes and tools write every thread's Python stack to stderr
STACK_DUMP_SIGNAL = signal.SIGUSR1


def _catches(pid: int, sig: int) -> bool:
    """True if the process has a handler for ``sig`` (Linux ``SigCgt``; True where that cannot be read)."""
    try:
        for line in Path(f"/proc/{pid}/status").read_text().splitlines():
            if line.startswith("SigCgt:"):
                return bool((int(line.split()[1], 16) >> (sig - 1)) & 1)
    except (OSError, ValueError, IndexError):
        pass
    return True


def request_stacks(proc: subprocess.Popen) -> str:
    """Ask a running child to write its Python stacks to its stderr; returns the signal used ('' if it had ended).

    SIGUSR1 if the child handles it (it keeps running); otherwise (e.g. stuck before its main
    registered the handler) SIGABRT, which faulthandler's fatal-signal handler turns into a dump
    when the child runs with PYTHONFAULTHANDLER=1 (conftest's ``ros_env``).
    """
    if proc.poll() is not None:
        return ""
    sig = STACK_DUMP_SIGNAL if _catches(proc.pid, STACK_DUMP_SIGNAL) else signal.SIGABRT
    try:
        os.kill(proc.pid, sig)
    except ProcessLookupError:
        return ""
    return signal.Signals(sig).name


def collect_stacks(proc: subprocess.Popen, read_output, wait_s: float = 3.0) -> str:
    """:func:`request_stacks`, then wait (at most ``wait_s``) for the dump to appear in ``read_output()``."""
    before = len(read_output())
    how = request_stacks(proc)
    if not how:
        return "(no stacks: the process had already ended)"
    end = time.monotonic() + wait_s
    seen_at = None
    while time.monotonic() < end:
        new = read_output()[before:]
        if "File " in new and ("Current thread" in new or "Thread 0x" in new):
            seen_at = seen_at or time.monotonic()
            if time.monotonic() - seen_at > 0.3 or proc.poll() is not None:  # the whole dump
                return f"Python stacks ({how}):\n{new}"
        elif proc.poll() is not None:
            break
        time.sleep(0.05)
    new = read_output()[before:]
    return f"Python stacks ({how}; no complete dump within {wait_s:g} s):\n{new}"


def _kill_group(proc: subprocess.Popen) -> None:
    try:
        os.killpg(proc.pid, signal.SIGKILL)
    except (ProcessLookupError, PermissionError):
        try:
            proc.kill()
        except ProcessLookupError:
            pass
    try:
        subprocess.Popen.wait(proc, 5)
    except subprocess.TimeoutExpired:
        pass


def wait_or_dump(proc: subprocess.Popen, timeout: float, name: str, read_output) -> int:
    """``proc.wait(timeout)``; if it is still running then: its stacks into an AssertionError, then SIGKILL.

    ``read_output()`` returns what the child wrote so far (its stderr at least), e.g. from its log files.
    """
    try:
        return subprocess.Popen.wait(proc, timeout)  # not an override (see test_recording_ros.Child)
    except subprocess.TimeoutExpired:
        stacks = collect_stacks(proc, read_output)
        _kill_group(proc)
        raise AssertionError(f"{name} (pid {proc.pid}) still running after {timeout} s; killed. {stacks}\n"
                             f"--- its output (last 4000 characters):\n{read_output()[-4000:]}") from None


def run_or_dump(cmd: Sequence[str], timeout: float, **kw: Any) -> subprocess.CompletedProcess:
    """``subprocess.run(cmd, capture_output=True, text=True, timeout=...)``, but a child still running at the
    timeout is asked for its Python stacks (they go into the AssertionError raised) before it is killed."""
    kw.pop("capture_output", None)
    kw.pop("text", None)
    with subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                          stdin=kw.pop("stdin", subprocess.DEVNULL), start_new_session=True, **kw) as p:
        try:
            out, err = p.communicate(timeout=timeout)
        except subprocess.TimeoutExpired:
            how = request_stacks(p)
            try:
                out, err = p.communicate(timeout=3.0)
            except subprocess.TimeoutExpired:
                _kill_group(p)
                out, err = p.communicate()
            raise AssertionError(f"{' '.join(map(str, cmd[:4]))} ... (pid {p.pid}) still running after {timeout} s; "
                                 f"killed. Python stacks ({how}) and output:\n--- stdout:\n{out[-3000:]}\n"
                                 f"--- stderr:\n{err[-6000:]}") from None
        return subprocess.CompletedProcess(p.args, p.returncode, out, err)


#: an escape sequence of a terminal colour (Fast DDS colours its log lines)
_ANSI = re.compile(r"\x1b\[[0-9;]*m")
#: a line of the middleware's own log: "2026-12-15 16:02:46.710 [RTPS_TRANSPORT_SHM Error] ... -> Function f"
_MIDDLEWARE_LOG = re.compile(r"^\d{4}-\d\d-\d\d \d\d:\d\d:\d\d\.\d+ \[[A-Z0-9_]+ (?:Error|Warning|Info)\]")


def without_middleware_log(r: subprocess.CompletedProcess) -> subprocess.CompletedProcess:
    """``r`` with the middleware's log lines moved from its stdout to the end of its stderr.

    Fast DDS writes its log to stdout, coloured, between a ros2cli verb's own lines: on a loaded
    machine its shared-memory transport can time out locking a port (a logged error, then
    it goes on over UDP: eProsima/Fast-DDS#6117), and such a line can come before "Transitioning
    successful".  What the tool answered is the rest."""
    kept, moved = [], []
    for line in r.stdout.splitlines(keepends=True):
        (moved if _MIDDLEWARE_LOG.match(_ANSI.sub("", line)) else kept).append(line)
    return subprocess.CompletedProcess(r.args, r.returncode, "".join(kept), r.stderr + "".join(moved))


def run_ros2(cmd: Sequence[str], timeout: float = 90, **kw: Any) -> subprocess.CompletedProcess:
    """A ``ros2 ...`` command (:func:`run_or_dump`), its stdout without the middleware's log lines."""
    return without_middleware_log(run_or_dump(cmd, timeout=timeout, **kw))


def run_ros2_until_seen(cmd: Sequence[str], timeout: float = 90, tries: int = 10,
                        daemon: Optional["Ros2Daemon"] = None, **kw: Any) -> subprocess.CompletedProcess:
    """A ``ros2 VERB [--no-daemon] --spin-time 1 ... NODE`` command (:func:`run_or_dump`), again while it
    says "Node not found" (discovery had not seen the node yet).  Returns the last run, its stdout without
    the middleware's log lines (:func:`without_middleware_log`).

    With ``--no-daemon`` the command's own participant must discover the node: short spins, retried, are
    faster than one long spin every time; each retry spins longer (1, 2, 3, 5, 5, ... s: a fresh
    participant on a loaded machine can discover the others only after about 3 s).
    With the daemon (the first command of a domain starts it, as for anyone at a terminal), the node
    list comes from the daemon, which keeps discovering: a retry waits 0.5 s, with the same spin.
    Given ``daemon``, each try starts it first if it is not running (:meth:`Ros2Daemon.start`), and a
    try that hung waiting for the daemon's answer kills the wedged daemon (:meth:`Ros2Daemon.recover`,
    a warning) and goes again, at most twice."""
    cmd = list(cmd)
    direct = "--no-daemon" in cmd
    at = cmd.index("--spin-time") + 1 if "--spin-time" in cmd else None
    recovered = 0
    for i in range(tries):
        if at is not None and direct:
            cmd[at] = str((1, 2, 3)[i] if i < 3 else 5)
        if daemon is not None and not direct:
            daemon.start()
        try:
            r = run_ros2(cmd, timeout=timeout, **kw)
        except AssertionError as exc:  # hung; its stacks are in the message
            if daemon is None or direct or recovered == 2 or not waits_on_the_daemon(str(exc)):
                raise
            daemon.recover(f"{' '.join(map(str, cmd[len(daemon.ros2):]))} hung {timeout} s waiting for its answer")
            recovered += 1
            continue
        if "Node not found" not in r.stdout + r.stderr:
            break
        if not direct:
            time.sleep(0.5)
    return r


class Ros2DaemonWedged(UserWarning):
    """The ros2 daemon of a test's domain stopped answering and was killed (:meth:`Ros2Daemon.recover`)."""


class Ros2Daemon:
    """The ros2 daemon of a test's domain (``ros2cli``'s graph cache behind ``ros2 param``/``lifecycle``).

    The test starts it itself, with ``ros2 daemon start --debug``, so that what it prints (each call it
    serves) goes to ``cwd/ros2-daemon.log`` rather than to /dev/null, and so do its Python stacks when it
    is asked for them (SIGABRT: ``PYTHONFAULTHANDLER`` in conftest's ``ros_env``).

    The daemon can stop answering (a known weakness of ros2cli: ros2/ros2cli#737, #1089): it is a
    single-threaded XML-RPC server, its clients wait for its answer without a timeout, and its listening
    socket stays open until its node's teardown has finished, so ``ros2 daemon stop`` or any ``ros2``
    command can wait for ever on a wedged one.  :meth:`recover` does what a user at a terminal does, kill it (SIGKILL: ros2cli#737), after
    its stacks have been written to the log, and warns (:class:`Ros2DaemonWedged`) with them; the next
    command gets a fresh daemon.  A command that hangs anywhere else still fails its test.
    """

    def __init__(self, ros2: Sequence[str], env: dict, cwd: Path) -> None:
        self.ros2 = list(ros2)
        self.env = env
        self.cwd = Path(cwd)
        self.domain = int(env.get("ROS_DOMAIN_ID", "0"))
        self.port = 11511 + self.domain  # ros2cli.daemon.get_port
        self.log = self.cwd / "ros2-daemon.log"

    def listening(self) -> bool:
        """True if something accepts connections on the daemon's port (the daemon, running or wedged)."""
        with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as s:
            s.settimeout(2.0)
            return s.connect_ex(("127.0.0.1", self.port)) == 0

    def pids(self) -> list[int]:
        """The daemon processes of this domain (their command line: ``... --name ros2-daemon --ros-domain-id N``)."""
        want = ["--ros-domain-id", str(self.domain)]
        return [p.pid for p in psutil.process_iter(["cmdline"])
                if "ros2-daemon" in (p.info["cmdline"] or []) and any(
                    p.info["cmdline"][i:i + 2] == want for i in range(len(p.info["cmdline"])))
                and process_running(p.pid)]

    def _read_log(self) -> str:
        try:
            return self.log.read_text(errors="replace")
        except OSError:
            return ""

    def start(self) -> None:
        """``ros2 daemon start --debug`` unless one is running, its output (and the daemon's) into the log."""
        if self.listening():
            return
        with open(self.log, "a") as out:
            proc = subprocess.Popen([*self.ros2, "daemon", "start", "--debug"], stdin=subprocess.DEVNULL,
                                    stdout=out, stderr=out, env=self.env, cwd=self.cwd, start_new_session=True)
        rc = wait_or_dump(proc, 60, "ros2 daemon start", self._read_log)
        assert rc == 0, f"ros2 daemon start: exit {rc}\n{self._read_log()[-3000:]}"

    def recover(self, why: str) -> None:
        """Kill the wedged daemon (its Python stacks into the log first) and warn with its last output."""
        before = len(self._read_log())
        pids = self.pids()
        for pid in pids:
            try:
                os.kill(pid, signal.SIGABRT)  # faulthandler writes every thread's stack, then it dies
                os.kill(pid, signal.SIGCONT)  # (a stopped process gets it once it runs)
            except ProcessLookupError:
                pass
        end = time.monotonic() + 5.0
        while time.monotonic() < end and any(process_running(pid) for pid in pids):
            time.sleep(0.1)
        for pid in pids:
            try:
                os.kill(pid, signal.SIGKILL)
            except ProcessLookupError:
                pass
        text = self._read_log()
        warnings.warn(Ros2DaemonWedged(
            f"the ros2 daemon of domain {self.domain} (pids {pids}) stopped answering: {why}; killed. "
            f"Its stacks (SIGABRT) and output:\n{text[before:][-6000:]}\n--- its earlier output (last 1500 "
            f"characters):\n{text[:before][-1500:]}"), stacklevel=2)

    def stop(self) -> None:
        """``ros2 daemon stop`` if a daemon listens on the port, then wait (10 s at most) for its process to end;
        :meth:`recover` if the command does not end in 30 s or the process outlives the 10 s."""
        if not self.listening():
            return
        try:
            r = run_or_dump([*self.ros2, "daemon", "stop"], env=self.env, cwd=self.cwd, timeout=30)
        except AssertionError as exc:
            self.recover(f"ros2 daemon stop did not end ({str(exc)[:200]})")
            return
        assert r.returncode == 0, r.stdout + r.stderr
        end = time.monotonic() + 10.0
        while self.pids():
            if time.monotonic() > end:
                self.recover("still running 10 s after ros2 daemon stop closed its port")
                return
            time.sleep(0.1)


def process_running(pid: int) -> bool:
    """True while ``pid`` exists and is not a zombie (a zombie is gone for a test's purposes)."""
    try:
        return psutil.Process(pid).status() != psutil.STATUS_ZOMBIE
    except psutil.Error:
        return False


def waits_on_the_daemon(hang_report: str) -> bool:
    """True if a hung ``ros2`` command's stacks (:func:`run_or_dump`'s message) show it waiting for the daemon."""
    return "ros2cli/node/daemon.py" in hang_report and "xmlrpc/client.py" in hang_report


class HostLoad:
    """What the whole machine did while a real-time test ran (psutil), at start and at :meth:`report`.

    A real-time loop's physical result depends on its processes getting a CPU when they ask. This says,
    for a failure message, whether they could: the machine's busy and steal fractions over the window
    (steal: time the hypervisor gave to other guests) and the processes that used the most CPU in it.
    """

    def __init__(self) -> None:
        self.steal_fraction = 0.0  #: of all CPU time over the window, set by :meth:`report`
        self._t0 = time.monotonic()
        self._cpu0 = psutil.cpu_times()
        self._procs0 = self._proc_cpu()

    @staticmethod
    def _proc_cpu() -> dict[int, tuple[str, float]]:
        out = {}
        for p in psutil.process_iter(["name", "cpu_times"]):
            ct = p.info["cpu_times"]
            if ct is not None:
                out[p.pid] = (p.info["name"], ct.user + ct.system)
        return out

    def report(self, top: int = 6) -> str:
        """One line: the window's length, busy and steal per cent of all CPUs, the top CPU users (s of CPU)."""
        cpu1, procs1 = psutil.cpu_times(), self._proc_cpu()
        d = {f: getattr(cpu1, f) - getattr(self._cpu0, f) for f in cpu1._fields if f not in ("guest", "guest_nice")}
        total = max(sum(d.values()), 1e-9)
        idle, steal = d["idle"] + d.get("iowait", 0.0), d.get("steal", 0.0)
        used = sorted(((t - self._procs0.get(pid, (name, 0.0))[1], pid, name) for pid, (name, t) in procs1.items()),
                      reverse=True)
        users = ", ".join(f"{name}[{pid}] {t:.2f}" for t, pid, name in used[:top] if t > 0)
        self.steal_fraction = steal / total
        return (f"host over {time.monotonic() - self._t0:.1f} s on {os.cpu_count()} CPUs: busy "
                f"{100 * (total - idle) / total:.0f} %, steal {100 * steal / total:.0f} %; CPU s by process: {users}")


#: every NodeProcess started and not yet killed (for :func:`stop_children`)
_LIVE: "weakref.WeakSet[NodeProcess]" = weakref.WeakSet()


def stop_children() -> str:
    """Every :class:`NodeProcess` still running: its Python stacks (:func:`collect_stacks`), then killed.

    Returns the stacks and the last output of each, for a failure report (conftest.py calls it when
    pytest-timeout ends a test)."""
    parts = []
    for p in list(_LIVE):
        if p.proc.poll() is None:
            stacks = collect_stacks(p.proc, p.text)
            parts.append(f"--- {p.name} (pid {p.pid}): {stacks}\n--- its output (last 3000 characters):\n"
                         f"{p.text()[-3000:]}")
        p.kill()
    return "\n".join(parts)


class NodeProcess:
    """A node (or any command) in its own process group, output to files in ``workdir``."""

    def __init__(self, name: str, cmd: Sequence[str], env: dict, workdir: Path, cwd: Optional[Path] = None) -> None:
        self.name = name
        self.cmd = list(cmd)
        self.out_path = Path(workdir) / f"{name}.out"
        self.err_path = Path(workdir) / f"{name}.err"
        self._out = open(self.out_path, "w")
        self._err = open(self.err_path, "w")
        self.stacks = ""
        self.proc = subprocess.Popen(self.cmd, env=env, cwd=str(cwd or workdir), stdout=self._out, stderr=self._err,
                                     stdin=subprocess.DEVNULL, start_new_session=True, text=True)
        _LIVE.add(self)

    @property
    def pid(self) -> int:
        return self.proc.pid

    def text(self) -> str:
        for f in (self._out, self._err):
            if not f.closed:
                f.flush()
        return self.out_path.read_text() + self.err_path.read_text()

    def wait_for(self, pattern: str, timeout: float, count: int = 1) -> str:
        """Wait until the output matches pattern (regex) ``count`` times; returns the output."""
        rx = re.compile(pattern)
        return self.wait_until(lambda t: len(rx.findall(t)) >= count, timeout, repr(pattern))

    def wait_until(self, done: Callable[[str], bool], timeout: float, what: str) -> str:
        """Wait until ``done(output)``; returns the output.  Exited first, or a timeout (its stacks
        dumped, see :func:`collect_stacks`): AssertionError naming ``what``, with the output."""
        end = time.monotonic() + timeout
        while time.monotonic() < end:
            t = self.text()
            if done(t):
                return t
            if self.proc.poll() is not None:
                t = self.text()
                if done(t):
                    return t
                raise AssertionError(f"{self.name} exited with {self.proc.returncode} before {what}:\n{t[-4000:]}")
            time.sleep(0.05)
        stacks = collect_stacks(self.proc, self.text)  # it keeps running: the caller's finally kills it
        raise AssertionError(f"{self.name}: no {what} within {timeout} s:\n{self.text()[-4000:]}\n{stacks}")

    def send(self, sig: int) -> None:
        try:
            os.killpg(self.proc.pid, sig)
        except ProcessLookupError:
            pass

    def stop(self, sig: int = signal.SIGINT, timeout: float = 15.0) -> int:
        """Signal the process group and wait; SIGKILL if it does not end. Returns the exit status."""
        if self.proc.poll() is None:
            self.send(sig)
            try:
                self.proc.wait(timeout)
            except subprocess.TimeoutExpired:
                self.stacks = collect_stacks(self.proc, self.text)  # also in its .err file, so in text()
                self.send(signal.SIGKILL)
                self.proc.wait(5)
        return self.proc.returncode

    def wait(self, timeout: float) -> int:
        """The exit status; a process still running after ``timeout`` s: its stacks in the AssertionError, killed."""
        return wait_or_dump(self.proc, timeout, self.name, self.text)

    def kill(self) -> None:
        """Make sure the whole group is gone (for finally blocks)."""
        if self.proc.poll() is None:
            self.send(signal.SIGKILL)
            try:
                self.proc.wait(5)
            except subprocess.TimeoutExpired:
                pass
        self._out.close()
        self._err.close()
        _LIVE.discard(self)


def ros_args(params: dict[str, Any]) -> list[str]:
    """``-p name:=value`` arguments (booleans lower case, floats with a decimal point)."""
    out = []
    for k, v in params.items():
        if isinstance(v, bool):
            s = "true" if v else "false"
        elif isinstance(v, float):
            s = repr(v) if math.isfinite(v) else (".inf" if v > 0 else "-.inf")
        else:
            s = str(v)
        out += ["-p", f"{k}:={s}"]
    return out


def plant_cmd(python: str, params: dict[str, Any], *extra: str) -> list[str]:
    return [python, "-m", "gear_sim.nodes.plant", "--ros-args", *ros_args(params), *extra]


def controller_cmd(python: str, params: dict[str, Any], *extra: str) -> list[str]:
    return [python, "-m", "gear_adrc.nodes.controller", "--ros-args", *ros_args(params), *extra]


#: the tests' short names of the fields of the nodes' statistics lines (``NODE: final statistics (JSON): {...}``)
STATS_NAMES = {
    "plant": {"samples": "samples", "rate_hz_achieved": "rate", "deadline_misses": "misses",
              "controls_received": "controls_received", "lost_answers": "lost_answers",
              "surplus_answers": "surplus_answers", "controls_rejected": "controls_rejected",
              "controls_clamped": "clamped", "failsafe_samples": "failsafe_samples",
              "failsafe_events": "failsafe_events", "decayed_samples": "decayed_samples", "rtt_p50_us": "rtt_p50",
              "jitter_p99_us": "tick_p99", "work_p50_us": "work_p50", "applied_news": "applied_news"},
    "controller": {"samples": "ctl_samples", "measurements_received": "meas_received",
                   "measurements_rejected": "meas_rejected", "controls_published": "controls_published",
                   "watchdog_trips": "watchdog_trips", "observer_resets": "resets", "measurements_lost": "meas_lost",
                   "input_corrections": "input_corrections", "late_corrections": "late_corrections"},
}


def final_stats(text: str) -> dict[str, float]:
    """The final statistics a plant and/or a controller wrote into ``text`` (their last JSON lines), under the
    short names of :data:`STATS_NAMES`; a field without a value (null: e.g. no round trip matched) is left out."""
    out = {}
    for node, names in STATS_NAMES.items():
        mark = f"{node}: final statistics (JSON): "
        rows = [line.split(mark, 1)[1] for line in text.splitlines() if mark in line]
        row = json.loads(rows[-1]) if rows else {}
        out.update({short: float(row[k]) for k, short in names.items() if row.get(k) is not None})
    return out


def assert_served(s: dict[str, float], min_fraction: float = 0.75, why: str = "") -> None:
    """A real-time plant's final statistics ``s`` say the controller served it.

    Every displacement sent is accounted for: answered (a control received and matched), declared
    lost, or still outstanding when the plant stopped (at most the plant's ``MAX_OUTSTANDING_ANSWERS``,
    12). A plant that
    integrated n samples sent n or n + 1 displacements (y_n goes out before sample n is due). At least ``min_fraction``
    of the samples were answered. On a loaded machine a control can be overwritten in the plant's
    KEEP_LAST 10 reader before it is taken;
    the plant reports those as lost answers, which is what this checks, rather than a fraction
    only a quiet machine reaches (that is ``bench/bench_loop.py --load``'s job). A loop that was
    never closed (a controller that hears the plant but whose controls never reach it) answers
    none and fails here.
    """
    from gear_sim.loop.answers import MAX_OUTSTANDING_ANSWERS

    n, got = s["samples"], s["controls_received"]
    matched = got - s["surplus_answers"]
    assert n - MAX_OUTSTANDING_ANSWERS <= matched + s["lost_answers"] <= n + 1, (s, why)
    assert got >= min_fraction * n, (s, why)


def probe_cmd(python: str, script: dict, workdir: Path, name: str = "probe") -> list[str]:
    path = Path(workdir) / f"{name}.json"
    path.write_text(json.dumps(script))
    return [python, str(HERE / "ros_probe.py"), str(path)]


def probe_result(workdir: Path, name: str = "probe") -> dict:
    return json.loads((Path(workdir) / f"{name}.result.json").read_text())
