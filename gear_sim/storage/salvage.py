"""Reading a damaged recording one checked record at a time, for :mod:`.recover` (no ROS imports).

:func:`parse_at` reads the record at a byte offset and checks it fully: its
fields parse with ``mcap.records`` using exactly its length, and a chunk is
decompressed and its CRC checked (a chunk without a CRC must parse completely,
with its messages inside its time range).  :func:`scan` finds the next
plausible record to resynchronise on after damage.  What a recovery found is
a :class:`RecoveryResult`, with a :class:`SkippedRange` per damaged stretch.
The record headers are walked by :mod:`.records`, as everywhere else.

Kept because mcap's ``StreamReader`` stops at the first damaged record, where
``recover`` goes on past it (``bench/bench_record.py``; docs/recording.md, "What is on the ``mcap`` library").
"""
from __future__ import annotations

import re
import struct
from dataclasses import dataclass, field
from pathlib import Path
from typing import Optional

from mcap.exceptions import McapError
from mcap.opcode import Opcode
from mcap.records import Chunk, Message
from mcap.writer import MCAP0_MAGIC as MCAP_MAGIC

from gear_sim.storage.bag import BagTopic
from gear_sim.storage.records import HEADER as _RECORD_HEADER
from gear_sim.storage.records import (PARSED, RecordCut, chunk_data, is_record_type, opcode_name, read_record,
                                      record_at, walk)

#: a message record's fields before its data: channel id, sequence, log time, publish time
_MESSAGE_HEAD = struct.Struct("<HIQQ")


@dataclass
class SkippedRange:
    """Bytes ``start``-``end`` of the input that were not used, why, and the messages lost in them
    (``None``: not known, e.g. when the chunk's own message indexes are gone too)."""

    start: int
    end: int
    reason: str
    messages: Optional[int] = None

    @property
    def messages_text(self) -> str:
        return "unknown" if self.messages is None else str(self.messages)


@dataclass
class RecoveryResult:
    """What :func:`gear_sim.storage.recover.recover` found and wrote.

    Attributes
    ----------
    source, output : Path
        The damaged input and the new file.
    message_count, chunk_count : int
        Messages and chunks written to the output.
    per_topic : dict[str, int]
        Messages per topic.
    start_ns, end_ns : int
        Smallest and largest log time recovered (ns since the Unix epoch).
    bytes_used, bytes_total : int
        Bytes of the input that held complete records (skipped ranges not counted), and its size.
    stop_offset : int
        Where reading stopped; the bytes after it were not used.
    stop_reason : str
        Why reading stopped (footer, end of the file, incomplete record, ...).
    complete : bool
        True if the input was in fact a finished file (data end or footer reached).
    skipped : list[SkippedRange]
        Damaged ranges skipped before reading resumed, in file order.
    unverified_chunks : list[tuple[int, int, int]]
        ``(start, end, messages)`` of each chunk kept without a CRC to check (it decompressed
        and every record in it parsed, but its contents cannot be verified).
    dropped_no_channel : int
        Messages in intact records dropped because their channel was defined only in a damaged range.
    expected_messages : int or None
        The input's own message count, from a summary whose CRC checks (None if there is none).
    notes : list[str]
        Anything else the user should know (channel definitions taken from the summary, why no
        ``metadata.yaml`` was written, ...).
    topics : dict[str, BagTopic]
        Per topic: type, serialization format, channel metadata and message count.
    bag_metadata : Path or None
        The ``metadata.yaml`` written beside the output (None if none was).
    """

    source: Path
    output: Path
    message_count: int = 0
    chunk_count: int = 0
    per_topic: dict[str, int] = field(default_factory=dict)
    start_ns: int = 0
    end_ns: int = 0
    bytes_used: int = 0
    bytes_total: int = 0
    stop_offset: int = 0
    stop_reason: str = ""
    complete: bool = False
    skipped: list[SkippedRange] = field(default_factory=list)
    unverified_chunks: list[tuple[int, int, int]] = field(default_factory=list)
    dropped_no_channel: int = 0
    expected_messages: Optional[int] = None
    notes: list[str] = field(default_factory=list)
    topics: dict[str, BagTopic] = field(default_factory=dict)
    bag_metadata: Optional[Path] = None

    @property
    def messages_skipped(self) -> Optional[int]:
        """Messages lost in the skipped ranges (None if not known for every range)."""
        counts = [s.messages for s in self.skipped]
        return None if any(c is None for c in counts) else sum(counts)

    @property
    def messages_lost(self) -> Optional[int]:
        """Messages of the input not in the output, if known: from the input's own statistics,
        else from the skipped ranges (None if unknown; a cut-off tail is never counted here)."""
        if self.expected_messages is not None:
            return max(0, self.expected_messages - self.message_count)
        skipped = self.messages_skipped
        return None if skipped is None else skipped + self.dropped_no_channel

    @property
    def duration_s(self) -> float:
        return (self.end_ns - self.start_ns) * 1e-9 if self.message_count else 0.0


