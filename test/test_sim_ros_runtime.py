"""gear_sim.ros.runtime: splitting a command line into our arguments and the ROS arguments (no ROS)."""
from __future__ import annotations


def test_split_ros_args():
    from gear_sim.ros.runtime import split_ros_args

    assert split_ros_args(["-o", "a.mcap"]) == (["-o", "a.mcap"], [])
    assert split_ros_args(["x", "--ros-args", "-r", "__ns:=/r", "--", "--quiet"]) == \
        (["x", "--quiet"], ["--ros-args", "-r", "__ns:=/r"])
    assert split_ros_args(["--ros-args", "-p", "a:=1"]) == ([], ["--ros-args", "-p", "a:=1"])
