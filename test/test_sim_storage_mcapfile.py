"""gear_sim.storage.mcapfile: the batch writer writes the very bytes mcap's own Writer writes."""
from __future__ import annotations

import io

import numpy as np
import pytest
from mcap.writer import CompressionType, IndexType, Writer

from gear_sim.storage.mcapfile import McapBatchWriter

from recording_files import check_file_crcs


def _script(rng, n_batches=40):
    """A session's worth of calls: schemas and channels registered between batches of messages."""
    calls = [("schema", "std_msgs/msg/Float64", "ros2msg", b"float64 data"), ("channel", "/a", 1, {"k": "v"})]
    k = 0
    for b in range(n_batches):
        if b == 5:
            calls += [("schema", "std_msgs/msg/Float64MultiArray", "ros2msg", b"float64[] data" * 50),
                      ("channel", "/b", 2, {}), ("channel", "/c", 1, {"offered_qos_profiles": "[]"})]
        size = int(rng.integers(0, 400))
        n_ch = 1 if b < 5 else 3
        msgs = []
        for _ in range(size):
            k += 1
            msgs.append((int(rng.integers(1, n_ch + 1)), 1_000_000 + k * 1000 + int(rng.integers(0, 5000)),
                         k * 10, k % 2**32, bytes(rng.integers(0, 255, size=int(rng.integers(0, 300)), dtype=np.uint8))))
        calls.append(("batch", msgs))
        if b % 7 == 3:
            calls.append(("flush",))
    return calls


def _mcap(calls, chunk_size, compression):
    f = io.BytesIO()
    w = Writer(f, chunk_size=chunk_size, compression=compression, index_types=IndexType.ALL, repeat_channels=True,
               repeat_schemas=True, use_chunking=True, use_statistics=True, use_summary_offsets=True,
               enable_crcs=True, enable_data_crcs=True)
    w.start(profile="ros2", library="lib")
    for c in calls:
        if c[0] == "schema":
            w.register_schema(*c[1:])
        elif c[0] == "channel":
            w.register_channel(topic=c[1], message_encoding="cdr", schema_id=c[2], metadata=c[3])
        elif c[0] == "batch":
            for cid, log, pub, seq, data in c[1]:
                w.add_message(channel_id=cid, log_time=log, data=data, publish_time=pub, sequence=seq)
        else:
            w.flush()
    w.finish()
    return f.getvalue()


def _ours(calls, chunk_size, compression):
    f = io.BytesIO()
    w = McapBatchWriter(f, chunk_size=chunk_size, compression=compression)
    w.start(profile="ros2", library="lib")
    for c in calls:
        if c[0] == "schema":
            w.register_schema(*c[1:])
        elif c[0] == "channel":
            w.register_channel(c[1], "cdr", c[2], c[3])
        elif c[0] == "batch":
            if c[1]:
                cid, log, pub, seq, data = zip(*c[1])
                w.add_messages(cid, log, pub, seq, data)
        else:
            w.flush()
    w.finish()
    return f.getvalue()


@pytest.mark.parametrize("chunk_size, compression", [(1024 * 1024, "zstd"), (4096, "zstd"), (700, ""), (1, "zstd")])
def test_the_same_bytes_as_mcaps_writer(tmp_path, chunk_size, compression):
    calls = _script(np.random.default_rng(chunk_size))
    kind = {"zstd": CompressionType.ZSTD, "": CompressionType.NONE}[compression]
    want = _mcap(calls, chunk_size, kind)
    got = _ours(calls, chunk_size, compression)
    assert got == want
    path = tmp_path / "f.mcap"
    path.write_bytes(got)
    counts = check_file_crcs(path)
    assert counts["chunks"] > (5 if chunk_size < 10_000 else 0)


def test_bad_compression_is_refused():
    with pytest.raises(ValueError, match="compression must be"):
        McapBatchWriter(io.BytesIO(), compression="gzip")


def test_the_writers_memory_does_not_grow_with_the_chunks_and_no_file_is_left(tmp_path):
    """The chunk indexes wait in an unlinked temporary file beside the recording, not in memory: 4000 more
    chunks (about 600 kB of chunk index records) add less than 20 kB to what Python has allocated."""
    import tracemalloc

    path = tmp_path / "f.mcap"
    with open(path, "wb") as f:
        w = McapBatchWriter(f, chunk_size=1 << 20, compression="")
        w.start(profile="ros2", library="lib")
        w.register_schema("std_msgs/msg/Float64", "ros2msg", b"float64 data")
        cid = w.register_channel("/a", "cdr", 1, {})

        def chunks(first: int, n: int) -> None:
            for k in range(first, first + n):  # one message a chunk, as a recorder's flush closes one
                w.add_messages([cid], [k * 1000], [k * 1000], [k], [b"\x00" * 12])
                w.flush()

        tracemalloc.start()
        try:
            chunks(1, 1000)
            before = tracemalloc.get_traced_memory()[0]
            chunks(1001, 4000)
            grown = tracemalloc.get_traced_memory()[0] - before
        finally:
            tracemalloc.stop()
        assert grown < 20_000, grown
        w.finish()
    assert [p.name for p in tmp_path.iterdir()] == ["f.mcap"]
    counts = check_file_crcs(path)
    assert counts["chunks"] == 5000
