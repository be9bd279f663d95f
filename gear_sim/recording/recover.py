"""Turn a recording cut off by a crash (``FILE.mcap.part``) into a valid MCAP file.

A killed writer leaves no summary and no footer, and usually a last record
that is only partly on disk, so seeking readers refuse the file.  The data
section is still a sequence of complete records up to that point.
:func:`recover` reads it as a stream, record by record, keeps every complete
record whose CRC checks (schemas, channels and messages inside chunks, and
unchunked ones), stops at the first incomplete or corrupt record, and writes
the messages into a new file with the same schemas, channel metadata, times,
sequence numbers and chunk boundaries, plus message indexes and a summary
with statistics.  The new file is written beside the output as ``.recovering``
and renamed when finished; the ``.part`` is left untouched.  Then rosbag2's
``metadata.yaml`` is written beside the output (see :mod:`.bag`), so its
folder is a bag again, unless that folder's ``metadata.yaml`` describes
another file (the result's ``notes`` say so).
"""
from __future__ import annotations

import io
import os
import struct
from dataclasses import dataclass, field
from pathlib import Path
from typing import Callable, Optional

from mcap.data_stream import ReadDataStream
from mcap.exceptions import McapError
from mcap.opcode import Opcode
from mcap.records import Channel, Chunk, Header, Message, Schema
from mcap.stream_reader import MAGIC_SIZE, breakup_chunk
from mcap.writer import CompressionType, IndexType, Writer

from gear_sim import __version__
from gear_sim.recording.bag import BagInfo, BagTopic, write_bag_metadata
from gear_sim.recording.writer import PART_SUFFIX, _describe

MCAP_MAGIC = b"\x89MCAP0\r\n"
_RECORD_HEADER = struct.Struct("<BQ")


class RecoveryError(RuntimeError):
    """Nothing could be recovered, or the output cannot be written (message says why)."""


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
        Bytes of the input that held complete records, and its size.
    stop_reason : str
        Why reading stopped (end of the data section, incomplete record, bad CRC, ...).
    complete : bool
        True if the input was in fact a finished file (footer reached).
    topics : dict[str, BagTopic]
        Per topic: type, serialization format, channel metadata and message count.
    bag_metadata : Path or None
        The ``metadata.yaml`` written beside the output (None if none was).
    notes : list[str]
        One-line notes for the user (e.g. why no ``metadata.yaml`` was written).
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
    stop_reason: str = ""
    complete: bool = False
    topics: dict[str, BagTopic] = field(default_factory=dict)
    bag_metadata: Optional[Path] = None
    notes: list[str] = field(default_factory=list)

    @property
    def duration_s(self) -> float:
        return (self.end_ns - self.start_ns) * 1e-9 if self.message_count else 0.0


def default_output(source: str | os.PathLike) -> Path:
    """``X.mcap.part`` -> ``X.mcap``; any other name -> ``<stem>.recovered.mcap``."""
    s = Path(source)
    if s.name.endswith(PART_SUFFIX) and len(s.name) > len(PART_SUFFIX):
        return s.with_name(s.name[: -len(PART_SUFFIX)])
    return s.with_name(s.stem + ".recovered.mcap")


def _opcode_name(opcode: int) -> str:
    try:
        return Opcode(opcode).name
    except ValueError:
        return f"opcode 0x{opcode:02x}"


