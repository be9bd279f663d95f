"""The probe peer of the ROS tests: a real rclpy node in its own process, run by a JSON script.

``python ros_probe.py SCRIPT.json`` runs a list of actions given as JSON and writes its findings to
``SCRIPT.result.json``: set parameters on a node through its real parameter service, publish values on a
topic, record a topic (Float64, Float64MultiArray or diagnostic_msgs/DiagnosticArray), wait for a
diagnostic status.  It is a separate process, like any other ROS tool, so the nodes under test see a real
peer over DDS.  Tests build the command with :func:`ros_peers.probe_cmd` and read the result with
:func:`ros_peers.probe_result`.  SIGUSR1 writes its Python stacks to stderr.
"""
from __future__ import annotations

import faulthandler
import json
import os
import signal
import sys
import threading
import time
import traceback
from pathlib import Path
from typing import Any, NoReturn

REPO = Path(__file__).resolve().parents[1]


def _probe_main(script_path: str) -> NoReturn:
    """Run the script's actions, write SCRIPT.result.json, leave with status 0 (1 if an action failed)."""
    faulthandler.register(signal.SIGUSR1, all_threads=True)
    import rclpy
    from rcl_interfaces.srv import SetParameters
    from rclpy.parameter import Parameter
    from std_msgs.msg import Float64, Float64MultiArray

    sys.path.insert(0, str(REPO))
    from gear_sim import contract as C
    from gear_sim.ros.messages import qos_profile

    script = json.loads(Path(script_path).read_text())
    result_path = Path(script_path).with_suffix(".result.json")
    result: dict[str, Any] = {"actions": []}
    rclpy.init()
    node = rclpy.create_node("gear_test_probe")
    from rclpy.executors import SingleThreadedExecutor

    records: dict[str, list] = {}
    subs = []
    for topic, kind in script.get("record", {}).items():
        records[topic] = []
        if kind == "diagnostics":  # diagnostic_msgs/DiagnosticArray: one record per status
            from diagnostic_msgs.msg import DiagnosticArray

            def dcb(msg, topic=topic):
                for st in msg.status:
                    records[topic].append({"level": st.level[0] if isinstance(st.level, bytes) else int(st.level),
                                           "name": st.name, "message": st.message, "hardware_id": st.hardware_id,
                                           "values": {kv.key: kv.value for kv in st.values}})

            subs.append(node.create_subscription(DiagnosticArray, topic, dcb, qos_profile(C.DIAGNOSTICS)))
            continue
        mtype = Float64 if kind == "float" else Float64MultiArray

        def cb(msg, topic=topic, kind=kind):
            if kind == "float":
                records[topic].append(msg.data)
            else:
                records[topic].append({"label": msg.layout.dim[0].label if msg.layout.dim else "",
                                       "data": list(msg.data)})

        qos = qos_profile(C.PLANT_STATE if kind == "array" else C.DISPLACEMENT)
        subs.append(node.create_subscription(mtype, topic, cb, qos))
    pubs = {}
    for topic in script.get("publish_topics", []):
        pubs[topic] = node.create_publisher(Float64, topic, qos_profile(C.CONTROL))
    ex = SingleThreadedExecutor()
    ex.add_node(node)

    def spin(seconds: float) -> None:
        end = time.monotonic() + seconds
        while time.monotonic() < end:
            ex.spin_once(timeout_sec=0.01)

    print("probe ready", flush=True)
    status = 1
    try:
        for act in script["actions"]:
            kind = act["do"]
            if kind == "sleep":
                spin(act["s"])
            elif kind == "say":  # a line the test waits for
                print(act["text"], flush=True)
            elif kind == "wait_publishers":
                # until each recorded topic in the list has a matched publisher
                end = time.monotonic() + act.get("timeout", 30.0)
                want = [sub for sub in subs if sub.topic_name.lstrip("/") in [t.lstrip("/") for t in act["topics"]]]
                while any(sub.get_publisher_count() < 1 for sub in want) and time.monotonic() < end:
                    spin(0.05)
                print("probe matched", flush=True)
            elif kind == "wait_subscribers":
                end = time.monotonic() + act.get("timeout", 20.0)
                while pubs[act["topic"]].get_subscription_count() < 1 and time.monotonic() < end:
                    spin(0.05)
                spin(0.5)
            elif kind == "wait_messages":
                # until n messages, or the timeout, or (with "idle") no new message for that long
                end = time.monotonic() + act.get("timeout", 20.0)
                idle = act.get("idle")
                last_n, last_change = 0, time.monotonic()
                while len(records[act["topic"]]) < act["n"] and time.monotonic() < end:
                    spin(0.02)
                    n_now = len(records[act["topic"]])
                    if n_now != last_n:
                        last_n, last_change = n_now, time.monotonic()
                    elif idle and n_now and time.monotonic() - last_change > idle:
                        break
                result["actions"].append({"do": kind, "topic": act["topic"], "n": len(records[act["topic"]])})
            elif kind == "wait_status":
                # until a diagnostic status named "name" with level "level" arrives (recorded as "diagnostics")
                end = time.monotonic() + act.get("timeout", 30.0)
                start = len(records[act["topic"]])

                def seen() -> bool:
                    return any(r["name"] == act["name"] and r["level"] == act["level"]
                               for r in records[act["topic"]][start:])
                while not seen() and time.monotonic() < end:
                    spin(0.02)
                print(f"probe status {act['name']} {act['level']} {'seen' if seen() else 'not seen'}", flush=True)
            elif kind == "publish":
                for v in act["values"]:
                    pubs[act["topic"]].publish(Float64(data=float(v)))
                    spin(act.get("gap", 0.05))
            elif kind == "set":
                cli = node.create_client(SetParameters, f"/{act['node']}/set_parameters")
                if not cli.wait_for_service(timeout_sec=20.0):
                    result["actions"].append({"do": kind, "error": "no service"})
                    continue
                req = SetParameters.Request()
                req.parameters = [Parameter(n, value=v).to_parameter_msg() for n, v in act["values"].items()]
                fut = cli.call_async(req)
                end = time.monotonic() + 20.0
                while not fut.done() and time.monotonic() < end:
                    ex.spin_once(timeout_sec=0.05)
                res = fut.result()
                result["actions"].append({"do": kind, "node": act["node"], "values": act["values"],
                                          "results": [{"successful": r.successful, "reason": r.reason}
                                                      for r in res.results] if res else None,
                                          "n_before": {t: len(v) for t, v in records.items()}})
                node.destroy_client(cli)
            else:
                raise ValueError(f"unknown probe action {kind!r}")
        status = 0
    finally:
        result["records"] = records
        result_path.write_text(json.dumps(result))
        if status:
            traceback.print_exc()
        else:
            print("probe done", flush=True)
        # the results are written; rclpy's teardown, which on Jazzy's Fast DDS can deadlock in destroy_node,
        # gets 10 s in a thread of its own (the subscriber of test_recording_peers.py leaves without it)
        teardown = threading.Thread(target=lambda: (node.destroy_node(), rclpy.try_shutdown()), daemon=True)
        teardown.start()
        teardown.join(10.0)
        if teardown.is_alive():
            print("probe: rclpy's teardown hung for 10 s (destroy_node); leaving without it", file=sys.stderr)
        sys.stdout.flush()
        sys.stderr.flush()
        os._exit(status)


if __name__ == "__main__":
    if len(sys.argv) != 2:
        print("usage: ros_probe.py SCRIPT.json", file=sys.stderr)
        sys.exit(2)
    _probe_main(sys.argv[1])
