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

Records are parsed, chunks opened and the new file written by the mcap library;
the walk that goes on past damage (:mod:`.salvage`) is not in it.

The messages are written into a new file with the same schemas, channel
metadata, times, sequence numbers and chunk boundaries, plus message indexes
and a summary with statistics. The new file is written beside the output as
``.recovering`` and renamed when finished; the input is left untouched.  Then
rosbag2's ``metadata.yaml`` is written beside the output (see :mod:`.bag`), so
its folder is a bag again, unless that folder's ``metadata.yaml`` describes
another file (the result's ``notes`` say so).
"""
from __future__ import annotations

import contextlib
import mmap
import os
from pathlib import Path
from typing import Callable, Optional

from mcap.opcode import Opcode
from mcap.records import Channel, ChunkIndex, Header, Message, Schema, Statistics
from mcap.stream_reader import MAGIC_SIZE
from mcap.writer import MCAP0_MAGIC as MCAP_MAGIC
from mcap.writer import CompressionType, IndexType, Writer

from gear_sim import __version__
from gear_sim.storage.bag import BagInfo, BagTopic, write_bag_metadata
from gear_sim.storage.integrity import summary_crc
from gear_sim.storage.salvage import Damage, Item, RecoveryResult, SkippedRange, indexed_messages, parse_at, scan
from gear_sim.storage.partfile import PART_SUFFIX
from gear_sim.storage.partfile import describe as _describe



class RecoveryError(RuntimeError):
    """Nothing could be recovered, or the output cannot be written (message says why)."""


class RecoveryInputError(RecoveryError):
    """The input cannot be recovered (missing, not MCAP, no complete message) or the output exists: bad
    input, not a failure while running."""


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
    with contextlib.suppress(OSError):
        fout.close()
    with contextlib.suppress(OSError):
        tmp.unlink()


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
            result.topics[c.topic] = BagTopic.of_channel(c.topic, schema.name if schema is not None else "",
                                                         c.message_encoding, c.metadata)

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

    def copy_chunk(item: Item) -> None:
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
        pending: Optional[Item] = None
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
                item = pending if pending is not None else parse_at(mm, offset, size)
            except Damage as damage:
                nxt = None
                if damage.end is not None:  # its length fits: does a good record follow it?
                    if damage.end == size:
                        nxt = size
                    else:
                        try:
                            nxt = parse_at(mm, damage.end, size)
                        except Damage:
                            nxt = None
                if nxt is None:
                    nxt = scan(mm, offset + 1, size)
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
                    summary_ok = summary_crc(mm, footer.summary_start, item.start) == footer.summary_crc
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
                    skip.messages = indexed_messages(mm, size, chunk_indexes, skip.start, skip.end)

        # chunks whose messages belong to channels not defined in the data section before them
        used_summary: set[int] = set()
        for start in deferred:
            item = parse_at(mm, start, size)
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
