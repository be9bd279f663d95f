"""gear_sim.storage.reader: refusing part files, CRC checks on read (summary, chunks), empty files."""
from __future__ import annotations

from pathlib import Path

import pytest
from mcap.reader import make_reader

from gear_sim.storage.reader import BagReadError, iter_messages, read_summary

from recording_files import write_session


def test_reader_refuses_a_part_file_with_a_hint(tmp_path):
    out = tmp_path / "cut.mcap"
    w = write_session(out, n=100)
    w.flush()
    with pytest.raises(BagReadError, match="recover"):
        read_summary(w.part_path)
    w.close()


def _flip(path: Path, offset: int) -> None:
    data = bytearray(path.read_bytes())
    data[offset] ^= 0x01
    path.write_bytes(bytes(data))


def test_a_flipped_bit_in_the_statistics_record_is_refused_naming_the_summary(tmp_path):
    out = tmp_path / "s.mcap"
    write_session(out, n=300).close()
    with open(out, "rb") as f:
        summary = make_reader(f).get_summary()
    data = out.read_bytes()
    footer_at = len(data) - 8 - (1 + 8 + 8 + 8 + 4)
    at = int.from_bytes(data[footer_at + 9:footer_at + 17], "little")  # summary_start
    while data[at] != 0x0B:  # walk the summary's records (opcode, uint64 length, body) to Statistics
        at += 9 + int.from_bytes(data[at + 1:at + 9], "little")
    _flip(out, at + 9)  # the lowest byte of its message_count
    with pytest.raises(BagReadError, match=r"summary section \(bytes \d+-\d+\) fails its CRC check.*gear-sim recover"):
        read_summary(out)
    with pytest.raises(BagReadError, match="fails its CRC check"):
        list(iter_messages(out))
    assert summary.statistics.message_count == 900


def test_a_flipped_byte_in_a_chunk_is_refused_naming_the_chunk(tmp_path):
    out = tmp_path / "s.mcap"
    write_session(out, n=3000).close()
    with open(out, "rb") as f:
        summary = make_reader(f).get_summary()
    ci = sorted(summary.chunk_indexes, key=lambda c: c.chunk_start_offset)[0]
    _flip(out, ci.chunk_start_offset + ci.chunk_length - 10)  # inside the compressed records
    assert read_summary(out).message_count == 9000  # the summary itself is intact
    with pytest.raises(BagReadError, match=rf"damaged: the chunk at bytes {ci.chunk_start_offset}-"
                                           rf"{ci.chunk_start_offset + ci.chunk_length}.*gear-sim recover"):
        list(iter_messages(out))


def test_an_empty_file_says_so(tmp_path):
    out = tmp_path / "empty.mcap"
    out.write_bytes(b"")
    with pytest.raises(BagReadError, match=r"empty file \(0 bytes\)"):
        read_summary(out)


def test_a_cut_off_finished_file_names_the_byte_and_the_command(tmp_path):
    """A finished file cut in the middle of a record (not a .part): the error names the record and
    byte where it is cut off and the recover command, instead of mcap's nonsense record length."""
    out = tmp_path / "s.mcap"
    write_session(out, n=3000, chunk_size=8 * 1024).close()
    with open(out, "rb") as f:
        chunks = sorted(make_reader(f).get_summary().chunk_indexes, key=lambda c: c.chunk_start_offset)
    data = out.read_bytes()
    ci = chunks[len(chunks) // 2]
    cut = tmp_path / "cut.mcap"
    cut.write_bytes(data[:ci.chunk_start_offset + 100])
    pattern = (rf"cut off or damaged at byte {ci.chunk_start_offset}: the file ends inside a CHUNK record "
               rf"\(91 of its \d+ bytes are there\); 'gear-sim recover {cut} -o FIXED.mcap' writes a valid "
               "file of every intact chunk")
    with pytest.raises(BagReadError, match=pattern):
        read_summary(cut)
    with pytest.raises(BagReadError, match=pattern):
        list(iter_messages(cut))
    # cut exactly after a complete record, and inside the closing magic
    (tmp_path / "edge.mcap").write_bytes(data[:ci.chunk_start_offset])
    with pytest.raises(BagReadError, match=rf"at byte {ci.chunk_start_offset}: the file ends after a complete "
                                           "record but has no footer"):
        read_summary(tmp_path / "edge.mcap")
    (tmp_path / "magic.mcap").write_bytes(data[:-3])
    with pytest.raises(BagReadError, match=r"cut off or damaged at byte \d+: the footer is not followed by the "
                                           "closing MCAP magic"):
        read_summary(tmp_path / "magic.mcap")
    (tmp_path / "hello.mcap").write_bytes(b"hello, world, not mcap")
    with pytest.raises(BagReadError, match="not an MCAP file"):
        read_summary(tmp_path / "hello.mcap")


def test_a_file_without_chunks_reads_as_the_same_messages_and_columns(tmp_path):
    """A file another tool wrote without chunks (mcap's Writer, use_chunking=False, so no chunk index):
    read through mcap's own reader, it gives the same messages and the same columns as the recording."""
    from mcap.writer import Writer

    from gear_sim.storage.reader import read_columns

    src = tmp_path / "chunked.mcap"
    write_session(src, n=300).close()
    with open(src, "rb") as f:
        summary = make_reader(f).get_summary()
    flat = tmp_path / "flat.mcap"
    with open(flat, "wb") as out:
        w = Writer(out, use_chunking=False)
        w.start(profile="ros2", library="test")
        ids = {}
        for cid, ch in summary.channels.items():
            s = summary.schemas[ch.schema_id]
            ids[ch.topic] = w.register_channel(ch.topic, ch.message_encoding,
                                               w.register_schema(s.name, s.encoding, s.data), ch.metadata)
        for m in iter_messages(src):
            w.add_message(ids[m.topic], m.log_time_ns, m.data, m.publish_time_ns, m.sequence)
        w.finish()
    with open(flat, "rb") as f:
        assert not make_reader(f).get_summary().chunk_indexes
    key = lambda m: (m.topic, m.log_time_ns, m.publish_time_ns, m.sequence, m.data)  # noqa: E731
    assert [key(m) for m in iter_messages(flat)] == [key(m) for m in iter_messages(src)]
    a, b = read_columns(src), read_columns(flat)
    assert sorted(a) == sorted(b) and len(a) == 3
    for topic in a:
        assert (a[topic].values == b[topic].values).all() and (a[topic].log_ns == b[topic].log_ns).all()
        assert a[topic].label == b[topic].label
