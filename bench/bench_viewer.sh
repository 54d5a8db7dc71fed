#!/usr/bin/env bash
# The viewer on a large volume: sparse-world baked at 2 m (about 2.3 M probes in 4 levels), served
# by `tprobe view`, loaded K times in Debian's Chromium, headless (WebGL2 on SwiftShader), with the
# probe spheres on and off; prints the time from navigation to the first frame drawn, median and
# range of the K loads (docs/viewer.md).
#   bash bench/bench_viewer.sh [BUILD_DIR]
# Environment: VIEW_RUNS (K, default 3), VIEW_SPACING (default 2), VIEW_RAYS (default 8),
# VIEW_WORK (scratch folder, default BUILD_DIR/bench_viewer).
set -euo pipefail
root="$(cd "$(dirname "$0")/.." && pwd)"
build="$(cd "${1:-$root/build}" && pwd)"
runs="${VIEW_RUNS:-3}"
spacing="${VIEW_SPACING:-2}"
rays="${VIEW_RAYS:-8}"
work="${VIEW_WORK:-$build/bench_viewer}"
mkdir -p "$work"
vdb="$work/sparse-world-${spacing}m.vdb"
if [ ! -f "$vdb" ]; then
  "$build/tprobe" bake "$root/scenes/sparse-world/sparse-world.json" --spacing "$spacing" --rays "$rays" -o "$vdb" | grep -E "^(probes|levels|time)"
fi
"$build/tprobe" info "$vdb" | sed -n 2p
rm -rf "$work/site"
"$build/tprobe" view "$vdb" --out "$work/site"
shots='['
for i in $(seq 1 "$runs"); do
  shots+="{\"name\":\"spheres-$i\",\"query\":\"width=960&height=540&spheres=1\",\"timeout_ms\":300000},"
  shots+="{\"name\":\"surfaces-$i\",\"query\":\"width=960&height=540&spheres=0\",\"timeout_ms\":300000},"
done
shots="${shots%,}]"
node "$root/tests/node/viewer_shots.mjs" "$work/site" "$work" "$shots" > "$work/shots.json"
node -e '
const r = JSON.parse(require("fs").readFileSync(process.argv[1], "utf8"));
for (const kind of ["spheres", "surfaces"]) {
  const s = r.filter((x) => x.name.startsWith(kind));
  const bad = s.filter((x) => !x.ready);
  if (bad.length) { console.log(kind + ": not ready: " + bad.map((x) => x.error).join("; ")); process.exitCode = 1; continue; }
  const t = s.map((x) => x.firstFrameMs / 1000).sort((a, b) => a - b);
  console.log(`first frame, probe spheres ${kind === "spheres" ? "on " : "off"}: median ${t[t.length >> 1].toFixed(2)} s (range ${t[0].toFixed(2)}-${t[t.length - 1].toFixed(2)} s, ${t.length} loads)`);
}' "$work/shots.json"
