"""Benchmark of the recording write and read paths (target: >= 50 000 messages per second written).

Measures, in one run, on the same message mix (the loop's topics as CDR bytes:
displacement and control Float64, plant and observer state Float64MultiArray of
5, Clock; serialized once up front, as the recorder receives them):

1. baseline: ``mcap.writer.Writer.add_message`` with the same file settings
   (zstd chunks, message indexes, CRCs, summary), no wrapper;
2. ``McapSessionWriter.write`` with the recorder's default flush interval (0.25 s);
3. ``McapSessionWriter.write`` flushing every 1250 messages: the chunk the
   recorder writes at 1000 Hz with five loop topics and a 0.25 s flush, so the
   cost of many small zstd chunks is included;
4. reading the file back (``gear_sim.storage.reader.iter_messages``, CRCs
   checked) and recovering it from a cut-off copy (``recover``);
5. the reader against rosbags (``rosbags.highlevel.AnyReader``, baseline) on one
   session folder of --read-messages messages (1 kHz chunks, ``metadata.yaml``),
   both in log-time order: raw (topic, times, CDR bytes per message; ours:
   ``iter_messages``) and decoded (CDR to values; rosbags: ``deserialize`` per
   message; ours: ``read_columns``, per topic arrays, vectorised), best of --repeat,
   with the ratio rosbags time / our time (> 1: ours is faster).  rclpy's
   per-message ``iter_decoded`` is shown beside them for reference;
6. the library against ours on the project's own use, the figures that keep each
   hand-written piece of ``gear_sim.storage`` (docs/recording.md): the recorder's
   share of one CPU at the loop's topics at 1 kHz with mcap's ``Writer`` and with
   ours, the report's read of a 10-minute session projected from 5. (also with the
   block reader walking every record instead of using the message indexes), and a
   copy with one flipped byte in its middle chunk through ``recover`` and through
   mcap's ``StreamReader``.

Prints messages per second (best of --repeat), bytes per message on disk and
the ratio to the baseline.  With ``--ros`` it also runs the real recorder
process against a real publisher process at several loop rates and prints
recorded / published (needs rclpy; DDS stays on this machine), the highest
rate recorded with zero loss, and then runs two real uncapped lockstep sessions
(``gear-sim session --lockstep``): with the plant waiting for the recorder's
progress (the default, ``lockstep_recorder_lag`` 200) and without (lag 0),
printing the loop's samples/s, the messages/s the recorder took, and how many
messages the publishers numbered that the file lacks.

    PYTHONPATH=. python bench/bench_record.py [--messages 200000] [--repeat 3] [--ros] [--json out.json]
"""
from __future__ import annotations

import argparse
import json
import os
import platform
import shutil
import signal
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from loop_runs import cpu_seconds
from gear_sim import contract as C

TARGET_MSGS_PER_S = 50_000
LOOP_TYPES = {t.resolve(): t.type for t in C.TOPICS if "diagnostics" not in t.role}


