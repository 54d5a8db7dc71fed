#!/usr/bin/env bash
# tprobe's bake against Embree's own path tracer (the `pathtracer` tutorial of embree-tools) on the
# same geometry, paths per second at equal path length, same machine, same run (docs/embree_pathtracer.md).
#   bash bench/embree_pathtracer.sh [BUILD_DIR]
# Environment: PT_RUNS (K, default 3), PT_THREADS (default 2), PT_SIZE (square image side, default 256),
# PT_CORNELL_SPP / PT_CLASSROOM_SPP (Embree samples per pixel, default 16 / 8),
# PT_CORNELL_SPACING / PT_CLASSROOM_SPACING / PT_ROOM_SPACING (our probe spacing, default 25 mm /
# 2.0 m / 0.25 m for the probes inside the classroom's walls), PT_RAYS (our rays per probe, default 256),
# PATHTRACER (default /usr/bin/pathtracer), CLASSROOM (data folder, default ../shared/data/classroom),
# PT_WORK (scratch folder, default BUILD_DIR/embree_pathtracer; the converted data is written there,
# never into the repository).
# Each of the K rounds runs Embree's pathtracer (one warm-up frame, one timed frame) and then
# bench_bake (one bake) back to back on each scene; the table gives medians of the K rounds.
set -euo pipefail
root="$(cd "$(dirname "$0")/.." && pwd)"
build="$(cd "${1:-$root/build}" && pwd)"
pt="${PATHTRACER:-/usr/bin/pathtracer}"
if [ ! -x "$pt" ]; then
  echo "embree_pathtracer.sh: skipped: $pt not found (Debian/Ubuntu: apt-get install embree-tools)"
  exit 0
fi
if [ ! -x "$build/bench_bake" ]; then
  echo "embree_pathtracer.sh: $build/bench_bake not found: build first (bash scripts/build.sh $build)" >&2
  exit 1
