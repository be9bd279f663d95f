"""Reading recorded sessions back: summary, raw messages, decoded messages.

Built on ``mcap.reader`` with CRC validation: the chunk CRCs (mcap checks
them as it reads each chunk) and the summary CRC (mcap's reader does not check
it: :func:`check_summary_crc` does, before the summary is believed).  Damage
raises :class:`BagReadError` naming the record and its byte offset, with the
command that rebuilds a valid file from the intact chunks.  Decoding uses rclpy's
``deserialize_message`` with the Python class of the recorded type, so it
needs the ROS 2 Python packages of the types (std_msgs, rosgraph_msgs, ...).
Reading raw messages and summaries needs no ROS.
"""
from __future__ import annotations

import importlib
import inspect
import os
import struct
import zlib
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Iterable, Iterator, Optional

from mcap.exceptions import McapError
from mcap.reader import SeekingReader, make_reader
from mcap.stream_reader import MAGIC_SIZE, breakup_chunk
from mcap.data_stream import ReadDataStream
from mcap.opcode import Opcode
from mcap.records import Chunk
from mcap.writer import MCAP0_MAGIC as MCAP_MAGIC

from gear_sim.recording.qos import QosRecord, parse_offered_qos
from gear_sim.recording.writer import PART_SUFFIX


# mcap 1.6 renamed the inclusive lower time bound from start_time to starting_at
_START_KEYWORD = ("starting_at" if "starting_at" in inspect.signature(SeekingReader.iter_messages).parameters
                  else "start_time")


class BagReadError(RuntimeError):
    """A recording cannot be read (missing, not MCAP, no summary, ...)."""


@dataclass(frozen=True)
class TopicSummary:
    """One recorded topic."""

    topic: str
    type_name: str
    channel_id: int
    message_count: int
    offered_qos: tuple[QosRecord, ...]
    offered_qos_text: str
    type_hash: str
    schema_encoding: str
    schema_text: str


@dataclass(frozen=True)
class BagSummary:
    """The summary section of a recording (times in ns since the Unix epoch)."""

    path: Path
    profile: str
    library: str
    message_count: int
    start_ns: int
    end_ns: int
    topics: dict[str, TopicSummary]

    @property
    def duration_s(self) -> float:
        return (self.end_ns - self.start_ns) * 1e-9 if self.message_count else 0.0


@dataclass(frozen=True)
class RecordedMessage:
    """One message as stored: topic, type, times (ns), publisher sequence, CDR bytes."""

    topic: str
    type_name: str
    log_time_ns: int
    publish_time_ns: int
    sequence: int
    data: bytes


def _open(path: str | os.PathLike):
    p = Path(path)
    if not p.is_file():
        raise BagReadError(f"{p}: no such file")
    return p, open(p, "rb")


#: the footer record: opcode, length, summary_start, summary_offset_start, summary_crc
_FOOTER_SIZE = 1 + 8 + 8 + 8 + 4


def _recover_hint(p: Path) -> str:
    return f"'gear-sim recover {p} -o FIXED.mcap' writes a valid file of every intact chunk, skipping the damaged ones"


def opcode_name(opcode: int) -> str:
    """The record type's name (``CHUNK``), or ``opcode 0x..`` for a byte that is no record type."""
    try:
        return Opcode(opcode).name
    except ValueError:
        return f"opcode 0x{opcode:02x}"


