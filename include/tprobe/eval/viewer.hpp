// tprobe: the browser viewer's folder (viewer/, docs/viewer.md). A baked volume and its scene as
// what the page loads: the probes as the KTX2 export (probes/, docs/ktx2.md), the scene as glTF
// (scene.glb), every probe's record (probes.bin), the environment as a lat-long image
// (environment.bin) and viewer.json describing them, beside a copy of the page, the runtime's
// GLSL lookup it compiles and the three.js modules it imports. The folder is self-contained:
// any static web server serves it, and the page fetches nothing from elsewhere.
#pragma once

#include "../probe_volume.hpp"
#include "../scene.hpp"
#include "engine_grids.hpp"

#include <cstdint>
#include <string>
#include <vector>

namespace tprobe {

// Where the page's files are: `page` (viewer/page: index.html and its modules), `runtime_glsl`
// (include/tprobe/runtime/runtime_atlas.glsl) and `three` (the three package's folder).
struct ViewerAssets {
    std::string page, runtime_glsl, three;
};

// The three.js files the page imports, relative to the three package (the folder keeps the
// package's layout so that GLTFLoader's relative imports resolve).
extern const std::vector<std::string> kViewerThreeFiles;

// Record of one probe in probes.bin (little-endian, kViewerProbeStride bytes): position (the
// lookup's final position) x y z, T-vector v.x v.y v.z Y Co Cg (W m^-2), variance of the mean of
// Y, as float32; then samples and flags as uint32. Flags: bit 0 valid, 1 relocated, 2 filled by
// the denoiser, 3 added by refinement; bits 8-15 the level.
constexpr std::uint32_t kViewerProbeStride = 48;
// The Zstandard level of the folder's KTX2 files (probes/: export_ktx2's zstd_level).
constexpr int kViewerZstdLevel = 3;
constexpr int kViewerDescriptorVersion = 1;
// The environment's lat-long image: u = 0.5 + atan2(x, -z) / 2pi, v = acos(y) / pi, as
// Environment::map, float32 RGB rows from v = 0 (up).
constexpr int kViewerEnvironmentWidth = 256, kViewerEnvironmentHeight = 128;

struct ViewerStats {
    std::uint64_t probes = 0, bytes = 0, files = 0, triangles = 0;
    float exposure = 1.0f; // the default the page starts with
};

// Writes the folder at `dir` (absent or empty; written beside it and moved into place, so a
// failure leaves nothing there). `volume_name` labels the page. Throws tprobe::Error naming the
// file or asset that failed.
// With `three_grid`, the folder also holds the volume as three.js's LightProbeGrid
// (three-grid/, export_three_grid), which the page can light the scene with instead.
void export_viewer(const ProbeVolume& vol, const Scene& scene, const ViewerAssets& assets, const std::string& dir,
                   const std::string& volume_name, ViewerStats& stats, const EngineGridOptions* three_grid = nullptr);

// The exposure the page starts with: one over the 99th percentile of the valid probes' luma
// irradiance over pi times the scene's mean albedo (what a lit surface's radiance is near).
float viewer_default_exposure(const ProbeVolume& vol, const Scene& scene);

} // namespace tprobe
