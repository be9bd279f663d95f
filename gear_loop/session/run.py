"""Run one planned session: start the three processes, follow the simulation time, stop them, keep
the recording, report.

:func:`run_session` is the whole sequence; each step is a function of its own:
:func:`start_processes` (the plant, the recorder, then the controller once
the recorder listens), :func:`watch` (progress lines; stop when the plant has
run its samples, a process died, the loop stalled, the timeout passed or the
user interrupted), :func:`gear_loop.session.supervisor.stop_all`,
:func:`keep_recording` (a ``.part`` left by a killed recorder is recovered)
and :func:`report_lines` (:func:`gear_loop.report.make.make_report` into
``report/``).  A child's failure never raises: it becomes one of the
outcome's ``problems`` (status 1; 130 when interrupted).
"""
from __future__ import annotations

import math
import os
import signal
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Callable, Optional

from gear_loop.scenario import SCENARIO_FILE
from gear_loop.session.monitor import ProgressMonitor
from gear_loop.session.plan import SessionPlan
from gear_loop.session.supervisor import LOCKSTEP_NICE, Child, lockstep_cpus, stop_all, stop_checked
from gear_sim import contract as C

#: the session's children, in the order its lines list them (they start in the order of
#: :func:`start_processes` and stop in :data:`~gear_loop.session.supervisor.STOP_ORDER`)
CHILDREN = ("recorder", "controller", "plant")
#: the optional child (``--live``): the Foxglove live view, started first, stopped last
LIVE = "live"
#: wall seconds the live view has to say where it serves
LIVE_START_S = 30.0
#: the controller's topics the recorder must have subscribed before the plant starts
CONTROLLER_TOPICS = C.topics_of("controller")
#: the plant's topics the recorder subscribes before the plant's first sample
PLANT_TOPICS = (C.DISPLACEMENT, C.PLANT_STATE, C.CLOCK_TOPIC)
#: wall seconds the plant has to publish its first loop statistics
FIRST_STATISTICS_S = 60.0
#: wall seconds the plant has to stop by itself once the simulation time reached the duration
OVERDUE_S = 5.0

Say = Callable[[str], None]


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


def progress_line(plan: SessionPlan, monitor: ProgressMonitor, elapsed: float) -> str:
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




class _Interrupts:
    """While active, SIGINT and SIGTERM only set :attr:`interrupted` (the session then stops its
    children in order instead of dying with them); the previous handlers come back on exit."""

    def __init__(self) -> None:
        self.interrupted = False
        self._old: dict[int, Any] = {}

    def _on_signal(self, signum: int, frame: Any) -> None:
        self.interrupted = True

    def __enter__(self) -> "_Interrupts":
        for sig in (signal.SIGINT, signal.SIGTERM):
            self._old[sig] = signal.signal(sig, self._on_signal)
        return self

    def __exit__(self, *exc: Any) -> None:
        for sig, handler in self._old.items():
            signal.signal(sig, handler)


def _announce(plan: SessionPlan, say: Say) -> None:
    say(f"session: scenario {plan.scenario_name} ({plan.scenario.path}), "
        f"{'lockstep' if plan.lockstep else 'real time'}"
        + (f" at {plan.rate_hz:g} samples/s" if plan.rate_hz and not plan.lockstep else "")
        + f", duration {plan.duration:g} time units ({plan.duration / plan.h:.0f} samples), control on at "
        + ("never" if math.isinf(plan.control_on) else f"t = {plan.control_on:g}")
        + f"; ROS_DOMAIN_ID={plan.domain_id}, discovery LOCALHOST; output {plan.out}")
    if plan.expected_wall_s:
        say(f"session: this takes about {plan.expected_wall_s:.0f} s of wall time")


