"""``gear-sim session`` / ``gear-session`` / ``ros2 run gear_sim session``: one recorded loop session.

Starts the plant, the controller and the recorder as three separate
processes (``python -m`` of the package's own modules: no ROS install beyond
the package's requirements), for a scenario from ``msg_configs/`` (a band's
ROS parameter file) or a YAML path, with the control switched on part-way.
Shows the simulation time as it advances, stops everything cleanly when the
duration is reached (SIGINT to each process group, wait, then SIGTERM and
SIGKILL with a message), and leaves in the output folder::

    session.mcap        the recording (rosbag2-compatible)
    scenario.yaml       what was run (scenario, parameters, mode, commands), read by 'gear-sim report'
    logs/*.log          each process's output
    report/             'gear-sim report' of the recording (metrics, figures, report.md)

Every child gets ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST and one
ROS_DOMAIN_ID (``--domain-id``; default: $ROS_DOMAIN_ID if set, else an id
in 100..199 derived from the process id).

Exit status: 0 on success; 1 if a process died early, did not stop on
SIGINT, the loop stalled, or the report failed (the recording is kept in all
these cases); 2 for bad input (nothing is started); 130 when interrupted.
"""
from __future__ import annotations

import argparse
import math
import os
import signal
import subprocess
import sys
import time
from dataclasses import dataclass, field
from datetime import datetime
from pathlib import Path
from typing import Any, Callable, Optional, Sequence

from gear_sim.cli.common import UsageError

DESCRIPTION = ("Run one recorded loop session: plant, controller and recorder as separate processes for a "
               "scenario (a band's YAML from msg_configs/ or a path), the control switched on part-way, "
               "progress while it runs, a clean stop, then the MCAP file, the scenario and the report in the "
               "output folder.")

PLANT_MODULE = "gear_sim.nodes.plant"
CONTROLLER_MODULE = "gear_adrc.nodes.controller"
RECORDER_MODULE = "gear_sim.nodes.record"

#: the order the processes stop in: the plant first (no new samples), the recorder last (it drains)
STOP_ORDER = ("plant", "controller", "recorder")

MCAP_NAME = "session.mcap"
#: lockstep: samples per wall second at most, so that the recorder records every message
LOCKSTEP_MAX_RATE_HZ = 2000.0
#: lockstep: niceness added to the plant and the controller, so that the recorder keeps up with them
LOCKSTEP_NICE = 5
#: default length of a real-time session, wall seconds
DEFAULT_REALTIME_WALL_S = 60.0
SCENARIO_NAME = "scenario.yaml"

REPO_ROOT = Path(__file__).resolve().parents[2]


# =========================================================================== scenarios
def scenario_dirs() -> list[Path]:
    """Folders searched for ``<name>.yaml``: the source tree's msg_configs/, then the installed
    ``share/gear_sim/msg_configs`` of every prefix in AMENT_PREFIX_PATH and of this Python."""
    out = [REPO_ROOT / "msg_configs"]
    prefixes = [p for p in os.environ.get("AMENT_PREFIX_PATH", "").split(os.pathsep) if p] + [sys.prefix]
    out += [Path(p) / "share" / "gear_sim" / "msg_configs" for p in prefixes]
    seen: list[Path] = []
    for d in out:
        if d not in seen:
            seen.append(d)
    return seen


def available_scenarios() -> list[str]:
    names: set[str] = set()
    for d in scenario_dirs():
        if d.is_dir():
            names.update(p.stem for p in d.glob("*.yaml"))
    return sorted(names)


def resolve_scenario(text: str) -> Path:
    """A scenario name (``band4``) or a path to a YAML file -> the file; UsageError naming --scenario."""
    p = Path(text)
    if p.suffix in (".yaml", ".yml") or os.sep in text:
        if p.is_file():
            return p.resolve()
        raise UsageError(f"--scenario {text}: no such file")
    for d in scenario_dirs():
        cand = d / f"{text}.yaml"
        if cand.is_file():
            return cand.resolve()
    known = available_scenarios()
    raise UsageError(f"--scenario {text}: unknown scenario; known: {', '.join(known) or '(none found)'} "
                     f"(searched {', '.join(str(d) for d in scenario_dirs())}), or give a path to a YAML file")


@dataclass
class ScenarioFile:
    """The parameters of a scenario YAML (a ROS parameter file), split by node.

    Attributes
    ----------
    path : the file.
    plant, controller : the ``ros__parameters`` of the plant's and the controller's section
        (a section for ``/**`` applies to both).
    plant_key, controller_key : the section names found (None: not present).
    """

    path: Path
    plant: dict[str, Any]
    controller: dict[str, Any]
    plant_key: Optional[str]
    controller_key: Optional[str]


def _is_plant_section(key: str, params: dict) -> bool:
    return "plant" in key.lower() or ("omega" in params and "beta1" not in params)


def _is_controller_section(key: str, params: dict) -> bool:
    return "controller" in key.lower() or "beta1" in params or "observer" in params


