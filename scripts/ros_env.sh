# Sourced by the node scripts: the environment every ROS process of the project runs with.
# DDS stays on loopback; the domain id is the caller's (ROS_DOMAIN_ID) or a fresh one.
root="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
venv="${XYC_VENV:-$root/.venv}"
export ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST
export ROS_DOMAIN_ID="${ROS_DOMAIN_ID:-$(( (RANDOM % 100) + 1 ))}"
export AMENT_PREFIX_PATH="${AMENT_PREFIX_PATH:-$venv}"
export RMW_IMPLEMENTATION="${RMW_IMPLEMENTATION:-rmw_fastrtps_cpp}"
[ -n "${HOME:-}" ] || export ROS_LOG_DIR="${ROS_LOG_DIR:-/tmp/xyc_ros_log}"