def _join_the_loop_domain(plan: SessionPlan) -> None:
    """This process watches the loop: the same domain, localhost only."""
    os.environ["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"
    os.environ["ROS_DOMAIN_ID"] = str(plan.domain_id)
    os.environ.pop("ROS_STATIC_PEERS", None)


def start_processes(plan: SessionPlan, children: dict[str, Child], env: dict[str, str],
                    say: Say) -> ProgressMonitor:
    """Start the recorder, the controller and the monitor; the plant once the recorder listens to the controller.

    Every topic is subscribed by the recorder before its first message: the
    controller publishes nothing before the plant's first measurement except
    its diagnostics (once a second), so the plant starts only once the recorder
    has subscribed to the controller's topics; the plant then waits (parameter
    ``wait_for_subscriptions`` = 2) until both the controller and the recorder
    have subscribed to its displacement, which the recorder does together with
    the plant's other topics.  What is lost all the same is reported per topic
    by the report (``gear_loop.report.completeness``).  Lockstep runs as fast
    as the CPUs allow: the loop yields to the recorder (niceness, CPU sets),
    which must keep up.  Returns the monitor, which the caller closes.
    """
    loop_nice = LOCKSTEP_NICE if plan.lockstep else 0
    loop_cpus, recorder_cpus = lockstep_cpus() if plan.lockstep else (None, None)
    if LIVE in children:
        children[LIVE].start(env, plan.out)
        _announce_live(children[LIVE], say)
    children["recorder"].start(env, plan.out, cpus=recorder_cpus)
    children["controller"].start(env, plan.out, nice=loop_nice, cpus=loop_cpus)
    monitor = ProgressMonitor(domain_id=plan.domain_id)

    def alive() -> bool:  # every child started so far still runs
        return all(c.poll() is None for c in children.values() if c.proc is not None)

    def recorder_listens(topics, then: str) -> None:
        missing = monitor.wait_for_subscribers([t.resolve() for t in topics], plan.startup_timeout_s, alive=alive)
        if missing and alive():
            say(f"session: warning: after {plan.startup_timeout_s:g} s the recorder is still not subscribed "
                f"to {', '.join(missing)}; {then} (the report names what the recording misses)")

    try:
        recorder_listens(CONTROLLER_TOPICS, "starting the plant anyway")
        children["plant"].start(env, plan.out, nice=loop_nice, cpus=loop_cpus)
        recorder_listens(PLANT_TOPICS, "the plant waits for it")
    except BaseException:
        monitor.close()
        raise
    say("session: started " + ", ".join(f"{c.name} (pid {c.pid})" for c in children.values()))
    return monitor


def _announce_live(child: Child, say: Say) -> None:
    """Wait for the live view's address (its first line) and say it."""
    import re

    end = time.monotonic() + LIVE_START_S
    while time.monotonic() < end and child.poll() is None:
        try:
            m = re.search(r"serving (ws://\S+)", child.log_path.read_text(errors="replace"))
        except OSError:
            m = None
        if m:
            say(f"session: live view on {m.group(1)} (Foxglove: Open connection -> Foxglove WebSocket; "
                f"layout share/gear_sim/foxglove/gear_loop.json)")
            return
        time.sleep(0.05)
    say(f"session: warning: the live view did not say where it serves within {LIVE_START_S:g} s; "
        f"see {child.log_path}")


def _failure(plan: SessionPlan, children: dict[str, Child], monitor: ProgressMonitor, now: float,
             first_deadline: float, deadline: float, overdue: Optional[float]) -> Optional[tuple[str, str]]:
    """(problem, message) when the session must stop because it is not going anywhere, else None."""
    sim_t = monitor.t
    if sim_t is None and now > first_deadline:
        return (f"the plant published no loop statistics within {FIRST_STATISTICS_S:g} s",
                f"session: error: no loop statistics from the plant within {FIRST_STATISTICS_S:g} s; "
                f"see {children['plant'].log_path}")
    if sim_t is not None and overdue is None and now - monitor.last_change > plan.stall_s:
        what = "waiting for the controller?" if sim_t == 0 else "no progress"
        return (f"the loop stalled at t = {sim_t:g} ({what}, {plan.stall_s:g} s)",
                f"session: error: the loop stalled at t = {sim_t:g} for {plan.stall_s:g} s ({what}); "
                f"see the logs in {plan.out / 'logs'}")
    if now > deadline:
        return (f"timeout: t = {_fmt_t(sim_t)} of {plan.duration:g} after {plan.timeout_s:g} s",
                f"session: error: --timeout {plan.timeout_s:g} s reached at t = {_fmt_t(sim_t)}")
    return None


def watch(plan: SessionPlan, children: dict[str, Child], monitor: ProgressMonitor, interrupts: _Interrupts,
          say: Say, problems: list[str], progress_every_s: float, t0: float) -> tuple[bool, Optional[float]]:
    """Follow the loop until it is done or must stop; returns (completed, the last simulation time).

    Completed: the plant ran its ``max_samples`` and exited 0 (or reached the
    duration and did not stop by itself within :data:`OVERDUE_S`).  Otherwise a
    problem is appended: a process exited early, the user interrupted, or
    :func:`_failure` (no statistics, a stall, the timeout).
    """
    first_deadline = time.monotonic() + FIRST_STATISTICS_S
    next_progress = time.monotonic() + progress_every_s
    deadline = time.monotonic() + plan.timeout_s
    overdue: Optional[float] = None
    controller_stopped = False
    while True:
        monitor.poll(0.05)
        sim_t = monitor.t
        now = time.monotonic()
        # one poll of every process per pass: the plant may exit between two polls, and a
        # second poll would then see a plant that ran its max_samples as one that died
        status = {name: c.poll() for name, c in children.items()}
        plant_rc = status["plant"]
        if not controller_stopped and (plant_rc == 0 or monitor.diagnostics.get("samples", 0.0) >= plan.n_samples):
            # the plant ran its max_samples (its final statistics say so, or it has exited): no
            # measurement comes any more, so stop the controller now, before its watchdog
            # (measurement_timeout, 0.5 s) takes the end of the run for a lost plant
            controller_stopped = True
            stop_checked(children["controller"], plan.stop_timeout_s, say, problems)
            continue
        if plant_rc == 0:  # it ran its max_samples and stopped by itself: the session is complete
            t_end = time.monotonic() + 0.5
            while time.monotonic() < t_end:  # its final diagnostics
                monitor.poll(0.05)
            return True, monitor.t
        dead = [(c, rc) for name, c in children.items() if (rc := status[name]) is not None
                and not (controller_stopped and name == "controller")]
        if dead:
            for c, rc in dead:
                problems.append(f"{c.name} exited early with status {rc} (log: {c.log_path})")
                say(f"session: error: {c.name} exited early with status {rc}; last lines of "
                    f"{c.log_path}:\n{c.tail()}")
            return False, sim_t
        if interrupts.interrupted:
            problems.append("interrupted")
            say("session: interrupted; stopping")
            return False, sim_t
        if sim_t is not None and sim_t >= plan.duration - 1e-9 * plan.h:
            # the plant stops itself after max_samples; give it a moment before stopping it
            overdue = overdue if overdue is not None else now + OVERDUE_S
            if now > overdue:
                say("session: note: the plant did not stop by itself after max_samples; stopping it")
                return True, sim_t
        failure = _failure(plan, children, monitor, now, first_deadline, deadline, overdue)
        if failure is not None:
            problems.append(failure[0])
            say(failure[1])
            return False, sim_t
        if now >= next_progress:
            say(progress_line(plan, monitor, now - t0))
            next_progress = now + progress_every_s


def run_session(plan: SessionPlan, *, say: Say = print, progress_every_s: Optional[float] = None) -> SessionOutcome:
    """Start the three processes, follow the simulation time, stop them, recover/keep the MCAP, report.

    Never raises for a child's failure: problems are collected into the outcome (status 1).
    ``progress_every_s``: seconds between progress lines (default 2, or 5 for sessions
    expected to last a minute or more).
    """
    import yaml

    if progress_every_s is None:
        progress_every_s = 5.0 if (plan.expected_wall_s or 0.0) >= 60.0 else 2.0
    logs = plan.out / "logs"
    logs.mkdir(exist_ok=True)
    (plan.out / SCENARIO_FILE).write_text(yaml.safe_dump(plan.scenario_record(), sort_keys=False))
    env = plan.env()
    cmds = plan.commands()
    children = {name: Child(name, cmds[name], logs / f"{name}.log") for name in CHILDREN + (LIVE,) if name in cmds}
    problems: list[str] = []
    monitor: Optional[ProgressMonitor] = None
    t0 = time.monotonic()
    finished = False
    sim_t: Optional[float] = None
    with _Interrupts() as interrupts:
        try:
            _announce(plan, say)
            _join_the_loop_domain(plan)
            monitor = start_processes(plan, children, env, say)
            finished, sim_t = watch(plan, children, monitor, interrupts, say, problems, progress_every_s, t0)
        finally:
            status_by_child = stop_all(children, plan.stop_timeout_s, say, problems)
            if monitor is not None:
                monitor.close()
            for c in children.values():
                c.close_log()
    wall = time.monotonic() - t0
    n_done = monitor.diagnostics.get("samples") if monitor is not None else None
    done = f"{n_done:.0f} samples" if n_done is not None else f"t = {_fmt_t(sim_t)}"
    say(f"session: {'completed' if finished else 'stopped'} after {done} ({wall:.1f} s wall)")

    mcap = keep_recording(plan, say, problems)
    lines: list[str] = []
    if mcap is not None and plan.report:
        lines = report_lines(plan, mcap, say, problems)
    status = 130 if interrupts.interrupted else (1 if problems else 0)
    return SessionOutcome(status, mcap, problems, lines, status_by_child, sim_t, wall)


def keep_recording(plan: SessionPlan, say: Callable[[str], None], problems: list[str]) -> Optional[Path]:
    """The finished MCAP; a ``.part`` left by a killed recorder is recovered into session.mcap."""
    from gear_sim.storage.partfile import part_path_for

    mcap = plan.mcap
    part = part_path_for(mcap)
    if mcap.is_file():
        if part.exists():
            say(f"session: note: {part} is left over beside {mcap}")
        return mcap
    if part.is_file():
        from gear_sim.storage.recover import RecoveryError, recover

        say(f"session: the recorder left {part.name} unfinished; recovering it into {mcap.name}")
        try:
            res = recover(part, mcap)
        except RecoveryError as exc:
            problems.append(f"recovery of {part} failed: {exc}")
            say(f"session: error: {exc}; the partial file {part} is kept")
            return None
        say(f"session: recovered {res.message_count} messages ({res.stop_reason}); {part} is kept as well")
        for note in res.notes:  # e.g. no metadata.yaml: the folder holds another bag's
            say(f"session: note: {note}")
        return mcap
    problems.append(f"no recording was written ({mcap} does not exist; see {plan.out / 'logs' / 'recorder.log'})")
    say(f"session: error: no recording at {mcap}")
    return None


def report_lines(plan: SessionPlan, mcap: Path, say: Callable[[str], None], problems: list[str]) -> list[str]:
    from gear_loop.errors import ReportError
    from gear_loop.report.make import make_report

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


