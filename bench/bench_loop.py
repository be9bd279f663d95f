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
quiet run's).  ``--rate-sweep`` runs the plant and controller and the bare
ping-pong at 200, 500, 1000 and 2000 Hz and reports misses and round trip
against the ping-pong at each rate.  ``--rounds R`` runs R rounds at ``--rate``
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
import re
import signal
import statistics
import subprocess
import sys
import time
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
TICK = os.sysconf("SC_CLK_TCK")


def cpu_seconds(pid: int) -> float:
    """User + system CPU time of a process and all its threads, s (0 if gone)."""
    try:
        fields = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()
    except OSError:
        return float("nan")
    return (int(fields[11]) + int(fields[12])) / TICK


def machine_busy_seconds() -> float:
    """CPU seconds spent by the whole machine (all CPUs, not idle/iowait) since boot."""
    f = Path("/proc/stat").read_text().split("\n", 1)[0].split()[1:]
    v = [int(x) for x in f]
    return (sum(v[:8]) - v[3] - v[4]) / TICK


class Proc:
    def __init__(self, name: str, cmd: list[str], env: dict, logdir: Path) -> None:
        self.name = name
        self.log = logdir / f"{name}.log"
        self._f = open(self.log, "w")
        self.p = subprocess.Popen(cmd, env=env, stdout=self._f, stderr=subprocess.STDOUT, stdin=subprocess.DEVNULL,
                                  start_new_session=True, cwd=str(logdir))

    def text(self) -> str:
        self._f.flush()
        return self.log.read_text()

    def wait_for(self, pattern: str, timeout: float) -> None:
        end = time.monotonic() + timeout
        while time.monotonic() < end:
            if re.search(pattern, self.text()):
                return
            if self.p.poll() is not None:
                break
            time.sleep(0.02)
        raise RuntimeError(f"{self.name}: no {pattern!r} within {timeout} s; log {self.log}:\n{self.text()[-2000:]}")

    def stop(self, sig: int = signal.SIGINT) -> int:
        if self.p.poll() is None:
            try:
                os.killpg(self.p.pid, sig)
                self.p.wait(15)
            except (ProcessLookupError, subprocess.TimeoutExpired):
                try:
                    os.killpg(self.p.pid, signal.SIGKILL)
                except ProcessLookupError:
                    pass
                self.p.wait(5)
        self._f.close()
        return self.p.returncode


def _num(text: str, pattern: str) -> float:
    m = re.findall(pattern, text)
    return float(m[-1]) if m and m[-1] != "-" else float("nan")


def parse_plant(text: str) -> dict[str, float]:
    return {
        "samples": _num(text, r"\((?:real-time|lockstep)\): (\d+) samples"),
        "rate_hz": _num(text, r"achieved rate ([\d.]+|-)"),
        "jitter_p50_us": _num(text, r"tick jitter .* p50 ([\d.]+) us"),
        "jitter_p99_us": _num(text, r"tick jitter .* p99 ([\d.]+) us"),
        "jitter_max_us": _num(text, r"tick jitter .* max ([\d.]+) us"),
        "rtt_p50_us": _num(text, r"round trip .* p50 ([\d.]+) us"),
        "rtt_p99_us": _num(text, r"round trip .* p99 ([\d.]+) us"),
        "rtt_max_us": _num(text, r"round trip .* max ([\d.]+) us"),
        "deadline_misses": _num(text, r"deadline misses (\d+)"),
        "miss_percent": _num(text, r"deadline misses \d+ \(([\d.]+) %\)"),
        "failsafe_samples": _num(text, r"fail-safe samples (\d+)"),
    }


def _param_args(params: dict) -> list[str]:
    args = []
    for k, v in params.items():
        args += ["-p", f"{k}:={str(v).lower() if isinstance(v, bool) else v}"]
    return args


