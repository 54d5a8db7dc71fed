#!/usr/bin/env bash
# The courtyard from morning to evening (scenes/courtyard-day: a morning sun, an evening sun and
# the sky, each a light group): one bake with --layers rendered through the .nvdb's layers with
# weights morning = 1 - t, evening = t, beside a fresh bake of the scene with its suns at those
# intensities, for t = 0, 0.25, 0.5, 0.75, 1. Writes docs/images/relight-strip-<t>-{layers,fresh}.png
# and prints each pair's mean relative error of luma (bench_image_error, per pixel and of 16 x 16
# blocks).
#   bash scripts/relight_strip.sh [BUILD_DIR]
# Environment: STRIP_RAYS (rays per probe, default 256), STRIP_WORK (scratch, default
# BUILD_DIR/relight_strip), STRIP_OUT (images, default docs/images).
set -euo pipefail
root="$(cd "$(dirname "$0")/.." && pwd)"
build="$(cd "${1:-$root/build}" && pwd)"
rays="${STRIP_RAYS:-256}"
work="${STRIP_WORK:-$build/relight_strip}"
out="${STRIP_OUT:-$root/docs/images}"
scene="$root/scenes/courtyard-day/courtyard-day.json"
mkdir -p "$work" "$out"
t="$build/tprobe"
"$t" bake "$scene" --rays "$rays" --layers --denoise -o "$work/day.vdb" --quiet
"$t" export "$work/day.vdb" -o "$work/day.nvdb" --quiet
for w in 0 0.25 0.5 0.75 1; do
  m=$(awk -v w="$w" 'BEGIN { print 1 - w }')
  # The fresh bake: the scene with its suns' irradiance times their weights.
  python3 - "$scene" "$work/day-$w.json" "$m" "$w" <<'PY'
import json, sys
s = json.load(open(sys.argv[1]))
weights = {"morning": float(sys.argv[3]), "evening": float(sys.argv[4])}
for light in s["lights"]:
    light["irradiance"] = [c * weights[light["group"]] for c in light["irradiance"]]
json.dump(s, open(sys.argv[2], "w"))
PY
  "$t" bake "$work/day-$w.json" --rays "$rays" --denoise -o "$work/fresh-$w.vdb" --quiet
  "$t" export "$work/fresh-$w.vdb" -o "$work/fresh-$w.nvdb" --quiet
  "$t" render "$scene" --volume "$work/day.nvdb" --camera south --weights "morning=$m,evening=$w" --width 240 --height 160 \
    -o "$work/layers-$w.exr" --quiet
  "$t" render "$work/day-$w.json" --volume "$work/fresh-$w.nvdb" --camera south --width 240 --height 160 --any-scene \
    -o "$work/fresh-$w.exr" --quiet 2>/dev/null
  cp "$work/layers-$w.png" "$out/relight-strip-$w-layers.png"
  cp "$work/fresh-$w.png" "$out/relight-strip-$w-fresh.png"
  echo "t = $w (morning $m, evening $w): $("$build/bench_image_error" "$work/layers-$w.exr" "$work/fresh-$w.exr" | tail -1)"
done