def message_mix(n_samples: int) -> list[list[bytes]]:
    """Per sample, the CDR bytes of the five loop messages of a real closed loop (the offline
    simulate in band 4, control on from a third of the way): the values a session records, so that
    the compressed size per message is what a session file has."""
    from rclpy.serialization import serialize_message
    from rosgraph_msgs.msg import Clock
    from std_msgs.msg import Float64, Float64MultiArray, MultiArrayDimension

    from gear_adrc.closed_loop import simulate
    from gear_adrc.config import ControllerConfig
    from gear_sim.params import GearParams

    cfg = ControllerConfig()
    r = simulate(GearParams(omega=1.6), cfg, n_samples - 1, control_on_time=(n_samples // 3) * cfg.h)
    out = []
    for k in range(n_samples):
        t = float(r.t[k])
        ps = Float64MultiArray(data=[t, float(r.x1[k]), float(r.x2[k]), float(r.x3[k]), float(r.v[k])])
        ps.layout.dim = [MultiArrayDimension(label=C.PLANT_STATE.label, size=5, stride=5)]
        os_ = Float64MultiArray(data=[t, float(r.z1[k]), float(r.z2[k]), float(r.z3[k]), float(r.v_cmd[k])])
        os_.layout.dim = [MultiArrayDimension(label=C.OBSERVER_STATE.label, size=5, stride=5)]
        c = Clock()
        c.clock.sec, c.clock.nanosec = divmod(int(round(t * 1e9)), 1_000_000_000)
        out.append([serialize_message(Float64(data=float(r.y[k]))), serialize_message(Float64(data=float(r.v_cmd[k]))),
                    serialize_message(ps), serialize_message(os_), serialize_message(c)])
    return out


def _times(t0: int, k: int, j: int) -> tuple[int, int]:
    """(log_time, publish_time) in ns of topic j at sample k, as a 1 kHz session has them: samples 1 ms
    apart, published with some 10-100 us of jitter, received 100-300 us later (a fixed pseudo-random
    pattern, so that every run writes the same bytes)."""
    h = (k * 2654435761 + j * 40503) % 1_000_003
    pub = t0 + k * 1_000_000 + 10_000 + h % 90_000
    return pub + 100_000 + (h * 7) % 200_000, pub


def size_breakdown(path: Path) -> dict[str, float]:
    """Bytes per message of a file: chunk records (compressed messages) and message-index records."""
    from mcap.records import Chunk, MessageIndex
    from mcap.stream_reader import StreamReader

    chunk = index = n = 0
    for rec in StreamReader(str(path), emit_chunks=True).records:
        if isinstance(rec, Chunk):  # opcode + length, 4 uint64/uint32 fields, compression string, data
            chunk += 9 + 8 + 8 + 8 + 4 + 4 + len(rec.compression) + 8 + len(rec.data)
        elif isinstance(rec, MessageIndex):  # opcode + length, channel id, array length, 16 B per entry
            index += 9 + 2 + 4 + 16 * len(rec.records)
            n += len(rec.records)
    total = path.stat().st_size
    return {"total": total / n, "chunks": chunk / n, "message_index": index / n,
            "other": (total - chunk - index) / n}


def bench_baseline(path: Path, mix, t0: int) -> float:
    from mcap.writer import CompressionType, IndexType, Writer

    from gear_sim.storage.schemas import build_schema

    with open(path, "wb") as f:
        w = Writer(f, compression=CompressionType.ZSTD, index_types=IndexType.ALL, enable_crcs=True,
                   enable_data_crcs=True)
        w.start(profile="ros2", library="bench")
        ids = []
        for topic, type_name in LOOP_TYPES.items():
            s = build_schema(type_name)
            sid = w.register_schema(s.name, s.encoding, s.data)
            ids.append(w.register_channel(topic, "cdr", sid, {"offered_qos_profiles": "[]", "topic_type_hash": ""}))
        add = w.add_message
        start = time.perf_counter()
        for k, msgs in enumerate(mix):
            for j, (cid, data) in enumerate(zip(ids, msgs)):
                log, pub = _times(t0, k, j)
                add(channel_id=cid, log_time=log, data=data, publish_time=pub, sequence=k)
        w.finish()
        elapsed = time.perf_counter() - start
    return len(mix) * len(LOOP_TYPES) / elapsed


def bench_session(path: Path, mix, t0: int, flush_every: int | None) -> float:
    from gear_sim.storage.writer import McapSessionWriter

    for p in (path, path.with_name(path.name + ".part")):
        p.unlink(missing_ok=True)
    w = McapSessionWriter(path)
    ids = [w.add_channel(t, ty) for t, ty in LOOP_TYPES.items()]
    write = w.write
    n = 0
    start = time.perf_counter()
    for k, msgs in enumerate(mix):
        for j, (cid, data) in enumerate(zip(ids, msgs)):
            log, pub = _times(t0, k, j)
            write(cid, data, log, pub, k)
        if flush_every is not None:
            n += len(msgs)
            if n >= flush_every:
                w.flush()
                n = 0
    w.close()
    elapsed = time.perf_counter() - start
    return len(mix) * len(LOOP_TYPES) / elapsed


def bench_read(path: Path) -> tuple[float, int]:
    from gear_sim.storage.reader import iter_messages

    start = time.perf_counter()
    n = sum(1 for _ in iter_messages(path))
    return n / (time.perf_counter() - start), n


def write_read_bag(folder: Path, mix, t0: int) -> Path:
    """A session bag folder (file + metadata.yaml) of the mix, chunks of 1250 messages (the 1 kHz recorder's)."""
    from gear_sim.storage.writer import McapSessionWriter

    folder.mkdir(parents=True, exist_ok=True)
    w = McapSessionWriter(folder / "session.mcap")
    ids = [w.add_channel(t, ty) for t, ty in LOOP_TYPES.items()]
    for k, msgs in enumerate(mix):
        for j, (cid, data) in enumerate(zip(ids, msgs)):
            log, pub = _times(t0, k, j)
            w.write(cid, data, log, pub, k)
        if (k + 1) % (1250 // len(ids)) == 0:
            w.flush()
    return w.close()


def bench_read_vs_rosbags(folder: Path, repeat: int) -> dict[str, float]:
    """Best time (s) of each way of reading every message of the folder's bag in log-time order."""
    from rosbags.highlevel import AnyReader
    from rosbags.typesys import Stores, get_typestore

    from gear_sim.storage.reader import iter_decoded, iter_messages, read_columns

    store = get_typestore(Stores.ROS2_JAZZY)
    path = folder / "session.mcap"

    def rosbags_raw():
        with AnyReader([folder], default_typestore=store) as r:
            return sum(1 for _conn, _t, _raw in r.messages())

    def rosbags_decoded():
        n = 0
        with AnyReader([folder], default_typestore=store) as r:
            for conn, _t, raw in r.messages():
                r.deserialize(raw, conn.msgtype)
                n += 1
        return n

    def mcap_raw():  # the mcap library's seeking reader, chunk CRCs checked, log-time order
        from mcap.reader import make_reader

        with open(path, "rb") as f:
            return sum(1 for _ in make_reader(f, validate_crcs=True).iter_messages(log_time_order=True))

    def mcap_decoded():  # mcap-ros2-support: a message object per message, from the schema text in the file
        from mcap.reader import make_reader
        from mcap_ros2.decoder import DecoderFactory

        with open(path, "rb") as f:
            r = make_reader(f, validate_crcs=True, decoder_factories=[DecoderFactory()])
            return sum(1 for _ in r.iter_decoded_messages(log_time_order=True))

    def ours_raw():
        return sum(1 for _ in iter_messages(path))

    def ours_decoded():
        cols = read_columns(path)
        return sum(len(c) for c in cols.values())

    def ours_rclpy():
        return sum(1 for _ in iter_decoded(path))

    def ours_walked():  # read_columns finding the messages by walking every record, not from the message indexes
        from gear_sim.storage import chunks

        found = chunks._index_offsets
        chunks._index_offsets = lambda f, ci: None
        try:
            return ours_decoded()
        finally:
            chunks._index_offsets = found

    cases = {"rosbags raw": rosbags_raw, "mcap raw": mcap_raw, "ours raw": ours_raw,
             "rosbags decoded": rosbags_decoded, "ours decoded": ours_decoded, "ours walked": ours_walked,
             "ours rclpy objects": ours_rclpy}
    try:
        import mcap_ros2.decoder  # noqa: F401 - optional: mcap-ros2-support
        cases["mcap decoded"] = mcap_decoded
    except ImportError:
        pass
    best, counts = {}, {}
    for name, fn in cases.items():
        times = []
        for _ in range(repeat if name not in ("ours rclpy objects", "mcap decoded") else 1):
            start = time.perf_counter()
            counts[name] = fn()
            times.append(time.perf_counter() - start)
        best[name] = min(times)
    if len(set(counts.values())) != 1:
        raise RuntimeError(f"the readers read different numbers of messages: {counts}")
    best["messages"] = counts["ours raw"]
    return best


def bench_recover(path: Path, workdir: Path) -> tuple[float, int]:
    from gear_sim.storage.recover import recover

    part = workdir / "cut.mcap.part"
    data = path.read_bytes()
    part.write_bytes(data[: int(len(data) * 0.9)])
    out = workdir / "cut.mcap"
    out.unlink(missing_ok=True)
    start = time.perf_counter()
    res = recover(part, out)
    return res.message_count / (time.perf_counter() - start), res.message_count


def bench_bit_flip(path: Path, workdir: Path) -> dict[str, int]:
    """Messages kept from a copy with one flipped byte in the middle chunk: by ``recover``, and by mcap's
    ``StreamReader`` (CRCs checked; what a copy through the library alone can keep: it stops at the
    damaged record)."""
    from mcap.reader import make_reader
    from mcap.records import Message
    from mcap.stream_reader import StreamReader

    from gear_sim.storage.recover import recover

    with open(path, "rb") as f:
        summary = make_reader(f).get_summary()
    chunks = sorted(summary.chunk_indexes, key=lambda c: c.chunk_start_offset)
    mid = chunks[len(chunks) // 2]
    data = bytearray(path.read_bytes())
    data[mid.chunk_start_offset + mid.chunk_length - 20] ^= 0xFF
    bad = workdir / "flipped.mcap"
    bad.write_bytes(bytes(data))
    out = workdir / "flipped.fixed.mcap"
    out.unlink(missing_ok=True)
    ours = recover(bad, out, bag_metadata=False).message_count
    library = 0
    try:
        with open(bad, "rb") as f:
            for rec in StreamReader(f, validate_crcs=True).records:
                library += isinstance(rec, Message)
    except Exception:  # the damaged chunk: the library's reader stops there
        pass
    return {"messages": summary.statistics.message_count, "recover": ours, "mcap StreamReader": library}


def bench_ros(rates: list[float], seconds: float, workdir: Path) -> list[dict]:
    """Real recorder process vs real publisher process: recorded / published per loop rate."""
    repo = Path(__file__).resolve().parents[1]
    peers = repo / "test" / "test_recording_peers.py"
    env = dict(os.environ)
    env.update(ROS_AUTOMATIC_DISCOVERY_RANGE="LOCALHOST", ROS_DOMAIN_ID=env.get("BENCH_ROS_DOMAIN_ID", "97"),
               PYTHONUNBUFFERED="1", PYTHONPATH=os.pathsep.join([str(repo), env.get("PYTHONPATH", "")]))
    from gear_sim.storage.reader import read_summary

    rows = []
    for rate in rates:
        out = workdir / f"ros_{int(rate)}.mcap"
        for p in (out, out.with_name(out.name + ".part")):
            p.unlink(missing_ok=True)
        rec = subprocess.Popen([sys.executable, "-m", "gear_sim.cli.record", "-o", str(out), "--quiet"],
                               env=env, start_new_session=True, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE)
        pub_json = workdir / "pub.json"
        subprocess.run([sys.executable, str(peers), "publish", "--rate", str(rate),
                              "--samples", str(int(rate * seconds)), "--out", str(pub_json)],
                             env=env, capture_output=True, text=True, timeout=120 + seconds)
        time.sleep(0.5)
        rec_cpu_s = cpu_seconds(rec.pid)
        os.killpg(rec.pid, signal.SIGINT)
        rec.wait(timeout=60)
        published = json.loads(pub_json.read_text())
        recorded = {t: s.message_count for t, s in read_summary(out).topics.items()}
        n_pub = sum(published["counts"].values())
        n_rec = sum(recorded.get(t, 0) for t in published["counts"])
        rows.append({"rate_hz": rate, "published": n_pub, "recorded": n_rec, "ratio": n_rec / n_pub,
                     "publish_elapsed_s": published["elapsed_s"], "messages_per_s": n_pub / published["elapsed_s"],
                     "recorder_cpu_s": rec_cpu_s})
        print(f"  {rate:6.0f} Hz loop: published {n_pub:6d} ({rows[-1]['messages_per_s']:7.0f}/s), "
              f"recorded {n_rec:6d}  ratio {n_rec / n_pub:.4f}; recorder CPU {rec_cpu_s:.2f} s "
              f"(start-up included, {rec_cpu_s / seconds * 100:.0f} % of one CPU over the {seconds:g} s)", flush=True)
    return rows


def bench_lockstep_sessions(duration: float, workdir: Path) -> list[dict]:
    """Real lockstep sessions (plant, controller, recorder processes), uncapped: the loop's own pace with the
    plant waiting for the recorder's progress (the default), and without that flow control (lag 0).
    Per run: samples/s, messages/s into the recorder, and the messages missing per the publishers' numbers."""
    import re

    from gear_loop.report.completeness import topic_completeness
    from gear_loop.report.recording import load_session

    repo = Path(__file__).resolve().parents[1]
    env = dict(os.environ)
    env.update(ROS_AUTOMATIC_DISCOVERY_RANGE="LOCALHOST",
               PYTHONPATH=os.pathsep.join([str(repo), env.get("PYTHONPATH", "")]))
    rows = []
    for name, extra in (("flow control (lag 200)", []), ("no flow control (lag 0)", ["--plant", "lockstep_recorder_lag=0"])):
        out = workdir / f"session_{len(rows)}"
        r = subprocess.run([sys.executable, "-m", "gear_loop.cli.session", "--lockstep", "--duration", str(duration),
                            "--no-report", "--out", str(out), "--domain-id", env.get("BENCH_ROS_DOMAIN_ID", "97"),
                            *extra], env=env, capture_output=True, text=True, timeout=600, cwd=repo)
        m = re.search(r"completed after (\d+) samples \(([\d.]+) s wall\)", r.stderr)
        if r.returncode != 0 or m is None:
            raise RuntimeError(f"session failed ({r.returncode}): {r.stderr[-2000:]}")
        session = load_session(out / "session.mcap", scenario={})
        items = topic_completeness(session)
        n = sum(c.recorded for c in items)
        missing = sum(c.missing for c in items)
        # the loop's own pace: samples per second between the first and last recorded sample
        y = session.topics[C.DISPLACEMENT.resolve()]
        span = (y.pub_ns[-1] - y.pub_ns[0]) * 1e-9
        rows.append({"case": name, "samples": int(m.group(1)), "samples_per_s": (len(y) - 1) / span,
                     "messages_per_s": n / span, "recorded": n, "missing": missing})
        print(f"  lockstep session, {name:<24}: {rows[-1]['samples_per_s']:6.0f} samples/s = "
              f"{rows[-1]['messages_per_s']:6.0f} msg/s into the recorder, {n} recorded, {missing} missing",
              flush=True)
    return rows


#: the loop's recorded topics at 1 kHz (5 per-sample topics and 2 diagnostics, here at the per-sample rate)
SESSION_MSGS_PER_S = 1000 * len(C.TOPICS)
#: the session the report reads: 10 minutes at that rate
REPORT_MESSAGES = 600 * SESSION_MSGS_PER_S


def library_vs_ours(mcap_write: float, ours_write: float, rt: dict, flip: dict) -> dict[str, float]:
    """The figures that decide, per hand-written piece, whether the library does the project's job:
    the recorder's CPU at the loop's rate, the report's read of a 10-minute session, recovery."""
    per = REPORT_MESSAGES / rt["messages"]
    fig = {"recorder_cpu_mcap_writer": SESSION_MSGS_PER_S / mcap_write,
           "recorder_cpu_ours": SESSION_MSGS_PER_S / ours_write,
           "report_read_s_ours": rt["ours decoded"] * per, "report_read_s_ours_walked": rt["ours walked"] * per,
           "report_read_s_rosbags": rt["rosbags decoded"] * per, "report_read_s_rclpy": rt["ours rclpy objects"] * per,
           "raw_read_s_ours": rt["ours raw"] * per, "raw_read_s_mcap": rt["mcap raw"] * per}
    if "mcap decoded" in rt:
        fig["report_read_s_mcap_ros2"] = rt["mcap decoded"] * per
    print(f"the library against ours, on the project's use ({len(C.TOPICS)} topics at 1 kHz = "
          f"{SESSION_MSGS_PER_S} msg/s; a 10-minute session = {REPORT_MESSAGES / 1e6:.1f} M messages):")
    print(f"  recorder writing, share of one CPU: mcap.writer.Writer {fig['recorder_cpu_mcap_writer']:.0%}, "
          f"McapBatchWriter {fig['recorder_cpu_ours']:.0%} "
          f"({fig['recorder_cpu_mcap_writer'] / fig['recorder_cpu_ours']:.1f}x)")
    lib = (f", mcap-ros2-support {fig['report_read_s_mcap_ros2']:.0f} s" if "report_read_s_mcap_ros2" in fig else "")
    print(f"  report's read (decoded), projected: read_columns {fig['report_read_s_ours']:.0f} s "
          f"(walking every record instead of the message indexes {fig['report_read_s_ours_walked']:.0f} s), "
          f"rosbags {fig['report_read_s_rosbags']:.0f} s{lib}, rclpy per message {fig['report_read_s_rclpy']:.0f} s")
    print(f"  raw read (replay), projected: iter_messages {fig['raw_read_s_ours']:.0f} s, "
          f"mcap make_reader {fig['raw_read_s_mcap']:.0f} s ({fig['raw_read_s_mcap'] / fig['raw_read_s_ours']:.1f}x)")
    print(f"  one flipped byte in the middle chunk of {flip['messages']} messages: recover keeps {flip['recover']}, "
          f"mcap's StreamReader reads {flip['mcap StreamReader']} before it stops")
    return fig


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--messages", type=int, default=200_000, help="messages per measurement (default 200000)")
    ap.add_argument("--repeat", type=int, default=3, help="runs per measurement, best is kept (default 3)")
    ap.add_argument("--ros", action="store_true", help="also run the real recorder against a real publisher")
    ap.add_argument("--ros-rates", type=float, nargs="+", default=[1000, 2000, 3000], metavar="HZ")
    ap.add_argument("--ros-seconds", type=float, default=3.0)
    ap.add_argument("--session-duration", type=float, default=200.0, metavar="T",
                    help="with --ros: time units of each lockstep session (h = 0.01; default 200)")
    ap.add_argument("--read-messages", type=int, default=150_000,
                    help="messages of the file read by ours and rosbags (default 150000)")
    ap.add_argument("--json", default=None, help="also write the figures to this JSON file")
    args = ap.parse_args(argv)
    if args.messages < 1000 or args.repeat < 1:
        ap.error("--messages must be >= 1000 and --repeat >= 1")

    import mcap

    n_samples = args.messages // len(LOOP_TYPES)
    print(f"bench_record: Python {platform.python_version()}, mcap {getattr(mcap, '__version__', '?')}, "
          f"{os.cpu_count()} cpus; {n_samples * len(LOOP_TYPES)} messages ({len(LOOP_TYPES)} loop topics)", flush=True)
    mix = message_mix(n_samples)
    nbytes = sum(len(b) for msgs in mix for b in msgs)
    t0 = time.time_ns()
    work = Path(tempfile.mkdtemp(prefix="bench_record_"))
    results: dict = {"messages": n_samples * len(LOOP_TYPES), "payload_bytes": nbytes}
    try:
        cases = [("baseline: mcap.writer.Writer", lambda: bench_baseline(work / "base.mcap", mix, t0)),
                 ("McapSessionWriter, flush every 0.25 s", lambda: bench_session(work / "s1.mcap", mix, t0, None)),
                 ("McapSessionWriter, flush every 1250 msgs (1 kHz chunks)",
                  lambda: bench_session(work / "s2.mcap", mix, t0, 1250))]
        best = {}
        for name, fn in cases:
            rates = [fn() for _ in range(args.repeat)]
            best[name] = max(rates)
        base = best[cases[0][0]]
        for name, _ in cases:
            r = best[name]
            print(f"  {name:<58} {r:10.0f} msg/s  {r * nbytes / (n_samples * len(LOOP_TYPES)) / 1e6:6.1f} MB/s"
                  f"  x{r / base:.2f} of baseline", flush=True)
        sizes = {n: (work / f).stat().st_size for n, f in (("baseline", "base.mcap"), ("session", "s1.mcap"),
                                                            ("session_1khz_chunks", "s2.mcap"))}
        per_msg = {k: v / (n_samples * len(LOOP_TYPES)) for k, v in sizes.items()}
        print(f"  bytes per message on disk: baseline {per_msg['baseline']:.1f}, session {per_msg['session']:.1f}, "
              f"1 kHz chunks {per_msg['session_1khz_chunks']:.1f} (payload {nbytes / (n_samples * len(LOOP_TYPES)):.1f})")
        parts = size_breakdown(work / "s1.mcap")
        print(f"  session file (flush every 0.25 s) per message: {parts['total']:.1f} B = compressed chunk "
              f"{parts['chunks']:.1f} B + message index {parts['message_index']:.1f} B + the rest {parts['other']:.2f} B")
        results["bytes_per_message_breakdown"] = parts
        read_rate, n_read = bench_read(work / "s2.mcap")
        rec_rate, n_rec = bench_recover(work / "s2.mcap", work)
        print(f"  read back (CRC checked): {read_rate:10.0f} msg/s ({n_read} messages)")
        print(f"  recover a cut-off copy:  {rec_rate:10.0f} msg/s ({n_rec} messages recovered)")
        n_read_samples = max(1, args.read_messages // len(LOOP_TYPES))
        folder = work / "read_bag"
        write_read_bag(folder, mix[:n_read_samples] if n_read_samples <= len(mix) else message_mix(n_read_samples),
                       t0)
        rt = bench_read_vs_rosbags(folder, args.repeat)
        print(f"reader vs rosbags, same file ({int(rt['messages'])} messages, {len(LOOP_TYPES)} topics, "
              f"log-time order, CRCs checked by ours; best of {args.repeat}):")
        print(f"  {'':<10} {'rosbags s':>10} {'ours s':>10} {'rosbags/ours':>13}  ours msg/s")
        read_ok = True
        for kind in ("raw", "decoded"):
            rb, us = rt[f"rosbags {kind}"], rt[f"ours {kind}"]
            read_ok &= us <= rb
            print(f"  {kind:<10} {rb:10.3f} {us:10.3f} {rb / us:12.2f}x  {rt['messages'] / us:10.0f}")
        print(f"  (ours decoded = read_columns, per-topic arrays; rclpy message objects per message, "
              f"iter_decoded: {rt['ours rclpy objects']:.3f} s)")
        mcap_dec = (f", decoded (mcap-ros2-support, a message object per message) {rt['mcap decoded']:.3f} s "
                    f"= {rt['mcap decoded'] / rt['ours decoded']:.1f}x ours" if "mcap decoded" in rt else
                    " (decoded: mcap-ros2-support not installed)")
        print(f"  the mcap library's reader (CRCs checked), same file: raw {rt['mcap raw']:.3f} s "
              f"= {rt['mcap raw'] / rt['ours raw']:.1f}x ours{mcap_dec}")
        print(f"read target (ours <= rosbags, raw and decoded): {'PASS' if read_ok else 'FAIL'}")
        results["read_vs_rosbags_s"] = rt
        flip = bench_bit_flip(work / "s2.mcap", work)
        results["bit_flip"] = flip
        results["library_vs_ours"] = library_vs_ours(best[cases[0][0]], best[cases[2][0]], rt, flip)
        session = best[cases[2][0]]
        verdict = "PASS" if session >= TARGET_MSGS_PER_S else "FAIL"
        print(f"target >= {TARGET_MSGS_PER_S} msg/s with 1 kHz chunks: {session:.0f} msg/s "
              f"({session / TARGET_MSGS_PER_S:.1f}x the target) {verdict}; "
              f"the 1 kHz loop needs {1000 * len(LOOP_TYPES)} msg/s ({session / (1000 * len(LOOP_TYPES)):.0f}x headroom)")
        results.update({"msgs_per_s": {k: v for k, v in best.items()}, "ratio_to_baseline":
                        {k: v / base for k, v in best.items()}, "bytes_per_message": per_msg,
                        "read_msgs_per_s": read_rate, "recover_msgs_per_s": rec_rate,
                        "target_msgs_per_s": TARGET_MSGS_PER_S,
                        "pass": session >= TARGET_MSGS_PER_S and read_ok})
        if args.ros:
            print("real recorder vs real publisher (5 loop topics + 2 diagnostics):", flush=True)
            results["ros"] = bench_ros(args.ros_rates, args.ros_seconds, work)
            zero = [r["messages_per_s"] for r in results["ros"] if r["recorded"] == r["published"]]
            print(f"  recorder, highest rate with zero loss: {max(zero) if zero else 0:.0f} msg/s", flush=True)
            print("real lockstep sessions, uncapped (plant, controller, recorder):", flush=True)
            results["lockstep_sessions"] = bench_lockstep_sessions(args.session_duration, work)
    finally:
        shutil.rmtree(work, ignore_errors=True)
    if args.json:
        Path(args.json).write_text(json.dumps(results, indent=2))
    return 0 if results["pass"] else 1


if __name__ == "__main__":
    sys.exit(main())
