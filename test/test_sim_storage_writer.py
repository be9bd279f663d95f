"""gear_sim.storage.writer: the files it writes (no ROS nodes), flushing, refused paths, write failures.

Files written here are checked by independent readers: ``mcap``'s stream
reader with CRC validation (chunks, data section) plus a summary CRC computed
there (``recording_files.check_file_crcs``), ``mcap``'s seeking reader, and
``rosbags`` (both ``rosbag2.Reader`` and ``highlevel.AnyReader``, which decode
with the schema text stored in the file).
"""
from __future__ import annotations

import pytest
from mcap.reader import make_reader

from gear_sim.storage import typehash
from gear_sim.storage.reader import decode, iter_messages, read_summary
from gear_sim.storage.partfile import RecordingError
from gear_sim.storage.writer import McapSessionWriter

from recording_files import (ROSBAG2_QOS_TEXT, SESSION_TYPES, _samples, _serialize, check_bag_folder,
                             check_file_crcs, write_session)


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


def test_the_output_folders_are_made(tmp_path):
    """As ``ros2 bag record`` makes its output folder: ``run/session.mcap`` with no ``run`` yet."""
    out = tmp_path / "run" / "deeper" / "session.mcap"
    w = write_session(out, n=10, t0=1_700_000_000_000_000_000)
    assert w.part_path.is_file()
    w.close()
    assert read_summary(out).message_count == 10 * len(SESSION_TYPES)
    assert (out.parent / "metadata.yaml").is_file()


def test_existing_files_and_bad_folders_are_refused(tmp_path):
    out = tmp_path / "x.mcap"
    out.write_bytes(b"keep me")
    with pytest.raises(RecordingError, match="already exists"):
        McapSessionWriter(out)
    assert out.read_bytes() == b"keep me"
    (tmp_path / "y.mcap.part").write_bytes(b"")
    with pytest.raises(RecordingError, match="recover"):
        McapSessionWriter(tmp_path / "y.mcap")
    afile = tmp_path / "plain"
    afile.write_text("")
    with pytest.raises(RecordingError, match=f"cannot make its folder {afile}: .*(File exists|Not a directory)"):
        McapSessionWriter(afile / "z.mcap")
    with pytest.raises(RecordingError, match=f"cannot make its folder {afile / 'sub'}: .*Not a directory"):
        McapSessionWriter(afile / "sub" / "z.mcap")
    assert afile.read_text() == ""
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

    w._stream = w._writer.stream = FullDisk()
    with pytest.raises(RecordingError, match=r"No space left on device \(ENOSPC\)"):
        w.flush()
    assert w.failed is not None
    with pytest.raises(RecordingError, match="No space left"):
        w.write(1, b"\x00\x01\x00\x00", 1, 1)
    with pytest.raises(RecordingError):
        w.close()
    real.close()
    assert not out.exists() and w.part_path.exists()


# -- log-time order in file order ----------------------------------------------------------------

class _Clock:
    """A monotonic clock the test moves by hand."""

    def __init__(self, t: float = 1000.0) -> None:
        self.t = t

    def __call__(self) -> float:
        return self.t


def _file_order(path) -> list[tuple[int, int]]:
    """(channel id, log time) of every message in the order the bytes hold them (a streaming
    read, chunk by chunk, CRCs checked); a cut-off file is read up to its last complete record."""
    from mcap.records import Message
    from mcap.stream_reader import StreamReader

    out = []
    try:
        for rec in StreamReader(str(path), validate_crcs=True).records:
            if isinstance(rec, Message):
                out.append((rec.channel_id, rec.log_time))
    except Exception:  # noqa: BLE001 - the end of a .part (no footer)
        if not str(path).endswith(".part"):
            raise
    return out


