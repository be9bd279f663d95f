"""Benchmark of the ROS 2 loop: plant and controller as two processes over real DDS (localhost).

Runs, with the Python this script runs under (a venv with the Kilted or Jazzy wheels):

1. baseline: a bare rclpy ping-pong between two processes at the same rate
   (Float64 out, Float64 back, same QoS and executor; nothing else) -- the
   floor of rclpy + DDS on this machine, measured in the same run;
2. real time: ``gear-plant`` at ``--rate`` samples per wall second for
   ``--duration`` seconds against ``gear-controller``: achieved rate, tick
   jitter, round trip, deadline misses, CPU of each node;
3. lockstep: ``--lockstep-samples`` samples as fast as possible: samples per
   second, CPU of each node.

Prints a table, the targets of issue 4 with [ok]/[NO], ratios against the
baseline, the CPU that everything else on the machine used meanwhile (the
figures depend on it: 100 % = one core), and writes the figures to ``--out``
(JSON).  Example::

    ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST /tmp/probe/kilted/bin/python bench/bench_loop.py --duration 30

Targets (2-core machine): achieved rate >= 999 Hz, p99 round trip <= 1 ms,
deadline misses <= 0.1 %, lockstep >= 2000 samples/s.

``--load N`` adds, in the same run, a recorded real-time session
(``gear-session --realtime``, band 4, control on a third of the way) at
``--load-rate`` Hz twice: on a quiet machine and with N busy processes
competing for the CPUs for the whole session.  From each session's report:
rate, round trip p50/p99/max, deadline misses, fail-safe samples, and of the
controlled segment the time in mesh, the observer error e3_rel and the
peak-to-peak reduction; then the loaded figures against the quiet ones (the
targets of issue 13: 100 % in mesh, e3_rel <= 2x, reduction >= 90 % of the
quiet run's).  ``--rate-sweep`` runs, at 500, 1000 and 2000 Hz, ``--sweep-rounds``
(default 5) paired rounds of the bare ping-pong and the loop (``--sweep-seconds``
each) and prints per rate the median round-trip p99 ratio, the summed deadline
misses and their ratio, the median CPU per sample of each node beside the bare
ping's and echo's, and each node's RSS (the targets of issue 26: at 1 kHz misses
<= 1.0x and p99 <= 1.2x, at 2 kHz <= 1.5x and <= 1.3x the ping-pong's);
``--sweep-only`` skips the other runs.  ``--budget`` runs only the per-sample
budget: the loop with each part of each node timed (``GEAR_LOOP_BUDGET=1``,
:mod:`gear_sim.loop.budget`) beside the bare ping-pong; with ``--record`` a
recorder reads the loop's topics as in a session, and ``--state-every N`` sets
both nodes' ``state_publish_every``.  ``--rounds R`` runs R rounds at ``--rate``
(``--round-seconds`` each) of the bare ping-pong, the loop, and a work-matched
ping-pong (it spends per sample, busy, the CPU the loop's two nodes used beyond
the bare ping and echo), and reports each round's ratios and their medians:
the machine's background noise drifts over minutes, and ping-pongs next to each
loop run compare them under the same noise (the target of issue 13: p99 <= 1.2x,
misses <= 1.0x the bare ping-pong's at 1000 Hz).
"""
from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
sys.path.insert(1, str(Path(__file__).resolve().parents[1]))  # this checkout's packages, as the nodes get them
from loop_rounds import budget_table, paired_rounds, rate_sweep  # noqa: E402
from loop_runs import REPO, busy_processes, run_baseline, run_loop  # noqa: E402

