"""Reading recorded sessions back: summary, raw messages, decoded messages.

The summary and header come from ``mcap.reader`` once :mod:`.integrity` has
checked that the file is whole and its summary CRC holds (mcap's reader does
not check that CRC); messages come chunk by chunk from :mod:`.chunks` (each
chunk CRC-checked by mcap's ``get_chunk_data_stream``; see there for why not
through ``mcap.reader``), or from mcap's own reader for a file without chunk
indexes.  Damage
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
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Iterable, Iterator, NamedTuple, Optional

import numpy as np

from mcap.exceptions import McapError
from mcap.reader import SeekingReader, make_reader

from gear_sim.storage.chunks import Block, ChunkDamage, iter_blocks
from gear_sim.storage.integrity import BagReadError, check_complete, check_summary_crc, recover_hint
from gear_sim.qos import QosRecord, parse_offered_qos


# mcap 1.6 renamed the inclusive lower time bound from start_time to starting_at
_START_KEYWORD = ("starting_at" if "starting_at" in inspect.signature(SeekingReader.iter_messages).parameters
                  else "start_time")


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


class RecordedMessage(NamedTuple):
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
        summary = _summary_of(p, f)
        if summary.statistics is None:
            raise BagReadError(f"{p}: the file has no summary with statistics; {recover_hint(p)}")
        header = _header_of(p, f)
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


def _legacy_iter(p: Path, f, wanted, start_ns, log_time_order) -> Iterator[RecordedMessage]:
    """mcap's own reader, for a file whose summary has no chunk index (messages outside chunks)."""
    reader = make_reader(f, validate_crcs=True)
    bounds = {} if start_ns is None else {_START_KEYWORD: int(start_ns)}
    try:
        for schema, channel, message in reader.iter_messages(
                topics=wanted, log_time_order=log_time_order, **bounds):
            yield RecordedMessage(channel.topic, schema.name if schema else "", message.log_time,
                                  message.publish_time, message.sequence, message.data)
    except Exception as exc:  # McapError, a decompressor's own error (zstandard.ZstdError), EOFError, ...
        raise BagReadError(f"{p}: cannot read messages: {exc}; {recover_hint(p)}") from None


def _blocks(p: Path, f, summary, channels, *, start_ns=None, log_time_order=True):
    """:func:`gear_sim.storage.chunks.iter_blocks`, damage as :class:`BagReadError` with the recover hint."""
    try:
        yield from iter_blocks(f, summary, channels, start_ns=start_ns, log_time_order=log_time_order)
    except ChunkDamage as exc:
        raise BagReadError(f"{p}: damaged: {exc}; {recover_hint(p)}") from None
    except OSError as exc:
        raise BagReadError(f"{p}: cannot read messages: {exc}") from None


def _summary_of(p: Path, f):
    """The checked (complete, summary CRC) mcap summary of an open file."""
    check_complete(p, f)
    check_summary_crc(p, f)
    try:
        summary = make_reader(f, validate_crcs=True).get_summary()
    except (McapError, ValueError, EOFError, struct.error) as exc:
        raise BagReadError(f"{p}: cannot read the MCAP summary: {exc}; {recover_hint(p)}") from None
    if summary is None:
        raise BagReadError(f"{p}: the file has no summary section; {recover_hint(p)}")
    return summary


def _header_of(p: Path, f):
    """The header record of a checked file (mcap's reader)."""
    try:
        return make_reader(f).get_header()
    except (McapError, ValueError, EOFError, struct.error) as exc:
        raise BagReadError(f"{p}: cannot read the MCAP header: {exc}; {recover_hint(p)}") from None


def _wanted_channels(summary, topics: Optional[Iterable[str]]) -> dict[int, tuple[str, str]]:
    """channel id -> (topic, type name) of the channels to read."""
    wanted = None if topics is None else set(topics)
    out = {}
    for cid, ch in summary.channels.items():
        if wanted is None or ch.topic in wanted:
            schema = summary.schemas.get(ch.schema_id)
            out[cid] = (ch.topic, schema.name if schema else "")
    return out


def _iter_selected(p: Path, f, summary, wanted: Optional[Iterable[str]], start_ns: Optional[int],
                   log_time_order: bool) -> Iterator[RecordedMessage]:
    if not summary.chunk_indexes and (summary.statistics is None or summary.statistics.message_count):
        yield from _legacy_iter(p, f, None if wanted is None else list(wanted), start_ns, log_time_order)
        return
    channels = _wanted_channels(summary, wanted)
    names = {cid: t for cid, (t, _) in channels.items()}
    types = {cid: ty for cid, (_, ty) in channels.items()}
    for b in _blocks(p, f, summary, channels, start_ns=start_ns, log_time_order=log_time_order):
        buf = b.buf
        cids = b.channel_id.tolist()
        datas = [buf[a:e] for a, e in zip(b.data_start.tolist(), b.data_end.tolist())]
        yield from map(RecordedMessage, map(names.__getitem__, cids), map(types.__getitem__, cids),
                       b.log_ns.tolist(), b.pub_ns.tolist(), b.seq.tolist(), datas)


def iter_messages(path: str | os.PathLike, topics: Optional[Iterable[str]] = None, *,
                  start_ns: Optional[int] = None, log_time_order: bool = True) -> Iterator[RecordedMessage]:
    """Yield the stored messages (optionally of some topics, from ``start_ns`` on), CRCs checked.

    ``log_time_order`` False yields them in file order (chunk by chunk, as written).

    Raises
    ------
    BagReadError
        If the file cannot be read, or a chunk is damaged (naming its byte range).
    """
    p, f = _open(path)
    with f:
        summary = _summary_of(p, f)
        yield from _iter_selected(p, f, summary, topics, start_ns, log_time_order)