def _drained_in_blocks(w: McapSessionWriter, clock: _Clock, seconds: float, *, block: int, period_ns: int,
                       t0: int = 1_700_000_000_000_000_000, observe=None) -> list[tuple[int, int]]:
    """Two topics, one message each every ``period_ns``, taken the way the recorder's callbacks
    take them: ``block`` queued messages of the first topic, then ``block`` of the second, so log
    time steps back by up to ``block * period_ns`` at each switch. The clock runs with the log
    times (arrival 1 ms after the log time). Returns (channel id, log time) in arrival order."""
    from std_msgs.msg import Float64
    from rclpy.serialization import serialize_message

    a = w.add_channel("/gear/displacement", "std_msgs/msg/Float64")
    b = w.add_channel("/gear/control", "std_msgs/msg/Float64")
    data = serialize_message(Float64(data=1.0))
    arrivals = []
    n = int(seconds * 1e9 / period_ns)
    for start in range(0, n, block):
        ks = range(start, min(start + block, n))
        clock.t = 1000.0 + ks[-1] * period_ns * 1e-9 + 0.001
        for cid in (a, b):
            for k in ks:
                w.write(cid, data, t0 + k * period_ns, t0 + k * period_ns - 100, k + 1)
                arrivals.append((cid, t0 + k * period_ns))
        w.flush_if_due()
        if observe is not None:
            observe(arrivals)
    return arrivals


def _backward_steps(order: list[tuple[int, int]]) -> int:
    return sum(1 for (_, x), (_, y) in zip(order, order[1:]) if y < x)


def test_file_order_is_log_time_order_when_the_recorder_drains_in_blocks(tmp_path):
    """The recorder takes up to 256 messages of one subscription per callback, so log times come
    in backwards between topics (8 ms steps here, the largest step seen in a real session). Read in
    file order, the file never goes back in time, within a chunk or from one chunk to the next."""
    clock = _Clock()
    out = tmp_path / "blocks.mcap"
    w = McapSessionWriter(out, flush_interval_s=0.25, clock=clock)
    arrivals = _drained_in_blocks(w, clock, 3.0, block=16, period_ns=500_000)
    assert _backward_steps(arrivals) > 100  # what the writer was given goes back in time a lot
    w.close()
    order = _file_order(out)
    assert sorted(order) == sorted(arrivals)  # every message, once
    assert _backward_steps(order) == 0
    assert w.stats.late_messages == 0 and w.stats.max_lateness_ns == 0
    with open(out, "rb") as f:
        summary = make_reader(f).get_summary()
    assert len(summary.chunk_indexes) >= 10  # the order holds across many chunk boundaries
    ends = [(ci.message_start_time, ci.message_end_time) for ci in summary.chunk_indexes]
    assert all(e0[1] <= e1[0] for e0, e1 in zip(ends, ends[1:]))
    # the streaming order is also what the mcap library's unordered read gives
    with open(out, "rb") as f:
        times = [m.log_time for _, _, m in make_reader(f).iter_messages(log_time_order=False)]
    assert times == sorted(times)


def test_a_message_older_than_the_disk_is_written_and_counted(tmp_path):
    """A message that arrives after newer ones are on disk cannot be sorted in: it is kept
    (first in its chunk) and counted, and the file holds every message."""
    from std_msgs.msg import Float64
    from rclpy.serialization import serialize_message

    clock = _Clock()
    out = tmp_path / "late.mcap"
    w = McapSessionWriter(out, flush_interval_s=0.2, clock=clock)
    cid = w.add_channel("/gear/displacement", "std_msgs/msg/Float64")
    data = serialize_message(Float64(data=2.0))
    t0 = 1_700_000_000_000_000_000
    for k in range(1000):  # 1 s at 1 kHz
        clock.t = 1000.0 + k * 1e-3
        w.write(cid, data, t0 + k * 1_000_000, t0, k)
        w.flush_if_due()
    clock.t += 0.5
    assert w.flush_if_due() and w.pending_count == 0
    w.write(cid, data, t0 + 100_000_000, t0, 5000)   # 899 ms older than the newest on disk
    w.write(cid, data, t0 + 1_500_000_000, t0, 5001)
    w.close()
    order = _file_order(out)
    assert len(order) == 1002 and _backward_steps(order) == 1
    assert w.stats.late_messages == 1 and w.stats.max_lateness_ns == 899_000_000
    assert read_summary(out).message_count == 1002


