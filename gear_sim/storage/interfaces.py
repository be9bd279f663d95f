"""Finding installed ROS 2 interface files (``share/<pkg>/<ns>/<Type>.<ext>``).

rosbag2 looks interface definitions up through the ament index
(``ament_index_cpp::get_package_share_directory``).  The same search is done
here without importing ROS: the prefixes in ``AMENT_PREFIX_PATH`` first (a
sourced workspace), then the running Python's own prefix (a virtual
environment holding the ROS 2 wheels, which do not set ``AMENT_PREFIX_PATH``).
``ament_index_python`` and ``rosidl_runtime_py.get_interface_path`` raise
``OSError`` there when ``AMENT_PREFIX_PATH`` is unset, hence this search.
"""
from __future__ import annotations

import os
import re
import sys
from pathlib import Path

#: ``pkg/Type`` or ``pkg/ns/Type`` with ROS name rules (as rosbag2's
#: LocalMessageDefinitionSource matches them)
_ROS_NAME = r"[a-zA-Z][a-zA-Z0-9_]*"
_NO_NAMESPACE = re.compile(rf"^({_ROS_NAME})/({_ROS_NAME})$")
_WITH_NAMESPACE = re.compile(rf"^({_ROS_NAME})/({_ROS_NAME})/({_ROS_NAME})$")


class InterfaceNotFoundError(LookupError):
    """An interface type name that is malformed or whose file is not installed."""


def split_type_name(type_name: str) -> tuple[str, str, str]:
    """Split ``pkg/msg/Type`` (or ``pkg/Type``, namespace ``msg``) into (package, namespace, type).

    Raises
    ------
    InterfaceNotFoundError
        If ``type_name`` is not of either form.
    """
    m = _NO_NAMESPACE.match(type_name)
    if m:
        return m.group(1), "msg", m.group(2)
    m = _WITH_NAMESPACE.match(type_name)
    if m:
        return m.group(1), m.group(2), m.group(3)
    raise InterfaceNotFoundError(
        f"type name {type_name!r} is not of the form 'package/msg/Type' or 'package/Type'")


def search_prefixes() -> list[Path]:
    """Install prefixes searched for ``share/<pkg>``, in order (duplicates removed)."""
    out: list[Path] = []
    for p in os.environ.get("AMENT_PREFIX_PATH", "").split(os.pathsep):
        if p:
            out.append(Path(p))
    out.append(Path(sys.prefix))
    if sys.base_prefix != sys.prefix:
        out.append(Path(sys.base_prefix))
    seen: set[Path] = set()
    unique = []
    for p in out:
        if p not in seen:
            seen.add(p)
            unique.append(p)
    return unique


def package_share_directory(package: str) -> Path:
    """The ``share/<package>`` folder of the first prefix that has one.

    Raises
    ------
    InterfaceNotFoundError
        If no prefix has it.
    """
    prefixes = search_prefixes()
    for prefix in prefixes:
        d = prefix / "share" / package
        if d.is_dir():
            return d
    raise InterfaceNotFoundError(
        f"package {package!r} not found under share/ of any prefix "
        f"({', '.join(str(p) for p in prefixes)})")


def interface_file(type_name: str, extension: str) -> Path:
    """Path of the installed ``<Type>.<extension>`` file (``msg``, ``idl`` or ``json``) of a type.

    Raises
    ------
    InterfaceNotFoundError
        If the package or the file is not installed.
    """
    package, namespace, name = split_type_name(type_name)
    path = package_share_directory(package) / namespace / f"{name}.{extension}"
    if not path.is_file():
        raise InterfaceNotFoundError(f"no {path.name} for {type_name!r} (looked for {path})")
    return path
