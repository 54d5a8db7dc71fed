#!/usr/bin/env bash
# The README's main command: install what is missing, build, bake the default scene (the Cornell
# box), then show what the volume holds and one lookup next to the brute-force reference.
set -euo pipefail
root="$(cd "$(dirname "$0")/.." && pwd)"
"$root/scripts/setup.sh"
"$root/scripts/build.sh" "$root/build" >/dev/null
tp="$root/build/tprobe"
mkdir -p "$root/out"
scene="$root/scenes/cornell-box/cornell-box.json"
"$tp" bake "$scene" -o "$root/out/cornell-box.vdb"
"$tp" info "$root/out/cornell-box.vdb" | head -4
echo "irradiance at the box centre facing up (W m^-2, RGB):"
"$tp" query "$root/out/cornell-box.vdb" --at 278,274,280 --normal 0,1,0 --basis all
echo "reference:"
"$tp" reference "$scene" --at 278,274,280 --normal 0,1,0 --samples 200000
