"""Peer processes for the recording and replay tests (real rclpy, run as separate programs).

Not a test module by itself (it defines no tests); the tests start it as

    python test/test_recording_peers.py publish --rate 1000 --samples 3000 --out pub.json
    python test/test_recording_peers.py subscribe --topics /a /b --out sub.json

``publish`` publishes the topic contract (docs/ros.md, "Topics") with values that are known
functions of the sample index k, waits first until every topic has at least
``--subscribers`` matched subscriptions, and writes what it published (per
topic: count, and per sample the wall time of publishing) to ``--out``.
``subscribe`` records what it receives (topic, receive time, decoded values)
until SIGINT/SIGTERM or ``--count`` messages, then writes ``--out``.
"""
from __future__ import annotations

import argparse
import faulthandler
import json
import math
import signal
import os
import sys
import time

from gear_sim import contract as C

#: sample time of the test loop (dimensionless sim time per sample)
H = 0.01
LOOP_TOPICS = tuple(C.BY_ROLE[r].resolve() for r in ("displacement", "control", "plant_state", "observer_state",
                                                      "clock"))
DIAG_TOPICS = (C.PLANT_DIAGNOSTICS.resolve(), C.CONTROLLER_DIAGNOSTICS.resolve())
PLANT_LABEL = C.PLANT_STATE.label
OBSERVER_LABEL = C.OBSERVER_STATE.label
DIAG_LABEL = "samples,period_mean,period_max,late"


# Known values: every published float is a function of k (exact in binary64).
def y_of(k: int) -> float:
    return math.sin(0.01 * k) + 1.2


def v_of(k: int) -> float:
    return -0.5 * math.cos(0.013 * k)


def plant_state_of(k: int) -> list[float]:
    return [k * H, y_of(k), 0.1 * k, math.cos(0.02 * k), v_of(k)]


def observer_state_of(k: int) -> list[float]:
    return [k * H, y_of(k) + 1e-3, -0.1 * k, 2.0 * math.sin(0.03 * k), v_of(k)]


def clock_of(k: int) -> tuple[int, int]:
    ns = k * 10_000_000  # h = 0.01 -> 10 ms of sim time per sample
    return ns // 1_000_000_000, ns % 1_000_000_000


def diag_of(j: int) -> list[float]:
    return [float(j), 1e-3, 2e-3 + j * 1e-6, 0.0]


def loop_qos(depth: int = 1):
    from rclpy.qos import HistoryPolicy, QoSProfile, ReliabilityPolicy

    return QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=depth, reliability=ReliabilityPolicy.RELIABLE)


