#!/usr/bin/env bash
# Run the whole node graph as separate processes (one per node, each started as `ros2 run`
# would), record a bag, wait for the run end, stop everything cleanly and score the bag.
#   scripts/run_experiment.sh [--bag DIR] [--realtime-rate HZ]
#                             [xyc experiment options: --config FILE --controller M3
#                              --case 0 --trajectory clover --duration 4 --set NAME=VALUE ...]
# The domain: ROS_DOMAIN_ID if set (refused when in use), else a free one; either is locked
# for the run (xy_interfaces_py.domains). Node parameters: --set graph.NAME=VALUE.
set -euo pipefail
here="$(cd "$(dirname "${BASH_SOURCE[0]}")" && pwd)"
named_domain="${ROS_DOMAIN_ID:-}"
source "$here/ros_env.sh"
xyc="$venv/bin/xyc"
bag=""
options=()
while [ $# -gt 0 ]; do
  case "$1" in
    --bag) bag="$2"; shift 2 ;;
    --realtime-rate) options+=(--set "graph.realtime_rate_hz=$2"); shift 2 ;;
    *) options+=("$1"); shift ;;
  esac
done
bag="${bag:-runs/$(date +%Y%m%d_%H%M%S)_graph}"
[ ! -e "$bag" ] || { echo "run_experiment.sh: $bag exists already" >&2; exit 3; }
mkdir -p "$(dirname "$bag")"

locks="${TMPDIR:-/tmp}/xy-contour-domains"
mkdir -p "$locks"
if [ -n "$named_domain" ]; then
  "$venv/bin/python" -m xy_interfaces_py.domains "$named_domain" || exit 3
  exec 9>"$locks/$named_domain.lock"
  flock -n 9 || { echo "run_experiment.sh: ROS_DOMAIN_ID $named_domain is taken by another" \
    "run of xy-contour: name another, or none to get a free one" >&2; exit 3; }
  ROS_DOMAIN_ID="$named_domain"
else
  ROS_DOMAIN_ID=""
  for domain in $("$venv/bin/python" -m xy_interfaces_py.domains); do
    exec 9>"$locks/$domain.lock"
    if flock -n 9; then ROS_DOMAIN_ID="$domain"; break; fi
  done
  [ -n "$ROS_DOMAIN_ID" ] || { echo "run_experiment.sh: no free ROS domain" >&2; exit 3; }
fi
export ROS_DOMAIN_ID

pids=()
killed=0
work="$(mktemp -d)"
shm_of() { "$venv/bin/python" -m xy_interfaces_py.domains --shm-of "$@" >> "$work/shm" || true; }
cleanup() {
  local alive=()
  for pid in "${pids[@]}"; do kill -0 "$pid" 2>/dev/null && alive+=("$pid"); done
  if [ ${#alive[@]} -gt 0 ]; then
    kill -INT "${alive[@]}" 2>/dev/null || true
    sleep 2
    shm_of "${alive[@]}"
    kill -KILL "${alive[@]}" 2>/dev/null && killed=1
  fi
  # a process killed by a signal leaves Fast DDS shared-memory files: remove this run's
  touch "$work/shm"
  [ "$killed" = 0 ] || "$venv/bin/python" -m xy_interfaces_py.domains --clean-shm \
    "$ROS_DOMAIN_ID" "$work/shm" || true
  rm -rf "$work"
}
trap cleanup EXIT
trap 'echo "run_experiment.sh: interrupted" >&2; exit 130' INT TERM
params="$work/experiment.yaml"
run_id="r$(od -An -N6 -tx1 /dev/urandom | tr -d ' \n')"
# validates everything first (one clear line); a --set graph.run_id=... of the user's wins
"$xyc" config --set "graph.run_id=$run_id" "${options[@]}" -o "$params"
echo "run_experiment.sh: domain $ROS_DOMAIN_ID, run $run_id, bag $bag" >&2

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

# wait for every node; when one fails, tell the others at once (SIGUSR1: "peer lost", they
# end the run and the recorder drains and closes the bag; SIGUSR2: the recorder is the one
# lost); past the bound, SIGINT
status=0
failed=0
bound=0
ended=0
live=("${pids[@]}")
while [ ${#live[@]} -gt 0 ]; do
  next=()
  for pid in "${live[@]}"; do
    if kill -0 "$pid" 2>/dev/null; then next+=("$pid"); continue; fi
    code=0; wait "$pid" || code=$?
    # a node killed by a signal is a lost peer: the run's exit is 4, as for any fault
    if [ "$code" -gt 128 ]; then killed=1; code=4; fi
    if [ "$code" -ne 0 ] && [ "$status" -eq 0 ]; then
      status=$code; failed=1
      lost=USR1; [ "$pid" = "$recorder" ] && lost=USR2  # USR2: nobody waits for the bag
    fi
    [ "$code" -eq 0 ] && [ "$ended" -eq 0 ] && ended=1  # the run is over, its bag closed
  done
  live=(${next[@]+"${next[@]}"})
  if [ "$failed" = 0 ] && [ "$ended" -gt 0 ] && [ ${#live[@]} -gt 0 ]; then
    # the others follow within the same bound; one that hangs at its exit is killed
    ended=$((ended + 1))
    if [ "$ended" -gt 120 ]; then
      echo "run_experiment.sh: warning: a node did not exit within 12 s of the run's end:" \
        "killed it (the run was over)" >&2
      shm_of "${live[@]}"
      for pid in "${live[@]}"; do [ "$pid" = "$recorder" ] && status=4; done  # bag unclosed?
      kill -KILL "${live[@]}" 2>/dev/null && killed=1
      wait "${live[@]}" 2>/dev/null || true
      live=()
    fi
  fi
  if [ "$failed" = 1 ] && [ ${#live[@]} -gt 0 ]; then
    echo "run_experiment.sh: a node exited $status; ending the run" >&2
    shm_of "${live[@]}"
    kill "-$lost" "${live[@]}" 2>/dev/null || true
    failed=2
  fi
  if [ "$failed" = 2 ] && [ ${#live[@]} -gt 0 ]; then
    bound=$((bound + 1))
    # the close timeout (graph.close_timeout_s, 10 s) and the stop's grace, with a margin
    [ "$bound" -lt 120 ] || { kill -INT "${live[@]}" 2>/dev/null || true; failed=3; }
  fi
  sleep 0.1
done
pids=()
if [ ! -f "$bag/metadata.yaml" ]; then
  mcap="$bag/$(basename "$bag").mcap"
  if [ -s "$mcap" ]; then
    # the recorder died before it closed the bag: score what survived
    echo "run_experiment.sh: the recorder did not close $bag (exit $status); scoring what" \
      "survived in $mcap (xyc bag recover $mcap --out DIR writes a complete bag of it)" >&2
    "$xyc" score "$mcap" || true
  else
    echo "run_experiment.sh: no bag was written (exit $status)" >&2
  fi
  [ "$status" -ne 0 ] && exit "$status"
  exit 1
fi
scored=0
"$xyc" score "$bag" || scored=$?
# the run's code (0, 4: tripped/aborted/peer lost, 2/3/5: refused at start), else the score's
[ "$status" -ne 0 ] && exit "$status"
exit "$scored"
