#!/usr/bin/env bash
# Scale runs (docs/cluster.md): bakes of the generated city (bench/city_scene.py) at growing
# sizes, with peak memory per probe for the bake (writing included) and the export, file sizes,
# vdb_print reading the result and the runtime header sampling it; then the cluster figures.
#   bash bench/scale.sh [BUILD_DIR] [SIZES...]      (default sizes: 475 950 1500 metres, spacing 1 m)
#   SCALE_CLUSTER=1 bash bench/scale.sh build 475  also: 1 vs 2 MPI ranks, shards + merge timings
#                                                   (SCALE_RAYS rays, default 64)
set -euo pipefail
root="$(cd "$(dirname "$0")/.." && pwd)"
build="${1:-$root/build}"
shift || true
sizes=("$@")
[ ${#sizes[@]} -gt 0 ] || sizes=(475 950 1500)
work="${SCALE_WORK:-/tmp/tprobe-scale}"
mkdir -p "$work"
peak_kib() { grep "Maximum resident set size" "$1" | awk '{print $6}'; }
wall() { grep "Elapsed (wall clock)" "$1" | awk '{print $8}'; }
echo "| city side (m) | probes placed | valid | bake wall | placement s | tracing s | bake peak MiB | bytes/probe (bake) | export peak MiB | bytes/probe (export) | .vdb MB | .nvdb MB |"
echo "| --- | --- | --- | --- | --- | --- | --- | --- | --- | --- | --- | --- |"
for size in "${sizes[@]}"; do
  scene="$work/city-$size.json"
  python3 "$root/bench/city_scene.py" "$scene" --size "$size" --spacing 1
  /usr/bin/time -v "$build/tprobe" bake "$scene" -o "$work/city-$size.vdb" > "$work/bake-$size.log" 2> "$work/bake-$size.time"
  /usr/bin/time -v "$build/tprobe" export "$work/city-$size.vdb" -o "$work/city-$size.nvdb" > "$work/export-$size.log" 2> "$work/export-$size.time"
  probes=$(grep "^probes " "$work/bake-$size.log" | sed 's/.*: \([0-9]*\) candidate.*/\1/')
  valid=$(grep "^probes " "$work/bake-$size.log" | sed 's/.*candidate, \([0-9]*\) valid.*/\1/')
  place=$(grep "^time " "$work/bake-$size.log" | sed 's/.*placement \([0-9.]*\)s.*/\1/')
  trace=$(grep "^time " "$work/bake-$size.log" | sed 's/.*tracing \([0-9.]*\)s.*/\1/')
  bp=$(peak_kib "$work/bake-$size.time"); ep=$(peak_kib "$work/export-$size.time")
  vdb=$(stat -c %s "$work/city-$size.vdb"); nvdb=$(stat -c %s "$work/city-$size.nvdb")
  printf "| %s | %s | %s | %s | %s | %s | %.0f | %.0f | %.0f | %.0f | %.1f | %.1f |\n" "$size" "$probes" "$valid" "$(wall "$work/bake-$size.time")" \
    "$place" "$trace" "$(echo "$bp/1024" | bc -l)" "$(echo "$bp*1024/$probes" | bc -l)" "$(echo "$ep/1024" | bc -l)" \
    "$(echo "$ep*1024/$probes" | bc -l)" "$(echo "$vdb/1000000" | bc -l)" "$(echo "$nvdb/1000000" | bc -l)"
  # OpenVDB's own tool reads the file, and the runtime header samples the export (a street corner).
  if command -v vdb_print > /dev/null; then vdb_print "$work/city-$size.vdb" > "$work/vdb_print-$size.txt"; fi
  corner=$(echo "-$size/2 + 4" | bc -l)
  "$build/sample_volume" "$work/city-$size.nvdb" "$corner" 1.5 "$corner" > "$work/sample-$size.txt"
done
if [ "${SCALE_CLUSTER:-0}" = 1 ]; then
  size="${sizes[0]}"
  scene="$work/city-$size.json"
  rays="${SCALE_RAYS:-64}"
  export OMPI_ALLOW_RUN_AS_ROOT=1 OMPI_ALLOW_RUN_AS_ROOT_CONFIRM=1
  echo
  echo "| run (city $size m, $rays rays, 1 thread per process) | wall s |"
  echo "| --- | --- |"
  for run in $(seq "${SCALE_RUNS:-3}"); do
    for np in 1 2; do
      t0=$(date +%s.%N)
      mpirun -np $np --oversubscribe "$build/tprobe-mpi" --threads 1 bake "$scene" -o "$work/mpi-$np.vdb" --rays "$rays" --quiet
      echo "| mpirun -np $np (run $run) | $(echo "$(date +%s.%N) - $t0" | bc -l | xargs printf %.2f) |"
    done
    cmp "$work/mpi-1.vdb" "$work/mpi-2.vdb"
  done
  for threads in 1 2; do
    for s in 0 1; do "$build/tprobe" --threads 1 bake "$scene" -o "$work/part$s.tpart" --shard $s/2 --rays "$rays" --quiet; done
    t0=$(date +%s.%N)
    "$build/tprobe" --threads $threads merge "$work/part0.tpart" "$work/part1.tpart" -o "$work/merged.vdb" --quiet
    echo "| merge of 2 shards, $threads thread(s) | $(echo "$(date +%s.%N) - $t0" | bc -l | xargs printf %.2f) |"
  done
  for s in 0 1; do
    t0=$(date +%s.%N)
    "$build/tprobe" --threads 1 bake "$scene" -o "$work/part$s.tpart" --shard $s/2 --rays "$rays" --quiet
    echo "| shard $s/2, 1 thread | $(echo "$(date +%s.%N) - $t0" | bc -l | xargs printf %.2f) |"
  done
  cmp "$work/mpi-1.vdb" "$work/merged.vdb"
fi
