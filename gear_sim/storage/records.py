"""The one walk over MCAP records, and the one way to open a chunk, that the reader, the checks and
recovery share (no ROS imports).

MCAP is a sequence of records, each an opcode byte, a uint64 length and that
many bytes; a chunk's records are the same inside.  :func:`walk` steps from
header to header over a bytes-like buffer (bytes, mmap), the file's records or
a chunk's, and :class:`RecordCut` says where a header or a record runs past
the end, so that every caller names the same byte.  Parsing the records'
fields is the mcap library's (``mcap.records``, through :func:`read_record`,
which insists that the fields use exactly the record's length), and so is
opening a chunk (``mcap.stream_reader.get_chunk_data_stream``: decompression
and the CRC check, through :func:`chunk_data`).  mcap's own readers walk
records too, but stop at the first damaged one and make an object of every
message (the figures are in :mod:`.chunks` and :mod:`.salvage`).
"""
from __future__ import annotations

import io
import struct
import sys
from typing import Iterator, Optional

from mcap.data_stream import ReadDataStream
from mcap.exceptions import EndOfFile
from mcap.opcode import Opcode
from mcap.records import (Channel, Chunk, ChunkIndex, DataEnd, Footer, Header, Message, MessageIndex, Schema,
                          Statistics)
from mcap.stream_reader import get_chunk_data_stream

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


class _StrictStream(ReadDataStream):
    """A ReadDataStream that refuses short reads (mcap's returns fewer bytes silently)."""

    def read(self, length: int) -> bytes:
        if length < 0 or length > sys.maxsize:
            raise EndOfFile()
        data = super().read(length)
        if len(data) != length:
            raise EndOfFile()
        return data


_RECORD_TYPES = {Opcode.HEADER: Header, Opcode.SCHEMA: Schema, Opcode.CHANNEL: Channel, Opcode.CHUNK: Chunk,
                 Opcode.MESSAGE_INDEX: MessageIndex, Opcode.STATISTICS: Statistics, Opcode.FOOTER: Footer,
                 Opcode.DATA_END: DataEnd, Opcode.CHUNK_INDEX: ChunkIndex}
#: the record types :func:`read_record` parses (the others are skipped or rebuilt by their users)
PARSED = frozenset(_RECORD_TYPES) | {Opcode.MESSAGE}


def read_record(opcode: int, body) -> object:
    """One record body parsed by ``mcap.records``; its fields must use exactly ``len(body)`` bytes.

    Raises
    ------
    ValueError, EndOfFile, KeyError, ... : the body does not parse as that record type.
    """
    stream = _StrictStream(io.BytesIO(body))
    if opcode == Opcode.MESSAGE:
        rec = Message.read(stream, len(body))
    else:
        rec = _RECORD_TYPES[opcode].read(stream)
    if stream.count != len(body):
        raise ValueError(f"its fields use {stream.count} of its {len(body)} bytes")
    return rec


def chunk_data(chunk: Chunk) -> bytes:
    """The records of ``chunk``, decompressed and CRC-checked by mcap (a chunk with CRC 0 is not checked).

    Raises
    ------
    ValueError : it decompresses to another size than its header says.
    mcap's CRCValidationError, or the decompressor's own error : damaged data.
    """
    stream, n = get_chunk_data_stream(chunk, validate_crc=True)
    if n != chunk.uncompressed_size:
        raise ValueError(f"decompresses to {n} bytes, not the {chunk.uncompressed_size} its header says")
    return stream.read(n) if n else b""
