"""The replay node: timing, rate, start offset, topic filter, loop and /clock (real processes).

The input is a recording with known log times written by McapSessionWriter
(200 Hz for 2 s); a separate subscriber process (test_recording_peers.py)
receives what the real replay process publishes.
"""
from __future__ import annotations

import json
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from gear_sim.transport.playback import in_sent_order, play_pass
from gear_sim.storage.reader import RecordedMessage

from recording_files import GRAPH_QOS
from test_recording_ros import PEERS, finish, signal_group, start, text_of
from ros_peers import run_or_dump

T0 = 1_700_000_000_000_000_000  # first log time, ns since the epoch
N = 400                         # samples
PERIOD_NS = 5_000_000           # 200 Hz


def make_recording(path: Path) -> Path:
    from rclpy.serialization import serialize_message
    from rosgraph_msgs.msg import Clock
    from std_msgs.msg import Float64, Float64MultiArray

    from gear_sim.qos import to_yaml
    from gear_sim.storage.writer import McapSessionWriter

    qos = to_yaml([GRAPH_QOS])
    w = McapSessionWriter(path)
    d = w.add_channel("/gear/displacement", "std_msgs/msg/Float64", offered_qos_profiles=qos)
    s = w.add_channel("/gear/plant_state", "std_msgs/msg/Float64MultiArray", offered_qos_profiles=qos)
    c = w.add_channel("/clock", "rosgraph_msgs/msg/Clock", offered_qos_profiles=qos)
    for k in range(N):
        t = T0 + k * PERIOD_NS
        clock = Clock()
        clock.clock.sec, clock.clock.nanosec = divmod(k * 10_000_000, 1_000_000_000)
        w.write(c, serialize_message(clock), t, t)
        w.write(d, serialize_message(Float64(data=float(k))), t + 1, t)
        w.write(s, serialize_message(Float64MultiArray(data=[k * 0.01, float(k), 2.0 * k, 0.0, -1.0])), t + 2, t)
    w.close()
    return path


@pytest.fixture(scope="module")
def recording(tmp_path_factory) -> Path:
    return make_recording(tmp_path_factory.mktemp("replay") / "rec.mcap")


def replay_cmd(path: Path, *extra: str) -> list[str]:
    return [sys.executable, "-m", "gear_sim.cli.replay", str(path), "--wait-for-subscribers", "1",
            "--delay", "0.3", *extra]


def subscriber(tmp_path: Path, env: dict, topics, count: int = 0, timeout: float = 60.0) -> subprocess.Popen:
    return start([sys.executable, PEERS, "subscribe", "--topics", *topics, "--out", str(tmp_path / "sub.json"),
                  "--count", str(count), "--timeout", str(timeout)], env, tmp_path, "sub")


def received(tmp_path: Path) -> dict:
    return json.loads((tmp_path / "sub.json").read_text())


def replayed(where: Path, rep: subprocess.Popen, sub: subprocess.Popen) -> dict:
    """Wait for the replay and the subscriber to exit with 0 (killing what is left), then what it received."""
    try:
        assert rep.wait(timeout=60) == 0, text_of(where, "rep")
        assert sub.wait(timeout=30) == 0, text_of(where, "sub")
    finally:
        finish([rep, sub])
    return received(where)


