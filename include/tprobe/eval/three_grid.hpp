// tprobe: the volume as three.js's LightProbeGrid (docs/engines.md): a dense grid of SH L2 probes
// in three's own texture layout, optionally fitted to what the runtime's lookup gives on the
// scene's surfaces.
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
constexpr int kThreeGridMaxExtent = 2048; // texels along any axis of the texture (WebGL2 guarantees 256)
enum class ThreeGridFit { points, lookup, lookup_no_visibility };
constexpr int kThreeGridFitCount = 3;
const char* three_grid_fit_name(ThreeGridFit f);            // "points", "lookup", "lookup-no-visibility"
ThreeGridFit parse_three_grid_fit(const std::string& name); // throws tprobe::Error naming the choices
struct ThreeGridOptions {
    double spacing = 0;               // between the grid's probes; 0: the volume's level-0 spacing
    bool has_region = false;          // else: the box of the volume's valid probes
    Vec3d region_min{}, region_max{}; // the probes are the lattice points j * spacing inside it
    bool float32 = false;             // RGBA32F instead of RGBA16F
    ThreeGridFit fit = ThreeGridFit::points;
    const Scene* fit_scene = nullptr; // the scene the volume was baked from; needed by the fits
};
struct ThreeGridStats {
    int resolution[3] = {0, 0, 0};
    Vec3d box_min{}, box_max{}; // three's bounding box: one cell per probe, the probes at the cells' centres
    double spacing = 0;
    std::uint64_t probes = 0, answered = 0, filled = 0, bytes = 0;
    std::uint64_t fit_samples = 0; // surface points the fit matched
    int fit_iterations = 0;
    double fit_residual = 0;      // the fit's RMS difference over its points, relative to the RMS of their targets
    double unfitted_residual = 0; // the same of the grid before the fit (the blend at each point)
    float intensity = 1.0f;       // stored = value / intensity: the grid's intensity to set in three
};
void export_three_grid(const ProbeVolume& vol, const std::string& dir, const ThreeGridOptions& opt, ThreeGridStats& stats);

} // namespace tprobe
