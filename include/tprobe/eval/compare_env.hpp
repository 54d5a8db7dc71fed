// tprobe: one probe in empty space lit by an environment map, judged against the map's exact
// irradiance (the setting of Probulator's published comparisons).
//
// A lat-long map is piecewise constant per pixel (environment.hpp), so every integral over the
// sphere is a pixel sum with each pixel's exact solid angle dOmega = (2pi/W)(cos t0 - cos t1):
//   reference  E(N) = sum_p L_p max(0, N . w_p) dOmega_p        (w_p: the pixel's centre direction)
//   T-vector   v = sum_p luma(L_p) w_p dOmega_p, Y = sum_p luma(L_p) dOmega_p, chroma likewise
//   SH L2      c_lm = sum_p L_p Y_lm(w_p) dOmega_p              (SH L1 and ZH3 from it)
// The only approximation is the cosine's variation inside a pixel (O(pixel^2): below 1e-5 of E at
// 1024x512). With `rays` > 0 the probe is instead Monte Carlo sampled with that many rays
// (spherical Fibonacci, randomly rotated, the baker's estimator), the same rays for every
// representation, so the figures include the noise of that budget.
#pragma once

#include "../scene.hpp"
#include "compare.hpp"
#include "query.hpp"

#include <cstdint>
#include <utility>
#include <vector>

namespace tprobe {

struct EnvCompareSettings {
    int normals = 256;      // spherical Fibonacci normals
    std::uint32_t rays = 0; // 0: exact projection from the pixels; else Monte Carlo rays
    std::uint64_t seed = 1;
};

struct EnvProbe {
    Blend probe;                  // the stored representations (T-vector, SH L2, ZH3 zonal)
    std::vector<Vec3d> normals;   // evaluation normals
    std::vector<Vec3d> reference; // exact RGB irradiance for each normal
    double r = 0;                 // |v| / Y: how directional the light is
};

// The environment must be a map, a constant or the procedural sky.
EnvProbe make_env_probe(const Environment& env, const EnvCompareSettings& s);

// Error of every representation and decode on that probe (luma of RGB irradiance).
std::vector<std::pair<Basis, ErrorFigures>> compare_env(const EnvProbe& probe);

// Glossy: the GGX lobe's outgoing radiance for each of the probe's normals and `views` view
// directions about it (uniform in solid angle over the hemisphere, a Fibonacci spiral turned per
// normal), against the exact integral of the map, sum_p L_p f(wo, w_p) max(n.w_p, 0) dOmega_p.
struct SpecularSettings {
    std::vector<float> roughness{0.3f, 0.6f, 1.0f};
    int views = 8;
    Vec3f f0{1, 1, 1}; // a white metal: the lobe alone
};
// The stored representation a method reads (for its floats and bytes per probe).
Basis specular_method_basis(specular::Method m);
// Rows roughness by roughness, every method (core/specular.hpp) of each. The bootstrap interval
// resamples the normals (each with its views).
std::vector<SpecularRow> compare_env_specular(const Environment& env, const EnvProbe& probe, const SpecularSettings& s);

} // namespace tprobe
