#!/usr/bin/env bash
# Run the whole node graph as separate processes (one per node, each started as `ros2 run`
# would), record a bag, wait for the run end, stop everything cleanly and score the bag.
#   scripts/run_experiment.sh [--bag DIR] [xyc experiment options: --config FILE --controller M3
#                              --case 0 --trajectory clover --duration 4 --set NAME=VALUE ...]
set -euo pipefail
here="$(cd "$(dirname "${BASH_SOURCE[0]}")" && pwd)"
source "$here/ros_env.sh"
xyc="$venv/bin/xyc"
bag=""
options=()
while [ $# -gt 0 ]; do
  case "$1" in
    --bag) bag="$2"; shift 2 ;;
    *) options+=("$1"); shift ;;
  esac
done
bag="${bag:-runs/$(date +%Y%m%d_%H%M%S)_graph}"
[ ! -e "$bag" ] || { echo "run_experiment.sh: $bag exists already" >&2; exit 3; }
mkdir -p "$(dirname "$bag")"
work="$(mktemp -d)"
params="$work/experiment.yaml"
"$xyc" config "${options[@]}" -o "$params"   # validates everything first: one clear line
echo "run_experiment.sh: domain $ROS_DOMAIN_ID, bag $bag" >&2

pids=()
cleanup() {
  local alive=()
  for pid in "${pids[@]}"; do kill -0 "$pid" 2>/dev/null && alive+=("$pid"); done
  if [ ${#alive[@]} -gt 0 ]; then
    kill -INT "${alive[@]}" 2>/dev/null || true
    sleep 2
    kill -KILL "${alive[@]}" 2>/dev/null && "$venv/bin/fastdds" shm clean >/dev/null 2>&1 || true
  fi
  rm -rf "$work"
}
trap cleanup EXIT
trap 'echo "run_experiment.sh: interrupted" >&2; exit 130' INT TERM

# the nodes, in start order, from the one table of the graph (xy_interfaces_py.topology):
# one line per node: name package executable [its own ROS arguments...]
ros=(--ros-args --params-file "$params")
recorder=""
while read -r name package executable own; do
  extra=()
  [ "$name" = recorder ] && extra=(-p "bag.path:=$bag")
  # shellcheck disable=SC2086  # the node's own arguments are words without spaces
  "$here/ros2_run.sh" "$package" "$executable" "${ros[@]}" $own "${extra[@]}" & pids+=($!)
  [ "$name" = recorder ] && recorder=$!
done < <("$venv/bin/python" -m xy_interfaces_py.topology)
[ -n "$recorder" ] || { echo "run_experiment.sh: the graph has no recorder" >&2; exit 1; }

status=0
wait "$recorder" || status=$?
for pid in "${pids[@]}"; do wait "$pid" || status=$?; done
pids=()
if [ ! -f "$bag/metadata.yaml" ]; then
  echo "run_experiment.sh: no bag was written (exit $status)" >&2; exit 1
fi
"$xyc" score "$bag"
exit "$status"
