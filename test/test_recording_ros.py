"""The recorder node against a real publisher process (real rclpy/DDS, separate processes).

A test publisher (test_recording_peers.py) publishes the topic contract with
known values; the real recorder process records it; the files are checked
with independent readers (rosbags, mcap with CRC validation) and against
what the publisher says it published.
"""
from __future__ import annotations

import json
import os
import re
import resource
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from gear_sim.storage.reader import BagReadError, iter_decoded, read_summary
from gear_sim.storage.typehash import type_hash

import test_recording_peers as peers
from ros_peers import run_or_dump, wait_or_dump
from recording_files import check_bag_folder, check_file_crcs

HERE = Path(__file__).resolve().parent
PEERS = str(HERE / "test_recording_peers.py")
ALL_TOPICS = peers.LOOP_TOPICS + peers.DIAG_TOPICS
TYPES = {"/gear/displacement": "std_msgs/msg/Float64", "/gear/control": "std_msgs/msg/Float64",
         "/gear/plant_state": "std_msgs/msg/Float64MultiArray",
         "/gear/observer_state": "std_msgs/msg/Float64MultiArray", "/clock": "rosgraph_msgs/msg/Clock",
         "/gear/plant/diagnostics": "std_msgs/msg/Float64MultiArray",
         "/gear/controller/diagnostics": "std_msgs/msg/Float64MultiArray"}


class Child(subprocess.Popen):
    """A started peer or node: ``wait(timeout)`` on one still running puts its Python stacks into the
    AssertionError raised, then kills it (ros_peers.wait_or_dump)."""

    name = "child"
    cwd = "."

    def wait(self, timeout=None):
        if timeout is None:
            return super().wait()
        return wait_or_dump(self, timeout, self.name, lambda: "\n".join(text_of(self.cwd, self.name)))


def start(cmd, env, cwd, name, **kw) -> subprocess.Popen:
    out = open(Path(cwd) / f"{name}.out", "w")
    err = open(Path(cwd) / f"{name}.err", "w")
    p = Child(cmd, env=env, cwd=cwd, stdout=kw.pop("stdout", out), stderr=err,
              start_new_session=True, text=True, **kw)
    p.name, p.cwd = name, cwd
    return p


def text_of(cwd: Path, name: str) -> tuple[str, str]:
    return (Path(cwd) / f"{name}.out").read_text(), (Path(cwd) / f"{name}.err").read_text()


def signal_group(proc: subprocess.Popen, sig: int) -> None:
    try:
        os.killpg(proc.pid, sig)
    except ProcessLookupError:
        pass


def finish(procs) -> None:
    """Kill (SIGKILL to the process group) and reap each process still running."""
    for p in procs:
        if p.poll() is None:
            signal_group(p, signal.SIGKILL)
            p.wait()


def recorder_cmd(output: Path, *extra: str) -> list[str]:
    return [sys.executable, "-m", "gear_sim.cli.record", "-o", str(output), *extra]


def publisher_cmd(out: Path, rate: float, samples: int, *extra: str) -> list[str]:
    return [sys.executable, PEERS, "publish", "--rate", str(rate), "--samples", str(samples), "--out", str(out), *extra]


def expected_value(topic: str, k: int):
    """What the publisher sent as sample k on a loop topic (j-th message for diagnostics)."""
    return {
        "/gear/displacement": lambda: peers.y_of(k),
        "/gear/control": lambda: peers.v_of(k),
        "/gear/plant_state": lambda: peers.plant_state_of(k),
        "/gear/observer_state": lambda: peers.observer_state_of(k),
        "/clock": lambda: list(peers.clock_of(k)),
        "/gear/plant/diagnostics": lambda: peers.diag_of(k),
        "/gear/controller/diagnostics": lambda: peers.diag_of(k),
    }[topic]()


def value_of(topic: str, msg):
    if topic == "/clock":
        return [msg.clock.sec, msg.clock.nanosec]
    if topic in ("/gear/displacement", "/gear/control"):
        return msg.data
    return list(msg.data)


