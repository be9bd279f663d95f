"""The values of the loop's fixed-layout messages read straight from their CDR bytes (no ROS).

A subscription with ``raw=True`` hands the callback the serialized message.  For the loop's topics
(``std_msgs/Float64``, the labelled ``Float64MultiArray`` rows) rclpy's deserialisation into a message
object costs more than the sample's arithmetic; :class:`RowReader` parses the first message of each
size and encapsulation (:func:`gear_sim.storage.cdr.parse_one`), keeps where its values lie, and reads
every further one with a single :mod:`struct` unpack.
"""
from __future__ import annotations

import struct
from typing import Optional

from gear_sim.storage.cdr import CdrError, parse_one


class RowReader:
    """The first ``count`` float64 values of messages of one numeric type, from their CDR bytes.

    Parameters
    ----------
    type_name : the ROS type (``std_msgs/msg/Float64``, ``std_msgs/msg/Float64MultiArray``).
    count : values wanted (a message with fewer is not such a row).
    """

    def __init__(self, type_name: str, count: int) -> None:
        if count < 1:
            raise ValueError(f"count must be >= 1, got {count!r}")
        self.type_name, self.count = type_name, int(count)
        self._layout: Optional[tuple[int, bytes, int, struct.Struct]] = None  # size, header, offset, unpacker

    def __call__(self, data: bytes) -> Optional[tuple[float, ...]]:
        """The values of one message's CDR bytes; None if they are not such a message."""
        layout = self._layout
        if layout is None or len(data) != layout[0] or data[:4] != layout[1]:
            try:
                parsed = parse_one(self.type_name, data)
            except CdrError:
                return None
            if parsed.kind != "f8" or parsed.count < self.count:
                return None
            layout = self._layout = (len(data), bytes(data[:4]), parsed.offset,
                                     struct.Struct(("<" if parsed.little else ">") + f"{self.count}d"))
        return layout[3].unpack_from(data, layout[2])
