"""Preallocated Fast DDS sample pools for a process's readers of named topics (the recorder's).

rmw_fastrtps gives every reader a pool of samples that starts small and grows
(``PREALLOCATED_WITH_REALLOC``) to the most samples its history has held at
once, and keeps that memory for reuse.  A recorder that the host stalls for
0.4 s at 1 kHz so grows by 1-2 MB at its first stall (heaptrack: Fast DDS's
``CacheChangePool`` and payload pools, docs/recording.md "Memory").  A reader
whose pool holds its queue depth from the start does not grow that way.

rmw_fastrtps looks up a Fast DDS ``data_reader`` profile named after the
fully qualified topic name when it creates a subscription, and applies the
ROS QoS (history, depth, reliability, ...) on top of it; the profile's
``resourceLimitsQos/allocated_samples`` survives.  Fast DDS reads its XML
profiles once per process, from the file named by
``FASTDDS_DEFAULT_PROFILES_FILE`` (Fast DDS 3, Kilted) or
``FASTRTPS_DEFAULT_PROFILES_FILE`` (Fast DDS 2, Jazzy), when the first
participant is made.  So :func:`install` must run before the process's first
node, and the topic names must be known then: :func:`expected_topic_names`
resolves them from the ROS arguments (namespace and remapping rules) as rcl
will.

A user's own profiles file stays in force: for each variable set, the file
written is the user's file (if the variable names one) with one
``data_reader`` profile per topic added.  A profile the user gave a topic is
kept as it is; the user's default ``data_reader`` profile is the base of the
added ones, so its settings still apply to those topics.  ``allocated_samples``
is the only setting added (and ``max_samples``, raised to it if lower).
"""
from __future__ import annotations

import contextlib
import copy
import os
import tempfile
import xml.etree.ElementTree as ET
from dataclasses import dataclass, field
from typing import Iterable, Mapping, MutableMapping, Optional, Sequence

#: the variables through which Fast DDS 3 and Fast DDS 2 find a profiles file
PROFILES_FILE_VARIABLES: tuple[str, ...] = ("FASTDDS_DEFAULT_PROFILES_FILE", "FASTRTPS_DEFAULT_PROFILES_FILE")
#: the library of each generation, and the variable it reads (Kilted's rmw_fastrtps still honours
#: FASTRTPS_DEFAULT_PROFILES_FILE, with a deprecation warning, so it is set only where needed)
_LIBRARY_VARIABLE: tuple[tuple[str, str], ...] = (("libfastdds.so", PROFILES_FILE_VARIABLES[0]),
                                                  ("libfastrtps.so", PROFILES_FILE_VARIABLES[1]))
#: the RMW implementations that read these profiles (RMW_IMPLEMENTATION unset means rmw_fastrtps_cpp)
FASTDDS_RMWS: tuple[str, ...] = ("rmw_fastrtps_cpp", "rmw_fastrtps_dynamic_cpp")
#: Fast DDS's default ``max_samples`` of a reader (ResourceLimitsQosPolicy)
FASTDDS_DEFAULT_MAX_SAMPLES = 5000
#: the root element of a profiles file written from scratch
_EPROSIMA_NS = "http://www.eprosima.com"


class ProfilesFileError(ValueError):
    """A user's Fast DDS profiles file that cannot be read or has no place for profiles."""


def _remap_rules(ros_args: Sequence[str], node_name: str) -> list[tuple[str, str]]:
    """The ``-r`` / ``--remap`` rules ``(from, to)`` of ``ros_args`` that apply to ``node_name``, in order."""
    rules = []
    items = list(ros_args)
    for i, item in enumerate(items[:-1]):
        if item not in ("-r", "--remap"):
            continue
        rule = items[i + 1]
        if ":=" not in rule:
            continue
        lhs, rhs = rule.split(":=", 1)
        if ":" in lhs:  # node:from:=to applies to that node only
            node, lhs = lhs.split(":", 1)
            if node != node_name:
                continue
        rules.append((lhs, rhs))
    return rules