def check_complete(p: Path, f) -> None:
    """Check that ``f`` is an MCAP file that is all there: the magic at both ends and a footer.

    A file cut off (a copy interrupted, a full disk, a kill) makes mcap's seeking reader read
    the last bytes as a footer and report a nonsense record length; this names the byte where
    the file is cut off or damaged instead. Leaves ``f`` at offset 0.

    Raises
    ------
    BagReadError : empty, not MCAP, or cut off / damaged (with the record and byte offset and
    the ``gear-sim recover`` command).
    """
    size = os.fstat(f.fileno()).st_size
    if size == 0:
        raise BagReadError(f"{p}: empty file (0 bytes): not an MCAP recording")
    f.seek(0)
    head = f.read(MAGIC_SIZE)
    f.seek(0)
    if not MCAP_MAGIC.startswith(head):
        raise BagReadError(f"{p}: not an MCAP file (it does not start with the MCAP magic)")
    if size < MAGIC_SIZE:
        raise BagReadError(f"{p}: cut off at byte {size}: the file ends inside the MCAP magic; "
                           "not a usable recording")
    f.seek(size - MAGIC_SIZE)
    tail = f.read(MAGIC_SIZE)
    footer_at = size - MAGIC_SIZE - _FOOTER_SIZE
    footer = b""
    if footer_at >= MAGIC_SIZE:
        f.seek(footer_at)
        footer = f.read(_FOOTER_SIZE)
    if (tail == MCAP_MAGIC and len(footer) == _FOOTER_SIZE and footer[0] == Opcode.FOOTER
            and struct.unpack_from("<Q", footer, 1)[0] == _FOOTER_SIZE - 9):
        f.seek(0)
        return
    # find where: walk the record headers from the start
    pos = MAGIC_SIZE
    where = f"at byte {size}: the file ends after a complete record but has no footer"
    while pos < size:
        f.seek(pos)
        rec = f.read(9)
        if len(rec) < 9:
            where = f"at byte {pos}: the file ends inside a record header ({len(rec)} of 9 bytes)"
            break
        opcode, length = struct.unpack("<BQ", rec)
        if opcode == 0 or 0x10 <= opcode < 0x80:
            where = f"at byte {pos}: no valid record there ({opcode_name(opcode)})"
            break
        if pos + 9 + length > size:
            where = (f"at byte {pos}: the file ends inside a {opcode_name(opcode)} record "
                     f"({size - pos - 9} of its {length} bytes are there)")
            break
        if opcode == Opcode.FOOTER:
            where = f"at byte {pos + 9 + length}: the footer is not followed by the closing MCAP magic"
            break
        pos += 9 + length
    f.seek(0)
    raise BagReadError(f"{p}: cut off or damaged {where}; {_recover_hint(p)}")


def check_summary_crc(p: Path, f) -> None:
    """Check the footer's summary CRC (crc32 of the summary section and the footer up to the CRC).

    Does nothing for a file without a footer, a summary or a summary CRC (the reader
    reports those itself); leaves ``f`` at offset 0.

    Raises
    ------
    BagReadError : the CRC does not match, naming the byte range of the summary.
    """
    size = os.fstat(f.fileno()).st_size
    footer_at = size - MAGIC_SIZE - _FOOTER_SIZE
    if footer_at < MAGIC_SIZE:
        return
    f.seek(footer_at)
    footer = f.read(_FOOTER_SIZE)
    f.seek(0)
    if len(footer) != _FOOTER_SIZE or footer[0] != Opcode.FOOTER:
        return
    summary_start, _, stored = struct.unpack_from("<QQI", footer, 9)
    if stored == 0 or summary_start == 0:
        return
    if not MAGIC_SIZE <= summary_start <= footer_at:
        raise BagReadError(f"{p}: damaged footer at byte {footer_at}: summary start {summary_start} is outside "
                           f"the file; {_recover_hint(p)}")
    f.seek(summary_start)
    crc = zlib.crc32(f.read(footer_at - summary_start))
    f.seek(0)
    crc = zlib.crc32(footer[:_FOOTER_SIZE - 4], crc)
    if crc != stored:
        raise BagReadError(f"{p}: damaged: the summary section (bytes {summary_start}-{footer_at + _FOOTER_SIZE}) "
                           f"fails its CRC check (stored {stored:#010x}, computed {crc:#010x}); {_recover_hint(p)}")


def _damaged_chunk(p: Path, f, summary) -> Optional[str]:
    """Which indexed chunk fails to decompress or its CRC, as text with its byte offset (None if none)."""
    for ci in sorted(summary.chunk_indexes, key=lambda c: c.chunk_start_offset):
        f.seek(ci.chunk_start_offset)
        try:
            opcode = f.read(1)[0]
            length = struct.unpack("<Q", f.read(8))[0]
            if opcode != Opcode.CHUNK or length != ci.chunk_length - 9:
                return f"the chunk record at byte {ci.chunk_start_offset} is not where the index says"
            chunk = Chunk.read(ReadDataStream(f))
            breakup_chunk(chunk, validate_crc=True)
        except Exception as exc:
            return f"the chunk at bytes {ci.chunk_start_offset}-{ci.chunk_start_offset + ci.chunk_length} ({exc})"
    return None


