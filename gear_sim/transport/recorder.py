"""The recorder node: ROS 2 topics to one MCAP file (the transport side of recording).

Subscribes to the chosen topics as serialized messages (``raw=True``) and
writes them with :class:`gear_sim.storage.writer.McapSessionWriter` in
rosbag2's MCAP format.  Types and offered QoS are discovered from the ROS
graph (``get_publishers_info_by_topic``); a topic is subscribed as soon as a
publisher of it appears.  ``log_time`` is the receive time and
``publish_time`` the source time of the middleware (rosbag2 does the same).

Default topics: the loop's (the topic contract, :mod:`gear_sim.contract`), names
relative to the node's namespace so that ``--ros-args -r __ns:=/robot`` records
``/robot/gear/...``.  The command line is :mod:`gear_sim.cli.record`.
"""
from __future__ import annotations

import argparse
import array
import sys
import time
from pathlib import Path
from typing import Optional, Sequence

from rclpy.node import Node
from std_msgs.msg import Float64MultiArray

from gear_sim import contract as C
from gear_sim.ros.messages import labelled_array, qos_profile
from gear_sim.ros.runtime import StopFlag
from gear_sim.storage.interfaces import InterfaceNotFoundError
from gear_sim.qos import from_profile, request_for_offers, to_rclpy_profile, to_yaml
from gear_sim.storage.schemas import SchemaText, build_schema
from gear_sim.storage.typehash import type_hash_or_empty
from gear_sim.storage.partfile import RecordingError
from gear_sim.storage.writer import McapSessionWriter

#: the recorder node's name (before remapping)
NODE_NAME = "gear_record"
#: the progress report (gear/recorder/progress) at most this often, s
PROGRESS_PERIOD_S = 0.002
#: the recording loop sleeps this long when it found no message queued, s.  It takes the messages
#: from the subscriptions itself (:meth:`Recorder.take_all`) instead of waking in rclpy's executor
#: for each one: a 100 Hz loop session's recorder used 4.7 CPU s in 10 s that way, 2.4-2.7 polling.
#: Far below what the writer reorders (0.05 s) and what the queues hold (1000 messages)
POLL_PERIOD_S = 0.004
#: the executor still runs this often, s, for the node's services (parameters) and anything else it serves
SPIN_PERIOD_S = 0.05


