// tprobe: pictures of probe lighting. Primary rays from a pinhole camera; a diffuse surface shows
// emission + albedo * E / pi with E from the probe volume (the runtime sampler), or, for the
// reference, the same surfaces path-traced with the baker's transport.
#pragma once

#include "../image.hpp"
#include "../runtime/runtime.hpp"
#include "../scene.hpp"

#include <cmath>
#include <cstdint>
#include <functional>

namespace tprobe {

struct RenderOptions {
    int width = 320, height = 320;
    int reference_spp = 64;     // path-traced samples per pixel for the reference
    bool draw_probes = false;   // valid probes as small spheres shaded by their own lighting
    float probe_radius = 0.12f; // in spacings
    std::uint32_t bounces = 4;
    std::uint64_t seed = 1;
    rt::SampleOptions lookup{}; // how surfaces read the volume (the runtime's defaults)
    // The reference's progress, (rows done, rows): called from one worker thread at a time.
    std::function<void(std::uint64_t, std::uint64_t)> progress;
};

Image render_probe_lit(const Scene& scene, const rt::Volume& vol, const Camera& cam, const RenderOptions& opt);
// The path-traced reference; with `luma_std_error`, also each pixel's standard error of its mean
// luma (in every channel), from the samples' own spread.
Image render_reference(const Scene& scene, const Camera& cam, const RenderOptions& opt, Image* luma_std_error = nullptr);
// Relative error |a - b| / max(b, 1% of b's mean) of luma as a heat map (black 0, red 10%, yellow
// 30%, white >= 100%), its mean over the pixels, and the same error of the block means (block x
// block pixels; the blocks on the right and bottom edges may be smaller), which a reference's
// noise and a probe volume's pixel-scale noise affect less than the per-pixel figure.
constexpr int kDefaultErrorBlock = 16;
struct ErrorSummary {
    double mean_rel_error = 0;
    // What the reference's own noise adds to mean_rel_error, as its expected value for a noise-free
    // a: mean over pixels of sqrt(2/pi) * standard error / denominator (the mean absolute value of
    // a Gaussian). NaN without the standard errors.
    double reference_noise = NAN;
    int block = kDefaultErrorBlock;
    double block_rel_error = 0;         // mean over blocks of |mean a - mean b| / max(mean b, 1% of b's mean)
    double block_reference_noise = NAN; // as reference_noise, for the block means
};
Image error_heatmap(const Image& a, const Image& b, ErrorSummary& summary, const Image* b_std_error = nullptr,
                    int block = kDefaultErrorBlock);
// The block part of ErrorSummary alone (block >= 1).
void block_error(const Image& a, const Image& b, int block, ErrorSummary& summary, const Image* b_std_error = nullptr);
// Display exposure: the factor that maps the image's 99th-percentile luma to 1 (PNG output).
float display_exposure(const Image& img);
Image exposed(const Image& img, float k);

} // namespace tprobe
