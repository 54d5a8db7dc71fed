#!/usr/bin/env bash
# Builds the test suite with Clang's AddressSanitizer + UndefinedBehaviorSanitizer in build-asan/
# and runs it. Called by .ci/run after the normal test command.
set -euo pipefail
root="$(cd "$(dirname "$0")/.." && pwd)"
"$root/scripts/setup.sh"
if ! command -v clang++ >/dev/null 2>&1; then
  DEBIAN_FRONTEND=noninteractive apt-get install -y -qq --no-install-recommends clang >/dev/null
fi
# Clang: it builds the instrumented suite in half GCC's time, and its UBSan also checks float-to-
# integer conversions (GCC's leaves them out). The plain suite is GCC's, and scripts/compilers.sh
# holds the two compilers' bakes byte for byte. Line tables only: all the sanitizers' stack traces
# need.
"$root/scripts/build.sh" "$root/build-asan" -DCMAKE_C_COMPILER=clang -DCMAKE_CXX_COMPILER=clang++ -DCMAKE_BUILD_TYPE=RelWithDebInfo \
  "-DCMAKE_CXX_FLAGS_RELWITHDEBINFO=-O2 -gline-tables-only -DNDEBUG" "-DCMAKE_C_FLAGS_RELWITHDEBINFO=-O2 -gline-tables-only -DNDEBUG" \
  -DTPROBE_SANITIZE=ON -DTPROBE_BUILD_BENCH=OFF
cd "$root/build-asan"
# Leaks in TBB's and OpenVDB's process-lifetime singletons are not ours to fix.
export ASAN_OPTIONS="detect_leaks=0:abort_on_error=1"
export UBSAN_OPTIONS="print_stacktrace=1:halt_on_error=1"
export TPROBE_SANITIZED=1 # tests/test_option_values.cpp: refused values on one option per command
# lavapipe and OpenMPI run under the sanitizers too: the Vulkan and MPI tests must not skip here either.
# Left out here, each proved by the plain run and costly or meaningless under ASan:
# - numeric tests whose code every other sanitized test runs too: the classroom walls' continuity
#   (191 s here; its lookups run in other sanitized tests), the GLSL mutants (73 s; the glossy
#   include's too), compare's
#   intervals on three point sets (15 s; compare runs in the CLI tests) and rejection's identical
#   placements (16 s; placement runs in every bake), and two byte-identity checks of sharded bakes,
#   a killed MPI rank's resume (23 s) and merges of 2 and 3 shards (19 s, and 25 s with layers),
#   whose merge and resume code the mpiexec, merge and checkpoint tests run here (the layered ones
#   too), and the layered bake through the CLI (47 s: a dozen processes), whose bake, files and
#   weighted query the in-process layer tests and the layer files' CLI test run here;
# - the shaders' other properties: the HLSL parity and mutants (runtime.hlsl and
#   runtime_atlas.hlsl are the GLSL files' sources, whose parity runs here), the shaders' light-group
#   weights (their C++ side, the layered lookup, runs here in the layer tests) and the README's
#   blocks (compiler runs, no library code);
# - the JavaScript and Python consumers (three.js under Node; the viewer in Chromium, whose
#   folder and server the other viewer tests run here; Python's ctypes, which cannot load
#   the instrumented libtprobe_rt: the ASan runtime must come first in a process). The C API's own
#   tests run here, called from instrumented C.
excluded=(
  "visibility: lookups on the classroom walls are continuous and follow the reference"
  "vulkan: parity fails on mutated copies of runtime.glsl"
  "vulkan specular: parity fails on mutated copies of runtime_specular.glsl"
  "hostile: compare's relative RMSE on three point sets agrees within the printed intervals"
  "rejection: shipped scenes place the same probes with and without it"
  "a rank killed mid-bake: the rerun with --resume continues from rank 0's checkpoint, byte for byte"
  "shards merged give the single-process volume byte for byte \(2 and 3 shards, refined levels, denoised\)"
  "layered shards merged give the single-process layered volume byte for byte \(2 and 3 shards, refined levels, sky visibility\)"
  "light groups: bake --layers writes the layers to the .vdb, info lists them, and query --weights relights as a fresh bake"
  "vulkan: runtime.hlsl through glslang's HLSL front end on lavapipe matches the C\+\+ runtime"
  "vulkan: parity fails on mutated copies of runtime.hlsl"
  "vulkan: runtime.glsl and runtime.hlsl with light-group weights match the C\+\+ runtime"
  "vulkan atlas: runtime_atlas.glsl and runtime_atlas.hlsl with light-group weights match rt::Atlas, exact and filtered"
  "vulkan atlas: runtime_atlas.hlsl through glslang's HLSL front end matches rt::Atlas::sample"
  "vulkan atlas: the hardware-filtered variant in HLSL matches rt::Atlas::sample_filtered"
  "vulkan atlas: parity fails on mutated copies of runtime_atlas.hlsl"
  "readme: every C\+\+, C, GLSL and HLSL block compiles as written"
  "ktx2: three.js's KTX2Loader builds the light textures with the exported sizes, formats and texels"
  "c api: Python's ctypes reads a volume through libtprobe_rt with the C\+\+ runtime's bits"
  "viewer: Chromium's screenshots of the Cornell box match tprobe render's per decode, and the picker shows records"
  "viewer: two-rooms with the visibility test off shows the leak into room B that the test prevents"
  "viewer: a corrupt or missing file gives a message in the page, never a blank page"
  "viewer: three.js's own LightProbeGrid from export --three-grid lights the scenes as tprobe render's SH L2 without visibility, and three's KTX2Loader reads the KTX2 export in Chromium"
)
pattern="^($(IFS='|'; echo "${excluded[*]}"))$"
TPROBE_REQUIRE_VULKAN=1 TPROBE_REQUIRE_MPI=1 TPROBE_REQUIRE_NODE=1 ctest --output-on-failure -j"$(nproc)" -E "$pattern"
