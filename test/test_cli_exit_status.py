"""One exit-status convention for every command: bad input exits 2 with one line that names the option.

(docs/recording.md, "Exit status": 2 bad input or a damaged or missing file, 1 a failure while running,
0 done.)  Each case is a command a user runs with one wrong value; the message must name what is wrong.
test_recording_exit_status.py checks the commands that read recordings on a cut-off file.
"""
from __future__ import annotations

import os
import sys
from pathlib import Path

import pytest

from ros_peers import run_or_dump

REPO = Path(__file__).resolve().parents[1]
SIM = ["-m", "gear_loop.cli"]
ADRC = ["-m", "gear_loop.cli.adrc"]
PHYSICAL = ["--Ig", "2e-3", "--Rp", "0.03", "--Rg", "0.05", "--k0", "1e8", "--k1", "6e6", "--C", "500",
            "--b", "1e-4", "--em", "2.5e-5", "--Tp", "100", "--Tg", "50", "--omega_h", "3000"]

#: (id, arguments after python, what the one-line message must say)
OFFLINE = [
    ("gear-sim bifurcation", SIM + ["bifurcation", "--num", "0"], "--num must be >= 2"),
    ("gear-sim lyapunov", SIM + ["lyapunov", "--num", "0"], "--num must be >= 2"),
    ("gear-sim bands", SIM + ["bands", "--start", "2", "--stop", "1"], "--stop must be > --start"),
    ("gear-sim response", SIM + ["response", "--omega", "-1"], "--omega must be > 0"),
    ("gear-sim physical", SIM + ["physical", "--Ip", "-1", *PHYSICAL], "Ip"),
    ("gear-sim basins", SIM + ["basins", "--grid", "1", "1"], "--grid must be >= 2"),
    ("gear-sim continuation", SIM + ["continuation", "--num", "0"], "--num must be >= 2"),
    ("gear-sim map", SIM + ["map", "--num1", "0"], "--num1 must be >= 2"),
    ("gear-sim orbits", SIM + ["orbits", "--start-omega", "-1", "--param", "omega", "--to", "0.5", "0.8"],
     "--start-omega must be"),
    ("gear-sim speed-sweep", SIM + ["speed-sweep", "--num", "0"], "--num must be >= 2"),
    ("gear-sim recover", SIM + ["recover", "nosuch.mcap.part"], "nosuch.mcap.part: no such file"),
    ("gear-sim live", SIM + ["live", "--port", "-5"], "--port must be in 0..65535"),
    ("gear-sim report", SIM + ["report", "nosuch.mcap"], "nosuch.mcap: no such file"),
    ("gear-sim session", SIM + ["session", "--duration", "-1"], "--duration must be"),
    ("gear-adrc table", ADRC + ["table", "--omega", "-1"], "--omega must be"),
    ("gear-adrc observer-figure", ADRC + ["observer-figure", "--duration", "-1"], "--duration must be"),
    ("gear-adrc control-figure", ADRC + ["control-figure", "--duration", "-1"], "--duration must be"),
    ("gear-adrc map", ADRC + ["map", "--x", "nosuch", "1", "2", "3", "--y", "beta2", "300", "3000", "4"],
     "unknown setting 'nosuch'"),
    ("gear-adrc robustness", ADRC + ["robustness", "--runs", "0"], "--runs must be >= 1"),
    ("gear-adrc tune", ADRC + ["tune", "--seed", "-1"], "--seed must be >= 0"),
    ("gear-adrc evaluate", ADRC + ["evaluate", "nosuch.mcap"], "nosuch.mcap: no such file"),
    ("gear-record", ["-m", "gear_sim.cli.record", "--queue-depth", "-1", "-o", "x.mcap"], "--queue-depth must be"),
    ("gear-replay", ["-m", "gear_sim.cli.replay", "nosuch.mcap"], "nosuch.mcap: no such file"),
]
#: --gear FILE and the physical axes (docs/units.md)
GEAR = str(REPO / "msg_configs" / "gears" / "nasa_spur.yaml")
OFFLINE += [
    ("bifurcation --rpm", SIM + ["bifurcation", "--gear", GEAR, "--rpm", "-5", "100"], "--rpm must be > 0"),
    ("lyapunov --rpm without --gear", SIM + ["lyapunov", "--rpm", "1000", "2000"], "--rpm needs --gear FILE"),
    ("bifurcation --rpm and --param", SIM + ["bifurcation", "--gear", GEAR, "--param", "fe", "--rpm", "1e3", "2e3"],
     "cannot be combined with --param fe"),
    ("response --rpm", SIM + ["response", "--gear", GEAR, "--rpm", "0"], "--rpm must be > 0"),
    ("basins --gear missing", SIM + ["basins", "--gear", "nosuch.yaml"], "'nosuch.yaml': cannot read"),
    ("continuation --torque", SIM + ["continuation", "--gear", GEAR, "--torque", "10", "5"],
     "--torque: STOP must be > START"),
    ("map --p1 rpm", SIM + ["map", "--gear", GEAR, "--p1", "rpm", "--p2", "torque", "--range2", "1", "2"],
     "--p1 rpm needs --range1"),
    ("map --p1 rpm without --gear", SIM + ["map", "--p1", "rpm", "--range1", "1000", "2000"],
     "--p1 rpm needs --gear FILE"),
    ("orbits two axes", SIM + ["orbits", "--gear", GEAR, "--rpm", "1e3", "2e3", "--torque", "1", "2"],
     "give one sweep axis"),
    ("physical --backlash-um", SIM + ["physical", "--gear", GEAR, "--backlash-um", "-3"],
     "--backlash-um must be > 0"),
    ("gear-adrc table --gear", ADRC + ["table", "--gear", "nosuch.yaml"], "'nosuch.yaml': cannot read"),
    ("gear-adrc tune --gear", ADRC + ["tune", "--gear", "nosuch.toml"], "'nosuch.toml': cannot read"),
]
#: the nodes: each starts rclpy before it reads its parameters, so each gets a ROS domain of its own
NODES = [
    ("gear-plant", ["-m", "gear_sim.nodes.plant", "--ros-args", "-p", "omega:=-1.0"], "'omega' must be > 0"),
    ("gear-controller", ["-m", "gear_adrc.nodes.controller", "--ros-args", "-p", "beta1:=-1.0"],
     "'beta1' must be > 0"),
    ("gear-plant params file", ["-m", "gear_sim.nodes.plant", "--ros-args", "--params-file", "nosuch.yaml"],
     "nosuch.yaml: no such file"),
]


