#!/usr/bin/env bash
# Start xy_contour_control/recorder as `ros2 run xy_contour_control recorder` would; arguments pass through, e.g.
#   scripts/recorder.sh --ros-args --params-file experiment.yaml
exec "$(dirname "${BASH_SOURCE[0]}")/ros2_run.sh" xy_contour_control recorder "$@"