def publish(args: argparse.Namespace) -> int:
    import rclpy
    from rosgraph_msgs.msg import Clock
    from std_msgs.msg import Float64, Float64MultiArray, MultiArrayDimension

    rclpy.init()
    node = rclpy.create_node("test_loop_publisher")
    qos = loop_qos(args.depth)
    pubs = {
        "/gear/displacement": node.create_publisher(Float64, "/gear/displacement", qos),
        "/gear/control": node.create_publisher(Float64, "/gear/control", qos),
        "/gear/plant_state": node.create_publisher(Float64MultiArray, "/gear/plant_state", qos),
        "/gear/observer_state": node.create_publisher(Float64MultiArray, "/gear/observer_state", qos),
        "/clock": node.create_publisher(Clock, "/clock", qos),
    }
    for t in DIAG_TOPICS:
        pubs[t] = node.create_publisher(Float64MultiArray, t, 10)
    skip = set(args.skip or ())
    for t in skip:
        node.destroy_publisher(pubs.pop(t))

    stop = {"flag": False}

    def on_signal(signum, frame):
        stop["flag"] = True

    signal.signal(signal.SIGTERM, on_signal)
    signal.signal(signal.SIGINT, on_signal)

    deadline = time.monotonic() + args.wait_timeout
    while any(p.get_subscription_count() < args.subscribers for p in pubs.values()):
        if time.monotonic() > deadline or stop["flag"]:
            missing = [t for t, p in pubs.items() if p.get_subscription_count() < args.subscribers]
            print(json.dumps({"error": "no subscriber", "topics": missing}), flush=True)
            return 3
        time.sleep(0.02)
    time.sleep(args.settle)
    hashes = {t: str(node.get_publishers_info_by_topic(t)[0].topic_type_hash) for t in pubs}
    print("publishing", flush=True)

    def multi(label: str, values: list[float]) -> Float64MultiArray:
        m = Float64MultiArray()
        m.layout.dim = [MultiArrayDimension(label=label, size=len(values), stride=len(values))]
        m.data = values
        return m

    period = 1.0 / args.rate
    counts = {t: 0 for t in pubs}
    times: list[int] = []
    t0 = time.monotonic()
    diag_every = max(1, int(round(args.rate * args.diag_period)))
    j = 0
    for k in range(args.samples):
        if stop["flag"]:
            break
        target = t0 + k * period
        delay = target - time.monotonic()
        if delay > 0:
            time.sleep(delay)
        times.append(time.time_ns())
        sec, nsec = clock_of(k)
        msgs = {
            "/clock": Clock(),
            "/gear/displacement": Float64(data=y_of(k)),
            "/gear/control": Float64(data=v_of(k)),
            "/gear/plant_state": multi(PLANT_LABEL, plant_state_of(k)),
            "/gear/observer_state": multi(OBSERVER_LABEL, observer_state_of(k)),
        }
        msgs["/clock"].clock.sec = sec
        msgs["/clock"].clock.nanosec = nsec
        for t, m in msgs.items():
            if t in pubs:
                pubs[t].publish(m)
                counts[t] += 1
        if k % diag_every == 0:
            for t in DIAG_TOPICS:
                if t in pubs:
                    pubs[t].publish(multi(DIAG_LABEL, diag_of(j)))
                    counts[t] += 1
            j += 1
    elapsed = time.monotonic() - t0
    with open(args.out, "w") as f:
        json.dump({"counts": counts, "times_ns": times, "elapsed_s": elapsed, "samples": len(times),
                   "hashes": hashes}, f)
    print(json.dumps({"published": counts, "elapsed_s": elapsed}), flush=True)
    time.sleep(args.linger)
    node.destroy_node()
    rclpy.shutdown()
    return 0


def subscribe(args: argparse.Namespace) -> int:
    import rclpy
    from rclpy.executors import SingleThreadedExecutor
    from rclpy.qos import QoSProfile, ReliabilityPolicy
    from rclpy.signals import SignalHandlerOptions
    from rosgraph_msgs.msg import Clock
    from std_msgs.msg import Float64, Float64MultiArray

    types = {"/gear/displacement": Float64, "/gear/control": Float64, "/clock": Clock}
    rclpy.init(signal_handler_options=SignalHandlerOptions.NO)
    node = rclpy.create_node("test_loop_subscriber")
    received: dict[str, list] = {t: [] for t in args.topics}

    def make_cb(topic: str):
        def cb(msg) -> None:
            now = time.time_ns()
            if isinstance(msg, Clock):
                value = [msg.clock.sec, msg.clock.nanosec]
            elif isinstance(msg, Float64):
                value = msg.data
            else:
                value = [list(msg.data), [d.label for d in msg.layout.dim]]
            received[topic].append([now, value])
        return cb

    qos = QoSProfile(depth=1000, reliability=ReliabilityPolicy.RELIABLE)
    subs = [node.create_subscription(types.get(t, Float64MultiArray), t, make_cb(t), qos) for t in args.topics]
    stop = {"flag": False}
    signal.signal(signal.SIGTERM, lambda s, f: stop.update(flag=True))
    signal.signal(signal.SIGINT, lambda s, f: stop.update(flag=True))
    ex = SingleThreadedExecutor()
    ex.add_node(node)
    print("subscribed", flush=True)
    t_end = time.monotonic() + args.timeout
    while not stop["flag"] and time.monotonic() < t_end:
        ex.spin_once(timeout_sec=0.05)
        if args.count and sum(len(v) for v in received.values()) >= args.count:
            break
    with open(args.out, "w") as f:
        json.dump(received, f)
    # the results are written: leave without rclpy's teardown, which on Jazzy's Fast DDS can
    # deadlock in destroy_node (CI: "sub still running after 30 s", its stack in destroy_node)
    sys.stdout.flush()
    os._exit(0)


