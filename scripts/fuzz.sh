#!/usr/bin/env bash
# Builds the libFuzzer targets with clang in build-fuzz/ and runs each on its
# checked-in corpus (tests/fuzz/corpus/TARGET; new inputs go to
# build-fuzz/fuzz-corpus/TARGET, findings to build-fuzz/fuzz-artifacts/).
#   scripts/fuzz.sh [SECONDS_PER_TARGET] [TARGET...]     (default 30 s, all six)
# Exits non-zero on the first crash, leak, timeout or sanitizer report.
set -euo pipefail
cd "$(dirname "$0")/.."
SECS=${1:-30}
shift || true
TARGETS=("$@")
[ ${#TARGETS[@]} -gt 0 ] || TARGETS=(ngsim scenario suite network dataset checkpoint)
BUILD_DIR=${BUILD_DIR:-build-fuzz}
export SUMO_HOME=${SUMO_HOME:-/usr/share/sumo}
CC=clang CXX=clang++ cmake -S . -B "$BUILD_DIR" -DCMAKE_BUILD_TYPE=RelWithDebInfo -DIAKNN_FUZZ=ON \
  -DCMAKE_CXX_COMPILER_LAUNCHER=ccache >/dev/null
cmake --build "$BUILD_DIR" -j"${JOBS:-2}" --target $(printf 'fuzz_%s ' "${TARGETS[@]}")
supp="$PWD/tests/sanitizers"
# Full malloc stacks, so that the leak suppressions match frames inside
# uninstrumented libraries (built without frame pointers). HDF5 asks malloc
# for sizes read from a corrupt file (terabytes) and handles the NULL that
# glibc returns: ASan returns NULL too instead of reporting, and libFuzzer's
# per-malloc limit is lifted; -rss_limit_mb still catches real growth.
export ASAN_OPTIONS="detect_odr_violation=0:fast_unwind_on_malloc=0:allocator_may_return_null=1:suppressions=$supp/asan.supp"
export LSAN_OPTIONS="suppressions=$supp/lsan.supp:print_suppressions=0"
export UBSAN_OPTIONS="print_stacktrace=1:halt_on_error=1:suppressions=$supp/ubsan.supp"
for t in "${TARGETS[@]}"; do
  work="$BUILD_DIR/fuzz-corpus/$t"
  mkdir -p "$work" "$BUILD_DIR/fuzz-artifacts"
  echo "fuzz: $t for ${SECS} s"
  log="$BUILD_DIR/fuzz-artifacts/$t.log"
  rc=0
  "$BUILD_DIR/tests/fuzz/fuzz_$t" "$work" "tests/fuzz/corpus/$t" -max_total_time="$SECS" -timeout=20 \
    -rss_limit_mb=3072 -malloc_limit_mb=1048576 -print_final_stats=1 -artifact_prefix="$BUILD_DIR/fuzz-artifacts/$t-" >"$log" 2>&1 || rc=$?
  grep -E "stat::number_of_executed_units|stat::peak_rss_mb|^SUMMARY|ERROR: libFuzzer|^==[0-9]+==ERROR" "$log" || true
  if [ "$rc" -ne 0 ]; then
    tail -n 40 "$log"
    echo "fuzz: $t found a problem (exit $rc; input and log in $BUILD_DIR/fuzz-artifacts/)"
    exit 1
  fi
done
