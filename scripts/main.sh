#!/usr/bin/env bash
# The main job on a fresh machine: set up, build, then simulate the US-101
# moderate preset and print its summary.
set -euo pipefail
cd "$(dirname "$0")/.."
bash scripts/build.sh
export SUMO_HOME=${SUMO_HOME:-/usr/share/sumo}
OUT=${OUT:-runs/us101-moderate}
build/apps/iaknn simulate --scenario us101-moderate --out "$OUT" "$@"
echo "report: $OUT/summary.json, trajectories: $OUT/trajectories.csv"