fi
runs="${PT_RUNS:-3}"
threads="${PT_THREADS:-2}"
size="${PT_SIZE:-256}"
rays="${PT_RAYS:-256}"
classroom="${CLASSROOM:-$root/../shared/data/classroom}"
work="${PT_WORK:-$build/embree_pathtracer}"
mkdir -p "$work"
rm -f "$work"/*.log

# scene name, tprobe JSON, Embree OBJ folder, bounces, Embree spp, our spacing
scenes=()
python3 "$root/bench/embree_scene.py" "$root/scenes/cornell-box/cornell-box.json" "$work/cornell"
scenes+=("cornell|$root/scenes/cornell-box/cornell-box.json|$work/cornell|${PT_CORNELL_SPP:-16}|${PT_CORNELL_SPACING:-25}")
if [ -f "$classroom/scene_v3.xml" ]; then
  python3 "$root/bench/classroom_scene.py" "$classroom" "$work/classroom.json"
  python3 "$root/bench/embree_scene.py" "$work/classroom.json" "$work/classroom" --mitsuba-sensor "$classroom/scene_v3.xml"
  scenes+=("classroom|$work/classroom.json|$work/classroom|${PT_CLASSROOM_SPP:-8}|${PT_CLASSROOM_SPACING:-2.0}")
  # The same scene with the probes held inside the room (the bounds of its walls): the classroom's
  # floor is a 221 m square, so by default most probes stand outdoors. Embree's camera is the same.
  python3 - "$root/bench" "$work/classroom.json" "$work/classroom-room.json" << 'ROOM'
import json, sys
sys.path.insert(0, sys.argv[1])
from embree_scene import read_obj, transform_of, xform
scene = json.load(open(sys.argv[2]))
lo, hi = [1e30] * 3, [-1e30] * 3
for o in scene["objects"]:
    if o["material"] != "WallsBSDF":
        continue
    vs, _ = read_obj(o["file"])
    m = transform_of(o)
    for p in vs:
        q = xform(m, p)
        lo = [min(lo[k], q[k]) for k in range(3)]
        hi = [max(hi[k], q[k]) for k in range(3)]
scene["probes"]["bounds"] = {"min": lo, "max": hi}
scene["description"] += "; probes inside the room's walls"
json.dump(scene, open(sys.argv[3], "w"), indent=1)
print("%s: probes within %s - %s" % (sys.argv[3], [round(x, 3) for x in lo], [round(x, 3) for x in hi]))
ROOM
  scenes+=("classroom-room|$work/classroom-room.json|$work/classroom|${PT_CLASSROOM_SPP:-8}|${PT_ROOM_SPACING:-0.25}")
else
  echo "embree_pathtracer.sh: classroom skipped: $classroom/scene_v3.xml not found"
fi

for ((r = 1; r <= runs; ++r)); do
  for s in "${scenes[@]}"; do
    IFS='|' read -r name json objdir spp spacing <<< "$s"
    bounces=$(python3 -c "import json,sys; print(json.load(open(sys.argv[1]))['bake']['bounces'])" "$json")
    # Equal path length: Embree's max path length counts the segments from the eye, each with its
    # shadow ray (1 = primary + shadow); ours counts the diffuse vertices with NEE (bounces).
    # shellcheck disable=SC2046
    "$pt" -i "$objdir/scene.obj" $(cat "$objdir/pathtracer.args") --size "$size" "$size" --spp "$spp" \
      --max-path-length "$bounces" --threads "$threads" --benchmark 1 1 > "$work/$name-embree-$r.log" 2>&1
    echo "size $size spp $spp bounces $bounces" >> "$work/$name-embree-$r.log"
    "$build/bench_bake" "$json" --rays "$rays" --spacing "$spacing" --bounces "$bounces" --runs 1 > "$work/$name-tprobe-$r.log" 2>&1
    echo "round $r/$runs $name done" >&2
  done
done
# Embree's path segments alone: the same frame without lights (the path does not depend on them),
# so its rays are the intersect queries only; the rest of the lit frame's rays are shadow rays.
for s in "${scenes[@]}"; do
  IFS='|' read -r name json objdir spp spacing <<< "$s"
  bounces=$(python3 -c "import json,sys; print(json.load(open(sys.argv[1]))['bake']['bounces'])" "$json")
  # shellcheck disable=SC2046
  "$pt" -i "$objdir/scene.obj" $(cat "$objdir/camera.args") --size "$size" "$size" --spp "$spp" \
    --max-path-length "$bounces" --threads "$threads" --benchmark 1 1 > "$work/$name-embree-nolights.log" 2>&1
done

python3 - "$work" "$runs" "$threads" "${scenes[@]}" << 'EOF'
import re, statistics, sys
work, runs, threads = sys.argv[1], int(sys.argv[2]), sys.argv[3]
def grab(pat, text):
    m = re.search(pat, text)
    if not m:
        sys.exit("embree_pathtracer.sh: no match for %r in a log (see %s)" % (pat, work))
    return m.groups()
print("threads %s, %d rounds, medians (per-round values in %s/*.log)" % (threads, runs, work))
print()
print("| scene | path length | Embree pathtracer paths/s | tprobe paths/s | **ratio** (ours / theirs) | Embree rays/path (segments + shadow) | tprobe rays/path (segments + shadow) | Embree Mrays/s | tprobe Mrays/s | tprobe probes |")
print("| --- | --- | --- | --- | --- | --- | --- | --- | --- | --- |")
for s in sys.argv[4:]:
    name = s.split("|")[0]
    e_paths, e_rpp, e_mr, o_paths, o_rpp, o_mr, ratio, o_shadow = [], [], [], [], [], [], [], []
    for r in range(1, runs + 1):
        e = open("%s/%s-embree-%d.log" % (work, name, r)).read()
        fps, = grab(r"BENCHMARK_RENDER_AVG ([0-9.]+)", e)
        mrays, = grab(r"BENCHMARK_RENDER_MRAYPS_AVG ([0-9.]+)", e)
        size, spp, bounces = grab(r"size (\d+) spp (\d+) bounces (\d+)", e)
        ep = int(size) ** 2 * int(spp) * float(fps)
        e_paths.append(ep); e_mr.append(float(mrays)); e_rpp.append(float(mrays) * 1e6 / ep)
        o = open("%s/%s-tprobe-%d.log" % (work, name, r)).read()
        probes, rpp_probe, ob, per_bake = grab(r"(\d+) valid probes, (\d+) rays/probe, (\d+) bounces, (\d+) rays per bake", o)
        omr, pps = grab(r"baker ([0-9.]+) Mrays/s, ([0-9.]+) probes/s", o)
        assert ob == bounces, (ob, bounces)
        o_shadow.append(float(grab(r"\((\d+)% shadow rays\)", o)[0]) / 100)
        op = float(pps) * int(rpp_probe)
        o_paths.append(op); o_mr.append(float(omr)); o_rpp.append(int(per_bake) / (int(probes) * int(rpp_probe)))
        ratio.append(op / ep)
    med = statistics.median
    n = open("%s/%s-embree-nolights.log" % (work, name)).read()
    nfps, = grab(r"BENCHMARK_RENDER_AVG ([0-9.]+)", n)
    nmrays, = grab(r"BENCHMARK_RENDER_MRAYPS_AVG ([0-9.]+)", n)
    e_seg = float(nmrays) * 1e6 / (int(size) ** 2 * int(spp) * float(nfps))
    e_all, o_all = med(e_rpp), med(o_rpp)
    o_seg = o_all * (1 - med(o_shadow))
    print("| %s | %s | %.3g M | %.3g M | **%.2f** (%.2f–%.2f) | %.2f (%.2f + %.2f) | %.2f (%.2f + %.2f) | %.2f | %.2f | %s |" % (
        name, bounces, med(e_paths) / 1e6, med(o_paths) / 1e6, med(ratio), min(ratio), max(ratio),
        e_all, e_seg, e_all - e_seg, o_all, o_seg, o_all - o_seg, med(e_mr), med(o_mr), probes))
EOF