def slow_recorder(args: argparse.Namespace) -> int:
    """A recorder that reports progress on gear/recorder/progress but stops taking at --hold-seq for --hold-s.

    It counts gear/displacement messages (sequence numbers 1, 2, ...) and reports min(count, hold) while
    holding (from its first message on), then the true count; writes the highest count seen while holding
    and the final count to --out.
    """
    import rclpy
    from rclpy.qos import QoSProfile, ReliabilityPolicy
    from rclpy.signals import SignalHandlerOptions
    from std_msgs.msg import Float64, Float64MultiArray, MultiArrayDimension

    rclpy.init(signal_handler_options=SignalHandlerOptions.NO)
    node = rclpy.create_node("test_slow_recorder")
    topic = node.resolve_topic_name("gear/displacement")
    state = {"count": 0, "first": None, "held_max": 0}

    def cb(msg) -> None:
        state["count"] += 1
        if state["first"] is None:
            state["first"] = time.monotonic()

    sub = node.create_subscription(Float64, "gear/displacement", cb, QoSProfile(depth=1000,
                                                                                reliability=ReliabilityPolicy.RELIABLE))
    pub = node.create_publisher(Float64MultiArray, "gear/recorder/progress",
                                QoSProfile(depth=10, reliability=ReliabilityPolicy.RELIABLE))
    msg = Float64MultiArray()
    msg.layout.dim = [MultiArrayDimension(label=topic, size=1, stride=1)]
    stop = {"flag": False}
    signal.signal(signal.SIGTERM, lambda s, f: stop.update(flag=True))
    signal.signal(signal.SIGINT, lambda s, f: stop.update(flag=True))
    print("slow recorder ready", flush=True)
    t_end = time.monotonic() + args.timeout
    next_pub = 0.0
    while not stop["flag"] and time.monotonic() < t_end and state["count"] < args.samples:
        rclpy.spin_once(node, timeout_sec=0.002)
        now = time.monotonic()
        holding = state["first"] is None or now - state["first"] < args.hold_s
        if holding:
            state["held_max"] = state["count"]
        if now >= next_pub:
            msg.data = [float(min(state["count"], args.hold_seq) if holding else state["count"])]
            pub.publish(msg)
            next_pub = now + 0.002
    with open(args.out, "w") as f:
        json.dump({"held_max": state["held_max"], "count": state["count"]}, f)
    del sub
    node.destroy_node()
    rclpy.shutdown()
    return 0


def main(argv=None) -> int:
    faulthandler.register(signal.SIGUSR1, all_threads=True)  # stacks on SIGUSR1 (ros_peers.collect_stacks)
    p = argparse.ArgumentParser()
    sub = p.add_subparsers(dest="cmd", required=True)
    pp = sub.add_parser("publish")
    pp.add_argument("--rate", type=float, default=1000.0)
    pp.add_argument("--samples", type=int, default=1000)
    pp.add_argument("--depth", type=int, default=1, help="keep-last depth of the loop topics' publishers")
    pp.add_argument("--subscribers", type=int, default=1)
    pp.add_argument("--wait-timeout", type=float, default=30.0)
    pp.add_argument("--settle", type=float, default=0.3)
    pp.add_argument("--diag-period", type=float, default=1.0)
    pp.add_argument("--linger", type=float, default=0.5)
    pp.add_argument("--skip", nargs="*", default=[])
    pp.add_argument("--out", required=True)
    ps = sub.add_parser("subscribe")
    ps.add_argument("--topics", nargs="+", required=True)
    ps.add_argument("--count", type=int, default=0)
    ps.add_argument("--timeout", type=float, default=60.0)
    ps.add_argument("--out", required=True)
    pr = sub.add_parser("slow-recorder")
    pr.add_argument("--hold-seq", type=int, required=True)
    pr.add_argument("--hold-s", type=float, required=True)
    pr.add_argument("--samples", type=int, required=True)
    pr.add_argument("--timeout", type=float, default=60.0)
    pr.add_argument("--out", required=True)
    args = p.parse_args(argv)
    return {"publish": publish, "subscribe": subscribe, "slow-recorder": slow_recorder}[args.cmd](args)


if __name__ == "__main__":
    sys.exit(main())
