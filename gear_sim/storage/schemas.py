"""MCAP schema text for ROS 2 message types, built exactly as rosbag2 builds it.

rosbag2 (``rosbag2_cpp::LocalMessageDefinitionSource::get_full_text``, used by
``rosbag2_storage_mcap``) concatenates the installed ``.msg`` file of the
type with the file of every dependency, depth first, each dependency once:

    <text of pkg/msg/Type.msg>
    \\n================================================================================\\n
    MSG: dep_pkg/DepType\\n
    <text of dep_pkg/msg/DepType.msg>
    ...

Dependencies of one file are visited in sorted order (a ``std::set``), named
as they are written in the file (a bare ``Type`` becomes ``pkg/Type`` in the
package of the file that uses it).  Files are taken byte for byte, comments
included.  If some ``.msg`` file is missing, the whole text is rebuilt from
the ``.idl`` files with ``IDL:`` delimiters and schema encoding ``ros2idl``.

Hand-written because no package on the index builds it: rosbag2's own code is
C++ (``rosbag2_py`` is not a PyPI wheel), mcap-ros2-support takes the schema text
as given, and rosbags' ``generate_msgdef`` writes its type store's definitions, not
the installed files byte for byte.
"""
from __future__ import annotations

import re
from dataclasses import dataclass
from functools import lru_cache

from gear_sim.storage.interfaces import InterfaceNotFoundError, interface_file, split_type_name

#: rosbag2's delimiter line: 80 '=' characters
DELIMITER_LINE = "=" * 80

# The regular expressions of rosbag2's local_message_definition_source.cpp
# (ECMAScript there, no multiline flag: '^' only matches at the start of the text).
_MSG_FIELD_TYPE = re.compile(r"(?:^|\n)\s*([a-zA-Z0-9_/]+)(?:\[[^\]]*\])?\s+")
_IDL_INCLUDE = re.compile(r"""(?:^|\n)#include\s+(?:"|<)([a-zA-Z0-9_/]+)\.idl(?:"|>)""")

PRIMITIVE_TYPES = frozenset({
    "bool", "byte", "char", "float32", "float64", "int8", "uint8",
    "int16", "uint16", "int32", "uint32", "int64", "uint64", "string",
})


@dataclass(frozen=True)
class SchemaText:
    """A schema as written to an MCAP Schema record.

    Attributes
    ----------
    name : str
        The type name as given, e.g. ``std_msgs/msg/Float64``.
    encoding : str
        ``ros2msg`` or ``ros2idl``.
    text : str
        The full definition text (UTF-8 when written).
    """

    name: str
    encoding: str
    text: str

    @property
    def data(self) -> bytes:
        return self.text.encode("utf-8")


def msg_dependencies(text: str, package: str) -> list[str]:
    """Type names a ``.msg`` text depends on, sorted as rosbag2's ``std::set`` orders them."""
    deps: set[str] = set()
    for m in _MSG_FIELD_TYPE.finditer(text):
        t = m.group(1)
        if t in PRIMITIVE_TYPES:
            continue
        deps.add(t if "/" in t else f"{package}/{t}")
    return sorted(deps)


def idl_dependencies(text: str) -> list[str]:
    """Type names an ``.idl`` text includes, sorted."""
    return sorted({m.group(1) for m in _IDL_INCLUDE.finditer(text)})


def _read_definition(type_name: str, fmt: str) -> str:
    path = interface_file(type_name, fmt)
    # rosbag2 reads the file as bytes; keep them (newline style included)
    return path.read_bytes().decode("utf-8")


def _full_text(root: str, fmt: str, max_depth: int = 50) -> str:
    seen: set[str] = set()
    cache: dict[str, str] = {}

    def load(type_name: str) -> str:
        if type_name not in cache:
            cache[type_name] = _read_definition(type_name, fmt)
        return cache[type_name]

    def append(type_name: str, depth: int) -> str:
        if depth <= 0:
            raise RecursionError(f"reached the maximum depth resolving the definition of {root}")
        text = load(type_name)
        if fmt == "msg":
            deps = msg_dependencies(text, split_type_name(type_name)[0])
        else:
            deps = idl_dependencies(text)
        out = [text]
        for dep in deps:
            if dep not in seen:
                seen.add(dep)
                out.append("\n" + delimiter(dep, fmt) + append(dep, depth - 1))
        return "".join(out)

    result = append(root, max_depth)
    if fmt == "idl":
        result = delimiter(root, fmt) + result
    return result


def delimiter(type_name: str, fmt: str = "msg") -> str:
    """The separator rosbag2 writes before a dependency: 80 '=' then ``MSG: name`` (or ``IDL:``)."""
    return f"{DELIMITER_LINE}\n{'MSG' if fmt == 'msg' else 'IDL'}: {type_name}\n"


@lru_cache(maxsize=None)
def build_schema(type_name: str) -> SchemaText:
    """The rosbag2 schema of a ROS 2 message type from the installed interface files.

    Parameters
    ----------
    type_name : str
        ``pkg/msg/Type`` (as reported by the ROS graph).

    Returns
    -------
    SchemaText
        Encoding ``ros2msg`` (or ``ros2idl`` when a ``.msg`` file is missing).

    Raises
    ------
    InterfaceNotFoundError
        If the type name is malformed or neither ``.msg`` nor ``.idl`` files are installed.
    """
    split_type_name(type_name)  # raises for a malformed name
    try:
        return SchemaText(type_name, "ros2msg", _full_text(type_name, "msg"))
    except InterfaceNotFoundError as msg_error:
        try:
            return SchemaText(type_name, "ros2idl", _full_text(type_name, "idl"))
        except InterfaceNotFoundError:
            raise msg_error from None