def label_of(topic: str) -> str | None:
    return {"/gear/plant_state": peers.PLANT_LABEL, "/gear/observer_state": peers.OBSERVER_LABEL,
            "/gear/plant/diagnostics": peers.DIAG_LABEL,
            "/gear/controller/diagnostics": peers.DIAG_LABEL}.get(topic)


def run_session(tmp_path: Path, env: dict, rate: float, samples: int, stop_signal=signal.SIGINT,
                rec_extra=(), pub_extra=()) -> tuple[subprocess.CompletedProcess, dict, Path]:
    output = tmp_path / "session.mcap"
    rec = start(recorder_cmd(output, *rec_extra), env, tmp_path, "rec")
    pub = start(publisher_cmd(tmp_path / "pub.json", rate, samples, *pub_extra), env, tmp_path, "pub")
    try:
        assert pub.wait(timeout=60 + samples / rate) == 0, text_of(tmp_path, "pub")
        time.sleep(0.5)
        signal_group(rec, stop_signal)
        rc = rec.wait(timeout=30)
    finally:
        finish([rec, pub])
    out, err = text_of(tmp_path, "rec")
    return subprocess.CompletedProcess(rec.args, rc, out, err), json.loads((tmp_path / "pub.json").read_text()), output


@pytest.mark.realtime
@pytest.mark.ros
def test_records_every_loop_topic_at_1000hz(tmp_path, ros_env):
    """At 1000 Hz with every loop topic: recorded == published, values and metadata right."""
    rec, pub, output = run_session(tmp_path, ros_env, rate=1000, samples=2000)
    assert rec.returncode == 0, rec.stderr
    assert output.exists() and not (tmp_path / "session.mcap.part").exists()
    assert f"recorded {sum(pub['counts'].values())} messages on 7 topics" in rec.stdout

    summary = read_summary(output)
    assert summary.profile == "ros2"
    assert {t: s.message_count for t, s in summary.topics.items()} == pub["counts"]
    assert pub["counts"]["/gear/displacement"] == 2000 and pub["counts"]["/gear/plant/diagnostics"] == 2
    for topic, s in summary.topics.items():
        assert s.type_name == TYPES[topic] and s.schema_encoding == "ros2msg"
        assert s.type_hash == pub["hashes"][topic] == type_hash(TYPES[topic])
        assert len(s.offered_qos) == 1
        q = s.offered_qos[0]
        assert q.reliability == "reliable" and q.durability == "volatile" and q.history == "unknown"

    # decoded values equal what was published, per topic in order, with sane times
    times = pub["times_ns"]
    seen = {t: 0 for t in ALL_TOPICS}
    for m, msg in iter_decoded(output):
        k = seen[m.topic]
        seen[m.topic] += 1
        assert value_of(m.topic, msg) == expected_value(m.topic, k), (m.topic, k)
        if label_of(m.topic):
            assert msg.layout.dim[0].label == label_of(m.topic)
        assert m.log_time_ns >= m.publish_time_ns  # receive time after source time
        if m.topic in peers.LOOP_TOPICS:
            assert times[k] <= m.publish_time_ns <= times[k] + 100_000_000
            assert m.sequence == k + 1  # the publisher's own sequence numbers: no gap
    assert seen == pub["counts"]

    # independent readers
    info = check_file_crcs(output)
    assert info["compression"] == {"zstd"} and info["chunks"] >= 4  # 2 s with a flush every 0.25 s
    from rosbags.highlevel import AnyReader

    with AnyReader([output]) as r:
        counts = {c.topic: c.msgcount for c in r.connections}
        assert counts == pub["counts"]
        k = 0
        for conn, ts, raw in r.messages(connections=[c for c in r.connections if c.topic == "/gear/plant_state"]):
            assert list(r.deserialize(raw, conn.msgtype).data) == peers.plant_state_of(k)
            k += 1
        assert k == 2000

    # the folder is a rosbag2 bag (metadata.yaml written at the recorder's close) ...
    from mcap.reader import make_reader
    from mcap.records import Message
    from mcap.stream_reader import StreamReader

    with open(output, "rb") as f:
        st = make_reader(f).get_summary().statistics
    assert "metadata.yaml written" in rec.stdout
    check_bag_folder(tmp_path, output.name, pub["counts"], TYPES, st.message_start_time, st.message_end_time,
                     ros_distro=ros_env.get("ROS_DISTRO", ""))
    # ... and the file is in log-time order read as a stream (a step back only for a message
    # that came later than the writer's reorder window, which the recorder then reports)
    order = [r.log_time for r in StreamReader(str(output), validate_crcs=True).records if isinstance(r, Message)]
    steps = sum(1 for a, b in zip(order, order[1:]) if b < a)
    late = re.search(r"gear-record: (\d+) messages arrived after newer ones were on disk", rec.stdout)
    assert steps <= (int(late.group(1)) if late else 0), f"{steps} steps back in file order"


