"""``gear-sim live``: the loop's topics, live in Foxglove, over the Foxglove WebSocket protocol (no C++ bridge).

A thin rclpy node subscribes to the loop's topics as serialized messages (as the recorder does: the same
discovery, QoS and batching, :class:`gear_sim.transport.recorder.Recorder`) and logs each message's CDR bytes
unchanged to a Foxglove channel of the same topic name, with its ``ros2msg`` schema (the definition text
an MCAP recording carries): Foxglove decodes and plots them as it does a recorded ``session.mcap``, so
one layout (``share/gear_sim/foxglove/gear_loop.json``) serves both.  The server is the official
``foxglove-sdk`` (``foxglove.start_server``), bound to 127.0.0.1 only.  Each message's log time is its
receive time (the recording's log time too).

Open it in Foxglove: *Open connection* -> *Foxglove WebSocket* -> ``ws://127.0.0.1:PORT``.
SIGINT / SIGTERM: stop the server, exit 0.
"""
from __future__ import annotations

import time
from typing import Any, Optional, Sequence

import foxglove
from rclpy.node import Node

from gear_sim import contract as C
from gear_sim.transport.recorder import Recorder
from gear_sim.storage.interfaces import InterfaceNotFoundError
from gear_sim.storage.schemas import SchemaText, build_schema
from gear_sim.storage.typehash import type_hash_or_empty
from gear_sim.ros.parameters import StartupError
from gear_sim.ros.runtime import StopFlag, run_node

PROG = "gear-sim live"
#: the only interface the server binds to
HOST = "127.0.0.1"
#: Foxglove's default port
DEFAULT_PORT = 8765
#: wall seconds between looks for publishers of topics not yet subscribed
DISCOVERY_PERIOD_S = 0.1


class FoxgloveSink:
    """What :class:`~gear_sim.transport.recorder.Recorder` writes to, as a Foxglove channel per topic.

    The writer's interface of :class:`gear_sim.storage.writer.McapSessionWriter` that the recorder
    uses: :meth:`add_channel`, :meth:`write`, :meth:`flush_if_due`.
    """

    def __init__(self) -> None:
        self.channels: dict[int, Any] = {}
        self.messages = 0
        self._prepared: dict[tuple[str, str], int] = {}

    def prepare(self, topic: str, type_name: str) -> None:
        """Create the channel of a topic whose type is known before its publisher is seen (the loop's).

        Made before the server starts, the channel is in the first advertisement every client gets, and
        a client never connects while it is being created; :meth:`add_channel` of the same topic and
        type returns it.
        """
        try:
            schema = build_schema(type_name)
        except InterfaceNotFoundError:
            return  # made when the topic is seen, with what the recorder finds then
        cid = self.add_channel(topic, type_name, type_hash=type_hash_or_empty(type_name), schema=schema)
        self._prepared[(topic, type_name)] = cid

    def add_channel(self, topic: str, type_name: str, offered_qos_profiles: str = "", type_hash: str = "",
                    schema: Optional[SchemaText] = None) -> int:
        """A Foxglove channel ``topic`` with the ``ros2msg`` schema of ``type_name`` and CDR messages; its id."""
        prepared = self._prepared.get((topic, type_name))
        if prepared is not None:
            return prepared
        fschema = None
        if schema is not None and schema.encoding:
            fschema = foxglove.Schema(name=type_name, encoding=schema.encoding, data=schema.text.encode())
        channel = foxglove.Channel(topic, schema=fschema, message_encoding="cdr",
                                   metadata={"ros_type": type_name, "type_hash": type_hash})
        self.channels[channel.id()] = channel
        return channel.id()

    def write(self, channel_id: int, data: bytes, log_time_ns: int, publish_time_ns: int, sequence: int) -> None:
        """Log one serialized message (its CDR bytes) at its receive time."""
        self.channels[channel_id].log(bytes(data), log_time=int(log_time_ns))
        self.messages += 1

    def flush_if_due(self) -> None:
        """Nothing to flush: the server sends at once."""

    def close(self) -> None:
        for ch in self.channels.values():
            ch.close()


class _Forwarder(Recorder):
    ACTION = "serving"


class LiveNode(Node):
    """The ``gear_live`` node: subscriptions to a :class:`FoxgloveSink`, the server's life; see the module."""

    # raw subscriptions with message info fail under rclpy's EventsExecutor (see RecorderNode)
    executor_kind = "single"

    def __init__(self, port: int, topics: Sequence[str], queue_depth: int, stop: StopFlag, context: Any,
                 status_interval: float = 5.0, log=print) -> None:
        super().__init__("gear_live", context=context)
        self.stop, self.log, self.status_interval = stop, log, status_interval
        self.exit_status = 0
        self.sink = FoxgloveSink()
        self.forwarder = _Forwarder(self, self.sink, topics, queue_depth, log=log)
        contract = {self.resolve_topic_name(t.name): t.type for t in C.TOPICS}
        for topic in self.forwarder.wanted:
            if topic in contract:
                self.sink.prepare(topic, contract[topic])
        try:
            self.server = foxglove.start_server(name="gear_loop", host=HOST, port=port)
        except Exception as exc:  # the port is taken, or not ours to bind
            raise StartupError(f"--port {port}: cannot serve on {HOST}:{port} ({exc}); "
                               f"choose another port, or --port 0 for a free one") from None
        self.port = self.server.port
        self.executor = None

    def start(self, executor) -> None:
        self.executor = executor
        self.log(f"{PROG}: serving ws://{HOST}:{self.port} (Foxglove: Open connection -> Foxglove WebSocket); "
                 f"waiting for {len(self.forwarder.wanted)} topics: {' '.join(self.forwarder.wanted)}")

    def run(self) -> None:
        fw = self.forwarder
        next_discovery = time.monotonic()
        next_status = next_discovery + self.status_interval
        while not self.stop.is_set():
            now = time.monotonic()
            if now >= next_discovery and fw.pending_topics:
                fw.discover()
                next_discovery = now + DISCOVERY_PERIOD_S
            fw.serve(self.executor, now)
            if now >= next_status:
                self.log(f"{PROG}: {self.sink.messages} messages, {len(fw.subscriptions)}/{len(fw.wanted)} topics")
                next_status = now + self.status_interval

    def finish(self, reason: str) -> None:
        for sub in list(self.forwarder.subscriptions.values()):
            self.destroy_subscription(sub)
        self.sink.close()
        self.server.stop()
        self.log(f"{PROG}: stopped ({reason}) after {self.sink.messages} messages")


def serve(port: int = DEFAULT_PORT, topics: Sequence[str] = (), queue_depth: int = 1000,
          ros_args: Sequence[str] = (), status_interval: float = 5.0) -> int:
    """Serve ``topics`` (default: the loop's, :data:`gear_sim.contract.TOPIC_NAMES`) on
    ``ws://127.0.0.1:port`` (0: a free port, printed) until SIGINT / SIGTERM; the exit status."""
    wanted = list(topics) or list(C.TOPIC_NAMES)

    def log(line: str) -> None:
        print(line, flush=True)

    def build(_args, stop, context):
        return LiveNode(port, wanted, queue_depth, stop, context, status_interval=status_interval, log=log)

    return run_node(PROG, build, list(ros_args), init_error_status=2)
