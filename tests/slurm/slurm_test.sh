#!/usr/bin/env bash
# `--slurm` for real: a single-node Slurm cluster on localhost
# (scripts/slurm-local.sh) runs the smoke suite and the smoke dataset
# through sbatch. The merged tables must be byte-identical to a local
# `--jobs 2` run and the generated runs to a local `generate`; a shard that
# lost a cell, and a task that failed, are resubmitted alone and resume.
#   slurm_test.sh IAKNN WORKDIR
set -euo pipefail
IAKNN=$1 WORK=$2
ROOT=$(cd "$(dirname "$0")/../.." && pwd)
SUITE=$ROOT/scenarios/suites/smoke.yaml
if [ "$(id -u)" -ne 0 ] || ! command -v sbatch > /dev/null || ! PATH=$PATH:/usr/sbin command -v slurmctld > /dev/null; then
  echo "slurm_test: skipped (needs root and Debian's slurm-wlm and munge: bash scripts/install-deps.sh)"
  exit 77
fi
rm -rf "$WORK"
mkdir -p "$WORK"
cd "$WORK"
trap 'bash "$ROOT/scripts/slurm-local.sh" stop "$WORK/cluster"' EXIT
eval "$(bash "$ROOT/scripts/slurm-local.sh" start "$WORK/cluster")"

# Waits for a job to end; fails unless it COMPLETED.
wait_job() {
  local state=""
  for _ in $(seq 1200); do
    state=$(scontrol show job "$1" -o 2> /dev/null | grep -o 'JobState=[A-Z_]*' | head -1 | cut -d= -f2)
    case $state in
      COMPLETED) return 0 ;;
      FAILED | CANCELLED | TIMEOUT | NODE_FAIL | OUT_OF_MEMORY)
        echo "job $1 ended $state" >&2; return 1 ;;
    esac
    sleep 0.5
  done
  echo "job $1 still $state after 600 s" >&2
  return 1
}
merge_id() { grep -o 'merge job [0-9]*' "$1" | awk '{print $3}'; }
same() {
  for f in results.csv results.json results.md; do
    cmp "$1/$f" "$2/$f" || { echo "$1/$f and $2/$f differ" >&2; exit 1; }
  done
}

MODELS="--model cv --model cv-kf"
# Two shards: shard 1 holds cells 1 and 3 of the suite, shard 2 cell 2.
"$IAKNN" suite --suite "$SUITE" $MODELS --out slurm --slurm --shards 2 | tee submit1.log
grep -q "tasks 1-2 of 1-2" submit1.log
"$IAKNN" suite --suite "$SUITE" $MODELS --out local --jobs 2 > local.log
wait_job "$(merge_id submit1.log)" || { tail -n 5 slurm/slurm/*.log >&2; exit 1; }
same slurm local
echo "suite: merged tables byte-identical to --jobs 2"

# A shard that lost one of its two cells: only it is resubmitted, it keeps
# the finished cell and reruns the other, and the tables are unchanged.
rm "$(ls -d slurm/shards/1/cells/*/ | head -1)run.json"
"$IAKNN" suite --suite "$SUITE" $MODELS --out slurm --slurm --shards 2 | tee submit2.log
grep -q "tasks 1 of 1-2" submit2.log
wait_job "$(merge_id submit2.log)"
grep -q "2 cells in shard 1/2 of 3, 1 already done, 1 to run" slurm/slurm/task-1.log
same slurm local
echo "suite: a resubmitted shard resumed (1 cell kept, 1 rerun) and the tables are unchanged"

# A task that fails (its output directory cannot be created): the merge
# is cancelled, not run on a partial set; after the fix, rerunning the
# command resubmits that task alone and the merge completes.
rm -rf slurm/shards/2
echo "in the way" > slurm/shards/2
"$IAKNN" suite --suite "$SUITE" $MODELS --out slurm --slurm --shards 2 | tee submit3.log
grep -q "tasks 2 of 1-2" submit3.log
array=$(grep -o 'array job [0-9]*' submit3.log | awk '{print $3}')
if wait_job "$array" 2> /dev/null; then echo "the sabotaged task succeeded" >&2; exit 1; fi
for _ in $(seq 120); do
  state=$(scontrol show job "$(merge_id submit3.log)" -o | grep -o 'JobState=[A-Z_]*' | cut -d= -f2)
  [ "$state" = CANCELLED ] && break
  sleep 0.5
done
[ "$state" = CANCELLED ] || { echo "merge after a failed task is $state, not CANCELLED" >&2; exit 1; }
rm slurm/shards/2
"$IAKNN" suite --suite "$SUITE" $MODELS --out slurm --slurm --shards 2 | tee submit4.log
grep -q "tasks 2 of 1-2" submit4.log
wait_job "$(merge_id submit4.log)"
same slurm local
echo "suite: a failed task cancelled the merge; resubmitted alone, it ran and the tables are unchanged"

# Nothing left: the merge alone is submitted.
"$IAKNN" suite --suite "$SUITE" $MODELS --out slurm --slurm --shards 2 | tee submit5.log
grep -q "every shard of iaknn-suite-smoke is finished" submit5.log
wait_job "$(merge_id submit5.log)"

# generate: two shards, then the merge writes the splits.
"$IAKNN" generate --suite "$SUITE" --out gen-slurm --slurm --shards 2 | tee submit6.log
"$IAKNN" generate --suite "$SUITE" --out gen-local --jobs 2 > gen-local.log
wait_job "$(merge_id submit6.log)"
# Each run's file is byte-identical; the splits differ only in the card's
# timing, so their windows are compared through inspect.
for r in gen-local/runs/*.h5; do
  cmp "$r" "gen-slurm/runs/$(basename "$r")"
done
for s in train val test; do
  "$IAKNN" inspect "gen-slurm/$s.h5" | tail -n +2 > "gen-slurm-$s.txt"
  "$IAKNN" inspect "gen-local/$s.h5" | tail -n +2 > "gen-local-$s.txt"
  cmp "gen-slurm-$s.txt" "gen-local-$s.txt"
done
echo "generate: every run byte-identical to a local generate, the same splits"

# An --out path with a space, both quotes, $(...), a backtick and '%': the
# cluster runs the scripts, nothing the path names runs, and the merged tables
# land in that folder, equal to the local run's.
HOSTILE='odd dir $(touch pwned1) "q" '"'s'"' `touch pwned2` %j'
"$IAKNN" suite --suite "$SUITE" $MODELS --out "$HOSTILE" --slurm --shards 2 | tee submit7.log
wait_job "$(merge_id submit7.log)" || { tail -n 5 "$HOSTILE"/slurm/*.log >&2; exit 1; }
same "$HOSTILE" local
for m in pwned1 pwned2; do
  if [ -e "$m" ] || [ -e "/$m" ] || [ -e "$HOSTILE/$m" ]; then echo "the path ran: $m exists" >&2; exit 1; fi
done
[ -s "$HOSTILE/slurm/task-1.log" ] && [ -s "$HOSTILE/slurm/merge.log" ] || { echo "logs not where --out says" >&2; ls -la "$HOSTILE/slurm" >&2; exit 1; }
echo "suite: an --out of spaces, quotes, \$(...), backticks and % ran nothing and wrote where it says"

