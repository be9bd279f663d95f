"""Recovery of cut-off recordings: every complete chunk comes back, nothing else (no ROS nodes)."""
from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import pytest
from mcap.data_stream import ReadDataStream
from mcap.opcode import Opcode
from mcap.reader import make_reader
from mcap.records import Chunk, Message
from mcap.stream_reader import breakup_chunk

from gear_sim.recording.reader import iter_messages, read_summary
from gear_sim.recording.recover import RecoveryError, default_output, recover

from recording_files import SESSION_TYPES, check_bag_folder, check_file_crcs, write_session

REPO = Path(__file__).resolve().parents[1]


@pytest.fixture(scope="module")
def finished(tmp_path_factory) -> tuple[Path, list]:
    """A finished recording with many small chunks, and its chunk indexes."""
    out = tmp_path_factory.mktemp("rec") / "full.mcap"
    write_session(out, n=1200, chunk_size=8 * 1024).close()
    with open(out, "rb") as f:
        summary = make_reader(f).get_summary()
    assert len(summary.chunk_indexes) >= 8
    return out, summary.chunk_indexes


def _expected_after_cut(path: Path, chunk_indexes, cut: int) -> list[tuple]:
    """(topic, log_time, publish_time, sequence, data) of the messages in the chunks lying wholly
    before byte ``cut``, read straight from those chunk records."""
    with open(path, "rb") as f:
        topics = {cid: c.topic for cid, c in make_reader(f).get_summary().channels.items()}
        out = []
        for ci in chunk_indexes:
            if ci.chunk_start_offset + ci.chunk_length > cut:
                continue
            f.seek(ci.chunk_start_offset)
            stream = ReadDataStream(f)
            assert stream.read1() == Opcode.CHUNK
            stream.read8()
            for rec in breakup_chunk(Chunk.read(stream), validate_crc=True):
                if isinstance(rec, Message):
                    out.append((topics[rec.channel_id], rec.log_time, rec.publish_time, rec.sequence, rec.data))
    return out


def _cut(src: Path, dst: Path, nbytes: int) -> Path:
    dst.write_bytes(src.read_bytes()[:nbytes])
    return dst


def test_every_complete_chunk_is_recovered(finished, tmp_path):
    full, chunk_indexes = finished
    size = full.stat().st_size
    starts = [ci.chunk_start_offset for ci in chunk_indexes]
    # cuts inside chunks, exactly at chunk ends, inside message indexes, in the summary
    cuts = sorted({starts[1] + 5, starts[2] - 1, starts[2], starts[3] + 100,
                   chunk_indexes[4].chunk_start_offset + chunk_indexes[4].chunk_length,
                   chunk_indexes[4].chunk_start_offset + chunk_indexes[4].chunk_length + 3,
                   starts[-1] + 1, size - 40})
    previous = -1
    for cut in cuts:
        part = _cut(full, tmp_path / f"c{cut}.mcap.part", cut)
        res = recover(part)
        assert res.output == tmp_path / f"c{cut}.mcap"
        check_file_crcs(res.output)
        got = [(m.topic, m.log_time_ns, m.publish_time_ns, m.sequence, m.data) for m in iter_messages(res.output)]
        expected = _expected_after_cut(full, chunk_indexes, cut)
        assert sorted(got, key=lambda g: (g[1], g[0])) == sorted(expected, key=lambda g: (g[1], g[0])), f"cut at {cut}"
        assert res.message_count == len(expected) >= previous
        previous = res.message_count
        s = read_summary(res.output)
        assert s.message_count == res.message_count
        assert s.profile == "ros2"
        orig = read_summary(full)
        for topic, t in s.topics.items():  # schemas and channel metadata survive unchanged
            assert t.schema_text == orig.topics[topic].schema_text
            assert t.offered_qos_text == orig.topics[topic].offered_qos_text
            assert t.type_hash == orig.topics[topic].type_hash


def test_complete_file_recovers_to_the_same_messages(finished, tmp_path):
    full, _ = finished
    res = recover(full, tmp_path / "again.mcap")
    assert res.complete and "complete" in res.stop_reason
    a = [(m.topic, m.log_time_ns, m.data) for m in iter_messages(full)]
    b = [(m.topic, m.log_time_ns, m.data) for m in iter_messages(res.output)]
    assert a == b


