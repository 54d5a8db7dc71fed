// tprobe: the brute-force irradiance at a point, the ground truth every lookup and bake is judged
// by (implemented with the tracer, src/trace/reference.cpp).
#pragma once

#include "core/vec3.hpp"
#include "scene.hpp"

#include <cstdint>
#include <functional>

namespace tprobe {

struct ReferenceResult {
    Vec3d E{};         // irradiance, W m^-2
    Vec3d std_error{}; // standard error of the mean, per channel
    std::uint64_t samples = 0;
};
// Brute force: cosine-weighted hemisphere sampling about n at point p with the baker's transport,
// plus the analytic lights exactly. Deterministic for any thread count. A point on a surface
// (a floor, a wall) is lifted off it on side n by Tracer::surface_origin (a few float ulps of the
// larger of |p| and the scene's longest edge), so it gets the irradiance arriving at that surface.
// `progress` (optional) hears (samples done, samples) from the calling thread as blocks finish.
ReferenceResult reference_irradiance(const Scene& scene, const Vec3d& p, const Vec3d& n, std::uint64_t samples, std::uint32_t bounces,
                                     std::uint64_t seed, const std::function<void(std::uint64_t, std::uint64_t)>& progress = {});
// The same with a context built once for many points (its bounces are the transport's).
struct TraceContext;
ReferenceResult reference_irradiance(const TraceContext& ctx, const Vec3d& p, const Vec3d& n, std::uint64_t samples, std::uint64_t seed,
                                     const std::function<void(std::uint64_t, std::uint64_t)>& progress = {});

// The outgoing radiance of a GGX lobe (core/ggx.hpp; perceptual roughness, F0 per channel) on a
// virtual surface at p with normal n, seen from unit direction wo: incoming directions drawn from
// the lobe's visible normals (weight F G2 / G1), the radiance along each traced with the baker's
// transport (emitters and the environment seen directly included), plus the delta lights exactly.
// Deterministic; runs on the calling thread (callers parallelise over points).
ReferenceResult reference_specular(const TraceContext& ctx, const Vec3d& p, const Vec3d& n, const Vec3d& wo, double roughness,
                                   const Vec3d& f0, std::uint64_t samples, std::uint64_t seed);

} // namespace tprobe