def test_a_flush_never_holds_back_a_message_older_than_one_it_writes(tmp_path):
    """Two topics taken a moment apart in the order opposite to their log times (the recorder takes
    the queues in turn), the flush falling just over a reorder window after the first was taken: it
    writes both, the older first, instead of writing the first (it waited a window) and holding the
    other (it did not yet), which put a message 4 ms older after it in the file."""
    from std_msgs.msg import Float64
    from rclpy.serialization import serialize_message

    clock = _Clock(1000.0)
    out = tmp_path / "straddle.mcap"
    w = McapSessionWriter(out, flush_interval_s=0.1, reorder_window_s=0.05, clock=clock)
    a = w.add_channel("/gear/displacement", "std_msgs/msg/Float64")
    b = w.add_channel("/clock", "std_msgs/msg/Float64")
    data = serialize_message(Float64(data=1.0))
    t0 = 1_700_000_000_000_000_000
    w.write(a, data, t0 + 4_000_000, t0 + 3_900_000, 1)  # taken at 1000.000
    clock.t = 1000.002
    w.write(b, data, t0, t0 - 100_000, 1)  # taken 2 ms later, received 4 ms earlier
    clock.t = 1000.0505  # a window after the first was taken, not yet after the second
    assert w.flush_if_due()
    assert w.pending_count == 0  # both written at once, in log-time order
    clock.t = 1000.2
    w.write(a, data, t0 + 150_000_000, t0, 2)
    w.close()
    order = _file_order(out)
    assert [t for _, t in order] == [t0, t0 + 4_000_000, t0 + 150_000_000]
    assert w.stats.late_messages == 0


def _stalled_recorder(w: McapSessionWriter, clock: _Clock, *, horizon: bool, passes: int = 8,
                      stall_s: float = 0.19, take_s: float = 50e-6, period_ns: int = 500_000) -> list:
    """Two topics published every ``period_ns``; a recorder that wakes every ``stall_s`` and then takes
    each topic's queue until it is empty (``take_s`` per message), as :meth:`Recorder.take_all` does,
    setting ``w.horizon_ns`` after each queue if ``horizon``.  Log time is the wall clock at publication;
    a message can be taken once that time has come.  Returns (channel id, log time) in arrival order."""
    from std_msgs.msg import Float64
    from rclpy.serialization import serialize_message

    t0 = 1_700_000_000_000_000_000
    data = serialize_message(Float64(data=1.0))
    chans = [w.add_channel("/gear/displacement", "std_msgs/msg/Float64"),
             w.add_channel("/gear/control", "std_msgs/msg/Float64")]
    wall_ns = (lambda: t0 + int(round((clock.t - 1000.0) * 1e9)))
    next_k = {c: 0 for c in chans}
    horizons = {c: t0 for c in chans}  # subscribed at t0
    if horizon:
        w.horizon_ns = t0
    arrivals = []
    for _ in range(passes):
        clock.t += stall_s
        for c in chans:
            began = wall_ns()
            while t0 + next_k[c] * period_ns <= wall_ns():
                k = next_k[c]
                w.write(c, data, t0 + k * period_ns, t0 + k * period_ns - 100, k + 1)
                arrivals.append((c, t0 + k * period_ns))
                next_k[c] += 1
                clock.t += take_s
            horizons[c] = began  # drained: what is still to come was received after the turn began
            if horizon:
                w.horizon_ns = min(horizons.values())
        w.flush_if_due()
    return arrivals


@pytest.mark.parametrize("horizon", [False, True])
def test_a_recorder_lagging_more_than_the_window_still_writes_in_log_time_order(tmp_path, horizon):
    """A recorder stalled for 0.19 s takes one topic's backlog (0.19 s of messages) before the next
    one's; a periodic flush that falls due in the middle of the first queue must not write messages
    of it that the second queue's messages precede.  Going by the reorder window alone (0.05 s) it
    does, and the file steps back; with the recorder's horizon it never does."""
    clock = _Clock()
    out = tmp_path / "stalled.mcap"
    w = McapSessionWriter(out, flush_interval_s=0.25, clock=clock)
    arrivals = _stalled_recorder(w, clock, horizon=horizon)
    w.close()
    order = _file_order(out)
    assert sorted(order) == sorted(arrivals)
    if horizon:
        assert _backward_steps(order) == 0
        assert w.stats.late_messages == 0
    else:  # the window alone: what the horizon is for
        assert _backward_steps(order) > 0 and w.stats.late_messages > 0


