"""One ``/clock`` per ROS domain: who else publishes it (imports nothing from rclpy itself).

``/clock`` is absolute: every loop in a domain would publish the same topic,
and anything with ``use_sim_time`` would see interleaved times from several
simulations.  The plant therefore refuses to start its loop with
``publish_clock`` true while another node already publishes ``/clock``
(docs/ros.md, "One /clock per domain"); the extra loops run with
``publish_clock:=false``.
"""
from __future__ import annotations

from typing import Any


def _fq_name(namespace: str, name: str) -> str:
    return f"{namespace.rstrip('/')}/{name}" if namespace not in ("", "/") else f"/{name}"


def other_publishers(node: Any, topic: str) -> list[str]:
    """Fully qualified names of the nodes other than ``node`` that publish ``topic`` (sorted, unique)."""
    me = _fq_name(node.get_namespace(), node.get_name())
    names = {_fq_name(i.node_namespace, i.node_name) for i in node.get_publishers_info_by_topic(topic)}
    names.discard(me)
    return sorted(names)
