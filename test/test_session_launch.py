"""launch/gear_loop.launch.py, read as source (test_ros_tools.py runs it with the real ``ros2 launch``).

Checked here without ROS: it compiles, defines generate_launch_description,
and every Node it starts names an executable this package installs for
`ros2 run` (launchers/<package>/<executable>, executable bit set) with
parameters the node declares, all of them from gear_loop.session.wiring (as the
session's); the scenarios it offers are the shipped files.
"""
from __future__ import annotations

import ast
import os
from pathlib import Path

from gear_adrc.nodes.controller import CONTROLLER_NODE_PARAMETERS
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


def test_the_wiring_sets_only_parameters_the_nodes_declare():
    from gear_loop.session.wiring import loop_wiring

    controller_params = {p.name for p in CONTROLLER_NODE_PARAMETERS}
    for lockstep in (False, True):
        for live in (False, True):
            w = loop_wiring(output="x.mcap", lockstep=lockstep, control_on=10.0, live=live)
            assert set(w.controller) <= controller_params and w.controller["enable_time"] == 10.0
            assert set(w.plant) <= {p.name for p in PLANT_PARAMETERS} and w.plant["lockstep"] is lockstep
            # lockstep: the flow control that keeps every sample in the recording, and a watchdog that outlasts it
            assert ("lockstep_recorder_lag" in w.plant) is lockstep
            assert ("measurement_timeout" in w.controller) is lockstep
            assert w.recorder[:2] == ["-o", "x.mcap"]
    # --state-every / state_publish_every:=N: the same N for both nodes, under the user's own settings
    w = loop_wiring(output="x.mcap", lockstep=True, control_on=10.0, state_every=4,
                    controller_overrides={"state_publish_every": 2})
    assert w.plant["state_publish_every"] == 4 and w.controller["state_publish_every"] == 2
    assert "state_publish_every" not in loop_wiring(output="x.mcap", lockstep=True, control_on=10.0).plant


def test_the_launch_file_takes_the_nodes_settings_from_the_wiring():
    """No parameter dict of its own: the nodes get the params file and what gear_loop.session.wiring prints."""
    tree = _tree()
    for call in _nodes(tree):
        params = _kw(call, "parameters")
        assert not any(isinstance(d, ast.Dict) for d in ast.walk(params or ast.List(elts=[]))), ast.dump(call)
    assert "gear_loop.session.wiring" in LAUNCH.read_text()


def test_wiring_command_prints_what_the_session_uses(tmp_path):
    """The launch file's JSON is the session's wiring for the same scenario and mode."""
    import argparse
    import json
    import subprocess
    import sys

    from gear_loop.cli import session as cli
    from gear_loop.session.plan import plan_from_args

    p = argparse.ArgumentParser()
    cli.add_arguments(p)
    plan = plan_from_args(p.parse_args(["--scenario", "band4", "--lockstep", "--control-on", "100",
                                        "--out", str(tmp_path / "s")]))
    r = subprocess.run([sys.executable, "-m", "gear_loop.session.wiring", "--params-file",
                        str(REPO / "msg_configs" / "band4.yaml"), "--output", str(plan.mcap), "--lockstep", "true",
                        "--control-on", "100", "--publish-clock", "true"], capture_output=True, text=True, timeout=120, cwd=REPO)
    assert r.returncode == 0, r.stderr
    w = json.loads(r.stdout)
    # the session also stops the plant after its duration (the launch leaves the node's default, run until
    # stopped); the rest is the same
    assert "max_samples" not in w["plant"] and plan.plant_params()["max_samples"] == plan.n_samples
    # the launch passes its publish_clock argument on; the session leaves the node's default (true)
    assert w["plant"].pop("publish_clock") is True and "publish_clock" not in plan.plant_params()
    # and sets the rate it resolved (--rate, else the file's), which the launch leaves to the file
    session_plant = {k: v for k, v in plan.plant_params().items() if k != "max_samples"}
    assert session_plant.pop("rate_hz") == plan.scenario.plant["rate_hz"]
    assert w["plant"] == session_plant
    assert w["controller"] == plan.controller_params()
    assert w["recorder"] == plan.commands()["recorder"][3:]
    r = subprocess.run([sys.executable, "-m", "gear_loop.session.wiring", "--params-file",
                        str(REPO / "msg_configs" / "band4.yaml"), "--output", "x", "--control-on", "-1",
                        "--lockstep", "false", "--publish-clock", "true"],
                       capture_output=True, text=True, timeout=120, cwd=REPO)
    assert r.returncode == 2 and "--control-on must be a time >= 0" in r.stderr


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