class Damage(Exception):
    """A record that cannot be used; ``end`` is where it ends if its length field fits in the file."""

    def __init__(self, text: str, end: Optional[int] = None):
        super().__init__(text)
        self.end = end


@dataclass
class Item:
    opcode: int
    start: int
    end: int
    record: object = None
    records: list = field(default_factory=list)   # a chunk's records
    verified: bool = True                           # a chunk's CRC was checked


#: the record kinds a chunk may hold
_CHUNK_KINDS = (Opcode.SCHEMA, Opcode.CHANNEL, Opcode.MESSAGE)
#: largest uncompressed chunk believed (a damaged size field must not allocate gigabytes)
_MAX_CHUNK = 1 << 30
_COMPRESSIONS = ("", "none", "zstd", "lz4")
#: where a resynchronising scan may land: opcode, then a length whose top 3 bytes are 0 (< 1 TiB)
_CANDIDATE = re.compile(rb"(?=[\x02\x06\x0f].{5}\x00\x00\x00)", re.DOTALL)


def _is_decompressor_error(exc: BaseException) -> bool:
    return type(exc).__module__.startswith(("zstandard", "lz4")) or "zstd" in type(exc).__name__.lower()


def _chunk_records(chunk: Chunk) -> tuple[list, bool]:
    """The records of a chunk, and whether its CRC was checked (raises if it is not usable).

    A chunk with a CRC must decompress to its stated size and match the CRC. A chunk without
    one (``uncompressed_crc == 0``) is kept only if it decompresses to its stated size and every
    record in it is a schema, channel or message that parses exactly, with log times inside the
    chunk's time range.
    """
    if chunk.compression not in _COMPRESSIONS:
        raise ValueError(f"unknown compression {chunk.compression!r}")
    if chunk.uncompressed_size > _MAX_CHUNK or chunk.message_start_time > chunk.message_end_time:
        raise ValueError("implausible chunk header")
    data = chunk_data(chunk)  # ("none" is uncompressed to mcap too)
    n = len(data)
    verified = chunk.uncompressed_crc != 0
    records = []
    try:
        for pos, opcode, length in walk(data, 0, n):
            _chunk_record(records, data, pos, opcode, length, chunk, verified)
    except RecordCut as cut:
        if cut.opcode is None:
            raise ValueError(f"incomplete record header at byte {cut.pos} of its data") from None
        raise ValueError(f"{opcode_name(cut.opcode)} record at byte {cut.pos} of its data runs past its end") from None
    return records, verified


def _chunk_record(records: list, data: bytes, pos: int, opcode: int, length: int, chunk: Chunk,
                  verified: bool) -> None:
    """Append the record at ``pos`` of a chunk's data to ``records`` (raises if it is not usable)."""
    body_at = pos + _RECORD_HEADER.size
    if opcode == Opcode.MESSAGE:  # the bulk: parsed in place
        if length < _MESSAGE_HEAD.size:
            raise ValueError(f"MESSAGE record at byte {pos} of its data is too short ({length} bytes)")
        channel_id, sequence, log_time, publish_time = _MESSAGE_HEAD.unpack_from(data, body_at)
        rec = Message(channel_id=channel_id, sequence=sequence, log_time=log_time, publish_time=publish_time,
                      data=data[body_at + _MESSAGE_HEAD.size:body_at + length])
        if not verified and not chunk.message_start_time <= log_time <= chunk.message_end_time:
            raise ValueError(f"a message at byte {pos} of its data is outside the chunk's time range")
        records.append(rec)
    elif opcode in _CHUNK_KINDS:  # schemas and channels
        records.append(read_record(opcode, data[body_at:body_at + length]))
    elif not verified:
        raise ValueError(f"{opcode_name(opcode)} record at byte {pos} of its data (not allowed in a chunk)")


