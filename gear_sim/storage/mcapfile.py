"""An MCAP file writer that takes messages in batches (no ROS imports).

The same file, byte for byte, as ``mcap.writer.Writer`` writes with chunking,
all indexes, statistics, summary offsets, repeated schemas and channels and
CRCs (chunk, data section, summary), for the same calls; but
:meth:`McapBatchWriter.add_messages` builds a whole batch of message records
with one ``struct`` pack and one ``join`` per chunk, and its message indexes
with numpy, instead of mcap's per-message record objects: kept for the
recorder's CPU at 1 kHz, which ``bench/bench_record.py`` measures against
mcap's ``Writer`` (docs/recording.md, "What is on the ``mcap`` library").

Records other than messages (header, schemas, channels, chunk, indexes,
statistics, footer) are few and written with ``mcap.records``.

The summary's chunk indexes (one record, some 100-150 bytes, per chunk: a
recorder closes a chunk at every flush, 5 a second) wait in an unlinked
temporary file beside the recording until :meth:`McapBatchWriter.finish`
copies them into the summary, so that a writer's memory does not grow with
the length of the recording (a day at 5 chunks a second: 60 MB).
"""
from __future__ import annotations

import contextlib
import os
import struct
import tempfile
import zlib
from collections import OrderedDict
from typing import BinaryIO, Dict, Sequence

import numpy as np
from mcap.data_stream import RecordBuilder
from mcap.opcode import Opcode
from mcap.records import (Channel, Chunk, ChunkIndex, DataEnd, Footer, Header, Schema, Statistics,
                          SummaryOffset)
from mcap.writer import MCAP0_MAGIC

#: message record header: opcode, record length, channel_id, sequence, log_time, publish_time
_MSG = struct.Struct("<BQHIQQ")
_MSG_HEAD = _MSG.size  # 31


def _compress(kind: str, data: bytes) -> bytes:
    if kind == "zstd":
        import zstandard
        return zstandard.compress(data)
    if kind == "lz4":
        import lz4.frame
        return lz4.frame.compress(data)
    return data