def expected_topic_names(topics: Iterable[str], ros_args: Sequence[str], node_name: str) -> list[str]:
    """The fully qualified names rcl will give ``topics`` in a node ``node_name`` started with ``ros_args``.

    Follows rcl: ``__node`` / ``__ns`` rules set the node's name and namespace, names expand
    against them (rcl's own expansion, ``rclpy.expand_topic_name``), and the first topic rule
    whose expanded ``from`` equals the expanded name gives the result (``to``, expanded too).
    """
    from rclpy.expand_topic_name import expand_topic_name

    rules = _remap_rules(ros_args, node_name)
    namespace = "/"
    for lhs, rhs in rules:
        if lhs == "__ns":
            namespace = rhs
        elif lhs in ("__node", "__name"):
            node_name = rhs
    topic_rules = [(lhs, rhs) for lhs, rhs in rules if not lhs.startswith("__")]

    def expand(name: str) -> str:
        return expand_topic_name(name, node_name, namespace)

    names: list[str] = []
    for topic in topics:
        name = expand(topic)
        for lhs, rhs in topic_rules:
            try:
                if expand(lhs) == name:
                    name = expand(rhs)
                    break
            except Exception:  # a rule that is not a valid name never matches
                continue
        if name not in names:
            names.append(name)
    return names


def profiles_file_variables(environ: Mapping[str, str]) -> tuple[str, ...]:
    """The profiles-file variables to set: the one of the Fast DDS found on the library path
    (``LD_LIBRARY_PATH``, then each ``AMENT_PREFIX_PATH`` entry's ``lib``), both if none or both
    are found, and any the user has set."""
    dirs = [d for d in environ.get("LD_LIBRARY_PATH", "").split(os.pathsep) if d]
    dirs += [os.path.join(p, "lib") for p in environ.get("AMENT_PREFIX_PATH", "").split(os.pathsep) if p]
    found = []
    for library, var in _LIBRARY_VARIABLE:
        if any(os.path.exists(os.path.join(d, library)) for d in dirs):
            found.append(var)
    wanted = set(found if len(found) == 1 else PROFILES_FILE_VARIABLES)
    wanted |= {var for var in PROFILES_FILE_VARIABLES if environ.get(var)}
    return tuple(var for var in PROFILES_FILE_VARIABLES if var in wanted)


def _local(tag: str) -> str:
    return tag.rsplit("}", 1)[-1]


def _child(parent: ET.Element, name: str, ns: str) -> ET.Element:
    """The first child of ``parent`` called ``name``, made if there is none."""
    for el in parent:
        if _local(el.tag) == name:
            return el
    return ET.SubElement(parent, f"{{{ns}}}{name}" if ns else name)


def _set_pool(profile: ET.Element, samples: int, ns: str) -> None:
    limits = _child(_child(profile, "topic", ns), "resourceLimitsQos", ns)
    max_el = _child(limits, "max_samples", ns)
    try:
        current = int((max_el.text or "").strip())
    except ValueError:
        current = FASTDDS_DEFAULT_MAX_SAMPLES
    # 0 or less is unlimited in Fast DDS: kept as it is
    max_el.text = str(current if current <= 0 else max(current, samples))
    _child(limits, "allocated_samples", ns).text = str(samples)


def profiles_xml(topic_names: Sequence[str], samples: int, base_text: Optional[str] = None) -> str:
    """A Fast DDS profiles file: ``base_text`` (a user's file, or nothing) plus a ``data_reader``
    profile per topic whose pool is allocated for ``samples`` samples at the reader's creation.

    Raises :class:`ProfilesFileError` if ``base_text`` is not XML or holds no ``profiles`` element
    and no ``dds`` root to put one in.
    """
    if samples < 1:
        raise ValueError(f"samples must be >= 1, got {samples}")
    if base_text is None:
        root = ET.Element(f"{{{_EPROSIMA_NS}}}dds")
        ns = _EPROSIMA_NS
    else:
        try:
            root = ET.fromstring(base_text, parser=ET.XMLParser(target=ET.TreeBuilder(insert_comments=True)))
        except ET.ParseError as exc:
            raise ProfilesFileError(f"not a valid XML file: {exc}") from None
        ns = root.tag[1:].split("}", 1)[0] if root.tag.startswith("{") else ""
    if _local(root.tag) == "profiles":
        profiles = root
    elif _local(root.tag) == "dds":
        profiles = _child(root, "profiles", ns)
    else:
        raise ProfilesFileError(f"its root element is <{_local(root.tag)}>, not <dds> or <profiles>")
    readers = [el for el in profiles if _local(el.tag) == "data_reader"]
    taken = {el.get("profile_name") for el in readers}
    default = next((el for el in readers if (el.get("is_default_profile") or "").lower() == "true"), None)
    for name in topic_names:
        if name in taken:  # the user's own profile for this topic stays as it is
            continue
        if default is not None:
            profile = copy.deepcopy(default)
            profile.attrib.pop("is_default_profile", None)
            profile.tail = None
            profiles.append(profile)
        else:
            profile = ET.SubElement(profiles, f"{{{ns}}}data_reader" if ns else "data_reader")
        profile.set("profile_name", name)
        _set_pool(profile, samples, ns)
    ET.register_namespace("", ns)
    ET.indent(root)
    return '<?xml version="1.0" encoding="UTF-8" ?>\n' + ET.tostring(root, encoding="unicode") + "\n"


