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
    count : values wanted (a message with fewer is not such a row); None: all of each message's
        values (messages of a few sizes, e.g. blocks of rows: the layout of each size is kept).
    """

    #: sizes whose layout a reader of all values keeps (more: the oldest is parsed again when it comes)
    SIZES_KEPT = 8

    def __init__(self, type_name: str, count: Optional[int]) -> None:
        if count is not None and count < 1:
            raise ValueError(f"count must be >= 1 or None, got {count!r}")
        self.type_name, self.count = type_name, None if count is None else int(count)
        # message size -> (header, offset, unpacker)
        self._layouts: dict[int, tuple[bytes, int, struct.Struct]] = {}

    def __call__(self, data: bytes) -> Optional[tuple[float, ...]]:
        """The values of one message's CDR bytes; None if they are not such a message."""
        layout = self._layouts.get(len(data))
        if layout is None or data[:4] != layout[0]:
            try:
                parsed = parse_one(self.type_name, data)
            except CdrError:
                return None
            count = parsed.count if self.count is None else self.count
            if parsed.kind != "f8" or parsed.count < count or count < 1:
                return None
            if len(self._layouts) >= self.SIZES_KEPT:
                del self._layouts[next(iter(self._layouts))]
            layout = self._layouts[len(data)] = (bytes(data[:4]), parsed.offset,
                                                 struct.Struct(("<" if parsed.little else ">") + f"{count}d"))
        return layout[2].unpack_from(data, layout[1])
