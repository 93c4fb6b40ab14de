#!/usr/bin/env bash
# Set everything up and run the main job: the paper's Table 3 experiment (M1, M2, M3 x Cases
# 0, 1, 2 on the four-leaf clover), offline, printed beside the paper's numbers.
set -euo pipefail
root="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
bash "$root/scripts/setup.sh"
mkdir -p "$root/results"
"$root/.venv/bin/xyc" table3 --json "$root/results/table3.json" "$@"
echo "metrics written to results/table3.json" >&2