class McapBatchWriter:
    """Write an MCAP file (chunked, fully indexed, CRCs) to ``stream``.

    Parameters
    ----------
    stream : a binary file opened for writing (its ``write``, ``tell`` and ``flush`` are used).
    chunk_size : a chunk is closed once its uncompressed records exceed this many bytes.
    compression : ``"zstd"``, ``"lz4"`` or ``""`` (none).
    """

    def __init__(self, stream: BinaryIO, *, chunk_size: int = 1024 * 1024, compression: str = "zstd") -> None:
        if compression not in ("zstd", "lz4", ""):
            raise ValueError(f"compression must be 'zstd', 'lz4' or '', got {compression!r}")
        self.stream = stream
        self.chunk_size = int(chunk_size)
        self.compression = compression
        self._rb = RecordBuilder()
        self._schemas: "OrderedDict[int, Schema]" = OrderedDict()
        self._channels: "OrderedDict[int, Channel]" = OrderedDict()
        # the chunk index records of the summary, serialised as each chunk closes, in a temporary file (no
        # name: nothing is left if the process dies) in the stream's folder, so that a recorder's memory does
        # not grow with the length of the session (bench/bench_soak.py)
        name = getattr(stream, "name", None)
        folder = os.path.dirname(os.path.abspath(name)) if isinstance(name, (str, bytes, os.PathLike)) else None
        # (unbuffered: one write a chunk, and a close that has nothing left to write, also on a full disk)
        self._chunk_indexes = tempfile.TemporaryFile(prefix=".mcap-chunk-indexes-", dir=folder, buffering=0)
        self._chunk_indexes_size = 0
        self._stats = Statistics(attachment_count=0, channel_count=0, channel_message_counts={}, chunk_count=0,
                                 message_count=0, message_end_time=0, message_start_time=0, metadata_count=0,
                                 schema_count=0)
        self._crc = 0  # data section CRC
        # the open chunk: its record bytes (pieces), size, messages, times and per-channel index entries
        self._parts: list[bytes] = []
        self._size = 0
        self._n = 0
        self._t0 = self._t1 = 0
        self._index: Dict[int, list] = {}  # channel id -> [(log times array, offsets array), ...]

    # -- low level -------------------------------------------------------
    def _out(self, data: bytes) -> None:
        self._crc = zlib.crc32(data, self._crc)
        self.stream.write(data)

    def _flush_builder(self) -> None:
        self._out(self._rb.end())

    def start(self, profile: str = "", library: str = "") -> None:
        self.stream.write(MCAP0_MAGIC)
        self._crc = zlib.crc32(MCAP0_MAGIC, self._crc)
        Header(profile, library).write(self._rb)
        self._flush_builder()

    def _chunk_record(self, record) -> None:
        rb = RecordBuilder()
        record.write(rb)
        data = rb.end()
        self._parts.append(data)
        self._size += len(data)
        if self._size > self.chunk_size:
            self._finish_chunk()

    def register_schema(self, name: str, encoding: str, data: bytes) -> int:
        sid = len(self._schemas) + 1
        s = Schema(id=sid, data=data, encoding=encoding, name=name)
        self._schemas[sid] = s
        self._stats.schema_count += 1
        self._chunk_record(s)
        return sid

    def register_channel(self, topic: str, message_encoding: str, schema_id: int,
                         metadata: Dict[str, str] | None = None) -> int:
        cid = len(self._channels) + 1
        c = Channel(id=cid, topic=topic, message_encoding=message_encoding, schema_id=schema_id,
                    metadata=dict(metadata or {}))
        self._channels[cid] = c
        self._stats.channel_count += 1
        self._chunk_record(c)
        return cid

    # -- messages --------------------------------------------------------
    def add_messages(self, channel_ids: Sequence[int], log_times: Sequence[int], publish_times: Sequence[int],
                     sequences: Sequence[int], datas: Sequence[bytes]) -> None:
        """Append messages (in the order given) to the open chunk; chunks close past ``chunk_size``.

        All sequences have one entry per message; ``sequences`` are uint32, times uint64 ns.
        """
        n = len(datas)
        if n == 0:
            return
        st = self._stats
        lens = np.fromiter(map(len, datas), dtype=np.int64, count=n) + _MSG_HEAD
        logs = np.asarray(log_times, dtype=np.uint64)
        cids = np.asarray(channel_ids, dtype=np.int64)
        if st.message_count == 0:
            st.message_start_time = int(logs[0])
        st.message_start_time = min(st.message_start_time, int(logs.min()))
        st.message_end_time = max(st.message_end_time, int(logs.max()))
        st.message_count += n
        counts = st.channel_message_counts
        for cid in dict.fromkeys(channel_ids):  # first-seen order, as mcap's counts
            counts[cid] = counts.get(cid, 0)
        for cid, k in zip(*np.unique(cids, return_counts=True)):
            counts[int(cid)] += int(k)
        pack = _MSG.pack
        records = [pack(5, ln - 9, c, s, lt, pt) + d
                   for ln, c, s, lt, pt, d in zip(lens.tolist(), channel_ids, sequences, log_times,
                                                  publish_times, datas)]
        ends = np.cumsum(lens)
        i = 0
        while i < n:
            # messages i..j-1 go into the open chunk: up to and including the first that takes it past chunk_size
            base = self._size - (int(ends[i - 1]) if i else 0)
            j = int(np.searchsorted(ends[i:], self.chunk_size - base, side="right")) + i + 1
            j = min(j, n)
            offsets = base + np.concatenate(([int(ends[i - 1]) if i else 0], ends[i:j - 1]))
            seg_logs, seg_cids = logs[i:j], cids[i:j]
            if self._n == 0:
                self._t0 = int(seg_logs[0])
            self._t0 = min(self._t0, int(seg_logs.min()))
            self._t1 = max(self._t1, int(seg_logs.max()))
            for cid in dict.fromkeys(seg_cids.tolist()):
                sel = seg_cids == cid
                self._index.setdefault(cid, []).append((seg_logs[sel], offsets[sel].astype(np.uint64)))
            self._parts.extend(records[i:j])
            self._size = base + int(ends[j - 1])
            self._n += j - i
            i = j
            if self._size > self.chunk_size:
                self._finish_chunk()

    def _finish_chunk(self) -> None:
        if self._n == 0:
            return
        self._stats.chunk_count += 1
        data = b"".join(self._parts)
        compressed = _compress(self.compression, data)
        chunk = Chunk(compression=self.compression, data=compressed, message_start_time=self._t0,
                      message_end_time=self._t1, uncompressed_crc=zlib.crc32(data), uncompressed_size=len(data))
        self._flush_builder()
        start = self.stream.tell()
        chunk.write(self._rb)
        length = self._rb.count
        self._flush_builder()
        index_start = self.stream.tell()
        offsets = {}
        pieces = []
        pos = 0
        for cid, segs in self._index.items():
            pairs = np.empty((sum(len(s[0]) for s in segs), 2), dtype="<u8")
            pairs[:, 0] = np.concatenate([s[0] for s in segs])
            pairs[:, 1] = np.concatenate([s[1] for s in segs])
            body = pairs.tobytes()
            rec = struct.pack("<BQHI", Opcode.MESSAGE_INDEX, 6 + len(body), cid, len(body)) + body
            offsets[cid] = index_start + pos
            pieces.append(rec)
            pos += len(rec)
        self._out(b"".join(pieces))
        rb = RecordBuilder()
        ChunkIndex(
            message_start_time=self._t0, message_end_time=self._t1, chunk_start_offset=start, chunk_length=length,
            message_index_offsets=offsets, message_index_length=pos, compression=self.compression,
            compressed_size=len(compressed), uncompressed_size=len(data)).write(rb)
        record = rb.end()
        left = memoryview(record)
        while left:  # (a raw file may take part of it)
            left = left[self._chunk_indexes.write(left):]
        self._chunk_indexes_size += len(record)
        self._parts, self._size, self._n, self._index = [], 0, 0, {}
        self._t0 = self._t1 = 0

    def flush(self) -> None:
        """Close the open chunk (if it holds a message), write everything and flush the stream."""
        self._finish_chunk()
        self._flush_builder()
        self.stream.flush()

    # -- the end ---------------------------------------------------------
    def finish(self) -> None:
        """Close the open chunk and write the data end, the summary, the footer and the closing magic."""
        self._finish_chunk()
        DataEnd(self._crc).write(self._rb)
        self._flush_builder()
        summary_start = self.stream.tell()
        written = 0
        crc = 0  # the summary's CRC
        groups = []

        def out(data: bytes) -> None:
            nonlocal written, crc
            crc = zlib.crc32(data, crc)
            self.stream.write(data)
            written += len(data)

        def group(opcode, records) -> None:
            g0 = written
            rb = RecordBuilder()
            for r in records:
                r.write(rb)
            out(rb.end())
            groups.append(SummaryOffset(group_opcode=opcode, group_start=summary_start + g0,
                                        group_length=written - g0))

        group(Opcode.SCHEMA, self._schemas.values())
        group(Opcode.CHANNEL, self._channels.values())
        group(Opcode.STATISTICS, [self._stats])
        g0 = written  # the chunk indexes, already serialised, from their file in pieces
        self._chunk_indexes.seek(0)
        while piece := self._chunk_indexes.read(1 << 20):
            out(piece)
        if written - g0 != self._chunk_indexes_size:
            raise OSError(f"read back {written - g0} of the {self._chunk_indexes_size} bytes of chunk indexes")
        groups.append(SummaryOffset(group_opcode=Opcode.CHUNK_INDEX, group_start=summary_start + g0,
                                    group_length=written - g0))
        self.close()
        group(Opcode.ATTACHMENT_INDEX, [])
        group(Opcode.METADATA_INDEX, [])
        offset_start = summary_start + written
        rb = RecordBuilder()
        for g in groups:
            g.write(rb)
        out(rb.end())
        crc = zlib.crc32(struct.pack("<BQQQ", Opcode.FOOTER, 8 + 8 + 4, summary_start, offset_start), crc)
        Footer(summary_start=summary_start, summary_offset_start=offset_start, summary_crc=crc).write(self._rb)
        self._flush_builder()
        self.stream.write(MCAP0_MAGIC)

    def close(self) -> None:
        """Drop the chunk indexes' temporary file (done by :meth:`finish`; for a writer given up, see
        ``McapSessionWriter.abort``).  Idempotent."""
        with contextlib.suppress(OSError):
            self._chunk_indexes.close()
