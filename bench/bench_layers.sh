#!/usr/bin/env bash
# The cost of light-group layers: `tprobe bake --layers` against the same bake without, on a scene
# with three light groups (scenes/courtyard-day: a morning sun, an evening sun, the sky), in
# alternating rounds on the same machine; and the bytes a probe of the .nvdb with and without its
# layers (docs/relighting.md).
#   bash bench/bench_layers.sh [BUILD_DIR]
# Environment: LAYERS_RUNS (rounds, default 3), LAYERS_RAYS (rays per probe, default 1024),
# LAYERS_SCENE (default scenes/courtyard-day/courtyard-day.json), LAYERS_WORK (scratch folder,
# default BUILD_DIR/bench_layers).
# Prints each round's tracing time without layers, with them, and with --sky-visibility too (and
# the sky visibility's share), and the medians' ratios to the plain bake.
set -euo pipefail
root="$(cd "$(dirname "$0")/.." && pwd)"
build="$(cd "${1:-$root/build}" && pwd)"
tprobe="$build/tprobe"
if [ ! -x "$tprobe" ]; then
  echo "bench_layers.sh: $tprobe not found: build first (bash scripts/build.sh $build)" >&2
  exit 1
fi
runs="${LAYERS_RUNS:-3}"
rays="${LAYERS_RAYS:-1024}"
scene="${LAYERS_SCENE:-$root/scenes/courtyard-day/courtyard-day.json}"
work="${LAYERS_WORK:-$build/bench_layers}"
mkdir -p "$work"

trace_seconds() { sed -n 's/.*tracing \([0-9.]*\)s.*/\1/p' "$1"; }
sky_seconds() { sed -n 's/^sky .*: \([0-9.]*\)s of the tracing/\1/p' "$1"; }
median() { sort -g | awk '{a[NR] = $1} END {print (NR % 2) ? a[(NR + 1) / 2] : (a[NR / 2] + a[NR / 2 + 1]) / 2}'; }

: > "$work/plain.txt"
: > "$work/layered.txt"
: > "$work/sky.txt"
: > "$work/with_sky.txt"
for ((r = 1; r <= runs; ++r)); do
  "$tprobe" bake "$scene" --rays "$rays" -o "$work/plain.vdb" > "$work/plain.log"
  "$tprobe" bake "$scene" --rays "$rays" --layers -o "$work/layered.vdb" > "$work/layered.log"
  "$tprobe" bake "$scene" --rays "$rays" --layers --sky-visibility -o "$work/sky.vdb" > "$work/sky.log"
  p=$(trace_seconds "$work/plain.log")
  l=$(trace_seconds "$work/layered.log")
  w=$(trace_seconds "$work/sky.log")
  s=$(sky_seconds "$work/sky.log")
  echo "$p" >> "$work/plain.txt"
  echo "$l" >> "$work/layered.txt"
  echo "$w" >> "$work/with_sky.txt"
  echo "${s:-0}" >> "$work/sky.txt"
  echo "round $r: tracing ${p}s without layers, ${l}s with, ${w}s with the sky visibility too (${s:-0}s of it)"
done
p=$(median < "$work/plain.txt")
l=$(median < "$work/layered.txt")
w=$(median < "$work/with_sky.txt")
s=$(median < "$work/sky.txt")
"$tprobe" export "$work/plain.vdb" -o "$work/plain.nvdb" --quiet
"$tprobe" export "$work/layered.vdb" -o "$work/layered.nvdb" > "$work/export.log"
bp=$(stat -c %s "$work/plain.nvdb")
bl=$(stat -c %s "$work/layered.nvdb")
probes=$(sed -n 's/^exported *\([0-9]*\) probes.*/\1/p' "$work/export.log")
awk -v p="$p" -v l="$l" -v w="$w" -v s="$s" -v bp="$bp" -v bl="$bl" -v n="$probes" -v runs="$runs" -v rays="$rays" -v scene="$(basename "$scene")" 'BEGIN {
  printf "layers %s, %d rays, medians of %d rounds: tracing %.3fs without layers, %.3fs with, %.3fs with the sky visibility (%.3fs of it)\n", scene, rays, runs, p, l, w, s
  printf "layer cost %.3fx; with the sky visibility %.3fx\n", l / p, w / p
  printf "bytes per probe of the .nvdb: %.1f without layers, %.1f with (+%.1f)\n", bp / n, bl / n, (bl - bp) / n
}'