class Recorder:
    """Subscriptions, discovery and the writer (the ROS side of recording).

    Parameters
    ----------
    node : rclpy.node.Node
    writer : McapSessionWriter
    topics : sequence of str
        Topic names as given (relative names resolve against the node's namespace).
    queue_depth : int
        Keep-last depth of each subscription.
    log : callable(str)
        Where progress lines go.
    """

    #: most messages :meth:`take_all` takes from one subscription's queue in a turn
    BATCH = 256
    #: the word of the line that announces a subscribed topic
    ACTION = "recording"

    def __init__(self, node, writer: McapSessionWriter, topics: Sequence[str], queue_depth: int,
                 log=print) -> None:
        self.node = node
        self.writer = writer
        self.queue_depth = queue_depth
        self.log = log
        self.wanted: dict[str, str] = {}
        for t in topics:
            resolved = node.resolve_topic_name(t)
            self.wanted.setdefault(resolved, t)
        self.subscriptions: dict[str, object] = {}
        self.types: dict[str, str] = {}
        self.failure: Optional[RecordingError] = None
        self.callbacks = 0  # messages received (for draining at shutdown)
        #: per channel id, the highest publisher sequence number taken (the progress report)
        self.last_seq: dict[int, int] = {}
        self.topic_of: dict[int, str] = {}
        self._warned: set[str] = set()
        #: per subscription: (subscription, message class, the function that writes one taken message)
        self._takers: list[tuple[object, type, object]] = []
        #: per subscription (as _takers): no message of it not yet taken was received before this, ns
        self._horizons: list[int] = []
        self._next_spin = 0.0

    @property
    def pending_topics(self) -> list[str]:
        return [t for t in self.wanted if t not in self.subscriptions]

    def discover(self) -> None:
        """Subscribe to every wanted topic that has a publisher now."""
        if self.failure is not None:
            return
        for topic in self.pending_topics:
            infos = self.node.get_publishers_info_by_topic(topic)
            if not infos:
                continue
            types = sorted({i.topic_type for i in infos})
            type_name = infos[0].topic_type
            if len(types) > 1 and topic not in self._warned:
                self._warned.add(topic)
                self.log(f"warning: {topic} has publishers of several types {types}; recording {type_name}")
            same = [i for i in infos if i.topic_type == type_name]
            try:
                self._subscribe(topic, type_name, same)
            except RecordingError as exc:
                self.failure = exc
                return

    def _subscribe(self, topic: str, type_name: str, infos) -> None:
        from gear_sim.storage.reader import message_class

        try:
            msg_class = message_class(type_name)
        except Exception as exc:  # the type's Python package is not installed
            if topic not in self._warned:
                self._warned.add(topic)
                self.log(f"warning: cannot record {topic}: {exc}")
            return
        try:
            schema = build_schema(type_name)
        except InterfaceNotFoundError as exc:
            self.log(f"warning: {topic}: no definition file for {type_name} ({exc}); "
                     "recording it with an empty schema")
            schema = SchemaText(type_name, "", "")  # MCAP: empty encoding = no schema
        offers = [from_profile(i.qos_profile) for i in infos]
        local_hash = type_hash_or_empty(type_name)
        graph_hash = str(getattr(infos[0], "topic_type_hash", "") or "")
        if graph_hash.startswith("RIHS01_") and local_hash and graph_hash != local_hash:
            self.log(f"warning: {topic}: the publisher's type hash {graph_hash} differs from the "
                     f"installed {type_name} ({local_hash}); recording the installed definition")
        type_hash = local_hash or (graph_hash if graph_hash.startswith("RIHS01_") else "")
        channel_id = self.writer.add_channel(topic, type_name, offered_qos_profiles=to_yaml(offers),
                                             type_hash=type_hash, schema=schema)
        self.topic_of[channel_id] = topic
        self.last_seq[channel_id] = 0
        request = to_rclpy_profile(request_for_offers(offers, self.queue_depth))
        callback, record = self._make_callback(channel_id)
        created_ns = time.time_ns()  # no message of the new subscription was received before
        sub = self.node.create_subscription(msg_class, topic, callback, request, raw=True)
        self._takers.append((sub, msg_class, record))
        self._horizons.append(created_ns)
        self.writer.horizon_ns = min(self._horizons)
        self.subscriptions[topic] = sub
        self.types[topic] = type_name
        self.log(f"{self.ACTION} {topic} [{type_name}], {len(infos)} publisher(s), "
                 f"{offers[0].reliability}/{offers[0].durability}")

    def _make_callback(self, channel_id: int):
        """``(callback, record)`` for one channel: the subscription callback, for the messages the executor
        delivers, and ``record``, which writes one message, for those :meth:`take_all` takes."""
        write = self.writer.write
        now_ns = time.time_ns
        last_seq = self.last_seq

        def record(data, info) -> None:
            recv = info.get("received_timestamp") or now_ns()
            src = info.get("source_timestamp") or recv
            seq = info.get("publication_sequence_number") or 0
            write(channel_id, data, recv, src, seq)
            if seq > last_seq[channel_id]:
                last_seq[channel_id] = seq
            return recv

        def on_message(data, info) -> None:  # two parameters: rclpy passes the message info
            self.callbacks += 1
            if self.failure is not None:
                return
            try:
                record(data, info)
            except RecordingError as exc:
                self.failure = exc

        return on_message, record

    def take_all(self) -> int:
        """Take and write what every subscription has queued (up to ``BATCH`` each); returns the count.

        What the executor does for a ready subscription (``take_message`` on its handle), without the
        executor's wait set, which costs far more than the message.

        After each subscription it tells the writer the log-time horizon (``writer.horizon_ns``): the
        oldest receive time a message not yet taken can have, over all subscriptions.  A subscription
        taken until its queue was empty gets no message received before that turn began; one that
        still has messages queued gets none older than the last taken (a queue holds its messages in
        the order they were received).  So a flush holds back what a lagging queue may still precede."""
        if self.failure is not None:
            return 0
        n = 0
        horizons, writer, time_ns = self._horizons, self.writer, time.time_ns
        try:
            for i, (sub, msg_class, record) in enumerate(self._takers):
                handle = sub.handle
                began = time_ns()
                last = None
                with handle:
                    for _ in range(self.BATCH):
                        taken = handle.take_message(msg_class, True)
                        if taken is None:
                            last = began
                            break
                        n += 1
                        last = record(taken[0], taken[1])
                if last is not None and last > horizons[i]:
                    horizons[i] = last
                    writer.horizon_ns = min(horizons)
        except RecordingError as exc:
            self.failure = exc
        self.callbacks += n
        return n

    def serve(self, executor, now: float) -> None:
        """One turn of a recording loop at monotonic time ``now``: the executor when due (every
        ``SPIN_PERIOD_S``, for the node's services), then :meth:`take_all`, then a sleep of
        ``POLL_PERIOD_S`` if nothing was queued."""
        if now >= self._next_spin:
            executor.spin_once(timeout_sec=0.0)
            self._next_spin = now + SPIN_PERIOD_S
        if self.take_all() == 0:
            time.sleep(POLL_PERIOD_S)

    def progress(self):
        """What this recorder has taken, as :class:`gear_sim.loop.progress.Progress`."""
        from gear_sim.loop.progress import Progress

        ids = list(self.topic_of)
        return Progress(tuple(self.topic_of[c] for c in ids), tuple(self.last_seq[c] for c in ids))

    def flush_if_due(self) -> None:
        if self.failure is None:
            try:
                self.writer.flush_if_due()
            except RecordingError as exc:
                self.failure = exc


