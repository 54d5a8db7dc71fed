#!/usr/bin/env bash
# Checks that a Clang build of the CLI bakes byte-identical volumes to the GCC build in build/
# (which scripts/test.sh made): a bake must not depend on the compiler, e.g. on the order in which
# it evaluates function arguments. The Clang build is scripts/sanitize.sh's (build-asan/: Clang at
# -O2 with ASan and UBSan, which change no value a bake computes) where it exists, as in .ci/run;
# otherwise a Release build in build-clang/. Called by .ci/run.
set -euo pipefail
root="$(cd "$(dirname "$0")/.." && pwd)"
"$root/scripts/setup.sh"
if ! command -v clang++ >/dev/null 2>&1; then
  DEBIAN_FRONTEND=noninteractive apt-get install -y -qq --no-install-recommends clang >/dev/null
fi
gcc_cli="$root/build/tprobe"
[ -x "$gcc_cli" ] || "$root/scripts/build.sh" "$root/build"
dir="$root/build-asan"
if [ -x "$dir/tprobe" ] && grep -q "CMAKE_CXX_COMPILER:.*clang++" "$dir/CMakeCache.txt" 2>/dev/null; then
  export ASAN_OPTIONS="detect_leaks=0:abort_on_error=1" UBSAN_OPTIONS="print_stacktrace=1:halt_on_error=1"
else
  dir="$root/build-clang"
  if [ ! -f "$dir/CMakeCache.txt" ]; then
    cmake -S "$root" -B "$dir" -DCMAKE_C_COMPILER=clang -DCMAKE_CXX_COMPILER=clang++ -DCMAKE_BUILD_TYPE=Release \
      -DTPROBE_BUILD_TESTS=OFF >/dev/null
  fi
  cmake --build "$dir" -j"$(nproc)" --target tprobe_cli 2>&1 | grep -E "error|warning: " || true
fi
[ -x "$dir/tprobe" ] || { echo "compilers: the Clang build of tprobe failed" >&2; exit 1; }
echo "compilers: Clang's tprobe from $dir"
out="$(mktemp -d)"
trap 'rm -rf "$out"' EXIT
status=0
for scene in cornell-box sky-courtyard two-rooms; do
  json="$root/scenes/$scene/$scene.json"
  # Uniform, and guided (--guiding: the lobe's fit and sampling run in double through libm).
  for mode in "--rays 32" "--rays 64 --guiding 0.5"; do
    name="$scene${mode//[ -]/_}"
    "$gcc_cli" bake "$json" -o "$out/$name-gcc.vdb" $mode --quiet
    "$dir/tprobe" bake "$json" -o "$out/$name-clang.vdb" $mode --quiet
    if cmp -s "$out/$name-gcc.vdb" "$out/$name-clang.vdb"; then
      echo "compilers: $scene ($mode): GCC and Clang bakes are byte-identical"
    else
      echo "compilers: $scene ($mode): GCC and Clang bakes differ" >&2
      status=1
    fi
  done
done
exit $status
