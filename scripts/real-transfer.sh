#!/usr/bin/env bash
# The README's "On real traffic" table: every learned model trained on SUMO
# only (the shipped weights), on real NGSIM only, and on SUMO then
# fine-tuned on real, scored with CV on real vehicles that none of them saw.
#
# The shared US-101 subset is split by vehicle with seed 1: test 20 % (the
# held-out vehicles of `iaknn calibrate --holdout 0.2 --holdout-seed 1`),
# val 10 % (early stopping), train 70 %. Every host sees the file's
# vehicles, as a sensor would, with the other vehicles' futures masked
# (--neighbours all), but the training and validation hosts never see a
# test vehicle (--hide test): their windows are as full as the test ones
# less the held-out fifth. Fine-tuning also runs on 10 % and 30 % of the
# training vehicles (train=0.07 and 0.21: the first vehicles of train=0.7;
# the rest of each file is written as rest.h5, hidden too, and not used).
# Real-only models train on windows half of which are mirrored laterally
# (train --augment mirror: 3 % better at 5 s for IaKNN on the validation
# vehicles over three seeds); fine-tunes do not.
# One thread per training, two side by side; 30 min on 2 cores (an hour with other work beside it).
#   bash scripts/real-transfer.sh            # writes runs/real-transfer
set -euo pipefail
cd "$(dirname "$0")/.."
B=${IAKNN:-build/apps/iaknn}
REAL=${REAL:-../shared/data/ngsim/us101-0750am-subset.csv}
OUT=${OUT:-runs/real-transfer}
SEED=${SEED:-1}
EPOCHS=${EPOCHS:-8}        # real only
TUNE_EPOCHS=${TUNE_EPOCHS:-4}
TUNE_LR=${TUNE_LR:-3e-4}
AUGMENT=${AUGMENT:-mirror}          # real only: half the windows reflected laterally
TUNE_AUGMENT=${TUNE_AUGMENT:-none}  # fine-tuning
mkdir -p "$OUT"
split() {  # dir shares cadence [--hide parts]
  [ -f "$OUT/$1/dataset.json" ] ||
    $B ngsim-windows --input "$REAL" --out "$OUT/$1" --split "$2" --neighbours all \
      --seed "$SEED" --cadence-frames "$3" "${@:4}" > "$OUT/$1.log"
}
split data "test=0.2,val=0.1,train=0.7" 2 --hide test
split data30 "test=0.2,val=0.1,train=0.21,rest=0.49" 2 --hide test,rest
split data10 "test=0.2,val=0.1,train=0.07,rest=0.63" 2 --hide test,rest
split held "test=0.2,rest=0.8" 10
LAYER=(--state-correction learned --dropout 0.2 --last-step-weight 1 --filter-steps 5)
flags() {  # the shipped recipe's flags of a model (scripts/train-models.sh)
  case $1 in
    iaknn) echo "${LAYER[*]} --nll-weight 1 --noise-input innovation" ;;
    iaknn-nofl) echo "${LAYER[*]}" ;;
    *) echo "" ;;
  esac
}
fit() {  # name model data [flags...]
  local name=$1 model=$2 data=$3
  shift 3
  [ -f "$OUT/$name.pt" ] && return
  $B train --model "$model" --data "$OUT/$data" --out "$OUT/$name.pt" --seed "$SEED" \
    --threads 1 --patience 3 "$@" > "$OUT/$name.train.log" 2>&1
}
real() { fit "$1-real" "$1" data --epochs "$EPOCHS" --augment "$AUGMENT" $(flags "$1"); }
tune() {
  fit "$1-ft$2" "$1" "$3" --init "$1" --epochs "$TUNE_EPOCHS" --lr "$TUNE_LR" --augment "$TUNE_AUGMENT"
}
{ real cs-lstm && tune iaknn 10 data10 && tune iaknn 30 data30 && tune iaknn-nofl "" data; } &
lane=$!
real iaknn
real iaknn-nofl
real s-lstm
tune iaknn "" data
tune cs-lstm "" data
tune s-lstm "" data
wait "$lane"
MODELS=(--model cv)
for m in iaknn iaknn-nofl cs-lstm s-lstm; do
  MODELS+=(--model "$m=$m" --model "$m-real=$OUT/$m-real.pt" --model "$m-ft=$OUT/$m-ft.pt")
done
MODELS+=(--model "iaknn-ft10=$OUT/iaknn-ft10.pt" --model "iaknn-ft30=$OUT/iaknn-ft30.pt")
$B evaluate --data "$OUT/held/test.h5" --out "$OUT/eval" "${MODELS[@]}"
# One plot per model of RMSE against horizon for the three regimes (and the
# 10 % / 30 % fine-tunes for IaKNN): $OUT/eval-MODEL/rmse.png.
for m in iaknn iaknn-nofl cs-lstm s-lstm; do
  extra=()
  [ "$m" = iaknn ] && extra=(--model "iaknn-ft10=$OUT/iaknn-ft10.pt" --model "iaknn-ft30=$OUT/iaknn-ft30.pt")
  $B evaluate --data "$OUT/held/test.h5" --out "$OUT/eval-$m" --model cv --model "$m-sumo=$m" \
    --model "$m-real=$OUT/$m-real.pt" --model "$m-ft=$OUT/$m-ft.pt" "${extra[@]}" > /dev/null
done
