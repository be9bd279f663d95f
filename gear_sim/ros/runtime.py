"""What every node shares (plant, controller, recorder, replay): start-up, one executor for the node's life, clean stop.

:func:`run_node` initialises rclpy with the process arguments (``--ros-args``
...), builds the node, adds it to one executor (``EventsExecutor`` where
rclpy has it, else ``SingleThreadedExecutor``), spins it with
``spin_once`` until SIGINT/SIGTERM or the node asks to stop, then lets the
node finish (final statistics), destroys it and shuts rclpy down.

Exit status: 0 after a clean stop (Ctrl-C, SIGTERM, or the node finished),
2 when the node refused its parameters (:class:`StartupError`, message on
stderr naming the parameter), a ``--params-file`` is missing or unreadable
(checked before ROS starts, :func:`params_file_problem`, so that rcl prints
nothing of its own) or rclpy refused the ROS arguments (``init_error_status``),
1 for a node failure; a node may set its own ``exit_status``.

Note: ``EventsExecutor.spin()`` of the wheels used here does not process
callbacks; ``spin_once(timeout)`` in a loop does, so that is what is used
with either executor.

Hung processes: :func:`enable_stack_dumps` (called first thing by
:func:`run_node` and by the record / replay / session commands) makes
SIGUSR1 write the Python stack of every thread to stderr (``faulthandler``);
the process carries on.  ``kill -USR1 PID`` shows where a node is stuck.  A ROS teardown
(``destroy_node``, rclpy's shutdown) that hangs after the node has finished is cut off after
:data:`TEARDOWN_TIMEOUT_S`: the stacks go to stderr and the process exits with the node's status.
"""
from __future__ import annotations

import faulthandler
import gc
import os
import signal
import sys
import threading
from typing import Any, Callable, Optional, Sequence

from gear_sim.ros.parameters import StartupError


#: the signal that makes a node or tool write all its threads' Python stacks to stderr
STACK_DUMP_SIGNAL = signal.SIGUSR1
#: wall seconds the ROS teardown after a node's finish may take before the process exits without it
TEARDOWN_TIMEOUT_S = 10.0


def enable_stack_dumps() -> None:
    """SIGUSR1 -> every thread's Python stack on stderr, and the process goes on (see the module doc)."""
    try:
        faulthandler.register(STACK_DUMP_SIGNAL, file=sys.stderr, all_threads=True, chain=False)
    except (AttributeError, ValueError, OSError, RuntimeError):  # no SIGUSR1 (Windows) or no usable stderr
        pass


def split_ros_args(argv: Sequence[str]) -> tuple[list[str], list[str]]:
    """Split a command line into (own arguments, ROS arguments).

    The ROS arguments are ``--ros-args ...`` up to an optional ``--``; what
    follows that ``--`` belongs to the command again.
    """
    argv = list(argv)
    if "--ros-args" not in argv:
        return argv, []
    i = argv.index("--ros-args")
    rest = argv[i:]
    end = rest.index("--") if "--" in rest else len(rest)
    return argv[:i] + rest[end + 1:], rest[:end]


def params_file_problem(argv: Sequence[str]) -> Optional[str]:
    """What is wrong with a ``--params-file`` of the ROS arguments in ``argv`` (every ``--ros-args`` section),
    or None: the file is missing, not a file, unreadable, or not YAML."""
    in_ros = False
    for i, arg in enumerate(argv):
        if arg == "--ros-args":
            in_ros = True
        elif arg == "--":
            in_ros = False
        elif in_ros and arg == "--params-file":
            if i + 1 >= len(argv):
                return "--params-file: expected a file name after it"
            path = argv[i + 1]
            if not os.path.exists(path):
                return f"--params-file {path}: no such file"
            if not os.path.isfile(path):
                return f"--params-file {path}: not a file"
            try:
                with open(path, encoding="utf-8") as f:
                    text = f.read()
            except (OSError, UnicodeDecodeError) as exc:
                return f"--params-file {path}: cannot read it ({exc})"
            try:
                import yaml
            except ImportError:  # pragma: no cover - rclpy's parameter tools need it
                continue
            try:
                yaml.safe_load(text)
            except yaml.YAMLError as exc:
                return f"--params-file {path}: not valid YAML ({' '.join(str(exc).split())})"
    return None


def make_executor(kind: str, context: Any) -> Any:
    """An executor of the given kind ('events' or 'single'); 'events' falls back to 'single' if missing."""
    if kind == "events":
        try:
            from rclpy.experimental import EventsExecutor
        except ImportError:  # pragma: no cover - both supported distros have it
            kind = "single"
        else:
            return EventsExecutor(context=context)
    from rclpy.executors import SingleThreadedExecutor

    return SingleThreadedExecutor(context=context)