def run_loop(python: str, env: dict, logdir: Path, plant_params: dict, tag: str,
             controller_params: dict | None = None) -> dict:
    """One plant + controller run until the plant's max_samples; returns its figures and CPU use."""
    args = _param_args(plant_params)
    ctl_args = ["--ros-args", *_param_args(controller_params)] if controller_params else []
    ctl = Proc(f"{tag}_controller", [python, "-m", "gear_adrc.nodes.controller", *ctl_args], env, logdir)
    plant = Proc(f"{tag}_plant", [python, "-m", "gear_sim.nodes.plant", "--ros-args", "-p", "omega:=1.6", *args],
                 env, logdir)
    try:
        plant.wait_for(r"controller connected", 60)
        t0 = time.monotonic()
        c0 = {"plant": cpu_seconds(plant.p.pid), "controller": cpu_seconds(ctl.p.pid)}
        m0 = machine_busy_seconds()
        m_last = m0
        last = dict(c0)
        t_last = t0
        while plant.p.poll() is None:
            time.sleep(0.2)
            cp = cpu_seconds(plant.p.pid)
            if cp == cp:  # still there
                last = {"plant": cp, "controller": cpu_seconds(ctl.p.pid)}
                m_last = machine_busy_seconds()
                t_last = time.monotonic()
        wall = t_last - t0
        if plant.p.returncode != 0:
            raise RuntimeError(f"plant exited with {plant.p.returncode}; log {plant.log}")
        out = parse_plant(plant.text())
        out["cpu_plant_percent"] = 100.0 * (last["plant"] - c0["plant"]) / wall
        out["cpu_controller_percent"] = 100.0 * (last["controller"] - c0["controller"]) / wall
        ours = (last["plant"] - c0["plant"]) + (last["controller"] - c0["controller"])
        # everything else the machine did meanwhile (other processes, kernel): the background load
        out["cpu_others_percent"] = 100.0 * max(m_last - m0 - ours, 0.0) / wall
        out["wall_s"] = wall
        for side in ("plant", "controller"):
            out[f"cpu_{side}_us_per_sample"] = (last[side] - c0[side]) / out["samples"] * 1e6
    finally:
        plant.stop()
        ctl.stop()
    return out


# --------------------------------------------------------------------------- baseline ping-pong
def _spin_for(ns: int) -> None:
    """Keep the CPU busy for ``ns`` nanoseconds (the stand-in for a sample's work)."""
    t = time.perf_counter_ns()
    while time.perf_counter_ns() - t < ns:
        pass


def _pingpong(role: str, rate: float, n: int, out: str, work_us: float = 0.0) -> int:
    """One side of the ping-pong; ``work_us``: CPU spent per sample before each publication."""
    sys.path.insert(0, str(REPO))
    work_ns = int(work_us * 1000)
    import rclpy
    from std_msgs.msg import Float64

    from gear_sim import contract as C
    from gear_sim.ros.messages import qos_profile
    from gear_sim.loop.stats import LatencyHistogram
    from gear_sim.ros.runtime import make_executor

    rclpy.init()
    node = rclpy.create_node(f"bench_{role}")
    loop_qos = qos_profile(C.LOOP_QOS)
    if role == "echo":
        pub = node.create_publisher(Float64, "bench/b", loop_qos)
        def answer(m: Float64) -> None:
            if work_ns:
                _spin_for(work_ns)
            pub.publish(m)

        node.create_subscription(Float64, "bench/a", answer, loop_qos)
        ex = make_executor("events", rclpy.get_default_context())
        ex.add_node(node)
        stop = []
        signal.signal(signal.SIGINT, lambda *a: stop.append(1))
        signal.signal(signal.SIGTERM, lambda *a: stop.append(1))
        print("echo ready", flush=True)
        while not stop:
            ex.spin_once(timeout_sec=0.05)
        return 0
    pub = node.create_publisher(Float64, "bench/a", loop_qos)
    got = []
    sub = node.create_subscription(Float64, "bench/b", lambda m: got.append(time.perf_counter_ns()), loop_qos)
    ex = make_executor("events", rclpy.get_default_context())
    ex.add_node(node)
    while pub.get_subscription_count() < 1 or sub.get_publisher_count() < 1:
        ex.spin_once(timeout_sec=0.05)
    end = time.monotonic() + 1.0
    while time.monotonic() < end:
        ex.spin_once(timeout_sec=0.05)
    period = int(1e9 / rate)
    rtt = LatencyHistogram()
    misses = 0
    msg = Float64()
    cpu0 = time.process_time()
    t0 = time.perf_counter_ns()
    deadline = t0
    for k in range(n):
        before = len(got)
        if work_ns:
            _spin_for(work_ns)
        sent = time.perf_counter_ns()
        msg.data = float(k)
        pub.publish(msg)
        deadline += period
        answered = False
        while True:
            now = time.perf_counter_ns()
            if not answered and len(got) > before:
                rtt.add((got[before] - sent) * 1e-3)
                answered = True
            left = deadline - now
            if left <= 0:
                break
            ex.spin_once(timeout_sec=max(left - 200_000, 0) * 1e-9 if left > 200_000 else 0.0)
        if not answered:
            misses += 1
    Path(out).write_text(json.dumps({"rtt_p50_us": rtt.percentile(50), "rtt_p99_us": rtt.percentile(99),
                                     "rtt_max_us": rtt.max, "deadline_misses": misses,
                                     "miss_percent": 100.0 * misses / n, "samples": n,
                                     "cpu_ping_us_per_sample": (time.process_time() - cpu0) / n * 1e6}))
    return 0


