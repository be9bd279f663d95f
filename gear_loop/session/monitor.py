"""Watching a running session from the supervising process: a small ROS node of its own."""
from __future__ import annotations

import math
import time
from typing import Any, Callable, Optional, Sequence

from gear_sim import contract as C


class ProgressMonitor:
    """Follows the plant's simulation time from this process, through its own rclpy context.

    Reads the plant's loop statistics (``gear/plant/diagnostics``, about 1 Hz,
    field ``sim_time``) rather than ``/clock`` (one message per sample), so
    that watching costs the loop nothing.  ``poll(timeout)`` spins once; ``t``
    is the latest simulation time (None before the first), ``diagnostics``
    the latest row (label -> value), ``last_change`` the monotonic time ``t``
    last advanced.
    """

    def __init__(self, topic: str = C.PLANT_DIAGNOSTICS.resolve(), domain_id: Optional[int] = None) -> None:
        import rclpy
        from rclpy.executors import SingleThreadedExecutor
        from rclpy.signals import SignalHandlerOptions
        from std_msgs.msg import Float64MultiArray

        from gear_sim.ros.messages import qos_profile

        self._rclpy = rclpy
        self.context = rclpy.Context()
        rclpy.init(args=["gear_session_monitor"], context=self.context, domain_id=domain_id,
                   signal_handler_options=SignalHandlerOptions.NO)
        self.node = rclpy.create_node("gear_session_monitor", context=self.context)
        self.t: Optional[float] = None
        self.diagnostics: dict[str, float] = {}
        self.count = 0
        self.last_change = time.monotonic()
        self.node.create_subscription(Float64MultiArray, topic, self._on_diagnostics, qos_profile(C.PLANT_DIAGNOSTICS))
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
