#!/usr/bin/env bash
# ros2_run.sh PACKAGE EXECUTABLE [ARGS...]: what `ros2 run` does (ros2cli is not installable
# from the wheels): find <prefix>/lib/PACKAGE/EXECUTABLE through the ament index and exec it.
set -euo pipefail
source "$(dirname "${BASH_SOURCE[0]}")/ros_env.sh"
[ $# -ge 2 ] || { echo "usage: ros2_run.sh PACKAGE EXECUTABLE [ARGS...]" >&2; exit 2; }
package="$1"; executable="$2"; shift 2
IFS=: read -r -a prefixes <<< "$AMENT_PREFIX_PATH"
for prefix in "${prefixes[@]}"; do
  if [ -f "$prefix/share/ament_index/resource_index/packages/$package" ]; then
    exe="$prefix/lib/$package/$executable"
    [ -x "$exe" ] || { echo "ros2_run.sh: no executable '$executable' in $package" >&2; exit 1; }
    exec "$exe" "$@"
  fi
done
echo "ros2_run.sh: package '$package' not found (AMENT_PREFIX_PATH=$AMENT_PREFIX_PATH); run scripts/setup.sh" >&2
exit 1