@pytest.mark.realtime
@pytest.mark.ros
def test_replay_keeps_original_timing_and_values(tmp_path, ros_env, recording):
    topics = ["/gear/displacement", "/gear/plant_state", "/clock"]
    sub = subscriber(tmp_path, ros_env, topics, count=3 * N)
    rep = start(replay_cmd(recording, "--quiet"), ros_env, tmp_path, "rep")
    got = replayed(tmp_path, rep, sub)
    assert [v for _, v in got["/gear/displacement"]] == [float(k) for k in range(N)]
    assert [v[0] for _, v in got["/gear/plant_state"]] == [[k * 0.01, float(k), 2.0 * k, 0.0, -1.0] for k in range(N)]
    assert [v for _, v in got["/clock"]] == [list(divmod(k * 10_000_000, 1_000_000_000)) for k in range(N)]
    # original spacing: receive times follow the log times (5 ms apart), not a burst
    recv = [t for t, _ in got["/gear/displacement"]]
    offsets = [(recv[k] - recv[0]) - k * PERIOD_NS for k in range(N)]
    assert abs((recv[-1] - recv[0]) * 1e-9 - (N - 1) * PERIOD_NS * 1e-9) < 0.1
    assert max(abs(o) for o in offsets) < 0.15e9
    out, _ = text_of(tmp_path, "rep")
    assert "published 1200 messages on 3 topics" in out


