"""gear_sim.recording.writer: the files it writes (no ROS nodes), flushing, refused paths, write failures.

Files written here are checked by independent readers: ``mcap``'s stream
reader with CRC validation (chunks, data section) plus a summary CRC computed
there (``recording_files.check_file_crcs``), ``mcap``'s seeking reader, and
``rosbags`` (both ``rosbag2.Reader`` and ``highlevel.AnyReader``, which decode
with the schema text stored in the file).
"""
from __future__ import annotations

import pytest
from mcap.reader import make_reader

from gear_sim.recording import typehash
from gear_sim.recording.reader import decode, iter_messages, read_summary
from gear_sim.recording.writer import McapSessionWriter, RecordingError

from recording_files import ROSBAG2_QOS_TEXT, _samples, check_file_crcs, write_session


def test_written_file_is_valid_rosbag2_mcap(tmp_path):
    out = tmp_path / "s.mcap"
    w = write_session(out, n=500)
    assert w.part_path.exists() and not out.exists()
    assert w.close() == out
    assert out.exists() and not w.part_path.exists()

    info = check_file_crcs(out)
    assert info["header"].profile == "ros2"
    assert info["compression"] == {"zstd"}
    assert info["chunks"] >= 1 and info["message_indexes"] >= 3 * info["chunks"]
    assert info["statistics"].message_count == 1500

    with open(out, "rb") as f:
        summary = make_reader(f, validate_crcs=True).get_summary()
    assert summary.statistics.message_count == 1500
    assert {summary.schemas[c.schema_id].encoding for c in summary.channels.values()} == {"ros2msg"}
    assert {c.message_encoding for c in summary.channels.values()} == {"cdr"}
    for c in summary.channels.values():
        assert c.metadata["offered_qos_profiles"] == ROSBAG2_QOS_TEXT
        assert c.metadata["topic_type_hash"] == typehash.type_hash(summary.schemas[c.schema_id].name)
    assert all(ci.message_index_length > 0 for ci in summary.chunk_indexes)

    # our reader: counts, times, decoded values
    s = read_summary(out)
    assert s.message_count == 1500 and {t.message_count for t in s.topics.values()} == {500}
    samples = _samples(500)
    got = {"/gear/displacement": [], "/gear/plant_state": [], "/clock": []}
    for m in iter_messages(out):
        got[m.topic].append((m, decode(m)))
    for k, ((m0, d0), (m1, d1), (m2, d2)) in enumerate(zip(*got.values())):
        assert d0.data == samples[k][0].data
        assert list(d1.data) == list(samples[k][1].data) and d1.layout.dim[0].label == "t,x1,x2,x3,v"
        assert (d2.clock.sec, d2.clock.nanosec) == (samples[k][2].clock.sec, samples[k][2].clock.nanosec)
        assert m0.sequence == k + 1 and m0.publish_time_ns == m0.log_time_ns - 500


def test_rosbags_reads_the_file_with_our_schemas(tmp_path):
    from rosbags.highlevel import AnyReader
    from rosbags.rosbag2 import Reader

    out = tmp_path / "s.mcap"
    write_session(out, n=200).close()
    samples = _samples(200)
    with Reader(out) as r:
        conns = {c.topic: c for c in r.connections}
        assert {t: c.msgcount for t, c in conns.items()} == {"/gear/displacement": 200, "/gear/plant_state": 200, "/clock": 200}
        qos = conns["/gear/plant_state"].ext.offered_qos_profiles
        assert qos[0].reliability.name == "RELIABLE" and qos[0].history.name == "UNKNOWN"
        assert conns["/clock"].msgtype == "rosgraph_msgs/msg/Clock"
    with AnyReader([out]) as r:
        values = {"/gear/displacement": [], "/gear/plant_state": [], "/clock": []}
        for conn, ts, raw in r.messages():
            values[conn.topic].append(r.deserialize(raw, conn.msgtype))
    assert [m.data for m in values["/gear/displacement"]] == [s[0].data for s in samples]
    assert [list(m.data) for m in values["/gear/plant_state"]] == [list(s[1].data) for s in samples]
    assert [m.layout.dim[0].label for m in values["/gear/plant_state"]] == ["t,x1,x2,x3,v"] * 200
    assert [(m.clock.sec, m.clock.nanosec) for m in values["/clock"]] == \
        [(s[2].clock.sec, s[2].clock.nanosec) for s in samples]


def test_flush_puts_finished_chunks_on_disk(tmp_path):
    out = tmp_path / "f.mcap"
    w = write_session(out, n=50, flush_interval_s=0.05)
    size_before = w.part_path.stat().st_size
    w.flush()
    size_after = w.part_path.stat().st_size
    assert size_after > size_before + 50 * 20  # the open chunk went to the file
    w.flush_if_due()
    assert not w.flush_if_due()  # nothing due right after a flush
    w.close()


def test_existing_files_and_bad_folders_are_refused(tmp_path):
    out = tmp_path / "x.mcap"
    out.write_bytes(b"keep me")
    with pytest.raises(RecordingError, match="already exists"):
        McapSessionWriter(out)
    assert out.read_bytes() == b"keep me"
    (tmp_path / "y.mcap.part").write_bytes(b"")
    with pytest.raises(RecordingError, match="recover"):
        McapSessionWriter(tmp_path / "y.mcap")
    with pytest.raises(RecordingError, match="does not exist"):
        McapSessionWriter(tmp_path / "no" / "such" / "dir.mcap")
    afile = tmp_path / "plain"
    afile.write_text("")
    with pytest.raises(RecordingError, match="does not exist|Not a directory"):
        McapSessionWriter(afile / "z.mcap")
    with pytest.raises(ValueError, match="flush_interval_s"):
        McapSessionWriter(tmp_path / "ok.mcap", flush_interval_s=0)
    with pytest.raises(ValueError, match="compression"):
        McapSessionWriter(tmp_path / "ok.mcap", compression="lzma")


def test_write_failure_raises_and_never_renames(tmp_path, monkeypatch):
    """A stream that fails like a full disk (ENOSPC) on the first flush after the header."""
    import errno
    import io

    out = tmp_path / "full.mcap"
    w = write_session(out, n=20)
    real = w._stream

    class FullDisk(io.RawIOBase):
        def write(self, b):
            raise OSError(errno.ENOSPC, "No space left on device")

    w._stream = w._writer._Writer__stream = FullDisk()
    with pytest.raises(RecordingError, match=r"No space left on device \(ENOSPC\)"):
        w.flush()
    assert w.failed is not None
    with pytest.raises(RecordingError, match="No space left"):
        w.write(1, b"\x00\x01\x00\x00", 1, 1)
    with pytest.raises(RecordingError):
        w.close()
    real.close()
    assert not out.exists() and w.part_path.exists()