@pytest.mark.ros
def test_sigterm_stops_cleanly_with_chosen_topics(tmp_path, ros_env):
    skip = [t for t in ALL_TOPICS if t not in ("/gear/displacement", "/clock")]
    rec, pub, output = run_session(tmp_path, ros_env, rate=200, samples=300, stop_signal=signal.SIGTERM,
                                   rec_extra=("/gear/displacement", "/clock", "--flush-interval", "0.1"),
                                   pub_extra=("--skip", *skip))
    assert rec.returncode == 0, rec.stderr
    summary = read_summary(output)
    assert {t: s.message_count for t, s in summary.topics.items()} == {"/gear/displacement": 300, "/clock": 300}
    assert "/gear/displacement" in rec.stdout and "300" in rec.stdout


@pytest.mark.realtime
@pytest.mark.ros
def test_sigkill_loses_at_most_the_last_flush_interval(tmp_path, ros_env):
    output = tmp_path / "killed.mcap"
    part = tmp_path / "killed.mcap.part"
    rec = start(recorder_cmd(output), ros_env, tmp_path, "rec")
    pub = start(publisher_cmd(tmp_path / "pub.json", 1000, 3000), ros_env, tmp_path, "pub", stdout=subprocess.PIPE)
    try:
        line = pub.stdout.readline()
        assert line.strip() == "publishing", (line, text_of(tmp_path, "rec"))
        time.sleep(1.6)
        t_kill = time.time_ns()
        signal_group(rec, signal.SIGKILL)
        assert rec.wait(timeout=10) == -signal.SIGKILL
        pub.communicate(timeout=60)
        assert pub.returncode == 0
    finally:
        finish([rec, pub])
    assert part.exists() and not output.exists()
    with pytest.raises(BagReadError):
        read_summary(part)  # no summary: seeking readers refuse it
    p = subprocess.run([sys.executable, "-m", "gear_sim.cli.recover", str(part)],
                       capture_output=True, text=True, env=ros_env, timeout=60)
    assert p.returncode == 0, p.stderr
    check_file_crcs(output)
    times = json.loads((tmp_path / "pub.json").read_text())["times_ns"]

    per_topic: dict[str, list] = {t: [] for t in peers.LOOP_TOPICS}
    for m, msg in iter_decoded(output):
        if m.topic in per_topic:
            per_topic[m.topic].append(value_of(m.topic, msg))
    for topic, values in per_topic.items():
        n = len(values)
        assert n > 500, f"{topic}: only {n} messages recovered"
        # everything from the start, no gap ...
        assert values == [expected_value(topic, k) for k in range(n)], topic
        # ... and what is missing was published in the last 0.5 s before the kill (or after it)
        assert times[n] >= t_kill - 500_000_000, f"{topic}: lost {(t_kill - times[n]) * 1e-9:.3f} s before the kill"
    from rosbags.highlevel import AnyReader

    with AnyReader([output]) as r:
        assert {c.topic: c.msgcount for c in r.connections if c.topic in per_topic} == \
            {t: len(v) for t, v in per_topic.items()}


