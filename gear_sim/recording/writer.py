"""A crash-safe MCAP writer for ROS 2 sessions, in the format rosbag2 writes.

:class:`McapSessionWriter` wraps ``mcap.writer.Writer``:

- profile ``ros2``; one ``ros2msg`` schema per type (see :mod:`.schemas`);
  channels with ``message_encoding`` ``cdr`` and metadata
  ``offered_qos_profiles`` (see :mod:`.qos`) and ``topic_type_hash``;
- zstd-compressed chunks with message indexes, a summary with statistics,
  chunk indexes and summary offsets, and CRCs (chunk, data section, summary);
- data goes to ``FILE.mcap.part``; :meth:`~McapSessionWriter.close` finishes
  the summary, fsyncs and renames it to ``FILE.mcap``.  A killed process
  leaves the ``.part`` (see :mod:`.recover`);
- the open chunk is closed and written out (``Writer.flush()``) at least
  every ``flush_interval_s`` (checked on every message and by
  :meth:`~McapSessionWriter.flush_if_due`), so a SIGKILL loses at most that
  much data plus the time the process took to notice;
- every failing write (disk full, I/O error) raises :class:`RecordingError`
  naming the file and the cause; after that the writer refuses further
  writes and never renames the ``.part`` to a final name.

Not thread-safe: call it from one thread (the recorder node's executor).
"""
from __future__ import annotations

import errno
import os
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Optional

import mcap
from mcap.writer import LIBRARY_IDENTIFIER, CompressionType, IndexType, Writer

from gear_sim import __version__
from gear_sim.recording.schemas import SchemaText, build_schema
from gear_sim.recording.typehash import type_hash_or_empty

if not hasattr(Writer, "flush"):  # pragma: no cover - depends on the installed mcap
    raise ImportError("gear_sim.recording needs mcap >= 1.5 (Writer.flush); "
                      f"installed: {getattr(mcap, '__version__', 'unknown')}")

PART_SUFFIX = ".part"
PROFILE = "ros2"
MESSAGE_ENCODING = "cdr"
#: default chunk size limit in bytes (a chunk is also closed at every flush)
DEFAULT_CHUNK_SIZE = 1024 * 1024
#: default maximum time between flushes, s
DEFAULT_FLUSH_INTERVAL_S = 0.25


class RecordingError(RuntimeError):
    """A recording file could not be created or written (message names the file and the cause)."""


def part_path_for(path: str | os.PathLike) -> Path:
    """``FILE.mcap`` -> ``FILE.mcap.part``."""
    p = Path(path)
    return p.with_name(p.name + PART_SUFFIX)


def _describe(exc: OSError) -> str:
    name = errno.errorcode.get(exc.errno, "") if exc.errno else ""
    text = exc.strerror or str(exc)
    return f"{text} ({name})" if name else text


@dataclass
class ChannelRecord:
    """What the writer knows about one channel."""

    channel_id: int
    topic: str
    type_name: str
    schema_id: int
    metadata: dict[str, str]
    message_count: int = 0


@dataclass
class WriterStats:
    """Counts kept while writing."""

    message_count: int = 0
    flush_count: int = 0
    first_log_time_ns: Optional[int] = None
    last_log_time_ns: Optional[int] = None
    per_topic: dict[str, int] = field(default_factory=dict)


