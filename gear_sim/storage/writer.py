"""A crash-safe MCAP writer for ROS 2 sessions, in the format rosbag2 writes.

:class:`McapSessionWriter` writes through :class:`.mcapfile.McapBatchWriter` (the bytes
``mcap.writer.Writer`` writes, built a batch at a time): profile ``ros2``, one
``ros2msg`` schema per type (:mod:`.schemas`), channels with ``message_encoding``
``cdr`` and metadata ``offered_qos_profiles`` (:mod:`gear_sim.qos`) and
``topic_type_hash``; zstd chunks with message indexes, a summary with
statistics, chunk indexes and summary offsets, and CRCs (chunk, data section,
summary).  Data goes to ``FILE.mcap.part`` (:mod:`.partfile`), renamed when
:meth:`~McapSessionWriter.close` has finished the file; rosbag2's
``metadata.yaml`` is then written beside it (:mod:`.bag`), so the folder is a
bag.  :meth:`~McapSessionWriter.write` only buffers; each flush writes what
:mod:`.ordering` says is due, sorted by log time, so a file read in file order
never goes back in time.  Periodic flushes come every ``flush_interval_s -
reorder_window_s`` (checked in ``write`` unless a horizon is set, and by
:meth:`~McapSessionWriter.flush_if_due`) and hold a message back at most once,
so a SIGKILL loses at most ``flush_interval_s``.  A failing write raises
:class:`RecordingError` naming the file and the cause; the writer then refuses
further writes and never renames the ``.part``.

Not thread-safe: call it from one thread (the recorder node's executor).
"""
from __future__ import annotations

import contextlib
import os
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Callable, Optional

from mcap.writer import LIBRARY_IDENTIFIER

from gear_sim import __version__
from gear_sim.storage.bag import BagInfo, BagTopic, write_bag_metadata
from gear_sim.storage.mcapfile import McapBatchWriter
from gear_sim.storage.ordering import due, reorder_window, sort_batch
from gear_sim.storage.partfile import PART_SUFFIX, RecordingError, commit_part, create_part, describe, part_path_for
from gear_sim.storage.schemas import SchemaText, build_schema
from gear_sim.storage.typehash import type_hash_or_empty

PROFILE = "ros2"
MESSAGE_ENCODING = "cdr"
#: default chunk size limit in bytes (a chunk is also closed at every flush)
DEFAULT_CHUNK_SIZE = 1024 * 1024
#: default maximum time between flushes, s
DEFAULT_FLUSH_INTERVAL_S = 0.25


@dataclass
class ChannelRecord:
    """What the writer knows about one channel."""

    channel_id: int
    topic: str
    type_name: str
    schema_id: int
    metadata: dict[str, str]


