#!/usr/bin/env bash
# Create (or refresh) a virtual environment with the ROS 2 wheels and this
# package installed into it.  Usage: scripts/setup_env.sh [kilted|jazzy] [VENV]
# Prints the venv path as the last line.
#
# The upstream ros2cli / launch / launch_ros (the `ros2` command; not on the package index) come
# from the first of:
#   1. the wheels in $GEAR_ROS2CLI_WHEELS;
#   2. the wheels in ../shared/wheels/ros2cli beside the checkout;
#   3. a sourced ROS 2 installation's `ros2` (nothing is installed: the tests use that one);
#   4. the upstream releases at pinned tags, installed by pip from their public git repositories
#      (requirements/ros2cli-git.txt).
# If none can be had, the environment is still made: the main job (bash run.sh) needs no `ros2`;
# a line says what is missing, and only the tests that drive `ros2` fail, naming it.
set -euo pipefail
distro="${1:-kilted}"
root="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
case "$distro" in
  kilted) venv="${2:-$root/.venv}" ;;
  jazzy)  venv="${2:-$root/.venv-jazzy}" ;;
  *) echo "setup_env.sh: distro must be 'kilted' or 'jazzy', got '$distro'" >&2; exit 2 ;;
esac
py="${PYTHON:-python3}"
wheels=""
if [ -n "${GEAR_ROS2CLI_WHEELS:-}" ]; then
  if ls "$GEAR_ROS2CLI_WHEELS"/ros2cli-*.whl >/dev/null 2>&1; then
    wheels="$(cd "$GEAR_ROS2CLI_WHEELS" && pwd)"
  else
    echo "[setup] GEAR_ROS2CLI_WHEELS='$GEAR_ROS2CLI_WHEELS' holds no ros2cli-*.whl: looking further" >&2
  fi
fi
if [ -z "$wheels" ] && ls "$root/../shared/wheels/ros2cli"/ros2cli-*.whl >/dev/null 2>&1; then
  wheels="$(cd "$root/../shared/wheels/ros2cli" && pwd)"
fi
# The installs go through uv (itself installed from the package index by pip, once per user, into
# ${XDG_CACHE_HOME:-~/.cache}/gear_sim/setup-tools, beside uv's own cache of the packages: a fresh
# checkout reuses it instead of waiting 10-20 s for pip to fetch it again): the same packages as pip
# resolves, in about half the time. GEAR_SETUP_PIP=1, or uv failing to install, uses pip.
uv=""
if [ -z "${GEAR_SETUP_PIP:-}" ]; then
  tools="${XDG_CACHE_HOME:-$HOME/.cache}/gear_sim/setup-tools/uv"
  mkdir -p "$(dirname "$tools")" 2>/dev/null || true
  # one bootstrap at a time (test.sh sets up Kilted and Jazzy at once; other checkouts share it), into a
  # folder of its own that is moved into place whole, so that an interrupted one leaves nothing half-made
  if flock "$tools.lock" bash -c '[ -x "$1/bin/uv" ] || { rm -rf "$1.new" &&
         "$2" -m pip install --quiet --disable-pip-version-check --target "$1.new" uv && mv "$1.new" "$1"; }' \
       _ "$tools" "$py" >&2 && "$tools/bin/uv" --version >/dev/null 2>&1; then
    uv="$tools/bin/uv"
  else
    echo "[setup] could not install uv into $tools: using pip" >&2
  fi
fi
if [ ! -x "$venv/bin/python" ]; then
  echo "[setup] creating $venv ($distro)" >&2
  if [ -n "$uv" ]; then
    "$uv" venv --quiet --seed --python "$py" "$venv" >&2  # --seed: pip too, for the tests and for you
  else
    "$py" -m venv "$venv"
  fi
fi
# install_into_venv ARGS...: into $venv, by uv or pip
install_into_venv() {
  if [ -n "$uv" ]; then
    "$uv" pip install --quiet --python "$venv/bin/python" "$@"
  else
    "$venv/bin/pip" install --quiet --disable-pip-version-check "$@"
  fi
}
echo "[setup] installing requirements ($distro) into $venv${uv:+ (uv)}" >&2
install_into_venv -r "$root/requirements/$distro.txt" -r "$root/requirements/test.txt" >&2
if [ -n "$wheels" ]; then
  echo "[setup] installing the ros2cli / launch wheels from $wheels" >&2
  install_into_venv --no-deps "$wheels"/*.whl >&2
elif command -v ros2 >/dev/null 2>&1 && [ -n "${AMENT_PREFIX_PATH:-}" ]; then
  echo "[setup] using the sourced ROS 2 installation's ros2 ($(command -v ros2)); no ros2cli installed" >&2
else
  echo "[setup] no ros2cli wheels (GEAR_ROS2CLI_WHEELS, ../shared/wheels/ros2cli) and no sourced ROS 2:" \
       "installing ros2cli / launch from their upstream git repositories (requirements/ros2cli-git.txt)" >&2
  git_log="$(mktemp)"
  if ! install_into_venv --no-deps -r "$root/requirements/ros2cli-git.txt" \
         "$root/scripts/composition_interfaces_stub" >"$git_log" 2>&1; then
    why="$(grep -m1 'fatal:' "$git_log" || grep -m1 'error:' "$git_log")"
    why="$(echo "$why" | sed 's/^ *//')"
    echo "[setup] the ros2 tools are missing (${why:-the install failed}): the main job (bash run.sh) works" \
         "without them; for ros2 run / launch / param / lifecycle and their tests, set GEAR_ROS2CLI_WHEELS to a" \
         "folder of the ros2cli/launch wheels or source a ROS 2 installation, then run scripts/setup_env.sh again" >&2
  fi
  rm -f "$git_log"
fi
# Not editable: 'pip install -e' skips data_files, and data_files carry the
# ament index markers and the 'ros2 run' launchers.
# The build runs in $root/build: one at a time (test.sh sets up Kilted and Jazzy at once), by a lock on setup.py.
echo "[setup] installing gear_sim and gear_adrc from $root" >&2
if [ -n "$uv" ]; then
  flock "$root/setup.py" "$uv" pip install --quiet --python "$venv/bin/python" --no-deps --reinstall "$root" >&2
  # byte-compiled as pip does, on every core, but for the packages' own test folders and the packages
  # that neither the package nor its tests import at run time (the installers, docutils, pygments, and
  # fontTools, of which matplotlib imports four small modules): 25 % of the 75 MB of sources that are
  # left, which each venv compiled for nothing.  What they leave is compiled when first imported.
  echo "[setup] byte-compiling $venv" >&2
  "$venv/bin/python" -m compileall -q -j 0 \
    -x '/tests?/|/site-packages/(pip|setuptools|pkg_resources|_distutils_hack|docutils|pygments|fontTools)/' \
    "$("$venv/bin/python" -c 'import sysconfig; print(sysconfig.get_path("purelib"))')" >/dev/null
else
  flock "$root/setup.py" "$venv/bin/pip" install --quiet --disable-pip-version-check --no-deps --force-reinstall "$root" >&2
fi
echo "$venv"