@dataclass
class TopicColumns:
    """The decoded messages of one numeric topic, in log-time order.

    Attributes
    ----------
    topic, type_name : the recorded topic and ``pkg/msg/Type``.
    log_ns : int64 (n,), receive times at the recorder, ns since the Unix epoch.
    pub_ns : int64 (n,), source times (publisher side), ns since the Unix epoch.
    seq : int64 (n,), publisher sequence numbers (0 when the middleware gave none).
    values : float64 (n, m); Float64 -> m = 1, Clock -> seconds (m = 1), Float64MultiArray -> its
        data (see :mod:`gear_sim.storage.cdr`; rows shorter than the longest are NaN-padded).
    label : the layout label of the first Float64MultiArray message that has one, else None.
    labels : the column names (``label`` split at its commas).
    """

    topic: str
    type_name: str
    log_ns: np.ndarray
    pub_ns: np.ndarray
    seq: np.ndarray
    values: np.ndarray
    label: Optional[str]

    def __len__(self) -> int:
        return len(self.log_ns)

    @property
    def labels(self) -> tuple[str, ...]:
        """The column names: ``label`` split at its commas, else ``data`` (one column) or ``c0, c1, ...``."""
        if self.label:
            return tuple(s.strip() for s in self.label.split(","))
        width = self.values.shape[1]
        return ("data",) if width == 1 else tuple(f"c{i}" for i in range(width))

    def column(self, label: str) -> np.ndarray:
        """The column called ``label``, shape (n,); KeyError naming the labels if absent."""
        labels = self.labels
        try:
            return self.values[:, labels.index(label)]
        except ValueError:
            raise KeyError(f"{self.topic} has no column {label!r}; columns: {list(labels)}") from None


def read_columns(path: str | os.PathLike, topics: Optional[Iterable[str]] = None) -> dict[str, TopicColumns]:
    """Decode every message of the numeric topics (``Float64``, ``Float64MultiArray``, ``Clock``) into arrays.

    CRCs are checked as by :func:`iter_messages`; decoding is vectorised per chunk
    (:func:`gear_sim.storage.cdr.decode_values`).  ``topics`` None reads every topic
    of a numeric type; a named topic of another type is refused.

    Raises
    ------
    BagReadError : unreadable or damaged file, a message that is not valid CDR of its type,
        or a named topic that is not numeric.
    """
    from gear_sim.storage.cdr import NUMERIC_TYPES, CdrError, decode_values

    p, f = _open(path)
    with f:
        summary = _summary_of(p, f)
        channels = _wanted_channels(summary, topics)
        if topics is None:
            channels = {c: v for c, v in channels.items() if v[1] in NUMERIC_TYPES}
        else:
            bad = sorted(t for t, ty in channels.values() if ty not in NUMERIC_TYPES)
            if bad:
                raise BagReadError(f"{p}: topics {', '.join(bad)} are not of a numeric type "
                                   f"({', '.join(NUMERIC_TYPES)})")
        parts: dict[int, list] = {c: [] for c in channels}
        if summary.chunk_indexes:
            blocks = _blocks(p, f, summary, channels)
        else:  # messages outside chunks (not what the recorder writes): one block of them all
            blocks = [_block_of(list(_iter_selected(p, f, summary, [t for t, _ in channels.values()], None, True)),
                                {t: c for c, (t, _) in channels.items()})]
        for b in blocks:
            raw = np.frombuffer(b.buf, np.uint8)
            for cid in np.unique(b.channel_id).tolist():
                rows = np.flatnonzero(b.channel_id == cid)
                topic, type_name = channels[cid]
                try:
                    v = decode_values(type_name, raw, b.data_start[rows], b.data_end[rows])
                except CdrError as exc:
                    raise BagReadError(f"{p}: a message on {topic} is not valid CDR: {exc}") from None
                parts[cid].append((b.log_ns[rows], b.pub_ns[rows], b.seq[rows], v))
    out: dict[str, TopicColumns] = {}
    for cid, (topic, type_name) in channels.items():
        ps = parts[cid]
        width = max([v.values.shape[1] for *_, v in ps] + [1])
        vals = [v.values if v.values.shape[1] == width else
                np.pad(v.values, ((0, 0), (0, width - v.values.shape[1])), constant_values=np.nan) for *_, v in ps]
        label = next((v.label for *_, v in ps if v.label is not None), None)
        cat = (lambda i: np.concatenate([x[i] for x in ps]).astype(np.int64) if ps else np.empty(0, np.int64))
        out[topic] = TopicColumns(topic, type_name, cat(0), cat(1), cat(2),
                                  np.concatenate(vals) if vals else np.empty((0, 1)), label)
    return out


def _block_of(messages: list[RecordedMessage], channel_of: dict[str, int]) -> Block:
    ends = np.cumsum([len(m.data) for m in messages], dtype=np.int64)
    ints = (lambda xs: np.asarray(xs, dtype=np.int64))
    return Block(b"".join(m.data for m in messages), ints([channel_of[m.topic] for m in messages]),
                 ints([m.sequence for m in messages]), ints([m.log_time_ns for m in messages]),
                 ints([m.publish_time_ns for m in messages]), ends - ints([len(m.data) for m in messages]), ends)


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