def test_the_recorder_makes_the_output_folders(tmp_path, ros_env):
    """``-o run/session.mcap`` with no ``run`` yet: the recorder makes it, as ``ros2 bag record`` makes
    its output folder, and leaves a finished bag there."""
    output = tmp_path / "run" / "session.mcap"
    p = run_or_dump(recorder_cmd(output, "--duration", "1", "--quiet"), env=ros_env, timeout=60)
    assert p.returncode == 0, (p.stdout, p.stderr)
    assert output.is_file() and (output.parent / "metadata.yaml").is_file()
    assert read_summary(output).message_count == 0  # nothing was published


def test_unwritable_output_is_a_clear_error(tmp_path, ros_env):
    afile = tmp_path / "plain_file"
    afile.write_text("x")
    existing = tmp_path / "exists.mcap"
    existing.write_bytes(b"keep")
    cases = [(afile / "x.mcap", "cannot make its folder", 1),  # the system refused: a failure
             (existing, "already exists", 2)]  # the user's choice of name: bad input
    for path, why, status in cases:
        p = run_or_dump(recorder_cmd(path, "--quiet"), env=ros_env, timeout=60)
        assert p.returncode == status, (path, p.stdout, p.stderr)
        assert str(path.parent) in p.stderr and why in p.stderr, p.stderr
    assert existing.read_bytes() == b"keep"
    assert not (tmp_path / "exists.mcap.part").exists()
    bad = subprocess.run(recorder_cmd(tmp_path / "y.mcap", "--flush-interval", "0.5"),
                         capture_output=True, text=True, env=ros_env, timeout=60)
    assert bad.returncode == 2 and "--flush-interval must be <= 0.25" in bad.stderr


def _tmpfs(path: Path, size: str) -> bool:
    path.mkdir()
    try:
        p = subprocess.run(["mount", "-t", "tmpfs", "-o", f"size={size}", "tmpfs", str(path)],
                           capture_output=True, timeout=30)
    except (OSError, subprocess.TimeoutExpired):
        return False
    return p.returncode == 0


def _limit_file_size():  # runs in the recorder child before exec
    signal.signal(signal.SIGXFSZ, signal.SIG_IGN)  # get EFBIG instead of being killed
    resource.setrlimit(resource.RLIMIT_FSIZE, (96 * 1024, 96 * 1024))


@pytest.mark.ros
@pytest.mark.parametrize("how", ["tmpfs", "rlimit"])
def test_full_disk_stops_with_error_and_never_a_valid_looking_file(tmp_path, ros_env, how):
    """A full file system (a 96 KiB tmpfs; needs mount rights) or a file-size limit (RLIMIT_FSIZE,
    always possible): the recorder exits 1 by itself naming the cause, leaves only the .part,
    and what reached the disk is recoverable."""
    folder = tmp_path / "small"
    if how == "tmpfs":
        if not _tmpfs(folder, "96k"):
            pytest.skip("mounting a tmpfs is not permitted here; the rlimit case covers the write failure")
        preexec, cause = None, "No space left on device"
    else:
        folder.mkdir()
        preexec, cause = _limit_file_size, "File too large"
    try:
        output = folder / "s.mcap"
        rec = start(recorder_cmd(output), ros_env, tmp_path, "rec", preexec_fn=preexec)
        pub = start(publisher_cmd(tmp_path / "pub.json", 1000, 6000), ros_env, tmp_path, "pub")
        try:
            rc = rec.wait(timeout=60)
        finally:
            signal_group(pub, signal.SIGTERM)
            pub.wait(timeout=30)
            if rec.poll() is None:
                signal_group(rec, signal.SIGKILL)
                rec.wait()
        out, err = text_of(tmp_path, "rec")
        assert rc == 1, (out, err)
        assert cause in err and "NOT finished" in err and str(output) + ".part" in err
        assert not output.exists() and (folder / "s.mcap.part").exists()
        with pytest.raises(BagReadError):
            read_summary(folder / "s.mcap.part")
        recovered = tmp_path / "recovered.mcap"
        p = subprocess.run([sys.executable, "-m", "gear_sim.cli.recover", str(folder / "s.mcap.part"),
                            "-o", str(recovered)], capture_output=True, text=True, env=ros_env, timeout=60)
        assert p.returncode == 0, p.stderr
        values = [value_of(m.topic, msg) for m, msg in iter_decoded(recovered, ["/gear/displacement"])]
        # every recovered message is one the publisher sent, in its order (under load the recorder may
        # have missed some of the 1000 Hz stream before the disk filled: that is not this test's point)
        sent = iter(peers.y_of(k) for k in range(6000))
        assert len(values) > 100 and all(any(v == w for w in sent) for v in values), values[:20]
    finally:
        if how == "tmpfs":
            subprocess.run(["umount", str(folder)], capture_output=True)


