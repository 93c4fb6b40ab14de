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
"$venv/bin/python" -m pip install --quiet -r "$requirements" -c "$root/constraints.txt"
echo "setup: installing xy_interfaces_py, xy_plant_sim, xy_contour_control" >&2
"$venv/bin/python" -m pip install --quiet --no-deps --no-build-isolation --force-reinstall \
  "$root/src/xy_interfaces_py" "$root/src/xy_plant_sim" "$root/src/xy_contour_control"
# ros2 run looks for executables in <prefix>/lib/<package>/ (ament_python puts them there);
# pip puts console scripts in bin/: link them where ros2 run and the ament index expect them.
link() { mkdir -p "$venv/lib/$1"; ln -sf "../../bin/$2" "$venv/lib/$1/$2"; }
link xy_plant_sim plant_node
for exe in trajectory_node coupling_node axis_node recorder; do link xy_contour_control "$exe"; done
echo "setup: ready ($venv)" >&2
