"""A recorded loop session (MCAP) read into arrays, one :class:`TopicData` per loop topic.

Plain functions, no ROS node: the CDR messages are decoded without ROS, vectorised
(:func:`gear_sim.storage.reader.read_columns`).  Topic names,
message types and array labels come from :mod:`gear_sim.contract`.  Times are
ns since the Unix epoch (MCAP log and publish times).
"""
from __future__ import annotations

import os
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Mapping, Optional

import numpy as np

from gear_loop.errors import ReportError
from gear_loop.scenario import find_scenario, read_scenario_file
from gear_sim import contract as C
from gear_sim.storage.reader import BagReadError, TopicColumns, read_columns, read_summary


#: all messages of one topic, in log-time order, as arrays (``values`` rows shorter than the longest
#: are NaN-padded; ``labels`` the column names, ``column(label)`` one column)
TopicData = TopicColumns


@dataclass
class RecordedSession:
    """One recording: its summary, the arrays of every topic and the scenario it was run with."""

    path: Path
    summary: Any
    topics: dict[str, TopicData]
    scenario: dict[str, Any]
    scenario_source: Optional[str]
    namespace: str = ""

    def topic_name(self, role: str) -> str:
        """The full topic name of a loop role (key of :data:`gear_sim.contract.BY_ROLE`)."""
        return C.BY_ROLE[role].resolve(self.namespace)

    def get(self, role: str) -> Optional[TopicData]:
        """The data of a loop role, None if the topic was not recorded (or holds no message)."""
        d = self.topics.get(self.topic_name(role))
        return d if d is not None and len(d) else None

    def require(self, role: str) -> TopicData:
        d = self.get(role)
        if d is None:
            raise ReportError(f"{self.path}: no messages on {self.topic_name(role)} (recorded topics: "
                              f"{', '.join(sorted(self.topics)) or 'none'})")
        return d

    def columns(self, role: str, *labels: str) -> list[np.ndarray]:
        """The columns ``labels`` of a loop role's data (ReportError when the role or a column is missing)."""
        d = self.require(role)
        try:
            return [d.column(c) for c in labels]
        except KeyError as exc:
            raise ReportError(str(exc)) from None


_LOOP_TYPES = (C.FLOAT64, C.FLOAT64_ARRAY, C.CLOCK)


def load_session(path: str | os.PathLike, *, namespace: str = "", scenario: Optional[Mapping[str, Any]] = None,
                 scenario_path: Optional[str | os.PathLike] = None) -> RecordedSession:
    """Read every loop topic of a finished recording into :class:`TopicData` arrays.

    Parameters
    ----------
    path : the ``.mcap`` file (a ``.part`` left by a killed recorder must first go
        through ``gear-sim recover``).
    namespace : the namespace the loop ran in (``""``: the default ``/gear/...`` names).
    scenario : the scenario mapping, if known; else looked up with :func:`find_scenario`.
    scenario_path : a scenario YAML to use instead of the lookup.

    Raises
    ------
    ReportError : the file is missing, unreadable or has no summary.
    """
    p = Path(path)
    try:
        summary = read_summary(p)
    except BagReadError as exc:
        raise ReportError(str(exc)) from None
    except Exception as exc:  # e.g. struct.error from a file that is not MCAP at all
        raise ReportError(f"{p}: not a readable MCAP file ({type(exc).__name__}: {exc})") from None
    wanted = [t for t, s in summary.topics.items() if s.type_name in _LOOP_TYPES]
    try:
        columns = read_columns(p, wanted)  # CDR decoded vectorised, per topic in log-time order
    except BagReadError as exc:
        raise ReportError(str(exc)) from None
    topics: dict[str, TopicData] = dict(columns)
    if scenario is not None:
        scn, source = dict(scenario), "given"
    elif scenario_path is not None:
        scn, source = read_scenario_file(scenario_path), str(scenario_path)
    else:
        scn, source = find_scenario(p)
    return RecordedSession(p, summary, topics, scn, source, namespace)
