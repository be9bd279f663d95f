"""The live view: ``gear-sim live`` serves a real loop over the Foxglove WebSocket protocol on localhost.

A real WebSocket client (the ``websockets`` package, subprotocols ``foxglove.sdk.v1`` / ``foxglove.websocket.v1``) in the test
process connects to the live node (its own process, a free port), reads ``serverInfo`` and the channel
advertisements (the loop's topics with their ``ros2msg`` schemas), subscribes, and decodes the binary
``messageData`` frames with an independent CDR reader (rosbags): every plant state and displacement it
gets equals, bit for bit, the row of the trajectory file the lockstep plant wrote for that sample.
"""
from __future__ import annotations

import asyncio
import json
import re
import signal
import struct

import numpy as np
import pytest

from gear_sim import contract as C

from ros_peers import NodeProcess, controller_cmd, plant_cmd

pytestmark = pytest.mark.ros

websockets = pytest.importorskip("websockets", reason="the test's WebSocket client (requirements/test.txt)")
#: the subprotocols the Foxglove app offers: the protocol's original name and the SDK's (foxglove-sdk 0.30's
#: server accepts only the latter; the messages are the same)
SUBPROTOCOLS = ["foxglove.sdk.v1", "foxglove.websocket.v1"]
OP_MESSAGE_DATA = 0x01


async def _client(port: int, topics: list[str], until, timeout: float) -> dict:
    """Connect, subscribe ``topics`` once advertised, collect (topic, timestamp, payload) until ``until(got)``."""
    got: dict = {"server_info": None, "channels": {}, "messages": []}
    async with websockets.connect(f"ws://127.0.0.1:{port}", subprotocols=SUBPROTOCOLS, max_size=None) as ws:
        got["subprotocol"] = ws.subprotocol
        assert ws.subprotocol in SUBPROTOCOLS
        sub_of: dict[int, str] = {}
        next_sub = 1
        loop = asyncio.get_running_loop()
        end = loop.time() + timeout
        while loop.time() < end and not until(got):
            try:
                frame = await asyncio.wait_for(ws.recv(), timeout=max(0.05, end - loop.time()))
            except asyncio.TimeoutError:
                break
            except websockets.exceptions.ConnectionClosedOK:
                got["closed"] = True  # the server left cleanly (its loop ended): what came is what there is
                break
            if isinstance(frame, bytes):
                assert frame[0] == OP_MESSAGE_DATA, frame[:1]
                sub_id, ts = struct.unpack_from("<IQ", frame, 1)
                got["messages"].append((sub_of[sub_id], ts, frame[13:]))
                continue
            msg = json.loads(frame)
            if msg["op"] == "serverInfo":
                got["server_info"] = msg
            elif msg["op"] == "advertise":
                subs = []
                for ch in msg["channels"]:
                    got["channels"][ch["topic"]] = ch
                    if ch["topic"] in topics:
                        subs.append({"id": next_sub, "channelId": ch["id"]})
                        sub_of[next_sub] = ch["topic"]
                        next_sub += 1
                if subs:
                    await ws.send(json.dumps({"op": "subscribe", "subscriptions": subs}))
    return got