def parse_at(mm, pos: int, size: int) -> Item:
    """The record at ``pos``, fully checked (a chunk is decompressed and its CRC checked)."""
    try:
        opcode, length = record_at(mm, pos, size)
    except RecordCut as cut:
        if cut.opcode is None:
            raise Damage(f"incomplete record header at byte {pos}") from None
        opcode, length = cut.opcode, cut.need
    name = opcode_name(opcode)
    if not is_record_type(opcode):  # 0x80-0xff are user records, skipped
        raise Damage(f"no valid record at byte {pos} ({name} is not an MCAP record type)")
    end = pos + _RECORD_HEADER.size + length
    if end > size:
        raise Damage(f"incomplete {name} record at byte {pos} "
                      f"({size - pos - _RECORD_HEADER.size} of {length} bytes on disk)")
    item = Item(opcode, pos, end)
    if opcode not in PARSED:
        return item  # indexes, attachments, metadata, user records: rebuilt or not needed
    try:
        item.record = read_record(opcode, mm[pos + _RECORD_HEADER.size:end])
        if opcode == Opcode.CHUNK:
            item.records, item.verified = _chunk_records(item.record)
    except (McapError, ValueError, struct.error, EOFError, KeyError, UnicodeDecodeError, OverflowError) as exc:
        raise Damage(f"damaged {name} record at bytes {pos}-{end}: {exc or type(exc).__name__}", end) from None
    except Exception as exc:  # zstandard / lz4 raise their own error types for corrupt data
        if _is_decompressor_error(exc):
            raise Damage(f"damaged {name} record at bytes {pos}-{end}: {exc}", end) from None
        raise
    return item


def scan(mm, start: int, size: int) -> Optional[Item]:
    """The first plausible record at or after ``start`` to resynchronise on: a chunk that
    decompresses and checks (or, without a CRC, parses completely), the data end followed by a
    summary record, or the footer followed by the closing magic.

    Schema, channel and message records are not landed on: an uncompressed chunk holds them
    as they are, and landing inside a damaged one would keep its records unchecked. Those that
    stand outside chunks after the place resumed at (the summary section's) are read as usual.
    """
    for m in _CANDIDATE.finditer(mm, start):
        if mm[m.start()] not in (Opcode.CHUNK, Opcode.DATA_END, Opcode.FOOTER):
            continue
        try:
            item = parse_at(mm, m.start(), size)
        except Damage:
            continue
        if item.opcode == Opcode.FOOTER and mm[item.end:size] != MCAP_MAGIC:
            continue
        if item.opcode == Opcode.DATA_END and not _summary_follows(mm, item.end, size):
            continue  # 9 bytes like a data end record are easily found inside message indexes
        return item
    return None


_SUMMARY_KINDS = (Opcode.SCHEMA, Opcode.CHANNEL, Opcode.STATISTICS, Opcode.CHUNK_INDEX, Opcode.ATTACHMENT_INDEX,
                  Opcode.METADATA_INDEX, Opcode.SUMMARY_OFFSET, Opcode.FOOTER)


def _summary_follows(mm, pos: int, size: int) -> bool:
    """Whether a summary-section record (or the footer and the closing magic) is at ``pos``."""
    try:
        item = parse_at(mm, pos, size)
    except Damage:
        return False
    if item.opcode == Opcode.FOOTER:
        return mm[item.end:size] == MCAP_MAGIC
    return item.opcode in _SUMMARY_KINDS


def indexed_messages(mm, size: int, chunk_indexes: list, start: int, end: int) -> Optional[int]:
    """Messages of the chunks that start in ``start``-``end``, from their message index records
    (found through the summary's chunk indexes); None if any of those cannot be read."""
    n = 0
    for ci in chunk_indexes:
        if not start <= ci.chunk_start_offset < end:
            continue
        if ci.message_index_length == 0 and ci.message_index_offsets == {}:
            return None  # a chunk without message indexes: its count is not known
        for offset in ci.message_index_offsets.values():
            try:
                item = parse_at(mm, offset, size)
            except Damage:
                return None
            if item.opcode != Opcode.MESSAGE_INDEX:
                return None
            n += len(item.record.records)
    return n
