#!/usr/bin/env bash
# Builds and runs every test: the Release build, then the whole suite again under
# AddressSanitizer + UndefinedBehaviorSanitizer. Long runs (label "long") are left out
# unless MOCAP_LONG_TESTS=1; the accuracy runs over whole takes (label "heavy") run in
# the Release stage only.
#   scripts/test.sh [--no-sanitize]
set -euo pipefail
cd "$(dirname "$0")/.."
JOBS=${MOCAP_JOBS:-2}
sanitize=1
for a in "$@"; do
  case "$a" in
    --no-sanitize) sanitize=0 ;;
    *) echo "usage: scripts/test.sh [--no-sanitize]" >&2; exit 2 ;;
  esac
done
exclude=(-LE long)
asan_exclude=(-LE 'long|heavy')
if [[ "${MOCAP_LONG_TESTS:-0}" == 1 ]]; then exclude=(); asan_exclude=(-LE heavy); fi

echo "== Release build and tests"
MOCAP_BUILD_DIR=build scripts/build.sh -DMOCAP_BUILD_TESTS=ON
ctest --test-dir build -j "$JOBS" --output-on-failure --timeout 600 "${exclude[@]}"

if [[ $sanitize == 1 ]]; then
  echo "== ASan + UBSan build and tests"
  # -g1: the line tables the sanitizers' stack traces need; full -g doubles the compile
  # time of the template-heavy files (Eigen decompositions, Ceres autodiff).
  cmake -S . -B build-asan -G Ninja -DCMAKE_BUILD_TYPE=RelWithDebInfo -DMOCAP_SANITIZE=ON \
    -DMOCAP_BUILD_BENCH=OFF -DCMAKE_CXX_FLAGS_RELWITHDEBINFO="-O1 -g1" >/dev/null
  cmake --build build-asan -j "$JOBS"
  ASAN_OPTIONS=detect_leaks=1:abort_on_error=0 UBSAN_OPTIONS=print_stacktrace=1:halt_on_error=1 \
    ctest --test-dir build-asan -j "$JOBS" --output-on-failure --timeout 1200 "${asan_exclude[@]}"
fi