@pytest.mark.realtime
@pytest.mark.ros
def test_replay_rate_start_offset_and_topic_filter(tmp_path, ros_env, recording):
    sub = subscriber(tmp_path, ros_env, ["/gear/displacement", "/gear/plant_state"], count=N // 2)
    rep = start(replay_cmd(recording, "--rate", "2", "--start-offset", "1.0", "--topics", "/gear/displacement"),
                ros_env, tmp_path, "rep")
    got = replayed(tmp_path, rep, sub)
    # from 1.0 s into the recording: samples 200..399, only the chosen topic
    assert [v for _, v in got["/gear/displacement"]] == [float(k) for k in range(N // 2, N)]
    assert got["/gear/plant_state"] == []
    recv = [t for t, _ in got["/gear/displacement"]]
    span = (recv[-1] - recv[0]) * 1e-9
    assert abs(span - (N // 2 - 1) * PERIOD_NS * 1e-9 / 2) < 0.1  # twice as fast: ~0.5 s, not ~1 s


# the /clock it publishes at 50 Hz must stay within each pass's recorded times: a timing test, run alone
@pytest.mark.realtime
@pytest.mark.ros
def test_replay_loops_and_drives_clock(tmp_path, ros_env, recording):
    sub = subscriber(tmp_path, ros_env, ["/gear/displacement", "/clock"], timeout=60)
    rep = start(replay_cmd(recording, "--loop", "--rate", "4", "--clock", "50", "--topics", "/gear/displacement", "/clock"),
                ros_env, tmp_path, "rep", stdout=subprocess.PIPE)
    try:
        while True:  # wait for the playing to start, then let it run about six passes (0.5 s each): at
            line = rep.stdout.readline()  # least three where the machine runs it at half the rate
            assert line, text_of(tmp_path, "rep")
            if "playing" in line:
                break
        time.sleep(3.2)
        signal_group(rep, signal.SIGINT)
        out, _ = rep.communicate(timeout=30)
        assert rep.returncode == 0
        time.sleep(0.5)
        signal_group(sub, signal.SIGINT)
        assert sub.wait(timeout=30) == 0
    finally:
        finish([rep, sub])
    assert "(stopped)" in out
    got = received(tmp_path)
    values = [v for _, v in got["/gear/displacement"]]
    passes = len(values) // N
    assert passes >= 3
    assert values[: passes * N] == [float(k) for k in range(N)] * passes  # each pass replays it all, in order
    # /clock carries the recording time (log times, ~1.7e9 s), not the recorded sim-time /clock
    clock_ns = [sec * 1_000_000_000 + nsec for _, (sec, nsec) in got["/clock"]]
    assert clock_ns and all(T0 <= c <= T0 + N * PERIOD_NS + 100_000_000 for c in clock_ns)
    rising = sum(1 for a, b in zip(clock_ns, clock_ns[1:]) if b > a)
    falls = sum(1 for a, b in zip(clock_ns, clock_ns[1:]) if b < a)
    assert falls >= passes - 1 and rising > falls  # rises within a pass, jumps back at each loop
    span_s = (got["/clock"][-1][0] - got["/clock"][0][0]) * 1e-9
    assert 0.6 * 50 * span_s <= len(clock_ns) <= 1.2 * 50 * span_s + 2  # about 50 per second


def test_replay_bad_input_exits_nonzero(tmp_path, ros_env, recording):
    def run(*args):
        return run_or_dump([sys.executable, "-m", "gear_sim.cli.replay", *map(str, args)], env=ros_env, timeout=60)

    p = run(recording, "--topics", "/nope")
    assert p.returncode == 2 and "/nope not in" in p.stderr and "/gear/displacement" in p.stderr
    p = run(recording, "--start-offset", "5")
    assert p.returncode == 2 and "--start-offset must be < the recording's length 1.995 s" in p.stderr
    p = run(recording, "--rate", "-1")
    assert p.returncode == 2 and "--rate must be a finite number > 0" in p.stderr
    part = tmp_path / "cut.mcap.part"
    part.write_bytes(recording.read_bytes()[:3000])
    p = run(part)
    assert p.returncode == 2 and "recover" in p.stderr
    p = run(tmp_path / "missing.mcap")
    assert p.returncode == 2 and "no such file" in p.stderr


def test_replay_cut_off_file_says_where_and_what_to_run(tmp_path, ros_env, recording):
    """A finished recording cut in the middle (not a .part): one line naming the byte and the recover command."""
    import re
    cut = tmp_path / "cut.mcap"
    data = recording.read_bytes()
    cut.write_bytes(data[:len(data) // 2])
    p = run_or_dump([sys.executable, "-m", "gear_sim.cli.replay", str(cut)], env=ros_env, timeout=60)
    assert p.returncode == 2  # a damaged file is bad input (docs/recording.md, "Exit status")
    lines = [line for line in p.stderr.splitlines() if line.strip()]
    assert len(lines) == 1, p.stderr
    assert re.search(r"cut off or damaged at byte \d+", lines[0])
    assert f"gear-sim recover {cut} -o FIXED.mcap" in lines[0]
    assert "opcode" not in lines[0] and "exceeds limit" not in lines[0]


def _msgs(times_ns):
    return [RecordedMessage("/t", "std_msgs/msg/Float64", t, t, 0, b"") for t in times_ns]


class FakeTime:
    def __init__(self):
        self.now = 10_000_000_000

    def now_ns(self) -> int:
        return self.now

    def sleep(self, s: float) -> None:
        self.now += max(int(s * 1e9), 1)


def test_playback_schedule_rate_and_clock_without_ros():
    ft = FakeTime()
    sent, ticks = [], []
    res = play_pass(_msgs([5_000_000_000 + k * 100_000_000 for k in range(11)]),
                    lambda m: sent.append((ft.now, m.log_time_ns)), rate=2.0,
                    clock=ticks.append, clock_hz=10.0, now_ns=ft.now_ns, sleep=ft.sleep)
    start = sent[0][0]
    for wall, log in sent:  # due at (log - first) / rate, never early, at most 1 ms late
        due = start + (log - 5_000_000_000) / 2.0
        assert due <= wall <= due + 1_000_000
    assert res.published == {"/t": 11} and not res.stopped
    assert ticks[0] == 5_000_000_000 and ticks == sorted(ticks)
    assert len(ticks) == 6  # 0.5 s of wall time at 10 Hz, both ends
    assert all(abs(b - a - 200_000_000) < 2_000_000 for a, b in zip(ticks, ticks[1:]))  # 0.1 s wall = 0.2 s bag
    begin = ft.now
    stopped = play_pass(_msgs([0, 10**9, 2 * 10**9]), lambda m: None, stop=lambda: ft.now > begin + 5 * 10**8,
                        now_ns=ft.now_ns, sleep=ft.sleep)
    assert stopped.stopped and stopped.published == {"/t": 1}
    with pytest.raises(ValueError, match="rate"):
        play_pass([], lambda m: None, rate=0)


def _sent(pairs):
    """Messages (log time, publish time) with the publish time as value, in the order given."""
    return [RecordedMessage("/t", "std_msgs/msg/Float64", log, pub, i + 1, b"") for i, (log, pub) in enumerate(pairs)]


def test_sent_order_sorts_by_publish_time_within_the_read_ahead_and_counts_the_rest():
    # a reliable reader missed 5..9 and got them after 10..14 (log order), repaired by the protocol
    sent = list(range(5)) + list(range(10, 15)) + list(range(5, 10)) + list(range(15, 20))
    msgs = _sent([(1000 + i, 100 * p) for i, p in enumerate(sent)])
    assert [m.publish_time_ns // 100 for m in in_sent_order(msgs, 10)] == list(range(20))
    # equal publish times keep their log order
    ties = _sent([(1, 7), (2, 5), (3, 7), (4, 5)])
    assert [m.sequence for m in in_sent_order(ties, 4)] == [2, 4, 1, 3]
    # a window too short for the delay: the late ones go out as they come, counted
    ft = FakeTime()
    res = play_pass(msgs, lambda m: None, message_order="sent", read_ahead=2, now_ns=ft.now_ns, sleep=ft.sleep)
    assert res.out_of_order == 5 and res.published == {"/t": 20}
    with pytest.raises(ValueError, match="read_ahead must be an integer >= 1"):
        list(in_sent_order(msgs, 0))
    with pytest.raises(ValueError, match="message_order must be one of received, sent"):
        play_pass(msgs, lambda m: None, message_order="publish")


def test_sent_order_times_the_messages_by_their_publish_times():
    ft = FakeTime()
    got = []
    # logged 1 s apart, published 0.1 s apart, the second published first
    msgs = _sent([(5_000_000_000, 200_000_000), (6_000_000_000, 100_000_000), (7_000_000_000, 300_000_000)])
    res = play_pass(msgs, lambda m: got.append((ft.now, m.publish_time_ns)), message_order="sent",
                    now_ns=ft.now_ns, sleep=ft.sleep)
    assert [p for _, p in got] == [100_000_000, 200_000_000, 300_000_000] and res.out_of_order == 0
    start = got[0][0]
    for wall, pub in got:
        due = start + (pub - 100_000_000)
        assert due <= wall <= due + 1_000_000
    assert res.bag_start_ns == 100_000_000 and res.bag_end_ns == 300_000_000


@pytest.mark.realtime
@pytest.mark.ros
def test_replay_in_the_order_sent_or_received(tmp_path, ros_env):
    """A recording whose log order is not the publication order (samples 40..59 logged after 60..79):
    --message-order received (the default) sends them as logged, sent as published."""
    from rclpy.serialization import serialize_message
    from std_msgs.msg import Float64

    from gear_sim.qos import to_yaml
    from gear_sim.storage.writer import McapSessionWriter

    n = 100
    order = list(range(40)) + list(range(60, 80)) + list(range(40, 60)) + list(range(80, n))
    path = tmp_path / "late.mcap"
    w = McapSessionWriter(path)
    d = w.add_channel("/gear/displacement", "std_msgs/msg/Float64", offered_qos_profiles=to_yaml([GRAPH_QOS]))
    for i, k in enumerate(order):  # logged 5 ms apart in this order; published 5 ms apart in sample order
        w.write(d, serialize_message(Float64(data=float(k))), T0 + i * PERIOD_NS, T0 + k * PERIOD_NS - 1000, k + 1)
    w.close()
    for how, want in (("received", order), ("sent", list(range(n)))):
        where = tmp_path / how
        where.mkdir()
        sub = subscriber(where, ros_env, ["/gear/displacement"], count=n)
        rep = start(replay_cmd(path, "--message-order", how), ros_env, where, "rep")
        assert [int(v) for _, v in replayed(where, rep, sub)["/gear/displacement"]] == want, how
        out, err = text_of(where, "rep")
        assert f"published {n} messages on 1 topics" in out and "out of their publish-time order" not in err, how
