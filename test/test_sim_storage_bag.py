"""gear_sim.storage.bag: metadata.yaml has the key structure rosbag2 itself writes, taken from rosbag2's source.

The structure below is transcribed from rosbag2 (github.com/ros2/rosbag2, the Jazzy / Kilted line, metadata
version 9), not from another reader or writer:

- ``rosbag2_storage/include/rosbag2_storage/yaml.hpp``: ``convert<BagMetadata>::encode`` (the top-level keys
  and their order), ``convert<TopicInformation>::encode``, ``convert<TopicMetadata>::encode`` (for
  ``version >= 9`` ``offered_qos_profiles`` is ``convert<std::vector<rclcpp::QoS>>::encode``: a YAML
  sequence, no longer the YAML string of versions 4-8), ``convert<FileInformation>::encode``,
  ``convert<std::chrono::nanoseconds>`` (``nanoseconds``) and ``convert<time_point>``
  (``nanoseconds_since_epoch``); ``custom_data`` is an ``unordered_map`` encoded key by key (empty: a null node);
- ``rosbag2_storage/src/rosbag2_storage/qos.cpp``: ``convert<rclcpp::QoS>::encode`` (the QoS keys and their
  order), ``convert<rmw_time_t>::encode`` (``sec``, ``nsec``) and, for ``version >= 9``, the policies as
  ``rmw_qos_*_policy_to_str`` strings (``"unknown"`` for an unknown policy) instead of integers.
"""
from __future__ import annotations

import yaml

from gear_sim.storage.bag import METADATA_VERSION, STORAGE_IDENTIFIER
from gear_sim.qos import INFINITE_NS, QosRecord, to_yaml

from recording_files import write_session

TIME = {"sec": int, "nsec": int}  # convert<rmw_time_t>::encode
QOS = {  # convert<rclcpp::QoS>::encode
    "history": str, "depth": int, "reliability": str, "durability": str, "deadline": TIME, "lifespan": TIME,
    "liveliness": str, "liveliness_lease_duration": TIME, "avoid_ros_namespace_conventions": bool}
TOPIC_METADATA = {  # convert<TopicMetadata>::encode, version >= 9
    "name": str, "type": str, "serialization_format": str, "offered_qos_profiles": [QOS],
    "type_description_hash": str}
ROSBAG2_V9 = {"rosbag2_bagfile_information": {  # convert<BagMetadata>::encode
    "version": int, "storage_identifier": str, "duration": {"nanoseconds": int},
    "starting_time": {"nanoseconds_since_epoch": int}, "message_count": int,
    "topics_with_message_count": [{"topic_metadata": TOPIC_METADATA, "message_count": int}],
    "compression_format": str, "compression_mode": str, "relative_file_paths": [str],
    "files": [{"path": str, "starting_time": {"nanoseconds_since_epoch": int}, "duration": {"nanoseconds": int},
               "message_count": int}],
    "custom_data": None, "ros_distro": str}}
#: rmw_qos_*_policy_to_str (rmw/qos_string_conversions.h), plus rosbag2's "unknown"
POLICY_STRINGS = {
    "history": {"system_default", "keep_last", "keep_all", "unknown"},
    "reliability": {"system_default", "reliable", "best_effort", "best_available", "unknown"},
    "durability": {"system_default", "transient_local", "volatile", "best_available", "unknown"},
    "liveliness": {"system_default", "automatic", "manual_by_topic", "best_available", "unknown"}}


def _check(value, shape, where="") -> list[str]:
    """Differences between a parsed YAML value and a shape (dict: the keys in order; [x]: a sequence of x)."""
    if isinstance(shape, dict):
        if not isinstance(value, dict):
            return [f"{where}: a {type(value).__name__}, rosbag2 writes a map"]
        if list(value) != list(shape):
            return [f"{where}: keys {list(value)}, rosbag2 writes {list(shape)}"]
        return [d for k in shape for d in _check(value[k], shape[k], f"{where}.{k}")]
    if isinstance(shape, list):
        if not isinstance(value, list):
            return [f"{where}: a {type(value).__name__}, rosbag2 writes a sequence"]
        return [d for i, v in enumerate(value) for d in _check(v, shape[0], f"{where}[{i}]")]
    if shape is None:
        return [] if value is None else [f"{where}: {value!r}, rosbag2 writes a null node"]
    if shape is int and isinstance(value, bool) or not isinstance(value, shape):
        return [f"{where}: {value!r} is not a {shape.__name__}"]
    return []


def test_the_shape_check_sees_what_older_versions_wrote():
    """The check can fail: version 8 wrote the QoS as one YAML string and the policies as integers."""
    v8_topic = {"name": "/a", "type": "t", "serialization_format": "cdr",
                "offered_qos_profiles": "- history: 3\n  depth: 0\n", "type_description_hash": ""}
    assert _check(v8_topic, TOPIC_METADATA) == [".offered_qos_profiles: a str, rosbag2 writes a sequence"]
    swapped = dict(reversed(list({"sec": 1, "nsec": 2}.items())))
    assert _check(swapped, TIME) == [": keys ['nsec', 'sec'], rosbag2 writes ['sec', 'nsec']"]
    assert _check({"nanoseconds": True}, {"nanoseconds": int}) == [".nanoseconds: True is not a int"]


def test_metadata_yaml_has_the_keys_rosbag2_writes_for_version_9_mcap(tmp_path):
    qos = [QosRecord(history="keep_last", depth=10, reliability="reliable", durability="transient_local",
                     deadline_ns=INFINITE_NS, lifespan_ns=INFINITE_NS, liveliness="automatic",
                     liveliness_lease_duration_ns=INFINITE_NS),
           QosRecord(history="unknown", depth=0, reliability="best_effort", durability="volatile",
                     deadline_ns=1_500_000_000, lifespan_ns=INFINITE_NS, liveliness="automatic",
                     liveliness_lease_duration_ns=INFINITE_NS)]
    w = write_session(tmp_path / "s.mcap", n=50)
    w.add_channel("/two_publishers", "std_msgs/msg/Float64", offered_qos_profiles=to_yaml(qos))
    w.add_channel("/never_published", "std_msgs/msg/Float64MultiArray")
    w.close()
    text = (tmp_path / "metadata.yaml").read_text()
    doc = yaml.safe_load(text)
    assert _check(doc, ROSBAG2_V9) == []
    info = doc["rosbag2_bagfile_information"]
    assert info["version"] == METADATA_VERSION == 9 and info["storage_identifier"] == STORAGE_IDENTIFIER == "mcap"
    topics = {t["topic_metadata"]["name"]: t for t in info["topics_with_message_count"]}
    assert len(topics["/two_publishers"]["topic_metadata"]["offered_qos_profiles"]) == 2
    assert topics["/never_published"]["message_count"] == 0
    for t in topics.values():
        for q in t["topic_metadata"]["offered_qos_profiles"]:
            for policy, allowed in POLICY_STRINGS.items():
                assert q[policy] in allowed, (t["topic_metadata"]["name"], policy, q[policy])
    # yaml-cpp's empty map is a null node, written "~"
    assert "\n  custom_data: ~\n" in text
