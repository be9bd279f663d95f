"""Soak: a long recorded real-time session; memory of each node and latency, first against last 10 %.

Runs ``gear-sim session --realtime --rate RATE`` for ``--samples`` samples (default 10^6 at
1 kHz: about 17 minutes), samples the resident memory (VmRSS) of every child process (plant,
controller, recorder) every few seconds, then reads the recording and reports, for the first
and the last 10 % of the samples, the loop latency percentiles (the recorder's receive time
of control k minus that of displacement k, the k-th control answering the k-th displacement)
and the lost messages per topic (from the publishers' sequence numbers).

Targets (issue 13): RSS growth <= 2 MB per node; p99 of the last 10 % within 1.2x of the
first 10 %.  The growth is measured over the loop's phase: from the first memory sample once
the control is on (every node's buffers and topics in use) to the last one with the plant
running (not the stop); the table also gives the peak, a fitted slope (MB per 10^6 samples)
and the growth from the second memory sample (5 s in), as the first version of this bench
measured it.  Each node's RSS series goes into soak.json and soak_rss.png.

    python bench/bench_soak.py [--samples 1000000] [--rate 1000] [--out results/bench_soak]
"""
from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import time
from pathlib import Path

import numpy as np

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO))

from gear_sim import contract as C  # noqa: E402
from gear_sim.storage.reader import decode, iter_messages  # noqa: E402


def children(pid: int) -> dict[int, str]:
    """Descendant processes of pid: {pid: command line}."""
    out: dict[int, str] = {}
    parents = {pid}
    changed = True
    procs = {}
    for d in Path("/proc").iterdir():
        if d.name.isdigit():
            try:
                stat = (d / "stat").read_text()
                ppid = int(stat.rsplit(")", 1)[1].split()[1])
                procs[int(d.name)] = (ppid, (d / "cmdline").read_bytes().replace(b"\0", b" ").decode(errors="replace"))
            except (OSError, ValueError, IndexError):
                continue
    while changed:
        changed = False
        for p, (pp, cmd) in procs.items():
            if pp in parents and p not in parents:
                parents.add(p)
                out[p] = cmd
                changed = True
    return out


def rss_kb(pid: int) -> float:
    try:
        for line in Path(f"/proc/{pid}/status").read_text().splitlines():
            if line.startswith("VmRSS:"):
                return float(line.split()[1])
    except OSError:
        pass
    return float("nan")


def role_of(cmd: str) -> str | None:
    for role, key in (("plant", "gear_sim.nodes.plant"), ("controller", "gear_adrc.nodes.controller"),
                      ("recorder", "gear_sim.cli.record")):
        if key in cmd:
            return role
    return None


def latencies(mcap: Path) -> tuple[np.ndarray, dict[str, int]]:
    """Per-sample latency (µs) in sample order, and the lost messages per topic.

    The latency of sample k: the recorder's receive time of the control answering it minus
    that of displacement k (the answered sample is the observer_state row's t_k / h)."""
    y_name, v_name = "/" + C.DISPLACEMENT.name, "/" + C.CONTROL.name
    o_name = "/" + C.OBSERVER_STATE.name
    t_y: dict[int, int] = {}
    t_v: dict[int, int] = {}
    answered: dict[int, int] = {}  # control number -> the plant sample it answered
    seqs: dict[str, list[int]] = {}
    for m in iter_messages(mcap):
        seqs.setdefault(m.topic, []).append(m.sequence)
        if m.topic == y_name:
            t_y[m.sequence] = m.log_time_ns  # displacement number k + 1 is sample k
        elif m.topic == v_name:
            t_v[m.sequence] = m.log_time_ns
        elif m.topic == o_name:
            # published with each control: its t_k is the plant's sample (the observer's time follows it)
            answered[m.sequence] = int(round(decode(m).data[0] / 0.01))
    pairs = sorted((k, s) for s, k in answered.items() if s in t_v and k + 1 in t_y)
    lat = np.array([t_v[s] - t_y[k + 1] for k, s in pairs], dtype=np.int64) * 1e-3
    lost = {}
    for topic, s in seqs.items():
        a = np.asarray(s)
        a = a[a > 0]
        lost[topic] = int(a.max() - len(np.unique(a))) if a.size else 0
    return lat, lost


