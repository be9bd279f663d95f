"""The messages of an MCAP file's chunks as numpy arrays, chunk by chunk, CRC checked (no ROS imports).

:func:`iter_blocks` reads the chunks the summary's chunk indexes list, each
with one read: the chunk record is decompressed once and its CRC checked
(mcap's ``get_chunk_data_stream``, :func:`.records.chunk_data`), and the message records
are found from the chunk's message-index records and then *verified* against
the records themselves: every found offset must hold a message record, and
the records must tile the chunk (opcode, length, next record) from its first
byte to its last.  Any stretch the index does not cover is walked record by
record, so a message missing from an index is still read, and a chunk whose
records do not tile is damaged.  The header fields of all messages of a chunk
are then taken with one numpy gather.

Kept for the report's read of long sessions, which ``bench/bench_record.py``
measures against mcap's ``make_reader`` (a record object per message), and
against walking every record instead of the message indexes (docs/recording.md, "What is on the ``mcap`` library").

Chunks whose message time ranges overlap are merged into one :class:`Block`
and sorted by log time (stable: file order among equal times), so that the
blocks, one after another, are in log-time order.
"""
from __future__ import annotations

import struct
from dataclasses import dataclass
from typing import Iterator, Mapping, Optional

import numpy as np

from gear_sim.storage.records import RecordCut, chunk_data, read_record, walk

_MESSAGE = 0x05
_MESSAGE_INDEX = 0x07
_CHUNK = 0x06
#: a message record's header: opcode, length, channel_id u16, sequence u32, log_time u64, publish_time u64
_MSG_HEAD = 1 + 8 + 2 + 4 + 8 + 8


class ChunkDamage(ValueError):
    """A chunk (or its message index) is damaged; the text names the chunk's byte range."""


@dataclass
class Block:
    """Messages of one or more chunks in the order they are read.

    Attributes
    ----------
    buf : bytes, the decompressed records of the chunks (the messages' data are slices of it).
    channel_id, seq, log_ns, pub_ns : int64 (n,), the message record fields.
    data_start, data_end : int64 (n,), each message's data is ``buf[data_start[i]:data_end[i]]``.
    """

    buf: bytes
    channel_id: np.ndarray
    seq: np.ndarray
    log_ns: np.ndarray
    pub_ns: np.ndarray
    data_start: np.ndarray
    data_end: np.ndarray

    def __len__(self) -> int:
        return len(self.log_ns)

    def take(self, idx: np.ndarray) -> "Block":
        return Block(self.buf, self.channel_id[idx], self.seq[idx], self.log_ns[idx], self.pub_ns[idx],
                     self.data_start[idx], self.data_end[idx])


def _walk(raw: bytes, lo: int, hi: int, where: str) -> list[int]:
    """Offsets of the message records between ``lo`` and ``hi``, which records must exactly tile."""
    try:
        return [pos for pos, opcode, _ in walk(raw, lo, hi) if opcode == _MESSAGE]
    except RecordCut as cut:
        raise ChunkDamage(f"{where} ({cut}, counting in its records)") from None