def read_scenario(path: Path) -> ScenarioFile:
    """Parse a scenario YAML; UsageError naming --scenario when it is not a ROS parameter file."""
    import yaml

    try:
        doc = yaml.safe_load(path.read_text())
    except OSError as exc:
        raise UsageError(f"--scenario {path}: {exc.strerror}") from None
    except yaml.YAMLError as exc:
        raise UsageError(f"--scenario {path}: not valid YAML ({exc})") from None
    if not isinstance(doc, dict):
        raise UsageError(f"--scenario {path}: expected a ROS parameter file '<node>: {{ros__parameters: {{...}}}}'")
    plant: dict[str, Any] = {}
    controller: dict[str, Any] = {}
    pk = ck = None
    for key, sec in doc.items():
        if not (isinstance(sec, dict) and isinstance(sec.get("ros__parameters"), dict)):
            raise UsageError(f"--scenario {path}: section {key!r} has no 'ros__parameters' mapping")
        params = sec["ros__parameters"]
        key = str(key)
        if key.strip("/") in ("**", "*"):
            plant.update(params)
            controller.update(params)
            continue
        if _is_plant_section(key, params):
            plant.update(params)
            pk = key
        elif _is_controller_section(key, params):
            controller.update(params)
            ck = key
    return ScenarioFile(path, plant, controller, pk, ck)


# =========================================================================== processes
@dataclass
class Child:
    """One started process: its name, command, log file and Popen."""

    name: str
    argv: list[str]
    log_path: Path
    proc: Optional[subprocess.Popen] = None
    stopped_by: str = ""
    _log: Any = None

    def start(self, env: dict[str, str], cwd: Path, nice: int = 0, cpus: Optional[set[int]] = None) -> None:
        """Start in a new session (its own process group); ``nice`` > 0 lowers its CPU priority,
        ``cpus`` restricts it (and every thread it starts) to those CPUs."""
        self._log = open(self.log_path, "wb")
        preexec = None
        if cpus:
            def preexec() -> None:  # in the child, before exec: all its threads inherit it
                try:
                    os.sched_setaffinity(0, cpus)
                except OSError:
                    pass
        self.proc = subprocess.Popen(self.argv, stdout=self._log, stderr=subprocess.STDOUT, env=env, cwd=cwd,
                                     start_new_session=True, preexec_fn=preexec)
        if nice > 0:
            try:
                os.setpriority(os.PRIO_PROCESS, self.proc.pid, os.getpriority(os.PRIO_PROCESS, 0) + nice)
            except OSError:
                pass

    @property
    def pid(self) -> int:
        return self.proc.pid if self.proc else -1

    def poll(self) -> Optional[int]:
        return None if self.proc is None else self.proc.poll()

    def signal_group(self, sig: int) -> None:
        if self.proc is None or self.proc.poll() is not None:
            return
        try:
            os.killpg(self.proc.pid, sig)
        except ProcessLookupError:
            pass

    def tail(self, n: int = 8) -> str:
        try:
            lines = self.log_path.read_text(errors="replace").splitlines()
        except OSError:
            return ""
        return "\n".join("    " + s for s in lines[-n:])

    def close_log(self) -> None:
        if self._log is not None:
            self._log.close()
            self._log = None


def stop_child(child: Child, *, int_timeout: float, term_timeout: float = 5.0,
               say: Callable[[str], None] = print) -> Optional[int]:
    """SIGINT to the child's process group; after ``int_timeout`` s SIGTERM, after ``term_timeout`` s
    more SIGKILL, each escalation announced.  Returns the exit status (negative: killed by a signal)."""
    p = child.proc
    if p is None:
        return None
    if p.poll() is not None:
        return p.returncode
    prev_wait, prev_name = 0.0, ""
    for sig, name, wait in ((signal.SIGINT, "SIGINT", int_timeout), (signal.SIGTERM, "SIGTERM", term_timeout),
                            (signal.SIGKILL, "SIGKILL", 5.0)):
        if sig != signal.SIGINT:
            say(f"session: {child.name} (pid {p.pid}) did not stop within {prev_wait:g} s after {prev_name}; "
                f"sending {name}")
        child.signal_group(sig)
        child.stopped_by = name
        try:
            p.wait(timeout=wait)
            return p.returncode
        except subprocess.TimeoutExpired:
            prev_wait, prev_name = wait, name
    return p.poll()


def lockstep_cpus() -> tuple[Optional[set[int]], Optional[set[int]]]:
    """CPU sets for a lockstep session: (plant and controller, recorder).

    In lockstep the plant and the controller take turns (one waits while the other
    works), so one CPU serves both; the recorder gets the others to itself and keeps
    up with the loop.  (None, None) with fewer than 2 usable CPUs.
    """
    try:
        usable = sorted(os.sched_getaffinity(0))
    except (AttributeError, OSError):
        return None, None
    if len(usable) < 2:
        return None, None
    return {usable[0]}, set(usable[1:])