def _run(args: list[str], cwd: Path, env: dict) -> tuple[int, str]:
    env = dict(env, PYTHONFAULTHANDLER="1")
    env["PYTHONPATH"] = os.pathsep.join([str(REPO)] + [p for p in env.get("PYTHONPATH", "").split(os.pathsep) if p])
    r = run_or_dump([sys.executable, *args], timeout=120, cwd=cwd, env=env)
    return r.returncode, r.stderr


def _assert_refused(rc: int, err: str, needle: str, cwd: Path) -> None:
    """Exit status 2, the last line of stderr naming the problem, no traceback, nothing left in ``cwd``."""
    lines = [line for line in err.strip().splitlines() if line.strip()]
    assert rc == 2, f"exit {rc}, expected 2:\n{err[-3000:]}"
    assert lines and needle in lines[-1], f"the last line should name the problem ({needle!r}):\n{err[-3000:]}"
    assert "Traceback" not in err, err[-3000:]
    assert not list(cwd.iterdir()), f"bad input left files behind: {sorted(p.name for p in cwd.iterdir())}"


def _check(args: list[str], needle: str, cwd: Path, env: dict) -> None:
    _assert_refused(*_run(args, cwd, env), needle, cwd)


def _check_in_process(args: list[str], needle: str, cwd: Path, capfd) -> None:
    """As :func:`_check`, with the verb's ``main`` called in this process (test/cli_run.py)."""
    import cli_run

    run = {tuple(SIM): cli_run.gear_sim, tuple(ADRC): cli_run.gear_adrc}[tuple(args[:2])]
    r = run(args[2:], capfd, cwd=cwd)
    _assert_refused(r.returncode, r.stderr, needle, cwd)


#: the commands run as processes, as a user runs them: the exit status is the process's
AS_PROCESSES = ("gear-sim report", "gear-adrc evaluate", "gear-record", "gear-replay")


@pytest.mark.parametrize("args, needle", [pytest.param(a, n, id=i) for i, a, n in OFFLINE if i not in AS_PROCESSES])
def test_bad_input_exits_2_naming_it(args: list[str], needle: str, tmp_path: Path, capfd) -> None:
    _check_in_process(args, needle, tmp_path, capfd)


@pytest.mark.parametrize("args, needle", [pytest.param(a, n, id=i) for i, a, n in OFFLINE if i in AS_PROCESSES])
def test_a_command_given_bad_input_exits_2_naming_it(args: list[str], needle: str, tmp_path: Path) -> None:
    _check(args, needle, tmp_path, dict(os.environ))


@pytest.mark.parametrize("args, needle", [pytest.param(a, n, id=i) for i, a, n in NODES])
def test_a_node_given_bad_input_exits_2_naming_it(args: list[str], needle: str, tmp_path: Path, ros_env) -> None:
    _check(args, needle, tmp_path, ros_env)