def test_the_horizon_keeps_the_flush_bound_on_what_a_kill_loses(tmp_path):
    """A horizon that lags (a queue the recorder does not drain) holds a message back at most once."""
    clock = _Clock()
    out = tmp_path / "lag.mcap"
    w = McapSessionWriter(out, flush_interval_s=0.25, clock=clock)
    cid = w.add_channel("/gear/displacement", "std_msgs/msg/Float64")
    w.horizon_ns = 0  # nothing is known to be complete
    t0 = 1_700_000_000_000_000_000
    for k in range(1000):  # 1 s at 1 kHz
        clock.t = 1000.0 + k * 1e-3
        w.write(cid, b"\x00\x01\x00\x00" + bytes(8), t0 + k * 1_000_000, t0, k)
        w.flush_if_due()
    # every message that arrived 0.25 s or more ago is on disk
    on_disk = {t for _, t in _file_order(w.part_path)}
    assert {t0 + k * 1_000_000 for k in range(750)} <= on_disk
    w.abort()


def test_ordering_keeps_the_flush_bound_on_what_a_kill_loses(tmp_path):
    """Holding messages back to sort them must not hold them longer: after every periodic flush,
    each message that arrived flush_interval_s or more ago is in the .part, read as a killed file is."""
    clock = _Clock()
    out = tmp_path / "kill.mcap"
    flush_s = 0.25
    notice_s = 16 * 0.0005  # the writer sees the clock once per block of 16 samples
    w = McapSessionWriter(out, flush_interval_s=flush_s, clock=clock)
    checked = []
    arrival_time = {}

    def observe(arrivals):
        now = clock.t
        for item in arrivals[len(arrival_time):]:
            arrival_time[item] = now
        if len(checked) < 40 and len(arrival_time) % (32 * 7) == 0:
            on_disk = set(_file_order(w.part_path))
            due = {m for m, t in arrival_time.items() if now - t >= flush_s + notice_s + 1e-9}
            assert due <= on_disk, f"at {now:.3f}: {len(due - on_disk)} messages older than {flush_s} s not on disk"
            checked.append(len(due))

    _drained_in_blocks(w, clock, 4.0, block=16, period_ns=500_000, observe=observe)
    assert len(checked) >= 10 and max(checked) > 0
    w.abort()


def test_reorder_window_is_checked(tmp_path):
    with pytest.raises(ValueError, match="reorder_window_s"):
        McapSessionWriter(tmp_path / "w.mcap", flush_interval_s=0.2, reorder_window_s=0.15)
    with pytest.raises(ValueError, match="reorder_window_s"):
        McapSessionWriter(tmp_path / "w.mcap", reorder_window_s=-1)
    w = McapSessionWriter(tmp_path / "w.mcap", flush_interval_s=0.02)
    assert w.reorder_window_s == 0.01  # the default shrinks with a short flush interval
    w.abort()


# -- the folder is a bag: rosbag2's metadata.yaml ---------------------------------------------

def test_close_makes_the_folder_a_bag(tmp_path):
    folder = tmp_path / "run1"
    folder.mkdir()
    out = folder / "session.mcap"
    t0 = 1_700_000_000_000_000_000
    w = write_session(out, n=300, t0=t0)
    assert not (folder / "metadata.yaml").exists()  # only a finished file is a bag
    w.close()
    assert w.bag_metadata_path == folder / "metadata.yaml" and w.notes == []
    assert sorted(p.name for p in folder.iterdir()) == ["metadata.yaml", "session.mcap"]
    check_bag_folder(folder, "session.mcap", {t: 300 for t in SESSION_TYPES}, SESSION_TYPES,
                      t0, t0 + 299 * 1_000_000 + 2)


def test_metadata_matches_what_rosbags_writes_for_rosbag2_version_9(tmp_path):
    """rosbags' writer writes metadata.yaml as rosbag2 does (version 9); for the same topics,
    QoS, hashes and times, ours reads back the same, apart from the file name and ros_distro."""
    import yaml
    from rosbags.rosbag2 import StoragePlugin, Writer
    from rosbags.rosbag2.metadata import parse_qos
    from rosbags.typesys import Stores, get_typestore

    t0 = 1_700_000_000_000_000_000
    ours = tmp_path / "ours"
    ours.mkdir()
    write_session(ours / "s.mcap", n=20, t0=t0).close()
    store = get_typestore(Stores.ROS2_JAZZY)
    theirs = tmp_path / "theirs"
    rw = Writer(theirs, version=9, storage_plugin=StoragePlugin.MCAP)
    rw.open()
    qos = parse_qos(ROSBAG2_QOS_TEXT)
    conns = [rw.add_connection(t, ty, typestore=store, offered_qos_profiles=qos) for t, ty in SESSION_TYPES.items()]
    samples = _samples(20)
    for k in range(20):
        for j, conn in enumerate(conns):
            rw.write(conn, t0 + k * 1_000_000 + j, _serialize(samples[k][j]))
    rw.close()
    a = yaml.safe_load((ours / "metadata.yaml").read_text())["rosbag2_bagfile_information"]
    b = yaml.safe_load((theirs / "metadata.yaml").read_text())["rosbag2_bagfile_information"]
    name_b = b["relative_file_paths"][0]
    assert b["ros_distro"] == "rosbags"
    b["ros_distro"] = a["ros_distro"]
    b["relative_file_paths"] = ["s.mcap"]
    b["files"][0]["path"] = "s.mcap"
    assert name_b.endswith(".mcap")
    assert a == b