class RecorderNode(Node):
    """The ``gear_record`` node, run by :func:`gear_sim.ros.runtime.run_node`: it wires a
    :class:`Recorder` to rclpy; :meth:`run` is the recording loop, :meth:`finish` closes the file."""

    # rclpy.experimental.EventsExecutor fails on raw subscriptions with message info
    # ("SystemError: null argument to internal routine", rclpy 7.1.6 and 9.1.2)
    executor_kind = "single"

    def __init__(self, args: argparse.Namespace, writer: McapSessionWriter, topics: Sequence[str],
                 stop: StopFlag, context, log=print) -> None:
        super().__init__(NODE_NAME, context=context)
        self.args, self.writer, self.stop, self.log = args, writer, stop, log
        self.recorder = Recorder(self, writer, topics, args.queue_depth, log=log)
        self.exit_status = 0
        self.t_start = time.monotonic()
        self.executor = None
        # lockstep flow control: what has been taken, for a plant that waits for the recorder
        self._pub_progress = self.create_publisher(Float64MultiArray, C.RECORDER_PROGRESS.name,
                                                   qos_profile(C.RECORDER_PROGRESS))
        self._msg_progress = labelled_array("", 0)
        self._sent_progress = None
        self._next_progress = 0.0

    def publish_progress(self, now: float) -> None:
        """Publish the recorder's progress if it changed, at most every PROGRESS_PERIOD_S."""
        if now < self._next_progress:
            return
        progress = self.recorder.progress()
        if progress == self._sent_progress:
            return
        msg = self._msg_progress
        if self._sent_progress is None or progress.topics != self._sent_progress.topics:
            msg.layout.dim[0].label = progress.label
            msg.layout.dim[0].size = msg.layout.dim[0].stride = len(progress.topics)
        msg.data = array.array("d", progress.taken)
        self._pub_progress.publish(msg)
        self._sent_progress = progress
        self._next_progress = now + PROGRESS_PERIOD_S

    def start(self, executor) -> None:
        self.executor = executor
        self.log(f"gear-record: writing {self.writer.part_path} (renamed to {Path(self.writer.path).name} when "
                 f"stopped); waiting for {len(self.recorder.wanted)} topics: {' '.join(self.recorder.wanted)}")

    def run(self) -> None:
        """Discover, take and write messages until stopped, the duration is over or writing fails."""
        args, recorder, writer = self.args, self.recorder, self.writer
        next_discovery = self.t_start
        next_status = self.t_start + args.status_interval
        last_count = 0
        while not self.stop.is_set() and recorder.failure is None:
            now = time.monotonic()
            if args.duration is not None and now - self.t_start >= args.duration:
                break
            if now >= next_discovery and recorder.pending_topics:
                recorder.discover()
                next_discovery = now + 0.1
            recorder.serve(self.executor, now)
            self.publish_progress(time.monotonic())
            recorder.flush_if_due()
            if now >= next_status:
                n = writer.stats.message_count
                self.log(f"gear-record: {n} messages ({(n - last_count) / args.status_interval:.0f}/s), "
                         f"{len(recorder.subscriptions)}/{len(recorder.wanted)} topics")
                last_count = n
                next_status = now + args.status_interval
        if recorder.failure is None:
            self._drain()
        self.stop.set(self.stop.reason or "done")

    def _drain(self) -> None:
        """Take what is still queued: spin until nothing arrived for 0.2 s (at most 2 s)."""
        t_drain = quiet_since = time.monotonic()
        seen = self.recorder.callbacks
        while time.monotonic() - quiet_since < 0.2 and time.monotonic() - t_drain < 2.0:
            self.recorder.serve(self.executor, time.monotonic())
            if self.recorder.callbacks != seen:
                seen = self.recorder.callbacks
                quiet_since = time.monotonic()

    def finish(self, reason: str) -> None:
        """Close the file (or leave the .part with a hint if writing failed) and print the summary."""
        recorder, writer = self.recorder, self.writer
        for sub in list(recorder.subscriptions.values()):
            self.destroy_subscription(sub)
        if recorder.failure is not None:
            part = writer.abort()
            print(f"gear-record: error: {recorder.failure}", file=sys.stderr)
            print(f"gear-record: recording stopped after {writer.stats.message_count} messages; "
                  f"the partial file {part} was NOT finished; "
                  f"'gear-sim recover {part}' makes a valid file of what reached the disk", file=sys.stderr)
            self.exit_status = 1
            return
        try:
            final = writer.close()
        except RecordingError as exc:
            print(f"gear-record: error: {exc}", file=sys.stderr)
            print(f"gear-record: the partial file {writer.part_path} was NOT finished", file=sys.stderr)
            self.exit_status = 1
        else:
            _print_summary(recorder, writer, final, time.monotonic() - self.t_start)