def recover(source: str | os.PathLike, output: Optional[str | os.PathLike] = None, *,
            overwrite: bool = False,
            progress: Optional[Callable[[int, int], None]] = None,
            bag_metadata: bool = True) -> RecoveryResult:
    """Recover every complete chunk of ``source`` into ``output`` (default :func:`default_output`).

    Parameters
    ----------
    source : path
        The damaged recording (typically ``FILE.mcap.part``).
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
        raise RecoveryError(f"{src}: no such file")
    if out.resolve() == src.resolve():
        raise RecoveryError(f"output {out} is the input file; choose another output name")
    if out.exists() and not overwrite:
        raise RecoveryError(f"output {out} already exists; choose another name or overwrite it")
    tmp = out.with_name(out.name + ".recovering")
    result = RecoveryResult(source=src, output=out)

    try:
        fin = open(src, "rb")
    except OSError as exc:
        raise RecoveryError(f"cannot open {src}: {_describe(exc)}") from None
    with fin:
        size = os.fstat(fin.fileno()).st_size
        result.bytes_total = size
        magic = fin.read(MAGIC_SIZE)
        if magic != MCAP_MAGIC:
            raise RecoveryError(f"{src} is not an MCAP file (it does not start with the MCAP magic)")
        try:
            fout = open(tmp, "wb")
        except OSError as exc:
            raise RecoveryError(f"cannot create {tmp}: {_describe(exc)}") from None
        try:
            _copy_records(fin, size, fout, result, progress)
            if result.message_count == 0:
                raise RecoveryError(
                    f"{src}: no complete message to recover ({result.stop_reason})")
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


def _copy_records(fin, size: int, fout, result: RecoveryResult,
                  progress: Optional[Callable[[int, int], None]]) -> None:
    writer: Optional[Writer] = None
    schema_map: dict[int, int] = {}      # input schema id -> output schema id (0 stays 0)
    channel_map: dict[int, int] = {}     # input channel id -> output channel id
    channel_topic: dict[int, str] = {}
    header = Header(profile="", library="")
    pending_schemas: dict[int, Schema] = {}
    offset = MAGIC_SIZE
    last_report = 0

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
        if c.schema_id != 0 and c.schema_id not in schema_map and c.schema_id in pending_schemas:
            add_schema(pending_schemas[c.schema_id])
        sid = schema_map.get(c.schema_id, 0)
        channel_map[c.id] = get_writer().register_channel(
            topic=c.topic, message_encoding=c.message_encoding, schema_id=sid, metadata=dict(c.metadata))
        channel_topic[c.id] = c.topic
        result.per_topic.setdefault(c.topic, 0)
        if c.topic not in result.topics:
            schema = pending_schemas.get(c.schema_id)
            result.topics[c.topic] = BagTopic(
                name=c.topic, type=schema.name if schema is not None else "",
                serialization_format=c.message_encoding,
                offered_qos_profiles=c.metadata.get("offered_qos_profiles", "[]"),
                type_description_hash=c.metadata.get("topic_type_hash", ""))

    def add_message(m: Message) -> None:
        cid = channel_map.get(m.channel_id)
        if cid is None:  # a message before its channel: not valid MCAP, cannot be kept
            return
        get_writer().add_message(channel_id=cid, log_time=m.log_time, data=m.data,
                                 publish_time=m.publish_time, sequence=m.sequence)
        if result.message_count == 0 or m.log_time < result.start_ns:
            result.start_ns = m.log_time
        if m.log_time > result.end_ns:
            result.end_ns = m.log_time
        result.message_count += 1
        result.per_topic[channel_topic[m.channel_id]] += 1

    reason = ""
    while True:
        if progress is not None and offset - last_report >= (1 << 22):
            progress(offset, size)
            last_report = offset
        if offset == size:
            reason = "end of the file (no footer: the recording was cut off)"
            break
        if offset + _RECORD_HEADER.size > size:
            reason = f"incomplete record header at byte {offset}"
            break
        opcode, length = _RECORD_HEADER.unpack(fin.read(_RECORD_HEADER.size))
        if offset + _RECORD_HEADER.size + length > size:
            have = size - offset - _RECORD_HEADER.size
            reason = (f"incomplete {_opcode_name(opcode)} record at byte {offset} "
                      f"({have} of {length} bytes on disk)")
            break
        body = fin.read(length)
        stream = ReadDataStream(io.BytesIO(body))
        try:
            if opcode == Opcode.HEADER:
                header = Header.read(stream)
            elif opcode == Opcode.SCHEMA:
                s = Schema.read(stream)
                pending_schemas[s.id] = s
                add_schema(s)
            elif opcode == Opcode.CHANNEL:
                add_channel(Channel.read(stream))
            elif opcode == Opcode.MESSAGE:
                add_message(Message.read(stream, length))
            elif opcode == Opcode.CHUNK:
                chunk = Chunk.read(stream)
                records = breakup_chunk(chunk, validate_crc=True)
                n_before = result.message_count
                for rec in records:
                    if isinstance(rec, Schema):
                        pending_schemas[rec.id] = rec
                        add_schema(rec)
                    elif isinstance(rec, Channel):
                        add_channel(rec)
                    elif isinstance(rec, Message):
                        add_message(rec)
                if result.message_count > n_before:
                    get_writer().flush()  # keep the original chunk boundaries
                    result.chunk_count += 1
            elif opcode == Opcode.DATA_END:
                offset += _RECORD_HEADER.size + length
                result.complete = True
                reason = "end of the data section (the file was complete)"
                break
            elif opcode == Opcode.FOOTER:
                offset += _RECORD_HEADER.size + length
                result.complete = True
                reason = "footer (the file was complete)"
                break
            # message indexes, chunk indexes, attachments, metadata...: rebuilt or not needed
        except (McapError, ValueError, struct.error, EOFError) as exc:
            reason = f"damaged {_opcode_name(opcode)} record at byte {offset}: {exc}"
            break
        except Exception as exc:  # zstandard raises its own error type for corrupt data
            if type(exc).__module__.startswith("zstandard") or "zstd" in type(exc).__name__.lower():
                reason = f"damaged {_opcode_name(opcode)} record at byte {offset}: {exc}"
                break
            raise
        offset += _RECORD_HEADER.size + length
    result.bytes_used = offset
    result.stop_reason = reason
    if progress is not None:
        progress(size, size)
    if writer is not None and result.message_count > 0:
        writer.finish()
