#!/usr/bin/env bash
# A disk that fills up under `generate` and `run`: the command exits 3 with a
# message that says "no space left on the device" and names the file, and no
# output that looks complete (or a temporary file) is left behind. The small
# disk is a tmpfs mounted here, so it needs root (else skipped, code 77).
#   full_disk_test.sh IAKNN WORKDIR
set -euo pipefail
IAKNN=$1 WORK=$2
ROOT=$(cd "$(dirname "$0")/../.." && pwd)
SCENARIO=$ROOT/tests/fixtures/lane1-constant.yaml
SUITE=$ROOT/tests/fixtures/suite-lane1.yaml
if [ "$(id -u)" -ne 0 ]; then
  echo "full_disk_test: skipped (needs root to mount a small tmpfs)"
  exit 77
fi
rm -rf "$WORK"
mkdir -p "$WORK/disk"
cd "$WORK"
if ! mount -t tmpfs -o size=4m tmpfs disk 2> mount.err; then
  echo "full_disk_test: skipped (cannot mount a tmpfs here: $(cat mount.err))"
  exit 77
fi
trap 'cd /; umount "$WORK/disk" 2> /dev/null || true' EXIT

# Leaves FREE_KB of the small disk free (a filler file takes the rest).
leave_free() {
  rm -rf disk/* disk/.[!.]* 2> /dev/null || true
  local avail_kb
  avail_kb=$(df -k --output=avail disk | tail -1)
  fallocate -l $(((avail_kb - $1) * 1024)) disk/filler
}

# Expects exit 3, the message, and nothing complete or temporary in DIR.
expect_full() {
  local what=$1 dir=$2 log=$3 rc=$4
  if [ "$rc" -ne 3 ]; then
    echo "$what: exit $rc on a full disk, expected 3" >&2; cat "$log" >&2; exit 1
  fi
  grep -q "no space left on the device" "$log" || {
    echo "$what: the message does not say the disk is full:" >&2; cat "$log" >&2; exit 1
  }
  grep -q "cannot write .* '$dir" "$log" || {
    echo "$what: the message names no file in $dir:" >&2; cat "$log" >&2; exit 1
  }
  if find "$dir" -name '*.tmp-*' | grep -q .; then
    echo "$what: temporary files left behind:" >&2; find "$dir" -name '*.tmp-*' >&2; exit 1
  fi
}

# generate: the SUMO inputs fit, the run's windows file does not.
leave_free 300
rc=0
"$IAKNN" generate --suite "$SUITE" --out disk/gen --jobs 1 --yes > gen.log 2>&1 || rc=$?
expect_full generate disk/gen gen.log "$rc"
for f in train.h5 val.h5 test.h5 dataset.json; do
  [ ! -e "disk/gen/$f" ] || { echo "generate: $f exists after a full disk" >&2; exit 1; }
done
# Runs that finished before the disk filled are kept for the next call
# (generate resumes): each must be whole, checksum and all.
for f in $(find disk/gen -name '*.h5'); do
  "$IAKNN" verify "$f" > /dev/null || { echo "generate: $f was left incomplete" >&2; exit 1; }
done
grep -m1 "no space left" gen.log
echo "generate: exit 3, the disk and file named, no split or card written, the finished runs whole"

# run: predictions.h5 (a --record full file of ~170 kB) streams until the disk is full.
leave_free 100
rc=0
"$IAKNN" run --scenario "$SCENARIO" --model cv --duration 120 --record full --out disk/run --quiet > run.log 2>&1 || rc=$?
expect_full run disk/run run.log "$rc"
for f in predictions.h5 run.json metrics.json; do
  [ ! -e "disk/run/$f" ] || { echo "run: $f exists after a full disk" >&2; exit 1; }
done
grep -m1 "no space left" run.log
echo "run: exit 3, the disk and file named, no predictions.h5 or run.json left"

# render: a PNG snapshot and an MP4 clip of a finished run onto a full disk.
"$IAKNN" run --scenario "$SCENARIO" --model cv --duration 60 --out full-run --quiet > full-run.log 2>&1
leave_free 8
rc=0
"$IAKNN" render --run full-run --snapshot 80 --out disk/frame.png > png.log 2>&1 || rc=$?
expect_full "render (PNG)" disk png.log "$rc"
[ ! -e disk/frame.png ] || { echo "render: frame.png exists after a full disk" >&2; exit 1; }
leave_free 120
rc=0
"$IAKNN" render --run full-run --out disk/clip.mp4 > mp4.log 2>&1 || rc=$?
expect_full "render (MP4)" disk mp4.log "$rc"
if find disk -name 'clip*' | grep -q .; then
  echo "render: a video was left: $(find disk -name 'clip*')" >&2; exit 1
fi
grep -m1 "no space left" mp4.log
echo "render: PNG and MP4 on a full disk exit 3, named, nothing left"