def test_nothing_to_recover_and_bad_inputs(finished, tmp_path):
    full, chunk_indexes = finished
    part = _cut(full, tmp_path / "head.mcap.part", chunk_indexes[0].chunk_start_offset + 10)
    with pytest.raises(RecoveryError, match="no complete message"):
        recover(part)
    assert not (tmp_path / "head.mcap").exists() and not (tmp_path / "head.mcap.recovering").exists()
    junk = tmp_path / "junk.mcap.part"
    junk.write_bytes(b"not an mcap file at all")
    with pytest.raises(RecoveryError, match="not an MCAP file"):
        recover(junk)
    with pytest.raises(RecoveryError, match="no such file"):
        recover(tmp_path / "missing.mcap.part")
    ok = _cut(full, tmp_path / "ok.mcap.part", chunk_indexes[3].chunk_start_offset)
    (tmp_path / "ok.mcap").write_bytes(b"precious")
    with pytest.raises(RecoveryError, match="already exists"):
        recover(ok)
    assert (tmp_path / "ok.mcap").read_bytes() == b"precious"
    assert recover(ok, overwrite=True).message_count > 0


def test_corrupt_chunk_stops_recovery_before_it(finished, tmp_path):
    full, chunk_indexes = finished
    data = bytearray(full.read_bytes())
    bad = chunk_indexes[5]
    data[bad.chunk_start_offset + bad.chunk_length - 20] ^= 0xFF  # inside the compressed data
    part = tmp_path / "bad.mcap.part"
    part.write_bytes(bytes(data))
    res = recover(part)
    assert "damaged CHUNK" in res.stop_reason
    expected = _expected_after_cut(full, chunk_indexes, bad.chunk_start_offset)
    assert res.message_count == len(expected)


def test_default_output_names():
    assert default_output("a/b/session.mcap.part") == Path("a/b/session.mcap")
    assert default_output("x.mcap") == Path("x.recovered.mcap")


def test_recover_command(finished, tmp_path, ros_env):
    full, chunk_indexes = finished
    part = _cut(full, tmp_path / "cmd.mcap.part", chunk_indexes[6].chunk_start_offset + 30)
    for cmd in ([sys.executable, "-m", "gear_sim.cli.recover", str(part)],
                [sys.executable, "-m", "gear_sim.cli", "recover", str(part), "-o", str(tmp_path / "two.mcap")]):
        p = subprocess.run(cmd, capture_output=True, text=True, env=ros_env, timeout=60)
        assert p.returncode == 0, p.stderr
        assert "recovered" in p.stdout and "incomplete CHUNK record" in p.stdout
    assert read_summary(tmp_path / "cmd.mcap").message_count == read_summary(tmp_path / "two.mcap").message_count > 0
    again = subprocess.run([sys.executable, "-m", "gear_sim.cli.recover", str(part)],
                           capture_output=True, text=True, env=ros_env, timeout=60)
    assert again.returncode == 1 and "already exists" in again.stderr
    usage = subprocess.run([sys.executable, "-m", "gear_sim.cli.recover"],
                           capture_output=True, text=True, env=ros_env, timeout=60)
    assert usage.returncode == 2


def test_recovered_folder_is_a_bag(finished, tmp_path):
    """After recover, the output's folder is a rosbag2 bag again: metadata.yaml counts what was
    recovered, and rosbags opens the folder and reads every recovered message."""
    full, chunk_indexes = finished
    folder = tmp_path / "killed"
    folder.mkdir()
    part = _cut(full, folder / "session.mcap.part", chunk_indexes[5].chunk_start_offset + 50)
    res = recover(part)
    assert res.output == folder / "session.mcap" and res.bag_metadata == folder / "metadata.yaml"
    assert res.notes == []
    assert 0 < res.message_count < read_summary(full).message_count
    info = check_bag_folder(folder, "session.mcap", res.per_topic, SESSION_TYPES, res.start_ns, res.end_ns)
    assert info["message_count"] == res.message_count
    # a second recovery into the same folder under another name leaves the first bag's metadata alone
    before = (folder / "metadata.yaml").read_text()
    again = recover(part, folder / "other.mcap")
    assert again.bag_metadata is None and "already exists" in again.notes[0]
    assert (folder / "metadata.yaml").read_text() == before
    # recovering the same output again (overwrite) rewrites its own metadata
    assert recover(part, overwrite=True).bag_metadata == folder / "metadata.yaml"
