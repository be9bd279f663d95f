"""gear_sim.storage.chunks: chunk by chunk, the same messages in the same order as mcap's own reader,
with chunks that overlap in time, uncompressed chunks, and a damaged (unchecked) message index."""
from __future__ import annotations

import struct

import numpy as np
from mcap.reader import make_reader
from mcap.writer import CompressionType, IndexType, Writer

from gear_sim.storage.chunks import read_chunk
from gear_sim.storage.reader import iter_messages, read_columns

from recording_files import write_session


def _mcap_messages(path, log_time_order=True):
    with open(path, "rb") as f:
        return [(c.topic, m.log_time, m.publish_time, m.sequence, m.data)
                for _, c, m in make_reader(f).iter_messages(log_time_order=log_time_order)]


def _ours(path, **kw):
    return [(m.topic, m.log_time_ns, m.publish_time_ns, m.sequence, m.data) for m in iter_messages(path, **kw)]


def _write_shuffled(path, n=4000, compression=CompressionType.ZSTD):
    """Small chunks with log times out of order, so that chunks overlap in time and ties occur."""
    rng = np.random.default_rng(5)
    with open(path, "wb") as f:
        w = Writer(f, chunk_size=2048, compression=compression, index_types=IndexType.ALL)
        w.start(profile="ros2", library="test")
        sid = w.register_schema("std_msgs/msg/Float64", "ros2msg", b"float64 data")
        cids = [w.register_channel(f"/t{i}", "cdr", sid) for i in range(3)]
        for k in range(n):
            log = int(1_000_000 + k * 1000 + rng.integers(-40_000, 40_000)) // 500 * 500  # ties too
            w.add_message(channel_id=cids[k % 3], log_time=log, publish_time=k, sequence=k,
                          data=b"\x00\x01\x00\x00" + struct.pack("<d", k * 0.5) + bytes(k % 7))
        w.finish()


def test_overlapping_chunks_come_out_in_log_time_order_as_mcap_reads_them(tmp_path):
    out = tmp_path / "s.mcap"
    _write_shuffled(out)
    with open(out, "rb") as f:
        cis = sorted(make_reader(f).get_summary().chunk_indexes, key=lambda c: c.message_start_time)
    assert any(b.message_start_time <= a.message_end_time for a, b in zip(cis, cis[1:]))  # they overlap
    file_order = _mcap_messages(out, log_time_order=False)
    assert _ours(out, log_time_order=False) == file_order
    ours = _ours(out)
    assert ours == sorted(file_order, key=lambda m: m[1])  # stable: file order among equal log times
    assert sorted(ours) == sorted(_mcap_messages(out))
    assert [m for m in ours if m[0] == "/t1"] == _ours(out, topics=["/t1"])
    cut = ours[len(ours) // 2][1]
    assert _ours(out, start_ns=cut) == [m for m in ours if m[1] >= cut]


def test_uncompressed_chunks(tmp_path):
    out = tmp_path / "s.mcap"
    _write_shuffled(out, n=500, compression=CompressionType.NONE)
    assert sorted(_ours(out)) == sorted(_mcap_messages(out))
    w = write_session(tmp_path / "n.mcap", n=300, compression="none")
    w.close()
    assert _ours(tmp_path / "n.mcap") == _mcap_messages(tmp_path / "n.mcap")


def test_a_damaged_message_index_does_not_lose_or_invent_messages(tmp_path):
    """Message-index records carry no CRC: an offset pointing elsewhere, or an entry pointing into the
    middle of a record, must not change what is read (the chunk's own records are walked instead)."""
    out = tmp_path / "s.mcap"
    write_session(out, n=2000, chunk_size=8 * 1024).close()
    want = _ours(out)
    with open(out, "rb") as f:
        summary = make_reader(f).get_summary()
    data = bytearray(out.read_bytes())
    for ci in summary.chunk_indexes[:3]:
        at = min(ci.message_index_offsets.values())
        # entry 1 of the first message index: (log_time u64, offset u64) from byte at + 15
        struct.pack_into("<Q", data, at + 15 + 16 + 8, struct.unpack_from("<Q", data, at + 15 + 16 + 8)[0] + 3)
    struct.pack_into("<Q", data, min(summary.chunk_indexes[3].message_index_offsets.values()) + 15 + 8, 10 ** 9)
    bad = tmp_path / "bad.mcap"
    bad.write_bytes(bytes(data))
    assert _ours(bad) == want
    with open(bad, "rb") as f:
        b = read_chunk(f, summary.chunk_indexes[0])
    assert len(b) == sum(1 for m in _ours(out, log_time_order=False)
                         if summary.chunk_indexes[0].message_start_time <= m[1] <= summary.chunk_indexes[0].message_end_time)
    cols = read_columns(bad)
    np.testing.assert_array_equal(cols["/gear/displacement"].values[:, 0], [k * 0.125 - 3.0 for k in range(2000)])
    assert cols["/gear/plant_state"].label == "t,x1,x2,x3,v"
