"""launch/gear_loop.launch.py, read as source (test_ros_tools.py runs it with the real ``ros2 launch``).

Checked here without ROS: it compiles, defines generate_launch_description,
and every Node it starts names an executable this package installs for
`ros2 run` (launchers/<package>/<executable>, executable bit set) with
parameters the node declares; the scenarios it offers are the shipped files.
"""
from __future__ import annotations

import ast
import os
from pathlib import Path

from gear_adrc.config import PARAMETERS
from gear_sim.nodes.params import PLANT_PARAMETERS

REPO = Path(__file__).resolve().parents[1]
LAUNCH = REPO / "launch" / "gear_loop.launch.py"


def _tree() -> ast.Module:
    src = LAUNCH.read_text()
    compile(src, str(LAUNCH), "exec")
    return ast.parse(src)


def _nodes(tree: ast.Module) -> list[ast.Call]:
    return [n for n in ast.walk(tree) if isinstance(n, ast.Call) and getattr(n.func, "id", None) == "Node"]


def _kw(call: ast.Call, name: str):
    for k in call.keywords:
        if k.arg == name:
            return k.value
    return None


def test_compiles_and_defines_the_entry_point():
    tree = _tree()
    funcs = [n.name for n in tree.body if isinstance(n, ast.FunctionDef)]
    assert "generate_launch_description" in funcs


def test_starts_plant_controller_and_recorder_from_installed_launchers():
    started = set()
    for call in _nodes(_tree()):
        pkg = ast.literal_eval(_kw(call, "package"))
        exe = ast.literal_eval(_kw(call, "executable"))
        launcher = REPO / "launchers" / pkg / exe
        assert launcher.is_file() and os.access(launcher, os.X_OK), launcher
        started.add((pkg, exe))
    assert started == {("gear_sim", "plant"), ("gear_adrc", "controller"), ("gear_sim", "record")}


def test_parameter_overrides_are_declared_by_the_nodes():
    controller_params = {p.name for p in PARAMETERS}
    for call in _nodes(_tree()):
        exe = ast.literal_eval(_kw(call, "executable"))
        params = _kw(call, "parameters")
        if params is None:
            continue
        names = {ast.literal_eval(k) for d in params.elts if isinstance(d, ast.Dict) for k in d.keys}
        if exe == "controller":
            assert names <= controller_params and "enable_time" in names
        elif exe == "plant":
            assert names <= {p.name for p in PLANT_PARAMETERS} and "lockstep" in names


def test_node_names_match_the_scenario_sections():
    """A parameter file section applies to the node of that name: the launch file must not rename them."""
    import yaml

    sections = set(yaml.safe_load((REPO / "msg_configs" / "band4.yaml").read_text()))
    for call in _nodes(_tree()):
        exe = ast.literal_eval(_kw(call, "executable"))
        if exe in ("plant", "controller"):
            assert ast.literal_eval(_kw(call, "name")) == exe and f"/**/{exe}" in sections


def test_launch_arguments_and_scenario_files():
    tree = _tree()
    declared = {ast.literal_eval(n.args[0]) for n in ast.walk(tree)
                if isinstance(n, ast.Call) and getattr(n.func, "id", None) == "DeclareLaunchArgument"}
    used = {ast.literal_eval(n.args[0]) for n in ast.walk(tree)
            if isinstance(n, ast.Call) and getattr(n.func, "id", None) == "LaunchConfiguration"}
    assert used <= declared and {"scenario", "lockstep", "control_on", "output"} <= declared
    default = next(ast.literal_eval(_kw(n, "default_value")) for n in ast.walk(tree)
                   if isinstance(n, ast.Call) and getattr(n.func, "id", None) == "DeclareLaunchArgument"
                   and ast.literal_eval(n.args[0]) == "scenario")
    assert (REPO / "msg_configs" / f"{default}.yaml").is_file()


def test_scenario_choices_are_the_shipped_files():
    tree = _tree()
    choices = next(ast.literal_eval(n.value) for n in tree.body
                   if isinstance(n, ast.Assign) and getattr(n.targets[0], "id", None) == "SCENARIOS")
    assert sorted(choices) == sorted(f.stem for f in (REPO / "msg_configs").glob("*.yaml"))
