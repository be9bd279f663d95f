"""gear_sim.transport.reader_pools: the Fast DDS profiles that preallocate the recorder's reader pools.

The profiles files are checked as XML the way Fast DDS reads them (element names without
prefixes); that Fast DDS applies them is test_recording_ros.py's
test_reader_pools_hold_the_queue_depth_from_the_start.
"""
from __future__ import annotations

import os
import tempfile
import xml.etree.ElementTree as ET

import pytest

from gear_sim.transport import reader_pools as rp


def _local(tag: str) -> str:
    return tag.rsplit("}", 1)[-1]


def readers(text: str) -> dict[str, ET.Element]:
    root = ET.fromstring(text)
    profiles = root if _local(root.tag) == "profiles" else next(e for e in root if _local(e.tag) == "profiles")
    return {e.get("profile_name"): e for e in profiles if _local(e.tag) == "data_reader"}


def value(el: ET.Element, *path: str):
    for name in path:
        el = next((c for c in el if _local(c.tag) == name), None)
        if el is None:
            return None
    return el.text


USER_FILE = """<?xml version="1.0" encoding="UTF-8" ?>
<dds xmlns="http://www.eprosima.com/XMLSchemas/fastRTPS_Profiles">
  <profiles>
    <transport_descriptors>
      <transport_descriptor><transport_id>udp_only</transport_id><type>UDPv4</type></transport_descriptor>
    </transport_descriptors>
    <participant profile_name="mine" is_default_profile="true">
      <rtps><useBuiltinTransports>false</useBuiltinTransports>
        <userTransports><transport_id>udp_only</transport_id></userTransports></rtps>
    </participant>
    <data_reader profile_name="my_default" is_default_profile="true">
      <topic><resourceLimitsQos><max_samples>200</max_samples></resourceLimitsQos></topic>
      <times><heartbeat_response_delay><sec>0</sec><nanosec>1000</nanosec></heartbeat_response_delay></times>
    </data_reader>
    <data_reader profile_name="/gear/control"><times /></data_reader>
  </profiles>
</dds>
"""


def test_a_profile_per_topic_allocates_the_samples():
    text = rp.profiles_xml(["/gear/displacement", "/clock"], 1000)
    found = readers(text)
    assert set(found) == {"/gear/displacement", "/clock"}
    for el in found.values():
        assert value(el, "topic", "resourceLimitsQos", "allocated_samples") == "1000"
        assert value(el, "topic", "resourceLimitsQos", "max_samples") == "5000"  # Fast DDS's default, kept
        assert el.get("is_default_profile") is None  # a named profile: it must not become every reader's
    # a depth above Fast DDS's default max_samples raises that limit with it
    big = readers(rp.profiles_xml(["/a"], 20000))["/a"]
    assert value(big, "topic", "resourceLimitsQos", "max_samples") == "20000"
    with pytest.raises(ValueError, match="samples must be >= 1"):
        rp.profiles_xml(["/a"], 0)


def test_a_users_file_stays_in_force():
    text = rp.profiles_xml(["/gear/displacement", "/gear/control"], 1000, USER_FILE)
    assert "ns0:" not in text and 'xmlns="http://www.eprosima.com/XMLSchemas/fastRTPS_Profiles"' in text
    assert "udp_only" in text and 'profile_name="mine"' in text  # the transports and participant are kept
    found = readers(text)
    # the user's own profile for a topic is left as it was, with no pool added
    assert value(found["/gear/control"], "topic") is None
    # the added profile starts from the user's default reader profile: its settings still apply ...
    added = found["/gear/displacement"]
    assert value(added, "times", "heartbeat_response_delay", "nanosec") == "1000"
    assert added.get("is_default_profile") is None
    # ... and the pool is added, max_samples raised to hold it
    assert value(added, "topic", "resourceLimitsQos", "allocated_samples") == "1000"
    assert value(added, "topic", "resourceLimitsQos", "max_samples") == "1000"
    # the default profile itself is not changed
    assert value(found["my_default"], "topic", "resourceLimitsQos", "max_samples") == "200"
    assert value(found["my_default"], "topic", "resourceLimitsQos", "allocated_samples") is None


