"""rosbag2's ``metadata.yaml``: what makes the folder of a recording a bag (no ROS imports).

``ros2 bag info DIR``, ``ros2 bag play DIR`` and rosbags' ``rosbag2.Reader(DIR)``
open a *folder* and read ``DIR/metadata.yaml`` first; a bare MCAP file is not
enough for them.  :func:`write_bag_metadata` writes that file beside a finished
recording, as rosbag2 (Jazzy and Kilted, metadata version 9, storage ``mcap``)
writes it: yaml-cpp's block style and key order (``rosbag2_storage/yaml.hpp``)::

    rosbag2_bagfile_information:
      version: 9
      storage_identifier: mcap
      duration:
        nanoseconds: 1999000002
      starting_time:
        nanoseconds_since_epoch: 1700000000000000000
      message_count: 6000
      topics_with_message_count:
        - topic_metadata:
            name: /gear/displacement
            type: std_msgs/msg/Float64
            serialization_format: cdr
            offered_qos_profiles:
              - history: unknown
                ...
            type_description_hash: RIHS01_...
          message_count: 2000
      compression_format: ""
      compression_mode: ""
      relative_file_paths:
        - session.mcap
      files:
        - path: session.mcap
          starting_time:
            nanoseconds_since_epoch: 1700000000000000000
          duration:
            nanoseconds: 1999000002
          message_count: 6000
      custom_data: ~
      ros_distro: jazzy

- ``duration`` is last minus first log time (0 without messages); every
  registered topic is listed, with 0 if it got no message;
- ``offered_qos_profiles`` is, in version 9, a YAML sequence (not a string):
  the same profiles as the channel's ``offered_qos_profiles`` metadata, so
  that readers which compare the two (rosbags does) see one topic;
- ``compression_format`` / ``compression_mode`` are empty: MCAP's chunk
  compression is the storage's own, not rosbag2's file or message compression;
- ``ros_distro`` is ``$ROS_DISTRO`` (empty if unset), as rosbag2 records it.

A bag folder holds one bag.  A ``metadata.yaml`` that describes another file
is never replaced: :func:`write_bag_metadata` then writes nothing and says
so in its note.
"""
from __future__ import annotations

import contextlib
import json
import os
import re
from dataclasses import dataclass, field
from pathlib import Path
from typing import Optional

import yaml

from gear_sim.qos import parse_offered_qos, to_yaml

METADATA_FILE = "metadata.yaml"
#: the metadata version rosbag2 writes in Jazzy and Kilted
METADATA_VERSION = 9
STORAGE_IDENTIFIER = "mcap"


@dataclass
class BagTopic:
    """One topic of a bag, as ``topics_with_message_count`` lists it."""

    name: str
    type: str
    serialization_format: str = "cdr"
    #: the channel's ``offered_qos_profiles`` metadata (rosbag2's YAML text)
    offered_qos_profiles: str = "[]"
    type_description_hash: str = ""
    message_count: int = 0

    @classmethod
    def of_channel(cls, topic: str, type_name: str, encoding: str, metadata: dict[str, str],
                   message_count: int = 0) -> "BagTopic":
        """An MCAP channel as the bag lists it: its QoS and type hash from rosbag2's channel metadata."""
        return cls(topic, type_name, encoding, metadata.get("offered_qos_profiles", "[]"),
                   metadata.get("topic_type_hash", ""), message_count)


@dataclass
class BagInfo:
    """What ``metadata.yaml`` says about a one-file MCAP bag."""

    file_name: str
    topics: list[BagTopic] = field(default_factory=list)
    message_count: int = 0
    starting_time_ns: int = 0
    duration_ns: int = 0
    ros_distro: str = ""

    @classmethod
    def from_times(cls, file_name: str, topics: list[BagTopic], first_ns: Optional[int],
                   last_ns: Optional[int], ros_distro: Optional[str] = None) -> "BagInfo":
        count = sum(t.message_count for t in topics)
        start = first_ns if (count and first_ns is not None) else 0
        duration = max(0, last_ns - first_ns) if (count and first_ns is not None and last_ns is not None) else 0
        distro = os.environ.get("ROS_DISTRO", "") if ros_distro is None else ros_distro
        return cls(file_name, list(topics), count, start, duration, distro)


_PLAIN = re.compile(r"^[A-Za-z_/][A-Za-z0-9_/.\-]*$")
_RESERVED = {"~", "null", "true", "false", "yes", "no", "on", "off", "y", "n"}


