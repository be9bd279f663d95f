"""rclpy objects for the topic contract (:mod:`gear_sim.contract`): QoS profiles, labelled arrays, times,
and the loop's messages pre-serialized (:class:`Packed`: CDR bytes that a publisher sends as they are).
"""
from __future__ import annotations

import array
import math
import struct
from dataclasses import replace
from typing import Any, Callable, Iterator, Optional

from builtin_interfaces.msg import Time
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from std_msgs.msg import Float64, Float64MultiArray, MultiArrayDimension

from gear_sim import contract as C
from gear_sim.contract import Topic
from gear_sim.ros.diagnostics import LoopDiagnostics, Status
from gear_sim.qos import QosRecord, to_rclpy_profile


def qos_profile(what: Topic | QosRecord) -> Any:
    """The rclpy ``QoSProfile`` of a contract topic (or of a :class:`QosRecord`)."""
    return to_rclpy_profile(what.qos if isinstance(what, Topic) else what)


def publisher_qos(topic: Topic) -> Any:
    """A node's publisher of a contract topic: its profile with a writer history of at least
    :data:`gear_sim.contract.PUBLISHER_HISTORY_DEPTH` (what a reliable writer keeps for a reader
    that is behind; the readers' queues keep the contract's depth)."""
    return to_rclpy_profile(replace(topic.qos, depth=max(topic.qos.depth, C.PUBLISHER_HISTORY_DEPTH)))


def wait_for_acks(publishers: "list[Any] | tuple[Any, ...]", timeout_s: float = 1.0) -> None:
    """Before a node leaves: give reliable subscribers (a recorder) up to ``timeout_s`` wall s per
    publisher to acknowledge what was sent (a writer that is gone cannot re-send; ``None`` entries
    are skipped; a middleware without ``wait_for_all_acked`` is not waited for)."""
    from rclpy.duration import Duration

    for pub in (p for p in publishers if p is not None):
        try:
            pub.wait_for_all_acked(Duration(nanoseconds=int(timeout_s * 1e9)))
        except Exception:  # not every middleware supports it; the exit still goes on
            pass


def measurement_qos(depth: int) -> Any:
    """The controller's subscription of the displacement: the contract's profile with this KEEP_LAST
    depth, or KEEP_ALL for 0 (RELIABLE then holds every measurement until the executor takes it)."""
    if depth == 0:
        return to_rclpy_profile(replace(C.DISPLACEMENT.qos, history="keep_all"))
    return to_rclpy_profile(replace(C.DISPLACEMENT.qos, depth=int(depth)))


def labelled_array(label: str, n: int) -> Float64MultiArray:
    """An empty Float64MultiArray with one labelled dimension (comma-separated field names)."""
    msg = Float64MultiArray()
    msg.layout.dim = [MultiArrayDimension(label=label, size=n, stride=n)]
    msg.layout.data_offset = 0
    return msg


def time_parts(t: float) -> tuple[int, int]:
    """(sec, nanosec) of a (non-negative) simulation time in seconds, as builtin_interfaces/Time holds it."""
    sec = math.floor(t)
    nsec = int(round((t - sec) * 1e9))
    if nsec >= 1_000_000_000:
        sec += 1
        nsec -= 1_000_000_000
    return int(sec), nsec


def time_msg(t: float) -> Time:
    """builtin_interfaces/Time for a (non-negative) simulation time in seconds."""
    sec, nsec = time_parts(t)
    return Time(sec=sec, nanosec=nsec)


class Packed:
    """One message type with fixed-size contents, pre-serialized: ``packed(*values)`` is the CDR bytes
    rclpy would serialize for the message, which ``Publisher.publish`` sends as they are.

    Building a message object and letting rclpy convert it costs more than the sample's arithmetic;
    the bytes are the template message's, serialized once by rclpy, with the values (its last fields,
    ``fmt`` in :mod:`struct` notation without the byte order) packed in place.  The byte order is the
    template's (its CDR encapsulation header).

    Parameters
    ----------
    template : a message of the type, whose serialization ends with the values.
    fmt : the values' struct format, e.g. ``"d"`` (a float64), ``"5d"``, ``"iI"`` (a Time).
    """

    def __init__(self, template: Any, fmt: str) -> None:
        from rclpy.serialization import serialize_message

        raw = serialize_message(template)
        order = "<" if raw[1] & 1 else ">"  # encapsulation 0x0001: CDR little-endian
        self._pack = struct.Struct(order + fmt).pack
        size = struct.calcsize(order + fmt)
        self.prefix = bytes(raw[:len(raw) - size])
        self.msg_type = type(template)

    def __call__(self, *values: Any) -> bytes:
        return self.prefix + self._pack(*values)


def packed_array(label: str, n: int) -> Packed:
    """:class:`Packed` ``Float64MultiArray`` of ``n`` values with one labelled dimension (:func:`labelled_array`)."""
    msg = labelled_array(label, n)
    msg.data = array.array("d", [0.0] * n)
    return Packed(msg, f"{n}d")


def packed_rows(label: str, width: int, rows: int) -> Packed:
    """:class:`Packed` ``Float64MultiArray`` of ``rows`` rows of ``width`` labelled values: one row as
    :func:`packed_array`; more with two dimensions, ``samples`` (``rows``) over ``label`` (``width``)."""
    if rows == 1:
        return packed_array(label, width)
    msg = Float64MultiArray()
    msg.layout.dim = [MultiArrayDimension(label="samples", size=rows, stride=rows * width),
                      MultiArrayDimension(label=label, size=width, stride=width)]
    msg.layout.data_offset = 0
    msg.data = array.array("d", [0.0] * (rows * width))
    return Packed(msg, f"{rows * width}d")


