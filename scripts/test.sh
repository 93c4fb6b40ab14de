#!/usr/bin/env bash
# Set up (with the test tools) and run lint, type check and the test suite.
#   scripts/test.sh           everything (what CI runs, .ci/run)
#   scripts/test.sh --fast    the fast tier: lint, types and every test not marked slow (no
#                             process starts, no fault injection); run it after every edit
# Further arguments go to pytest.
set -euo pipefail
root="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
tier=()
if [ "${1:-}" = "--fast" ]; then tier=(-m "not slow"); shift; fi
bash "$root/scripts/setup.sh" --dev
venv="$root/.venv"
cd "$root"
echo "== ruff" >&2
"$venv/bin/ruff" check src tests benchmarks
echo "== mypy" >&2
"$venv/bin/mypy" src/xy_interfaces_py/xy_interfaces_py src/xy_graph/xy_graph src/xy_plant_sim/xy_plant_sim \
  src/xy_contour_control/xy_contour_control
echo "== pytest" >&2
"$venv/bin/python" -m pytest ${tier[@]+"${tier[@]}"} "$@"