@dataclass
class InstalledPools:
    """What :func:`install` did: the topics given pools, the files written and how to undo it."""

    topic_names: tuple[str, ...]
    samples: int
    files: tuple[str, ...] = ()
    #: whether Fast DDS was pointed at the profiles (stays true after :meth:`restore`)
    installed: bool = False
    #: why nothing (or not everything) was done, one line each
    notes: list[str] = field(default_factory=list)
    _saved: dict[str, Optional[str]] = field(default_factory=dict, repr=False)
    _environ: Optional[MutableMapping[str, str]] = field(default=None, repr=False)

    def covers(self, topic_name: str) -> bool:
        """Whether the reader of ``topic_name`` (fully qualified) gets a preallocated pool."""
        return self.installed and topic_name in self.topic_names

    def restore(self) -> None:
        """Put the variables back as they were and delete the files (once the first node exists,
        Fast DDS has read them)."""
        if self._environ is not None:
            for var, value in self._saved.items():
                if value is None:
                    self._environ.pop(var, None)
                else:
                    self._environ[var] = value
            self._environ = None
        for path in self.files:
            with contextlib.suppress(OSError):
                os.unlink(path)
        self.files = ()


def install(topic_names: Sequence[str], samples: int, *,
            environ: Optional[MutableMapping[str, str]] = None) -> InstalledPools:
    """Point Fast DDS at profiles that preallocate ``samples`` samples for the readers of ``topic_names``.

    Call before the process's first node.  Sets the variables of :func:`profiles_file_variables`
    in ``environ`` (default ``os.environ``) to files written in the temporary folder, each the
    user's file of that variable plus the profiles (:func:`profiles_xml`).  Nothing is done for
    an RMW other than Fast DDS's; a variable whose file cannot be read keeps it, with a note.
    Call :meth:`InstalledPools.restore` once the node is made.
    """
    env = os.environ if environ is None else environ
    result = InstalledPools(tuple(topic_names), int(samples))
    rmw = env.get("RMW_IMPLEMENTATION", "") or FASTDDS_RMWS[0]
    if rmw not in FASTDDS_RMWS:
        result.notes.append(f"RMW_IMPLEMENTATION={rmw} does not read Fast DDS profiles")
        return result
    written: dict[Optional[str], str] = {}  # user's file (None: none) -> the file written for it
    files: list[str] = []
    saved: dict[str, Optional[str]] = {}
    try:
        for var in profiles_file_variables(env):
            user_file = env.get(var) or None
            if user_file not in written:
                try:
                    base = None
                    if user_file is not None:
                        with open(user_file, encoding="utf-8") as fh:
                            base = fh.read()
                    text = profiles_xml(result.topic_names, result.samples, base)
                except (OSError, UnicodeDecodeError, ProfilesFileError) as exc:
                    result.notes.append(f"{var}={user_file}: {exc}; that file stays in force without them")
                    continue
                fd, path = tempfile.mkstemp(prefix="gear_reader_pools_", suffix=".xml")
                with os.fdopen(fd, "w", encoding="utf-8") as fh:
                    fh.write(text)
                files.append(path)
                written[user_file] = path
            saved[var] = env.get(var)
            env[var] = written[user_file]
    except OSError as exc:  # the temporary folder cannot be written: go on without
        result.notes.append(f"cannot write a profiles file: {exc}")
    result.files = tuple(files)
    result.installed = bool(files)
    result._saved = saved
    result._environ = env
    if not files:
        result.restore()
    return result