def _rss_mb(pid: int) -> float:
    for line in open(f"/proc/{pid}/status"):
        if line.startswith("VmRSS:"):
            return int(line.split()[1]) / 1024
    raise AssertionError(f"no VmRSS for {pid}")


@pytest.mark.ros
def test_reader_pools_hold_the_queue_depth_from_the_start(tmp_path, ros_env):
    """The recorder's Fast DDS profile reaches its reader (docs/recording.md, "Memory"): with a queue of
    20000 samples its pool is allocated when it subscribes, some 430 bytes a sample here (8.6 MB), where
    ``--no-preallocate`` leaves it to grow.  The topic is named as ``disp`` under ``__ns:=/gear`` with
    ``disp:=displacement``, so the profile's name comes from the namespace and a remapping rule."""
    depth, samples = 20000, 400
    ros = ("--ros-args", "-r", "__ns:=/gear", "-r", "disp:=displacement")
    skip = [t for t in ALL_TOPICS if t != "/gear/displacement"]
    tmpdir = tmp_path / "tmp"  # where the recorders write their profiles files
    tmpdir.mkdir()
    env = dict(ros_env, TMPDIR=str(tmpdir))
    recs = {name: start(recorder_cmd(tmp_path / f"{name}.mcap", "--queue-depth", str(depth), "disp", *extra, *ros),
                        env, tmp_path, name)
            for name, extra in (("pooled", ()), ("growing", ("--no-preallocate",)))}
    pub = start(publisher_cmd(tmp_path / "pub.json", 100, samples, "--subscribers", "2", "--skip", *skip),
                ros_env, tmp_path, "pub")
    rss = {}
    try:
        deadline = time.monotonic() + 60
        while len(rss) < 2 and time.monotonic() < deadline:
            for name, rec in recs.items():
                if name not in rss and "recording /gear/displacement" in text_of(tmp_path, name)[0]:
                    time.sleep(0.5)  # the reader is made before the line is printed; let the process settle
                    rss[name] = _rss_mb(rec.pid)
            time.sleep(0.05)
        assert len(rss) == 2, {n: text_of(tmp_path, n) for n in recs}
        assert pub.wait(timeout=60) == 0, text_of(tmp_path, "pub")
        time.sleep(0.5)
        for rec in recs.values():
            signal_group(rec, signal.SIGINT)
        for name, rec in recs.items():
            assert rec.wait(timeout=30) == 0, text_of(tmp_path, name)
    finally:
        finish([*recs.values(), pub])
    pooled_out, pooled_err = text_of(tmp_path, "pooled")
    growing_out, _ = text_of(tmp_path, "growing")
    assert f"reader pools preallocated: {depth} samples for each of 1 topics" in pooled_out, pooled_out
    assert "did not expect" not in pooled_out and "not preallocated" not in pooled_out, pooled_out
    assert "XMLPARSER" not in pooled_err and "rror" not in pooled_err, pooled_err
    assert "reader pools" not in growing_out, growing_out
    # at least 200 bytes a sample more than the reader that grows on demand (8.6 MB measured on both distros)
    assert rss["pooled"] - rss["growing"] > depth * 200 / 2**20, rss
    for name in recs:
        counts = {t: s.message_count for t, s in read_summary(tmp_path / f"{name}.mcap").topics.items()}
        assert counts == {"/gear/displacement": samples}, (name, counts)
    assert list(tmpdir.iterdir()) == [], "the recorder left its profiles file behind"
