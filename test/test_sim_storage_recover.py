"""Recovery of cut-off and damaged recordings: every intact chunk comes back, nothing else (no ROS nodes)."""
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

from gear_sim.storage.reader import iter_messages, read_summary
from gear_sim.storage.recover import RecoveryError, default_output, recover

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


def _chunk_messages(path: Path, chunk_indexes, keep) -> list[tuple]:
    """(topic, log_time, publish_time, sequence, data) of the messages in the chunks ``keep(i, ci)`` picks."""
    picked = [ci for i, ci in enumerate(chunk_indexes) if keep(i, ci)]
    cut = max(ci.chunk_start_offset + ci.chunk_length for ci in chunk_indexes)
    return [m for m in _expected_after_cut(path, picked, cut)]


def _got(path: Path) -> list[tuple]:
    return sorted(((m.topic, m.log_time_ns, m.publish_time_ns, m.sequence, m.data) for m in iter_messages(path)),
                  key=lambda g: (g[1], g[0]))


def _sorted(msgs: list[tuple]) -> list[tuple]:
    return sorted(msgs, key=lambda g: (g[1], g[0]))


@pytest.fixture(scope="module")
def many(tmp_path_factory) -> tuple[Path, list]:
    """A finished recording with many 4 KiB chunks, and its chunk indexes in file order."""
    out = tmp_path_factory.mktemp("many") / "many.mcap"
    write_session(out, n=1500, chunk_size=4096).close()
    with open(out, "rb") as f:
        summary = make_reader(f).get_summary()
    chunks = sorted(summary.chunk_indexes, key=lambda c: c.chunk_start_offset)
    assert len(chunks) >= 20
    return out, chunks


def _damaged_copy(src: Path, dst: Path, edits: dict[int, int], cut: int | None = None) -> Path:
    data = bytearray(src.read_bytes())
    for at, value in edits.items():
        data[at] = value
    dst.write_bytes(bytes(data[:cut] if cut is not None else data))
    return dst


def test_damaged_first_chunk_of_a_finished_file_keeps_all_the_others(many, tmp_path, ros_env):
    """A flipped byte in chunk 0 (which holds the schemas and channels): every other chunk comes back,
    with the channel definitions from the summary section, and the skipped range is reported."""
    full, chunks = many
    c0 = chunks[0]
    at = c0.chunk_start_offset + c0.chunk_length - 20  # inside the compressed data
    bad = _damaged_copy(full, tmp_path / "flip0.mcap", {at: full.read_bytes()[at] ^ 0xFF})
    res = recover(bad, tmp_path / "fixed.mcap")
    check_file_crcs(res.output)
    expected = _chunk_messages(full, chunks, lambda i, ci: i != 0)
    lost = len(_chunk_messages(full, chunks, lambda i, ci: i == 0))
    assert _got(res.output) == _sorted(expected)
    assert res.message_count == len(expected) and res.chunk_count == len(chunks) - 1
    assert [(r.start, r.end) for r in res.skipped] == [(c0.chunk_start_offset, c0.chunk_start_offset + c0.chunk_length)]
    assert "damaged CHUNK" in res.skipped[0].reason
    assert res.skipped[0].messages == lost > 0  # from the chunk's message indexes
    assert res.expected_messages == read_summary(full).message_count and res.messages_lost == lost
    assert res.complete and any("summary section" in n for n in res.notes)
    s, orig = read_summary(res.output), read_summary(full)
    for topic, t in s.topics.items():
        assert (t.schema_text, t.offered_qos_text, t.type_hash) == (
            orig.topics[topic].schema_text, orig.topics[topic].offered_qos_text, orig.topics[topic].type_hash)
    p = subprocess.run([sys.executable, "-m", "gear_sim.cli", "recover", str(bad), "-o", str(tmp_path / "cli.mcap")],
                       capture_output=True, text=True, env=ros_env, timeout=60)
    assert p.returncode == 0, p.stderr
    assert f"recovered {len(expected)} messages" in p.stdout
    assert f"bytes {c0.chunk_start_offset}-{c0.chunk_start_offset + c0.chunk_length}" in p.stdout
    assert f"messages lost: {lost}" in p.stdout