def run_session_figures(python: str, env: dict, out: Path, rate: float, duration: float, tag: str) -> dict:
    """One recorded real-time session (plant, controller, recorder, report); its figures from the report."""
    folder = out / f"session_{tag}"
    cmd = [python, "-m", "gear_loop.cli.session", "--realtime", "--rate", f"{rate:g}", "--scenario", "band4",
           "--duration", f"{duration:g}", "--control-on", f"{duration / 3:g}", "--out", str(folder),
           "--domain-id", env["ROS_DOMAIN_ID"]]
    r = subprocess.run(cmd, env=env, capture_output=True, text=True, timeout=duration / 0.01 / rate + 300)
    (out / f"session_{tag}.log").write_text(r.stdout + r.stderr)
    doc_path = folder / "report" / "metrics.json"
    if not doc_path.is_file():
        raise RuntimeError(f"session {tag} wrote no report (exit {r.returncode}); log {out / f'session_{tag}.log'}")
    doc = json.loads(doc_path.read_text())
    d, c = doc["latency"]["plant_diagnostics"], doc["controlled"]
    return {"exit_status": r.returncode, "rate_hz": d.get("rate_hz_achieved"), "rtt_p50_us": d.get("rtt_p50_us"),
            "rtt_p99_us": d.get("rtt_p99_us"), "rtt_max_us": d.get("rtt_max_us"),
            "deadline_misses": d.get("deadline_misses"), "failsafe_samples": d.get("failsafe_samples"),
            "samples": d.get("samples"), "mesh_fraction": c["mesh_fraction"], "e3_rel": c["x3_err_max_rel"],
            "ptp_reduction": c["ptp_reduction"]}


def load_comparison(python: str, env: dict, out: Path, n_load: int, rate: float, duration: float) -> dict:
    """The same recorded session quiet, then with ``n_load`` busy processes; figures and targets."""
    print(f"[load] quiet session at {rate:g} Hz, {duration:g} time units", flush=True)
    quiet = run_session_figures(python, env, out, rate, duration, "quiet")
    print(f"[load] the same session with {n_load} busy processes", flush=True)
    burners = busy_processes(n_load)
    try:
        loaded = run_session_figures(python, env, out, rate, duration, f"load{n_load}")
    finally:
        for b in burners:
            b.kill()
            b.wait()
    rows = [("samples per second", "rate_hz", "{:.0f}"), ("round trip p50 (us)", "rtt_p50_us", "{:.0f}"),
            ("round trip p99 (us)", "rtt_p99_us", "{:.0f}"), ("round trip max (us)", "rtt_max_us", "{:.0f}"),
            ("deadline misses", "deadline_misses", "{:.0f}"), ("fail-safe samples", "failsafe_samples", "{:.0f}"),
            ("controlled: time in mesh", "mesh_fraction", "{:.1%}"), ("controlled: e3_rel", "e3_rel", "{:.1%}"),
            ("controlled: peak-to-peak reduction", "ptp_reduction", "{:.1%}")]
    print(f"\n{'figure (session at ' + format(rate, 'g') + ' Hz)':<40} {'quiet':>10} {'--load ' + str(n_load):>10}")
    for name, key, fmt in rows:
        q, l_ = quiet.get(key), loaded.get(key)
        print(f"{name:<40} {fmt.format(q) if q is not None else '-':>10} {fmt.format(l_) if l_ is not None else '-':>10}")
    checks = [("loaded: 100 % in mesh", loaded["mesh_fraction"] >= 1.0),
              ("loaded: e3_rel <= 2x quiet", loaded["e3_rel"] <= 2.0 * quiet["e3_rel"]),
              ("loaded: reduction >= 90 % of quiet", loaded["ptp_reduction"] >= 0.9 * quiet["ptp_reduction"])]
    for name, ok in checks:
        print(f"[{'ok' if ok else 'NO'}] {name}")
    return {"quiet": quiet, "loaded": loaded, "n_load": n_load, "rate_hz": rate, "duration": duration,
            "checks": {name: ok for name, ok in checks}}


