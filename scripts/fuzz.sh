#!/usr/bin/env bash
# Builds the libFuzzer targets with clang (-fsanitize=fuzzer,address,undefined) and runs each for a
# bounded time (FUZZ_SECONDS, default 60) from the seed corpus in fuzz/corpus/. A crash fails the
# script and leaves the input in fuzz/artifacts/ (turn it into a regression test).
set -euo pipefail
root="$(cd "$(dirname "$0")/.." && pwd)"
seconds="${FUZZ_SECONDS:-60}"
if ! command -v clang++ >/dev/null 2>&1; then
  DEBIAN_FRONTEND=noninteractive apt-get install -y -qq --no-install-recommends clang >/dev/null
fi
out="$root/build-fuzz"
mkdir -p "$out" "$root/fuzz/artifacts"
flags=(-std=c++17 -O1 -g -fsanitize=fuzzer,address,undefined -fno-sanitize-recover=undefined -I"$root/include")
clang++ "${flags[@]}" -DTPROBE_RT_FUZZING "$root/fuzz/fuzz_runtime_load.cpp" -o "$out/fuzz_runtime_load"
work="$out/corpus-runtime"
rm -rf "$work" && mkdir -p "$work" && cp "$root"/fuzz/corpus/runtime/* "$root"/fuzz/regressions/runtime/* "$work"/
"$out/fuzz_runtime_load" "$work" -max_total_time="$seconds" -max_len=400000 -rss_limit_mb=4096 \
  -artifact_prefix="$root/fuzz/artifacts/" -print_final_stats=1 2>&1 | tail -n 12
