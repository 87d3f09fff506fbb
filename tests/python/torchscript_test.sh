#!/usr/bin/env bash
# TorchScript contract and the Python path, end to end (ctest runs each part).
#   torchscript_test.sh IAKNN WORKDIR data      generate the smoke suite's data
#   torchscript_test.sh IAKNN WORKDIR cv        Python CV == built-in cv (offline and online) to 1e-6
#   torchscript_test.sh IAKNN WORKDIR example   train, export and run online as README shows
set -euo pipefail
IAKNN=$1 WORK=$2 PART=$3
ROOT=$(cd "$(dirname "$0")/../.." && pwd)
PY=/usr/bin/python3  # Debian's python3-torch and python3-h5py live here
EX=$ROOT/examples/python
mkdir -p "$WORK"
cd "$WORK"
case $PART in
  data)
    rm -rf smoke-data
    "$IAKNN" generate --suite "$ROOT/scenarios/suites/smoke.yaml" --out smoke-data
    ;;
  cv)
    $PY "$EX/export.py" --cv --out cv.ts
    "$IAKNN" evaluate --data smoke-data/test.h5 --model cv --model cv.ts --out ev-cv > ev-cv.log
    $PY "$ROOT/tests/python/compare_metrics.py" ev-cv/metrics.json cv cv-python 1e-6
    # evaluate states each model's speed.
    $PY -c 'import json, sys; m = json.load(open("ev-cv/metrics.json"))["models"]
for n in ("cv", "cv-python"):
    t = m[n]["timing"]
    assert t["windows_per_s"] > 0 and 0 <= t["inference_s"] <= t["wall_s"], (n, t)'
    grep -q "cv-python: 2042 windows in .* windows/s" ev-cv.log
    "$IAKNN" run --scenario us101-moderate --warmup 60 --duration 20 --model cv --model cv.ts --out run-cv --quiet \
      --metrics-only > run-cv.log
    $PY "$ROOT/tests/python/compare_metrics.py" run-cv/metrics.json cv cv-python 1e-6
    # A suite file names the module relative to itself.
    mkdir -p suite-files
    cp cv.ts suite-files/
    cat > suite-files/ts.yaml <<'YAML'
name: torchscript
scenarios: [us101-moderate]
seeds: [1]
sensor_profiles: [ngsim-like]
noise_scales: [1.0]
warmup_s: 60
duration_s: 20
models: [cv, cv.ts]
YAML
    rm -rf suite-cv
    "$IAKNN" suite --suite suite-files/ts.yaml --out suite-cv > suite-cv.log
    $PY "$ROOT/tests/python/compare_metrics.py" suite-cv/cells/*/metrics.json cv cv-python 1e-6
    ;;
  example)
    $PY "$EX/train.py" --data smoke-data --out my_model.pt --epochs 4 --seed 1 | tee train.log
    # It learned: validation RMSE after the last epoch is below the first's.
    first=$(grep -m1 -o 'val rmse [0-9.]*' train.log | awk '{print $3}')
    last=$(grep -o 'val rmse [0-9.]*' train.log | tail -1 | awk '{print $3}')
    awk -v f="$first" -v l="$last" 'BEGIN { if (!(l < f)) { print "val rmse did not fall: " f " -> " l; exit 1 } }'
    $PY "$EX/export.py" --weights my_model.pt --out my.ts
    "$IAKNN" check-model my.ts
    IAKNN=$IAKNN bash "$EX/run_online.sh" my.ts online --warmup 60 --duration 20 --quiet > online.log
    $PY - <<'PY'
import json, math
m = json.load(open("online/metrics.json"))["models"]
assert set(m) == {"my-gru", "iaknn-k5", "cv"}, sorted(m)
for name, v in m.items():
    r = v["host"]["rmse_m"]["5"]
    assert v["host"]["predictions"] > 0 and math.isfinite(r), (name, v["host"])
    print(f"{name}: host RMSE 5 s {r:.3f} m over {v['host']['predictions']} predictions")
PY
    test -s online/predictions.h5
    ;;
  *) echo "unknown part $PART" >&2; exit 2 ;;
esac