def run_baseline(python: str, env: dict, logdir: Path, rate: float, n: int,
                 work_us: tuple[float, float] = (0.0, 0.0)) -> dict:
    """The ping-pong, ``n`` samples at ``rate``; ``work_us``: busy CPU per sample of (ping, echo), in us."""
    echo = Proc("baseline_echo", [python, __file__, "_pingpong", "echo", str(rate), "0", "-", str(work_us[1])],
                env, logdir)
    try:
        echo.wait_for("echo ready", 60)
        out = logdir / "baseline.json"
        c0 = cpu_seconds(echo.p.pid)
        r = subprocess.run([python, __file__, "_pingpong", "ping", str(rate), str(n), str(out), str(work_us[0])],
                           env=env, timeout=n / rate + 120, capture_output=True, text=True)
        c1 = cpu_seconds(echo.p.pid)
        if r.returncode != 0:
            raise RuntimeError(f"baseline ping failed: {r.stderr[-2000:]}")
        doc = json.loads(out.read_text())
        doc["cpu_echo_us_per_sample"] = (c1 - c0) / n * 1e6  # its discovery and 1 s warm-up too: a little high
        doc["work_us"] = list(work_us)
        return doc
    finally:
        echo.stop()


def busy_processes(n: int) -> list[subprocess.Popen]:
    """N processes that spin on a CPU each until killed (the competing load of ``--load``)."""
    return [subprocess.Popen([sys.executable, "-c", "while True: pass"]) for _ in range(n)]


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


def paired_rounds(python: str, env: dict, out: Path, rate: float, seconds: float, rounds: int) -> dict:
    """``rounds`` rounds of: the bare ping-pong, the loop, and a ping-pong doing the loop's work, at ``rate``.

    The machine's background noise drifts over minutes; a ping-pong run next to each loop run
    (rather than one before all) compares the two under the same noise.  The third run, the
    work-matched ping-pong, spends per sample the CPU the loop's plant and controller used
    beyond the bare ping and echo (busy, before each publication): what the loop's latency
    would be if its work cost nothing but CPU time.  Returns each round's figures and ratios,
    and their medians (misses: the rounds' sums)."""
    n = int(rate * seconds)
    rows = []
    for i in range(rounds):
        print(f"[paired {i + 1}/{rounds}] {rate:g} Hz: ping-pong, the loop, the work-matched ping-pong, "
              f"{n} samples each", flush=True)
        base = run_baseline(python, env, out, rate, n)
        loop = run_loop(python, env, out, {"rate_hz": rate, "max_samples": n, "wait_for_controller": True},
                        f"paired{i + 1}")
        work = (max(loop["cpu_plant_us_per_sample"] - base["cpu_ping_us_per_sample"], 0.0),
                max(loop["cpu_controller_us_per_sample"] - base["cpu_echo_us_per_sample"], 0.0))
        matched = run_baseline(python, env, out, rate, n, work)
        rows.append({"baseline": base, "loop": loop, "matched": matched,
                     "ratio_p50": loop["rtt_p50_us"] / base["rtt_p50_us"],
                     "ratio_p99": loop["rtt_p99_us"] / base["rtt_p99_us"],
                     "ratio_p99_matched": loop["rtt_p99_us"] / matched["rtt_p99_us"]})
    print(f"\n{'round':>5} {'rtt p99 (us): loop / bare / matched':>36} {'loop/bare':>10} {'loop/matched':>13} "
          f"{'misses loop / bare / matched':>29} {'work us (plant, ctl)':>21}")
    for i, r in enumerate(rows):
        b, lp, m = r["baseline"], r["loop"], r["matched"]
        print(f"{i + 1:5d} {lp['rtt_p99_us']:16.0f} / {b['rtt_p99_us']:<6.0f} / {m['rtt_p99_us']:<7.0f} "
              f"{r['ratio_p99']:10.2f} {r['ratio_p99_matched']:13.2f} "
              f"{lp['deadline_misses']:13.0f} / {b['deadline_misses']:<5d} / {m['deadline_misses']:<6d} "
              f"{m['work_us'][0]:11.0f}, {m['work_us'][1]:<8.0f}")

    def ratio(a: float, b: float) -> float:
        return a / b if b else float("inf") if a else 1.0

    summary = {key: statistics.median([r[key] for r in rows]) for key in ("ratio_p50", "ratio_p99", "ratio_p99_matched")}
    # misses are few per round (tens): the rounds' sums compare them, not a median of noisy ratios
    miss = {k: sum(r[k]["deadline_misses"] for r in rows) for k in ("loop", "baseline", "matched")}
    summary["ratio_misses"] = ratio(miss["loop"], miss["baseline"])
    summary["ratio_misses_matched"] = ratio(miss["loop"], miss["matched"])
    print(f"over {rounds} rounds (medians): rtt p50 loop/bare {summary['ratio_p50']:.2f}; rtt p99 loop/bare "
          f"{summary['ratio_p99']:.2f} (range {min(r['ratio_p99'] for r in rows):.2f}-"
          f"{max(r['ratio_p99'] for r in rows):.2f}), loop/matched {summary['ratio_p99_matched']:.2f}; misses "
          f"{miss['loop']:.0f} / {miss['baseline']} / {miss['matched']} (loop / bare / matched)")
    for name, ok in (("paired: round trip p99 <= 1.2x the bare ping-pong's", summary["ratio_p99"] <= 1.2),
                     ("paired: deadline misses <= 1.0x the bare ping-pong's", summary["ratio_misses"] <= 1.0),
                     ("paired: round trip p99 <= 1.2x the work-matched ping-pong's",
                      summary["ratio_p99_matched"] <= 1.2),
                     ("paired: deadline misses <= 1.0x the work-matched ping-pong's",
                      summary["ratio_misses_matched"] <= 1.0)):
        print(f"[{'ok' if ok else 'NO'}] {name}")
    return {"rate_hz": rate, "seconds": seconds, "rounds": rows, **summary}


