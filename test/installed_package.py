"""The package installed the way the README says, and the real ``ros2`` command line to drive it.

:func:`install_package`: a fresh venv made by this venv's interpreter, which
sees this venv's packages (the ROS 2 wheels, numpy, ...) through a ``.pth``
file, and this package installed into it with scripts/setup_env.sh's pip
command from a copy of the source tree (so that the build leaves nothing
behind in the checkout).

:func:`shared_installation`: that venv made once per test run and shared by
every test (and every pytest-xdist worker) that only runs what is installed.

:func:`ros2_command`: the real upstream ``ros2`` (ros2cli, launch, launch_ros):
the system's where one is on PATH (a sourced ROS 2 install), else the one
scripts/setup_env.sh installs into this venv from the ros2cli wheels; with
neither the calling test is skipped, saying so.

:func:`installed_env`: the environment in which ``ros2`` finds the installed
package (AMENT_PREFIX_PATH) and runs the installed code (no PYTHONPATH).

No tests in this file.
"""
from __future__ import annotations

import fcntl
import os
import shutil
import site
import subprocess
import sys
from pathlib import Path

import pytest

from test_ros_peers import REPO

SOURCES = ("setup.py", "package.xml", "resource", "launchers", "msg_configs", "launch", "layouts", "gear_sim", "gear_adrc",
           "gear_loop")


def _copy_source(dst: Path) -> None:
    dst.mkdir()
    ignore = shutil.ignore_patterns("__pycache__", "*.pyc", "*.nbi", "*.nbc", "*.egg-info", "build")
    for name in SOURCES:
        src = REPO / name
        if src.is_dir():
            shutil.copytree(src, dst / name, ignore=ignore)
        else:
            shutil.copy2(src, dst / name)


def install_package(base: Path) -> Path:
    """Install a copy of the checkout into a new venv under ``base``; returns the venv (the package prefix)."""
    _copy_source(base / "src")
    venv = base / "venv"
    subprocess.run([sys.executable, "-m", "venv", "--without-pip", str(venv)], check=True, timeout=120)
    pyver = f"python{sys.version_info.major}.{sys.version_info.minor}"
    parent_site = [p for p in site.getsitepackages() if p.endswith("site-packages")][0]
    (venv / "lib" / pyver / "site-packages" / "_parent_venv.pth").write_text(
        f"import site; site.addsitedir({parent_site!r})\n")
    r = subprocess.run([str(venv / "bin" / "python"), "-m", "pip", "install", "--quiet", "--disable-pip-version-check",
                        "--no-deps", "--force-reinstall", str(base / "src")],
                       capture_output=True, text=True, timeout=300, cwd=base)
    assert r.returncode == 0, r.stderr[-3000:]
    return venv


def shared_installation(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """:func:`install_package` once for the whole test run; returns the venv.

    pytest-xdist gives each worker a base temporary folder of its own inside one of the run's; the
    first worker to ask installs there under a file lock, the others wait for it and reuse the venv
    (a module-scoped install was made once per worker and module: up to 8 installs of 8-20 s CPU each).
    The tests only run and read what is installed."""
    root = tmp_path_factory.getbasetemp()
    if os.environ.get("PYTEST_XDIST_WORKER"):
        root = root.parent
    base, done = root / "installed-package", root / "installed-package.done"
    with open(root / "installed-package.lock", "w") as lock:
        fcntl.flock(lock, fcntl.LOCK_EX)
        if not done.exists():
            if base.exists():
                shutil.rmtree(base)
            base.mkdir()
            install_package(base)
            done.write_text("ok\n")
    return base / "venv"


def ros2_command() -> list[str]:
    """The real ``ros2``: on PATH, else this venv's (scripts/setup_env.sh installs the ros2cli wheels); else skip."""
    found = shutil.which("ros2")
    if found:
        return [found]
    mine = Path(sys.executable).parent / "ros2"
    if mine.is_file() and os.access(mine, os.X_OK):
        return [str(mine)]
    pytest.skip("no ros2 command: none on PATH (no sourced ROS 2 install) and the ros2cli wheels are not "
                f"installed in {sys.prefix} (scripts/setup_env.sh installs them from $GEAR_ROS2CLI_WHEELS)")


def installed_env(ros_env: dict, prefix: Path) -> dict:
    """``ros_env`` for the installed package: found by the ament index, its own code (no PYTHONPATH)."""
    env = dict(ros_env)
    env.pop("PYTHONPATH", None)
    paths = [str(prefix)] + [p for p in env.get("AMENT_PREFIX_PATH", "").split(os.pathsep) if p]
    if sys.prefix not in paths:
        paths.append(sys.prefix)  # the ROS 2 wheels' own packages (message types, ...)
    env["AMENT_PREFIX_PATH"] = os.pathsep.join(paths)
    return env
