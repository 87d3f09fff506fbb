#!/usr/bin/env bash
# The tests that feed untrusted input (NGSIM files, datasets, HDF5 tables,
# checksums, scenarios, suites, network folders, and the command line's
# refusals) under AddressSanitizer + UndefinedBehaviorSanitizer: built in the
# fuzz build (build-fuzz/, clang; its libraries are the fuzz targets'), run
# against that build's `iaknn`. CI runs it; the whole suite under the
# sanitizers stays `bash scripts/test.sh --sanitize`.
#   scripts/sanitize-inputs.sh [GTEST_FILTER]
set -euo pipefail
cd "$(dirname "$0")/.."
BUILD_DIR=${BUILD_DIR:-build-fuzz}
export SUMO_HOME=${SUMO_HOME:-/usr/share/sumo}
# The readers and loaders in-process, and the CLI tests that refuse bad
# input through the sanitized binary (none that simulates for minutes or runs
# a model: those stay in the full sanitized suite).
FILTER=${1:-"Ngsim*:Dataset.*:DatasetIntegrity.*:DatasetWriter.*:H5Table*:Checksum*:AtomicFile*:Scenario*:Suite.*:NetworkDescriptor*:CurveNetwork*:Cli.BadScenario*:Cli.AbsurdScenarios*:Cli.RealNgsim*:Cli.Inspect*:Cli.UnknownPreset*:Cli.MissingNetworkFile*:Cli.UnknownSubcommand*:Cli.SlurmWithoutSbatch*:Cli.SumoInputs*"}
CC=clang CXX=clang++ cmake -S . -B "$BUILD_DIR" -DCMAKE_BUILD_TYPE=RelWithDebInfo -DIAKNN_FUZZ=ON \
  -DCMAKE_CXX_COMPILER_LAUNCHER=ccache >/dev/null
cmake --build "$BUILD_DIR" -j"${JOBS:-2}" --target sanitized_input_tests
supp="$PWD/tests/sanitizers"
# Every report fails the run; only third-party code is suppressed (see the files).
export ASAN_OPTIONS="detect_leaks=1:halt_on_error=1:detect_odr_violation=0:fast_unwind_on_malloc=0:suppressions=$supp/asan.supp"
export LSAN_OPTIONS="suppressions=$supp/lsan.supp:print_suppressions=0"
export UBSAN_OPTIONS="print_stacktrace=1:halt_on_error=1:suppressions=$supp/ubsan.supp"
"$BUILD_DIR/tests/fuzz/sanitized_input_tests" --gtest_filter="$FILTER" --gtest_brief=1
