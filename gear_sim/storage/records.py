"""The one walk over MCAP record headers (opcode, length) that the checks and recovery share (no ROS imports).

MCAP is a sequence of records, each an opcode byte, a uint64 length and that
many bytes; a chunk's records are the same inside.  :func:`walk` steps from
header to header over a bytes-like buffer (bytes, mmap), the file's records or
a chunk's, and :class:`RecordCut` says where a header or a record runs past
the end, so that every caller names the same byte.  Parsing the records'
fields is the mcap library's (``mcap.records``); this only finds them.
"""
from __future__ import annotations

import struct
from typing import Iterator, Optional

from mcap.opcode import Opcode

#: a record's header: opcode u8, length u64
HEADER = struct.Struct("<BQ")
_OPCODES = frozenset(int(o) for o in Opcode)


def opcode_name(opcode: int) -> str:
    """The record type's name (``CHUNK``), or ``opcode 0x..`` for a byte that is no record type."""
    try:
        return Opcode(opcode).name
    except ValueError:
        return f"opcode 0x{opcode:02x}"


def is_record_type(opcode: int) -> bool:
    """An MCAP record type, or a user record (0x80-0xff, which readers skip)."""
    return opcode in _OPCODES or opcode >= 0x80


class RecordCut(ValueError):
    """A record header or record runs past the end of its buffer.

    Attributes
    ----------
    pos : int, where the record starts.
    opcode : int or None, its opcode (None: the header itself is cut off).
    have, need : int, the bytes there and the bytes it needs (of the header: 9; else of its body).
    end : int, the end of the buffer walked.
    """

    def __init__(self, pos: int, opcode: Optional[int], have: int, need: int, end: int) -> None:
        self.pos, self.opcode, self.have, self.need, self.end = pos, opcode, have, need, end
        if opcode is None:
            text = f"a record header at byte {pos} runs past byte {end} ({have} of its {need} bytes)"
        else:
            text = (f"a {opcode_name(opcode)} record at byte {pos} runs past byte {end} "
                    f"({have} of its {need} bytes are there)")
        super().__init__(text)


def record_at(buf, pos: int, end: int) -> tuple[int, int]:
    """``(opcode, length)`` of the record at ``pos``, which must end by ``end``.

    Raises
    ------
    RecordCut : the header or the record runs past ``end``.
    """
    if pos + HEADER.size > end:
        raise RecordCut(pos, None, max(0, end - pos), HEADER.size, end)
    opcode, length = HEADER.unpack_from(buf, pos)
    if pos + HEADER.size + length > end:
        raise RecordCut(pos, opcode, end - pos - HEADER.size, length, end)
    return opcode, length


def walk(buf, lo: int, hi: int) -> Iterator[tuple[int, int, int]]:
    """``(pos, opcode, length)`` of each record from ``lo`` to ``hi``, which the records must tile.

    The body of the record at ``pos`` is ``buf[pos + 9:pos + 9 + length]``.  A caller that stops
    at a record (a footer, an opcode that is no record type) simply stops iterating.

    Raises
    ------
    RecordCut : a header or a record runs past ``hi``.
    """
    pos = lo
    while pos < hi:
        opcode, length = record_at(buf, pos, hi)
        yield pos, opcode, length
        pos += HEADER.size + length