SWEEP_RATES = (200.0, 500.0, 1000.0, 2000.0)


def rate_sweep(python: str, env: dict, out: Path, seconds: float) -> list[dict]:
    """Plant + controller and the bare ping-pong at each of :data:`SWEEP_RATES`, ``seconds`` each."""
    rows = []
    for rate in SWEEP_RATES:
        n = int(rate * seconds)
        print(f"[sweep] {rate:g} Hz: ping-pong and loop, {n} samples each", flush=True)
        base = run_baseline(python, env, out, rate, n)
        loop = run_loop(python, env, out, {"rate_hz": rate, "max_samples": n, "wait_for_controller": True},
                        f"sweep{rate:g}")
        rows.append({"rate_hz": rate, "baseline": base, "loop": loop})
    print(f"\n{'rate (Hz)':>9} {'loop rate':>10} {'misses loop / ping-pong (%)':>28} {'rtt p99 loop / ping-pong (us)':>30} "
          f"{'ratio p99':>10}")
    for r in rows:
        b, lp = r["baseline"], r["loop"]
        print(f"{r['rate_hz']:9.0f} {lp['rate_hz']:10.1f} {lp['miss_percent']:13.3f} / {b['miss_percent']:<12.3f} "
              f"{lp['rtt_p99_us']:14.0f} / {b['rtt_p99_us']:<13.0f} {lp['rtt_p99_us'] / b['rtt_p99_us']:10.2f}")
    return rows


def main(argv: list[str] | None = None) -> int:
    argv = sys.argv[1:] if argv is None else argv
    if argv and argv[0] == "_pingpong":
        return _pingpong(argv[1], float(argv[2]), int(argv[3]), argv[4], float(argv[5]) if len(argv) > 5 else 0.0)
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
    ap.add_argument("--rate-sweep", action="store_true", help="also the loop and the ping-pong at 200..2000 Hz")
    ap.add_argument("--sweep-seconds", type=float, default=5.0, help="wall seconds per rate of the sweep (default 5)")
    ap.add_argument("--rounds", type=int, default=0, metavar="R",
                    help="also R rounds of the bare ping-pong, the loop and the work-matched ping-pong at --rate, "
                         "--round-seconds each, with the median ratios (default 0: no)")
    ap.add_argument("--round-seconds", type=float, default=10.0, help="wall seconds per --rounds run (default 10)")
    a = ap.parse_args(argv)
    if a.load < 0:
        ap.error(f"--load must be >= 0, got {a.load}")
    if a.rounds < 0:
        ap.error(f"--rounds must be >= 0, got {a.rounds}")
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
        results["rate_sweep"] = rate_sweep(python, env, a.out, a.sweep_seconds)
    if a.load:
        print()
        results["load"] = load_comparison(python, env, a.out, a.load, a.load_rate, a.load_duration)
    (a.out / "bench_loop.json").write_text(json.dumps(results, indent=2))
    print(f"\nfigures: {a.out / 'bench_loop.json'}; logs in {a.out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
