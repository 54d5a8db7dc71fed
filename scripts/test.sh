#!/usr/bin/env bash
# The README's test command: install what is missing, build, run every test.
set -euo pipefail
root="$(cd "$(dirname "$0")/.." && pwd)"
"$root/scripts/setup.sh"
"$root/scripts/build.sh" "$root/build"
cd "$root/build"
# setup.sh installed Mesa's lavapipe, OpenMPI and Node.js with tests/node's packages: the Vulkan
# parity, MPI and three.js tests must run, not skip.
TPROBE_REQUIRE_VULKAN=1 TPROBE_REQUIRE_MPI=1 TPROBE_REQUIRE_NODE=1 ctest --output-on-failure -j"$(nproc)"
"$root/scripts/package.sh" "$root/build"
