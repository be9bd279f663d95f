"""The replay node: republish a recorded session's messages on their topics (the transport side of replay).

One publisher per replayed topic, with the QoS the recording says its
publishers offered (``offered_qos_profiles``, adapted as rosbag2's player
does); the timing of a pass is :func:`gear_sim.transport.playback.play_pass`.
The command line is :mod:`gear_sim.cli.replay`.
"""
from __future__ import annotations

import contextlib
import argparse
import sys
import time
from typing import Optional, Sequence

from rclpy.node import Node

from gear_sim import contract as C
from gear_sim.ros.messages import qos_profile
from gear_sim.ros.runtime import StopFlag
from gear_sim.qos import offer_for_replay, to_rclpy_profile
from gear_sim.storage.reader import BagReadError, iter_messages, message_class
from gear_sim.transport.playback import PassResult, play_pass

CLOCK_TOPIC = C.CLOCK_TOPIC.name


class ReplayUsageError(ValueError):
    """A replay option out of range or not matching the recording."""


def plan_topics(summary, wanted: Optional[Sequence[str]], clock: bool) -> list[str]:
    """The recorded topics to republish (raises ReplayUsageError for a topic not in the file)."""
    recorded = [t for t, s in summary.topics.items() if s.message_count > 0]
    if wanted:
        unknown = [t for t in wanted if t not in summary.topics]
        if unknown:
            raise ReplayUsageError(f"--topics: {' '.join(unknown)} not in {summary.path.name}; "
                                   f"recorded topics: {' '.join(sorted(summary.topics))}")
        topics = [t for t in recorded if t in set(wanted)]
    else:
        topics = recorded
    if clock:
        topics = [t for t in topics if t != CLOCK_TOPIC]
    if not topics:
        raise ReplayUsageError(f"no messages to replay in {summary.path.name} for the chosen topics")
    return topics