def packed_float64() -> Packed:
    """:class:`Packed` ``std_msgs/Float64``."""
    return Packed(Float64(), "d")


def packed_clock() -> Callable[[float], bytes]:
    """``rosgraph_msgs/Clock`` of a simulation time in seconds, pre-serialized (:func:`time_parts`)."""
    from rosgraph_msgs.msg import Clock as ClockMsg

    pack = Packed(ClockMsg(), "iI")
    return lambda t: pack(*time_parts(t))


def diagnostic_array(statuses: "list[Status] | tuple[Status, ...]", stamp: Any) -> DiagnosticArray:
    """``diagnostic_msgs/DiagnosticArray`` of :class:`gear_sim.ros.diagnostics.Status` objects, stamped ``stamp``
    (a ``builtin_interfaces/Time``)."""
    msg = DiagnosticArray()
    msg.header.stamp = stamp
    msg.status = [DiagnosticStatus(level=bytes([s.level]), name=s.name, message=s.message, hardware_id=s.hardware_id,
                                   values=[KeyValue(key=k, value=v) for k, v in s.values]) for s in statuses]
    return msg


class MatchedReaders:
    """How many readers a publisher has matched, kept by its matched event instead of asked every sample.

    A volatile topic's message reaches only the readers matched when it is written, so the nodes write
    /clock and the state rows only while one is.  Asking the middleware
    (``get_subscription_count``) costs about 2.4 µs a call; the matched event costs nothing per sample.
    :meth:`refresh` asks at once (a loop's start, after its start-up gates counted the readers, when the
    event may still wait in the executor).

    Use: ``readers = MatchedReaders()``, ``pub = readers.attach(node.create_publisher(...,
    event_callbacks=readers.callbacks()))``; then ``readers.count``.
    """

    def __init__(self) -> None:
        self.count = 0
        self._publisher: Any = None

    def callbacks(self) -> Any:
        """The publisher's event callbacks: its matched event refreshes the count."""
        from rclpy.event_handler import PublisherEventCallbacks

        return PublisherEventCallbacks(matched=lambda info: self.refresh())

    def attach(self, publisher: Any) -> Any:
        """Count ``publisher``'s readers (created with :meth:`callbacks`); returns it."""
        self._publisher = publisher
        self.refresh()
        return publisher

    def refresh(self) -> None:
        """Ask the middleware now."""
        if self._publisher is not None:
            self.count = self._publisher.get_subscription_count()


def warm_up_messages() -> None:
    """Serialise one message of each type the nodes publish, now, at start-up.

    The first serialisation of a type loads its type support (about 40 ms for
    ``DiagnosticArray`` with its nested types on an idle machine, far more under load):
    done at the first diagnostics period, that stalled a real-time controller long
    enough to lose a hundred measurements.
    """
    from rclpy.serialization import serialize_message
    from rosgraph_msgs.msg import Clock as ClockMsg

    status = DiagnosticStatus(level=bytes([0]), name="warm-up", values=[KeyValue(key="k", value="v")])
    for msg in (DiagnosticArray(status=[status]), labelled_array("a,b", 2), ClockMsg(), Float64()):
        serialize_message(msg)



class LoopDiagnosticsPublisher:
    """A loop node's statistics: the labelled row on its own diagnostics topic and its status on ``/diagnostics``.

    Parameters
    ----------
    node : the rclpy node that publishes.
    topic : its diagnostics topic (``gear/plant/diagnostics``, ``gear/controller/diagnostics``).
    labels : the row's field names, in order (``PlantLoopStats.LABELS``, ``ControllerLoopStats.LABELS``).
    role : ``plant`` or ``controller`` (the rules of :class:`gear_sim.ros.diagnostics.LoopDiagnostics`).
    """

    def __init__(self, node: Any, topic: Topic, labels: "tuple[str, ...]", role: str) -> None:
        self._node = node
        self.row = node.create_publisher(Float64MultiArray, topic.name, qos_profile(topic))
        self.status = node.create_publisher(DiagnosticArray, C.DIAGNOSTICS.name, qos_profile(C.DIAGNOSTICS))
        self._judge = LoopDiagnostics(role, node.get_fully_qualified_name())
        self._msg = labelled_array(",".join(labels), len(labels))

    def steps(self, stats: Any, lifecycle_state: Callable[[], str]) -> Iterator[None]:
        """Publish both for ``stats.fields()``, in steps of at most about 0.25 ms each (each histogram
        binned, the fields, the row, the status built, the status published), for a loop to run one per
        sample where it has time (:class:`gear_sim.loop.schedule.SlackPublisher`).  A failure (a context
        shutting down) is ignored: diagnostics never stop a loop."""
        for histogram in stats.histograms:
            histogram.fold()
            yield
        fields = stats.fields()
        yield
        self._publish_row(fields)
        yield
        status = self._status(fields, lifecycle_state())
        yield
        self._send_status(status)

    def _publish_row(self, fields: "dict[str, float]") -> None:
        self._msg.data = array.array("d", fields.values())
        try:
            self.row.publish(self._msg)
        except Exception:
            pass

    def _status(self, fields: "dict[str, float]", lifecycle_state: str) -> Optional[DiagnosticArray]:
        try:
            return diagnostic_array([self._judge.update(fields, lifecycle_state)],
                                    self._node.get_clock().now().to_msg())
        except Exception:
            return None

    def _send_status(self, status: Optional[DiagnosticArray]) -> None:
        if status is None:
            return
        try:
            self.status.publish(status)
        except Exception:
            pass
