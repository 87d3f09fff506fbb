#!/usr/bin/env bash
# Builds (if needed) and runs the whole test suite through ctest.
#   scripts/test.sh              the normal build in build/
#   scripts/test.sh --sanitize   an AddressSanitizer + UBSan build in build-asan/
set -euo pipefail
cd "$(dirname "$0")/.."
export SUMO_HOME=${SUMO_HOME:-/usr/share/sumo}
if [ "${1:-}" = "--sanitize" ]; then
  bash scripts/install-deps.sh
  BUILD_DIR=${BUILD_DIR:-build-asan}
  cmake -S . -B "$BUILD_DIR" -DCMAKE_BUILD_TYPE=RelWithDebInfo -DIAKNN_SANITIZE=ON -DIAKNN_BUILD_BENCH=OFF \
    -DCMAKE_CXX_COMPILER_LAUNCHER=ccache >/dev/null
  cmake --build "$BUILD_DIR" -j"${JOBS:-2}"
  supp="$PWD/tests/sanitizers"
  # Every report fails the run; only third-party code is suppressed (see the files).
  export ASAN_OPTIONS="detect_leaks=1:abort_on_error=0:halt_on_error=1:detect_odr_violation=0:suppressions=$supp/asan.supp"
  export LSAN_OPTIONS="suppressions=$supp/lsan.supp:print_suppressions=0"
  export UBSAN_OPTIONS="print_stacktrace=1:halt_on_error=1:suppressions=$supp/ubsan.supp"
  cd "$BUILD_DIR"
  # Instrumented code runs 2-3x slower than the normal build.
  exec ctest --output-on-failure -j"${JOBS:-2}" --timeout 3600
fi
bash scripts/build.sh
cd "${BUILD_DIR:-build}"
ctest --output-on-failure -j"${JOBS:-2}"
