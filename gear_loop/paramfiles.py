"""The shipped parameter files (``msg_configs/*.yaml``) and the parameter tables of docs/ros.md, made from the specs.

Every value and every description comes from the ParamSpec tables
(:data:`gear_sim.nodes.params.PLANT_PARAMETERS`, which joins the gear pair's,
the sampled plant's and the node's own, and
:data:`gear_adrc.nodes.params.CONTROLLER_NODE_PARAMETERS`: every ControllerConfig
field, then the node's own settings); a scenario
only names the values it changes (a band's ``omega``).  ``scripts/gen_params.py``
writes the files and the tables; ``test/test_shipped_params.py`` checks that
the shipped ones equal what this module makes.
"""
from __future__ import annotations

import math
import textwrap
from dataclasses import dataclass, field
from typing import Any, Iterable, Mapping, Sequence

from gear_adrc.nodes.params import CONTROLLER_NODE_PARAMETERS, NODE_PARAMETERS
from gear_sim.nodes.params import PLANT_PARAMETERS
from gear_sim.spec import ParamSpec, range_text

#: the plant keys a parameter file lists (the mode, the pace, the model and the sampled plant)
PLANT_FILE_KEYS = ("lockstep", "rate_hz", "h", "substeps", "xi", "k1", "fe", "fav", "omega", "initial_u",
                   "initial_du", "noise_std", "noise_seed", "actuator_limit", "control_enable_time")
#: the controller keys a parameter file lists (the observer, its gains and model, the switch)
CONTROLLER_FILE_KEYS = ("observer", "h", "b0", "alpha1", "alpha2", "delta1", "delta2", "beta1", "beta2",
                        "beta3", "xi", "fav", "enabled", "enable_time")


@dataclass(frozen=True)
class Scenario:
    """One shipped parameter file: its name, one line saying what it is, and what it changes from the defaults."""

    name: str
    title: str
    plant: Mapping[str, Any] = field(default_factory=dict)
    controller: Mapping[str, Any] = field(default_factory=dict)


#: the shipped scenarios: the paper's parameters, and one representative omega per band (docs/dynamics.md)
SCENARIOS: tuple[Scenario, ...] = (
    Scenario("paper_default", "the paper's parameters at the default mesh frequency"),
    Scenario("band1", "band 1 (0.1 - 0.64): period-1, meshing with vibration", {"omega": 0.5}),
    Scenario("band2", "band 2 (0.64 - 1.0): period-1 with single-sided impact", {"omega": 0.8}),
    Scenario("band3", "band 3 (1.0 - 1.5): period doubling", {"omega": 1.4}),
    Scenario("band4", "band 4 (1.5 - 1.75): chaos", {"omega": 1.6}),
    Scenario("band5", "band 5 (1.75 - 2.0): anti period doubling back to period-1", {"omega": 2.0}),
)


def yaml_value(v: Any) -> str:
    """A value as ROS parameter YAML writes it (floats always with a point, ``.inf`` for infinity)."""
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, float):
        if math.isinf(v):
            return ".inf" if v > 0 else "-.inf"
        return repr(v)
    if isinstance(v, str):
        return f'"{v}"' if v == "" else v
    return str(v)


def _section(key: str, specs: Sequence[ParamSpec], names: Iterable[str], values: Mapping[str, Any]) -> list[str]:
    by_name = {s.name: s for s in specs}
    lines = [f"/**/{key}:", "  ros__parameters:"]
    for name in names:
        spec = by_name[name]
        allowed = range_text(spec)
        text = spec.description if allowed in spec.description else f"{spec.description}; allowed: {allowed}"
        for line in textwrap.wrap(text, 100):
            lines.append(f"    # {line}")
        lines.append(f"    {name}: {yaml_value(values.get(name, spec.default))}")
    return lines


def parameter_file(scenario: Scenario) -> str:
    """The text of ``msg_configs/<scenario.name>.yaml``."""
    changed = ", ".join(f"{k} = {v:g}" if isinstance(v, float) else f"{k} = {v}"
                        for k, v in {**scenario.plant, **scenario.controller}.items())
    f = f"msg_configs/{scenario.name}.yaml"
    head = [
        f"# {scenario.name}: {scenario.title}" + (f"; {changed}." if changed else "; every value the default."),
        "# Written by scripts/gen_params.py from the nodes' parameter tables (do not edit by hand).",
        "# A ROS 2 parameter file for both nodes (docs/ros.md):",
        f"#   gear-plant --ros-args --params-file {f}",
        f"#   gear-controller --ros-args --params-file {f}",
        "#   ros2 run gear_sim plant --ros-args --params-file "
        f"$(ros2 pkg prefix gear_sim)/share/gear_sim/{f}",
        "# Each node reads its own section, in any namespace (/**/plant: matches /robot1/plant too);",
        "# a key a node does not know makes it refuse to start.",
        "# Floating-point values need a decimal point (1.0, not 1): ROS parameters are strictly typed.",
    ]
    body = (_section("plant", PLANT_PARAMETERS, PLANT_FILE_KEYS, scenario.plant)
            + _section("controller", CONTROLLER_NODE_PARAMETERS, CONTROLLER_FILE_KEYS, scenario.controller))
    return "\n".join(head + body) + "\n"


def _md(text: str) -> str:
    return text.replace("|", "\\|")


def _default_text(v: Any) -> str:
    if isinstance(v, str):
        return f"`{v}`" if v else '""'
    if isinstance(v, float) and math.isinf(v):
        return "inf"
    return yaml_value(v)


def markdown_table(specs: Sequence[ParamSpec]) -> str:
    """A parameter table (name, default, range, meaning; r/o: read-only once the node runs)."""
    rows = ["| name | default | range | meaning |", "|---|---|---|---|"]
    for s in specs:
        name = f"{s.name} (r/o)" if s.read_only else s.name
        rows.append(f"| {name} | {_default_text(s.default)} | {_md(range_text(s))} | {_md(s.description)} |")
    return "\n".join(rows) + "\n"


#: the generated tables of docs/ros.md, by the marker around each
DOC_TABLES = {"plant parameters": PLANT_PARAMETERS, "controller node parameters": NODE_PARAMETERS}


def marker(name: str) -> tuple[str, str]:
    """The comment lines around a generated table in a Markdown file."""
    return (f"<!-- {name}: written by scripts/gen_params.py from the parameter tables -->",
            f"<!-- end of {name} -->")


def replace_tables(doc: str) -> str:
    """The Markdown text with every generated table (between its markers) made again; ValueError if one is missing."""
    for name, specs in DOC_TABLES.items():
        begin, end = marker(name)
        i, j = doc.find(begin), doc.find(end)
        if i < 0 or j < i:
            raise ValueError(f"the markers of the {name} table are missing: {begin!r} ... {end!r}")
        doc = doc[:i + len(begin)] + "\n" + markdown_table(specs) + doc[j:]
    return doc