def test_metadata_of_another_bag_is_never_replaced(tmp_path):
    foreign = "rosbag2_bagfile_information:\n  version: 9\n  relative_file_paths:\n    - other.mcap\n"
    (tmp_path / "metadata.yaml").write_text(foreign)
    w = write_session(tmp_path / "mine.mcap", n=10)
    w.close()
    assert (tmp_path / "metadata.yaml").read_text() == foreign
    assert w.bag_metadata_path is None and len(w.notes) == 1
    assert "already exists" in w.notes[0] and "mine.mcap" in w.notes[0]
    # its own metadata (the same file written again) is replaced
    (tmp_path / "metadata.yaml").unlink()
    write_session(tmp_path / "mine.mcap", n=10, overwrite=True).close()
    before = (tmp_path / "metadata.yaml").read_text()
    w = write_session(tmp_path / "mine.mcap", n=25, overwrite=True)
    w.close()
    assert w.notes == [] and (tmp_path / "metadata.yaml").read_text() != before
    check_bag_folder(tmp_path, "mine.mcap", {t: 25 for t in SESSION_TYPES}, SESSION_TYPES,
                      1_700_000_000_000_000_000, 1_700_000_000_000_000_000 + 24 * 1_000_000 + 2)
    # no bag metadata when asked not to
    sub = tmp_path / "plain"
    sub.mkdir()
    write_session(sub / "x.mcap", n=5, bag_metadata=False).close()
    assert not (sub / "metadata.yaml").exists()


def test_metadata_text_layout_is_yaml_cpp_block_style():
    """The exact text for a small bag: rosbag2's key order and yaml-cpp's block layout."""
    from gear_sim.storage.bag import BagInfo, BagTopic, metadata_text

    info = BagInfo.from_times("b.mcap", [BagTopic("/a", "std_msgs/msg/Float64", "cdr", ROSBAG2_QOS_TEXT,
                                                  "RIHS01_" + "0" * 64, 3),
                                         BagTopic("/quiet", "std_msgs/msg/Float64", "cdr", "[]", "", 0)],
                              100, 350, ros_distro="jazzy")
    qos = "\n".join("          " + line for line in ROSBAG2_QOS_TEXT.split("\n"))
    assert metadata_text(info) == f"""rosbag2_bagfile_information:
  version: 9
  storage_identifier: mcap
  duration:
    nanoseconds: 250
  starting_time:
    nanoseconds_since_epoch: 100
  message_count: 3
  topics_with_message_count:
    - topic_metadata:
        name: /a
        type: std_msgs/msg/Float64
        serialization_format: cdr
        offered_qos_profiles:
{qos}
        type_description_hash: RIHS01_{"0" * 64}
      message_count: 3
    - topic_metadata:
        name: /quiet
        type: std_msgs/msg/Float64
        serialization_format: cdr
        offered_qos_profiles: []
        type_description_hash: ""
      message_count: 0
  compression_format: ""
  compression_mode: ""
  relative_file_paths:
    - b.mcap
  files:
    - path: b.mcap
      starting_time:
        nanoseconds_since_epoch: 100
      duration:
        nanoseconds: 250
      message_count: 3
  custom_data: ~
  ros_distro: jazzy
"""
    odd = BagInfo.from_times("2 runs: a.mcap", [], None, None, ros_distro="")
    import yaml
    doc = yaml.safe_load(metadata_text(odd))["rosbag2_bagfile_information"]
    assert doc["relative_file_paths"] == ["2 runs: a.mcap"] and doc["ros_distro"] == ""
    assert doc["message_count"] == 0 and doc["topics_with_message_count"] == []
