#!/usr/bin/env bash
# Set up (with the test tools) and run lint, type check and the test suite.
#   scripts/test.sh           everything (what CI runs, .ci/run): the tests marked alone one
#                             at a time, the rest on two workers
#   scripts/test.sh --fast    the fast tier: lint, types and every test not marked slow (no
#                             process starts, no fault injection), on two workers; run it
#                             after every edit
# Further arguments go to pytest.
set -euo pipefail
root="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
fast=0
if [ "${1:-}" = "--fast" ]; then fast=1; shift; fi
bash "$root/scripts/setup.sh" --dev
venv="$root/.venv"
cd "$root"
echo "== ruff" >&2
"$venv/bin/ruff" check src tests benchmarks examples
echo "== mypy" >&2
"$venv/bin/mypy" src/xy_interfaces_py/xy_interfaces_py src/xy_graph/xy_graph src/xy_plant_sim/xy_plant_sim \
  src/xy_contour_control/xy_contour_control
echo "== pytest" >&2
# two workers (a module's tests stay on one worker, its fixtures made once) for every test
# but those marked alone: they start the graph's processes and hold deadlines, and a second
# test beside one would be load its row did not ask for, so they run one at a time after
if [ "$fast" = 1 ]; then
  exec "$venv/bin/python" -m pytest -m "not slow" -n 2 --dist loadscope "$@"
fi
status=0
# (the slowest tests named at the end of each part: where the suite's time goes)
"$venv/bin/python" -m pytest -m "not alone" -n 2 --dist loadscope --durations=10 "$@" \
  || status=$?
alone=0
"$venv/bin/python" -m pytest -m alone --durations=15 "$@" || alone=$?
# 5: no test of that part was selected (a file of the other part named)
if [ "$status" = 5 ]; then status=$alone; elif [ "$alone" != 5 ] && [ "$alone" != 0 ]; then
  status=$alone; fi
exit "$status"
