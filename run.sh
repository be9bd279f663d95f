#!/usr/bin/env bash
# The main job on a fresh machine: set up, then run one recorded loop session
# (plant, controller and recorder as three ROS 2 processes) and write its report.
# gear-session's defaults are the main job: band 4, lockstep, 300 time units,
# the control switched on at a third of them (t = 100).
#   bash run.sh                      -> results/session_band4_<date>_<time>/
#   bash run.sh --scenario band2 --out results/b2
#   bash run.sh --help               -> every option
set -euo pipefail
root="$(cd "$(dirname "${BASH_SOURCE[0]}")" && pwd)"
venv="$("$root/scripts/setup_env.sh" kilted | tail -n 1)"
export ROS_AUTOMATIC_DISCOVERY_RANGE="${ROS_AUTOMATIC_DISCOVERY_RANGE:-LOCALHOST}"
cd "$root"
exec "$venv/bin/gear-session" "$@"
