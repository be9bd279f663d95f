"""Turn a damaged recording into a valid MCAP file of everything intact in it.

The usual case is a recording cut off by a crash (``FILE.mcap.part``): a killed
writer leaves no summary and no footer, and usually a last record that is only
partly on disk, so seeking readers refuse the file. A finished file with a
damaged chunk (a flipped bit on disk or in a copy) recovers the same way.

:func:`recover` reads the file as a stream, record by record, and keeps every
complete record that checks: schemas, channels, messages inside chunks whose
CRC validates, and unchunked ones. After a damaged or undecodable record it
resynchronises: it continues after the record if its length is intact and a
good record follows, or else scans forward for the next plausible record (a
chunk that decompresses and validates its CRC, the data end or the footer);
schema and channel records outside chunks after that point (the summary
section's) are read as usual. A chunk without a CRC is kept
only if it decompresses and every record in it parses, and the result says
so. The byte ranges skipped, and the messages lost in them when message
indexes tell (those after a damaged chunk, or those the chunk indexes of a
summary whose CRC checks point to), are in :class:`RecoveryResult`. Channels defined only inside a
damaged chunk are taken from the summary section of a finished file.

The messages are written into a new file with the same schemas, channel
metadata, times, sequence numbers and chunk boundaries, plus message indexes
and a summary with statistics. The new file is written beside the output as
``.recovering`` and renamed when finished; the input is left untouched.  Then
rosbag2's ``metadata.yaml`` is written beside the output (see :mod:`.bag`), so
its folder is a bag again, unless that folder's ``metadata.yaml`` describes
another file (the result's ``notes`` say so).
"""
from __future__ import annotations

import io
import mmap
import os
import re
import struct
import sys
import zlib
from dataclasses import dataclass, field
from pathlib import Path
from typing import Callable, Optional

from mcap.data_stream import ReadDataStream
from mcap.exceptions import EndOfFile, McapError
from mcap.opcode import Opcode
from mcap.records import (Channel, Chunk, ChunkIndex, DataEnd, Footer, Header, Message, MessageIndex,
                          Schema, Statistics)
from mcap.stream_reader import MAGIC_SIZE, get_chunk_data_stream
from mcap.writer import MCAP0_MAGIC as MCAP_MAGIC
from mcap.writer import CompressionType, IndexType, Writer

from gear_sim import __version__
from gear_sim.storage.bag import BagInfo, BagTopic, write_bag_metadata
from gear_sim.storage.reader import opcode_name
from gear_sim.storage.writer import PART_SUFFIX, _describe

_RECORD_HEADER = struct.Struct("<BQ")
#: a message record's fields before its data: channel id, sequence, log time, publish time
_MESSAGE_HEAD = struct.Struct("<HIQQ")


class RecoveryError(RuntimeError):
    """Nothing could be recovered, or the output cannot be written (message says why)."""


