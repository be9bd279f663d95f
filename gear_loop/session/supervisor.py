"""The session's child processes: start each in its own process group, stop them with escalation.

A :class:`Child` is one process with its log file; :func:`stop_child` sends
SIGINT to its group and escalates to SIGTERM, then SIGKILL, saying so;
:func:`stop_all` stops the session's children in :data:`STOP_ORDER`;
:func:`lockstep_cpus` splits the CPUs between the loop and the recorder.
"""
from __future__ import annotations

import contextlib
import os
import signal
import subprocess
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Callable, Mapping, Optional

#: the order the processes stop in: the plant first (no new samples), the recorder last (it drains)
STOP_ORDER = ("plant", "controller", "recorder", "live")
#: lockstep: niceness added to the plant and the controller, so that the recorder keeps up with them
LOCKSTEP_NICE = 5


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
        preexec: Optional[Callable[[], None]] = None
        if cpus:
            def pin() -> None:  # in the child, before exec: all its threads inherit it
                with contextlib.suppress(OSError):
                    os.sched_setaffinity(0, cpus)
            preexec = pin
        self.proc = subprocess.Popen(self.argv, stdout=self._log, stderr=subprocess.STDOUT, env=env, cwd=cwd,
                                     start_new_session=True, preexec_fn=preexec)
        if nice > 0:
            with contextlib.suppress(OSError):
                os.setpriority(os.PRIO_PROCESS, self.proc.pid, os.getpriority(os.PRIO_PROCESS, 0) + nice)

    @property
    def pid(self) -> int:
        return self.proc.pid if self.proc else -1

    def poll(self) -> Optional[int]:
        return None if self.proc is None else self.proc.poll()

    def signal_group(self, sig: int) -> None:
        if self.proc is None or self.proc.poll() is not None:
            return
        with contextlib.suppress(ProcessLookupError):
            os.killpg(self.proc.pid, sig)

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



def stop_checked(c: Child, stop_timeout_s: float, say: Callable[[str], None], problems: list[str]) -> Optional[int]:
    """Stop one running child (:func:`stop_child`), appending to ``problems`` if it did not stop
    cleanly (it needed SIGTERM or SIGKILL, or exited with an error after SIGINT); its exit status."""
    rc = stop_child(c, int_timeout=stop_timeout_s, say=say)
    if c.stopped_by in ("SIGTERM", "SIGKILL"):
        problems.append(f"{c.name} needed {c.stopped_by} to stop")
    if rc not in (0, None, -signal.SIGINT, 130) and c.stopped_by == "SIGINT":
        problems.append(f"{c.name} exited with status {rc} after SIGINT (log: {c.log_path})")
        say(f"session: {c.name} exited with status {rc} after SIGINT; last lines of {c.log_path}:\n{c.tail()}")
    return rc


def stop_all(children: Mapping[str, Child], stop_timeout_s: float, say: Callable[[str], None],
             problems: list[str]) -> dict[str, Optional[int]]:
    """Stop every started child in :data:`STOP_ORDER` (``stop_timeout_s``: SIGINT's grace per child),
    appending to ``problems`` what did not stop cleanly; returns the exit statuses."""
    statuses: dict[str, Optional[int]] = {}
    for name in STOP_ORDER:
        c = children.get(name)  # "live" only with --live
        if c is None or c.proc is None:
            continue
        running = c.poll() is None  # one that exited already (or was stopped early) has nothing to check
        if name == "recorder":
            time.sleep(0.3)  # the last samples reach the recorder
        statuses[name] = (stop_checked(c, stop_timeout_s, say, problems) if running
                          else stop_child(c, int_timeout=stop_timeout_s, say=say))
    return statuses

