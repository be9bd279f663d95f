"""ROS 2 launch file: the gear loop (plant, controller, recorder) for people with a ROS 2 install.

    ros2 launch gear_sim gear_loop.launch.py scenario:=band4 lockstep:=false control_on:=150.0 \
        output:=session.mcap

Starts ``ros2 run gear_sim plant``, ``ros2 run gear_adrc controller`` (both with
the parameters of ``share/gear_sim/msg_configs/<scenario>.yaml``, whose sections
``plant:`` and ``controller:`` are the nodes' names) and
``ros2 run gear_sim record -o <output>``.  Stop with Ctrl-C: the recorder
finishes the MCAP file.  Without a ROS install use ``gear-session`` instead
(same three processes, plus progress, a clean stop and the report).
"""
from launch import LaunchDescription
from launch.actions import DeclareLaunchArgument
from launch.substitutions import LaunchConfiguration, PathJoinSubstitution
from launch_ros.actions import Node
from launch_ros.parameter_descriptions import ParameterValue
from launch_ros.substitutions import FindPackageShare


def generate_launch_description() -> LaunchDescription:
    scenario = LaunchConfiguration("scenario")
    params_file = PathJoinSubstitution([FindPackageShare("gear_sim"), "msg_configs", [scenario, ".yaml"]])
    lockstep = ParameterValue(LaunchConfiguration("lockstep"), value_type=bool)
    enable_time = ParameterValue(LaunchConfiguration("control_on"), value_type=float)
    return LaunchDescription([
        DeclareLaunchArgument("scenario", default_value="band4",
                              description="parameter file msg_configs/<scenario>.yaml (band1 .. band5)"),
        DeclareLaunchArgument("lockstep", default_value="false",
                              description="true: the plant waits for each control (deterministic); "
                                          "false: real time at the file's rate_hz"),
        DeclareLaunchArgument("control_on", default_value="0.0",
                              description="simulation time the control switches on (controller enable_time)"),
        DeclareLaunchArgument("output", default_value="gear_session.mcap",
                              description="MCAP file the recorder writes"),
        Node(package="gear_sim", executable="record", name="gear_record", output="screen",
             arguments=["-o", LaunchConfiguration("output")]),
        Node(package="gear_adrc", executable="controller", name="controller", output="screen",
             parameters=[params_file, {"enable_time": enable_time}]),
        Node(package="gear_sim", executable="plant", name="plant", output="screen",
             parameters=[params_file, {"lockstep": lockstep}]),
    ])
