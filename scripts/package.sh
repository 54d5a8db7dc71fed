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
# The installed tool writes the viewer from its own share/tprobe/viewer, not from this tree.
"$work/prefix/bin/tprobe" bake "$scene" --rays 4 --quiet -o "$work/cb.vdb"
TPROBE_VIEWER_DIR= "$work/prefix/bin/tprobe" view "$work/cb.vdb" --out "$work/site" --quiet
cmp "$work/site/shaders/runtime_atlas.glsl" "$work/prefix/share/tprobe/viewer/runtime_atlas.glsl"
test -f "$work/site/three/build/three.module.js" && test -f "$work/site/index.html"
echo "package: the installed tprobe view writes the viewer from share/tprobe/viewer"
# The runtime component alone: its headers and package, nothing of the library (no bake-only core
# header, no archive), and find_package(tprobe COMPONENTS runtime) builds the runtime example.
cmake --install "$build" --prefix "$work/rt" --component runtime > "$work/install-rt.log"
test -f "$work/rt/include/tprobe/runtime/runtime.hpp" && test -f "$work/rt/include/tprobe/core/tl2.hpp"
if [ -e "$work/rt/include/tprobe/core/sampling.hpp" ] || [ -e "$work/rt/include/tprobe/bake.hpp" ] || ls "$work/rt"/lib*/libtprobe.a >/dev/null 2>&1; then
  echo "package: the runtime component installs parts of the library" >&2; exit 1
fi
cmake -S "$root/examples/consumer" -B "$work/consumer-rt" -DCMAKE_PREFIX_PATH="$work/rt" -DCMAKE_BUILD_TYPE=Release \
  -DTPROBE_CONSUMER_RUNTIME_ONLY=ON > "$work/configure-rt.log"
cmake --build "$work/consumer-rt" -j"$(nproc)" > "$work/build-rt.log"
out3="$("$work/consumer-rt/sample_volume" "$work/cb.nvdb" 278 100 279)"
[ "$out3" = "$out2" ] || { echo "package: the runtime-only consumer disagrees" >&2; exit 1; }
out4="$(LD_LIBRARY_PATH="$work/rt/lib:$work/rt/lib64${LD_LIBRARY_PATH:+:$LD_LIBRARY_PATH}" "$work/consumer-rt/sample_volume_c" "$work/cb.nvdb" 278 100 279)"
[ "$out4" = "$out2" ] || { echo "package: the C API consumer disagrees: $out4" >&2; exit 1; }
echo "package: the C API (libtprobe_rt) from the runtime component gives the same answer"
echo "package: the runtime component alone builds and runs sample_volume"
echo "package: the installed package builds and runs its consumers"