class StopFlag:
    """Set by a signal handler or by the node itself; records why."""

    def __init__(self) -> None:
        self._event = threading.Event()
        self.reason = ""

    def set(self, reason: str) -> None:
        if not self._event.is_set():
            self.reason = reason
        self._event.set()

    def is_set(self) -> bool:
        return self._event.is_set()

    def wait(self, timeout: float) -> bool:
        return self._event.wait(timeout)


def run_node(prog: str, build: Callable[[list[str], StopFlag, Any], Any],
             argv: Optional[Sequence[str]] = None, *, init_error_status: int = 2) -> int:
    """Run a node built by ``build(args, stop, context)`` until stopped; returns the exit status.

    The built node must offer ``executor_kind`` (str), ``start(executor)``
    (called once it is in the executor), optionally ``run()`` (a loop that spins
    the executor itself until the stop flag is set, or that sets it when it is
    done), ``finish(reason)`` (stop threads, print final statistics; called
    before it is destroyed) and ``exit_status`` (int).  ``init_error_status`` is
    returned when rclpy refuses the ROS arguments (``build`` is then never called).
    """
    enable_stack_dumps()
    import rclpy
    from rclpy.signals import SignalHandlerOptions

    args = list(sys.argv if argv is None else [sys.argv[0], *argv])
    problem = params_file_problem(args)
    if problem is not None:  # before rcl, which would print its own parse error first
        print(f"{prog}: error: {problem}", file=sys.stderr)
        return init_error_status
    stop = StopFlag()

    def on_signal(signum: int, frame: Any) -> None:
        stop.set(signal.Signals(signum).name)

    context = rclpy.Context()
    try:
        rclpy.init(args=args, context=context, signal_handler_options=SignalHandlerOptions.NO)
    except Exception as exc:  # bad --ros-args, e.g. a missing params file
        print(f"{prog}: error: cannot start ROS: {exc}", file=sys.stderr)
        return init_error_status
    old = {s: signal.signal(s, on_signal) for s in (signal.SIGINT, signal.SIGTERM)}
    node = None
    executor = None
    status = 0
    try:
        try:
            node = build(args, stop, context)
        except StartupError as exc:
            print(f"{prog}: error: {exc}", file=sys.stderr)
            status = 2
            return status
        executor = make_executor(node.executor_kind, context)
        executor.add_node(node)
        # everything built so far lives for the whole run: keep it out of the cyclic garbage
        # collector's scans, which otherwise stall a 1 kHz loop for milliseconds now and then
        gc.collect()
        gc.freeze()
        node.start(executor)
        run = getattr(node, "run", None)
        if run is not None:  # the node drives the executor itself
            run()
        # busy polling keeps the thread (and the CPU) awake: lower latency, one core busy
        timeout = 0.0 if getattr(node, "busy_poll", False) else 0.05
        while not stop.is_set() and context.ok():
            executor.spin_once(timeout_sec=timeout)
        status = node.exit_status
    except KeyboardInterrupt:  # a signal before our handler was installed
        pass
    except Exception as exc:
        print(f"{prog}: error: {type(exc).__name__}: {exc}", file=sys.stderr)
        status = 1
    finally:
        if node is not None:
            try:
                node.finish(stop.reason or "stopped")
                status = status or node.exit_status  # finishing may fail (e.g. a recording that cannot close)
            except Exception as exc:  # never lose the clean exit for a reporting problem
                print(f"{prog}: error while finishing: {type(exc).__name__}: {exc}", file=sys.stderr)
                status = status or 1
        # the node has finished (its files closed, its statistics out): a middleware teardown that
        # hangs must not keep the process (and whoever waits for it) from exiting with its status
        watchdog = threading.Timer(TEARDOWN_TIMEOUT_S, _exit_after_hung_teardown, (prog, status))
        watchdog.daemon = True
        watchdog.start()
        if node is not None:
            if executor is not None:
                try:
                    executor.remove_node(node)
                    executor.shutdown()
                except Exception:
                    pass
            node.destroy_node()
        rclpy.try_shutdown(context=context)
        watchdog.cancel()
        for s, h in old.items():
            signal.signal(s, h)
    return status


def _exit_after_hung_teardown(prog: str, status: int) -> None:
    """The teardown hung: say so with every thread's stack, then exit with the node's status."""
    print(f"{prog}: the ROS teardown did not finish within {TEARDOWN_TIMEOUT_S:g} s (stacks below); "
          f"exiting with status {status} without it (the node had finished)", file=sys.stderr, flush=True)
    faulthandler.dump_traceback(file=sys.stderr, all_threads=True)
    sys.stdout.flush()
    os._exit(status)
