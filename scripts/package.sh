#!/usr/bin/env bash
# Installs the build into a scratch prefix, then builds and runs examples/consumer against the
# installed package (find_package(tprobe)), as another project would.
#   scripts/package.sh [BUILD_DIR]
set -euo pipefail
root="$(cd "$(dirname "$0")/.." && pwd)"
build="${1:-$root/build}"
work="$(mktemp -d)"
trap 'rm -rf "$work"' EXIT
cmake --install "$build" --prefix "$work/prefix" > "$work/install.log"
test -f "$work/prefix/include/tprobe/runtime/runtime.hpp" && test -f "$work/prefix/include/tprobe/runtime/runtime.glsl" && test -f "$work/prefix/include/tprobe/core/tvector.hpp" && test -x "$work/prefix/bin/tprobe"
cmake -S "$root/examples/consumer" -B "$work/consumer" -DCMAKE_PREFIX_PATH="$work/prefix" -DCMAKE_BUILD_TYPE=Release > "$work/configure.log"
cmake --build "$work/consumer" -j"$(nproc)" > "$work/build.log"
scene="$root/scenes/cornell-box/cornell-box.json"
out="$("$work/consumer/bake_and_sample" "$scene" "$work/cb.nvdb" 278 100 279)"
echo "package: bake_and_sample: $out"
out2="$("$work/consumer/sample_volume" "$work/cb.nvdb" 278 100 279)"
echo "package: sample_volume: $out2"
# Both read the same volume at the same point: the same irradiance.
[ "${out#*irradiance }" = "${out2#*irradiance }" ] || { echo "package: the two consumers disagree" >&2; exit 1; }
"$work/prefix/bin/tprobe" --version
echo "package: the installed package builds and runs its consumers"
