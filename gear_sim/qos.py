"""QoS profiles in rosbag2's ``offered_qos_profiles`` format (no ROS imports).

rosbag2 (``rosbag2_storage/qos.cpp``, metadata version 9, Jazzy and later)
stores, per topic, the QoS offered by every publisher it found, as a YAML
sequence dumped by yaml-cpp, with string enums and this key order::

    - history: unknown
      depth: 0
      reliability: reliable
      durability: volatile
      deadline:
        sec: 9223372036
        nsec: 854775807
      lifespan:
        sec: 9223372036
        nsec: 854775807
      liveliness: automatic
      liveliness_lease_duration:
        sec: 9223372036
        nsec: 854775807
      avoid_ros_namespace_conventions: false

(no trailing newline; an empty list is ``[]``).  Remote endpoints report
history ``unknown`` and depth 0, since DDS does not propagate them.  Older
bags (version <= 8) have integer enums; :func:`parse_offered_qos` reads both.
"""
from __future__ import annotations

from dataclasses import dataclass, replace
from typing import Any, Iterable, Mapping

import yaml

#: rmw enum values (rmw/types.h) -> rosbag2's strings (rmw_qos_*_to_str, "unknown" for UNKNOWN)
HISTORY = {0: "system_default", 1: "keep_last", 2: "keep_all", 3: "unknown"}
RELIABILITY = {0: "system_default", 1: "reliable", 2: "best_effort", 3: "unknown", 4: "best_available"}
DURABILITY = {0: "system_default", 1: "transient_local", 2: "volatile", 3: "unknown", 4: "best_available"}
LIVELINESS = {0: "system_default", 1: "automatic", 3: "manual_by_topic", 4: "unknown", 5: "best_available"}

