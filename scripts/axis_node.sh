#!/usr/bin/env bash
# Start xy_contour_control/axis_node as `ros2 run xy_contour_control axis_node` would; arguments pass through, e.g.
#   scripts/axis_node.sh --ros-args --params-file experiment.yaml -p "axis:='y'" -r __node:=axis_y
exec "$(dirname "${BASH_SOURCE[0]}")/ros2_run.sh" xy_contour_control axis_node "$@"
