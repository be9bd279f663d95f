"""Install the package the way the README says and run the installed ``ros2 run`` executables.

scripts/setup_env.sh does ``pip install --no-deps --force-reinstall .`` (or uv's equivalent) into a
virtual environment that already has the ROS 2 wheels.  Here: a fresh venv
made by this venv's interpreter, which sees this venv's packages (the ROS 2
wheels, numpy, ...) through a ``.pth`` file, and this package installed into
it with the same pip command from a copy of the source tree (so that the
build leaves nothing behind in the checkout).  Then, as ``ros2 run`` would:
find the package prefix through the ament index (AMENT_PREFIX_PATH), and run
``<prefix>/lib/gear_sim/plant`` and ``<prefix>/lib/gear_adrc/controller``
with the installed parameter file, from a folder outside the source tree and
without PYTHONPATH: the code that runs is the installed one.
"""
from __future__ import annotations

import os
import signal
import stat
import subprocess
from pathlib import Path

import pytest

from installed_package import shared_installation
from ros_peers import NodeProcess, final_stats, run_or_dump

pytestmark = pytest.mark.ros


@pytest.fixture(scope="module")
def installed() -> Path:
    return shared_installation()


def _env(ros_env: dict, prefix: Path) -> dict:
    env = dict(ros_env)
    env.pop("PYTHONPATH", None)
    env["AMENT_PREFIX_PATH"] = str(prefix)
    return env


def test_install_layout_ament_index_and_launchers(installed):
    prefix = installed
    index = prefix / "share" / "ament_index" / "resource_index" / "packages"
    assert (index / "gear_sim").is_file() and (index / "gear_adrc").is_file()
    assert (prefix / "share" / "gear_sim" / "package.xml").is_file()
    assert (prefix / "share" / "gear_adrc" / "package.xml").is_file()
    assert "<name>gear_adrc</name>" in (prefix / "share" / "gear_adrc" / "package.xml").read_text()
    for f in ("paper_default", "band1", "band2", "band3", "band4", "band5"):
        assert (prefix / "share" / "gear_sim" / "msg_configs" / f"{f}.yaml").is_file()
    layout = prefix / "share" / "gear_sim" / "foxglove" / "gear_loop.json"
    assert layout.read_text() == (Path(__file__).resolve().parents[1] / "layouts" / "gear_loop.json").read_text()
    for exe in (prefix / "lib" / "gear_sim" / "plant", prefix / "lib" / "gear_adrc" / "controller"):
        assert exe.is_file() and exe.stat().st_mode & stat.S_IXUSR, exe
    for script in ("gear-plant", "gear-controller"):
        assert (prefix / "bin" / script).is_file()
    # how ros2 run resolves a package: the ament index under AMENT_PREFIX_PATH
    r = subprocess.run([str(prefix / "bin" / "python"), "-c",
                        "from ament_index_python.packages import get_package_prefix as g;"
                        "print(g('gear_sim')); print(g('gear_adrc'))"],
                       capture_output=True, text=True, env={**os.environ, "AMENT_PREFIX_PATH": str(prefix)},
                       timeout=60)
    assert r.returncode == 0, r.stderr
    assert r.stdout.split() == [str(prefix), str(prefix)]


def test_installed_executables_run_the_loop(installed, ros_env, tmp_path):
    prefix = installed
    env = _env(ros_env, prefix)
    params = str(prefix / "share" / "gear_sim" / "msg_configs" / "band4.yaml")
    ctl = plant = None
    try:
        ctl = NodeProcess("controller", [str(prefix / "lib" / "gear_adrc" / "controller"), "--ros-args",
                                         "--params-file", params], env, tmp_path)
        plant = NodeProcess("plant", [str(prefix / "lib" / "gear_sim" / "plant"), "--ros-args", "--params-file",
                                      params, "-p", "lockstep:=true", "-p", "max_samples:=500"], env, tmp_path)
        assert plant.wait(90) == 0, plant.text()[-3000:]
        assert ctl.stop(signal.SIGINT) == 0
        p_text, c_text = plant.text(), ctl.text()
    finally:
        for p in (plant, ctl):
            if p is not None:
                p.kill()
    s = final_stats(p_text)
    assert s["samples"] == 500 and s["controls_received"] == 500 and s["misses"] == 0
    assert "omega = 1.6" in p_text
    assert final_stats(c_text)["ctl_samples"] == 500
    # the installed code ran, not the checkout
    r = subprocess.run([str(prefix / "bin" / "python"), "-c", "import gear_sim.nodes.plant as m; print(m.__file__)"],
                       capture_output=True, text=True, env=env, cwd=tmp_path, timeout=60)
    assert r.stdout.strip().startswith(str(prefix)), r.stdout + r.stderr


def test_installed_console_script_refuses_bad_parameter(installed, ros_env, tmp_path):
    env = _env(ros_env, installed)
    r = run_or_dump([str(installed / "bin" / "gear-plant"), "--ros-args", "-p", "omega:=-1.0"],
                    env=env, cwd=tmp_path, timeout=60)
    assert r.returncode == 2
    assert "parameter 'omega' must be > 0, got -1" in r.stderr
