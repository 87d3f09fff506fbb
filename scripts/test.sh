#!/usr/bin/env bash
# Builds (if needed) and runs the whole test suite through ctest.
set -euo pipefail
cd "$(dirname "$0")/.."
bash scripts/build.sh
export SUMO_HOME=${SUMO_HOME:-/usr/share/sumo}
cd "${BUILD_DIR:-build}"
ctest --output-on-failure -j"${JOBS:-2}"