def test_a_standalone_profiles_root_and_bad_files():
    standalone = '<profiles><data_reader profile_name="x"/></profiles>'
    assert set(readers(rp.profiles_xml(["/a"], 10, standalone))) == {"x", "/a"}
    with pytest.raises(rp.ProfilesFileError, match="not a valid XML file"):
        rp.profiles_xml(["/a"], 10, "<dds><profiles>")
    with pytest.raises(rp.ProfilesFileError, match=r"root element is <types>"):
        rp.profiles_xml(["/a"], 10, "<types/>")


@pytest.mark.parametrize("ros_args, expected", [
    ([], ["/gear/displacement", "/clock", "/gear_record/private"]),
    (["--ros-args", "-r", "__ns:=/robot"], ["/robot/gear/displacement", "/clock", "/robot/gear_record/private"]),
    (["--ros-args", "--remap", "gear_record:__ns:=/robot", "-r", "other:__ns:=/elsewhere"],
     ["/robot/gear/displacement", "/clock", "/robot/gear_record/private"]),
    (["--ros-args", "-r", "__node:=rec", "-r", "gear/displacement:=/y", "-r", "other:/clock:=/nope"],
     ["/y", "/clock", "/rec/private"]),
    (["--ros-args", "-r", "__ns:=/gear", "-r", "/gear/gear/displacement:=displacement"],
     ["/gear/displacement", "/clock", "/gear/gear_record/private"]),
])
def test_topic_names_resolve_as_rcl_resolves_them(ros_args, expected):
    assert rp.expected_topic_names(["gear/displacement", "/clock", "~/private"], ros_args, "gear_record") == expected


@pytest.fixture
def profiles_in_tmp_path(tmp_path, monkeypatch):
    """install() writes its files (tempfile.mkstemp) into the test's tmp_path."""
    monkeypatch.setattr(tempfile, "tempdir", str(tmp_path))


def _fake_libs(tmp_path, *names):
    d = tmp_path / "lib"
    d.mkdir(exist_ok=True)
    for n in names:
        (d / n).write_bytes(b"")
    return str(d)


def test_the_variable_of_the_fast_dds_on_the_library_path(tmp_path):
    both = rp.PROFILES_FILE_VARIABLES
    assert rp.profiles_file_variables({}) == both
    (tmp_path / "k").mkdir()
    (tmp_path / "j").mkdir()
    kilted = {"LD_LIBRARY_PATH": _fake_libs(tmp_path / "k", "libfastdds.so")}
    assert rp.profiles_file_variables(kilted) == ("FASTDDS_DEFAULT_PROFILES_FILE",)
    _fake_libs(tmp_path / "j", "libfastrtps.so")
    jazzy = {"AMENT_PREFIX_PATH": str(tmp_path / "j")}  # an install prefix: its lib/ is searched
    assert rp.profiles_file_variables(jazzy) == ("FASTRTPS_DEFAULT_PROFILES_FILE",)
    assert rp.profiles_file_variables({"LD_LIBRARY_PATH": kilted["LD_LIBRARY_PATH"], **jazzy}) == both
    # a variable the user set is always merged, whichever Fast DDS is found
    assert rp.profiles_file_variables(dict(kilted, FASTRTPS_DEFAULT_PROFILES_FILE="/x.xml")) == both


