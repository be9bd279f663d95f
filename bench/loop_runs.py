"""The processes of the loop benchmarks: the plant and controller nodes, the bare rclpy ping-pong.

:func:`run_loop` runs the two nodes to the plant's ``max_samples`` and returns the plant's figures, the
CPU time per sample and the peak resident memory of each node (and, with ``budget=True``, the per-sample
budget each node prints, :mod:`gear_sim.loop.budget`); :func:`run_baseline` runs the ping-pong, one side
of which is ``python loop_runs.py _pingpong ...``.
"""
from __future__ import annotations

import json
import os
import re
import signal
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


def rss_mb(pid: int) -> float:
    """Resident memory of a process now, MB (nan if gone)."""
    try:
        for line in Path(f"/proc/{pid}/status").read_text().splitlines():
            if line.startswith("VmRSS:"):
                return int(line.split()[1]) / 1024
    except OSError:
        pass
    return float("nan")


#: what precedes the JSON object of a node's per-sample budget line (gear_sim.loop.budget.JSON_MARK)
BUDGET_MARK = ": per-sample budget (JSON): "


def parse_budget(text: str) -> dict[str, float]:
    """The per-sample budget a node printed at its end (``GEAR_LOOP_BUDGET=1``), or {}."""
    found = [line.split(BUDGET_MARK, 1)[1] for line in text.splitlines() if BUDGET_MARK in line]
    return json.loads(found[-1]) if found else {}


class Proc:
    def __init__(self, name: str, cmd: list[str], env: dict, logdir: Path) -> None:
        self.name = name
        self.log = logdir / f"{name}.log"
        self._f = open(self.log, "w")
        self.p = subprocess.Popen(cmd, env=env, stdout=self._f, stderr=subprocess.STDOUT, stdin=subprocess.DEVNULL,
                                  start_new_session=True, cwd=str(logdir))

    def text(self) -> str:
        if not self._f.closed:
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
             controller_params: dict | None = None, budget: bool = False, recorder: list[str] | None = None) -> dict:
    """One plant + controller run until the plant's max_samples; returns its figures, the CPU per sample
    and the peak resident memory (MB, sampled every 0.2 s while running) of each node, and with
    ``budget`` each node's per-sample budget (``budget_plant``, ``budget_controller``).  ``recorder``:
    the arguments of a recorder (``gear_sim.cli.record``) started first, reading the loop's topics."""
    if budget:
        env = dict(env, GEAR_LOOP_BUDGET="1")
    rec = None if recorder is None else Proc(f"{tag}_recorder", [python, "-m", "gear_sim.cli.record", *recorder],
                                             env, logdir)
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
        rss = {"plant": 0.0, "controller": 0.0}
        while plant.p.poll() is None:
            time.sleep(0.2)
            cp = cpu_seconds(plant.p.pid)
            if cp == cp:  # still there
                last = {"plant": cp, "controller": cpu_seconds(ctl.p.pid)}
                m_last = machine_busy_seconds()
                t_last = time.monotonic()
                for side, proc in (("plant", plant), ("controller", ctl)):
                    r = rss_mb(proc.p.pid)
                    if r == r:
                        rss[side] = max(rss[side], r)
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
            out[f"rss_{side}_mb"] = rss[side]
    finally:
        plant.stop()
        ctl.stop()
        if rec is not None:
            rec.stop()
    if budget:
        out["budget_plant"], out["budget_controller"] = parse_budget(plant.text()), parse_budget(ctl.text())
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



if __name__ == "__main__":
    a = sys.argv[1:]
    if not a or a[0] != "_pingpong":
        sys.exit("usage: loop_runs.py _pingpong ROLE RATE N OUT [WORK_US]")
    sys.exit(_pingpong(a[1], float(a[2]), int(a[3]), a[4], float(a[5]) if len(a) > 5 else 0.0))
