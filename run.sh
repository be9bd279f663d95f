#!/usr/bin/env bash
# The main job on a fresh machine: set up, then run it.
#   bash run.sh            -> results in ./results/
#   bash run.sh --help     -> the options of the main job
set -euo pipefail
root="$(cd "$(dirname "${BASH_SOURCE[0]}")" && pwd)"
venv="$("$root/scripts/setup_env.sh" kilted | tail -n 1)"
export ROS_AUTOMATIC_DISCOVERY_RANGE="${ROS_AUTOMATIC_DISCOVERY_RANGE:-LOCALHOST}"
cd "$root"
exec "$venv/bin/gear-sim" bifurcation --out results/bifurcation "$@"
