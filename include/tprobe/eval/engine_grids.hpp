// tprobe: the volume in engines' own probe grids (docs/engines.md): three.js's LightProbeGrid (a
// dense grid of SH L2 probes in three's texture layout) and Unity's adaptive probe volumes' SH L1
// texel encoding, both optionally fitted to what the runtime's lookup gives on the scene's surfaces.
#pragma once

#include "../probe_volume.hpp"
#include "../scene.hpp"

#include <cstdint>
#include <string>

namespace tprobe {

// A dense grid of SH L2 probes in the layout of three.js's LightProbeGrid (docs/engines.md), for
// a three.js scene to light its meshes with three's own shader. The probes sit on the lattice of
// `spacing` inside `region`. Each first holds the RGB SH L2 radiance the runtime blends at its
// position (rt::Volume::sample_sh2_coefficients with no normal bias, back-face weight or
// visibility test); a point the bake found inside geometry (an invalid level-0 probe) or that no
// probe answers takes the mean of its answered neighbours, as engines dilate invalid probes.
// With a `fit_scene`, the values are then fitted by least squares so that three's lookup (the
// point moved half a cell along the normal, trilinear over the cell's 8 probes, clamped to the
// outermost probes) gives, at points spread over the scene's surfaces, the SH L2 the runtime's own
// lookup gives there (with or without its visibility test): three's shader then reproduces the
// runtime's lighting of those surfaces, as far as a dense grid without visibility can.
// Written into a new folder `dir`: light_probe_grid.ktx2 (one RGBA16F, or RGBA32F, 3D texture of
// nx x ny x 7 (nz + 2) texels: the 7 packed sub-volumes stacked along z, each with a copy of its
// first and last slice at its ends) and light_probe_grid.json (the grid's box, resolution and
// intensity). What the engine's grid loses: it is dense (every cell of the box is stored), has no
// visibility test (light leaks through walls thinner than a cell) and no levels.
constexpr int kThreeGridDescriptorVersion = 1;
constexpr int kEngineGridMaxExtent = 2048; // texels along any axis of the texture (WebGL2 guarantees 256)
enum class EngineGridFit { points, lookup, lookup_no_visibility };
constexpr int kEngineGridFitCount = 3;
const char* engine_grid_fit_name(EngineGridFit f);            // "points", "lookup", "lookup-no-visibility"
EngineGridFit parse_engine_grid_fit(const std::string& name); // throws tprobe::Error naming the choices
struct EngineGridOptions {
    double spacing = 0;               // between the grid's probes; 0: the volume's level-0 spacing
    bool has_region = false;          // else: the box of the volume's valid probes
    Vec3d region_min{}, region_max{}; // the probes are the lattice points j * spacing inside it
    bool float32 = false;             // RGBA32F instead of RGBA16F
    int zstd_level = 0;               // 1-22: the KTX2 files Zstandard-supercompressed; 0: none
    EngineGridFit fit = EngineGridFit::points;
    const Scene* fit_scene = nullptr; // the scene the volume was baked from; needed by the fits
};
struct EngineGridStats {
    int resolution[3] = {0, 0, 0};
    Vec3d box_min{}, box_max{}; // three's bounding box: one cell per probe, the probes at the cells' centres
    double spacing = 0;
    std::uint64_t probes = 0, answered = 0, filled = 0, bytes = 0;
    std::uint64_t fit_samples = 0; // surface points the fit matched
    int fit_iterations = 0;
    double fit_residual = 0;      // the fit's RMS difference over its points, relative to the RMS of their targets
    double unfitted_residual = 0; // the same of the grid before the fit (the blend at each point)
    float intensity = 1.0f;       // stored = value / intensity: the grid's intensity to set in three
    std::uint64_t clamped = 0;    // APV: L1 components beyond its range (|L1| > 2 L0), clamped
};
void export_three_grid(const ProbeVolume& vol, const std::string& dir, const EngineGridOptions& opt, EngineGridStats& stats);

// The same grid in the SH L1 texel encoding of Unity's adaptive probe volumes (APV), for an
// engine that shades with Unity's DecodeSH and SHEvalLinearL1 (docs/engines.md): three nx x ny x nz
// 3D textures, L0_L1Rx.ktx2 (RGBA16F: L0 rgb, R's L1 x), L1G_L1Ry.ktx2 and L1B_L1Rz.ktx2 (RGBA8
// UNORM: G's and B's L1 xyz, R's L1 y and z), and apv_l1_grid.json. L0 + L1 . n is irradiance / pi
// in SH L1; each L1 component is stored as L1 / (4 L0) + 0.5 in [0, 1] (Unity's
// APV_L1_ENCODING_SCALE 2), so a probe's L1 is clamped where it exceeds 2 L0. What APV's layout
// loses beyond three's: SH L2 (L1 only), 8 bits of direction, directional light beyond its range.
// The fit, if asked for, is three's (the lookup moved half a cell along the normal): set APV's
// normal bias to half the spacing to match it. Unity's bricks and cell index are the engine's to
// build from the dense grid.
constexpr int kApvGridDescriptorVersion = 1;
void export_apv_l1_grid(const ProbeVolume& vol, const std::string& dir, const EngineGridOptions& opt, EngineGridStats& stats);

} // namespace tprobe
