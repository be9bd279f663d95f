"""gear_sim.ros.runtime: splitting a command line into our arguments and the ROS arguments (no ROS)."""
from __future__ import annotations


def test_split_ros_args():
    from gear_sim.ros.runtime import split_ros_args

    assert split_ros_args(["-o", "a.mcap"]) == (["-o", "a.mcap"], [])
    assert split_ros_args(["x", "--ros-args", "-r", "__ns:=/r", "--", "--quiet"]) == \
        (["x", "--quiet"], ["--ros-args", "-r", "__ns:=/r"])
    assert split_ros_args(["--ros-args", "-p", "a:=1"]) == ([], ["--ros-args", "-p", "a:=1"])


def test_params_file_problem_names_the_file_and_what_is_wrong(tmp_path):
    from gear_sim.ros.runtime import params_file_problem

    good = tmp_path / "good.yaml"
    good.write_text("plant:\n  ros__parameters: {omega: 1.2}\n")
    (tmp_path / "dir.yaml").mkdir()
    bad = tmp_path / "bad.yaml"
    bad.write_text("a: [1,\n")
    assert params_file_problem(["prog", "--ros-args", "--params-file", str(good)]) is None
    assert params_file_problem(["prog", "--params-file", "missing.yaml"]) is None  # not a ROS argument
    assert params_file_problem(["p", "--ros-args", "--params-file", "nope.yaml"]) == "--params-file nope.yaml: no such file"
    assert params_file_problem(["p", "--ros-args", "--params-file", str(tmp_path / "dir.yaml")]).endswith("not a file")
    assert "not valid YAML" in params_file_problem(["p", "--ros-args", "--params-file", str(good), "--",
                                                    "--ros-args", "--params-file", str(bad)])
    assert params_file_problem(["p", "--ros-args", "--params-file"]) == "--params-file: expected a file name after it"
