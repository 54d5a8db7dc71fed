#!/usr/bin/env bash
# Installs the Debian packages tprobe needs, if any are missing. Idempotent and quick when
# everything is there (one dpkg-query, no network).
set -euo pipefail
root="$(cd "$(dirname "$0")/.." && pwd)"
packages=(
  build-essential cmake
  libembree-dev libopenvdb-dev libnanovdb-dev libboost-iostreams-dev libopenvdb-tools
  libopenexr-dev libimath-dev libglm-dev libtbb-dev catch2
  nlohmann-json3-dev libcli11-dev libtinyobjloader-dev libtinygltf-dev libstb-dev libzstd-dev
  glslang-tools mesa-vulkan-drivers libvulkan-dev libopenmpi-dev openmpi-bin python3 clang-format nodejs
  chromium
)
missing=()
for p in "${packages[@]}"; do
  if ! dpkg-query -W -f='${Status}' "$p" 2>/dev/null | grep -q "install ok installed"; then
    missing+=("$p")
  fi
done
if [ ${#missing[@]} -gt 0 ]; then
  echo "setup: installing ${missing[*]}"
  SUDO=""
  [ "$(id -u)" -ne 0 ] && SUDO="sudo"
  $SUDO apt-get update -qq
  DEBIAN_FRONTEND=noninteractive $SUDO apt-get install -y -qq --no-install-recommends "${missing[@]}" >/dev/null
fi
# npm, where the nodejs package does not bring its own (Debian's splits it out).
if ! command -v npm >/dev/null 2>&1; then
  SUDO=""
  [ "$(id -u)" -ne 0 ] && SUDO="sudo"
  $SUDO apt-get update -qq
  DEBIAN_FRONTEND=noninteractive $SUDO apt-get install -y -qq --no-install-recommends npm >/dev/null
fi
# The JavaScript the viewer serves (viewer/: three.js) and the tests run (tests/node/: three.js and
# Playwright, which drives Debian's Chromium), exactly as each package-lock.json pins it.
for node_dir in "$root/viewer" "$root/tests/node"; do
  if [ ! -f "$node_dir/node_modules/.package-lock.json" ] || [ "$node_dir/package-lock.json" -nt "$node_dir/node_modules/.package-lock.json" ]; then
    echo "setup: installing ${node_dir#"$root"/}'s packages (npm ci)"
    npm ci --prefix "$node_dir" --no-audit --no-fund --loglevel=error >/dev/null
  fi
done