# =========================================================================== progress monitor
class ProgressMonitor:
    """Follows the plant's simulation time from this process, through its own rclpy context.

    Reads the plant's loop statistics (``gear/plant/diagnostics``, about 1 Hz,
    field ``sim_time``) rather than ``/clock`` (one message per sample), so
    that watching costs the loop nothing.  ``poll(timeout)`` spins once; ``t``
    is the latest simulation time (None before the first), ``diagnostics``
    the latest row (label -> value), ``last_change`` the monotonic time ``t``
    last advanced.
    """

    def __init__(self, topic: str = "/gear/plant/diagnostics", domain_id: Optional[int] = None) -> None:
        import rclpy
        from rclpy.executors import SingleThreadedExecutor
        from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
        from rclpy.signals import SignalHandlerOptions
        from std_msgs.msg import Float64MultiArray

        self._rclpy = rclpy
        self.context = rclpy.Context()
        rclpy.init(args=["gear_session_monitor"], context=self.context, domain_id=domain_id,
                   signal_handler_options=SignalHandlerOptions.NO)
        self.node = rclpy.create_node("gear_session_monitor", context=self.context)
        self.t: Optional[float] = None
        self.diagnostics: dict[str, float] = {}
        self.count = 0
        self.last_change = time.monotonic()
        qos = QoSProfile(depth=10, history=HistoryPolicy.KEEP_LAST, reliability=ReliabilityPolicy.RELIABLE,
                         durability=DurabilityPolicy.VOLATILE)
        self.node.create_subscription(Float64MultiArray, topic, self._on_diagnostics, qos)
        self.executor = SingleThreadedExecutor(context=self.context)
        self.executor.add_node(self.node)

    def _on_diagnostics(self, msg: Any) -> None:
        labels = msg.layout.dim[0].label.split(",") if len(msg.layout.dim) else []
        row = {k.strip(): float(v) for k, v in zip(labels, msg.data)}
        self.diagnostics = row
        t = row.get("sim_time")
        if t is not None and math.isfinite(t):
            if self.t is None or t != self.t:
                self.last_change = time.monotonic()
            self.t = t
        self.count += 1

    def poll(self, timeout: float) -> None:
        self.executor.spin_once(timeout_sec=timeout)

    def subscribers(self, topic: str) -> int:
        """Subscriptions to ``topic`` in the ROS graph (this process has none on the loop topics)."""
        return self.node.count_subscribers(topic)

    def wait_for_subscribers(self, topics: Sequence[str], timeout: float,
                             alive: Callable[[], bool] = lambda: True) -> list[str]:
        """Spin until every topic has a subscriber (or ``timeout`` s, or ``alive()`` is False);
        returns the topics still without one."""
        end = time.monotonic() + timeout
        missing = list(topics)
        while missing and time.monotonic() < end and alive():
            self.poll(0.05)
            missing = [t for t in missing if self.subscribers(t) == 0]
        return missing

    def close(self) -> None:
        try:
            self.executor.shutdown(timeout_sec=0.5)
            self.node.destroy_node()
            self._rclpy.shutdown(context=self.context)
        except Exception:
            pass


