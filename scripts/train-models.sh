#!/usr/bin/env bash
# Reproduces the shipped weights in models/: generates the calibrated
# training mix (calibrated-mix.yaml: the three calibrated US-101 periods and
# the default suite's six presets, every vehicle's ngsim-like error scaled
# by its own factor in [0, 4], every host's coverage drawn in [0.1, 1]),
# trains every model on all of its training windows against the future as
# the sensor reported it (--target observed: what a real file's targets
# are; docs/models.md, "Where the first second goes"), one thread each
# (bit-reproducible for the seed; two trainings run side by side on a
# 2-core machine), fits CV-KF, evaluates all of them on the mix's test
# split into models/eval-test, and writes models/manifest.json (command,
# seed, data card and SHA-256 of every checkpoint;
# tests/apps/models_test.cpp checks it against the files and the training
# logs). About 90 minutes on 2 cores (CS-LSTM alone takes an hour).
set -euo pipefail
cd "$(dirname "$0")/.."
B=${IAKNN:-build/apps/iaknn}  # IAKNN: another binary (a copy, so a rebuild cannot change it mid-run)
DATA=${DATA:-runs/data-cmix}
SUITE=${SUITE:-scenarios/suites/calibrated-mix.yaml}
TARGET=${TARGET:-observed}  # what the learned models' loss compares with: observed | truth
SEED=${SEED:-1}
MAXW=${MAXW:-0}          # training windows per model (deterministic subsample of train.h5; 0 = all)
EPOCHS=${EPOCHS:-8}
mkdir -p models
[ -f "$DATA/train.h5" ] || $B generate --suite "$SUITE" --out "$DATA" --jobs 2
# RESUME=1 keeps every model whose training log ends by writing its file
# (training is bit-reproducible, so a finished model would come out the same)
# and continues an interrupted one from the state its last epoch left
# (models/NAME.pt.state, `iaknn train --resume`), appending to its log.
done_before() { [ -n "${RESUME:-}" ] && tail -n1 "models/$1.train.log" 2>/dev/null | grep -q "wrote models/$1\.$2\$"; }
train() {  # model epochs [extra flags]
  local m=$1 e=$2
  shift 2
  if done_before "$m" pt; then echo "train-models: $m kept (RESUME)"; return; fi
  if [ -n "${RESUME:-}" ] && [ -f "models/$m.pt.state" ]; then
    echo "train-models: $m continues from models/$m.pt.state (RESUME)"
    $B train --model "$m" --data "$DATA" --out "models/$m.pt" --seed "$SEED" --epochs "$e" \
      --threads 1 --max-train-windows "$MAXW" --patience 3 --target "$TARGET" \
      --resume "models/$m.pt.state" "$@" \
      >> "models/$m.train.log" 2>&1
    return
  fi
  $B train --model "$m" --data "$DATA" --out "models/$m.pt" --seed "$SEED" --epochs "$e" \
    --threads 1 --max-train-windows "$MAXW" --patience 3 --target "$TARGET" "$@" \
    > "models/$m.train.log" 2>&1
}
# IaKNN and its no-filter variant share the interaction layer (learned
# start-state correction, dropout 0.2), the last-step loss weight, and
# decode and filter only the last 5 of the 20 history frames; IaKNN adds the Gaussian NLL
# of its filter covariance and lets LSTM_R read the innovations (README,
# "What we tried", "Does the filter adapt"). Two lanes of about equal
# length, one per core.
IAKNN_LAYER=(--state-correction learned --dropout 0.2 --last-step-weight 1 --filter-steps 5)
{ train cs-lstm "$EPOCHS" && train iaknn-nofl "$EPOCHS" "${IAKNN_LAYER[@]}"; } &
lane_a=$!
train iaknn "$EPOCHS" "${IAKNN_LAYER[@]}" --nll-weight 1 --noise-input innovation
train s-lstm "$EPOCHS"
train v-lstm "$EPOCHS"
wait "$lane_a"
done_before cv-kf json ||
  $B train --model cv-kf --data "$DATA" --out models/cv-kf.json --max-train-windows "$MAXW" > models/cv-kf.train.log 2>&1
manifest() {  # JSON of what this script made, written last (atomically)
  local sep="" f
  {
    printf '{\n  "command": "bash scripts/train-models.sh",\n  "seed": %s,\n' "$SEED"
    printf '  "max_train_windows": %s,\n  "epochs": %s,\n  "target": "%s",\n' "$MAXW" "$EPOCHS" "$TARGET"
    printf '  "software_version": "%s",\n' "$($B version | head -n1)"
    printf '  "data": {"dir": "%s", "card_sha256": "%s", "card": %s},\n' "$DATA" \
      "$(sha256sum "$DATA/dataset.json" | cut -d' ' -f1)" "$(tr -d '\n' < "$DATA/dataset.json")"
    printf '  "models": ['
    for f in iaknn.pt iaknn-nofl.pt cs-lstm.pt s-lstm.pt v-lstm.pt cv-kf.json; do
      printf '%s\n    {"file": "models/%s", "sha256": "%s", "train_log": "models/%s.train.log"}' \
        "$sep" "$f" "$(sha256sum "models/$f" | cut -d' ' -f1)" "${f%.*}"
      sep=","
    done
    printf '\n  ]\n}\n'
  } > models/manifest.json.tmp
  mv models/manifest.json.tmp models/manifest.json
}
$B evaluate --data "$DATA/test.h5" --out models/eval-test \
  --model models/iaknn.pt --model models/iaknn-nofl.pt --model models/cs-lstm.pt \
  --model models/s-lstm.pt --model models/v-lstm.pt --model models/cv-kf.json --model cv-ls --model cv
manifest