def plot(doc: dict, path: Path) -> None:
    """Each node's RSS (MB) against wall time (s), the loop's phase shaded."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    fig, ax = plt.subplots(figsize=(8, 4.5))
    for role, series in sorted(doc["rss_series"].items()):
        a = np.array(series)
        rel = a[:, 1] - doc["rss_mb"][role]["start"]
        ax.plot(a[:, 0], rel, label=f"{role} (start {doc['rss_mb'][role]['start']:.1f} MB)")
    lo, hi = doc["loop_phase_s"]
    ax.axvspan(lo, hi, color="0.92", zorder=0, label="loop phase (growth measured here)")
    ax.axhline(2.0, color="r", ls="--", lw=0.8, label="target: +2 MB")
    ax.set_xlabel("wall time since the session started (s)")
    ax.set_ylabel("RSS minus RSS at the phase start (MB)")
    ax.set_title(f"soak: {doc['samples']} samples at {doc['rate']:g} Hz")
    ax.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--samples", type=int, default=1_000_000)
    ap.add_argument("--rate", type=float, default=1000.0)
    ap.add_argument("--every", type=float, default=5.0, help="seconds between memory samples")
    ap.add_argument("--out", default="results/bench_soak")
    args = ap.parse_args(argv)
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    h = 0.01
    duration = args.samples * h
    control_on = min(100.0, duration / 3)
    env = dict(os.environ, ROS_AUTOMATIC_DISCOVERY_RANGE="LOCALHOST", PYTHONPATH=str(REPO))
    domain = str(150 + os.getpid() % 50)
    folder = out / "session"
    cmd = [sys.executable, "-m", "gear_loop.cli.session", "--realtime", "--rate", f"{args.rate:g}",
           "--scenario", "band4", "--duration", f"{duration:g}", "--control-on", f"{control_on:g}",
           "--out", str(folder), "--domain-id", domain, "--no-report"]
    print(f"[soak] {args.samples} samples at {args.rate:g} Hz ({args.samples / args.rate:.0f} s wall): {' '.join(cmd)}",
          flush=True)
    log = open(out / "session.log", "w")
    proc = subprocess.Popen(cmd, env=env, stdout=log, stderr=subprocess.STDOUT)
    rss: dict[str, list[tuple[float, float]]] = {}
    t0 = time.monotonic()
    while proc.poll() is None:
        now = time.monotonic() - t0
        for pid, c in children(proc.pid).items():
            role = role_of(c)
            if role:
                rss.setdefault(role, []).append((now, rss_kb(pid)))
        if int(now) % 60 < args.every:
            print(f"[soak] {now:.0f} s", flush=True)
        time.sleep(args.every)
    log.close()
    mcap = folder / "session.mcap"
    if proc.returncode != 0 or not mcap.is_file():
        print(f"[soak] session failed (exit {proc.returncode}); see {out / 'session.log'}")
        return 1
    lat, lost = latencies(mcap)
    n = len(lat)
    tenth = max(1, n // 10)
    first, last = lat[:tenth], lat[-tenth:]
    pct = {name: {p: float(np.percentile(a, p)) for p in (50, 99, 99.9)} | {"max": float(a.max())}
           for name, a in (("first_10pct", first), ("last_10pct", last))}
    print(f"\nsoak: {n} samples recorded at {args.rate:g} Hz")
    # the loop's phase: from the first memory sample after the control is on (plus one sampling period) to
    # the last one that found the plant still running (not the nodes' stop and the recorder's close)
    plant_seen = [t for t, _ in rss.get("plant", [])]  # the times of the memory samples that found the plant
    on_wall = plant_seen[0] + control_on / h / args.rate + args.every if plant_seen else 0.0
    loop_end = plant_seen[-1] if plant_seen else float("inf")
    print(f"memory in the loop's phase: from t = {on_wall:.0f} s (the control on at sample {control_on / h:.0f}) "
          f"to t = {loop_end:.0f} s (the last memory sample with the plant running)")
    print(f"{'node':12s} {'RSS start MB':>13s} {'RSS end MB':>11s} {'growth MB':>10s} {'max MB':>8s} "
          f"{'slope MB/1e6':>13s} {'from 2nd':>9s}   target: growth <= 2 MB")
    doc = {"samples": n, "rate": args.rate, "rss_mb": {}, "latency_us": pct, "lost": lost,
           "loop_phase_s": [on_wall, loop_end],
           "rss_series": {role: [[t, v / 1024] for t, v in series] for role, series in rss.items()}}
    for role, series in sorted(rss.items()):
        pts = np.array([(t, v / 1024) for t, v in series if np.isfinite(v)])
        phase = pts[(pts[:, 0] >= on_wall) & (pts[:, 0] <= loop_end)]
        if len(phase) < 2:
            phase = pts
        start, end = float(phase[0, 1]), float(phase[-1, 1])
        slope = float(np.polyfit(phase[:, 0], phase[:, 1], 1)[0]) * 1e6 / args.rate  # MB per 10^6 samples
        early = float(pts[min(1, len(pts) - 1), 1])  # the second memory sample (5 s), as this bench first did
        doc["rss_mb"][role] = {"start": start, "end": end, "growth": end - start, "max": float(phase[:, 1].max()),
                               "slope_mb_per_1e6_samples": slope, "growth_from_second_sample": end - early}
        print(f"{role:12s} {start:13.1f} {end:11.1f} {end - start:10.2f} {phase[:, 1].max():8.1f} {slope:13.2f} "
              f"{end - early:9.2f}   [{'ok' if end - start <= 2 else 'NO'}]")
    print(f"{'latency (us)':14s} {'p50':>8s} {'p99':>8s} {'p99.9':>8s} {'max':>9s}")
    for name, d in pct.items():
        print(f"{name:14s} {d[50]:8.0f} {d[99]:8.0f} {d[99.9]:8.0f} {d['max']:9.0f}")
    ratio = pct["last_10pct"][99] / pct["first_10pct"][99]
    print(f"p99 last / first 10 %: {ratio:.2f}   [{'ok' if ratio <= 1.2 else 'NO'}] target <= 1.2")
    print("lost messages per topic: " + ", ".join(f"{t} {k}" for t, k in sorted(lost.items())))
    (out / "soak.json").write_text(json.dumps(doc, indent=2))
    plot(doc, out / "soak_rss.png")
    print(f"wrote {out / 'soak.json'} and {out / 'soak_rss.png'}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