def read_summary(path: str | os.PathLike) -> BagSummary:
    """The summary of a finished recording.

    Raises
    ------
    BagReadError
        If the file is missing, not MCAP, or has no summary (e.g. a ``.part``
        left by a killed recorder: see ``gear-sim recover``).
    """
    p, f = _open(path)
    with f:
        check_complete(p, f)
        check_summary_crc(p, f)
        try:
            reader = make_reader(f, validate_crcs=True)
            header = reader.get_header()
            summary = reader.get_summary()
        except (McapError, ValueError, EOFError) as exc:
            hint = ""
            if p.name.endswith(PART_SUFFIX) or "footer" in str(exc).lower() or "magic" in str(exc).lower():
                hint = " (if it is a recording that was cut off, run 'gear-sim recover' on it)"
            raise BagReadError(f"{p}: cannot read the MCAP summary: {exc}{hint}") from None
        if summary is None or summary.statistics is None:
            raise BagReadError(f"{p}: the file has no summary with statistics "
                               "(if it is a recording that was cut off, run 'gear-sim recover' on it)")
        stats = summary.statistics
        topics: dict[str, TopicSummary] = {}
        for cid, ch in summary.channels.items():
            schema = summary.schemas.get(ch.schema_id)
            qos_text = ch.metadata.get("offered_qos_profiles", "")
            try:
                offered = tuple(parse_offered_qos(qos_text))
            except ValueError:
                offered = ()
            topics[ch.topic] = TopicSummary(
                topic=ch.topic,
                type_name=schema.name if schema else "",
                channel_id=cid,
                message_count=int(stats.channel_message_counts.get(cid, 0)),
                offered_qos=offered,
                offered_qos_text=qos_text,
                type_hash=ch.metadata.get("topic_type_hash", ""),
                schema_encoding=schema.encoding if schema else "",
                schema_text=schema.data.decode("utf-8", "replace") if schema else "",
            )
        return BagSummary(path=p, profile=header.profile, library=header.library,
                          message_count=int(stats.message_count),
                          start_ns=int(stats.message_start_time), end_ns=int(stats.message_end_time),
                          topics=topics)


def iter_messages(path: str | os.PathLike, topics: Optional[Iterable[str]] = None, *,
                  start_ns: Optional[int] = None, log_time_order: bool = True) -> Iterator[RecordedMessage]:
    """Yield the stored messages (optionally of some topics, from ``start_ns`` on), CRCs checked.

    Raises
    ------
    BagReadError
        If the file cannot be read.
    """
    p, f = _open(path)
    with f:
        check_complete(p, f)
        check_summary_crc(p, f)
        reader = make_reader(f, validate_crcs=True)
        wanted = None if topics is None else list(topics)
        bounds = {}
        if start_ns is not None:
            bounds = {_START_KEYWORD: int(start_ns)}
        try:
            for schema, channel, message in reader.iter_messages(
                    topics=wanted, log_time_order=log_time_order, **bounds):
                yield RecordedMessage(channel.topic, schema.name if schema else "", message.log_time,
                                      message.publish_time, message.sequence, message.data)
        except Exception as exc:  # McapError, a decompressor's own error (zstandard.ZstdError), EOFError, ...
            where = None
            try:
                summary = reader.get_summary() if isinstance(reader, SeekingReader) else None
                where = _damaged_chunk(p, f, summary) if summary is not None else None
            except Exception:
                pass
            if where is not None:
                raise BagReadError(f"{p}: damaged: {where}; {_recover_hint(p)}") from None
            raise BagReadError(f"{p}: cannot read messages: {exc}") from None


_classes: dict[str, Any] = {}


def message_class(type_name: str) -> Any:
    """The Python class of ``pkg/msg/Type`` (imports ``pkg.msg``).

    Raises
    ------
    BagReadError
        If the module or class is not installed.
    """
    cls = _classes.get(type_name)
    if cls is None:
        parts = type_name.split("/")
        if len(parts) == 2:
            parts = [parts[0], "msg", parts[1]]
        if len(parts) != 3 or not all(parts):
            raise BagReadError(f"type name {type_name!r} is not of the form 'package/msg/Type'")
        try:
            module = importlib.import_module(f"{parts[0]}.{parts[1]}")
            cls = getattr(module, parts[2])
        except (ImportError, AttributeError) as exc:
            raise BagReadError(f"no Python class for {type_name}: {exc}") from None
        _classes[type_name] = cls
    return cls


def decode(message: RecordedMessage) -> Any:
    """Deserialize a recorded message with rclpy (needs the type's Python package)."""
    from rclpy.serialization import deserialize_message

    return deserialize_message(message.data, message_class(message.type_name))


def iter_decoded(path: str | os.PathLike, topics: Optional[Iterable[str]] = None) -> Iterator[tuple[RecordedMessage, Any]]:
    """Yield ``(RecordedMessage, decoded ROS message)`` pairs in log-time order."""
    for m in iter_messages(path, topics):
        yield m, decode(m)
