#!/usr/bin/env bash
# Runs an exported model online beside the shipped IaKNN and constant
# velocity, scored against SUMO's future ground truth.
#   bash examples/python/run_online.sh my.ts runs/my-online [extra iaknn run flags]
set -euo pipefail
TS=${1:?usage: run_online.sh MODEL.ts OUT_DIR [iaknn run flags...]}
OUT=${2:?usage: run_online.sh MODEL.ts OUT_DIR [iaknn run flags...]}
shift 2
ROOT=$(cd "$(dirname "$0")/../.." && pwd)
IAKNN=${IAKNN:-$ROOT/build/apps/iaknn}
"$IAKNN" run --scenario us101-moderate --model "$TS" --model iaknn --model cv --out "$OUT" "$@"