def _scalar(text: str) -> str:
    """A string as yaml-cpp emits it: plain when that reads back as the same string, else quoted."""
    if _PLAIN.match(text) and text.lower() not in _RESERVED:
        return text
    return json.dumps(text)  # a JSON string is a valid YAML double-quoted scalar


def _qos_lines(text: str, indent: str) -> list[str]:
    """The channel's profiles as a block sequence at ``indent`` (version 9), or ``[]``."""
    try:
        profiles = parse_offered_qos(text)
    except (ValueError, yaml.YAMLError):
        profiles = []  # not rosbag2's QoS YAML (a foreign file): rosbag2 then offers its defaults
    body = to_yaml(profiles)
    if body == "[]":
        return []
    return [indent + line for line in body.split("\n")]


def metadata_text(info: BagInfo) -> str:
    """The ``metadata.yaml`` text for ``info`` (yaml-cpp's layout, ends with a newline)."""
    lines = [
        "rosbag2_bagfile_information:",
        f"  version: {METADATA_VERSION}",
        f"  storage_identifier: {STORAGE_IDENTIFIER}",
        "  duration:",
        f"    nanoseconds: {info.duration_ns}",
        "  starting_time:",
        f"    nanoseconds_since_epoch: {info.starting_time_ns}",
        f"  message_count: {info.message_count}",
    ]
    if info.topics:
        lines.append("  topics_with_message_count:")
        for t in info.topics:
            qos = _qos_lines(t.offered_qos_profiles, " " * 10)
            lines += [
                "    - topic_metadata:",
                f"        name: {_scalar(t.name)}",
                f"        type: {_scalar(t.type)}",
                f"        serialization_format: {_scalar(t.serialization_format)}",
                "        offered_qos_profiles:" + ("" if qos else " []"),
                *qos,
                f"        type_description_hash: {_scalar(t.type_description_hash)}",
                f"      message_count: {t.message_count}",
            ]
    else:
        lines.append("  topics_with_message_count: []")
    name = _scalar(info.file_name)
    lines += [
        '  compression_format: ""',
        '  compression_mode: ""',
        "  relative_file_paths:",
        f"    - {name}",
        "  files:",
        f"    - path: {name}",
        "      starting_time:",
        f"        nanoseconds_since_epoch: {info.starting_time_ns}",
        "      duration:",
        f"        nanoseconds: {info.duration_ns}",
        f"      message_count: {info.message_count}",
        "  custom_data: ~",
        f"  ros_distro: {_scalar(info.ros_distro)}",
    ]
    return "\n".join(lines) + "\n"


def _describes(existing: Path, file_name: str) -> Optional[bool]:
    """True if ``existing`` is a bag metadata file for ``file_name`` alone, False if for something
    else, None if it cannot be read as one."""
    try:
        doc = yaml.safe_load(existing.read_text(encoding="utf-8"))
        paths = doc["rosbag2_bagfile_information"]["relative_file_paths"]
    except (OSError, UnicodeDecodeError, yaml.YAMLError, KeyError, TypeError):
        return None
    return isinstance(paths, list) and [Path(str(p)).name for p in paths] == [file_name]


def write_bag_metadata(mcap_path: str | os.PathLike, info: BagInfo) -> tuple[Optional[Path], str]:
    """Write ``metadata.yaml`` beside ``mcap_path`` (atomically: ``.tmp`` then rename).

    An existing ``metadata.yaml`` is replaced only if it describes this same
    file (a recording written again with overwrite, a recovery run again).

    Returns
    -------
    (Path or None, str)
        The metadata file written (None if it was not), and a one-line note
        saying why not (empty when it was written).  Never raises for an I/O
        error: the recording itself is complete without this file.
    """
    folder = Path(mcap_path).parent
    target = folder / METADATA_FILE
    if target.exists() or target.is_symlink():
        if _describes(target, info.file_name) is not True:
            return None, (f"{target} already exists and does not describe {info.file_name} alone "
                          f"(a bag folder holds one bag); it was left as it is, so rosbag2 tools "
                          f"cannot open {folder} as the bag of {info.file_name}")
    tmp = target.with_name(METADATA_FILE + ".tmp")
    try:
        with open(tmp, "w", encoding="utf-8") as f:
            f.write(metadata_text(info))
            f.flush()
            os.fsync(f.fileno())
        os.replace(tmp, target)
    except OSError as exc:
        with contextlib.suppress(OSError):
            tmp.unlink()
        return None, f"cannot write {target}: {exc.strerror or exc}; the recording itself is complete"
    return target, ""
