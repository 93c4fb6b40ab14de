#!/usr/bin/env bash
# Create (or refresh) the project's virtual environment in .venv and install the three packages.
#   scripts/setup.sh          run-time dependencies
#   scripts/setup.sh --dev    plus the test and lint tools
set -euo pipefail
root="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
venv="${XYC_VENV:-$root/.venv}"
python="${PYTHON:-python3}"
requirements="$root/requirements.txt"
[ "${1:-}" = "--dev" ] && requirements="$root/requirements-dev.txt"

if [ ! -x "$venv/bin/python" ]; then
  echo "setup: creating $venv" >&2
  "$python" -m venv "$venv"
fi
export PIP_DISABLE_PIP_VERSION_CHECK=1
echo "setup: installing $(basename "$requirements")" >&2
"$venv/bin/python" -m pip install --quiet -r "$requirements"
echo "setup: installing xy_interfaces_py, xy_plant_sim, xy_contour_control" >&2
"$venv/bin/python" -m pip install --quiet --no-deps --no-build-isolation --force-reinstall \
  "$root/src/xy_interfaces_py" "$root/src/xy_plant_sim" "$root/src/xy_contour_control"
echo "setup: ready ($venv)" >&2
