#!/usr/bin/env bash
# Bake throughput against a raw Embree loop, wavefront and scalar estimators in the same runs:
#   bash bench/bake_throughput.sh BUILD_DIR [RUNS]
# Cornell box (its own settings), the classroom (spacing 0.5, 64 rays) and the classroom interior
# (probes inside the room's walls, spacing 0.1, 64 rays, 4 bounces). The classroom is built at run
# time from ../shared/data/classroom (or $CLASSROOM) and skipped, with a message, when absent.
set -euo pipefail
build="${1:?usage: bake_throughput.sh BUILD_DIR [RUNS]}"
runs="${2:-3}"
root="$(cd "$(dirname "$0")/.." && pwd)"
classroom="${CLASSROOM:-$root/../shared/data/classroom}"
[ -x "$build/bench_bake" ] || { echo "bake_throughput.sh: $build/bench_bake not found: build first" >&2; exit 1; }
echo "== Cornell box"
"$build/bench_bake" "$root/scenes/cornell-box/cornell-box.json" --runs "$runs" --integrator both
if [ -f "$classroom/scene_v3.xml" ]; then
  python3 "$root/bench/classroom_scene.py" "$classroom" "$build/classroom.json"
  python3 "$root/bench/classroom_scene.py" "$classroom" "$build/classroom-room.json" --room
  echo "== classroom (spacing 0.5, 64 rays)"
  "$build/bench_bake" "$build/classroom.json" --spacing 0.5 --rays 64 --runs "$runs" --integrator both
  echo "== classroom interior (probes inside the room, spacing 0.1, 64 rays, 4 bounces)"
  "$build/bench_bake" "$build/classroom-room.json" --spacing 0.1 --rays 64 --bounces 4 --runs "$runs" --integrator both
else
  echo "bake_throughput.sh: classroom skipped: $classroom/scene_v3.xml not found"
fi