def test_damaged_first_chunk_of_a_part_says_why_nothing_is_kept(many, tmp_path):
    """Without a summary, messages whose channel was defined only in the damaged chunk cannot be kept:
    the error says so instead of 'no complete message' alone."""
    full, chunks = many
    c0 = chunks[0]
    at = c0.chunk_start_offset + c0.chunk_length - 20
    part = _damaged_copy(full, tmp_path / "flip0.mcap.part", {at: full.read_bytes()[at] ^ 0xFF},
                         cut=chunks[-1].chunk_start_offset + 10)
    with pytest.raises(RecoveryError, match=r"no complete message.*skipped bytes .*channel was defined only "
                                            r"in a damaged range"):
        recover(part)


def test_damage_in_the_middle_keeps_the_chunks_after_it(many, tmp_path):
    """A .part with a bad chunk in the middle: the chunks before and after it are kept."""
    full, chunks = many
    bad = chunks[len(chunks) // 2]
    cut = chunks[-2].chunk_start_offset + 30  # cut off inside the second last chunk
    at = bad.chunk_start_offset + bad.chunk_length - 20
    part = _damaged_copy(full, tmp_path / "mid.mcap.part", {at: full.read_bytes()[at] ^ 0x01}, cut=cut)
    res = recover(part)
    check_file_crcs(res.output)
    expected = _chunk_messages(full, chunks,
                               lambda i, ci: ci is not bad and ci.chunk_start_offset + ci.chunk_length <= cut)
    assert _got(res.output) == _sorted(expected)
    assert [(r.start, r.end) for r in res.skipped] == [(bad.chunk_start_offset,
                                                        bad.chunk_start_offset + bad.chunk_length)]
    assert res.skipped[0].messages == len(_chunk_messages(full, chunks, lambda i, ci: ci is bad))
    assert "incomplete CHUNK record" in res.stop_reason and not res.complete
    assert res.expected_messages is None


def test_damaged_record_lengths_resynchronise_on_the_next_chunk(many, tmp_path):
    """A chunk whose length runs past the end of the file and a record with an invalid opcode:
    recovery scans forward to the next chunk that checks; the messages lost are counted from the
    summary's chunk and message indexes (a finished file) or are unknown (a .part)."""
    full, chunks = many
    a, b = chunks[3], chunks[9]
    part = _damaged_copy(full, tmp_path / "len.mcap", {a.chunk_start_offset + 8: 0x40,  # length top byte
                                                       b.chunk_start_offset: 0x00})      # opcode 0
    res = recover(part, tmp_path / "len.fixed.mcap")
    check_file_crcs(res.output)
    expected = _chunk_messages(full, chunks, lambda i, ci: ci is not a and ci is not b)
    assert _got(res.output) == _sorted(expected)
    assert [(r.start, r.end) for r in res.skipped] == [(a.chunk_start_offset, chunks[4].chunk_start_offset),
                                                       (b.chunk_start_offset, chunks[10].chunk_start_offset)]
    lost = [len(_chunk_messages(full, chunks, lambda i, ci: ci is c)) for c in (a, b)]
    assert [r.messages for r in res.skipped] == lost and res.messages_skipped == sum(lost)
    assert res.messages_lost == sum(lost) and res.expected_messages == read_summary(full).message_count
    assert "incomplete CHUNK record" in res.skipped[0].reason and "not an MCAP record type" in res.skipped[1].reason
    assert res.complete
    # the same damage in a .part: no summary, so the counts are not known
    part = _damaged_copy(part, tmp_path / "cutlen.mcap.part", {}, cut=chunks[-1].chunk_start_offset)
    res = recover(part)
    assert [(r.start, r.end) for r in res.skipped] == [(a.chunk_start_offset, chunks[4].chunk_start_offset),
                                                       (b.chunk_start_offset, chunks[10].chunk_start_offset)]
    assert [r.messages for r in res.skipped] == [None, None] and res.messages_lost is None
    assert res.message_count == len(_chunk_messages(
        full, chunks, lambda i, ci: ci is not a and ci is not b and ci is not chunks[-1]))


def _zero_crc(data: dict, ci) -> dict:
    at = ci.chunk_start_offset + 9 + 8 + 8 + 8  # opcode, length, start/end time, uncompressed size
    return {**data, **{at + k: 0 for k in range(4)}}


def test_chunk_without_crc_is_kept_only_if_every_record_parses(tmp_path, ros_env):
    """A CRC-less chunk that decompresses and parses is kept and reported as unverified; one with
    a broken record inside is skipped."""
    full = tmp_path / "plain.mcap"
    write_session(full, n=600, chunk_size=4096, compression="none").close()
    with open(full, "rb") as f:
        chunks = sorted(make_reader(f).get_summary().chunk_indexes, key=lambda c: c.chunk_start_offset)
    good, broken = chunks[2], chunks[5]
    edits = _zero_crc(_zero_crc({}, good), broken)
    # the first record of the broken chunk's data gets a length that runs past the chunk
    first = broken.chunk_start_offset + 9 + 8 + 8 + 8 + 4 + 4 + 8
    assert full.read_bytes()[first] == 0x05  # a message
    edits[first + 1 + 6] = 0x10
    bad = _damaged_copy(full, tmp_path / "nocrc.mcap", edits)
    res = recover(bad, tmp_path / "nocrc.fixed.mcap")
    check_file_crcs(res.output)
    expected = _chunk_messages(full, chunks, lambda i, ci: ci is not broken)
    assert _got(res.output) == _sorted(expected)
    n_good = len(_chunk_messages(full, chunks, lambda i, ci: ci is good))
    assert res.unverified_chunks == [(good.chunk_start_offset, good.chunk_start_offset + good.chunk_length, n_good)]
    assert [(r.start, r.end) for r in res.skipped] == [(broken.chunk_start_offset,
                                                        broken.chunk_start_offset + broken.chunk_length)]
    assert "runs past its end" in res.skipped[0].reason
    p = subprocess.run([sys.executable, "-m", "gear_sim.cli", "recover", str(bad), "-o", str(tmp_path / "cli.mcap")],
                       capture_output=True, text=True, env=ros_env, timeout=60)
    assert p.returncode == 0, p.stderr
    assert "kept a chunk without a CRC" in p.stdout and "skipped 1 damaged range" in p.stdout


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
    assert again.returncode == 2 and "already exists" in again.stderr  # bad input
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


def test_a_huge_length_inside_a_chunk_header_is_damage_not_a_crash(many, tmp_path):
    """The records length inside a chunk's header set to 2**63 (its own length field intact):
    the chunk is skipped and counted from its message indexes, the rest kept."""
    full, chunks = many
    c = chunks[7]
    data = full.read_bytes()
    at = c.chunk_start_offset + 9 + 8 + 8 + 8 + 4
    comp_len = int.from_bytes(data[at:at + 4], "little")
    bad = _damaged_copy(full, tmp_path / "huge.mcap", {at + 4 + comp_len + 7: 0x80})
    res = recover(bad, tmp_path / "huge.fixed.mcap")
    assert [(r.start, r.end) for r in res.skipped] == [(c.chunk_start_offset, c.chunk_start_offset + c.chunk_length)]
    assert res.skipped[0].messages == len(_chunk_messages(full, chunks, lambda i, ci: ci is c))
    assert _got(res.output) == _sorted(_chunk_messages(full, chunks, lambda i, ci: ci is not c))