class ReplayNode(Node):
    """The ``gear_replay`` node, run by :func:`gear_sim.ros.runtime.run_node`: one publisher per
    replayed topic (with the QoS its recorded publishers offered); :meth:`run` plays the file
    (timing: :func:`gear_sim.transport.playback.play_pass`) and prints the summary."""

    executor_kind = "single"

    def __init__(self, args: argparse.Namespace, summary, topics: Sequence[str], stop: StopFlag, context,
                 log=print) -> None:
        super().__init__("gear_replay", context=context)
        self.args, self.summary, self.stop, self.log = args, summary, stop, log
        self.exit_status = 0
        self.publishers_by_topic: dict[str, object] = {}
        for t in topics:
            ts = summary.topics[t]
            try:
                cls = message_class(ts.type_name)
            except BagReadError as exc:
                log(f"warning: not replaying {t}: {exc}")
                continue
            qos = to_rclpy_profile(offer_for_replay(ts.offered_qos))
            self.publishers_by_topic[t] = self.create_publisher(cls, t, qos)
            log(f"replaying {t} [{ts.type_name}] {ts.message_count} messages, "
                f"{qos.reliability.name.lower()}/{qos.durability.name.lower()} depth {qos.depth}")
        self.clock_pub = None
        if args.clock is not None and self.publishers_by_topic:
            from rosgraph_msgs.msg import Clock

            self.clock_pub = self.create_publisher(Clock, CLOCK_TOPIC, qos_profile(C.CLOCK_TOPIC))
            log(f"publishing the recording time on {CLOCK_TOPIC} at {args.clock:g} Hz")

    def start(self, executor) -> None:
        pass

    def finish(self, reason: str) -> None:
        pass

    def _fail(self, message: str, status: int = 1) -> None:
        """Stop with an error: status 2 for bad input (the file), 1 for a failure while running."""
        print(f"gear-replay: error: {message}", file=sys.stderr)
        self.exit_status = status

    def _publish_clock(self, bag_ns: int) -> None:
        from rosgraph_msgs.msg import Clock

        msg = Clock()
        msg.clock.sec = bag_ns // 1_000_000_000
        msg.clock.nanosec = bag_ns % 1_000_000_000
        self.clock_pub.publish(msg)

    def _wait_for_subscribers(self) -> bool:
        args = self.args
        pubs = dict(self.publishers_by_topic)
        if self.clock_pub is not None:
            pubs[CLOCK_TOPIC] = self.clock_pub
        give_up = time.monotonic() + args.wait_timeout
        self.log(f"gear-replay: waiting for {args.wait_for_subscribers} subscriber(s) on each topic")
        while not self.stop.is_set():
            short = [t for t, p in pubs.items() if p.get_subscription_count() < args.wait_for_subscribers]
            if not short:
                break
            if time.monotonic() > give_up:
                self._fail(f"after {args.wait_timeout:g} s, fewer than {args.wait_for_subscribers} "
                           f"subscriber(s) on {' '.join(short)}")
                return False
            time.sleep(0.02)
        return True

    def run(self) -> None:
        try:
            self._play()
        finally:
            self.stop.set(self.stop.reason or "done")

    def _play(self) -> None:
        from rclpy.duration import Duration

        args, summary, publishers, log = self.args, self.summary, self.publishers_by_topic, self.log
        if not publishers:
            self._fail("no topic can be replayed", 2)
            return
        start_ns = summary.start_ns + int(round(args.start_offset * 1e9))
        total_s = summary.duration_s - args.start_offset
        if args.wait_for_subscribers > 0 and not self._wait_for_subscribers():
            return
        deadline = time.monotonic() + args.delay
        while time.monotonic() < deadline and not self.stop.is_set():
            time.sleep(0.01)

        def publish(m) -> None:
            publishers[m.topic].publish(m.data)

        def show(res: PassResult, log_ns: int) -> None:
            played = (log_ns - start_ns) * 1e-9
            log(f"gear-replay: {played:.1f}/{total_s:.1f} s of the recording, "
                f"{sum(res.published.values())} messages this pass")

        totals: dict[str, int] = {t: 0 for t in publishers}
        passes = out_of_order = 0
        t0 = time.monotonic()
        stopped_by_signal = lambda: self.stop.is_set()  # noqa: E731
        log(f"gear-replay: playing {summary.path.name} from {args.start_offset:g} s at x{args.rate:g}"
            f"{' in a loop' if args.loop else ''}"
            f"{', in the order sent' if args.message_order == 'sent' else ''}")
        while not self.stop.is_set():
            try:
                res = play_pass(iter_messages(summary.path, list(publishers), start_ns=start_ns), publish,
                                rate=args.rate, clock=self._publish_clock if self.clock_pub else None,
                                clock_hz=args.clock or 40.0, stop=stopped_by_signal,
                                status=None if args.quiet else show, status_interval_s=args.status_interval,
                                message_order=args.message_order, read_ahead=args.read_ahead_queue_size)
            except BagReadError as exc:
                self._fail(str(exc), 2)
                break
            passes += 1
            out_of_order += res.out_of_order
            for t, n in res.published.items():
                totals[t] += n
            if not args.loop or res.stopped or not res.published:
                break
        for pub in publishers.values():  # let reliable subscribers get the last messages
            with contextlib.suppress(Exception):
                pub.wait_for_all_acked(Duration(seconds=1.0))
        n = sum(totals.values())
        print(f"gear-replay: published {n} messages on {sum(1 for v in totals.values() if v)} topics "
              f"in {passes} pass(es), {time.monotonic() - t0:.2f} s"
              f"{' (stopped)' if self.stop.is_set() else ''}", flush=True)
        width = max(len(t) for t in totals)
        for t, c in totals.items():
            print(f"  {t:<{width}}  {c:>9}", flush=True)
        if out_of_order:
            print(f"gear-replay: warning: {out_of_order} message(s) sent out of their publish-time order: "
                  f"logged more than --read-ahead-queue-size = {args.read_ahead_queue_size} messages late; "
                  f"give a larger one", file=sys.stderr, flush=True)
