#!/usr/bin/env bash
# Set up (with the test tools) and run lint, type check and the test suite.
set -euo pipefail
root="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
bash "$root/scripts/setup.sh" --dev
venv="$root/.venv"
cd "$root"
echo "== ruff" >&2
"$venv/bin/ruff" check src tests benchmarks
echo "== mypy" >&2
"$venv/bin/mypy" src/xy_interfaces_py/xy_interfaces_py src/xy_graph/xy_graph src/xy_plant_sim/xy_plant_sim \
  src/xy_contour_control/xy_contour_control
echo "== pytest" >&2
"$venv/bin/python" -m pytest "$@"