def main(argv: list[str] | None = None) -> int:
    argv = sys.argv[1:] if argv is None else argv
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--rate", type=float, default=1000.0, help="real-time samples per second (default 1000)")
    ap.add_argument("--duration", type=float, default=30.0, help="real-time run length, wall s (default 30)")
    ap.add_argument("--lockstep-samples", type=int, default=20000, help="lockstep run length (default 20000)")
    ap.add_argument("--baseline-samples", type=int, default=10000, help="baseline ping-pong length (default 10000)")
    ap.add_argument("--domain", type=int, default=57, help="ROS_DOMAIN_ID for the runs (default 57)")
    ap.add_argument("--out", type=Path, default=Path("results/bench_loop"), help="folder for logs and figures")
    ap.add_argument("--skip-baseline", action="store_true")
    ap.add_argument("--load", type=int, default=0, metavar="N",
                    help="also run a recorded real-time session quiet and with N busy processes (default 0: no)")
    ap.add_argument("--load-rate", type=float, default=500.0, help="rate of the --load sessions (default 500)")
    ap.add_argument("--load-duration", type=float, default=300.0,
                    help="length of the --load sessions in time units (default 300, as the main job: control on "
                         "at 100, the controlled window from 200, past the switch-on transient)")
    ap.add_argument("--rate-sweep", action="store_true",
                    help="also, at 500, 1000 and 2000 Hz, --sweep-rounds paired rounds of the bare ping-pong and the "
                         "loop: median ratios, CPU per sample and RSS of each node")
    ap.add_argument("--sweep-rounds", type=int, default=5, help="paired rounds per rate of --rate-sweep (default 5)")
    ap.add_argument("--sweep-only", action="store_true", help="with --rate-sweep: skip the other runs")
    ap.add_argument("--sweep-seconds", type=float, default=5.0, help="wall seconds per rate of the sweep (default 5)")
    ap.add_argument("--rounds", type=int, default=0, metavar="R",
                    help="also R rounds of the bare ping-pong, the loop and the work-matched ping-pong at --rate, "
                         "--round-seconds each, with the median ratios (default 0: no)")
    ap.add_argument("--round-seconds", type=float, default=10.0, help="wall seconds per --rounds run (default 10)")
    ap.add_argument("--budget", action="store_true",
                    help="only the per-sample budget: the loop at --rate with each part of each node timed "
                         "(GEAR_LOOP_BUDGET=1) beside the bare ping-pong, --budget-seconds each")
    ap.add_argument("--budget-seconds", type=float, default=10.0, help="wall seconds of the --budget runs (default 10)")
    ap.add_argument("--record", action="store_true",
                    help="with --budget: a recorder reads the loop's topics, wired as a session wires it")
    ap.add_argument("--state-every", type=int, default=None, metavar="N",
                    help="with --budget: both nodes publish their state rows for every N-th sample "
                         "(state_publish_every)")
    a = ap.parse_args(argv)
    if a.load < 0:
        ap.error(f"--load must be >= 0, got {a.load}")
    if a.rounds < 0:
        ap.error(f"--rounds must be >= 0, got {a.rounds}")
    if a.sweep_rounds < 1:
        ap.error(f"--sweep-rounds must be >= 1, got {a.sweep_rounds}")
    if a.state_every is not None and a.state_every < 1:
        ap.error(f"--state-every must be >= 1, got {a.state_every}")
    if a.round_seconds <= 0:
        ap.error(f"--round-seconds must be > 0, got {a.round_seconds:g}")
    a.out.mkdir(parents=True, exist_ok=True)
    env = dict(os.environ)
    env.update(ROS_AUTOMATIC_DISCOVERY_RANGE="LOCALHOST", ROS_DOMAIN_ID=str(a.domain), PYTHONUNBUFFERED="1")
    env.pop("ROS_STATIC_PEERS", None)
    env["PYTHONPATH"] = os.pathsep.join([str(REPO)] + [p for p in env.get("PYTHONPATH", "").split(os.pathsep) if p])
    python = sys.executable
    import rclpy  # noqa: F401  (which distro)
    from importlib.metadata import version

    try:
        rclpy_version = version("ros-rclpy")
    except Exception:
        rclpy_version = version("ros-jazzy-rclpy")
    print(f"bench_loop: rclpy {rclpy_version}, {os.cpu_count()} CPUs, python {python}", flush=True)

    results: dict = {"rclpy": rclpy_version, "cpus": os.cpu_count()}
    if a.budget:
        results["budget"] = budget_table(python, env, a.out, a.rate, a.budget_seconds, record=a.record,
                                         state_every=a.state_every)
        (a.out / "bench_loop.json").write_text(json.dumps(results, indent=2))
        return 0
    if a.rate_sweep and a.sweep_only:
        results["rate_sweep"] = rate_sweep(python, env, a.out, a.sweep_seconds, a.sweep_rounds)
        (a.out / "bench_loop.json").write_text(json.dumps(results, indent=2))
        return 0
    if not a.skip_baseline:
        print(f"[1/3] baseline: bare rclpy ping-pong at {a.rate:g} Hz, {a.baseline_samples} samples", flush=True)
        results["baseline"] = run_baseline(python, env, a.out, a.rate, a.baseline_samples)
    n_rt = int(a.rate * a.duration)
    print(f"[2/3] real time: plant + controller at {a.rate:g} Hz for {a.duration:g} s ({n_rt} samples)", flush=True)
    results["realtime"] = run_loop(python, env, a.out, {"rate_hz": float(a.rate), "max_samples": n_rt,
                                                         "wait_for_controller": True}, "realtime")
    print(f"[3/3] lockstep: {a.lockstep_samples} samples as fast as possible", flush=True)
    results["lockstep"] = run_loop(python, env, a.out, {"lockstep": True, "max_samples": a.lockstep_samples},
                                   "lockstep")
    (a.out / "bench_loop.json").write_text(json.dumps(results, indent=2))

    rt, ls = results["realtime"], results["lockstep"]
    print()
    print(f"{'figure':<40} {'value':>12}")
    rows = [("real time: achieved rate (Hz)", rt["rate_hz"]),
            ("real time: tick jitter p50 / p99 / max (us)",
             f"{rt['jitter_p50_us']:.0f} / {rt['jitter_p99_us']:.0f} / {rt['jitter_max_us']:.0f}"),
            ("real time: round trip p50 / p99 / max (us)",
             f"{rt['rtt_p50_us']:.0f} / {rt['rtt_p99_us']:.0f} / {rt['rtt_max_us']:.0f}"),
            ("real time: deadline misses", f"{rt['deadline_misses']:.0f} ({rt['miss_percent']:.3f} %)"),
            ("real time: CPU plant / controller (%)", f"{rt['cpu_plant_percent']:.0f} / {rt['cpu_controller_percent']:.0f}"),
            ("real time: CPU of everything else (%)", f"{rt['cpu_others_percent']:.0f}"),
            ("lockstep: samples per second", ls["rate_hz"]),
            ("lockstep: CPU plant / controller (%)", f"{ls['cpu_plant_percent']:.0f} / {ls['cpu_controller_percent']:.0f}")]
    if "baseline" in results:
        b = results["baseline"]
        rows += [("baseline ping-pong: round trip p50 / p99 (us)", f"{b['rtt_p50_us']:.0f} / {b['rtt_p99_us']:.0f}"),
                 ("baseline ping-pong: deadline misses", f"{b['deadline_misses']} ({b['miss_percent']:.3f} %)"),
                 ("ratio loop / baseline: round trip p50", rt["rtt_p50_us"] / b["rtt_p50_us"]),
                 ("ratio loop / baseline: round trip p99", rt["rtt_p99_us"] / b["rtt_p99_us"])]
    for name, v in rows:
        print(f"{name:<48} {v:>14.2f}" if isinstance(v, float) else f"{name:<48} {v:>14}")
    print()
    checks = [("achieved rate >= 999 Hz", rt["rate_hz"] >= 0.999 * a.rate),
              ("p99 round trip <= 1 ms", rt["rtt_p99_us"] <= 1000.0),
              ("deadline misses <= 0.1 %", rt["miss_percent"] <= 0.1),
              ("lockstep >= 2000 samples/s", ls["rate_hz"] >= 2000.0)]
    for name, ok in checks:
        print(f"[{'ok' if ok else 'NO'}] {name}")
    if a.rounds:
        print()
        results["paired"] = paired_rounds(python, env, a.out, a.rate, a.round_seconds, a.rounds)
    if a.rate_sweep:
        print()
        results["rate_sweep"] = rate_sweep(python, env, a.out, a.sweep_seconds, a.sweep_rounds)
    if a.load:
        print()
        results["load"] = load_comparison(python, env, a.out, a.load, a.load_rate, a.load_duration)
    (a.out / "bench_loop.json").write_text(json.dumps(results, indent=2))
    print(f"\nfigures: {a.out / 'bench_loop.json'}; logs in {a.out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
