"""gear_sim.ros.messages.MatchedReaders: a publisher's matched readers, kept by its matched event, on real
in-process rclpy (both executors the nodes use)."""
from __future__ import annotations

import time

import pytest

rclpy = pytest.importorskip("rclpy")
from std_msgs.msg import Float64  # noqa: E402

from gear_sim.ros.messages import MatchedReaders  # noqa: E402
from gear_sim.ros.runtime import make_executor  # noqa: E402

pytestmark = pytest.mark.ros


def _spin_until(executor, condition, timeout_s: float = 20.0) -> bool:
    end = time.monotonic() + timeout_s
    while not condition() and time.monotonic() < end:
        executor.spin_once(timeout_sec=0.05)
    return condition()


@pytest.mark.parametrize("kind", ["events", "single"])
def test_the_count_follows_readers_that_come_and_go_without_asking_each_time(rclpy_context, kind):
    pub_node = rclpy.create_node("gear_test_matched_pub", context=rclpy_context)
    sub_node = rclpy.create_node("gear_test_matched_sub", context=rclpy_context)
    executor = make_executor(kind, rclpy_context)
    executor.add_node(pub_node)
    executor.add_node(sub_node)
    try:
        readers = MatchedReaders()
        pub = readers.attach(pub_node.create_publisher(Float64, "gear_test/matched", 10,
                                                       event_callbacks=readers.callbacks()))
        assert readers.count == 0
        asked = []
        real = pub.get_subscription_count
        pub.get_subscription_count = lambda: asked.append(1) or real()
        subs = [sub_node.create_subscription(Float64, "gear_test/matched", lambda m: None, 10) for _ in range(2)]
        assert _spin_until(executor, lambda: readers.count == 2), (readers.count, real())
        n_asked = len(asked)
        for _ in range(1000):  # what the nodes do each sample: read the count
            assert readers.count == 2
        assert len(asked) == n_asked  # ... without asking the middleware
        sub_node.destroy_subscription(subs[0])
        assert _spin_until(executor, lambda: readers.count == 1), (readers.count, real())
        sub_node.destroy_subscription(subs[1])
        assert _spin_until(executor, lambda: readers.count == 0), (readers.count, real())
        readers.count = 5  # refresh asks at once
        readers.refresh()
        assert readers.count == real() == 0
    finally:
        executor.shutdown()
        pub_node.destroy_node()
        sub_node.destroy_node()
