#!/usr/bin/env bash
# Run the whole node graph as separate processes (one per node, each started as `ros2 run`
# would), record a bag, score it: `xyc graph` with a bag under runs/ by default.
#   scripts/run_experiment.sh [--bag DIR] [--realtime-rate HZ] [--live-view PORT]
#                             [xyc experiment options: --config FILE --controller M3
#                              --case 0 --trajectory clover --duration 4 --set NAME=VALUE ...]
# The domain: ROS_DOMAIN_ID if set (refused when in use), else a free one; either is locked
# for the run. Node parameters: --set graph.NAME=VALUE. The launcher, its bounds and its exit
# codes are xyc graph's (xy_graph.ros.launcher): this script only fills in the defaults.
set -euo pipefail
root="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
venv="${XYC_VENV:-$root/.venv}"
bag=""
options=()
while [ $# -gt 0 ]; do
  case "$1" in
    --bag) [ $# -ge 2 ] || { echo "run_experiment.sh: --bag needs a folder" >&2; exit 2; }
           bag="$2"; shift 2 ;;
    *) options+=("$1"); shift ;;
  esac
done
bag="${bag:-runs/$(date +%Y%m%d_%H%M%S)_graph}"
domain=()
[ -z "${ROS_DOMAIN_ID:-}" ] || domain=(--domain-id "$ROS_DOMAIN_ID")
export ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST
export AMENT_PREFIX_PATH="${AMENT_PREFIX_PATH:-$venv}"
exec "$venv/bin/xyc" graph --bag "$bag" ${domain[@]+"${domain[@]}"} ${options[@]+"${options[@]}"}
