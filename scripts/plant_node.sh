#!/usr/bin/env bash
# Start xy_plant_sim/plant_node as `ros2 run xy_plant_sim plant_node` would; arguments pass through, e.g.
#   scripts/plant_node.sh --ros-args --params-file experiment.yaml
exec "$(dirname "${BASH_SOURCE[0]}")/ros2_run.sh" xy_plant_sim plant_node "$@"