def _index_offsets(f, ci) -> Optional[np.ndarray]:
    """The message offsets the chunk's message-index records give (None if there are none or they are not sound)."""
    offs = ci.message_index_offsets
    if not offs or not ci.message_index_length:
        return None
    first = min(offs.values())
    f.seek(first)
    raw = f.read(ci.message_index_length)
    parts = []
    for cid, at in offs.items():
        pos = at - first
        if pos < 0 or pos + 15 > len(raw):
            return None
        opcode, length, rec_cid, n = struct.unpack_from("<BQHI", raw, pos)
        if opcode != _MESSAGE_INDEX or rec_cid != cid or n % 16 or n + 6 > length or pos + 15 + n > len(raw):
            return None
        parts.append(np.frombuffer(raw, "<u8", n // 16 * 2, pos + 15)[1::2])
    return np.unique(np.concatenate(parts)).astype(np.int64) if parts else None


def read_chunk(f, ci) -> Block:
    """The messages of one indexed chunk in file order.

    Raises
    ------
    ChunkDamage : the chunk is not where the index says, fails to decompress, fails its CRC, or its
        records do not parse; the text names the chunk's byte range.
    """
    start, length = ci.chunk_start_offset, ci.chunk_length
    where = f"the chunk at bytes {start}-{start + length}"
    f.seek(start)
    rec = f.read(length)
    if len(rec) != length or rec[0] != _CHUNK or struct.unpack_from("<Q", rec, 1)[0] != length - 9:
        raise ChunkDamage(f"the chunk record at byte {start} is not where the index says")
    try:
        raw = chunk_data(read_record(_CHUNK, memoryview(rec)[9:]))
    except Exception as exc:  # a field that does not parse, the decompressor's own error, the CRC
        raise ChunkDamage(f"{where} ({type(exc).__name__}: {exc})") from None
    arr = np.frombuffer(raw, np.uint8)
    offs = _index_offsets(f, ci)
    if offs is not None and len(offs) and (offs[-1] + _MSG_HEAD > len(raw) or offs[0] < 0):
        offs = None
    if offs is not None and len(offs):
        head = arr[offs[:, None] + np.arange(9)]
        lens = np.ascontiguousarray(head[:, 1:9]).view("<u8")[:, 0].astype(np.int64)
        ends = offs + 9 + lens
        if (head[:, 0] != _MESSAGE).any() or (ends[:-1] > offs[1:]).any() or ends[-1] > len(raw):
            offs = None
        else:  # walk what the index does not cover: before the first, between, after the last message
            gaps = np.flatnonzero(ends[:-1] != offs[1:])
            extra = _walk(raw, 0, int(offs[0]), where) + _walk(raw, int(ends[-1]), len(raw), where)
            for g in gaps.tolist():
                extra += _walk(raw, int(ends[g]), int(offs[g + 1]), where)
            if extra:
                offs = np.unique(np.concatenate([offs, np.asarray(extra, dtype=np.int64)]))
    if offs is None:
        offs = np.asarray(_walk(raw, 0, len(raw), where), dtype=np.int64)
    if len(offs) == 0:
        z = np.empty(0, np.int64)
        return Block(raw, z, z, z, z, z, z)
    if offs[-1] + _MSG_HEAD > len(raw):
        raise ChunkDamage(f"{where} (a message record at byte {offs[-1]} of its records is cut off)")
    h = arr[offs[:, None] + np.arange(_MSG_HEAD)]
    lens = np.ascontiguousarray(h[:, 1:9]).view("<u8")[:, 0].astype(np.int64)
    if (lens < _MSG_HEAD - 9).any():
        raise ChunkDamage(f"{where} (a message record shorter than its header)")

    def col(a, b, dt):
        return np.ascontiguousarray(h[:, a:b]).view(dt)[:, 0].astype(np.int64)

    return Block(raw, col(9, 11, "<u2"), col(11, 15, "<u4"), col(15, 23, "<u8"), col(23, 31, "<u8"),
                 offs + _MSG_HEAD, offs + 9 + lens)


def _merge(blocks: list[Block]) -> Block:
    if len(blocks) == 1:
        return blocks[0]
    shift = np.cumsum([0] + [len(b.buf) for b in blocks[:-1]])
    cat = (lambda name: np.concatenate([getattr(b, name) for b in blocks]))
    return Block(b"".join(b.buf for b in blocks), cat("channel_id"), cat("seq"), cat("log_ns"), cat("pub_ns"),
                 np.concatenate([b.data_start + s for b, s in zip(blocks, shift)]),
                 np.concatenate([b.data_end + s for b, s in zip(blocks, shift)]))


def iter_blocks(f, summary, channels: Mapping[int, object], *, start_ns: Optional[int] = None,
                log_time_order: bool = True) -> Iterator[Block]:
    """Yield the messages of the channels ``channels`` (ids) from ``start_ns`` on, block by block.

    Parameters
    ----------
    f : the open file.
    summary : its mcap summary (with chunk indexes).
    channels : the channel ids to keep (a mapping or set).
    start_ns : keep log times >= this (ns), None for all.
    log_time_order : blocks in log-time order (overlapping chunks merged and sorted); False: file order.

    Raises
    ------
    ChunkDamage : a chunk is damaged (its byte range named).
    """
    wanted = set(channels)
    cis = []
    for ci in summary.chunk_indexes:
        if ci.message_index_offsets and not wanted & set(ci.message_index_offsets):
            continue
        if start_ns is not None and ci.message_end_time < start_ns:
            continue
        cis.append(ci)
    lookup = np.zeros(1 << 16, dtype=bool)  # channel ids are uint16
    lookup[list(wanted)] = True

    def load(ci) -> Block:
        b = read_chunk(f, ci)
        keep = lookup[b.channel_id]
        if start_ns is not None:
            keep &= b.log_ns >= start_ns
        return b if keep.all() else b.take(np.flatnonzero(keep))

    if not log_time_order:
        for ci in sorted(cis, key=lambda c: c.chunk_start_offset):
            b = load(ci)
            if len(b):
                yield b
        return
    cis.sort(key=lambda c: (c.message_start_time, c.chunk_start_offset))
    i = 0
    while i < len(cis):  # a group of chunks whose time ranges overlap
        j, end = i + 1, cis[i].message_end_time
        while j < len(cis) and cis[j].message_start_time <= end:
            end = max(end, cis[j].message_end_time)
            j += 1
        group = sorted(cis[i:j], key=lambda c: c.chunk_start_offset)
        i = j
        b = _merge([load(ci) for ci in group])
        if len(b) == 0:
            continue
        if (np.diff(b.log_ns) < 0).any():
            b = b.take(np.argsort(b.log_ns, kind="stable"))
        yield b
