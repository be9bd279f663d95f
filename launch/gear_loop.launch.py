"""ROS 2 launch file: the gear loop (plant, controller, recorder) for people with a ROS 2 install.

    ros2 launch gear_sim gear_loop.launch.py scenario:=band4 lockstep:=false control_on:=150.0 \
        output:=session.mcap [namespace:=robot1] [publish_clock:=false]

Starts ``ros2 run gear_sim plant``, ``ros2 run gear_adrc controller`` (both with
the parameters of ``share/gear_sim/msg_configs/<scenario>.yaml``, whose sections
``/**/plant:`` and ``/**/controller:`` match the nodes in any namespace) and
``ros2 run gear_sim record -o <output>``, all in ``namespace`` (default: the
root).  The plant starts its first sample once the controller and the recorder
have subscribed to its displacement (``wait_for_subscriptions`` 2) and the
recorder to the controller's topics (``wait_for_recorder``), so that the
recording starts with sample 0 on every topic.  Stop with Ctrl-C: every process stops,
the recorder finishes the MCAP file, ``ros2 launch`` exits with 0.  Without a
ROS install use ``gear-session`` instead (same three processes, plus progress,
a clean stop and the report).

Works with launch before and after PR #838 (Jazzy's launch, and the launch
3.7.1 wheels, have no nested lists in ``PathJoinSubstitution``): the parameter
file's path is a plain list of substitutions, which every launch concatenates.
"""
from launch import LaunchDescription
from launch.actions import DeclareLaunchArgument
from launch.substitutions import LaunchConfiguration
from launch_ros.actions import Node
from launch_ros.parameter_descriptions import ParameterValue
from launch_ros.substitutions import FindPackageShare

#: the shipped parameter files (share/gear_sim/msg_configs/<name>.yaml): a closed set
SCENARIOS = ["paper_default", "band1", "band2", "band3", "band4", "band5"]
BOOLEAN = ["true", "false"]


def generate_launch_description() -> LaunchDescription:
    scenario = LaunchConfiguration("scenario")
    namespace = LaunchConfiguration("namespace")
    # a list of substitutions is one path, concatenated (see the module docstring)
    params_file = [FindPackageShare("gear_sim"), "/msg_configs/", scenario, ".yaml"]
    lockstep = ParameterValue(LaunchConfiguration("lockstep"), value_type=bool)
    publish_clock = ParameterValue(LaunchConfiguration("publish_clock"), value_type=bool)
    enable_time = ParameterValue(LaunchConfiguration("control_on"), value_type=float)
    return LaunchDescription([
        DeclareLaunchArgument("scenario", default_value="band4", choices=SCENARIOS,
                              description="parameter file msg_configs/<scenario>.yaml"),
        DeclareLaunchArgument("lockstep", default_value="false", choices=BOOLEAN,
                              description="true: the plant waits for each control (deterministic); "
                                          "false: real time at the file's rate_hz"),
        DeclareLaunchArgument("control_on", default_value="0.0",
                              description="simulation time the control switches on (controller enable_time)"),
        DeclareLaunchArgument("output", default_value="gear_session.mcap",
                              description="MCAP file the recorder writes"),
        DeclareLaunchArgument("namespace", default_value="",
                              description="namespace of the three nodes and the loop's topics (default: the root)"),
        DeclareLaunchArgument("publish_clock", default_value="true", choices=BOOLEAN,
                              description="the plant publishes the simulation time on /clock (one loop per "
                                          "domain should: /clock is absolute)"),
        Node(package="gear_sim", executable="record", name="gear_record", namespace=namespace, output="screen",
             arguments=["-o", LaunchConfiguration("output")]),
        Node(package="gear_adrc", executable="controller", name="controller", namespace=namespace, output="screen",
             parameters=[params_file, {"enable_time": enable_time}]),
        Node(package="gear_sim", executable="plant", name="plant", namespace=namespace, output="screen",
             parameters=[params_file, {"lockstep": lockstep, "publish_clock": publish_clock,
                                       "wait_for_controller": True, "wait_for_subscriptions": 2,
                                       "wait_for_recorder": True}]),
    ])
