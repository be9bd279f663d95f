"""gear_sim.storage.schemas, .interfaces and .typehash: message definitions as rosbag2 stores
them (the installed .msg files, dependencies, the .idl fallback, missing types) and RIHS01 type hashes."""
from __future__ import annotations

import pytest

from gear_sim.storage import schemas, typehash
from gear_sim.storage.interfaces import InterfaceNotFoundError, package_share_directory


SEP = "=" * 80


def _msg_file(type_name: str) -> str:
    pkg, ns, name = type_name.split("/")
    return (package_share_directory(pkg) / ns / f"{name}.msg").read_text()


# --------------------------------------------------------------------------- schemas
def test_float64multiarray_schema_is_rosbag2_concatenation_of_installed_files():
    s = schemas.build_schema("std_msgs/msg/Float64MultiArray")
    expected = (_msg_file("std_msgs/msg/Float64MultiArray")
                + "\n" + SEP + "\nMSG: std_msgs/MultiArrayLayout\n" + _msg_file("std_msgs/msg/MultiArrayLayout")
                + "\n" + SEP + "\nMSG: std_msgs/MultiArrayDimension\n" + _msg_file("std_msgs/msg/MultiArrayDimension"))
    assert s.encoding == "ros2msg"
    assert s.name == "std_msgs/msg/Float64MultiArray"
    assert s.text == expected


def test_clock_schema_names_dependency_as_written_in_the_file():
    s = schemas.build_schema("rosgraph_msgs/msg/Clock")
    head, dep = s.text.split("\n" + SEP + "\n")
    assert head == _msg_file("rosgraph_msgs/msg/Clock")
    assert dep == "MSG: builtin_interfaces/Time\n" + _msg_file("builtin_interfaces/msg/Time")


def test_float64_schema_has_no_dependency():
    s = schemas.build_schema("std_msgs/msg/Float64")
    assert s.text == _msg_file("std_msgs/msg/Float64")
    assert SEP not in s.text


def test_msg_dependencies_follow_rosbag2_rules():
    text = ("# Header comment with Type words\n"
            "float64 x  # a comment naming OtherType\n"
            "Inner[] list\n"
            "other_pkg/Thing[3] fixed\n"
            "  Inner again\n"
            "string<=5 bounded\n"
            "int32 CONSTANT=3\n")
    deps = schemas.msg_dependencies(text, "my_pkg")
    # bare names get the file's package; each once, sorted (a std::set); primitives,
    # bounded strings and words in comments are not dependencies
    assert deps == ["my_pkg/Inner", "other_pkg/Thing"]


@pytest.fixture
def fake_prefix(tmp_path, monkeypatch):
    """An install prefix with test interface packages, searched first."""
    def add(pkg: str, rel: str, text: str) -> None:
        p = tmp_path / "share" / pkg / rel
        p.parent.mkdir(parents=True, exist_ok=True)
        p.write_text(text)
    monkeypatch.setenv("AMENT_PREFIX_PATH", str(tmp_path))
    schemas.build_schema.cache_clear()
    yield add
    schemas.build_schema.cache_clear()


def test_dependency_chain_matches_rosbag2_unit_test(fake_prefix):
    # rosbag2_storage_mcap's test_message_definition_cache 'can_find_msg_deps'
    fake_prefix("rosbag2_storage_mcap_testdata", "msg/ComplexMsg.msg", "rosbag2_storage_mcap_testdata/BasicMsg b\n")
    fake_prefix("rosbag2_storage_mcap_testdata", "msg/BasicMsg.msg", "float32 c\n")
    s = schemas.build_schema("rosbag2_storage_mcap_testdata/ComplexMsg")
    assert s.text == (f"rosbag2_storage_mcap_testdata/BasicMsg b\n\n{SEP}\n"
                      "MSG: rosbag2_storage_mcap_testdata/BasicMsg\nfloat32 c\n")


def test_shared_dependency_written_once_depth_first(fake_prefix):
    fake_prefix("p", "msg/Root.msg", "Zed z\nAlpha a\n")
    fake_prefix("p", "msg/Alpha.msg", "Leaf l\n")
    fake_prefix("p", "msg/Zed.msg", "Leaf l\nint8 k\n")
    fake_prefix("p", "msg/Leaf.msg", "uint8 v\n")
    s = schemas.build_schema("p/msg/Root")
    # sorted deps of Root: p/Alpha, p/Zed; Alpha pulls p/Leaf first; Zed finds Leaf already seen
    assert s.text == (f"Zed z\nAlpha a\n\n{SEP}\nMSG: p/Alpha\nLeaf l\n\n{SEP}\nMSG: p/Leaf\nuint8 v\n"
                      f"\n{SEP}\nMSG: p/Zed\nLeaf l\nint8 k\n")


def test_idl_fallback_matches_rosbag2_unit_test(fake_prefix):
    # rosbag2's 'can_find_idl_deps': no .msg files, only .idl
    complex_idl = ('#include "rosbag2_storage_mcap_testdata/msg/BasicIdl.idl"\n\n'
                   "module rosbag2_storage_mcap_testdata {\n  module msg {\n    struct ComplexIdl {\n"
                   "      rosbag2_storage_mcap_testdata::msg::BasicIdl a;\n    };\n  };\n};\n")
    basic_idl = ("module rosbag2_storage_mcap_testdata {\n  module msg {\n    struct BasicIdl {\n"
                 "        float x;\n    };\n  };\n};\n")
    fake_prefix("rosbag2_storage_mcap_testdata", "msg/ComplexIdl.idl", complex_idl)
    fake_prefix("rosbag2_storage_mcap_testdata", "msg/BasicIdl.idl", basic_idl)
    s = schemas.build_schema("rosbag2_storage_mcap_testdata/msg/ComplexIdl")
    assert s.encoding == "ros2idl"
    assert s.text == (f"{SEP}\nIDL: rosbag2_storage_mcap_testdata/msg/ComplexIdl\n{complex_idl}"
                      f"\n{SEP}\nIDL: rosbag2_storage_mcap_testdata/msg/BasicIdl\n{basic_idl}")


def test_missing_type_is_a_clear_error(fake_prefix):
    with pytest.raises(InterfaceNotFoundError, match="not_a_pkg"):
        schemas.build_schema("not_a_pkg/msg/Nothing")
    with pytest.raises(InterfaceNotFoundError, match="form"):
        schemas.build_schema("no slashes")


# --------------------------------------------------------------------------- type hashes
def test_type_hashes_are_rihs01_and_distinct():
    names = ["std_msgs/msg/Float64", "std_msgs/msg/Float64MultiArray", "rosgraph_msgs/msg/Clock"]
    hashes = [typehash.type_hash(n) for n in names]
    assert all(typehash.RIHS01_PATTERN.match(h) for h in hashes)
    assert len(set(hashes)) == 3
    assert typehash.type_hash("std_msgs/Float64") == hashes[0]
    assert typehash.type_hash_or_empty("not_a_pkg/msg/X") == ""