class McapSessionWriter:
    """Write one ROS 2 session to ``path`` (via ``path.part``), rosbag2-compatible.

    Parameters
    ----------
    path : str or PathLike
        Final file name, e.g. ``session.mcap``.  Its ``.part`` is written first.
    chunk_size : int
        Uncompressed size in bytes above which a chunk is closed early (> 0).
    compression : {"zstd", "none"}
        Chunk compression.
    flush_interval_s : float
        Longest time in seconds between flushes of the open chunk (> 0).
    overwrite : bool
        Replace an existing ``path`` / ``path.part``; otherwise they are an error.

    Raises
    ------
    RecordingError
        If the file cannot be created or its header cannot be written.
    ValueError
        For an out-of-range parameter (the message names it).
    """

    def __init__(self, path: str | os.PathLike, *, chunk_size: int = DEFAULT_CHUNK_SIZE,
                 compression: str = "zstd", flush_interval_s: float = DEFAULT_FLUSH_INTERVAL_S,
                 overwrite: bool = False) -> None:
        if not (isinstance(chunk_size, int) and chunk_size > 0):
            raise ValueError(f"chunk_size must be an integer > 0 bytes, got {chunk_size!r}")
        if not (flush_interval_s > 0 and flush_interval_s < float("inf")):
            raise ValueError(f"flush_interval_s must be a finite number > 0 s, got {flush_interval_s!r}")
        kinds = {"zstd": CompressionType.ZSTD, "none": CompressionType.NONE}
        if compression not in kinds:
            raise ValueError(f"compression must be one of {sorted(kinds)}, got {compression!r}")
        self.path = Path(path)
        if self.path.name.endswith(PART_SUFFIX):
            raise ValueError(f"path must be the final file name, not a {PART_SUFFIX} file: {self.path}")
        self.part_path = part_path_for(self.path)
        self.flush_interval_s = float(flush_interval_s)
        self.stats = WriterStats()
        self._channels: dict[int, ChannelRecord] = {}
        self._channel_by_topic: dict[str, int] = {}
        self._schema_ids: dict[str, int] = {}
        self._failed: Optional[RecordingError] = None
        self._closed = False

        for p in (self.path, self.part_path):
            if p.exists() and not overwrite:
                hint = (" (a partial recording: turn it into a valid file with 'gear-sim recover')"
                        if p == self.part_path else "")
                raise RecordingError(f"{p} already exists{hint}; choose another name or overwrite it")
        if not self.path.parent.is_dir():
            raise RecordingError(f"cannot create {self.part_path}: folder {self.path.parent} does not exist")
        try:
            self._stream = open(self.part_path, "wb")
        except OSError as exc:
            raise RecordingError(f"cannot create {self.part_path}: {_describe(exc)}") from None
        self._writer = Writer(self._stream, chunk_size=chunk_size, compression=kinds[compression],
                              index_types=IndexType.ALL, repeat_channels=True, repeat_schemas=True,
                              use_chunking=True, use_statistics=True, use_summary_offsets=True,
                              enable_crcs=True, enable_data_crcs=True)
        self._guard(lambda: (self._writer.start(profile=PROFILE,
                                                library=f"gear_sim/{__version__}; {LIBRARY_IDENTIFIER}"),
                             self._stream.flush()), "write the file header")
        self._last_flush = time.monotonic()

    # -- error handling -------------------------------------------------
    def _guard(self, action, what: str):
        if self._failed is not None:
            raise self._failed
        if self._closed:
            raise RecordingError(f"{self.part_path}: the writer is closed")
        try:
            return action()
        except OSError as exc:
            self._failed = RecordingError(f"cannot {what} to {self.part_path}: {_describe(exc)}")
            raise self._failed from None

    @property
    def failed(self) -> Optional[RecordingError]:
        """The error that stopped the writer, if any."""
        return self._failed

    # -- channels -------------------------------------------------------
    def add_channel(self, topic: str, type_name: str, *, offered_qos_profiles: str = "[]",
                    type_hash: Optional[str] = None, schema: Optional[SchemaText] = None) -> int:
        """Register a topic; returns its channel id.

        Parameters
        ----------
        topic : str
            Fully qualified topic name.
        type_name : str
            ``pkg/msg/Type``.
        offered_qos_profiles : str
            rosbag2's YAML of the publishers' QoS (see :func:`gear_sim.recording.qos.to_yaml`).
        type_hash : str, optional
            ``RIHS01_...``; default: read from the installed type description.
        schema : SchemaText, optional
            Default: :func:`gear_sim.recording.schemas.build_schema` of ``type_name``.

        Raises
        ------
        InterfaceNotFoundError
            If no schema is given and the type's interface files are not installed.
        ValueError
            If the topic is already registered.
        """
        if topic in self._channel_by_topic:
            raise ValueError(f"topic {topic!r} is already registered")
        schema_id = self._schema_ids.get(type_name)
        if schema_id is None:
            s = schema if schema is not None else build_schema(type_name)
            schema_id = self._guard(lambda: self._writer.register_schema(s.name, s.encoding, s.data),
                                    "write a schema")
            self._schema_ids[type_name] = schema_id
        if type_hash is None:
            type_hash = type_hash_or_empty(type_name)
        metadata = {"offered_qos_profiles": offered_qos_profiles, "topic_type_hash": type_hash}
        channel_id = self._guard(lambda: self._writer.register_channel(
            topic=topic, message_encoding=MESSAGE_ENCODING, schema_id=schema_id, metadata=metadata),
            "write a channel")
        self._channels[channel_id] = ChannelRecord(channel_id, topic, type_name, schema_id, metadata)
        self._channel_by_topic[topic] = channel_id
        self.stats.per_topic[topic] = 0
        return channel_id

    def channel_id(self, topic: str) -> Optional[int]:
        """The channel id of a registered topic, else None."""
        return self._channel_by_topic.get(topic)

    @property
    def channels(self) -> dict[int, ChannelRecord]:
        return dict(self._channels)

    # -- messages -------------------------------------------------------
    def write(self, channel_id: int, data: bytes, log_time_ns: int, publish_time_ns: int,
              sequence: int = 0) -> None:
        """Append one serialized (CDR) message.

        Parameters
        ----------
        channel_id : int
            From :meth:`add_channel`.
        data : bytes
            The serialized message.
        log_time_ns, publish_time_ns : int
            Receive time and source time, ns since the Unix epoch (>= 0).
        sequence : int
            Publisher sequence number (stored modulo 2**32).

        Raises
        ------
        RecordingError
            If the file cannot be written (disk full, I/O error) or the writer failed before.
        KeyError
            For an unknown channel id.
        """
        ch = self._channels[channel_id]
        if self._failed is not None:
            raise self._failed
        if self._closed:
            raise RecordingError(f"{self.part_path}: the writer is closed")
        try:
            self._writer.add_message(channel_id=channel_id, log_time=log_time_ns, data=data,
                                     publish_time=publish_time_ns, sequence=sequence & 0xFFFFFFFF)
        except OSError as exc:
            self._failed = RecordingError(f"cannot write a message to {self.part_path}: {_describe(exc)}")
            raise self._failed from None
        ch.message_count += 1
        st = self.stats
        st.message_count += 1
        if st.first_log_time_ns is None or log_time_ns < st.first_log_time_ns:
            st.first_log_time_ns = log_time_ns
        if st.last_log_time_ns is None or log_time_ns > st.last_log_time_ns:
            st.last_log_time_ns = log_time_ns
        if time.monotonic() - self._last_flush >= self.flush_interval_s:
            self.flush()

    def flush(self) -> None:
        """Write the open chunk (if it holds messages) and everything buffered to the OS.

        Raises
        ------
        RecordingError
            If the write fails.
        """
        self._guard(self._writer.flush, "flush data")
        self._last_flush = time.monotonic()
        self.stats.flush_count += 1

    def flush_if_due(self) -> bool:
        """:meth:`flush` if ``flush_interval_s`` has passed since the last one; True if it flushed."""
        if self._closed or self._failed is not None:
            return False
        if time.monotonic() - self._last_flush >= self.flush_interval_s:
            self.flush()
            return True
        return False

    # -- closing --------------------------------------------------------
    def close(self) -> Path:
        """Finish the file (summary, footer), fsync it and rename ``.part`` to the final name.

        Returns
        -------
        Path
            The final file.

        Raises
        ------
        RecordingError
            If anything fails; the ``.part`` is then left as it is (never renamed).
        """
        if self._closed:
            if self._failed is not None:
                raise self._failed
            return self.path
        for p in self._channels.values():
            self.stats.per_topic[p.topic] = p.message_count

        def finish():
            self._writer.finish()
            self._stream.flush()
            os.fsync(self._stream.fileno())

        try:
            self._guard(finish, "finish the file")
        except RecordingError:
            self.abort()
            raise
        self._closed = True
        try:
            self._stream.close()
            os.replace(self.part_path, self.path)
        except OSError as exc:
            self._failed = RecordingError(f"cannot rename {self.part_path} to {self.path.name}: {_describe(exc)}")
            raise self._failed from None
        try:  # make the rename durable
            fd = os.open(self.path.parent, os.O_RDONLY)
            try:
                os.fsync(fd)
            finally:
                os.close(fd)
        except OSError:
            pass
        return self.path

    def abort(self) -> Path:
        """Stop without a summary: flush what can be flushed and leave the ``.part`` in place."""
        if not self._closed:
            self._closed = True
            if self._failed is None:
                try:
                    self._writer.flush()
                except OSError:
                    pass
            try:
                self._stream.close()
            except OSError:
                pass
        for p in self._channels.values():
            self.stats.per_topic[p.topic] = p.message_count
        return self.part_path

    def __enter__(self) -> "McapSessionWriter":
        return self

    def __exit__(self, exc_type, exc, tb) -> None:
        if exc_type is None:
            self.close()
        else:
            self.abort()
