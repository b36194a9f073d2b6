#!/usr/bin/env bash
# Installs the Debian 12 packages the suite builds and tests with. A no-op when all
# are present; runs apt-get (through sudo when not root) only for what is missing.
set -euo pipefail

PACKAGES=(
  build-essential cmake ninja-build ccache pkg-config git
  libeigen3-dev libopencv-dev libopencv-contrib-dev libceres-dev libapriltag-dev
  libaravis-dev libusb-1.0-0-dev libv4l-dev aravis-tools
  libcli11-dev nlohmann-json3-dev libtbb-dev libpng-dev zlib1g-dev
  libgtest-dev libgmock-dev libbenchmark-dev
  clang libclang-rt-14-dev iproute2
  libcpp-httplib-dev nodejs chromium chromium-driver
  liblo-dev liblo-tools
)
if [[ -n "${MOCAP_EXTRA_PACKAGES:-}" ]]; then
  # shellcheck disable=SC2206
  PACKAGES+=(${MOCAP_EXTRA_PACKAGES})
fi

missing=()
for p in "${PACKAGES[@]}"; do
  if ! dpkg-query -W -f='${Status}' "$p" 2>/dev/null | grep -q "install ok installed"; then
    missing+=("$p")
  fi
done
# npm comes with some nodejs builds and is Debian's own package otherwise.
if ! command -v npm >/dev/null 2>&1; then
  missing+=(npm)
fi

if [[ ${#missing[@]} -eq 0 ]]; then
  echo "install-deps: all ${#PACKAGES[@]} packages present"
else
  SUDO=""
  if [[ $(id -u) -ne 0 ]]; then
    SUDO="sudo"
  fi
  echo "install-deps: installing ${missing[*]}"
  $SUDO apt-get update -qq
  DEBIAN_FRONTEND=noninteractive $SUDO apt-get install -y -qq --no-install-recommends "${missing[@]}"
fi

# The viewer page's npm packages (three.js, esbuild, playwright-core), from its lock
# file; skipped when node_modules already matches the lock.
viewer="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)/viewer"
if [[ -f "$viewer/package-lock.json" ]] && command -v npm >/dev/null 2>&1; then
  if [[ ! "$viewer/node_modules/.package-lock.json" -nt "$viewer/package-lock.json" ]]; then
    echo "install-deps: npm ci in viewer/"
    (cd "$viewer" && npm ci --no-audit --no-fund --loglevel=error)
  fi
fi