#: RMW_DURATION_INFINITE (INT64_MAX ns) as rmw_time_t
INFINITE_NS = 2**63 - 1
#: the "infinite" values that Foxy-era middlewares reported, which rosbag2 maps to infinite
_FOXY_INFINITES = {(0x7FFFFFFFFFFFFFFF // 10**9, 0x7FFFFFFFFFFFFFFF % 10**9),
                   (0x7FFFFFFF, 0xFFFFFFFF), (0x7FFFFFFF, 0x7FFFFFFF)}

#: rosbag2's key order
KEYS = ("history", "depth", "reliability", "durability", "deadline", "lifespan",
        "liveliness", "liveliness_lease_duration", "avoid_ros_namespace_conventions")

#: rmw_qos_profile_default.depth: the history depth rosbag2's default profile keeps
DEFAULT_DEPTH = 10


@dataclass(frozen=True)
class QosRecord:
    """One QoS profile as rosbag2 records it.

    Durations are nanoseconds (``INFINITE_NS`` for infinite, 0 for unspecified);
    policies are rosbag2's strings (``reliable``, ``volatile``, ...).
    """

    history: str = "keep_last"
    depth: int = DEFAULT_DEPTH
    reliability: str = "reliable"
    durability: str = "volatile"
    deadline_ns: int = 0
    lifespan_ns: int = 0
    liveliness: str = "system_default"
    liveliness_lease_duration_ns: int = 0
    avoid_ros_namespace_conventions: bool = False

    def effectively_same(self, other: "QosRecord") -> bool:
        """Equal in the policies that affect compatibility (rosbag2: all but history, depth, lifespan)."""
        return (self.reliability == other.reliability and self.durability == other.durability
                and self.deadline_ns == other.deadline_ns and self.liveliness == other.liveliness
                and self.liveliness_lease_duration_ns == other.liveliness_lease_duration_ns)


def _enum_to_str(value: Any, table: Mapping[int, str], policy: str) -> str:
    if isinstance(value, str):
        s = value.lower()
        if s not in table.values():
            raise ValueError(f"unknown {policy} policy {value!r}; expected one of {sorted(table.values())}")
        return s
    v = int(getattr(value, "value", value))
    if v not in table:
        raise ValueError(f"unknown {policy} policy value {v}; expected one of {sorted(table)}")
    return table[v]


def _duration_ns(value: Any) -> int:
    """Nanoseconds of an rclpy Duration, a ``{sec, nsec}`` mapping or an int."""
    if hasattr(value, "nanoseconds"):
        return int(value.nanoseconds)
    if isinstance(value, Mapping):
        sec, nsec = int(value["sec"]), int(value["nsec"])
        if (sec, nsec) in _FOXY_INFINITES:
            return INFINITE_NS
        return min(sec * 10**9 + nsec, INFINITE_NS)
    return int(value)


def from_profile(profile: Any) -> QosRecord:
    """A :class:`QosRecord` from an rclpy ``QoSProfile`` (or any object with its attributes).

    Enum attributes may be rclpy enums, ints or rosbag2 strings; durations rclpy
    ``Duration`` objects, ``{sec, nsec}`` mappings or nanoseconds.
    """
    return QosRecord(
        history=_enum_to_str(profile.history, HISTORY, "history"),
        depth=int(profile.depth),
        reliability=_enum_to_str(profile.reliability, RELIABILITY, "reliability"),
        durability=_enum_to_str(profile.durability, DURABILITY, "durability"),
        deadline_ns=_duration_ns(profile.deadline),
        lifespan_ns=_duration_ns(profile.lifespan),
        liveliness=_enum_to_str(profile.liveliness, LIVELINESS, "liveliness"),
        liveliness_lease_duration_ns=_duration_ns(profile.liveliness_lease_duration),
        avoid_ros_namespace_conventions=bool(profile.avoid_ros_namespace_conventions),
    )


def _time_lines(key: str, ns: int, indent: str) -> list[str]:
    return [f"{indent}{key}:", f"{indent}  sec: {ns // 10**9}", f"{indent}  nsec: {ns % 10**9}"]


def to_yaml(profiles: Iterable[QosRecord]) -> str:
    """The ``offered_qos_profiles`` string exactly as rosbag2 (yaml-cpp ``YAML::Dump``) writes it."""
    blocks = []
    for p in profiles:
        lines = [
            f"- history: {p.history}",
            f"  depth: {p.depth}",
            f"  reliability: {p.reliability}",
            f"  durability: {p.durability}",
            *_time_lines("deadline", p.deadline_ns, "  "),
            *_time_lines("lifespan", p.lifespan_ns, "  "),
            f"  liveliness: {p.liveliness}",
            *_time_lines("liveliness_lease_duration", p.liveliness_lease_duration_ns, "  "),
            f"  avoid_ros_namespace_conventions: {'true' if p.avoid_ros_namespace_conventions else 'false'}",
        ]
        blocks.append("\n".join(lines))
    return "\n".join(blocks) if blocks else "[]"


def parse_offered_qos(text: str) -> list[QosRecord]:
    """Read an ``offered_qos_profiles`` string (version 9 strings or version <= 8 integers).

    Raises
    ------
    ValueError
        If the text is not a YAML sequence of complete profiles.
    """
    if not text or not text.strip():
        return []
    doc = yaml.safe_load(text)
    if doc is None:
        return []
    if not isinstance(doc, list):
        raise ValueError(f"offered_qos_profiles must be a YAML sequence, got {type(doc).__name__}")
    out = []
    for i, item in enumerate(doc):
        if not isinstance(item, Mapping):
            raise ValueError(f"offered_qos_profiles[{i}] is not a mapping")
        missing = [k for k in KEYS if k not in item]
        if missing:
            raise ValueError(f"offered_qos_profiles[{i}] lacks {', '.join(missing)}")
        out.append(QosRecord(
            history=_enum_to_str(item["history"], HISTORY, "history"),
            depth=int(item["depth"]),
            reliability=_enum_to_str(item["reliability"], RELIABILITY, "reliability"),
            durability=_enum_to_str(item["durability"], DURABILITY, "durability"),
            deadline_ns=_duration_ns(item["deadline"]),
            lifespan_ns=_duration_ns(item["lifespan"]),
            liveliness=_enum_to_str(item["liveliness"], LIVELINESS, "liveliness"),
            liveliness_lease_duration_ns=_duration_ns(item["liveliness_lease_duration"]),
            avoid_ros_namespace_conventions=bool(item["avoid_ros_namespace_conventions"]),
        ))
    return out


def request_for_offers(offers: Iterable[QosRecord], depth: int) -> QosRecord:
    """The subscription QoS rosbag2 requests for a set of offers (``adapt_request_to_offers``).

    Reliable only if every publisher offers reliable, transient-local only if
    every publisher offers it; the rest default.  ``depth`` is the history
    depth of the subscription's queue (KEEP_LAST).
    """
    offers = list(offers)
    reliable = bool(offers) and all(o.reliability == "reliable" for o in offers)
    transient = bool(offers) and all(o.durability == "transient_local" for o in offers)
    if not offers:
        reliable = True
    return QosRecord(history="keep_last", depth=int(depth),
                     reliability="reliable" if reliable else "best_effort",
                     durability="transient_local" if transient else "volatile")


def offer_for_replay(recorded: Iterable[QosRecord]) -> QosRecord:
    """The publisher QoS rosbag2 offers when playing a topic back (``adapt_offer_to_recorded_offers``).

    If every recorded offer is effectively the same, that profile with rosbag2's
    default history (keep last 10); otherwise (or with no offers) rosbag2's default
    profile (reliable, volatile, keep last 10).
    """
    recorded = list(recorded)
    if recorded and all(recorded[0].effectively_same(o) for o in recorded[1:]):
        return replace(recorded[0], history="keep_last", depth=DEFAULT_DEPTH)
    return QosRecord()


def to_rclpy_profile(record: QosRecord):
    """An rclpy ``QoSProfile`` for a :class:`QosRecord` (imports rclpy; for nodes only).

    ``unknown`` policies become ``system_default``; history other than keep-last /
    keep-all becomes keep-last of the record's depth (at least 1).
    """
    from rclpy.duration import Duration
    from rclpy.qos import (DurabilityPolicy, HistoryPolicy, LivelinessPolicy, QoSProfile,
                           ReliabilityPolicy)

    def inv(table: Mapping[int, str], s: str) -> int:
        # an endpoint cannot be created with an "unknown" policy: use the system default
        return 0 if s == "unknown" else {v: k for k, v in table.items()}[s]

    history = inv(HISTORY, record.history)
    if history not in (1, 2):  # keep_last / keep_all are the only ones a publisher can use
        history = 1
    kwargs = dict(
        history=HistoryPolicy(history),
        depth=max(int(record.depth), 1),
        reliability=ReliabilityPolicy(inv(RELIABILITY, record.reliability)),
        durability=DurabilityPolicy(inv(DURABILITY, record.durability)),
        liveliness=LivelinessPolicy(inv(LIVELINESS, record.liveliness)),
        avoid_ros_namespace_conventions=record.avoid_ros_namespace_conventions,
    )
    for key, ns in (("deadline", record.deadline_ns), ("lifespan", record.lifespan_ns),
                    ("liveliness_lease_duration", record.liveliness_lease_duration_ns)):
        if 0 < ns < INFINITE_NS:
            kwargs[key] = Duration(nanoseconds=ns)
    return QoSProfile(**kwargs)
