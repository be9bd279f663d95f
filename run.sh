#!/usr/bin/env bash
# The main job on a fresh machine: set up, then run one recorded loop session
# (plant, controller and recorder as three ROS 2 processes, band 4, control
# switched on at t = 100) and write its report.
#   bash run.sh                      -> results/session_band4_<date>_<time>/
#   bash run.sh --scenario band2 --out results/b2
#   bash run.sh --help               -> every option
set -euo pipefail
root="$(cd "$(dirname "${BASH_SOURCE[0]}")" && pwd)"
venv="$("$root/scripts/setup_env.sh" kilted | tail -n 1)"
export ROS_AUTOMATIC_DISCOVERY_RANGE="${ROS_AUTOMATIC_DISCOVERY_RANGE:-LOCALHOST}"
cd "$root"
args=("$@")
has() { local a; for a in "${args[@]}"; do [ "$a" = "$1" ] && return 0; done; return 1; }
defaults=()
has --realtime || has --lockstep || defaults+=(--lockstep)
has --duration || defaults+=(--duration 300)
has --control-on || defaults+=(--control-on 100)
exec "$venv/bin/gear-session" "${defaults[@]}" "${args[@]}"
