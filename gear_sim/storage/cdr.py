"""CDR decoding of the loop's numeric message types to float values, vectorised (no ROS imports).

The loop records three types (:mod:`gear_sim.contract`): ``std_msgs/msg/Float64``,
``rosgraph_msgs/msg/Clock`` and ``std_msgs/msg/Float64MultiArray`` (one labelled
layout dimension).  Their CDR layout (XCDR1, as rmw writes it: a 4-byte
encapsulation header, then fields aligned to their size relative to the byte
after the header) is the same in every message of a topic, except for the
values themselves.  :func:`decode_values` therefore parses the first message of
each group of equally long messages with :func:`parse_one` (a plain CDR parser
that finds where the values are), checks with one numpy comparison that every
other message of the group has the same bytes outside the values (header,
layout, label, lengths, padding), and then takes all the values of the group
in one gather.  A message that differs anywhere outside its values is parsed on
its own, so the result never depends on the layout being fixed.

Kept for the report's read of long sessions, which ``bench/bench_record.py``
measures against rosbags', rclpy's and mcap-ros2-support's decoders per
message (docs/recording.md, "What is on the ``mcap`` library").

Values, per message: ``Float64`` -> ``[data]``; ``Clock`` -> ``[sec + nanosec * 1e-9]``
(seconds); ``Float64MultiArray`` -> its ``data`` (and the label of the first
layout dimension).
"""
from __future__ import annotations

import struct
from dataclasses import dataclass
from typing import Optional

import numpy as np

from gear_sim.contract import CLOCK, FLOAT64, FLOAT64_ARRAY

#: the types :func:`decode_values` decodes
NUMERIC_TYPES = (FLOAT64, FLOAT64_ARRAY, CLOCK)

_HEADER = 4  # encapsulation kind (2 bytes, big endian) + options (2 bytes)


class CdrError(ValueError):
    """A message's bytes are not a valid CDR encoding of its type."""


@dataclass(frozen=True)
class Parsed:
    """Where the values of one message are, and what they are.

    Attributes
    ----------
    kind : ``"f8"`` (``count`` float64 from byte ``offset``) or ``"clock"`` (int32 sec at
        ``offset``, uint32 nanosec after it).
    offset : byte offset of the first value from the start of the message (header included).
    count : number of float64 values (1 for a clock).
    little : little-endian encoding (CDR_LE); False for CDR_BE.
    label : the first layout dimension's label (Float64MultiArray), else None.
    values : the decoded values, float64 (count,).
    """

    kind: str
    offset: int
    count: int
    little: bool
    label: Optional[str]
    values: np.ndarray

    @property
    def value_bytes(self) -> int:
        return 8 * self.count