def test_install_points_fast_dds_at_the_profiles_and_restores(tmp_path, profiles_in_tmp_path):
    user = tmp_path / "user.xml"
    user.write_text(USER_FILE)
    env = {"FASTDDS_DEFAULT_PROFILES_FILE": str(user)}
    pools = rp.install(["/gear/displacement"], 1000, environ=env)
    assert pools.installed and pools.notes == [] and pools.covers("/gear/displacement")
    assert not pools.covers("/gear/control")
    written = env["FASTDDS_DEFAULT_PROFILES_FILE"]
    assert written != str(user) and os.path.dirname(written) == str(tmp_path)
    text = open(written).read()
    assert "udp_only" in text and "/gear/displacement" in readers(text)
    assert env["FASTRTPS_DEFAULT_PROFILES_FILE"] != str(user)  # no library path: both variables are set
    pools.restore()
    assert env == {"FASTDDS_DEFAULT_PROFILES_FILE": str(user)}
    assert not os.path.exists(written) and user.read_text() == USER_FILE
    assert pools.covers("/gear/displacement")  # what was installed is still known after restore


def test_install_leaves_what_it_cannot_read_and_other_middlewares(tmp_path, profiles_in_tmp_path):
    bad = tmp_path / "bad.xml"
    bad.write_text("<dds><profiles>")
    env = {"FASTDDS_DEFAULT_PROFILES_FILE": str(bad), "LD_LIBRARY_PATH": _fake_libs(tmp_path, "libfastdds.so")}
    pools = rp.install(["/a"], 10, environ=env)
    assert not pools.installed and not pools.covers("/a")
    assert env["FASTDDS_DEFAULT_PROFILES_FILE"] == str(bad)
    assert len(pools.notes) == 1 and "bad.xml" in pools.notes[0] and "not a valid XML file" in pools.notes[0]
    env = {"FASTDDS_DEFAULT_PROFILES_FILE": str(tmp_path / "missing.xml")}
    pools = rp.install(["/a"], 10, environ=env)
    assert env["FASTDDS_DEFAULT_PROFILES_FILE"] == str(tmp_path / "missing.xml")
    assert any("missing.xml" in n for n in pools.notes)
    assert pools.installed  # FASTRTPS_DEFAULT_PROFILES_FILE, unset, got the profiles
    pools.restore()
    env = {"RMW_IMPLEMENTATION": "rmw_cyclonedds_cpp"}
    pools = rp.install(["/a"], 10, environ=env)
    assert not pools.installed and env == {"RMW_IMPLEMENTATION": "rmw_cyclonedds_cpp"}
    assert pools.notes == ["RMW_IMPLEMENTATION=rmw_cyclonedds_cpp does not read Fast DDS profiles"]
    assert [p.name for p in tmp_path.iterdir() if p.name.startswith("gear_reader_pools_")] == []


RESOLVE_IN_RCL = """
import json, sys
import rclpy
from rclpy.node import Node
out = []
for ros_args in json.loads(sys.argv[1]):
    context = rclpy.Context()
    rclpy.init(args=["x", *ros_args], context=context)
    node = Node("gear_record", context=context)
    out.append([node.resolve_topic_name(t) for t in json.loads(sys.argv[2])])
    node.destroy_node()
    rclpy.try_shutdown(context=context)
print(json.dumps(out))
"""


@pytest.mark.ros
def test_topic_names_match_a_real_nodes(ros_env):
    """rcl itself (a node made with each set of ROS arguments) resolves the names as expected_topic_names."""
    import json
    import sys

    from ros_peers import run_or_dump

    cases = [[], ["--ros-args", "-r", "__ns:=/robot", "-r", "gear/control:=/ctl"],
             ["--ros-args", "-r", "gear_record:__ns:=/a/b", "-r", "other:gear/control:=/no", "-r", "~/p:=q"],
             ["--ros-args", "-r", "__node:=rec", "-r", "__ns:=/gear", "-r", "disp:=displacement"]]
    topics = ["gear/displacement", "gear/control", "/clock", "~/p", "disp"]
    p = run_or_dump([sys.executable, "-c", RESOLVE_IN_RCL, json.dumps(cases), json.dumps(topics)],
                    env=ros_env, timeout=60)
    assert p.returncode == 0, p.stderr
    by_rcl = json.loads(p.stdout.strip().splitlines()[-1])
    for ros_args, names in zip(cases, by_rcl):
        assert rp.expected_topic_names(topics, ros_args, "gear_record") == names, ros_args
