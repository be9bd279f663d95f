"""Scenario files: the ROS parameter YAML a session runs, and the ``scenario.yaml`` record it leaves.

In: a scenario is a ROS parameter file (``<node>: {ros__parameters: {...}}``)
named like ``band4`` (found in ``msg_configs/`` of the source tree or of an
installed prefix, :func:`resolve_scenario`) or given as a path;
:func:`read_scenario` splits it into the plant's and the controller's
parameters.  Errors name ``--scenario`` (:class:`~gear_sim.cli.common.UsageError`).

Out and back: the session writes what it ran as a plain mapping
(``scenario.yaml`` beside the recording, :data:`SCENARIO_FILE`); reports and
evaluations find it again (:func:`find_scenario`) and take the plant's
parameters, the controller's configuration and the sample time from it.
Errors there are :class:`~gear_loop.errors.ReportError`.
"""
from __future__ import annotations

import os
import sys
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Mapping, Optional

from gear_adrc.config import PARAMETERS as CONTROLLER_PARAMETERS
from gear_adrc.config import ConfigError, ControllerConfig
from gear_loop import REPO_ROOT
from gear_loop.errors import ReportError
from gear_sim.cli.common import UsageError
from gear_sim.params import GEAR_PARAMETERS, GearParams, ParameterError

#: name of the scenario file the session command writes beside the MCAP file
SCENARIO_FILE = "scenario.yaml"
#: name of an MCAP metadata record / attachment holding the scenario, if the recorder wrote one
SCENARIO_RECORD = "gear_session"


def _load_mapping(path: Path, error: type[Exception], messages: Mapping[str, str]) -> dict[str, Any]:
    """A YAML file that must hold a mapping; ``error(messages[kind].format(path=, detail=))`` otherwise
    (kind: ``read``, ``yaml`` or ``type``)."""
    import yaml

    try:
        doc = yaml.safe_load(path.read_text())
    except OSError as exc:
        raise error(messages["read"].format(path=path, detail=exc.strerror)) from None
    except yaml.YAMLError as exc:
        raise error(messages["yaml"].format(path=path, detail=exc)) from None
    if not isinstance(doc, dict):
        raise error(messages["type"].format(path=path, detail=type(doc).__name__))
    return doc


# =========================================================================== scenarios to run
def scenario_dirs() -> list[Path]:
    """Folders searched for ``<name>.yaml``: the source tree's msg_configs/, then the installed
    ``share/gear_sim/msg_configs`` of every prefix in AMENT_PREFIX_PATH and of this Python."""
    out = [REPO_ROOT / "msg_configs"]
    prefixes = [p for p in os.environ.get("AMENT_PREFIX_PATH", "").split(os.pathsep) if p] + [sys.prefix]
    out += [Path(p) / "share" / "gear_sim" / "msg_configs" for p in prefixes]
    return list(dict.fromkeys(out))  # each once, in order


def resolve_scenario(text: str) -> Path:
    """A scenario name (``band4``) or a path to a YAML file -> the file; UsageError naming --scenario."""
    p = Path(text)
    if p.suffix in (".yaml", ".yml") or os.sep in text:
        if p.is_file():
            return p.resolve()
        raise UsageError(f"--scenario {text}: no such file")
    for d in scenario_dirs():
        cand = d / f"{text}.yaml"
        if cand.is_file():
            return cand.resolve()
    known = sorted({f.stem for d in scenario_dirs() if d.is_dir() for f in d.glob("*.yaml")})
    raise UsageError(f"--scenario {text}: unknown scenario; known: {', '.join(known) or '(none found)'} "
                     f"(searched {', '.join(str(d) for d in scenario_dirs())}), or give a path to a YAML file")


@dataclass
class ScenarioFile:
    """The parameters of a scenario YAML (a ROS parameter file), split by node.

    Attributes
    ----------
    path : the file.
    plant, controller : the ``ros__parameters`` of the plant's and the controller's section
        (a section for ``/**`` applies to both).
    """

    path: Path
    plant: dict[str, Any]
    controller: dict[str, Any]


_OPTION_MESSAGES = {
    "read": "--scenario {path}: {detail}",
    "yaml": "--scenario {path}: not valid YAML ({detail})",
    "type": "--scenario {path}: expected a ROS parameter file '<node>: {{ros__parameters: {{...}}}}'",
}