class RecoveryInputError(RecoveryError):
    """The input cannot be recovered (missing, not MCAP, no complete message) or the output exists: bad
    input, not a failure while running."""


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
    """What :func:`recover` found and wrote.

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


def default_output(source: str | os.PathLike) -> Path:
    """``X.mcap.part`` -> ``X.mcap``; any other name -> ``<stem>.recovered.mcap``."""
    s = Path(source)
    if s.name.endswith(PART_SUFFIX) and len(s.name) > len(PART_SUFFIX):
        return s.with_name(s.name[: -len(PART_SUFFIX)])
    return s.with_name(s.stem + ".recovered.mcap")


def recover(source: str | os.PathLike, output: Optional[str | os.PathLike] = None, *,
            overwrite: bool = False,
            progress: Optional[Callable[[int, int], None]] = None,
            bag_metadata: bool = True) -> RecoveryResult:
    """Recover every intact chunk of ``source`` into ``output`` (default :func:`default_output`).

    Parameters
    ----------
    source : path
        The damaged recording (typically ``FILE.mcap.part``, or a finished file with a damaged chunk).
    output : path, optional
        The file to write; must not exist unless ``overwrite``.
    overwrite : bool
        Replace an existing output.
    progress : callable(bytes_done, bytes_total), optional
        Called as the input is read.
    bag_metadata : bool
        Write rosbag2's ``metadata.yaml`` beside the output.

    Returns
    -------
    RecoveryResult

    Raises
    ------
    RecoveryError
        If the input is missing or not MCAP, holds no complete message, or the
        output cannot be written.
    """
    src = Path(source)
    out = Path(output) if output is not None else default_output(src)
    if not src.is_file():
        raise RecoveryInputError(f"{src}: no such file")
    if out.resolve() == src.resolve():
        raise RecoveryInputError(f"output {out} is the input file; choose another output name")
    if out.exists() and not overwrite:
        raise RecoveryInputError(f"output {out} already exists; choose another name or overwrite it")
    tmp = out.with_name(out.name + ".recovering")
    result = RecoveryResult(source=src, output=out)

    try:
        fin = open(src, "rb")
    except OSError as exc:
        raise RecoveryInputError(f"cannot open {src}: {_describe(exc)}") from None
    with fin:
        size = os.fstat(fin.fileno()).st_size
        result.bytes_total = size
        magic = fin.read(MAGIC_SIZE)
        if magic != MCAP_MAGIC:
            raise RecoveryInputError(f"{src} is not an MCAP file (it does not start with the MCAP magic)")
        try:
            fout = open(tmp, "wb")
        except OSError as exc:
            raise RecoveryError(f"cannot create {tmp}: {_describe(exc)}") from None
        try:
            _copy_records(fin, size, fout, result, progress)
            if result.message_count == 0:
                extra = "".join(f"; skipped bytes {r.start}-{r.end}: {r.reason}" for r in result.skipped[:3])
                extra += "".join(f"; {n}" for n in result.notes)
                raise RecoveryInputError(
                    f"{src}: no complete message to recover ({result.stop_reason}{extra})")
            fout.flush()
            os.fsync(fout.fileno())
            fout.close()
            os.replace(tmp, out)
        except OSError as exc:
            _discard(fout, tmp)
            raise RecoveryError(f"cannot write {tmp}: {_describe(exc)}") from None
        except BaseException:
            _discard(fout, tmp)
            raise
    if bag_metadata:
        for t in result.topics.values():
            t.message_count = result.per_topic.get(t.name, 0)
        info = BagInfo.from_times(out.name, list(result.topics.values()), result.start_ns, result.end_ns)
        result.bag_metadata, note = write_bag_metadata(out, info)
        if note:
            result.notes.append(note)
    return result


def _discard(fout, tmp: Path) -> None:
    try:
        fout.close()
    except OSError:
        pass
    try:
        tmp.unlink()
    except OSError:
        pass


class _Damage(Exception):
    """A record that cannot be used; ``end`` is where it ends if its length field fits in the file."""

    def __init__(self, text: str, end: Optional[int] = None):
        super().__init__(text)
        self.end = end


class _StrictStream(ReadDataStream):
    """A ReadDataStream that refuses short reads (mcap's returns fewer bytes silently)."""

    def read(self, length: int) -> bytes:
        if length < 0 or length > sys.maxsize:
            raise EndOfFile()
        data = super().read(length)
        if len(data) != length:
            raise EndOfFile()
        return data


@dataclass
class _Item:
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
_OPCODES = frozenset(int(o) for o in Opcode)


def _is_decompressor_error(exc: BaseException) -> bool:
    return type(exc).__module__.startswith(("zstandard", "lz4")) or "zstd" in type(exc).__name__.lower()


def _read_exact(opcode: int, body: bytes):
    """Parse one record body; the fields must use exactly ``len(body)`` bytes."""
    stream = _StrictStream(io.BytesIO(body))
    if opcode == Opcode.MESSAGE:
        rec = Message.read(stream, len(body))
    else:
        rec = {Opcode.HEADER: Header, Opcode.SCHEMA: Schema, Opcode.CHANNEL: Channel, Opcode.CHUNK: Chunk,
               Opcode.MESSAGE_INDEX: MessageIndex, Opcode.STATISTICS: Statistics, Opcode.FOOTER: Footer,
               Opcode.DATA_END: DataEnd, Opcode.CHUNK_INDEX: ChunkIndex}[opcode].read(stream)
    if stream.count != len(body):
        raise ValueError(f"its fields use {stream.count} of its {len(body)} bytes")
    return rec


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
    if chunk.compression == "none":
        chunk = Chunk(compression="", data=chunk.data, message_start_time=chunk.message_start_time,
                      message_end_time=chunk.message_end_time, uncompressed_crc=chunk.uncompressed_crc,
                      uncompressed_size=chunk.uncompressed_size)
    stream, n = get_chunk_data_stream(chunk, validate_crc=True)
    if n != chunk.uncompressed_size:
        raise ValueError(f"decompresses to {n} bytes, not the {chunk.uncompressed_size} its header says")
    data = stream.read(n) if n else b""
    verified = chunk.uncompressed_crc != 0
    records = []
    pos = 0
    while pos < n:
        if pos + _RECORD_HEADER.size > n:
            raise ValueError(f"incomplete record header at byte {pos} of its data")
        opcode, length = _RECORD_HEADER.unpack_from(data, pos)
        body_at = pos + _RECORD_HEADER.size
        if body_at + length > n:
            raise ValueError(f"{opcode_name(opcode)} record at byte {pos} of its data runs past its end")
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
            records.append(_read_exact(opcode, data[body_at:body_at + length]))
        elif not verified:
            raise ValueError(f"{opcode_name(opcode)} record at byte {pos} of its data (not allowed in a chunk)")
        pos = body_at + length
    return records, verified


def _parse_at(mm, pos: int, size: int) -> _Item:
    """The record at ``pos``, fully checked (a chunk is decompressed and its CRC checked)."""
    if pos + _RECORD_HEADER.size > size:
        raise _Damage(f"incomplete record header at byte {pos}")
    opcode, length = _RECORD_HEADER.unpack_from(mm, pos)
    name = opcode_name(opcode)
    if opcode not in _OPCODES and opcode < 0x80:  # 0x80-0xff are user records, skipped
        raise _Damage(f"no valid record at byte {pos} ({name} is not an MCAP record type)")
    end = pos + _RECORD_HEADER.size + length
    if end > size:
        raise _Damage(f"incomplete {name} record at byte {pos} "
                      f"({size - pos - _RECORD_HEADER.size} of {length} bytes on disk)")
    item = _Item(opcode, pos, end)
    if opcode not in (Opcode.HEADER, Opcode.SCHEMA, Opcode.CHANNEL, Opcode.MESSAGE, Opcode.CHUNK,
                      Opcode.MESSAGE_INDEX, Opcode.STATISTICS, Opcode.FOOTER, Opcode.DATA_END,
                      Opcode.CHUNK_INDEX):
        return item  # indexes, attachments, metadata, user records: rebuilt or not needed
    try:
        item.record = _read_exact(opcode, mm[pos + _RECORD_HEADER.size:end])
        if opcode == Opcode.CHUNK:
            item.records, item.verified = _chunk_records(item.record)
    except (McapError, ValueError, struct.error, EOFError, KeyError, UnicodeDecodeError, OverflowError) as exc:
        raise _Damage(f"damaged {name} record at bytes {pos}-{end}: {exc or type(exc).__name__}", end) from None
    except Exception as exc:  # zstandard / lz4 raise their own error types for corrupt data
        if _is_decompressor_error(exc):
            raise _Damage(f"damaged {name} record at bytes {pos}-{end}: {exc}", end) from None
        raise
    return item


def _scan(mm, start: int, size: int) -> Optional[_Item]:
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
            item = _parse_at(mm, m.start(), size)
        except _Damage:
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
        item = _parse_at(mm, pos, size)
    except _Damage:
        return False
    if item.opcode == Opcode.FOOTER:
        return mm[item.end:size] == MCAP_MAGIC
    return item.opcode in _SUMMARY_KINDS


def _indexed_messages(mm, size: int, chunk_indexes: list, start: int, end: int) -> Optional[int]:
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
                item = _parse_at(mm, offset, size)
            except _Damage:
                return None
            if item.opcode != Opcode.MESSAGE_INDEX:
                return None
            n += len(item.record.records)
    return n


def _copy_records(fin, size: int, fout, result: RecoveryResult,
                  progress: Optional[Callable[[int, int], None]]) -> None:
    writer: Optional[Writer] = None
    schema_map: dict[int, int] = {}      # input schema id -> output schema id (0 stays 0)
    channel_map: dict[int, int] = {}     # input channel id -> output channel id
    channel_topic: dict[int, str] = {}
    header = Header(profile="", library="")
    pending_schemas: dict[int, Schema] = {}
    summary_schemas: dict[int, Schema] = {}   # from the summary section (used only when needed)
    summary_channels: dict[int, Channel] = {}
    statistics: Optional[Statistics] = None
    chunk_indexes: list[ChunkIndex] = []
    summary_ok: Optional[bool] = None         # the footer's summary CRC: checked and right / wrong
    deferred: list[int] = []                  # intact chunks with messages of a channel not seen yet
    in_summary = False
    last_report = 0
    counting: Optional[SkippedRange] = None   # a skipped chunk whose message indexes follow

    def get_writer() -> Writer:
        nonlocal writer
        if writer is None:
            writer = Writer(fout, compression=CompressionType.ZSTD, index_types=IndexType.ALL,
                            use_chunking=True, use_statistics=True, use_summary_offsets=True,
                            enable_crcs=True, enable_data_crcs=True)
            library = f"{header.library}; recovered by gear_sim/{__version__}".lstrip("; ")
            writer.start(profile=header.profile, library=library)
        return writer

    def add_schema(s: Schema) -> None:
        if s.id not in schema_map and s.id != 0:
            schema_map[s.id] = get_writer().register_schema(s.name, s.encoding, s.data)

    def add_channel(c: Channel) -> None:
        if c.id in channel_map:
            return
        if c.schema_id != 0 and c.schema_id not in schema_map:
            s = pending_schemas.get(c.schema_id) or summary_schemas.get(c.schema_id)
            if s is not None:
                add_schema(s)
        sid = schema_map.get(c.schema_id, 0)
        channel_map[c.id] = get_writer().register_channel(
            topic=c.topic, message_encoding=c.message_encoding, schema_id=sid, metadata=dict(c.metadata))
        channel_topic[c.id] = c.topic
        result.per_topic.setdefault(c.topic, 0)
        if c.topic not in result.topics:
            schema = pending_schemas.get(c.schema_id) or summary_schemas.get(c.schema_id)
            result.topics[c.topic] = BagTopic(
                name=c.topic, type=schema.name if schema is not None else "",
                serialization_format=c.message_encoding,
                offered_qos_profiles=c.metadata.get("offered_qos_profiles", "[]"),
                type_description_hash=c.metadata.get("topic_type_hash", ""))

    def add_message(m: Message) -> None:
        cid = channel_map.get(m.channel_id)
        if cid is None:  # a message before its channel: not valid MCAP, cannot be kept
            result.dropped_no_channel += 1
            return
        get_writer().add_message(channel_id=cid, log_time=m.log_time, data=m.data,
                                 publish_time=m.publish_time, sequence=m.sequence)
        if result.message_count == 0 or m.log_time < result.start_ns:
            result.start_ns = m.log_time
        if m.log_time > result.end_ns:
            result.end_ns = m.log_time
        result.message_count += 1
        result.per_topic[channel_topic[m.channel_id]] += 1

    def copy_chunk(item: _Item) -> None:
        n_before = result.message_count
        for rec in item.records:
            if isinstance(rec, Message):
                add_message(rec)
        if result.message_count > n_before:
            get_writer().flush()  # keep the original chunk boundaries
            result.chunk_count += 1
            if not item.verified:
                result.unverified_chunks.append((item.start, item.end, result.message_count - n_before))

    mm = mmap.mmap(fin.fileno(), 0, access=mmap.ACCESS_READ)
    try:
        offset = MAGIC_SIZE
        pending: Optional[_Item] = None
        reason = ""
        while True:
            if progress is not None and offset - last_report >= (1 << 22):
                progress(offset, size)
                last_report = offset
            if offset == size:
                reason = ("end of the file (no footer: the recording was cut off)" if not in_summary
                          else "end of the file (the summary section has no footer)")
                break
            try:
                item = pending if pending is not None else _parse_at(mm, offset, size)
            except _Damage as damage:
                nxt = None
                if damage.end is not None:  # its length fits: does a good record follow it?
                    if damage.end == size:
                        nxt = size
                    else:
                        try:
                            nxt = _parse_at(mm, damage.end, size)
                        except _Damage:
                            nxt = None
                if nxt is None:
                    nxt = _scan(mm, offset + 1, size)
                if nxt is None:
                    reason = str(damage)
                    break
                end = nxt if isinstance(nxt, int) else nxt.start
                opcode = mm[offset]
                lost: Optional[int] = None
                if damage.end is not None and end == damage.end:
                    lost = (None if opcode == Opcode.CHUNK else 1 if opcode == Opcode.MESSAGE else 0)
                skip = SkippedRange(offset, end, str(damage), lost)
                result.skipped.append(skip)
                counting = skip if opcode == Opcode.CHUNK and lost is None and damage.end == end else None
                pending = None if isinstance(nxt, int) else nxt
                offset = end
                continue
            pending = None
            op = item.opcode
            if op == Opcode.MESSAGE_INDEX:
                if counting is not None:
                    counting.messages = (counting.messages or 0) + len(item.record.records)
            else:
                counting = None
            if op == Opcode.HEADER:
                header = item.record
            elif op == Opcode.SCHEMA:
                if in_summary:
                    summary_schemas.setdefault(item.record.id, item.record)
                else:
                    pending_schemas[item.record.id] = item.record
                    add_schema(item.record)
            elif op == Opcode.CHANNEL:
                if in_summary:
                    summary_channels.setdefault(item.record.id, item.record)
                else:
                    add_channel(item.record)
            elif op == Opcode.MESSAGE and not in_summary:
                add_message(item.record)
            elif op == Opcode.CHUNK and not in_summary:
                for rec in item.records:
                    if isinstance(rec, Schema):
                        pending_schemas[rec.id] = rec
                        add_schema(rec)
                    elif isinstance(rec, Channel):
                        add_channel(rec)
                if any(isinstance(r, Message) and r.channel_id not in channel_map for r in item.records):
                    deferred.append(item.start)  # its channel may still come (summary section)
                else:
                    copy_chunk(item)
            elif op == Opcode.STATISTICS:
                statistics = item.record
            elif op == Opcode.CHUNK_INDEX and in_summary:
                chunk_indexes.append(item.record)
            elif op == Opcode.DATA_END:
                result.complete = True
                in_summary = True
            elif op == Opcode.FOOTER:
                offset = item.end
                result.complete = True
                footer = item.record
                if footer.summary_crc != 0 and MAGIC_SIZE <= footer.summary_start <= item.start:
                    crc = zlib.crc32(mm[footer.summary_start:item.end - 4])
                    summary_ok = crc == footer.summary_crc
                reason = "footer (the file was complete)"
                break
            offset = item.end

        result.stop_offset = offset
        skipped_bytes = sum(s.end - s.start for s in result.skipped)
        result.bytes_used = offset - skipped_bytes
        if statistics is not None and summary_ok:
            result.expected_messages = int(statistics.message_count)
        if summary_ok:  # ranges skipped by scanning: count their chunks' messages from the summary's index
            for skip in result.skipped:
                if skip.messages is None:
                    skip.messages = _indexed_messages(mm, size, chunk_indexes, skip.start, skip.end)

        # chunks whose messages belong to channels not defined in the data section before them
        used_summary: set[int] = set()
        for start in deferred:
            item = _parse_at(mm, start, size)
            for rec in item.records:
                if isinstance(rec, Message) and rec.channel_id not in channel_map:
                    c = summary_channels.get(rec.channel_id)
                    if c is not None and summary_ok is not False:
                        add_channel(c)
                        used_summary.add(c.id)
            copy_chunk(item)
        if used_summary:
            how = "its CRC checks" if summary_ok else "it has no CRC to check"
            names = ", ".join(summary_channels[cid].topic for cid in sorted(used_summary))
            result.notes.append(f"the channel definitions of {names} were only in a damaged range; they were "
                                f"taken from the summary section ({how})")
        if result.dropped_no_channel:
            why = (" (the summary section that repeats the channels fails its CRC)" if summary_ok is False
                   else "")
            result.notes.append(f"{result.dropped_no_channel} messages in intact records were dropped: "
                                f"their channel was defined only in a damaged range{why}")
    finally:
        mm.close()
    result.stop_reason = reason
    if progress is not None:
        progress(size, size)
    if writer is not None and result.message_count > 0:
        writer.finish()
