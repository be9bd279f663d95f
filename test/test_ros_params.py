"""Parameter files for the nodes: the shipped ones load; bad ones are refused with a message naming the key.

Every node here is a real process given ``--ros-args --params-file FILE``.
The refusals are started together (they exit within a couple of seconds), each
in a ROS domain of its own: they have nothing to say to each other, and ten
participants of one domain starting and leaving within the same second are
what trips Fast DDS 3.2's discovery deadlock (a node leaving while another's
participant announces itself: the receiving thread holds the PDP mutex and
waits for the event thread in ``ResourceEvent::unregister_timer``, the event
thread waits for the PDP mutex in ``PDP::set_next_announcement_interval``; the
node starting up then hangs for ever in ``Node.__init__``, before it has
printed anything).
"""
from __future__ import annotations

import re
import signal
from pathlib import Path

import pytest
import yaml

from conftest import next_domain_id
from ros_peers import REPO, NodeProcess, controller_cmd, final_stats, plant_cmd, run_or_dump

pytestmark = pytest.mark.ros

CONFIGS = REPO / "msg_configs"


def _write(path: Path, plant: dict | None = None, controller: dict | None = None) -> Path:
    doc = {}
    if plant is not None:
        doc["plant"] = {"ros__parameters": plant}
    if controller is not None:
        doc["controller"] = {"ros__parameters": controller}
    path.write_text(yaml.safe_dump(doc))
    return path


BAD = [
    # (node, section values, what the message must say)
    ("plant", {"omegaa": 1.6}, r"unknown plant parameter\(s\) \['omegaa'\]"),
    ("plant", {"omega": 2}, r"parameter 'omega' must be a floating-point number \(write 2\.0\)"),
    ("plant", {"omega": -0.5}, r"parameter 'omega' must be > 0, got -0\.5"),
    ("plant", {"substeps": 0}, r"parameter 'substeps' must be >= 1, got 0"),
    ("plant", {"lockstep": "yes"}, r"parameter 'lockstep' must be a boolean"),
    ("controller", {"beta_3": 5e4}, r"unknown controller parameter\(s\) \['beta_3'\]"),
    ("controller", {"beta1": "100"}, r"parameter 'beta1' must be a floating-point number"),
    ("controller", {"alpha1": 1.5}, r"parameter 'alpha1' must be <= 1, got 1\.5"),
    ("controller", {"observer": "kalman"}, r"parameter 'observer' must be one of \['han', 'linear', 'plain'\]"),
    ("controller", {"beta1": 300.0}, r"beta1\*h must be <= 2"),
]


def test_bad_parameter_files_are_refused_naming_the_key(ros_env, python_exe, tmp_path):
    procs = []
    try:
        for i, (node, values, _) in enumerate(BAD):
            f = _write(tmp_path / f"bad{i}.yaml", **{node: values})
            cmd = (plant_cmd if node == "plant" else controller_cmd)(python_exe, {}, "--params-file", str(f))
            env = dict(ros_env, ROS_DOMAIN_ID=str(next_domain_id()))  # see the module docstring
            procs.append(NodeProcess(f"bad{i}", cmd, env, tmp_path))
        for p in procs:
            p.wait(60)
        for p, (node, values, pattern) in zip(procs, BAD):
            text = p.text()
            assert p.proc.returncode == 2, (values, text[-2000:])
            assert re.search(pattern, text), (pattern, text[-2000:])
            assert f"{node}: error:" in text
            assert "Traceback" not in text
    finally:
        for p in procs:
            p.kill()


