"""ROS 2 launch file: the gear loop (plant, controller, recorder) for people with a ROS 2 install.

    ros2 launch gear_sim gear_loop.launch.py scenario:=band4 lockstep:=false control_on:=150.0 \
        output:=session.mcap [namespace:=robot1] [publish_clock:=false]

Starts ``ros2 run gear_sim record``, ``ros2 run gear_adrc controller`` and
``ros2 run gear_sim plant``, all in ``namespace`` (default: the root), the
nodes with the parameters of ``share/gear_sim/msg_configs/<scenario>.yaml``
(its sections ``/**/plant:`` and ``/**/controller:`` match the nodes in any
namespace) and on top of them what ``gear-session`` sets: the start-up gates
(sample 0 waits until the recorder has subscribed to every loop topic) and,
with ``lockstep:=true``, the flow control that keeps every sample in the
recording.  Both take them from one function,
``gear_loop.session.wiring.loop_wiring``, run here with the Python of the
package's install prefix (``python -m gear_loop.session.wiring``).

The output's folder is made if it does not exist.  A node that exits ends
the launch: with status 0 if it finished cleanly, else ``ros2 launch`` exits
non-zero, naming the node.  Ctrl-C stops every process; the recorder finishes
the MCAP file.  Without a ROS install use ``gear-session`` instead (the same
three processes, plus progress and the report).
"""
import json
import subprocess
import sys
from pathlib import Path

from launch import LaunchDescription
from launch.actions import DeclareLaunchArgument, OpaqueFunction, RegisterEventHandler, Shutdown
from launch.event_handlers import OnProcessExit
from launch_ros.actions import Node
from launch_ros.substitutions import FindPackageShare

#: the shipped parameter files (share/gear_sim/msg_configs/<name>.yaml): a closed set
SCENARIOS = ["paper_default", "band1", "band2", "band3", "band4", "band5"]
BOOLEAN = ["true", "false"]


class NodeFailed(RuntimeError):
    """A node of the loop exited with a non-zero status: launch then stops the others and exits non-zero."""


def _python(share: Path) -> str:
    """The interpreter of the install prefix (``<prefix>/share/gear_sim`` -> ``<prefix>/bin/python3``)."""
    py = share.parents[1] / "bin" / "python3"
    return str(py) if py.is_file() else sys.executable


def _wiring(share: Path, params_file: Path, output: str, lockstep: str, control_on: str,
            publish_clock: str, state_every: str) -> dict:
    cmd = [_python(share), "-m", "gear_loop.session.wiring", "--params-file", str(params_file),
           "--output", output, "--lockstep", lockstep, "--control-on", control_on, "--publish-clock", publish_clock,
           "--state-publish-every", state_every]
    r = subprocess.run(cmd, capture_output=True, text=True, timeout=120)
    if r.returncode != 0:
        last = (r.stderr.strip().splitlines() or [""])[-1]
        raise RuntimeError(f"{' '.join(cmd)} failed (exit status {r.returncode}): {last}")
    return json.loads(r.stdout)


def _on_exit(event, context):
    """A node ended: the loop cannot go on without it."""
    if context.is_shutdown:
        return None
    if event.returncode != 0:
        raise NodeFailed(f"{event.action.name} exited with status {event.returncode}: stopping the loop")
    return [Shutdown(reason=f"{event.action.name} finished")]


def _loop(context):
    cfg = context.launch_configurations
    share = Path(FindPackageShare("gear_sim").perform(context))
    params_file = share / "msg_configs" / f"{cfg['scenario']}.yaml"
    output = cfg["output"]
    Path(output).parent.mkdir(parents=True, exist_ok=True)
    wiring = _wiring(share, params_file, output, cfg["lockstep"], cfg["control_on"], cfg["publish_clock"],
                     cfg["state_publish_every"])
    namespace = cfg["namespace"]
    nodes = [
        Node(package="gear_sim", executable="record", name="gear_record", namespace=namespace, output="screen",
             arguments=wiring["recorder"]),
        Node(package="gear_adrc", executable="controller", name="controller", namespace=namespace,
             output="screen", parameters=[str(params_file), wiring["controller"]]),
        Node(package="gear_sim", executable="plant", name="plant", namespace=namespace, output="screen",
             parameters=[str(params_file), wiring["plant"]]),
    ]
    return nodes + [RegisterEventHandler(OnProcessExit(target_action=n, on_exit=_on_exit)) for n in nodes]


def generate_launch_description() -> LaunchDescription:
    return LaunchDescription([
        DeclareLaunchArgument("scenario", default_value="band4", choices=SCENARIOS,
                              description="parameter file msg_configs/<scenario>.yaml"),
        DeclareLaunchArgument("lockstep", default_value="false", choices=BOOLEAN,
                              description="true: the plant waits for each control (deterministic, every "
                                          "sample recorded); false: real time at the file's rate_hz"),
        DeclareLaunchArgument("control_on", default_value="0.0",
                              description="simulation time the control switches on (controller enable_time), "
                                          "or never"),
        DeclareLaunchArgument("output", default_value="gear_session.mcap",
                              description="MCAP file the recorder writes (its folder is made if needed)"),
        DeclareLaunchArgument("namespace", default_value="",
                              description="namespace of the three nodes and the loop's topics (default: the root)"),
        DeclareLaunchArgument("publish_clock", default_value="true", choices=BOOLEAN,
                              description="the plant publishes the simulation time on /clock (one loop per "
                                          "domain should: /clock is absolute)"),
        DeclareLaunchArgument("state_publish_every", default_value="1",
                              description="both nodes publish their state rows (gear/plant_state, "
                                          "gear/observer_state) for every N-th sample only (1: every sample)"),
        OpaqueFunction(function=_loop),
    ])
