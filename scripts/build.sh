#!/usr/bin/env bash
# Configures and builds the suite (Release) into build/ with two jobs.
#   scripts/build.sh [extra cmake -D options]
set -euo pipefail
cd "$(dirname "$0")/.."
BUILD_DIR=${MOCAP_BUILD_DIR:-build}
JOBS=${MOCAP_JOBS:-2}
cmake -S . -B "$BUILD_DIR" -G Ninja -DCMAKE_BUILD_TYPE=Release "$@" >/dev/null
cmake --build "$BUILD_DIR" -j "$JOBS"
