// tprobe: accuracy of a volume against the brute-force reference, per representation.
#pragma once

#include "../probe_volume.hpp"
#include "../scene.hpp"
#include "query.hpp"

#include <cstdint>
#include <functional>
#include <vector>

namespace tprobe {

// The evaluation population is every valid probe centre of level 0's surface band (not refined
// probes, which sit in open air) and every midpoint between two such probes that see each other
// across a face. A few of them, next to a light, carry most of the squared error, so a simple
// random sample gives figures that change with the seed. The sample is stratified instead
// (Cochran 1977, ch. 5): per kind (centres, midpoints), the quarter of its positions with the
// brightest probes (largest Y) are all taken, and the rest, cut by brightness into 8 strata of
// equal size, drawn at random in proportion, each standing for (stratum size)/(drawn) positions.
// The figures estimate the whole population's; the bootstrap resamples within the drawn strata.
struct EvalPoint {
    Vec3d p, n;
    Vec3d ref{}, ref_se{};
    bool at_probe = true;       // a probe centre (else a point between probes)
    std::uint32_t position = 0; // which position it is (its normals share one): the bootstrap's unit
    double weight = 1;          // positions of the population it stands for
    std::uint8_t stratum = 0;   // 0: taken whole (no sampling error); else the drawn stratum it came from
};

struct EvalSettings {
    std::size_t points = 1024;        // evaluation positions (half at probe centres, half between; all
                                      // of them where the population is smaller)
    bool centres_only = false;        // all points at probe centres (isolates noise from interpolation)
    int normals = 6;                  // spherical Fibonacci normals per point
    std::uint64_t ref_samples = 4096; // reference samples per (point, normal)
    std::uint32_t bounces = 4;
    std::uint64_t seed = 1;           // the point set and the reference's random numbers
    bool irradiance_reference = true; // false: the points alone (EvalPoint::ref stays zero)
    // Called from one thread as the reference progresses: (lookups done, lookups in all).
    std::function<void(std::uint64_t, std::uint64_t)> progress;
};

// Throws tprobe::Error naming the option unless the settings are within limits.hpp's bounds
// (lookups and reference paths a run may hold and trace).
void check_eval_settings(const EvalSettings& s);

// Draws the positions from the population above with `s.seed` and computes the reference at each.
std::vector<EvalPoint> make_eval_points(const Scene& scene, const ProbeVolume& vol, const EvalSettings& s);

struct ErrorFigures {
    double rmse = 0, rel_rmse = 0, smape = 0, max_err = 0, bias = 1; // on luma; bias = mean(est)/mean(ref)
    // The 95% interval of rel_rmse over the evaluation positions: a percentile bootstrap that
    // resamples whole positions (their normals together), so it says how much the figure depends
    // on which points were drawn. Equal to rel_rmse where the samples carry no positions.
    double rel_rmse_lo = 0, rel_rmse_hi = 0;
    double rel_rmse_centre = 0, rel_rmse_between = 0;
    // Colour: relative RMSE over the R, G and B channels together, and the mean angle in degrees
    // between the estimated and reference RGB vectors (0 when only brightness is wrong).
    double rgb_rel_rmse = 0, colour_deg = 0;
    std::size_t count = 0, positions = 0;
};
ErrorFigures measure_error(const ProbeVolume& vol, Basis basis, const std::vector<EvalPoint>& pts);

// One estimate against its reference (luma, W m^-2).
struct ErrorSample {
    double est = 0, ref = 0;
    bool at_probe = true;
    Vec3d est_rgb{}, ref_rgb{};
    std::uint32_t position = 0;
    double weight = 1;
    std::uint8_t stratum = 0;
};
ErrorSample error_sample(const Vec3d& est_rgb, const Vec3d& ref_rgb, bool at_probe, std::uint32_t position = 0, double weight = 1,
                         std::uint8_t stratum = 0);
// Weighted means over the samples, on luma: rmse; rel_rmse = rmse / mean(ref); sMAPE = mean
// 2|d|/(|est|+|ref|); max |d|; bias = mean(est)/mean(ref); and the bootstrap interval of rel_rmse,
// resampling each drawn stratum's positions.
ErrorFigures error_figures(const std::vector<ErrorSample>& s);

// Glossy: at each evaluation point and normal, a virtual GGX surface seen from one view direction
// (uniform over the normal's hemisphere, drawn from the seed), its outgoing radiance read from the
// volume by every reconstruction (core/specular.hpp) against reference_specular.
struct SpecularEvalSettings {
    std::vector<float> roughness{0.3f, 0.6f, 1.0f};
    Vec3f f0{1, 1, 1};                // a white metal: the lobe alone
    std::uint64_t ref_samples = 1024; // reference samples per lookup and roughness
};
struct SpecularEvalPoint {
    EvalPoint at;                   // position, normal, its place in the sample (ref unused)
    Vec3d wo{};                     // unit view direction
    std::vector<Vec3d> ref, ref_se; // per roughness
};
std::vector<SpecularEvalPoint> make_specular_points(const Scene& scene, const std::vector<EvalPoint>& pts, const SpecularEvalSettings& s,
                                                    std::uint32_t bounces, std::uint64_t seed,
                                                    const std::function<void(std::uint64_t, std::uint64_t)>& progress = {});
struct SpecularRow {
    float roughness = 0;
    specular::Method method{};
    ErrorFigures figures;
};
// Rows roughness by roughness, every method of each.
std::vector<SpecularRow> measure_specular(const ProbeVolume& vol, const std::vector<SpecularEvalPoint>& pts, const SpecularEvalSettings& s);

} // namespace tprobe