# under four parallel workers the live view once forwarded no gear/plant_state to the client (CI, Jazzy;
# cause not found, see the other live test); quiet it passes on both: it runs with the real-time tests
@pytest.mark.realtime
def test_a_websocket_client_gets_what_the_lockstep_loop_published(ros_env, python_exe, tmp_path):
    from rosbags.typesys import Stores, get_typestore

    n, traj = 900, tmp_path / "traj.npz"
    state, disp = C.PLANT_STATE.resolve(), C.DISPLACEMENT.resolve()
    live = plant = ctl = None
    try:
        live = NodeProcess("live", [python_exe, "-m", "gear_sim.cli", "live", "--port", "0",
                                    "--status-interval", "1"], ros_env, tmp_path)
        text = live.wait_for(r"serving ws://127\.0\.0\.1:(\d+)", 60)
        port = int(re.search(r"serving ws://127\.0\.0\.1:(\d+)", text).group(1))
        assert port > 0
        ctl = NodeProcess("controller", controller_cmd(python_exe, {"enable_time": 2.0}), ros_env, tmp_path)
        # the client connects while the plant waits for its readers: it sees the loop's topics advertised
        # as they appear
        # and once the live view's readers of both topics are matched (and the controller's of the displacement): a reader
        # that DDS discovers late (seconds, on a loaded machine) would otherwise miss the short run
        plant = NodeProcess("plant", plant_cmd(python_exe, {
            "lockstep": True, "omega": 1.6, "max_samples": n, "lockstep_max_rate_hz": 150.0,
            "wait_for_subscriptions": 2, "wait_for_state_subscriptions": 1,
            "noise_std": 0.002, "noise_seed": 3, "trajectory_file": str(traj)}), ros_env, tmp_path)

        def enough(got) -> bool:
            return all(sum(1 for m in got["messages"] if m[0] == t) >= 300 for t in (state, disp))
        got = asyncio.run(_client(port, [state, disp], enough, timeout=90.0))
        assert plant.wait(90) == 0, plant.text()[-3000:]
        assert ctl.stop(signal.SIGINT) == 0
        assert live.stop(signal.SIGINT) == 0, live.text()[-3000:]
        live_text = live.text()
    finally:
        for p in (plant, ctl, live):
            if p is not None:
                p.kill()

    info = got["server_info"]
    assert info is not None and info["name"] == "gear_loop"
    # the loop's topics, advertised with the schema a recording carries (ros2msg, CDR messages)
    for t in (state, disp, C.CONTROL.resolve(), C.OBSERVER_STATE.resolve(), C.DIAGNOSTICS.resolve()):
        ch = got["channels"][t]
        assert ch["encoding"] == "cdr" and ch["schemaEncoding"] == "ros2msg", ch
    assert got["channels"][state]["schemaName"] == C.PLANT_STATE.type
    schema = got["channels"][state]["schema"]
    assert re.search(r"^float64\[\]\s+data", schema, re.M) and "MSG: std_msgs/MultiArrayLayout" in schema
    assert f"serving {state} [{C.PLANT_STATE.type}]" in live_text

    ts = get_typestore(Stores.ROS2_JAZZY)
    ref = np.load(traj)
    h = float(np.diff(ref["t"][:2])[0])
    rows = [ts.deserialize_cdr(p, C.PLANT_STATE.type) for t, _, p in got["messages"] if t == state]
    ys = [ts.deserialize_cdr(p, C.DISPLACEMENT.type).data for t, _, p in got["messages"] if t == disp]
    assert len(rows) >= 300 and len(ys) >= 300, (len(rows), len(ys), live_text[-3000:])
    assert all(r.layout.dim[0].label == C.PLANT_STATE.label for r in rows)
    for r in rows:  # [t, x1, x2, x3, v] of sample k = the trajectory file's row k, exactly
        k = int(round(r.data[0] / h))
        assert list(r.data) == [ref["t"][k], ref["x1"][k], ref["x2"][k], ref["x3"][k], ref["v"][k]], k
    # the displacements arrive in order: a run of the recorded y_k, exactly
    y = ref["y"]
    k0 = int(np.flatnonzero(y == ys[0])[0])
    assert ys == list(y[k0:k0 + len(ys)])
    # the frame time stamps are receive times (ns since the epoch), increasing
    stamps = [s for t, s, _ in got["messages"] if t == state]
    assert stamps == sorted(stamps) and stamps[0] > 1.6e18


# under four parallel workers this session's live view twice gave a client fewer plant_state messages
# than it recorded (none at all once, on Jazzy); quiet, it passes on both: it runs with the real-time tests
@pytest.mark.realtime
def test_a_session_with_live_serves_the_bytes_it_records(ros_env, tmp_path):
    """``gear-sim session --live 0``: the live view is one more child; what a client gets is what the MCAP holds."""
    import sys

    from mcap.reader import make_reader

    from ros_peers import REPO

    out, state = tmp_path / "s", C.PLANT_STATE.resolve()
    session = None
    try:
        session = NodeProcess("session", [sys.executable, "-m", "gear_loop.cli.session", "--scenario", "band4",
                                          "--realtime", "--rate", "200", "--duration", "16", "--control-on", "4",
                                          "--no-report", "--live", "0", "--out", str(out)], ros_env, tmp_path,
                              cwd=REPO)
        text = session.wait_for(r"session: live view on ws://127\.0\.0\.1:(\d+)", 90)
        port = int(re.search(r"live view on ws://127\.0\.0\.1:(\d+)", text).group(1))
        got = asyncio.run(_client(port, [state], lambda g: len(g["messages"]) >= 200, timeout=90.0))
        assert session.wait(120) == 0, session.text()[-3000:]
        text = session.text()
    finally:
        if session is not None:
            session.kill()
    assert "live (pid" in text and (out / "logs" / "live.log").is_file()
    payloads = [p for t, _, p in got["messages"] if t == state]
    assert len(payloads) >= 200, (len(payloads), (out / "logs" / "live.log").read_text()[-3000:])
    with open(out / "session.mcap", "rb") as f:
        recorded = [m.data for _, ch, m in make_reader(f).iter_messages(topics=[state])]
    # the shipped layout opens the recording: every topic it reads is a channel of session.mcap
    from test_sim_ros_foxglove_layout import layout_topics
    from gear_sim.ros.foxglove_layout import LAYOUT_FILE, MESH_TOPIC

    with open(out / "session.mcap", "rb") as f:
        channels = {ch.topic for ch in make_reader(f).get_summary().channels.values()}
    assert layout_topics(json.loads(LAYOUT_FILE.read_text())) - {MESH_TOPIC} <= channels, channels
    # the CDR bytes over the WebSocket are the bytes the recorder wrote, in the same order
    i0 = recorded.index(payloads[0])
    assert payloads == recorded[i0:i0 + len(payloads)]
