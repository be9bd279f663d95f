"""The package installed the way the README says, and the real ``ros2`` command line to drive it.

:func:`install_package`: a fresh venv made by this venv's interpreter, which
sees this venv's packages (the ROS 2 wheels, numpy, ...) through a ``.pth``
file, and this package installed into it with pip (``pip install --no-deps
--force-reinstall``, scripts/setup_env.sh's command without uv) from a copy of
the source tree (so that the build leaves nothing behind in the checkout).

:func:`shared_installation`: that venv made once per source tree (kept in the
system's temporary folder, keyed by a digest of the sources) and shared by every
test, every pytest-xdist worker and every later run that only runs what is installed.

:func:`ros2_command`: the real upstream ``ros2`` (ros2cli, launch, launch_ros):
the system's where one is on PATH (a sourced ROS 2 install), else the one
scripts/setup_env.sh installs into this venv; with neither the calling test
fails, naming what is missing.

:func:`installed_env`: the environment in which ``ros2`` finds the installed
package (AMENT_PREFIX_PATH) and runs the installed code (no PYTHONPATH).

No tests in this file.
"""
from __future__ import annotations

import fcntl
import fnmatch
import hashlib
import os
import shutil
import site
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import pytest

from ros_peers import REPO

SOURCES = ("setup.py", "package.xml", "resource", "launchers", "msg_configs", "launch", "layouts", "gear_sim", "gear_adrc",
           "gear_loop")


#: what is not copied (nor part of :func:`source_key`): caches and build leftovers
IGNORED = ("__pycache__", "*.pyc", "*.nbi", "*.nbc", "*.egg-info", "build")


def _ignored(rel: Path) -> bool:
    return any(fnmatch.fnmatch(part, pattern) for part in rel.parts for pattern in IGNORED)


def _copy_source(dst: Path) -> None:
    dst.mkdir()
    ignore = shutil.ignore_patterns(*IGNORED)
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


def source_key() -> str:
    """A digest of what :func:`install_package` installs (the :data:`SOURCES`) and of the venv it extends."""
    h = hashlib.sha256(f"{sys.prefix}\0{sys.version}\0".encode())
    for name in SOURCES:
        src = REPO / name
        for f in sorted([src] if src.is_file() else src.rglob("*")):
            rel = f.relative_to(REPO)
            if f.is_file() and not _ignored(rel):
                h.update(f"{rel}\0{f.stat().st_mode & 0o111}\0".encode() + f.read_bytes() + b"\0")
    return h.hexdigest()[:16]


def shared_installation() -> Path:
    """:func:`install_package` once per source tree; returns the venv.

    Made under a file lock in the system's temporary folder, keyed by :func:`source_key`: the first
    test (of any pytest-xdist worker, and of any later run: test.sh runs pytest four times, twice per
    venv) installs, the others wait for it and reuse the venv. A change to any installed file or a
    different parent venv gives a new key, so a stale installation is never used. Each install costs
    8-20 s (a pip build with build isolation); a module-scoped install was made once per worker and
    module, up to 8 a run. It outlives the run's temporary folders. The tests only run and read what
    is installed."""
    root = Path(tempfile.gettempdir()) / f"gear-test-installed-{os.getuid()}"
    root.mkdir(exist_ok=True)
    key = source_key()
    base, done = root / key, root / f"{key}.done"
    with open(root / f"{key}.lock", "w") as lock:
        fcntl.flock(lock, fcntl.LOCK_EX)
        if not done.exists():
            if base.exists():
                shutil.rmtree(base)
            base.mkdir()
            install_package(base)
            done.write_text("ok\n")
        done.touch()  # used now: _prune keeps it
    _prune(root, keep=key)
    return base / "venv"


def _prune(root: Path, keep: str, age_s: float = 86400.0) -> None:
    """Remove the installations of other source trees not used for ``age_s`` (never one being made)."""
    now = time.time()
    for done in root.glob("*.done"):
        key = done.name[:-len(".done")]
        if key == keep or now - done.stat().st_mtime < age_s:
            continue
        with open(root / f"{key}.lock", "w") as lock:
            try:
                fcntl.flock(lock, fcntl.LOCK_EX | fcntl.LOCK_NB)
            except OSError:
                continue
            done.unlink(missing_ok=True)
            shutil.rmtree(root / key, ignore_errors=True)


def ros2_command() -> list[str]:
    """The real ``ros2``: on PATH, else this venv's (scripts/setup_env.sh installs it); else the test fails, naming it."""
    found = shutil.which("ros2")
    if found:
        return [found]
    mine = Path(sys.executable).parent / "ros2"
    if mine.is_file() and os.access(mine, os.X_OK):
        return [str(mine)]
    pytest.fail("the ros2 command line (ros2cli, launch, launch_ros) is missing: none on PATH (no sourced "
                f"ROS 2 installation) and none installed in {sys.prefix}; set GEAR_ROS2CLI_WHEELS to a folder "
                "of the ros2cli/launch wheels, or source a ROS 2 installation, and run scripts/setup_env.sh "
                "again", pytrace=False)


def installed_env(ros_env: dict, prefix: Path) -> dict:
    """``ros_env`` for the installed package: found by the ament index, its own code (no PYTHONPATH)."""
    env = dict(ros_env)
    env.pop("PYTHONPATH", None)
    paths = [str(prefix)] + [p for p in env.get("AMENT_PREFIX_PATH", "").split(os.pathsep) if p]
    if sys.prefix not in paths:
        paths.append(sys.prefix)  # the ROS 2 wheels' own packages (message types, ...)
    env["AMENT_PREFIX_PATH"] = os.pathsep.join(paths)
    return env
