#!/usr/bin/env bash
# Create (or refresh) the project's virtual environment in .venv and install the four packages.
#   scripts/setup.sh          run-time dependencies
#   scripts/setup.sh --dev    plus the test and lint tools
# The packages are installed editable: the code under src/ is what runs (an edit needs no
# reinstall), the tests included. What an editable install leaves out, ros2 run's layout, is
# made here: the ament index markers and package.xml under share/, and each executable under
# lib/<package>/.
set -euo pipefail
root="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
venv="${XYC_VENV:-$root/.venv}"
python="${PYTHON:-python3}"
requirements="$root/requirements.txt"
[ "${1:-}" = "--dev" ] && requirements="$root/requirements-dev.txt"
packages=(xy_interfaces_py xy_graph xy_plant_sim xy_contour_control)

if [ ! -x "$venv/bin/python" ]; then
  echo "setup: creating $venv" >&2
  "$python" -m venv "$venv"
fi
export PIP_DISABLE_PIP_VERSION_CHECK=1
# pip is asked again only when what it installs from changed: the requirement files, the
# constraints, the packages' build files, this script or the interpreter (a stamp per file set)
inputs=("$requirements" "$root/requirements.txt" "$root/constraints.txt" "${BASH_SOURCE[0]}")
for package in "${packages[@]}"; do inputs+=("$root/src/$package/setup.py" "$root/src/$package/setup.cfg"); done
stamp="$venv/.xyc-setup-$(basename "$requirements" .txt)"
digest="$( { "$venv/bin/python" -VV; cat "${inputs[@]}"; } | sha256sum | cut -d' ' -f1)"
if [ "$(cat "$stamp" 2>/dev/null)" = "$digest" ]; then
  echo "setup: $(basename "$requirements") and ${packages[*]} up to date" >&2
else
  rm -f "$stamp"
  echo "setup: installing $(basename "$requirements")" >&2
  "$venv/bin/python" -m pip install --quiet -r "$requirements" -c "$root/constraints.txt"
  echo "setup: installing ${packages[*]} (editable)" >&2
  args=()
  for package in "${packages[@]}"; do args+=(-e "$root/src/$package"); done
  "$venv/bin/python" -m pip install --quiet --no-deps --no-build-isolation "${args[@]}"
  echo "$digest" > "$stamp"
fi
# what a copied (non-editable) install of ours left behind in site-packages when pip replaced
# it (numba's caches, which pip does not know of) would shadow the editable packages
site="$("$venv/bin/python" -c 'import sysconfig; print(sysconfig.get_paths()["purelib"])')"
for package in "${packages[@]}"; do
  if [ -d "$site/$package" ] && [ ! -f "$site/$package/__init__.py" ]; then
    rm -rf "${site:?}/$package"
  fi
done
for package in "${packages[@]}"; do
  mkdir -p "$venv/share/ament_index/resource_index/packages" "$venv/share/$package"
  touch "$venv/share/ament_index/resource_index/packages/$package"
  cp "$root/src/$package/package.xml" "$venv/share/$package/package.xml"
done
# ros2 run looks for executables in <prefix>/lib/<package>/ (ament_python puts them there);
# pip puts console scripts in bin/: link them where ros2 run and the ament index expect them.
link() { mkdir -p "$venv/lib/$1"; ln -sf "../../bin/$2" "$venv/lib/$1/$2"; }
link xy_plant_sim plant_node
for exe in trajectory_node coupling_node axis_node recorder; do link xy_contour_control "$exe"; done
echo "setup: ready ($venv)" >&2