def _print_summary(recorder: Recorder, writer: McapSessionWriter, final: Path, elapsed_s: float) -> None:
    st = writer.stats
    n_topics = sum(1 for c in st.per_topic.values() if c > 0)
    print(f"gear-record: recorded {st.message_count} messages on {n_topics} topics "
          f"in {elapsed_s:.2f} s -> {final}", flush=True)
    width = max((len(t) for t in recorder.wanted), default=10)
    for topic in recorder.wanted:
        if topic in recorder.subscriptions:
            print(f"  {topic:<{width}}  {st.per_topic.get(topic, 0):>9}  [{recorder.types[topic]}]")
    missing = recorder.pending_topics
    if missing:
        print(f"gear-record: never published (not in the file): {' '.join(missing)}", flush=True)
    if st.late_messages:
        print(f"gear-record: {st.late_messages} messages arrived after newer ones were on disk "
              f"(up to {st.max_lateness_ns / 1e6:.1f} ms older): file order goes back in time there",
              flush=True)
    if writer.bag_metadata_path is not None:
        print(f"gear-record: {writer.bag_metadata_path} written: {final.parent} is a rosbag2 bag", flush=True)
    for note in writer.notes:
        print(f"gear-record: warning: {note}", flush=True)
    sys.stdout.flush()