@pytest.mark.parametrize("node", ["plant", "controller"])
def test_missing_or_unreadable_parameter_file_is_refused_before_ros_starts(ros_env, python_exe, tmp_path, node):
    """Only the project's own one-line message, exit 2: rcl never sees the file (no raw rcl error line)."""
    (tmp_path / "folder.yaml").mkdir()
    (tmp_path / "broken.yaml").write_text("plant: {ros__parameters: [unclosed\n")
    cases = {"nope.yaml": "no such file", "folder.yaml": "not a file", "broken.yaml": "not valid YAML"}
    make = plant_cmd if node == "plant" else controller_cmd
    for name, why in cases.items():
        r = run_or_dump(make(python_exe, {}, "--params-file", str(tmp_path / name)), timeout=60, env=ros_env)
        text = r.stdout + r.stderr
        assert r.returncode == 2, (name, text)
        assert f"{node}: error: --params-file {tmp_path / name}: {why}" in r.stderr, (name, text)
        assert "[ERROR]" not in text and "[rcl]" not in text and "Failed to parse" not in text, (name, text)
        assert "Traceback" not in text, (name, text)


def test_shipped_parameter_files_cover_both_nodes_and_the_five_bands():
    omegas = {}
    for name in ("paper_default", "band1", "band2", "band3", "band4", "band5"):
        doc = yaml.safe_load((CONFIGS / f"{name}.yaml").read_text())
        # keys that match the node in any namespace (a plain 'plant:' would not match /robot1/plant)
        assert set(doc) == {"/**/plant", "/**/controller"}, name
        omegas[name] = doc["/**/plant"]["ros__parameters"]["omega"]
        # the same sample time in both sections
        assert doc["/**/plant"]["ros__parameters"]["h"] == doc["/**/controller"]["ros__parameters"]["h"]
    assert [omegas[f"band{i}"] for i in range(1, 6)] == [0.5, 0.8, 1.4, 1.6, 2.0]


def lockstep_loop(ros_env, python_exe, tmp_path, plant_file: str, controller_file: str) -> tuple[str, str]:
    """A controller and a lockstep plant of 300 samples, each from its parameter file: (plant's, controller's output)."""
    ctl = plant = None
    try:
        ctl = NodeProcess("controller", controller_cmd(python_exe, {}, "--params-file", controller_file),
                          ros_env, tmp_path)
        plant = NodeProcess("plant", plant_cmd(python_exe, {}, "--params-file", plant_file, "-p", "lockstep:=true",
                                               "-p", "max_samples:=300"), ros_env, tmp_path)
        assert plant.wait(60) == 0, plant.text()[-3000:]
        assert ctl.stop(signal.SIGINT) == 0
        return plant.text(), ctl.text()
    finally:
        for p in (plant, ctl):
            if p is not None:
                p.kill()


@pytest.mark.parametrize("name", ["band4", "paper_default"])
def test_shipped_parameter_file_runs_the_loop(ros_env, python_exe, tmp_path, name):
    """A shipped file loads in both nodes (every key known and in range) and runs a lockstep loop."""
    f = str(CONFIGS / f"{name}.yaml")
    text, _ = lockstep_loop(ros_env, python_exe, tmp_path, f, f)
    omega = yaml.safe_load(Path(f).read_text())["/**/plant"]["ros__parameters"]["omega"]
    assert f"omega = {omega:g}" in text
    s = final_stats(text)
    assert s["samples"] == 300 and s["controls_received"] == 300 and s["misses"] == 0


def test_tuned_gains_file_loads_into_the_real_controller_node(ros_env, python_exe, tmp_path):
    """``gear-adrc tune`` writes a parameter file the controller node loads as it is, next to a band file."""
    from gear_adrc.cli import main as adrc_main
    out = tmp_path / "tune"
    assert adrc_main(["tune", "--popsize", "4", "--maxiter", "2", "--duration", "120", "--settle", "60",
                      "--out", str(out), "--quiet", "--workers", "1"]) in (0, 1)
    tuned = out / "tuned.yaml"
    gains = yaml.safe_load(tuned.read_text())["controller"]["ros__parameters"]
    plant_text, text = lockstep_loop(ros_env, python_exe, tmp_path, str(CONFIGS / "band5.yaml"), str(tuned))
    m = re.search(r"controller ready: observer han, h = 0\.01, gains \(([^)]*)\)", text)
    assert m, text[-3000:]
    b = [float(v) for v in m.group(1).split(",")]
    assert b == pytest.approx([gains["beta1"], gains["beta2"], gains["beta3"]], rel=1e-12)
    assert final_stats(plant_text)["controls_received"] == 300