@dataclass
class WriterStats:
    """Counts kept while writing."""

    message_count: int = 0
    flush_count: int = 0
    first_log_time_ns: Optional[int] = None
    last_log_time_ns: Optional[int] = None
    #: messages taken per topic (every registered topic, 0 until its first message)
    per_topic: dict[str, int] = field(default_factory=dict)
    #: messages written with a log time older than one already on disk (arrived too late to sort)
    late_messages: int = 0
    #: the largest such step back, ns
    max_lateness_ns: int = 0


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
        Longest time in seconds a message stays in memory before it is in a
        chunk written to the OS (> 0): what a kill may lose.
    overwrite : bool
        Replace an existing ``path`` / ``path.part``; otherwise they are an error.
    reorder_window_s : float, optional
        Hold-back window of periodic flushes, s (0 <= w <= ``flush_interval_s / 2``;
        default :func:`.ordering.reorder_window`, 0.05 s; 0 only
        sorts what each flush writes).
    bag_metadata : bool
        Write rosbag2's ``metadata.yaml`` beside the file at :meth:`close`.
    clock : callable, optional
        Monotonic clock in seconds (default ``time.monotonic``; for tests).

    Raises
    ------
    RecordingError
        If the file cannot be created or its header cannot be written.
    ValueError
        For an out-of-range parameter (the message names it).
    """

    def __init__(self, path: str | os.PathLike, *, chunk_size: int = DEFAULT_CHUNK_SIZE,
                 compression: str = "zstd", flush_interval_s: float = DEFAULT_FLUSH_INTERVAL_S,
                 overwrite: bool = False, reorder_window_s: Optional[float] = None,
                 bag_metadata: bool = True, clock: Optional[Callable[[], float]] = None) -> None:
        if not (isinstance(chunk_size, int) and chunk_size > 0):
            raise ValueError(f"chunk_size must be an integer > 0 bytes, got {chunk_size!r}")
        if not (flush_interval_s > 0 and flush_interval_s < float("inf")):
            raise ValueError(f"flush_interval_s must be a finite number > 0 s, got {flush_interval_s!r}")
        reorder_window_s = reorder_window(flush_interval_s, reorder_window_s)
        kinds = {"zstd": "zstd", "none": ""}
        if compression not in kinds:
            raise ValueError(f"compression must be one of {sorted(kinds)}, got {compression!r}")
        self.path = Path(path)
        if self.path.name.endswith(PART_SUFFIX):
            raise ValueError(f"path must be the final file name, not a {PART_SUFFIX} file: {self.path}")
        self.part_path = part_path_for(self.path)
        self.flush_interval_s = float(flush_interval_s)
        self.reorder_window_s = float(reorder_window_s)
        self._flush_period_s = self.flush_interval_s - self.reorder_window_s
        self._clock = clock or time.monotonic
        self.bag_metadata = bag_metadata
        #: the ``metadata.yaml`` written at close (None if none was)
        self.bag_metadata_path: Optional[Path] = None
        #: one-line notes for the user (e.g. why no ``metadata.yaml`` was written)
        self.notes: list[str] = []
        self.stats = WriterStats()
        # buffered messages: (log_time, arrival, channel_id, data, publish_time, sequence)
        self._pending: list[tuple] = []
        self._disk_max_log_ns: Optional[int] = None
        self._channels: dict[int, ChannelRecord] = {}
        self._channel_by_topic: dict[str, int] = {}
        self._schema_ids: dict[str, int] = {}
        self._failed: Optional[RecordingError] = None
        self._closed = False
        #: the log time, ns, below which no message is still to come, if the caller knows one (a
        #: periodic flush cuts the buffer no later than it); None: only the reorder window
        self.horizon_ns: Optional[int] = None

        self._stream = create_part(self.path, overwrite=overwrite)
        try:
            self._writer = McapBatchWriter(self._stream, chunk_size=chunk_size, compression=kinds[compression])
        except OSError as exc:  # its chunk indexes' temporary file, beside the .part
            self._stream.close()
            self.part_path.unlink(missing_ok=True)  # empty
            raise RecordingError(f"cannot create a temporary file in {self.path.parent}: {describe(exc)}") from None
        self._guard(lambda: (self._writer.start(profile=PROFILE,
                                                library=f"gear_sim/{__version__}; {LIBRARY_IDENTIFIER}"),
                             self._stream.flush()), "write the file header")
        self._last_flush = self._clock()

    def _check_open(self) -> None:
        if self._failed is not None:
            raise self._failed
        if self._closed:
            raise RecordingError(f"{self.part_path}: the writer is closed")

    def _guard(self, action, what: str):
        self._check_open()
        try:
            return action()
        except OSError as exc:
            self._failed = RecordingError(f"cannot {what} to {self.part_path}: {describe(exc)}")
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
            rosbag2's YAML of the publishers' QoS (see :func:`gear_sim.qos.to_yaml`).
        type_hash : str, optional
            ``RIHS01_...``; default: read from the installed type description.
        schema : SchemaText, optional
            Default: :func:`gear_sim.storage.schemas.build_schema` of ``type_name``.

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
        channel_id = self._guard(lambda: self._writer.register_channel(topic, MESSAGE_ENCODING, schema_id, metadata),
                                 "write a channel")
        self._channels[channel_id] = ChannelRecord(channel_id, topic, type_name, schema_id, metadata)
        self._channel_by_topic[topic] = channel_id
        self.stats.per_topic[topic] = 0
        return channel_id

    # -- messages -------------------------------------------------------
    def write(self, channel_id: int, data: bytes, log_time_ns: int, publish_time_ns: int,
              sequence: int = 0) -> None:
        """Take one serialized (CDR) message; it reaches the file at the next flush.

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
            If a flush that falls due fails (disk full, I/O error) or the writer failed before.
        KeyError
            For an unknown channel id.
        """
        ch = self._channels[channel_id]
        self._check_open()
        now = self._clock()
        self._pending.append((log_time_ns, now, channel_id, data, publish_time_ns, sequence & 0xFFFFFFFF))
        st = self.stats
        st.per_topic[ch.topic] += 1
        st.message_count += 1
        if st.first_log_time_ns is None or log_time_ns < st.first_log_time_ns:
            st.first_log_time_ns = log_time_ns
        if st.last_log_time_ns is None or log_time_ns > st.last_log_time_ns:
            st.last_log_time_ns = log_time_ns
        if self.horizon_ns is None and now - self._last_flush >= self._flush_period_s:
            self._flush(hold_back=True, now=now)

    @property
    def pending_count(self) -> int:
        """Messages taken but not yet written to the file."""
        return len(self._pending)

    def _write_out(self, batch: list) -> None:
        """Sort ``batch`` by log time (stable) and add it to the MCAP writer (chunks close at chunk_size)."""
        if not batch:
            return
        st = self.stats
        disk_max = self._disk_max_log_ns
        late, lateness = sort_batch(batch, disk_max)
        st.late_messages += late
        st.max_lateness_ns = max(st.max_lateness_ns, lateness)
        log_times, _, channel_ids, datas, publish_times, sequences = zip(*batch)
        self._writer.add_messages(channel_ids, log_times, publish_times, sequences, datas)
        last = batch[-1][0]
        if disk_max is None or last > disk_max:
            self._disk_max_log_ns = last

    def _flush(self, *, hold_back: bool, now: Optional[float] = None) -> None:
        if now is None:
            now = self._clock()
        if hold_back:
            batch, self._pending = due(self._pending, now, newest_log_ns=self.stats.last_log_time_ns,
                                       window_s=self.reorder_window_s, horizon_ns=self.horizon_ns)
        else:
            batch, self._pending = self._pending, []

        def action():
            self._write_out(batch)
            self._writer.flush()

        self._guard(action, "flush data")
        self._last_flush = now
        self.stats.flush_count += 1

    def flush(self) -> None:
        """Write every buffered message (sorted by log time) and close the open chunk.

        Raises
        ------
        RecordingError
            If the write fails.
        """
        self._flush(hold_back=False)

    def flush_if_due(self) -> bool:
        """A periodic flush if one is due (see the module notes); True if it flushed.

        A periodic flush holds back the newest messages of the reorder window.
        """
        if self._closed or self._failed is not None:
            return False
        now = self._clock()
        if now - self._last_flush >= self._flush_period_s:
            self._flush(hold_back=True, now=now)
            return True
        return False

    # -- closing --------------------------------------------------------
    def close(self) -> Path:
        """Finish the file (summary, footer), fsync it, rename ``.part`` to the final name and
        write the bag's ``metadata.yaml`` beside it.

        Returns
        -------
        Path
            The final file.

        Raises
        ------
        RecordingError
            If anything fails; the ``.part`` is then left as it is (never renamed).
            (A ``metadata.yaml`` that cannot be written is only noted in :attr:`notes`.)
        """
        if self._closed:
            if self._failed is not None:
                raise self._failed
            return self.path

        def finish():
            batch, self._pending = self._pending, []
            self._write_out(batch)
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
            commit_part(self._stream, self.path)
        except RecordingError as exc:
            self._failed = exc
            raise
        if self.bag_metadata:
            self.bag_metadata_path, note = write_bag_metadata(self.path, self.bag_info())
            if note:
                self.notes.append(note)
        return self.path

    def bag_info(self) -> BagInfo:
        """What ``metadata.yaml`` says about this recording (counts of the messages taken so far)."""
        topics = [BagTopic.of_channel(c.topic, c.type_name, MESSAGE_ENCODING, c.metadata,
                                    self.stats.per_topic[c.topic])
                  for c in self._channels.values()]
        return BagInfo.from_times(self.path.name, topics, self.stats.first_log_time_ns,
                                  self.stats.last_log_time_ns)

    def abort(self) -> Path:
        """Stop without a summary: write what is buffered (if the writer has not failed) and
        leave the ``.part`` in place."""
        if not self._closed:
            self._closed = True
            batch, self._pending = self._pending, []
            if self._failed is None:
                try:
                    self._write_out(batch)
                    self._writer.flush()
                except OSError:
                    pass
            with contextlib.suppress(OSError):
                self._stream.close()
            self._writer.close()
        return self.part_path

    def __enter__(self) -> "McapSessionWriter":
        return self

    def __exit__(self, exc_type, exc, tb) -> None:
        if exc_type is None:
            self.close()
        else:
            self.abort()