# =========================================================================== the session
@dataclass
class SessionPlan:
    """Everything decided before a process starts."""

    scenario_name: str
    scenario: ScenarioFile
    duration: float
    control_on: float
    lockstep: bool
    rate_hz: Optional[float]
    h: float
    out: Path
    domain_id: int
    plant_overrides: dict[str, Any] = field(default_factory=dict)
    controller_overrides: dict[str, Any] = field(default_factory=dict)
    timeout_s: float = 0.0
    stop_timeout_s: float = 10.0
    stall_s: float = 20.0
    startup_timeout_s: float = 30.0
    report: bool = True
    python: str = sys.executable

    @property
    def mcap(self) -> Path:
        return self.out / MCAP_NAME

    @property
    def expected_wall_s(self) -> Optional[float]:
        if self.lockstep or not self.rate_hz:
            return None
        return self.duration / self.h / self.rate_hz

    def env(self) -> dict[str, str]:
        env = dict(os.environ)
        env["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"
        env["ROS_DOMAIN_ID"] = str(self.domain_id)
        env.pop("ROS_STATIC_PEERS", None)
        env["PYTHONUNBUFFERED"] = "1"
        # the package this command runs from, first (a source checkout as well as an install)
        pkg_root = str(REPO_ROOT)
        parts = [p for p in env.get("PYTHONPATH", "").split(os.pathsep) if p]
        if (REPO_ROOT / "gear_sim").is_dir() and pkg_root not in parts:
            env["PYTHONPATH"] = os.pathsep.join([pkg_root] + parts)
        return env

    @staticmethod
    def _ros_value(v: Any) -> str:
        if isinstance(v, bool):
            return "true" if v else "false"
        if isinstance(v, float):
            return repr(v) if math.isfinite(v) else (".inf" if v > 0 else "-.inf")
        return str(v)

    @property
    def n_samples(self) -> int:
        """Plant samples in the session: t = 0, h, ..., duration (like closed_loop.simulate's rows)."""
        return int(round(self.duration / self.h)) + 1

    def plant_params(self) -> dict[str, Any]:
        p: dict[str, Any] = {"lockstep": self.lockstep, "max_samples": self.n_samples,
                             "wait_for_controller": True}
        if self.lockstep:
            # the recorder must keep up with every sample: cap the lockstep pace
            p["lockstep_max_rate_hz"] = LOCKSTEP_MAX_RATE_HZ
        if self.rate_hz is not None:
            p["rate_hz"] = float(self.rate_hz)
        p.update(self.plant_overrides)
        return p

    def controller_params(self) -> dict[str, Any]:
        on = self.control_on
        p: dict[str, Any] = {"enabled": True, "enable_time": float(on)} if math.isfinite(on) else {"enabled": False}
        p.update(self.controller_overrides)
        return p

    def commands(self) -> dict[str, list[str]]:
        params_file = str(self.scenario.path)

        def node(module: str, params: dict[str, Any]) -> list[str]:
            argv = [self.python, "-m", module, "--ros-args", "--params-file", params_file]
            for k, v in params.items():
                argv += ["-p", f"{k}:={self._ros_value(v)}"]
            return argv

        return {
            "recorder": [self.python, "-m", RECORDER_MODULE, "-o", str(self.mcap), "--status-interval", "5"],
            "controller": node(CONTROLLER_MODULE, self.controller_params()),
            "plant": node(PLANT_MODULE, self.plant_params()),
        }

    def scenario_record(self) -> dict[str, Any]:
        """What ``scenario.yaml`` holds (read back by :mod:`gear_sim.reporting`)."""
        plant = dict(self.scenario.plant)
        plant.update(self.plant_params())
        plant.setdefault("h", self.h)
        controller = dict(self.scenario.controller)
        controller.update(self.controller_params())
        return {
            "format": "gear_session/1",
            "scenario": self.scenario_name,
            "source": str(self.scenario.path),
            "mode": "lockstep" if self.lockstep else "realtime",
            "rate_hz": self.rate_hz,
            "duration": self.duration,
            "control_on_time": self.control_on if math.isfinite(self.control_on) else "never",
            "domain_id": self.domain_id,
            "started": datetime.now().isoformat(timespec="seconds"),
            "plant": plant,
            "controller": controller,
            "commands": self.commands(),
        }


@dataclass
class SessionOutcome:
    status: int
    mcap: Optional[Path]
    problems: list[str]
    report_lines: list[str]
    children: dict[str, Optional[int]]
    sim_time: Optional[float]
    wall_s: float


def _fmt_t(x: Optional[float]) -> str:
    return "-" if x is None else f"{x:.2f}"


def _progress_line(plan: SessionPlan, monitor: ProgressMonitor, elapsed: float) -> str:
    d = monitor.diagnostics
    t = monitor.t
    frac = 0.0 if t is None else min(t / plan.duration, 1.0)
    if t is None:
        return f"session: starting ({elapsed:.1f} s wall): waiting for the plant's first loop statistics"
    line = f"session: t = {_fmt_t(t)} / {plan.duration:g} ({100 * frac:.0f} %), {elapsed:.1f} s wall"
    if d.get("rate_hz_achieved", float("nan")) == d.get("rate_hz_achieved"):
        line += f", {d['rate_hz_achieved']:.0f} samples/s"
    if d.get("rtt_p50_us") == d.get("rtt_p50_us") and "rtt_p50_us" in d:
        line += f", round trip p50 {d['rtt_p50_us']:.0f} us"
    if not plan.lockstep and d.get("deadline_misses"):
        line += f", {d['deadline_misses']:.0f} deadline misses"
    if d.get("failsafe_samples"):
        line += f", {d['failsafe_samples']:.0f} fail-safe samples"
    return line


def run_session(plan: SessionPlan, *, say: Callable[[str], None] = print,
                progress_every_s: Optional[float] = None) -> SessionOutcome:
    """Start the three processes, follow the simulation time, stop them, recover/keep the MCAP, report.

    Never raises for a child's failure: problems are collected into the outcome (status 1).
    ``progress_every_s``: seconds between progress lines (default 2, or 5 for sessions
    expected to last a minute or more).
    """
    if progress_every_s is None:
        progress_every_s = 5.0 if (plan.expected_wall_s or 0.0) >= 60.0 else 2.0
    import yaml

    out = plan.out
    logs = out / "logs"
    logs.mkdir(exist_ok=True)
    (out / SCENARIO_NAME).write_text(yaml.safe_dump(plan.scenario_record(), sort_keys=False))
    env = plan.env()
    cmds = plan.commands()
    children = {name: Child(name, cmds[name], logs / f"{name}.log") for name in ("recorder", "controller", "plant")}
    problems: list[str] = []
    monitor: Optional[ProgressMonitor] = None
    t0 = time.monotonic()
    interrupted = False
    finished = False
    sim_t: Optional[float] = None

    old_handlers = {}

    def on_signal(signum: int, frame: Any) -> None:
        nonlocal interrupted
        interrupted = True

    for sig in (signal.SIGINT, signal.SIGTERM):
        old_handlers[sig] = signal.signal(sig, on_signal)
    try:
        say(f"session: scenario {plan.scenario_name} ({plan.scenario.path}), "
            f"{'lockstep' if plan.lockstep else 'real time'}"
            + (f" at {plan.rate_hz:g} samples/s" if plan.rate_hz and not plan.lockstep else "")
            + f", duration {plan.duration:g} time units ({plan.duration / plan.h:.0f} samples), control on at "
            + ("never" if math.isinf(plan.control_on) else f"t = {plan.control_on:g}")
            + f"; ROS_DOMAIN_ID={plan.domain_id}, discovery LOCALHOST; output {out}")
        if plan.expected_wall_s:
            say(f"session: this takes about {plan.expected_wall_s:.0f} s of wall time")
        # Start order: the plant first (it waits for a controller before its first sample), then the
        # recorder; the controller only once the recorder has subscribed to the plant's topics, so that
        # the recording holds every sample.  The controller's topics are subscribed by the recorder
        # while the plant lets the loop settle (0.5 s) after the controller connected.
        os.environ["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"  # this process watches the loop:
        os.environ["ROS_DOMAIN_ID"] = str(plan.domain_id)           # the same domain, localhost only
        os.environ.pop("ROS_STATIC_PEERS", None)
        # lockstep runs as fast as the CPUs allow: the loop yields to the recorder, which must keep up
        # (the loop topics keep only the last 10 samples for a slow reader)
        loop_nice = LOCKSTEP_NICE if plan.lockstep else 0
        loop_cpus, recorder_cpus = lockstep_cpus() if plan.lockstep else (None, None)
        children["plant"].start(env, out, nice=loop_nice, cpus=loop_cpus)
        children["recorder"].start(env, out, cpus=recorder_cpus)
        monitor = ProgressMonitor(domain_id=plan.domain_id)
        plant_topics = ["/gear/displacement", "/gear/plant_state", "/clock"]
        missing = monitor.wait_for_subscribers(
            plant_topics, plan.startup_timeout_s,
            alive=lambda: children["recorder"].poll() is None and children["plant"].poll() is None)
        if missing and children["recorder"].poll() is None and children["plant"].poll() is None:
            say(f"session: warning: after {plan.startup_timeout_s:g} s the recorder is still not subscribed to "
                f"{', '.join(missing)}; starting the controller anyway (the recording may miss the first samples)")
        children["controller"].start(env, out, nice=loop_nice, cpus=loop_cpus)
        say("session: started " + ", ".join(f"{c.name} (pid {c.pid})" for c in children.values()))

        start_deadline = time.monotonic() + 60.0
        next_progress = time.monotonic() + progress_every_s
        deadline = time.monotonic() + plan.timeout_s
        overdue: Optional[float] = None
        controller_stopped = False
        while True:
            monitor.poll(0.05)
            sim_t = monitor.t
            now = time.monotonic()
            plant_rc = children["plant"].poll()
            if not controller_stopped and (plant_rc == 0 or
                                           monitor.diagnostics.get("samples", 0.0) >= plan.n_samples):
                # the plant ran its max_samples (its final statistics say so, or it has exited): no
                # measurement comes any more, so stop the controller now, before its watchdog
                # (measurement_timeout, 0.5 s) takes the end of the run for a lost plant
                controller_stopped = True
                ctl = children["controller"]
                rc = stop_child(ctl, int_timeout=plan.stop_timeout_s, say=say)
                if ctl.stopped_by in ("SIGTERM", "SIGKILL"):
                    problems.append(f"controller needed {ctl.stopped_by} to stop")
                elif ctl.stopped_by == "SIGINT" and rc not in (0, None, -signal.SIGINT, 130):
                    problems.append(f"controller exited with status {rc} after SIGINT (log: {ctl.log_path})")
                continue
            if plant_rc == 0:  # it ran its max_samples and stopped by itself: the session is complete
                t_end = time.monotonic() + 0.5
                while time.monotonic() < t_end:  # its final diagnostics
                    monitor.poll(0.05)
                sim_t = monitor.t
                finished = True
                break
            dead = [c for c in children.values() if c.poll() is not None
                    and not (controller_stopped and c.name == "controller")]
            if dead:
                for c in dead:
                    problems.append(f"{c.name} exited early with status {c.poll()} (log: {c.log_path})")
                    say(f"session: error: {c.name} exited early with status {c.poll()}; last lines of "
                        f"{c.log_path}:\n{c.tail()}")
                break
            if interrupted:
                problems.append("interrupted")
                say("session: interrupted; stopping")
                break
            if sim_t is not None and sim_t >= plan.duration - 1e-9 * plan.h:
                # the plant stops itself after max_samples; give it a moment before stopping it
                overdue = overdue if overdue is not None else now + 5.0
                if now > overdue:
                    say("session: note: the plant did not stop by itself after max_samples; stopping it")
                    finished = True
                    break
            if sim_t is None and now > start_deadline:
                problems.append("the plant published no loop statistics within 60 s")
                say(f"session: error: no loop statistics from the plant within 60 s; see {children['plant'].log_path}")
                break
            if sim_t is not None and overdue is None and now - monitor.last_change > plan.stall_s:
                what = "waiting for the controller?" if sim_t == 0 else "no progress"
                problems.append(f"the loop stalled at t = {sim_t:g} ({what}, {plan.stall_s:g} s)")
                say(f"session: error: the loop stalled at t = {sim_t:g} for {plan.stall_s:g} s ({what}); "
                    f"see the logs in {logs}")
                break
            if now > deadline:
                problems.append(f"timeout: t = {_fmt_t(sim_t)} of {plan.duration:g} after {plan.timeout_s:g} s")
                say(f"session: error: --timeout {plan.timeout_s:g} s reached at t = {_fmt_t(sim_t)}")
                break
            if now >= next_progress:
                say(_progress_line(plan, monitor, now - t0))
                next_progress = now + progress_every_s
    finally:
        status_by_child = _stop_all(children, plan, say, problems)
        if monitor is not None:
            monitor.close()
        for c in children.values():
            c.close_log()
        for sig, h in old_handlers.items():
            signal.signal(sig, h)
    wall = time.monotonic() - t0
    n_done = monitor.diagnostics.get("samples") if monitor is not None else None
    done = f"{n_done:.0f} samples" if n_done is not None else f"t = {_fmt_t(sim_t)}"
    say(f"session: {'completed' if finished else 'stopped'} after {done} ({wall:.1f} s wall)")

    mcap = _keep_recording(plan, say, problems)
    report_lines: list[str] = []
    if mcap is not None and plan.report:
        report_lines = _report(plan, mcap, say, problems)
    if interrupted:
        status = 130
    else:
        status = 1 if problems else 0
    return SessionOutcome(status, mcap, problems, report_lines, status_by_child, sim_t, wall)


def _stop_all(children: dict[str, Child], plan: SessionPlan, say: Callable[[str], None],
              problems: list[str]) -> dict[str, Optional[int]]:
    statuses: dict[str, Optional[int]] = {}
    for name in STOP_ORDER:
        c = children[name]
        if c.proc is None:
            continue
        already = c.poll()
        if name == "recorder":
            time.sleep(0.3)  # the last samples reach the recorder
        rc = stop_child(c, int_timeout=plan.stop_timeout_s, say=say)
        statuses[name] = rc
        if already is None and c.stopped_by in ("SIGTERM", "SIGKILL"):
            problems.append(f"{name} needed {c.stopped_by} to stop")
        if already is None and rc not in (0, None, -signal.SIGINT, 130) and c.stopped_by == "SIGINT":
            problems.append(f"{name} exited with status {rc} after SIGINT (log: {c.log_path})")
            say(f"session: {name} exited with status {rc} after SIGINT; last lines of {c.log_path}:\n{c.tail()}")
    return statuses


def _keep_recording(plan: SessionPlan, say: Callable[[str], None], problems: list[str]) -> Optional[Path]:
    """The finished MCAP; a ``.part`` left by a killed recorder is recovered into session.mcap."""
    from gear_sim.recording.writer import part_path_for

    mcap = plan.mcap
    part = part_path_for(mcap)
    if mcap.is_file():
        if part.exists():
            say(f"session: note: {part} is left over beside {mcap}")
        return mcap
    if part.is_file():
        from gear_sim.recording.recover import RecoveryError, recover

        say(f"session: the recorder left {part.name} unfinished; recovering it into {mcap.name}")
        try:
            res = recover(part, mcap)
        except RecoveryError as exc:
            problems.append(f"recovery of {part} failed: {exc}")
            say(f"session: error: {exc}; the partial file {part} is kept")
            return None
        say(f"session: recovered {res.message_count} messages ({res.stop_reason}); {part} is kept as well")
        return mcap
    problems.append(f"no recording was written ({mcap} does not exist; see {plan.out / 'logs' / 'recorder.log'})")
    say(f"session: error: no recording at {mcap}")
    return None


def _report(plan: SessionPlan, mcap: Path, say: Callable[[str], None], problems: list[str]) -> list[str]:
    from gear_sim.reporting import ReportError, make_report

    rdir = plan.out / "report"
    rdir.mkdir(exist_ok=True)
    try:
        rep = make_report(mcap, rdir, log=lambda s: say(f"report: {s}"))
    except ReportError as exc:
        problems.append(f"report failed: {exc}")
        say(f"session: error: the report failed: {exc}; the recording {mcap} is kept "
            f"(retry with 'gear-sim report {mcap}')")
        return []
    except Exception as exc:  # a bug in the report must not lose the recording
        problems.append(f"report failed: {type(exc).__name__}: {exc}")
        say(f"session: error: the report failed ({type(exc).__name__}: {exc}); the recording {mcap} is kept")
        return []
    return rep.summary_lines() + [f"report: {rdir / 'report.md'}"]


# =========================================================================== command line
def default_domain_id() -> int:
    """$ROS_DOMAIN_ID if set, else 100 + pid % 100 (a free-ish id in 100..199)."""
    env = os.environ.get("ROS_DOMAIN_ID", "").strip()
    if env:
        try:
            return int(env)
        except ValueError:
            pass
    return 100 + os.getpid() % 100


def _assignment(text: str) -> tuple[str, str]:
    if "=" not in text:
        raise argparse.ArgumentTypeError(f"expected NAME=VALUE, got {text!r}")
    k, v = text.split("=", 1)
    return k.strip(), v.strip()


def _yaml_value(text: str) -> Any:
    import yaml
    try:
        return yaml.safe_load(text)
    except yaml.YAMLError:
        return text


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("--scenario", default="band4",
                   help="a scenario name from msg_configs/ (e.g. band1 .. band5) or a path to a ROS parameter "
                        "YAML (default band4)")
    p.add_argument("--duration", type=float, default=None, metavar="T",
                   help="simulation time to run, dimensionless (default: 300 in lockstep; 60 s of wall time in "
                        "real time, i.e. 60 * rate_hz * h)")
    p.add_argument("--control-on", default=None, metavar="T",
                   help="simulation time the control switches on, or 'never' (default: a third of the duration)")
    mode = p.add_mutually_exclusive_group()
    mode.add_argument("--lockstep", action="store_true",
                      help="the plant waits for the control of each sample: deterministic, as fast as the machine "
                           "allows, reproduces the offline closed loop")
    mode.add_argument("--realtime", action="store_true",
                      help="real time at the scenario's rate_hz samples per wall second (the default)")
    p.add_argument("--rate", type=float, default=None, metavar="HZ",
                   help="samples per wall second in real time (default: the scenario's rate_hz)")
    p.add_argument("--plant", dest="plant_sets", action="append", type=_assignment, default=[],
                   metavar="NAME=VALUE", help="override a plant node parameter (repeatable)")
    p.add_argument("--set", dest="ctl_sets", action="append", type=_assignment, default=[], metavar="NAME=VALUE",
                   help="override a controller node parameter, e.g. --set beta3=7e4 (repeatable)")
    p.add_argument("--domain-id", type=int, default=None, metavar="N",
                   help="ROS_DOMAIN_ID for all processes (0..232; default: $ROS_DOMAIN_ID, else 100 + pid %% 100)")
    p.add_argument("--out", default=None, metavar="DIR",
                   help="output folder (default: results/session_<scenario>_<date>_<time>); must not hold a "
                        "session.mcap already")
    p.add_argument("--timeout", type=float, default=None, metavar="S",
                   help="give up after S seconds of wall time (default: 3x the expected time + 60 s in real time, "
                        "600 s in lockstep)")
    p.add_argument("--stop-timeout", type=float, default=10.0, metavar="S",
                   help="seconds each process gets to stop after SIGINT before SIGTERM (default 10)")
    p.add_argument("--no-report", action="store_true", help="only record; run 'gear-sim report' later")


def _check_writable(out: Path) -> None:
    if out.exists() and not out.is_dir():
        raise UsageError(f"--out {out}: exists and is not a folder")
    try:
        out.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise UsageError(f"--out {out}: cannot create the folder ({exc.strerror})") from None
    probe = out / ".gear_session_write_test"
    try:
        probe.write_bytes(b"")
        probe.unlink()
    except OSError as exc:
        raise UsageError(f"--out {out}: folder is not writable ({exc.strerror})") from None
    for name in (MCAP_NAME, MCAP_NAME + ".part"):
        if (out / name).exists():
            raise UsageError(f"--out {out}: already holds {name}; choose a new folder (nothing is overwritten)")


def check_overrides(plant_sets: Sequence[tuple[str, str]], ctl_sets: Sequence[tuple[str, str]],
                    scn: ScenarioFile) -> tuple[dict[str, Any], dict[str, Any]]:
    """--plant / --set NAME=VALUE checked against the nodes' parameter specs (type, range) and, for
    the controller, as a whole configuration; returns (plant, controller) overrides typed for ROS."""
    from gear_adrc.config import PARAMETERS as CONFIG_PARAMETERS
    from gear_adrc.config import ConfigError, ControllerConfig
    from gear_sim.nodes.params import PLANT_PARAMETERS, coerce

    try:
        from gear_adrc.nodes.controller import NODE_PARAMETERS
    except ImportError:  # pragma: no cover - rclpy missing: only the ControllerConfig fields are known
        NODE_PARAMETERS = ()
    reserved = {"plant": {"lockstep": "--lockstep/--realtime", "rate_hz": "--rate", "max_samples": "--duration"},
                "controller": {"enabled": "--control-on T|never", "enable_time": "--control-on T|never"}}

    def typed(option: str, kind: str, specs: Sequence[Any], sets: Sequence[tuple[str, str]]) -> dict[str, Any]:
        by_name = {sp.name: sp for sp in specs}
        out: dict[str, Any] = {}
        for name, text in sets:
            if name in reserved[kind]:
                raise UsageError(f"{option} {name}: set by the session; use {reserved[kind][name]}")
            sp = by_name.get(name)
            if sp is None:
                raise UsageError(f"{option} {name}: unknown {kind} parameter; known: {', '.join(sorted(by_name))}")
            value = _yaml_value(text)
            if sp.type is float and isinstance(value, int) and not isinstance(value, bool):
                value = float(value)
            if sp.type is float and isinstance(value, str):  # YAML reads 1e7 as text; Python does not
                try:
                    value = float(value.strip().lstrip(".") if value.strip().lower() in (".inf", "+.inf")
                                  else value)
                except ValueError:
                    pass
            try:
                out[name] = coerce(sp, value)
            except ValueError as exc:
                raise UsageError(f"{option} {name}={text}: {exc}") from None
        return out

    plant = typed("--plant", "plant", PLANT_PARAMETERS, plant_sets)
    ctl = typed("--set", "controller", list(CONFIG_PARAMETERS) + list(NODE_PARAMETERS), ctl_sets)
    fields = {sp.name for sp in CONFIG_PARAMETERS}
    merged = {k: v for k, v in scn.controller.items() if k in fields}
    merged.update({k: v for k, v in ctl.items() if k in fields})
    try:
        ControllerConfig.from_mapping(merged)
    except ConfigError as exc:
        raise UsageError(f"--set / --scenario controller parameters: {exc}") from None
    return plant, ctl


def plan_from_args(args: argparse.Namespace) -> SessionPlan:
    """Validate every option before anything starts (UsageError naming the option)."""
    path = resolve_scenario(args.scenario)
    scn = read_scenario(path)
    if not scn.plant:
        raise UsageError(f"--scenario {path}: no plant section (a node section with 'plant' in its name or an "
                         f"'omega' parameter)")
    name = path.stem if not (Path(args.scenario).suffix or os.sep in args.scenario) else path.stem
    lockstep = bool(args.lockstep)
    h = float(scn.plant.get("h", scn.controller.get("h", 0.01)))
    if not (h > 0 and math.isfinite(h)):
        raise UsageError(f"--scenario {path}: h must be > 0, got {h!r}")
    rate = args.rate if args.rate is not None else scn.plant.get("rate_hz")
    if rate is not None:
        try:
            rate = float(rate)
        except (TypeError, ValueError):
            raise UsageError(f"--rate must be a number of samples per second, got {rate!r}") from None
        if not (rate > 0 and math.isfinite(rate)):
            raise UsageError(f"--rate must be a finite number > 0 samples per second, got {rate:g}")
    if not lockstep and rate is None:
        raise UsageError(f"--rate: the scenario {path} gives no rate_hz; give --rate HZ or --lockstep")
    if args.duration is None:
        duration = 300.0 if lockstep else DEFAULT_REALTIME_WALL_S * rate * h
    else:
        duration = args.duration
    if not (duration > 0 and math.isfinite(duration)):
        raise UsageError(f"--duration must be a finite simulation time > 0, got {duration:g}")
    if duration < 2 * h:
        raise UsageError(f"--duration {duration:g} is shorter than two samples (h = {h:g})")
    if args.control_on is None:
        on = duration / 3
    else:
        text = str(args.control_on).strip().lower()
        if text in ("never", "off", "none", "inf"):
            on = math.inf
        else:
            try:
                on = float(text)
            except ValueError:
                raise UsageError(f"--control-on must be a time >= 0 or 'never', got {args.control_on!r}") from None
            if not (on >= 0 and math.isfinite(on)):
                raise UsageError(f"--control-on must be a time >= 0 or 'never', got {args.control_on!r}")
            if on > duration:
                raise UsageError(f"--control-on {on:g} is beyond --duration {duration:g}; the control would never "
                                 f"switch on (use --control-on never for that)")
    domain = default_domain_id() if args.domain_id is None else args.domain_id
    if not 0 <= domain <= 232:
        raise UsageError(f"--domain-id must be in 0..232, got {domain}")
    if args.stop_timeout is None or not (args.stop_timeout > 0 and math.isfinite(args.stop_timeout)):
        raise UsageError(f"--stop-timeout must be a finite number of seconds > 0, got {args.stop_timeout}")
    expected = None if lockstep else duration / h / rate
    if args.timeout is None:
        timeout = 600.0 if lockstep else 3 * expected + 60.0
    else:
        timeout = args.timeout
        if not (timeout > 0 and math.isfinite(timeout)):
            raise UsageError(f"--timeout must be a finite number of seconds > 0, got {timeout:g}")
    out = Path(args.out) if args.out else Path("results") / datetime.now().strftime(f"session_{name}_%Y%m%d_%H%M%S")
    _check_writable(out)
    plant_over, ctl_over = check_overrides(args.plant_sets, args.ctl_sets, scn)
    return SessionPlan(scenario_name=name, scenario=scn, duration=float(duration), control_on=float(on),
                       lockstep=lockstep, rate_hz=rate, h=h, out=out.resolve(), domain_id=domain,
                       plant_overrides=plant_over, controller_overrides=ctl_over, timeout_s=float(timeout),
                       stop_timeout_s=float(args.stop_timeout), report=not args.no_report)


def run(args: argparse.Namespace) -> int:
    plan = plan_from_args(args)

    def say(line: str) -> None:
        print(line, file=sys.stderr, flush=True)

    outcome = run_session(plan, say=say)
    for line in outcome.report_lines:
        print(line, flush=True)
    print(f"session folder: {plan.out}" + (f" (recording {outcome.mcap.name})" if outcome.mcap else
                                            " (no recording)"), flush=True)
    if outcome.problems:
        print("session: problems: " + "; ".join(outcome.problems), file=sys.stderr, flush=True)
    return outcome.status


def main(argv: Optional[Sequence[str]] = None) -> int:
    """Entry point of ``gear-session`` and ``ros2 run gear_sim session``; returns the exit status."""
    from gear_sim.nodes.runtime import enable_stack_dumps

    enable_stack_dumps()
    parser = argparse.ArgumentParser(prog="gear-session", description=DESCRIPTION)
    add_arguments(parser)
    args = parser.parse_args(list(sys.argv[1:] if argv is None else argv))
    try:
        return int(run(args) or 0)
    except UsageError as exc:
        print(f"gear-session: error: {exc}", file=sys.stderr)
        return 2


if __name__ == "__main__":
    sys.exit(main())
