#!/usr/bin/env bash
# The main job on a fresh machine: install what is missing, build, then run
# the online loop on the US-101 moderate preset for three simulated minutes:
# the shipped IaKNN, CS-LSTM and CV predict every eligible vehicle once a
# second from ngsim-like noisy observations and are scored against SUMO's
# future. Prints the metrics table and where the report is.
# Extra arguments go to `iaknn run` (e.g. --video, --duration 60).
set -euo pipefail
cd "$(dirname "$0")/.."
bash scripts/build.sh
export SUMO_HOME=${SUMO_HOME:-/usr/share/sumo}
OUT=${OUT:-runs/main}
# Three simulated minutes unless the caller gives its own --duration.
DURATION=(--duration 180)
for a in "$@"; do [[ $a == --duration || $a == --duration=* ]] && DURATION=(); done
build/apps/iaknn run --scenario us101-moderate --model iaknn --model cs-lstm --model cv \
  "${DURATION[@]}" --out "$OUT" "$@"
