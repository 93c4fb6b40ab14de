#!/usr/bin/env bash
# Set everything up and run the main job: the full ROS 2 node graph (one process per node) on
# the default experiment (M3, Case 0, the four-leaf clover, 4 s at 10 kHz), recorded to a bag
# and scored from it. Options pass to run_experiment.sh (e.g. --controller M1 --duration 1).
set -euo pipefail
root="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
bash "$root/scripts/setup.sh"
cd "$root"
bash scripts/run_experiment.sh --bag "runs/$(date +%Y%m%d_%H%M%S)_default" "$@"
