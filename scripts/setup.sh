#!/usr/bin/env bash
# Installs the Debian packages tprobe needs, if any are missing. Idempotent and quick when
# everything is there (one dpkg-query, no network).
set -euo pipefail
packages=(
  build-essential cmake
  libembree-dev libopenvdb-dev libnanovdb-dev libboost-iostreams-dev libopenvdb-tools
  libopenexr-dev libimath-dev libglm-dev libtbb-dev catch2
  nlohmann-json3-dev libcli11-dev libtinyobjloader-dev libtinygltf-dev libstb-dev
  glslang-tools mesa-vulkan-drivers libvulkan-dev libopenmpi-dev openmpi-bin python3 clang-format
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