def read_scenario(path: Path) -> ScenarioFile:
    """Parse a scenario YAML; UsageError naming --scenario when it is not a ROS parameter file."""
    doc = _load_mapping(path, UsageError, _OPTION_MESSAGES)
    plant: dict[str, Any] = {}
    controller: dict[str, Any] = {}
    for key, sec in doc.items():
        if not (isinstance(sec, dict) and isinstance(sec.get("ros__parameters"), dict)):
            raise UsageError(f"--scenario {path}: section {key!r} has no 'ros__parameters' mapping")
        params = sec["ros__parameters"]
        key = str(key)
        if key.strip("/") in ("**", "*"):
            plant.update(params)
            controller.update(params)
            continue
        if "plant" in key.lower() or ("omega" in params and "beta1" not in params):
            plant.update(params)
        elif "controller" in key.lower() or "beta1" in params or "observer" in params:
            controller.update(params)
    return ScenarioFile(path, plant, controller)


# =========================================================================== the session's record
_RECORD_MESSAGES = {
    "read": "cannot read scenario {path}: {detail}",
    "yaml": "scenario {path} is not valid YAML: {detail}",
    "type": "scenario {path} must be a mapping, got {detail}",
}


def read_scenario_file(path: str | os.PathLike) -> dict[str, Any]:
    """A scenario YAML as a dict (ReportError naming the file when it is not a mapping)."""
    return _load_mapping(Path(path), ReportError, _RECORD_MESSAGES)


def find_scenario(mcap_path: str | os.PathLike) -> tuple[dict[str, Any], Optional[str]]:
    """The scenario a session was run with, and where it was found.

    Looked up in this order: an MCAP attachment named ``scenario.yaml`` or a
    metadata record named ``gear_session`` (key ``scenario_yaml``) in the file;
    ``<stem>.scenario.yaml`` beside the file; ``scenario.yaml`` in the same
    folder (what ``gear-sim session`` writes).  Returns ``({}, None)`` when
    there is none.
    """
    import yaml
    from mcap.reader import make_reader

    p = Path(mcap_path)
    try:
        with open(p, "rb") as f:
            reader = make_reader(f)
            for att in reader.iter_attachments():
                if att.name == SCENARIO_FILE:
                    doc = yaml.safe_load(att.data.decode("utf-8"))
                    if isinstance(doc, dict):
                        return doc, f"{p} (attachment {SCENARIO_FILE})"
            for md in reader.iter_metadata():
                if md.name == SCENARIO_RECORD and "scenario_yaml" in md.metadata:
                    doc = yaml.safe_load(md.metadata["scenario_yaml"])
                    if isinstance(doc, dict):
                        return doc, f"{p} (metadata {SCENARIO_RECORD})"
    except Exception:  # no summary / no such records: fall back to the files beside it
        pass
    for cand in (p.with_name(p.stem + ".scenario.yaml"), p.with_name(SCENARIO_FILE)):
        if cand.is_file():
            return read_scenario_file(cand), str(cand)
    return {}, None


_GEAR_KEYS = tuple(s.name for s in GEAR_PARAMETERS)
_CONTROLLER_KEYS = {s.name for s in CONTROLLER_PARAMETERS}


def scenario_plant_params(scenario: Mapping[str, Any], omega: Optional[float] = None) -> GearParams:
    """The plant's :class:`GearParams` from a scenario's ``plant`` section (``omega`` overrides).

    Raises ReportError when ω is neither in the scenario nor given.
    """
    plant = dict(scenario.get("plant") or {})
    values = {k: plant[k] for k in _GEAR_KEYS if k in plant}
    if omega is not None:
        values["omega"] = float(omega)
    if "omega" not in values:
        raise ReportError("the mesh frequency omega is not in the recording's scenario; give it with --omega")
    try:
        return GearParams(**{k: float(v) for k, v in values.items()})
    except (ParameterError, TypeError, ValueError) as exc:
        raise ReportError(f"scenario plant parameters: {exc}") from None


def scenario_controller_config(scenario: Mapping[str, Any]) -> ControllerConfig:
    """The recorded controller's :class:`ControllerConfig` from the scenario's ``controller`` section.

    Keys that are not controller parameters (node settings such as topic names)
    are ignored; a missing section gives the defaults (the paper's gains).
    """
    ctl = dict(scenario.get("controller") or {})
    values = {k: v for k, v in ctl.items() if k in _CONTROLLER_KEYS}
    try:
        return ControllerConfig.from_mapping(values)
    except ConfigError as exc:
        raise ReportError(f"scenario controller parameters: {exc}") from None


def scenario_h(scenario: Mapping[str, Any]) -> Optional[float]:
    """The sample time h of the scenario (plant's, else controller's), None if absent."""
    for sec in ("plant", "controller"):
        v = (scenario.get(sec) or {}).get("h")
        if v is not None:
            return float(v)
    return None