class _Cursor:
    def __init__(self, data: bytes, type_name: str) -> None:
        if len(data) < _HEADER:
            raise CdrError(f"{type_name}: {len(data)} bytes, shorter than the 4-byte CDR header")
        kind = data[1]
        if data[0] != 0 or kind not in (0, 1):
            raise CdrError(f"{type_name}: encapsulation {data[:2].hex()} is not plain CDR (0000 or 0001)")
        self.data, self.type_name, self.pos = data, type_name, _HEADER
        self.little = kind == 1
        self.e = "<" if self.little else ">"

    def _take(self, fmt: str, size: int):
        self.pos = _HEADER + (-(-(self.pos - _HEADER) // size)) * size  # align relative to the header's end
        if self.pos + size > len(self.data):
            raise CdrError(f"{self.type_name}: message ends at byte {len(self.data)}, inside a field at byte {self.pos}")
        v = struct.unpack_from(self.e + fmt, self.data, self.pos)[0]
        self.pos += size
        return v

    def u32(self) -> int:
        return self._take("I", 4)

    def string(self) -> str:
        n = self.u32()
        if n == 0 or self.pos + n > len(self.data):
            raise CdrError(f"{self.type_name}: string of length {n} at byte {self.pos} does not fit "
                           f"the {len(self.data)}-byte message")
        raw = self.data[self.pos:self.pos + n - 1]
        self.pos += n
        return raw.decode("utf-8", "replace")

    def align(self, size: int) -> None:
        self.pos = _HEADER + (-(-(self.pos - _HEADER) // size)) * size


def parse_one(type_name: str, data: bytes) -> Parsed:
    """Parse one CDR message of a numeric loop type.

    Raises
    ------
    CdrError : the bytes do not encode ``type_name`` (naming the byte), or the type is not numeric.
    """
    c = _Cursor(data, type_name)
    if type_name == FLOAT64:
        c.align(8)
        off = c.pos
        c._take("d", 8)
        return Parsed("f8", off, 1, c.little, None, np.frombuffer(data, c.e + "f8", 1, off).astype(np.float64))
    if type_name == CLOCK:
        off = c.pos
        sec = c._take("i", 4)
        nsec = c._take("I", 4)
        return Parsed("clock", off, 1, c.little, None, np.array([sec + nsec * 1e-9]))
    if type_name == FLOAT64_ARRAY:
        ndim = c.u32()
        if ndim > len(data):
            raise CdrError(f"{type_name}: {ndim} layout dimensions in a {len(data)}-byte message")
        label = None
        for i in range(ndim):
            lab = c.string()
            c.u32()  # size
            c.u32()  # stride
            if i == 0:
                label = lab
        c.u32()  # data_offset
        n = c.u32()
        c.align(8)
        off = c.pos
        if off + 8 * n > len(data):
            raise CdrError(f"{type_name}: {n} doubles from byte {off} do not fit the {len(data)}-byte message")
        return Parsed("f8", off, n, c.little, label, np.frombuffer(data, c.e + "f8", n, off).astype(np.float64))
    raise CdrError(f"type {type_name} is not one of the numeric loop types {', '.join(NUMERIC_TYPES)}")


@dataclass
class Values:
    """The values of n messages of one type.

    Attributes
    ----------
    values : float64 (n, m): one row per message, NaN-padded to the longest (m >= 1).
    label : the layout label of the first message that has one (Float64MultiArray), else None.
    """

    values: np.ndarray
    label: Optional[str]


def decode_values(type_name: str, buf: bytes | np.ndarray, start: np.ndarray, end: np.ndarray) -> Values:
    """Decode the messages ``buf[start[i]:end[i]]`` (all of ``type_name``), vectorised per fixed layout.

    Parameters
    ----------
    type_name : one of :data:`NUMERIC_TYPES`.
    buf : the bytes holding the messages (e.g. a decompressed MCAP chunk).
    start, end : int (n,), byte offsets of each message in ``buf``.

    Raises
    ------
    CdrError : a message is not a valid encoding of ``type_name`` (or the type is not numeric).
    """
    if type_name not in NUMERIC_TYPES:
        raise CdrError(f"type {type_name} is not one of the numeric loop types {', '.join(NUMERIC_TYPES)}")
    raw = buf if isinstance(buf, np.ndarray) else np.frombuffer(buf, np.uint8)
    start = np.asarray(start, dtype=np.int64)
    end = np.asarray(end, dtype=np.int64)
    n = len(start)
    if n == 0:
        return Values(np.empty((0, 1)), None)
    lengths = end - start
    rows: list[np.ndarray] = [None] * n  # type: ignore[list-item]
    blocks: list[tuple[np.ndarray, np.ndarray]] = []  # (row indices, values (k, m))
    labelled: list[tuple[int, str]] = []  # (first row, label) of each group / single message with a label
    single: list[int] = []
    for length in np.unique(lengths):
        idx = np.flatnonzero(lengths == length)
        mat = raw[start[idx, None] + np.arange(int(length))]  # (k, length) bytes of the group
        ref = parse_one(type_name, mat[0].tobytes())
        lo, hi = ref.offset, ref.offset + (8 if ref.kind == "clock" else ref.value_bytes)
        same = np.ones(len(idx), dtype=bool)
        if lo > 0:
            same &= (mat[:, :lo] == mat[0, :lo]).all(axis=1)
        if hi < length:
            same &= (mat[:, hi:] == mat[0, hi:]).all(axis=1)
        good = idx[same]
        body = np.ascontiguousarray(mat[same, lo:hi])
        e = "<" if ref.little else ">"
        if ref.kind == "clock":
            sec = body[:, :4].copy().view(e + "i4")[:, 0].astype(np.float64)
            nsec = body[:, 4:8].copy().view(e + "u4")[:, 0].astype(np.float64)
            vals = (sec + nsec * 1e-9)[:, None]
        else:
            vals = body.view(e + "f8").astype(np.float64).reshape(len(good), ref.count)
        blocks.append((good, vals))
        if len(good) and ref.label is not None:
            labelled.append((int(good[0]), ref.label))
        single.extend(idx[~same].tolist())
    for i in single:  # differs outside its values from its group's first message: parse it alone
        p = parse_one(type_name, raw[start[i]:end[i]].tobytes())
        rows[i] = p.values
        if p.label is not None:
            labelled.append((i, p.label))
    label = min(labelled)[1] if labelled else None
    width = max([v.shape[1] for _, v in blocks] + [len(rows[i]) for i in single] + [1])
    if len(blocks) == 1 and not single and blocks[0][1].shape[1] == width:
        return Values(blocks[0][1], label)
    out = np.full((n, width), np.nan)
    for good, vals in blocks:
        out[good, :vals.shape[1]] = vals
    for i in single:
        out[i, :len(rows[i])] = rows[i]
    return Values(out, label)
