#!/usr/bin/env bash
# Start xy_contour_control/trajectory_node as `ros2 run xy_contour_control trajectory_node` would; arguments pass through, e.g.
#   scripts/trajectory_node.sh --ros-args --params-file experiment.yaml
exec "$(dirname "${BASH_SOURCE[0]}")/ros2_run.sh" xy_contour_control trajectory_node "$@"
