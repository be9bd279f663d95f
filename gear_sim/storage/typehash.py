"""RIHS01 type hashes of ROS 2 message types, read from the installed ``share/<pkg>/msg/<T>.json``.

rosidl (Iron and later) installs, beside each ``.msg``, a JSON file with the
type description and ``type_hashes``: a list of ``{"type_name", "hash_string"}``
for the type and each type it refers to.  rosbag2 writes the hash of the
topic's type as channel metadata ``topic_type_hash`` (``RIHS01_<64 hex>``).
rclpy's message classes do not carry it (only the ROS graph's endpoint info
does, for a live publisher), so the writer reads the installed file.
"""
from __future__ import annotations

import json
import re
from functools import lru_cache

from gear_sim.storage.interfaces import InterfaceNotFoundError, interface_file, split_type_name

#: version 1 of the ROS Interface Hashing Standard: prefix and 32 bytes as hex
RIHS01_PATTERN = re.compile(r"^RIHS01_[0-9a-f]{64}$")


def normalized_type_name(type_name: str) -> str:
    """``pkg/Type`` -> ``pkg/msg/Type``; ``pkg/ns/Type`` unchanged."""
    package, namespace, name = split_type_name(type_name)
    return f"{package}/{namespace}/{name}"


@lru_cache(maxsize=None)
def type_hash(type_name: str) -> str:
    """The ``RIHS01_...`` hash string of a message type.

    Parameters
    ----------
    type_name : str
        ``pkg/msg/Type`` (or ``pkg/Type``).

    Raises
    ------
    InterfaceNotFoundError
        If the JSON file is not installed or does not list the type.
    ValueError
        If the listed hash is not a well-formed RIHS01 string.
    """
    full = normalized_type_name(type_name)
    path = interface_file(full, "json")
    with open(path, "rb") as f:
        doc = json.load(f)
    for entry in doc.get("type_hashes", []):
        if entry.get("type_name") == full:
            h = entry.get("hash_string", "")
            if not RIHS01_PATTERN.match(h):
                raise ValueError(f"{path}: hash of {full} is not RIHS01_<64 hex>: {h!r}")
            return h
    raise InterfaceNotFoundError(f"{path} lists no type hash for {full}")


def type_hash_or_empty(type_name: str) -> str:
    """As :func:`type_hash`, but ``""`` when unknown (what rosbag2 writes for pre-Iron types)."""
    try:
        return type_hash(type_name)
    except (InterfaceNotFoundError, ValueError, OSError):
        return ""
