#!/usr/bin/env bash
# Builds the libFuzzer targets with clang (-fsanitize=fuzzer,address,undefined) and runs each for a
# bounded time (FUZZ_SECONDS, default 60) from its starting corpus in fuzz/corpus/<target>/ plus the
# inputs that once crashed it (fuzz/regressions/<target>/). A crash fails the script and leaves the
# input in fuzz/artifacts/: turn it into a regression (fuzz/regressions/ is replayed by the tests).
#   fuzz_runtime_load  the header-only .nvdb runtime loader and sampler (checksum skipped, so
#                      mutations reach the structural checks)
#   fuzz_atlas_load    the header-only brick-atlas loader and sampler (checksum skipped too)
#   fuzz_scene         the scene parser with the mesh and image files a scene can name
#   fuzz_volume        the .vdb loader as users call it (see fuzz/fuzz_volume.cpp for the deeper
#                      TPROBE_FUZZ_RESEAL=1 mode and what it finds inside OpenVDB)
set -euo pipefail
root="$(cd "$(dirname "$0")/.." && pwd)"
seconds="${FUZZ_SECONDS:-60}"
"$root/scripts/setup.sh"
if ! command -v clang++ >/dev/null 2>&1; then
  DEBIAN_FRONTEND=noninteractive apt-get install -y -qq --no-install-recommends clang >/dev/null
fi
mkdir -p "$root/fuzz/artifacts"
out="$root/build-fuzz" # work corpora
mkdir -p "$out"
# One instrumented (clang) build of the library and the four targets, in its own folder; line
# tables are all a crash's stack trace needs (full debug info costs an eighth of the build).
lib="$root/build-fuzzlib"
cmake -S "$root" -B "$lib" -DCMAKE_C_COMPILER=clang -DCMAKE_CXX_COMPILER=clang++ -DCMAKE_BUILD_TYPE=RelWithDebInfo \
  "-DCMAKE_CXX_FLAGS_RELWITHDEBINFO=-O2 -gline-tables-only -DNDEBUG" "-DCMAKE_C_FLAGS_RELWITHDEBINFO=-O2 -gline-tables-only -DNDEBUG" \
  -DTPROBE_FUZZ=ON -DTPROBE_BUILD_TESTS=OFF >/dev/null
cmake --build "$lib" -j"$(nproc)" --target fuzz_runtime_load fuzz_atlas_load fuzz_scene fuzz_volume 2>&1 | grep -E "error|warning: " || true
for t in fuzz_runtime_load fuzz_atlas_load fuzz_scene fuzz_volume; do
  [ -x "$lib/$t" ] || { echo "fuzz: $t did not build" >&2; exit 1; }
done

run() { # name binary corpus max_len: one libFuzzer process (one core) for $seconds
  local name="$1" bin="$2" corpus="$3" maxlen="$4"
  local work="$out/corpus-$name"
  rm -rf "$work" && mkdir -p "$work"
  cp "$root/fuzz/corpus/$corpus"/* "$work"/
  if [ -d "$root/fuzz/regressions/$corpus" ]; then cp "$root/fuzz/regressions/$corpus"/* "$work"/; fi
  (cd "$out" && "$bin" "$work" -max_total_time="$seconds" -max_len="$maxlen" -rss_limit_mb=4096 \
    -artifact_prefix="$root/fuzz/artifacts/$name-" -print_final_stats=1 > "$out/log-$name" 2>&1)
}
report() { # name status
  echo "fuzz: $1 for ${seconds}s"
  tail -n 8 "$out/log-$1"
  if [ "$2" != 0 ]; then echo "fuzz: $1 failed (exit status $2; the input is in fuzz/artifacts/)" >&2; return 1; fi
}
export ASAN_OPTIONS="detect_leaks=0:abort_on_error=1" # OpenVDB and TBB keep process-lifetime singletons
# libFuzzer runs one process on one core: two targets at a time use both cores, each for its full time.
status=0
pair() { # a-name a-bin a-corpus a-len b-name b-bin b-corpus b-len
  run "$1" "$2" "$3" "$4" & local pa=$!
  run "$5" "$6" "$7" "$8" & local pb=$!
  local sa=0 sb=0
  wait $pa || sa=$?
  wait $pb || sb=$?
  report "$1" $sa || status=1
  report "$5" $sb || status=1
}
pair runtime "$lib/fuzz_runtime_load" runtime 400000 atlas "$lib/fuzz_atlas_load" atlas 400000
pair scene "$lib/fuzz_scene" scene 20000 volume "$lib/fuzz_volume" volume 800000
exit $status
